"""``monolithic-fsi run``: solve a scene over its load ramp and write the results."""
from __future__ import annotations

import sys

from ..errors import SolverError
from .common import add_scene_arguments, load, progress_of, wrote


def cmd_run(args, petsc_args) -> int:
    from ..build import build
    from ..outputs import write_run
    from ..run import solve

    scene = load(args, petsc_args)
    progress = progress_of(args)
    models = build(scene)
    progress(f"built: {scene.flow.model} flow on {models.x.size} stations x {models.slices.count} slices, "
             f"{scene.wall.model} wall with {models.wall.size} interface DOFs ({models.build_time_s:.2f} s)")
    try:
        result = solve(models, progress=progress)
    except SolverError as exc:  # write what was solved before the failure, then report it
        if exc.partial is not None and exc.partial.steps:
            for path in write_run(exc.partial, models, json_path=args.json):
                print(f"wrote partial results {path}", file=sys.stderr)
        raise
    wrote(write_run(result, models, json_path=args.json))
    t = result.totals
    print(f"{scene.name}: method {t.method}, {len(result.steps)} load steps, {t.fluid_marches} fluid marches, "
          f"{t.structure_solves} structure solves, {t.wall_time_s:.2f} s")
    last = result.steps[-1]
    print(f"last step: Pe = {last.Pe:g} Pa, Q = {last.Q:.4e} m^3/s, P_c0 = {last.P_c0:.2f} Pa, "
          f"A_c = {last.A_c * 1e6:.3f} mm^2")
    unconverged = sum(not s.converged for s in result.steps)
    if unconverged:
        print(f"{unconverged} of {len(result.steps)} load steps not converged (accepted at the scheme's iteration "
              "cap): see 'reason' in the JSON")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="solve a scene over its load ramp and write the results")
    add_scene_arguments(p)
    p.add_argument("--json", help="path of the JSON results (default: OUTPUT_DIR/SCENE.json)")
    p.set_defaults(func=cmd_run)
