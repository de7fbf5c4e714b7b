"""``monolithic-fsi closure tube-law / flow-curve / pcrit``: the clinical quantities of closure, the
tube law A_c(P_ext), the pressure-flow curve Q(D) and the critical pressure (studies/closure.py;
docs/closure.md)."""
from __future__ import annotations

import glob

from ..foundation.errors import InputError, SolverError
from .common import add_scene_arguments, load, output_target, progress_of, warn, wrote


def pressures(text: str, option: str, *, at_least: int = 1) -> list[float]:
    """The values of ``option``: ``START:STOP:COUNT`` (COUNT values from START to STOP, both
    included), or comma-separated numbers (Pa)."""
    import numpy as np

    parts = text.split(":")
    try:
        if len(parts) == 3:
            count = int(parts[2])
            if str(count) != parts[2].strip() or count < at_least:
                raise ValueError
            values = np.linspace(float(parts[0]), float(parts[1]), count).tolist()
        elif len(parts) == 1:
            values = [float(t) for t in text.split(",") if t.strip()]
        else:
            raise ValueError
    except ValueError:
        raise InputError(f"{option} {text!r}: expected START:STOP:COUNT (COUNT an integer >= {at_least}) or "
                         "comma-separated numbers in Pa, e.g. 0:2000:21") from None
    if len(values) < at_least:
        raise InputError(f"{option} {text!r}: expected at least {at_least} value(s)")
    return values


def bracket_of(text: str) -> tuple[float, float]:
    """``--bracket LO:HI`` (Pa)."""
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"--bracket {text!r}: expected LO:HI in Pa, e.g. 0:3000") from None


def _scene_and_models(args, petsc_args, kind: str, *, coupled: bool = True, check=None):
    """(scene, output directory, built models), checked as ``run`` checks them, with the result set
    SCENE_KIND; ``check(scene)``: the command's own checks, run before anything is built;
    ``coupled``: the command solves with the scene's coupling (whose settings are checked then)."""
    from ..case.preflight import output_set, prepare

    scene = load(args, petsc_args)
    if check is not None:
        check(scene)
    out, named_by = output_target(args, scene)
    n = glob.escape(scene.name)
    models = prepare(scene, directories=[(out, named_by)], couplings=None if coupled else [],
                     sets=[output_set(out, named_by, f"{scene.name}_{kind}", (f"{n}_{kind}.*",))])
    return scene, out, models


def cmd_tube_law(args, petsc_args) -> int:
    from ..output.files import write_tube_law
    from ..studies.closure import check_tube_law, tube_law

    values = pressures(args.p_ext, "--p-ext")
    scene, out, models = _scene_and_models(args, petsc_args, "tube_law", coupled=False,
                                           check=lambda s: check_tube_law(s, values, "--p-ext"))
    progress = progress_of(args)
    result = tube_law(models, values, progress=progress)
    wrote(write_tube_law(result, scene, out), args)
    where = "on the plate" if result.contact else "no contact"
    print(f"# {scene.name}: tube law without flow, {result.wall} ({where}), closed_gap = {result.closed_gap:g} m")
    print(f"{'P_ext (Pa)':>10} {'A_c (mm2)':>10} {'min gap (mm)':>13} {'closed':>8} {'contact':>8} {'force (mN)':>11}")
    for p in result.points:
        c = p.contact or {}
        shut = ",".join(map(str, p.closed_slices)) or "-"
        print(f"{p.P_ext:10.1f} {p.A_c * 1e6:10.4f} {min(p.min_gap) * 1e3:13.6f} {shut:>8} {c.get('points', 0):8d} "
              f"{c.get('force', 0.0) * 1e3:11.4g}")
    before, at = result.first("touching")
    if at is not None:
        print(f"first contact between P_ext = {before:g} and {at:g} Pa" if before is not None
              else f"in contact from the first P_ext, {at:g} Pa")
    before, at = result.first("closed")
    if at is not None:
        print(f"first closed slice between P_ext = {before:g} and {at:g} Pa" if before is not None
              else f"closed from the first P_ext, {at:g} Pa")
    if result.stopped:
        print(f"STOPPED: {result.stopped}" + (f"; closing P_ext ~ {result.closing_P_ext:.1f} Pa (linear between the "
                                              "last two points)" if result.closing_P_ext is not None else ""))
    if result.failed:
        raise SolverError(f"tube law: {result.stopped} (the points before it were written)", reason="wall solve")
    return 0


def cmd_flow_curve(args, petsc_args) -> int:
    from ..output.files import write_flow_curve
    from ..studies.closure import flow_curve
    from ..wall.capabilities import PlateContact

    from ..studies.closure import check_pressures

    drops = check_pressures(pressures(args.drops, "--drops", at_least=2), "--drops").tolist()
    if drops[0] < 0:
        raise InputError(f"--drops {args.drops!r}: the driving pressures start at 0 or above (Pa)")
    if args.refine < 0:
        raise InputError(f"--refine {args.refine}: expected an integer >= 0")
    scene, out, models = _scene_and_models(args, petsc_args, "flow_curve")
    orientation = args.orientation if args.orientation != "auto" else (
        "inspiration" if scene.loading.Pe_max < 0 else "expiration")
    progress = progress_of(args)
    progress(f"flow curve: {len(drops)} drops from {drops[0]:g} to {drops[-1]:g} Pa, {orientation}, upstream "
             f"{args.upstream:g} Pa held, {scene.coupling.method}")
    result = flow_curve(models, drops, orientation=orientation, upstream=args.upstream,
                        P_ext=args.p_ext_value, refine=args.refine)
    wrote(write_flow_curve(result, scene, out), args)
    c = result.curve
    print(f"# {scene.name}: pressure-flow curve, {orientation}, upstream {result.upstream:g} Pa, P_ext = "
          f"{result.P_ext:g} Pa, {result.method}, {c.drop.size} points")
    print(f"{'D (Pa)':>9} {'|Q| (l/s)':>10} {'min gap (mm)':>13} {'closed':>7} {'it':>4}")
    for D, Q, h, shut, it in zip(c.drop, c.Q, c.h_min, result.closed, c.iterations):
        print(f"{D:9.1f} {Q * 1e3:10.5f} {h * 1e3:13.6f} {'yes' if shut else '-':>7} {int(it):4d}")
    print(f"Q_max = {c.Q_max:.5e} m^3/s at D = {c.drop_at_max:g} Pa" + ("" if c.limited else
                                                                        " (the largest flux: no maximum inside)")
          + f"; onset ({100 * c.fraction:g} % of the initial slope): "
          + (f"{c.onset:.1f} Pa" if c.onset == c.onset else "none on the scanned drops"))
    if c.stopped:
        closure = "the gap closes" in c.stopped and not models.wall.has(PlateContact)
        print(f"STOPPED: {c.stopped}")
        if not closure:
            raise SolverError(f"flow curve: the scan stopped at a failed solve: {c.stopped} (the points before it "
                              "were written)", reason="scan")
        warn([f"the scan stopped where the gap of this wall (no contact with the plate) closes: {c.stopped}"])
    return 0


def cmd_pcrit(args, petsc_args) -> int:
    from ..output.files import write_pcrit
    from ..studies.closure import check_critical_input, critical_pressure
    from ..wall.capabilities import PlateContact
    from ..wall.registry import wall_capabilities

    bracket = bracket_of(args.bracket)
    if args.control == "P_ext" and args.at_p_ext is not None:
        raise InputError("--at-p-ext: with --control P_ext the water pressure is the control (give --at-pe, the "
                         "inlet pressure at which it is bisected)")
    if args.control == "Pe" and args.at_pe is not None:
        raise InputError("--at-pe: with --control Pe the inlet pressure is the control (give --at-p-ext, the water "
                         "pressure at which it is bisected)")
    at = args.at_pe if args.control == "P_ext" else args.at_p_ext

    def check(s):
        check_critical_input(s, control=args.control, at=at, bracket=bracket, tol=args.tol, event=args.event,
                             contact=PlateContact in wall_capabilities(s.wall))

    scene, out, models = _scene_and_models(args, petsc_args, "pcrit", check=check)
    progress = progress_of(args)
    result = critical_pressure(models, control=args.control, at=at, bracket=bracket, tol=args.tol, event=args.event,
                               progress=progress)
    wrote(write_pcrit(result, scene, out), args)
    (other, value), = result.at.items()
    print(f"# {scene.name}: critical {args.control} for '{args.event}' at {other} = {value:g} Pa, bracket "
          f"[{bracket[0]:g}, {bracket[1]:g}] Pa, tol {result.tol:g} Pa, {scene.coupling.method}, "
          f"{len(result.evaluations)} coupled solves")
    print(f"{'#':>3} {args.control + ' (Pa)':>12} {args.event:>9} {'A_c (mm2)':>10} {'Q (l/s)':>10} {'it':>5}")
    for i, e in enumerate(result.evaluations, start=1):
        state = "FAILED" if e.event is None else ("yes" if e.event else "no")
        numbers = (f"{e.A_c * 1e6:10.4f} {e.Q * 1e3:10.5f}" if e.A_c is not None else f"{'-':>10} {'-':>10}")
        print(f"{i:3d} {e.control:12.3f} {state:>9} {numbers} {e.iterations:5d}"
              + (" (gap through the plate)" if e.gap_closed else ""))
    print(f"{result.status}: {result.message}")
    if result.failed:
        last = result.evaluations[-1]
        raise SolverError(f"critical pressure: {result.message}", reason=last.reason or "solve failed")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("closure", help="the clinical quantities of closure: the tube law, the pressure-flow "
                                              "curve, the critical pressure (docs/closure.md)")
    sub = p.add_subparsers(dest="closure_command", required=True, metavar="QUANTITY")

    t = sub.add_parser("tube-law", help="A_c(P_ext) of the wall without flow, with its contact on the plate; writes "
                                        "the set SCENE_tube_law (JSON, CSV, PNG)")
    add_scene_arguments(t)
    t.add_argument("--p-ext", default="0:2000:21", metavar="START:STOP:COUNT",
                   help="the water pressures (Pa): START:STOP:COUNT or comma-separated, increasing (default 0:2000:21)")
    t.set_defaults(func=cmd_tube_law)

    f = sub.add_parser("flow-curve", help="|Q| against the driving pressure D (upstream held, downstream lowered), "
                                          "Q_max and the onset of flow limitation; writes the set SCENE_flow_curve")
    add_scene_arguments(f)
    f.add_argument("--drops", default="0:800:9", metavar="START:STOP:COUNT",
                   help="the driving pressures D (Pa), from 0, increasing (default 0:800:9)")
    f.add_argument("--orientation", choices=("auto", "expiration", "inspiration"), default="auto",
                   help="expiration: Pe = upstream held, Ps lowered; inspiration: Ps = upstream held, Pe lowered "
                        "(towards the inlet); auto: inspiration if the scene's loading.Pe_max < 0")
    f.add_argument("--upstream", type=float, default=0.0, help="the pressure held at the upstream end (Pa, default 0)")
    f.add_argument("--p-ext", dest="p_ext_value", type=float, default=None,
                   help="the water pressure (Pa; default the scene's loading.P_ext)")
    f.add_argument("--refine", type=int, default=1, help="rounds of refinement around the maximum (default 1)")
    f.set_defaults(func=cmd_flow_curve)

    c = sub.add_parser("pcrit", help="the critical pressure: the control value where the duct closes, bracketed and "
                                     "bisected on coupled solves; writes the set SCENE_pcrit")
    add_scene_arguments(c)
    c.add_argument("--control", default="P_ext", help="the pressure bisected: P_ext (at --at-pe) or Pe (at --at-p-ext)")
    c.add_argument("--at-pe", type=float, default=None,
                   help="--control P_ext: the inlet pressure Pe (Pa) of the ramp (default the scene's loading.Pe_max)")
    c.add_argument("--at-p-ext", type=float, default=None,
                   help="--control Pe: the water pressure (Pa; default the scene's loading.P_ext)")
    c.add_argument("--bracket", default="0:3000", metavar="LO:HI",
                   help="the bracket of the control (Pa, default 0:3000; a negative LO as --bracket=-2000:0)")
    c.add_argument("--tol", type=float, default=10.0, help="half the final bracket at most (Pa, default 10)")
    c.add_argument("--event", default="closed", help="touch (the wall touches the plate), closed (a slice carries no "
                                                     "flux; default) or occluded (every slice closed, Q = 0)")
    c.set_defaults(func=cmd_pcrit)
