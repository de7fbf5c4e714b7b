"""The command line: ``monolithic-fsi COMMAND ...``.

Results go to stdout, progress and errors to stderr. Exit codes: 0 success, 2 bad input (scene,
mesh, parameter: nothing was computed), 3 a solver that failed, 1 anything else.
Everything after a lone ``--`` is handed to PETSc (e.g. ``-- -snes_type qn -snes_monitor``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import InputError, SolverError

EXIT_INPUT, EXIT_SOLVER = 2, 3


def _scene_arg(p: argparse.ArgumentParser, required: bool = False) -> None:
    if required:
        p.add_argument("scene", help="scene TOML file, or the name of a built-in scene ('replica')")
    else:
        p.add_argument("scene", nargs="?", default=None,
                       help="scene TOML file or built-in name (default: the built-in replica)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene value (TOML literal), e.g. --set wall.E=2e6; repeatable")
    p.add_argument("--preset", default=None, help="a named preset of the scene file ([presets.NAME]), e.g. fast")


def _load(args):
    from .scene import fidelity_warnings, load_scene

    scene = load_scene(args.scene, args.overrides, preset=args.preset)
    for message in fidelity_warnings(scene):
        print(f"warning: {message}", file=sys.stderr)
    return scene


# ---- commands ---------------------------------------------------------------------------------
def cmd_scene_show(args, petsc_args) -> int:
    from .scene import scene_to_toml

    sys.stdout.write(scene_to_toml(_load(args), comments=not args.bare))
    return 0


def cmd_scene_check(args, petsc_args) -> int:
    scene = _load(args)
    print(f"scene '{scene.name}' is valid: {scene.geometry.kind} geometry, {scene.wall.model} wall, "
          f"{scene.flow.model} flow, {scene.geometry.slices} slices, {scene.loading.steps} load steps "
          f"to Pe = {scene.loading.Pe_max:g} Pa")
    return 0


def cmd_scene_reference(args, petsc_args) -> int:
    from .scene import reference_markdown

    sys.stdout.write(reference_markdown())
    return 0


def cmd_run(args, petsc_args) -> int:
    from .output import write_results
    from .progress import Progress
    from .run import run_scene

    scene = _load(args)
    if args.output_dir:
        from .scene import with_values

        scene = with_values(scene, output={"directory": args.output_dir})
    try:
        results = run_scene(scene, Progress(not args.quiet), petsc_args=petsc_args)
    except SolverError as exc:  # write what was solved before the failure, then report it
        if isinstance(exc.partial, dict) and exc.partial.get("steps"):
            exc.partial.pop("_wall_writer", None)
            for path in write_results(exc.partial, scene, json_path=args.json):
                print(f"wrote partial results {path}", file=sys.stderr)
        raise
    writer = results.pop("_wall_writer", None)
    for path in write_results(results, scene, json_path=args.json, wall_writer=writer):
        print(f"wrote {path}", file=sys.stderr)
    t = results["totals"]
    print(f"{scene.name}: method {t['method']}, {len(results['steps'])} load steps, "
          f"{t['fluid_marches']} fluid marches, {t['structure_solves']} structure solves, "
          f"{t['wall_time_s']:.2f} s")
    last = results["steps"][-1]
    print(f"last step: Pe = {last['Pe']:g} Pa, Q = {last['Q']:.4e} m^3/s, P_c0 = {last['P_c0']:.2f} Pa, "
          f"A_c = {last['A_c'] * 1e6:.3f} mm^2")
    return 0


def cmd_compare(args, petsc_args) -> int:
    from .compare import (COLUMNS, SLICE_COLUMNS, compare_methods, compare_slices, markdown, slice_rows,
                          table_rows, write_tables)
    from .progress import Progress

    scene = _load(args)
    progress = Progress(not args.quiet)
    out_dir = Path(args.output_dir or scene.output.directory)
    if args.methods:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        ref, runs = compare_methods(scene, methods, ref_method=args.ref_method, ref_factor=args.ref_factor,
                                    petsc_args=petsc_args, progress=progress)
        rows = table_rows(ref, runs)
        print(f"# {scene.name}: coupling methods, cv = {scene.coupling.cv:g} m; differences against "
              f"{ref.label} ({ref.wall_time_s:.2f} s)\n")
        print(markdown(COLUMNS, rows))
        for path in write_tables(out_dir, f"{scene.name}_compare", COLUMNS, rows):
            print(f"wrote {path}", file=sys.stderr)
    if args.slices:
        counts = sorted(int(n) for n in args.slices.split(","))
        rows = slice_rows(compare_slices(scene, counts, progress=progress))
        print(f"# {scene.name}: slice counts ({scene.coupling.method})\n")
        print(markdown(SLICE_COLUMNS, rows))
        for path in write_tables(out_dir, f"{scene.name}_slices", SLICE_COLUMNS, rows):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_mesh(args, petsc_args) -> int:
    import json

    from .build import build_wall_mesh
    from .io import atomic_write_files, atomic_write_json
    from .mesh import write_mesh

    scene = _load(args)
    mesh = build_wall_mesh(scene)
    out = Path(args.output)
    atomic_write_files(out, lambda tmp: write_mesh(tmp, mesh))
    g, w = scene.geometry, scene.wall
    params = {"generator": "monolithic_fsi.mesh.shell_mesh", "scene": scene.name, "R_outer": g.D / 2,
              "thickness": w.thickness, "window_a": g.window_a, "window_b": g.window_b, "y_axis": g.h_c0 + g.D / 2,
              "n_circ": w.n_circ, "n_axial": w.n_axial, "n_thick": w.n_thick, "elements": int(mesh.t.shape[1]),
              "nodes": int(mesh.p.shape[1]), "boundaries": {k: int(len(v)) for k, v in mesh.boundaries.items()}}
    side = out.with_suffix(".json")
    atomic_write_json(side, params)
    print(json.dumps(params))
    print(f"wrote {out} and {side}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .compare import DEFAULT_METHODS

    parser = argparse.ArgumentParser(
        prog="monolithic-fsi",
        description="Flow-induced collapse of the pharyngeal airway: RNSP flow in slices, 3D linear-elastic "
                    "latex wall (scikit-fem), coupled by the paper's segregated scheme or PETSc SNES.",
        epilog="Exit codes: 0 ok, 2 bad input, 3 solver failure. Arguments after '--' go to PETSc.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    scene = sub.add_parser("scene", help="show or check a scene file")
    scene_sub = scene.add_subparsers(dest="scene_command", required=True, metavar="ACTION")
    show = scene_sub.add_parser("show", help="print the resolved scene with every default (TOML)")
    _scene_arg(show)
    show.add_argument("--bare", action="store_true", help="no comments")
    show.set_defaults(func=cmd_scene_show)
    check = scene_sub.add_parser("check", help="validate a scene; exit 2 naming the first bad key")
    _scene_arg(check, required=True)
    check.set_defaults(func=cmd_scene_check)
    ref = scene_sub.add_parser("reference", help="print the scene reference (every key) as Markdown")
    ref.set_defaults(func=cmd_scene_reference)

    run = sub.add_parser("run", help="solve a scene over its load ramp and write the results")
    _scene_arg(run)
    run.add_argument("--json", help="path of the JSON results (default: OUTPUT_DIR/SCENE.json)")
    run.add_argument("--output-dir", help="directory for the results (overrides output.directory)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    run.set_defaults(func=cmd_run)

    mesh = sub.add_parser("mesh", help="write the hex mesh of the scene's latex window (VTU, XDMF or MSH)")
    _scene_arg(mesh)
    mesh.add_argument("-o", "--output", required=True, help="mesh file (.vtu, .xdmf, .msh); parameters go beside it "
                      "as .json")
    mesh.set_defaults(func=cmd_mesh)

    cmp_ = sub.add_parser("compare", help="coupling methods (and slice counts) side by side on one scene")
    _scene_arg(cmp_)
    cmp_.add_argument("--methods", default=DEFAULT_METHODS,
                      help="comma-separated coupling methods, METHOD+bernoulli for the method preconditioned "
                           "by the model Jacobian (default: %(default)s)")
    cmp_.add_argument("--slices", default="", help="comma-separated slice counts to compare, e.g. 5,10")
    cmp_.add_argument("--ref-method", default="anderson", help="method of the reference solution")
    cmp_.add_argument("--ref-factor", type=float, default=1e3, help="the reference uses cv / this factor")
    cmp_.add_argument("--output-dir", help="directory of the Markdown/CSV tables (default: output.directory)")
    cmp_.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    cmp_.set_defaults(func=cmd_compare)

    from .dynamics import register_dynamic, register_stability
    from .tradeoff import register as register_tradeoff
    from .validate import register as register_validate

    register_validate(sub)
    register_tradeoff(sub)
    register_stability(sub)
    register_dynamic(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    petsc_args: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, petsc_args = argv[:cut], argv[cut + 1:]
    args = build_parser().parse_args(argv)
    try:
        return args.func(args, petsc_args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except SolverError as exc:
        print(f"solver failure: {exc}", file=sys.stderr)
        if exc.reason:
            print(f"  reason: {exc.reason}", file=sys.stderr)
        if exc.history:
            print("  residual history: " + ", ".join(f"{r:.3e}" for r in exc.history), file=sys.stderr)
        return EXIT_SOLVER
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
