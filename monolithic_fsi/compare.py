"""``monolithic-fsi compare``: coupling methods (and slice counts) side by side on one scene.

The models of the scene are built once (one factorization of the wall) and every method solves
the same load ramp from the same start. Differences are measured against the tightest-tolerance
solution (``--ref-method`` at cv / ``--ref-factor``): the largest difference over the ramp of
A_c(Pe) and of P_c^0(Pe). Costs: iterations, fluid marches and G evaluations per load step and
in total, wall time (all methods in the same run, so ratios are meaningful).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .coupling.driver import MethodSettings, build_coupled, settings_of, solve_ramp, step_results
from .coupling.problem import CoupledProblem, LoadStep
from .errors import InputError, SolverError
from .io import atomic_write_csv, atomic_write_text

JACOBIANS = ("bernoulli",)
DEFAULT_METHODS = ("segregated,aitken,nrichardson,anderson,ngmres,qn,newtonls,newtontr,iqnils,monolithic,"
                   "monolithic:anderson,iqnils+bernoulli,anderson+bernoulli,monolithic+bernoulli,"
                   "monolithic:anderson+bernoulli")


@dataclass
class MethodRun:
    label: str
    steps: list[dict] | None  # None when the method failed
    wall_time_s: float
    fluid_marches: int
    G_calls: int
    error: str = ""

    @property
    def A_c(self) -> np.ndarray:
        return np.array([s["A_c"] for s in self.steps])

    @property
    def P_c0(self) -> np.ndarray:
        return np.array([s["P_c0"] for s in self.steps])


def fresh_problem(template: CoupledProblem) -> CoupledProblem:
    """Same flow model and wall (factor reused), new counters and no warm start: the flow model's
    memory of earlier solves is cleared too, so a method's count does not depend on the order."""
    template.flow.reset_warm_start()
    return CoupledProblem(template.flow, template.wall, template.x, h_floor=template.h_floor)


def run_method(template: CoupledProblem, slices, steps: list[LoadStep], settings: MethodSettings, label: str,
               x_c16: float, progress=lambda m: None) -> MethodRun:
    pb = fresh_problem(template)
    t0 = time.perf_counter()
    try:
        records = solve_ramp(pb, steps, settings)
    except SolverError as exc:
        return MethodRun(label, None, time.perf_counter() - t0, pb.counters.fluid_marches, pb.counters.G_calls,
                         error=f"{exc}".split(" | ")[0])
    dt = time.perf_counter() - t0
    run = MethodRun(label, step_results(pb, slices, records, x_c16), dt, pb.counters.fluid_marches,
                    pb.counters.G_calls)
    progress(f"{label}: {dt:.2f} s, {run.fluid_marches} marches, {run.G_calls} G calls")
    return run


def compare_methods(scene, methods: list[str], *, ref_method: str = "anderson", ref_factor: float = 1e3,
                    petsc_args=(), progress=lambda m: None) -> tuple[MethodRun, list[MethodRun]]:
    base = settings_of(scene, petsc_args)
    settings = [settings_for(base, m) for m in methods]  # a bad spec fails before any solve
    template, slices = build_coupled(scene)
    steps = [LoadStep(Pe, scene.outlet_pressure(Pe), scene.loading.P_ext) for Pe in scene.ramp()]
    ref_settings = replace(base, method=ref_method, cv=base.cv / ref_factor, max_iterations=max(base.max_iterations, 200))
    ref = run_method(template, slices, steps, ref_settings, f"reference ({ref_method}, cv/{ref_factor:g})",
                     scene.geometry.x_c16, progress)
    if ref.steps is None:
        raise SolverError(f"compare: the reference solve failed: {ref.error}", reason="reference failed")
    runs = [run_method(template, slices, steps, st, m, scene.geometry.x_c16, progress)
            for m, st in zip(methods, settings)]
    return ref, runs


def settings_for(base: MethodSettings, spec: str) -> MethodSettings:
    """The settings of a method spec: METHOD, METHOD+JACOBIAN for the method preconditioned by that
    model Jacobian (e.g. iqnils+bernoulli), and monolithic:INNER for the monolithic system solved by
    INNER (iqnils or a SNES type; e.g. monolithic:anderson+bernoulli)."""
    from .coupling.driver import METHODS, PETSC_METHODS

    name, _, jacobian = spec.partition("+")
    method, _, inner = name.partition(":")
    if inner and method != "monolithic":
        raise InputError(f"compare --methods: {spec!r}: only monolithic takes an inner solver (monolithic:INNER)")
    if inner and inner not in ("iqnils",) + PETSC_METHODS:
        raise InputError(f"compare --methods: {spec!r}: inner solver {inner!r} unknown; allowed: iqnils, "
                         f"{', '.join(PETSC_METHODS)}")
    if method not in METHODS:
        raise InputError(f"compare --methods: {method!r} is not a coupling method; allowed: {', '.join(METHODS)}")
    if jacobian and jacobian not in JACOBIANS:
        raise InputError(f"compare --methods: {spec!r}: model Jacobian {jacobian!r} unknown; allowed: "
                         f"{', '.join(JACOBIANS)}")
    if jacobian and method in ("segregated", "aitken"):
        raise InputError(f"compare --methods: {spec!r}: the {method} scheme takes no model Jacobian")
    return replace(base, method=method, jacobian=jacobian or base.jacobian, inner=inner or base.inner)


def compare_slices(scene, counts: list[int], progress=lambda m: None) -> list[MethodRun]:
    from .scene import with_values

    runs = []
    for n in counts:
        sc = with_values(scene, geometry={"slices": n})
        template, slices = build_coupled(sc)
        steps = [LoadStep(Pe, sc.outlet_pressure(Pe), sc.loading.P_ext) for Pe in sc.ramp()]
        runs.append(run_method(template, slices, steps, settings_of(sc), f"{n} slices", sc.geometry.x_c16, progress))
    return runs


# ---- tables ------------------------------------------------------------------------------------
COLUMNS = ["method", "converged steps", "iterations per step", "iterations", "fluid marches", "G calls",
           "wall time (s)", "final max|R| (m)", "max |dA_c| (mm^2)", "max |dP_c0| (Pa)"]


def table_rows(ref: MethodRun, runs: list[MethodRun]) -> list[list]:
    rows = []
    for r in runs:
        if r.steps is None:
            rows.append([r.label, "failed: " + r.error[:80], "", "", r.fluid_marches, r.G_calls, f"{r.wall_time_s:.2f}",
                         "", "", ""])
            continue
        its = [s["iterations"] for s in r.steps]
        rows.append([r.label, f"{sum(s['converged'] for s in r.steps)}/{len(r.steps)}", " ".join(map(str, its)),
                     sum(its), r.fluid_marches, r.G_calls, f"{r.wall_time_s:.2f}", f"{r.steps[-1]['residual']:.1e}",
                     f"{np.max(np.abs(r.A_c - ref.A_c)) * 1e6:.2e}", f"{np.max(np.abs(r.P_c0 - ref.P_c0)):.2e}"])
    return rows


def markdown(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def slice_rows(runs: list[MethodRun]) -> list[list]:
    finest = runs[-1]
    rows = []
    for r in runs:
        if r.steps is None:
            rows.append([r.label, "failed", "", "", "", ""])
            continue
        dA = np.abs(r.A_c - finest.A_c)
        dP = np.abs(r.P_c0 - finest.P_c0)
        rows.append([r.label, r.fluid_marches, f"{r.wall_time_s:.2f}", f"{dA.max() * 1e6:.3e}",
                     f"{100 * dA.max() / finest.A_c[0]:.3f}", f"{dP.max():.3e}"])
    return rows


SLICE_COLUMNS = ["slices", "fluid marches", "wall time (s)", "max |dA_c| vs finest (mm^2)",
                 "max |dA_c| / A_c(0) (%)", "max |dP_c0| vs finest (Pa)"]


def write_tables(out_dir: Path, name: str, header: list[str], rows: list[list]) -> list[Path]:
    return [atomic_write_text(out_dir / f"{name}.md", markdown(header, rows)),
            atomic_write_csv(out_dir / f"{name}.csv", header, rows)]
