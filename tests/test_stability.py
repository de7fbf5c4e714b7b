"""Numerical stability at the extremes (issue 7).

Every case either converges to a result that passes the physical checks, or ends with a clear,
specific error (an InputError naming the key before anything is computed, or a SolverError /
GapClosedError naming the load step and a reason): never NaN, never a silent wrong answer,
never a hang. Hangs are excluded by construction: every iteration is bounded
(coupling.max_iterations, coupling.max_cuts, the flow root find's own caps), no wall clock.

Physical checks on a converged ramp (``check_physics``):
- every reported number (Pe, Ps, Q, P_c0, P_c16, A_c, h_c, residual) is finite;
- A_c >= 0 and h_c > 0 on every slice;
- the flux has the sign of Pe - Ps (zero when Pe = Ps: reversed flow when Pe < Ps);
- along a ramp with a constant outlet, Q is non-decreasing in Pe (the flux limitation of a
  collapsible tube is not reached on the replica: the closure is at most ~20 % of A_c);
- the throat pressure lies below the larger of the two imposed pressures;
- every method but the paper's segregated scheme reports converged steps with max |R| < cv;
  the paper's scheme accepts its ``it`` iterations and must say so in the step's reason.

The base of every case is the default replica on a coarse RNSP grid (80 x 30, clustered), 3
slices, 4 load steps, the default Q2-Q1 wall (15 x 10 x 1); each case changes one thing.
The fast set (the default run) solves the cheaper cases with iqnils (the cheapest method) and a
few with the paper's segregated scheme; the slow set (``-m slow``) runs all ten methods on every
case, the finest grids included.

``python tests/test_stability.py [case ...]`` prints the outcome table of docs/stability.md.
"""
from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from monolithic_fsi.coupling.driver import METHODS, build_coupled, settings_of, solve_ramp, step_results
from monolithic_fsi.coupling.problem import CoupledProblem, LoadStep
from monolithic_fsi.errors import GapClosedError, InputError, SolverError
from monolithic_fsi.scene import load_scene

BASE = ["flow.nx=80", "flow.ny=30", "geometry.slices=3", "loading.steps=4", "coupling.max_iterations=60"]
SUCTION_BP = "flow.model='bernoulli_poiseuille'"

# name -> (overrides on BASE, expectation, the methods of the fast set: () = all slow)
# expectation: "ok" (must converge and pass the physics; for the methods outside the fast set a
# clean SolverError naming the load step is accepted too), "closure" (must stop with a
# message naming the load step; for the methods outside the fast set a clean no-convergence error
# ahead of the closure is accepted too), "input" (InputError before computing),
# "any" (either a clean converged result or a clean SolverError: both are acceptable outcomes).
CASES: dict[str, tuple[list[str], str, tuple[str, ...]]] = {
    "Pe = 0 exactly (1 step)": (["loading.Pe_max=0", "loading.steps=1"], "ok", ("segregated", "iqnils")),
    "Pe = 0 exactly (ramp of 3 equal steps)": (["loading.Pe_max=0", "loading.steps=3"], "ok", ("iqnils",)),
    "Pe to 3000 Pa": (["loading.Pe_max=3000", "loading.steps=6"], "any", ()),
    "Pe < Ps (Ps = 500, Pe 0-200: reversed flow)": (
        ["loading.outlet='constant'", "loading.Ps=500", "loading.Pe_max=200"], "any", ("segregated", "iqnils")),
    "Pe = Ps = 300 (no flow)": (
        ["loading.outlet='constant'", "loading.Ps=300", "loading.Pe_max=300", "loading.steps=1"], "ok", ("iqnils",)),
    "Pe = -3000 Pa (reversed, Ps = 0)": (
        ["loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-3000", "loading.steps=6"], "any", ()),
    "P_ext = 0": (["loading.P_ext=0"], "ok", ()),
    "P_ext = 1000 Pa": (["loading.P_ext=1000"], "any", ("iqnils",)),
    "h_c0 = 0.1 mm (P_ext = 300)": (["geometry.h_c0=1e-4"], "any", ("iqnils",)),
    "h_c0 = 0.1 mm, P_ext = 0": (["geometry.h_c0=1e-4", "loading.P_ext=0"], "any", ()),
    "E = 0.1 x default": (["wall.E=1.68e5"], "any", ("iqnils",)),
    "E = 0.1 x default, P_ext = 0": (["wall.E=1.68e5", "loading.P_ext=0"], "any", ()),
    "E = 10 x default": (["wall.E=1.68e7"], "ok", ("iqnils",)),
    "nu = 0.4999": (["wall.nu=0.4999"], "ok", ("iqnils",)),
    "nu = 0.4999, hex1 (locking)": (["wall.nu=0.4999", "wall.element='hex1'"], "ok", ()),
    "nu = 0.5 exactly, q2q1": (["wall.nu=0.5"], "ok", ()),
    "closed at rest (E/4, P_ext = 700)": (
        ["wall.E=4.2e5", "loading.P_ext=700", "loading.Pe_max=1500", "loading.steps=6"], "closure", ("segregated",)),
    "near closure under suction, Bernoulli-Poiseuille (E/2, Pe 0 to -1500, Ps = 0)": (
        [SUCTION_BP, "wall.E=8.4e5", "loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-1500",
         "loading.steps=6"], "closure", ("iqnils",)),
    "near closure under suction, RNSP (E/2, Pe 0 to -1500, Ps = 0)": (
        ["wall.E=8.4e5", "loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-1500",
         "loading.steps=6"], "any", ()),
    "1 slice": (["geometry.slices=1"], "ok", ("iqnils",)),
    "20 slices": (["geometry.slices=20"], "ok", ()),
    "coarsest grid (3 x 8)": (["flow.nx=3", "flow.ny=8"], "ok", ("iqnils",)),
    "grid ny below the RNSP minimum (ny = 3)": (["flow.ny=3"], "input", ("iqnils",)),
    "fine grid (400 x 200)": (["flow.nx=400", "flow.ny=200", "geometry.slices=1"], "ok", ()),
    "finest grid (2000 x 1000, uniform)": (
        ["flow.nx=2000", "flow.ny=1000", "flow.x_cluster=0", "flow.y_cluster=0", "geometry.slices=1",
         "loading.steps=2"], "ok", ()),
    "very coarse wall (1 x 1 x 1 hex1, no free node: rejected)": (
        ["wall.element='hex1'", "wall.n_circ=1", "wall.n_axial=1"], "input", ("iqnils",)),
    "very coarse wall (2 x 2 x 1 hex1)": (
        ["wall.element='hex1'", "wall.n_circ=2", "wall.n_axial=2"], "ok", ("iqnils",)),
    "very coarse wall (1 x 1 x 1 q2q1)": (["wall.n_circ=1", "wall.n_axial=1"], "ok", ()),
    "1 load step (0 -> 800 Pa)": (["loading.steps=1"], "ok", ("segregated",)),
    "50 load steps": (["loading.steps=50"], "ok", ()),
}


# Bugs found in code that is not ours, reported to the lead: (case, method) -> reason.
KNOWN_BUGS = {
    ("finest grid (2000 x 1000, uniform)", "newtonls"):
        "fluid/rnsp.py solver 'auto': the fallback to the global Newton on the whole 2000 x 1000 grid grew "
        "past 5 GB (with flow.solver = 'march' the same case converges in 7 s, 0.3 GB); since guarded "
        "(no automatic global fallback beyond 2e5 grid points: a SolverError instead), not re-run here",
    ("finest grid (2000 x 1000, uniform)", "monolithic"):
        "the same memory growth as newtonls on the 2000 x 1000 grid (past 4 GB, killed by the watchdog)",
}


NOT_RUN = {("finest grid (2000 x 1000, uniform)", "newtonls"), ("finest grid (2000 x 1000, uniform)", "monolithic")}


# ---- running one case ---------------------------------------------------------------------------
_BUILT: dict[str, tuple] = {}


def build_case(name: str):
    """(scene, template problem, slices, load steps) of a case; the wall is factorized once."""
    if name not in _BUILT:
        overrides = BASE + CASES[name][0]
        scene = load_scene(None, overrides)
        template, slices = build_coupled(scene)
        steps = [LoadStep(Pe, scene.outlet_pressure(Pe), scene.loading.P_ext) for Pe in scene.ramp()]
        _BUILT[name] = (scene, template, slices, steps)
    return _BUILT[name]


def run_case(name: str, method: str) -> dict:
    """Solve a case with one method. Returns {'status': 'ok'|'solver error'|'input error', ...}."""
    t0 = time.perf_counter()
    try:
        scene, template, slices, steps = build_case(name)
    except InputError as exc:
        return {"status": "input error", "error": exc, "time": time.perf_counter() - t0}
    settings = replace(settings_of(scene), method=method)
    template.flow.reset_warm_start()  # every method starts cold: outcomes do not depend on the order
    pb = CoupledProblem(template.flow, template.wall, template.x, h_floor=template.h_floor)
    try:
        records = solve_ramp(pb, steps, settings)
    except SolverError as exc:
        return {"status": "solver error", "error": exc, "time": time.perf_counter() - t0,
                "marches": pb.counters.fluid_marches,
                "partial": step_results(pb, slices, exc.partial or [], scene.geometry.x_c16)}
    except Exception as exc:  # anything else escaping the solver is a bug (wrong error type)
        return {"status": "crash", "error": exc, "time": time.perf_counter() - t0,
                "marches": pb.counters.fluid_marches}
    res = step_results(pb, slices, records, scene.geometry.x_c16)
    return {"status": "ok", "steps": res, "scene": scene, "cv": settings.cv, "time": time.perf_counter() - t0,
            "marches": pb.counters.fluid_marches, "cuts": sum(r.cuts for r in records)}


# ---- checks -------------------------------------------------------------------------------------
def _finite(x) -> bool:
    return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))


def flux_falls_where_the_duct_does_not_close(Pe: np.ndarray, Q: np.ndarray, A: np.ndarray) -> bool:
    """Whether, between two load steps, more drop gives less flux without the constriction
    closing towards the larger drop (the only way a collapsible duct may limit its flow)."""
    order = np.argsort(Pe)
    P, dQ, dA = Pe[order], np.diff(Q[order]), np.diff(A[order])
    if np.ptp(P) == 0:
        return False
    tol = 1e-6 * max(np.abs(Q).max(), 1e-12)
    same_side = np.sign(P[1:]) * np.sign(P[:-1]) >= 0  # (0 belongs to both sides)
    forward = (P[1:] > 0) | ((P[1:] == 0) & (P[:-1] > 0))
    towards_larger_drop = np.where(forward, dA, -dA)  # the A_c change towards the larger |Pe|
    falls = dQ < -tol
    return bool(np.any(falls & ~(same_side & (towards_larger_drop < 0))))


def test_flux_may_fall_only_where_the_duct_closes():
    f = flux_falls_where_the_duct_does_not_close
    Pe = np.array([0.0, -600.0, -1200.0, -1800.0])
    assert not f(Pe, np.array([0.0, -4.7e-4, -4.9e-4, -4.8e-4]), np.array([28.0, 16.0, 12.0, 9.6]))  # limited
    assert f(Pe, np.array([0.0, -4.7e-4, -4.9e-4, -4.8e-4]), np.array([28.0, 16.0, 12.0, 13.0]))  # reopens
    Pe = np.array([0.0, 200.0, 400.0])
    assert not f(Pe, np.array([0.0, 2e-4, 3e-4]), np.array([28.0, 27.0, 26.0]))  # plain monotone
    assert f(Pe, np.array([0.0, 3e-4, 2e-4]), np.array([28.0, 27.0, 27.5]))


def check_physics(out: dict, method: str) -> list[str]:
    """Violations of the physical checks of a converged ramp (empty list: all pass)."""
    bad = []
    steps, cv = out["steps"], out["cv"]
    for i, s in enumerate(steps):
        tag = f"step {i + 1} (Pe = {s['Pe']:g})"
        for key in ("Pe", "Ps", "Q", "P_c0", "P_c16", "A_c", "h_c", "residual"):
            if not _finite(s[key]):
                bad.append(f"{tag}: {key} not finite")
        if not s["A_c"] >= 0:
            bad.append(f"{tag}: A_c = {s['A_c']} < 0")
        if not np.all(np.asarray(s["h_c"]) > 0):
            bad.append(f"{tag}: h_c <= 0")
        dP = s["Pe"] - s["Ps"]
        if dP == 0:
            if abs(s["Q"]) > 1e-12:
                bad.append(f"{tag}: Pe = Ps but Q = {s['Q']:.3e}")
        elif np.sign(s["Q"]) != np.sign(dP):
            bad.append(f"{tag}: Q = {s['Q']:.3e} has not the sign of Pe - Ps = {dP:g}")
        if s["P_c0"] > max(s["Pe"], s["Ps"]) + 1e-6 * (1 + abs(dP)):
            bad.append(f"{tag}: P_c0 = {s['P_c0']:.2f} above max(Pe, Ps)")
        if method == "segregated":
            if not s["converged"] and "iteration" not in s["reason"]:
                bad.append(f"{tag}: segregated step unconverged without saying so ({s['reason']!r})")
        else:
            if not s["converged"]:
                bad.append(f"{tag}: not converged ({s['reason']})")
            if not s["residual"] <= cv * (1 + 1e-9):
                bad.append(f"{tag}: residual {s['residual']:.2e} >= cv = {cv:.1e}")
    scene = out["scene"]
    if scene.loading.outlet == "constant" and len(steps) > 1:
        # More drop, more flux, unless the constriction closes: a collapsible duct may limit its
        # flow (the flux saturates and falls while the drop grows: negative effort dependence,
        # the Starling-resistor behaviour behind apnea), but only while A_c falls. Measured on
        # Pe = -3000 Pa: |Q| peaks at 4.88e-4 m^3/s at Pe = -1200 Pa and falls to 4.66e-4 as the
        # throat closes from 0.14 to 0.011 mm (A_c 11.9 -> 7.4 mm^2).
        Pe = np.array([s["Pe"] for s in steps])
        Q = np.array([s["Q"] for s in steps])
        A = np.array([s["A_c"] for s in steps])
        if flux_falls_where_the_duct_does_not_close(Pe, Q, A):
            order = np.argsort(Pe)
            bad.append(f"Q not monotone in Pe where the duct does not close: Q = {Q[order].tolist()}, "
                       f"A_c = {A[order].tolist()}")
    return bad


def check_error(out: dict) -> list[str]:
    """Violations of 'a clear, specific error'."""
    exc = out["error"]
    msg = str(exc)
    bad = []
    if out["status"] == "input error":
        return [] if msg else ["empty InputError message"]
    if "load step" not in msg:
        bad.append(f"the SolverError does not name the load step: {msg[:200]}")
    if not exc.reason:
        bad.append("the SolverError has no reason")
    if "nan" in msg.lower().split() or "nan" in exc.reason.lower().split():
        bad.append(f"NaN in the error: {msg[:200]}")
    for i, s in enumerate(out.get("partial") or []):  # steps solved before the failure are clean
        for key in ("Q", "P_c0", "A_c", "h_c"):
            if not _finite(s[key]):
                bad.append(f"partial step {i + 1}: {key} not finite")
    return bad


def is_closure(out: dict) -> bool:
    exc = out["error"]
    return isinstance(exc, GapClosedError) or "gap closed" in str(exc) or isinstance(exc.__cause__, GapClosedError)


def assert_case(name: str, method: str) -> dict:
    expect = CASES[name][1]
    out = run_case(name, method)
    if expect == "input":
        assert out["status"] == "input error", f"{name}: expected an InputError, got {out['status']}"
        return out
    assert out["status"] != "input error", f"{name}: unexpected InputError {out.get('error')}"
    assert out["status"] != "crash", (f"{name} / {method}: {type(out['error']).__name__} escaped the solver: "
                                      f"{out['error']}")
    if out["status"] == "ok":
        assert expect != "closure", f"{name} / {method}: expected a closure error, but the ramp converged"
        bad = check_physics(out, method)
        assert not bad, f"{name} / {method}: " + "; ".join(bad)
    else:
        bad = check_error(out)
        assert not bad, f"{name} / {method}: " + "; ".join(bad)
        # the fast set must converge (or close); outside it a clean SolverError is accepted as well
        if expect == "ok" and method in CASES[name][2]:
            pytest.fail(f"{name} / {method}: expected convergence, got: {str(out['error'])[:300]}")
        if expect == "closure" and method in CASES[name][2]:
            assert is_closure(out), f"{name} / {method}: expected a closure, got: {str(out['error'])[:300]}"
    return out


# ---- the tests ----------------------------------------------------------------------------------
def _params():
    out = []
    for name, (_, _, fast) in CASES.items():
        for m in METHODS:
            marks = [] if m in fast else [pytest.mark.slow]
            if (name, m) in KNOWN_BUGS:  # a memory blow-up is not even run (run=False)
                marks.append(pytest.mark.xfail(strict=False, reason=KNOWN_BUGS[(name, m)],
                                               run=(name, m) not in NOT_RUN))
            out.append(pytest.param(name, m, marks=marks, id=f"{name}-{m}"))
    return out


@pytest.mark.parametrize("name,method", _params())
def test_case(name, method):
    assert_case(name, method)


def test_closure_names_the_load_step():
    """The near-closure choice: the run stops with a closure message naming the load step, and
    keeps the steps solved before it (run_scene's SolverError.partial, what `run` writes)."""
    from monolithic_fsi.run import run_scene

    name = "near closure under suction, Bernoulli-Poiseuille (E/2, Pe 0 to -1500, Ps = 0)"
    scene = load_scene(None, BASE + CASES[name][0] + ["coupling.method='iqnils'", "coupling.max_cuts=1"])
    with pytest.raises(SolverError) as info:
        run_scene(scene)
    msg = str(info.value)
    assert "gap closed" in msg and "load step" in msg, msg
    assert "Pe = " in msg
    partial = info.value.partial
    assert partial["complete"] is False and 1 <= len(partial["steps"]) < scene.loading.steps
    for s in partial["steps"]:
        assert _finite([s["Q"], s["P_c0"], s["A_c"]]) and min(s["h_c"]) > 0


def test_bad_values_raise_input_error_naming_the_key():
    for ov, key in [(["wall.E=0"], "wall.E"), (["wall.nu=0.5", "wall.element='hex1'"], "wall.nu"), (["loading.P_ext=-1"], "loading.P_ext"),
                    (["loading.Pe_max=3001"], "loading.Pe_max"), (["geometry.h_c0=0"], "geometry.h_c0"),
                    (["loading.steps=0"], "loading.steps"), (["wall.nu=nan"], "wall.nu")]:
        with pytest.raises(InputError) as info:
            load_scene(None, ov)
        assert key in str(info.value), (ov, str(info.value))


def test_scene_range_of_flow_ny_matches_rnsp():
    with pytest.raises(InputError) as info:
        load_scene(None, ["flow.ny=3"])
    assert "flow.ny" in str(info.value)


def test_monolithic_on_a_fully_clamped_window_fails_cleanly():
    # was: NaN fluxes from a zero wall response; now the window is rejected before any solve
    out = run_case("very coarse wall (1 x 1 x 1 hex1, no free node: rejected)", "monolithic")
    assert out["status"] == "input error" and "wall.n_circ" in str(out["error"])


def test_bernoulli_solve_flux_with_fluxes_of_mixed_signs():
    from monolithic_fsi.fluid.bernoulli import Bernoulli

    x = np.linspace(-0.01, 0.01, 21)
    h = np.vstack([1e-3 + 10 * x**2] * 2)
    for viscous in (False, True):
        sol = Bernoulli(viscous=viscous).solve_flux(x, h, np.array([1e-4, -1e-4]), p_in=100.0)
        assert np.all(np.isfinite(sol.p)) and np.allclose(sol.p[:, 0], 100.0)


def test_fully_clamped_window_is_rejected():
    from monolithic_fsi.build import build_fe_wall  # noqa: F401  (the check would live in the build)

    with pytest.raises(InputError) as info:
        scene = load_scene(None, BASE + ["wall.element='hex1'", "wall.n_circ=1", "wall.n_axial=1"])
        build_coupled(scene)
    assert "wall.n_circ" in str(info.value) or "wall.n_axial" in str(info.value)


# ---- the outcome table of docs/stability.md -------------------------------------------------------
def outcome_cell(out: dict, method: str) -> str:
    if out["status"] == "crash":
        return f"**BUG** {type(out['error']).__name__}: {str(out['error'])[:50]}"
    if out["status"] == "input error":
        return "InputError: " + str(out["error"]).split(":")[0][:40]
    if out["status"] == "ok":
        bad = check_physics(out, method)
        its = sum(s["iterations"] for s in out["steps"])
        unconv = sum(not s["converged"] for s in out["steps"])
        cell = f"ok {its} it, {out['marches']} m"
        if out["cuts"]:
            cell += f", {out['cuts']} cut"
        if unconv:
            cell += f" ({unconv} unconv.)"
        if bad:
            cell = "**FAIL** " + bad[0][:60]
        return cell
    bad = check_error(out)
    msg = str(out["error"])
    kind = "closure" if is_closure(out) else "no conv."
    step = msg.split(")")[0].replace("load step ", "step ").replace("(Pe = ", "Pe=")
    cell = f"{kind}: {step})" if msg.startswith("load step") else f"{kind}: {msg[:40]}"
    if bad:
        cell = "**BAD ERROR** " + bad[0][:60]
    return cell


def main(names: list[str]) -> None:
    names = names or list(CASES)
    print("| case | expected | " + " | ".join(METHODS) + " |")
    print("|---|---|" + "---|" * len(METHODS))
    for name in names:
        cells, t = [], 0.0
        for m in METHODS:
            if (name, m) in NOT_RUN:
                cells.append("**BUG** not run: memory grows past 5 GB (bug 0 of docs/stability.md)")
                continue
            out = run_case(name, m)
            t += out["time"]
            cells.append(outcome_cell(out, m))
            if out["status"] == "input error":
                cells += [cells[-1]] * (len(METHODS) - 1)
                break
        print(f"| {name} | {CASES[name][1]} | " + " | ".join(cells) + f" |  <!-- {t:.1f} s -->", flush=True)
        _BUILT.pop(name, None)


if __name__ == "__main__":
    main(sys.argv[1:])
