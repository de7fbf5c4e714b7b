"""Run a scene: build its models, solve its load ramp, return the results (writing files is the
commands' business, outputs.py)."""
from __future__ import annotations

import time

from .build import Models, build
from .errors import SolverError
from .loading import LoadStep
from .progress import silent
from .results import RunResult, RunTotals, step_results
from .scene import Scene, fidelity_warnings
from .coupling.ramp import solve_ramp


def solve(models: Models, steps: list[LoadStep] | None = None, coupling=None, progress=silent,
          label: str | None = None) -> RunResult:
    """Solve the load steps (default: the scene's ramp) on the built models with the coupling
    settings (default: the scene's [coupling]). A ramp that stops at a failed load step raises
    SolverError whose ``partial`` is the RunResult of the steps solved before it (complete=False)."""
    scene, problem = models.scene, models.problem
    steps = scene.load_steps() if steps is None else steps
    coupling = scene.coupling if coupling is None else coupling
    method = label or (coupling.method if problem.size else "rigid")
    t0 = time.perf_counter()
    counts0 = (problem.counters.fluid_marches, problem.counters.G_calls, problem.wall.structure_solves,
               problem.counters.monolithic_fallbacks, problem.counters.predictor_fallbacks)

    def result(records, complete: bool) -> RunResult:
        res = step_results(problem, models.slices, records, scene.geometry.x_c16)
        c = problem.counters
        totals = RunTotals(method=method, fluid_marches=c.fluid_marches - counts0[0], G_calls=c.G_calls - counts0[1],
                           structure_solves=problem.wall.structure_solves - counts0[2],
                           monolithic_fallbacks=c.monolithic_fallbacks - counts0[3],
                           predictor_fallbacks=c.predictor_fallbacks - counts0[4],
                           iterations=sum(s.iterations for s in res), wall_time_s=time.perf_counter() - t0)
        return RunResult(scene=scene.name, method=method, flow_model=models.flow.name, complete=complete,
                         warnings=fidelity_warnings(scene), steps=res, totals=totals)

    try:
        records = solve_ramp(problem, steps, coupling, progress)
    except SolverError as exc:
        exc.partial = result(exc.partial or [], complete=False)
        raise
    return result(records, complete=True)


def run_scene(scene: Scene, progress=silent) -> RunResult:
    """Build the scene's models and solve its load ramp with its coupling settings."""
    models = build(scene)
    progress(f"built: {scene.flow.model} flow on {models.x.size} stations x {models.slices.count} slices, "
             f"{scene.wall.model} wall with {models.wall.size} interface DOFs ({models.build_time_s:.2f} s)")
    return solve(models, progress=progress)
