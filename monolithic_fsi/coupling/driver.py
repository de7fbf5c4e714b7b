"""Solve a load ramp with any coupling method; the scene-level entry point ``run_coupled``.

A load step that fails (a method that does not converge, or a gap that closes inside an
evaluation) is cut in half, up to ``max_cuts`` times, restarting from the last accepted
solution; if it still fails the run stops with a SolverError that names the load step, PETSc's
(or the scheme's) reason and the residual history, and carries the steps already solved.
The paper's segregated scheme is the exception: like the paper, it accepts a step after its
``it`` iterations whether or not max |delta d| < cv, and says so in the step's ``reason``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..errors import GapClosedError, SolverError
from .problem import CoupledProblem, LoadStep, StepOutcome
from .segregated import segregated_step

PETSC_METHODS = ("nrichardson", "anderson", "ngmres", "qn", "newtonls", "newtontr")
METHODS = ("segregated", "aitken", "iqnils") + PETSC_METHODS + ("monolithic",)


@dataclass(frozen=True)
class MethodSettings:
    method: str = "segregated"
    cv: float = 1e-6  # m
    iterations: int = 6  # it of the segregated scheme
    max_iterations: int = 50  # cap of the other methods
    relaxation: float = 1.0
    predictor: str = "auto"  # constant for the paper's segregated scheme, linear for the others
    max_cuts: int = 3
    petsc_options: dict | None = None
    petsc_args: tuple = ()
    reuse: int = 1  # load steps of secant history that iqnils keeps
    inner: str = "iqnils"  # solver of the monolithic system: iqnils or a SNES type
    jacobian: str = "none"  # approximate Jacobian (preconditioner): none or bernoulli


def make_step_solver(settings: MethodSettings) -> Callable[[CoupledProblem, LoadStep, np.ndarray], StepOutcome]:
    m = settings.method
    if m == "segregated":
        return lambda pb, st, d0: segregated_step(pb, st, d0, iterations=settings.iterations, cv=settings.cv,
                                                  relaxation=settings.relaxation)
    if m == "aitken":
        return lambda pb, st, d0: segregated_step(pb, st, d0, iterations=settings.max_iterations, cv=settings.cv,
                                                  relaxation=min(settings.relaxation, 0.5), aitken=True,
                                                  criterion="residual")
    if m == "iqnils":
        from .model_jacobian import StepPreconditioner
        from .quasi_newton import NestedIQNILS

        pre = StepPreconditioner() if settings.jacobian != "none" else None
        return NestedIQNILS(settings.cv, settings.max_iterations, settings.reuse, pre).solve_step
    if m in PETSC_METHODS:
        from .snes import SNESFixedPoint

        solver = SNESFixedPoint(m, settings.cv, settings.max_iterations, settings.petsc_options,
                                list(settings.petsc_args), jacobian=settings.jacobian)
        return solver.solve_step
    if m == "monolithic":
        from .monolithic import MonolithicSolver

        solver = MonolithicSolver(settings.cv, settings.max_iterations, settings.petsc_options,
                                  list(settings.petsc_args), inner=settings.inner, reuse=settings.reuse,
                                  jacobian=settings.jacobian)
        return solver.solve_step
    raise SolverError(f"coupling.method = {m!r}: unknown, allowed: {', '.join(METHODS)}")


@dataclass
class StepRecord:
    step: LoadStep
    outcome: StepOutcome
    G_calls: int
    fluid_marches: int
    cuts: int  # how many times this step was halved


def _predict(history: list[tuple[float, np.ndarray]], Pe: float, kind: str) -> np.ndarray:
    """Initial guess of a load step from the accepted states (Pe, d) before it."""
    (Pe1, d1) = history[-1]
    if kind == "linear" and len(history) >= 2 and history[-2][0] != Pe1:
        Pe0, d0 = history[-2]
        return d1 + (d1 - d0) * (Pe - Pe1) / (Pe1 - Pe0)
    return d1.copy()


def solve_ramp(problem: CoupledProblem, steps: list[LoadStep], settings: MethodSettings,
               progress=lambda msg: None, d_start: np.ndarray | None = None) -> list[StepRecord]:
    """Solve the load steps in order; returns one record per requested step."""
    solve = make_step_solver(settings)
    if settings.predictor == "auto":
        settings = replace(settings, predictor="constant" if settings.method == "segregated" else "linear")
    accept_unconverged = settings.method == "segregated"
    d_start = problem.rest(steps[0].P_ext) if d_start is None else d_start
    history: list[tuple[float, np.ndarray]] = [(0.0, d_start)]  # (Pe, accepted d); starts at rest
    records: list[StepRecord] = []
    for i, target in enumerate(steps):
        g0, m0 = problem.counters.snapshot()
        Ps_from = records[-1].step.Ps if records else target.Ps
        outcome, cuts = _solve_with_cuts(problem, target, Ps_from, solve, history, settings, accept_unconverged, i,
                                         records)
        history.append((target.Pe, outcome.d))
        g1, m1 = problem.counters.snapshot()
        records.append(StepRecord(target, outcome, g1 - g0, m1 - m0, cuts))
        progress(f"step {i + 1}/{len(steps)}: Pe = {target.Pe:7.1f} Pa, {outcome.iterations} it, "
                 f"max|R| = {outcome.residual:.2e} m, {m1 - m0} marches, {outcome.reason}")
    return records


def _solve_predicted(problem, step: LoadStep, solve, history, predictor: str) -> StepOutcome:
    """Solve a (sub-)step from the predicted state; if an extrapolated prediction lands where the
    flow cannot be solved (a soft wall: the linear extrapolation overshoots the constriction),
    solve it again from the last accepted state before the step is cut."""
    try:
        return solve(problem, step, _predict(history, step.Pe, predictor))
    except GapClosedError:
        raise
    except SolverError:
        if predictor == "constant" or len(history) < 2:
            raise
        problem.counters.predictor_fallbacks += 1
        return solve(problem, step, _predict(history, step.Pe, "constant"))


def _solve_with_cuts(problem, target: LoadStep, Ps_from: float, solve, history, settings, accept_unconverged,
                     index, records):
    """Solve one load step, halving the increment from the last accepted state when it fails."""
    Pe_from = history[-1][0]
    cuts = 0
    failures: list[str] = []
    while True:
        # sub-steps from Pe_from to target.Pe, 2**cuts of them
        n_sub = 2**cuts
        sub_hist = list(history)
        try:
            for j in range(1, n_sub + 1):
                Pe_j = Pe_from + (target.Pe - Pe_from) * j / n_sub
                t = j / n_sub
                sub = target if j == n_sub else LoadStep(Pe=Pe_j, Ps=Ps_from + t * (target.Ps - Ps_from),
                                                          P_ext=target.P_ext)
                outcome = _solve_predicted(problem, sub, solve, sub_hist, settings.predictor)
                problem.check_closure(outcome.d)
                if not outcome.converged and not accept_unconverged:
                    raise SolverError(outcome.reason, reason=outcome.reason, history=outcome.history)
                sub_hist.append((sub.Pe, outcome.d))
            return outcome, cuts
        except SolverError as exc:  # GapClosedError is a SolverError too
            failures.append(f"{'closure' if isinstance(exc, GapClosedError) else 'no convergence'} with "
                            f"{n_sub} sub-step(s): {exc}")
            if cuts >= settings.max_cuts or target.Pe == Pe_from:  # (no increment left to cut)
                label = "gap closed" if isinstance(exc, GapClosedError) else "did not converge"
                raise SolverError(
                    f"load step {index + 1} (Pe = {target.Pe:g} Pa) {label} after {cuts} cut(s) of the load "
                    f"step; " + " | ".join(failures),
                    reason=getattr(exc, "reason", "") or str(exc), history=getattr(exc, "history", []),
                    partial=records) from exc
            cuts += 1



# ----------------------------------------------------------------------------------------------
# Scene level
# ----------------------------------------------------------------------------------------------
def settings_of(scene, petsc_args=()) -> MethodSettings:
    c = scene.coupling
    return MethodSettings(method=c.method, cv=c.cv, iterations=c.iterations, max_iterations=c.max_iterations,
                          relaxation=c.relaxation, predictor=c.predictor, max_cuts=c.max_cuts,
                          petsc_options=dict(c.petsc_options), petsc_args=tuple(petsc_args), reuse=c.reuse,
                          inner=c.inner, jacobian=c.jacobian)


def build_coupled(scene):
    """Flow model, slices, stations, FE wall and the coupled problem of a scene."""
    from ..build import build_fe_wall, build_flow_model
    from ..geometry import make_slices, undeformed_gap

    g = scene.geometry
    flow = build_flow_model(scene)
    slices = make_slices(g.duct_width, g.slices)
    x = flow.stations(g.x_in, g.x_out)
    h0 = undeformed_gap(scene, x)
    wall = build_fe_wall(scene, x, h0, slices)
    return CoupledProblem(flow, wall, x, h_floor=1e-3 * float(h0.min())), slices


def step_results(problem: CoupledProblem, slices, records: list[StepRecord], x_c16: float) -> list[dict]:
    from ..quantities import step_record

    out = []
    for rec in records:
        o = rec.outcome
        h = problem.wall.gap(o.d, check=False)
        r = step_record(rec.step.Pe, rec.step.Ps, o.flow, problem.x, h, slices, x_c16)
        z_area, hc_area = profile = problem.wall.constriction_profile(o.d)
        r.update(A_c=problem.wall.area(o.d, profile),
                 A_c_slices=r["A_c"], h_c_area=hc_area.tolist(), z_area=z_area.tolist(),
                 iterations=o.iterations, fluid_marches=rec.fluid_marches, G_calls=rec.G_calls,
                 residual=o.residual, converged=o.converged, reason=o.reason, residual_history=o.history,
                 load_cuts=rec.cuts)
        out.append(r)
    return out


def run_coupled(scene, progress=lambda m: None, petsc_args=()) -> dict:
    """Solve a scene with an elastic wall over its load ramp; the results dict of ``monolithic-fsi run``."""
    import time

    t0 = time.perf_counter()
    g = scene.geometry
    problem, slices = build_coupled(scene)
    progress(f"built: {scene.flow.model} flow on {problem.x.size} stations x {slices.count} slices, "
             f"{scene.wall.element} wall with {problem.wall.size} interface DOFs "
             f"({time.perf_counter() - t0:.2f} s)")
    steps = [LoadStep(Pe, scene.outlet_pressure(Pe), scene.loading.P_ext) for Pe in scene.ramp()]
    settings = settings_of(scene, petsc_args)
    try:
        records = solve_ramp(problem, steps, settings, progress)
    except SolverError as exc:
        done = exc.partial or []
        exc.partial = _results(scene, problem, slices, done, settings, t0, complete=False)
        raise
    return _results(scene, problem, slices, records, settings, t0, complete=True)


def _results(scene, problem, slices, records, settings, t0, complete: bool) -> dict:
    import time

    steps = step_results(problem, slices, records, scene.geometry.x_c16)
    from ..scene import fidelity_warnings

    res = {"scene": scene.name, "method": settings.method, "flow_model": problem.flow.name,
           "complete": complete, "warnings": fidelity_warnings(scene), "steps": steps,
           "totals": {"method": settings.method, "fluid_marches": problem.counters.fluid_marches,
                      "G_calls": problem.counters.G_calls, "structure_solves": problem.wall.structure_solves,
                      "monolithic_fallbacks": problem.counters.monolithic_fallbacks,
                      "predictor_fallbacks": problem.counters.predictor_fallbacks,
                      "iterations": sum(s["iterations"] for s in steps),
                      "wall_time_s": time.perf_counter() - t0}}
    if records and hasattr(problem.wall, "full_displacement"):
        last = records[-1]
        from ..io import atomic_write_files

        u = problem.wall.full_displacement(last.step.P_ext, last.outcome.flow.p)
        res["_wall_writer"] = lambda path: atomic_write_files(path, lambda tmp: problem.wall.model.write_fields(tmp, u))
    return res
