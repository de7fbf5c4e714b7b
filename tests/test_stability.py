"""Numerical stability at the extremes: every coupling method on every extreme case, each with its
stated outcome.

Every (case, method) states what must happen (``EXPECT``):

* ``Converges()``: the ramp converges, the result passes the physical checks (``check_physics``),
  and at every load step A_c agrees with the case's tight solution (its reference method at
  cv / 100; at cv itself, from another method, where no method reaches cv / 100: Case) within what
  the step's own residual allows: the error of an accepted state d with
  residual R = d - G(d) is d - d* = (I - G')^-1 R, so |dA_c| <= W (max|R| + max|R_ref|) / (1 - rho)
  with rho = LOOP_GAIN bounding the loop gain of the coupling (its spectral radius; measured 0.41
  on the default replica and 0.67 on a soft wall, docs/coupling.md). For every method but the
  paper's scheme max|R| < cv; the paper's scheme reports the residual of the state it accepts.
* ``Stops(step, kind, reason)``: a SolverError whose message names the load step ``step``, says
  "gap closed" or "did not converge" (``kind``), and whose reason contains ``reason`` (PETSc's
  converged reason, the flow solver's, or the progress test's "stagnated" / "diverged",
  coupling/criteria.py); the steps solved before it are finite. A stagnation is the right verdict
  where a method's max |R| cannot fall below cv: a Picard-like iteration whose loop gain nears 1
  (the flow limiting at the throat), a quasi-Newton cycle, or a map whose noise there is about cv.
* ``Rejected(key)``: an InputError naming ``key`` before anything is computed.
* ``Sensitive(step)``: the few pairs measured to flip between converging and stopping when the
  replica's gap is summed in another order (a 1-ulp change): at Pe = +-3000 Pa the flow solver's
  automatic fallback re-marches a slice with a stronger Peclet limiter on some iterates (another
  discretization), the fixed-point map jumps by about 3e-5 m, and whether a method reaches
  cv = 1e-6 m is decided by round-off. Either outcome is accepted, each clean: converged with the
  physical checks and, where a reference method converged too, its agreement; or stopped at load
  step ``step`` (docs/stability.md).
* ``Case.known_bug``: pairs whose stated outcome is the right one but not yet the package's (a
  strict xfail, reported; it fails once the package is mended, to drop the mark).

Never NaN, never a hang: no wall clock is used; every loop is bounded (coupling.max_iterations,
coupling.max_cuts, the flow solvers' own caps). Any other exception escaping the solver fails.

The base of every case is the default replica on a coarse RNSP grid (80 x 30, clustered), 3
slices, 4 load steps, the default Q2-Q1 wall (15 x 10 x 1); each case changes one thing. The fast
set (the default run) is a few (case, method) pairs per case; the slow set (``-m slow``) is every
other pair. ``python tests/test_stability.py [case ...]`` prints the outcome table of
docs/stability.md.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from monolithic_fsi.case.build import build
from monolithic_fsi.coupling.ramp import solve_ramp
from monolithic_fsi.coupling.registry import method_names
from monolithic_fsi.foundation.errors import GapClosedError, InputError, SolverError
from monolithic_fsi.case.results import step_results
from monolithic_fsi.scene import load_scene

METHODS = method_names()
BASE = ["flow.nx=80", "flow.ny=30", "geometry.slices=3", "loading.steps=4", "coupling.max_iterations=60",
        "coupling.jacobian='none'"]  # every method as itself (its model Jacobian is a method spec of compare)
SUCTION_BP = "flow.model='bernoulli_poiseuille'"
LOOP_GAIN = 0.9  # bound of the loop gain's spectral radius on these cases (see the module docstring)
# the tight solution: cv / REF_FACTOR = 1e-8 m, above the noise of the fixed-point map that the flux
# root find's tolerance (flow.tol = 1e-6 of the drop) leaves, about 1e-9 m on the replica
REF_FACTOR = 100.0


@dataclass(frozen=True)
class Converges:
    def __str__(self):
        return "converges"


@dataclass(frozen=True)
class Stops:
    step: int | tuple[int, ...]  # the load step named (one of them, where measured to depend on round-off)
    kind: str | tuple[str, ...]  # "gap closed" or "did not converge" (or either, likewise)
    reason: str | tuple[str, ...] = ""  # contained in the error's reason (one of them, likewise)

    def steps(self) -> tuple[int, ...]:
        return _tuple(self.step)

    def kinds(self) -> tuple[str, ...]:
        return _tuple(self.kind)

    def reasons(self) -> tuple[str, ...]:
        return tuple(r for r in _tuple(self.reason) if r)

    def __str__(self):
        return (f"stops at step {' or '.join(map(str, self.steps()))}: {' or '.join(self.kinds())}"
                + (f" ({' or '.join(self.reasons())})" if self.reasons() else ""))


def _tuple(x) -> tuple:
    return x if isinstance(x, tuple) else (x,)


@dataclass(frozen=True)
class Sensitive:
    """A pair measured to flip between converging and stopping under a round-off perturbation (the
    replica gap summed in another order, 1 ulp): either is accepted, and each must be clean. It
    converges (passing the physical checks) or stops at load step ``step`` (one of them, where the
    stop was measured at more than one)."""

    step: int | tuple[int, ...]

    def steps(self) -> tuple[int, ...]:
        return _tuple(self.step)

    def __str__(self):
        return f"converges or stops at step {' or '.join(map(str, self.steps()))} (round-off sensitive)"


@dataclass(frozen=True)
class Rejected:
    key: str

    def __str__(self):
        return f"rejected ({self.key})"


OK = Converges()
CLOSED_AT_REST = Stops(1, "gap closed", "gap closed")


@dataclass(frozen=True)
class Case:
    """One extreme case: its overrides of BASE and the stated outcome of every method.

    The tight solution of a case that converges is that of the first method of ``reference``
    that converges at cv / ``ref_factor`` (the later ones stand in where an earlier one is round-off
    sensitive). At ref_factor = 1 a method is never its own reference (the same ramp at the same
    tolerance would agree with itself by construction): it is checked against the next one.

    ``known_bug``: method -> what is wrong, for pairs whose stated (right) outcome the package does
    not give yet: a strict xfail, so that the test says so when the package is mended."""

    overrides: tuple[str, ...]
    expect: dict  # method -> outcome; "*": every other method
    fast: tuple[str, ...] = ()  # the methods of the fast set
    reference: str | tuple[str, ...] = "anderson"  # the methods of the tight solution (cases that converge)
    ref_factor: float = REF_FACTOR  # its cv is coupling.cv / ref_factor
    known_bug: dict = field(default_factory=dict)

    def outcome(self, method: str):
        return self.expect.get(method, self.expect["*"])

    def references(self, method: str) -> tuple[str, ...]:
        """The reference methods for checking ``method``, in order of preference."""
        return tuple(r for r in _tuple(self.reference) if not (r == method and self.ref_factor == 1))


def _c(overrides, expect, fast=(), reference="anderson", ref_factor=REF_FACTOR, known_bug=None):
    return Case(tuple(overrides), expect if isinstance(expect, dict) else {"*": expect}, tuple(fast), reference,
                ref_factor, dict(known_bug or {}))


DNC = "did not converge"
CLOSED = "gap closed"
# the progress test's verdict (criteria.ProgressTest): max |R| not below half its smallest within
# coupling.stagnation_window iterations; a SNES reports it as DIVERGED_USER (stagnated: ...)
STAGNATED = "stagnated"
# the cases that close the gap are those of the wall without an obstacle, whose closing state is a
# failed step (the wall on the plate makes it a result: tests/test_closure.py, docs/closure.md)
NO_CONTACT = "wall.contact='none'"
CASES: dict[str, Case] = {
    "Pe = 0 exactly (1 step)": _c(["loading.Pe_max=0", "loading.steps=1"], OK, ("segregated", "iqnils")),
    "Pe = 0 exactly (ramp of 3 equal steps)": _c(["loading.Pe_max=0", "loading.steps=3"], OK, ("iqnils",)),
    "Pe to 3000 Pa": _c(["loading.Pe_max=3000", "loading.steps=6"], {
        # newtonls: stopped at step 6 on one machine, converged on another (the same code): round-off
        "*": OK, "newtonls": Sensitive(6),
        # nonlinear Richardson (Picard's iteration with a line search) cycles on the map's jumps (~3e-5 m,
        # below): its max |R| swings between 7e-6 and 1e-4 m every 6-7 iterations, never near cv =
        # 1e-6 m, so a stagnation is the right verdict (it spent the 60-iteration cap before the
        # progress test)
        "nrichardson": Stops(6, DNC, STAGNATED),
        "newtontr": Stops(6, DNC, "DIVERGED_TR_DELTA"), "iqnils": Sensitive(6), "anderson": Sensitive(6),
        "qn": Sensitive(6), "monolithic": Sensitive(6)},
        # no method reaches cv / 100 at Pe = 3000 Pa (the map jumps by ~3e-5 m there; Aitken at cv / 100
        # stagnates at 6e-6 m): the reference is Aitken's solution at cv itself (ngmres's for Aitken), and
        # the bound uses both residuals
        reference=("aitken", "ngmres"), ref_factor=1.0),
    "Pe < Ps (Ps = 500, Pe 0-200: reversed flow)": _c(
        ["loading.outlet='constant'", "loading.Ps=500", "loading.Pe_max=200"], OK, ("segregated", "iqnils")),
    "Pe = Ps = 300 (no flow)": _c(
        ["loading.outlet='constant'", "loading.Ps=300", "loading.Pe_max=300", "loading.steps=1"], OK, ("iqnils",)),
    # suction at the inlet: the throat narrows to A_c ~ 1.0e-5 m^2 and the flux saturates at about
    # -5.4e-4 m^3/s (flow limitation); near -1800 and -2400 Pa the map is noisy at about cv (the
    # methods at cv / 100 all stagnate at -1800 Pa, at 4e-7 m and above), so round-off decides there
    "Pe = -3000 Pa (reversed, Ps = 0)": _c(
        ["loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-3000", "loading.steps=6"], {
            "*": Stops(4, DNC),
            # the paper's scheme runs through, accepting load steps 2-6 at its it = 6 cap as the paper does
            # (their max |R| 2e-6 m at -600 Pa, 2.6e-4 to 4.6e-4 m beyond): its states are not solutions
            # (A_c at -1200 Pa 9 % below the converged methods'), and the check holds it to the bound of
            # its own residual; it stopped before where one iterate's flow solve failed in RNSP's line search
            "segregated": OK,
            # Aitken's relaxed Picard: max |R| wanders between 4e-6 and 1.5e-5 m at -1800 Pa (the noise)
            "aitken": Stops(4, DNC, STAGNATED),
            # Picard with a line search where the throat limits the flow: max |R| falls by about 7 % an
            # iteration at best (from 1.2e-4 to 4.5e-5 m over the last halving's 25 iterations)
            "nrichardson": Stops(3, DNC, STAGNATED),
            "ngmres": Stops(5, DNC, STAGNATED),
            # L-BFGS in a cycle: its max |R| repeats with a period of 6 iterations (1.1e-4 to 5.6e-4 m)
            "qn": Stops(4, DNC, STAGNATED),
            # converged (with 3-4 halvings) in three runs, stopped at step 5 (DIVERGED_LINE_SEARCH) in six
            # later ones, after edits of the wall's code meant to change round-off only: sensitive as well
            "newtonls": Sensitive(5),
            # the trust region cannot reduce a residual held at the map's noise (7.9e-6 m at -1800 Pa):
            # its radius collapses, or the progress test sees the stagnation first (round-off decides)
            "newtontr": Stops(4, DNC, ("DIVERGED_TR_DELTA", STAGNATED)),
            # converged, or stopped at step 4 (before the fail-fast changes) or 5 (iqnils and monolithic
            # with the replica gap summed in one order or the other)
            "iqnils": Sensitive((4, 5)), "anderson": Sensitive((4, 5)), "monolithic": Sensitive((4, 5))},
        # no method reaches cv / 100 (above): the reference is a converged solution at cv, the first of
        # these that converges (each round-off sensitive; anderson converged in every run measured)
        reference=("anderson", "iqnils", "newtonls", "monolithic"), ref_factor=1.0),
    "P_ext = 0": _c(["loading.P_ext=0"], OK),
    "P_ext = 1000 Pa": _c(["loading.P_ext=1000"], OK, ("iqnils",)),
    "h_c0 = 0.1 mm (P_ext = 300)": _c(["geometry.h_c0=1e-4", NO_CONTACT], CLOSED_AT_REST, ("iqnils",)),
    "h_c0 = 0.1 mm, P_ext = 0": _c(["geometry.h_c0=1e-4", "loading.P_ext=0"], {
        "*": OK, "nrichardson": Stops(2, DNC, "DIVERGED_MAX_IT")}),
    "E = 0.1 x default": _c(["wall.E=1.68e5", NO_CONTACT], CLOSED_AT_REST, ("iqnils",)),
    # (qn converges, in 48-58 iterations over the ramp, where it stopped at load step 2 with
    # DIVERGED_MAX_IT before the fail-fast changes; held, as every pair, to anderson's tight solution)
    "E = 0.1 x default, P_ext = 0": _c(["wall.E=1.68e5", "loading.P_ext=0"], {
        "*": OK, "newtonls": Stops((2, 4), DNC, "DIVERGED_LINE_SEARCH")}),
    "E = 10 x default": _c(["wall.E=1.68e7"], OK, ("iqnils",)),
    "nu = 0.4999": _c(["wall.nu=0.4999"], OK, ("iqnils",)),
    "nu = 0.4999, hex1 (locking)": _c(["wall.nu=0.4999", "wall.element='hex1'"], OK),
    "nu = 0.5 exactly, q2q1": _c(["wall.nu=0.5"], OK),
    "closed at rest (E/4, P_ext = 700)": _c(
        ["wall.E=4.2e5", "loading.P_ext=700", "loading.Pe_max=1500", "loading.steps=6", NO_CONTACT], CLOSED_AT_REST,
        ("segregated",)),
    "near closure under suction, Bernoulli-Poiseuille (E/2, Pe 0 to -1500, Ps = 0)": _c(
        [SUCTION_BP, "wall.E=8.4e5", "loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-1500",
         "loading.steps=6", NO_CONTACT], {
            # nrichardson and qn: max |R| of their solves at -600 Pa (and its halves) stays at 1e-5 to 5e-4 m,
            # while iqnils solves -600 Pa with the gap open (A_c = 1.0e-5 m^2): a stagnation, not a closure
            "*": Stops(4, CLOSED, "gap closed"), "nrichardson": Stops(3, DNC, STAGNATED),
            "qn": Stops(3, DNC, STAGNATED)}, ("iqnils",)),
    "near closure under suction, RNSP (E/2, Pe 0 to -1500, Ps = 0)": _c(
        ["wall.E=8.4e5", "loading.outlet='constant'", "loading.Ps=0", "loading.Pe_max=-1500", "loading.steps=6",
         NO_CONTACT], {
            # nrichardson: every solve of load step 3 (-600 Pa and its halves down to -337.5 Pa) stagnates,
            # at 1e-4 to 5e-4 m, where the converging methods solve -600 Pa with the gap open
            "*": Stops(4, CLOSED, "gap closed"), "nrichardson": Stops(3, DNC, STAGNATED),
            # qn: closed at step 3 on one machine, at step 4 on another (the same code): round-off; a
            # stagnated solve whose last iterate is below the floor is a stagnation, not a closure (the ramp
            # checks the convergence first), so at step 4 it may stop as stagnated
            "qn": Stops((3, 4), (CLOSED, DNC), ("gap closed", STAGNATED)), "ngmres": Stops(4, (CLOSED, DNC))}),
    "1 slice": _c(["geometry.slices=1"], OK, ("iqnils",)),
    "20 slices": _c(["geometry.slices=20"], OK),
    "coarsest grid (3 x 8)": _c(["flow.nx=3", "flow.ny=8"], OK, ("iqnils",)),
    "grid ny below the RNSP minimum (ny = 3)": _c(["flow.ny=3"], Rejected("flow.ny"), ("iqnils",)),
    "fine grid (400 x 200)": _c(["flow.nx=400", "flow.ny=200", "geometry.slices=1"], OK),
    "finest grid (2000 x 1000, uniform)": _c(
        ["flow.nx=2000", "flow.ny=1000", "flow.x_cluster=0", "flow.y_cluster=0", "geometry.slices=1",
         "loading.steps=2"], OK),
    "very coarse wall (1 x 1 x 1 hex1, no free node: rejected)": _c(
        ["wall.element='hex1'", "wall.n_circ=1", "wall.n_axial=1"], Rejected("wall.n_circ"), ("iqnils",)),
    "very coarse wall (2 x 2 x 1 hex1)": _c(["wall.element='hex1'", "wall.n_circ=2", "wall.n_axial=2"], OK,
                                            ("iqnils",)),
    "very coarse wall (1 x 1 x 1 q2q1)": _c(["wall.n_circ=1", "wall.n_axial=1"], OK),
    "1 load step (0 -> 800 Pa)": _c(["loading.steps=1"], OK, ("segregated",)),
    "50 load steps": _c(["loading.steps=50"], OK),
}


# ---- running one case ---------------------------------------------------------------------------
_BUILT: dict[str, tuple] = {}
_REFERENCE: dict[tuple[str, str], list | None] = {}  # (case, reference method) -> its steps (None: it failed)


def build_case(name: str):
    """(scene, problem, slices, load steps) of a case; the wall is factorized once per case."""
    if name not in _BUILT:
        scene = load_scene(None, BASE + list(CASES[name].overrides))
        models = build(scene)
        _BUILT[name] = (scene, models.problem, models.slices, scene.load_steps())
    return _BUILT[name]


def run_case(name: str, method: str, cv_factor: float = 1.0) -> dict:
    """Solve a case with one method (from a cold start). {'status': 'ok' | 'solver error' | 'input error' |
    'crash', ...}."""
    t0 = time.perf_counter()
    try:
        scene, problem, slices, steps = build_case(name)
    except InputError as exc:
        return {"status": "input error", "error": exc, "time": time.perf_counter() - t0}
    settings = replace(scene.coupling, method=method, cv=scene.coupling.cv / cv_factor,
                       max_iterations=scene.coupling.max_iterations if cv_factor == 1 else 200)
    pb = problem.fresh()
    try:
        records = solve_ramp(pb, steps, settings)
    except SolverError as exc:
        return {"status": "solver error", "error": exc, "time": time.perf_counter() - t0,
                "marches": pb.counters.fluid_marches,
                "partial": step_results(pb, slices, exc.partial or [], scene.geometry.x_c16)}
    except Exception as exc:  # anything else escaping the solver is a bug (wrong error type)
        return {"status": "crash", "error": exc, "time": time.perf_counter() - t0,
                "marches": pb.counters.fluid_marches}
    return {"status": "ok", "steps": step_results(pb, slices, records, scene.geometry.x_c16), "scene": scene,
            "cv": settings.cv, "time": time.perf_counter() - t0, "marches": pb.counters.fluid_marches,
            "cuts": sum(r.cuts for r in records)}


def reference(name: str, method: str) -> tuple[str, list] | None:
    """The tight solution to check ``method`` against on a case that converges: (the reference
    method, its steps), the first of the case's references that converges at cv / ref_factor
    (Case.references); None when none does (the case is then not one that converges)."""
    case = CASES[name]
    for ref in case.references(method):
        if (name, ref) not in _REFERENCE:
            out = run_case(name, ref, cv_factor=case.ref_factor)
            _REFERENCE[name, ref] = out["steps"] if out["status"] == "ok" else None
        if _REFERENCE[name, ref] is not None:
            return ref, _REFERENCE[name, ref]
    return None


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
    """Violations of the physical checks of a converged ramp (empty list: all pass).

    Every number finite; A_c >= 0 and h_c > 0; the flux has the sign of Pe - Ps (none when Pe =
    Ps); the throat pressure below the larger imposed pressure; along a constant-outlet ramp more
    drop gives more flux unless the constriction closes (flow limitation); every method but the
    paper's reports converged steps with max |R| < cv, the paper's scheme says so when it stops at
    its cap."""
    bad = []
    steps, cv = out["steps"], out["cv"]
    for i, s in enumerate(steps):
        tag = f"step {i + 1} (Pe = {s.Pe:g})"
        for key in ("Pe", "Ps", "Q", "P_c0", "P_c16", "A_c", "h_c", "residual"):
            if not _finite(getattr(s, key)):
                bad.append(f"{tag}: {key} not finite")
        if not s.A_c >= 0:
            bad.append(f"{tag}: A_c = {s.A_c} < 0")
        if not np.all(np.asarray(s.h_c) > 0):
            bad.append(f"{tag}: h_c <= 0")
        dP = s.Pe - s.Ps
        if dP == 0:
            if abs(s.Q) > 1e-12:
                bad.append(f"{tag}: Pe = Ps but Q = {s.Q:.3e}")
        elif np.sign(s.Q) != np.sign(dP):
            bad.append(f"{tag}: Q = {s.Q:.3e} has not the sign of Pe - Ps = {dP:g}")
        if s.P_c0 > max(s.Pe, s.Ps) + 1e-6 * (1 + abs(dP)):
            bad.append(f"{tag}: P_c0 = {s.P_c0:.2f} above max(Pe, Ps)")
        if method == "segregated":
            if not s.converged and "iteration" not in s.reason:
                bad.append(f"{tag}: segregated step unconverged without saying so ({s.reason!r})")
        else:
            if not s.converged:
                bad.append(f"{tag}: not converged ({s.reason})")
            if not s.residual <= cv * (1 + 1e-9):
                bad.append(f"{tag}: residual {s.residual:.2e} >= cv = {cv:.1e}")
    scene = out["scene"]
    if scene.loading.outlet == "constant" and len(steps) > 1:
        Pe = np.array([s.Pe for s in steps])
        Q = np.array([s.Q for s in steps])
        A = np.array([s.A_c for s in steps])
        if flux_falls_where_the_duct_does_not_close(Pe, Q, A):
            order = np.argsort(Pe)
            bad.append(f"Q not monotone in Pe where the duct does not close: Q = {Q[order].tolist()}, "
                       f"A_c = {A[order].tolist()}")
    return bad


def agreement(out: dict, ref: tuple[str, list] | None) -> list[str]:
    """Load steps where A_c differs from the tight solution by more than the residuals allow."""
    if ref is None:
        return ["the tight reference solution failed (every reference method)"]
    ref_method, ref_steps = ref
    W = out["scene"].geometry.duct_width
    cv = out["cv"]
    bad = []
    if len(ref_steps) != len(out["steps"]):
        bad.append(f"{len(out['steps'])} steps against the reference's {len(ref_steps)}")
    for i, (s, r) in enumerate(zip(out["steps"], ref_steps)):
        bound = W * (s.residual + r.residual + 1e-3 * cv) / (1 - LOOP_GAIN)
        if abs(s.A_c - r.A_c) > bound:
            bad.append(f"step {i + 1}: |dA_c| = {abs(s.A_c - r.A_c):.2e} m^2 > {bound:.2e} m^2 from {ref_method}'s "
                       f"(residual {s.residual:.1e} m)")
    return bad


def check_error(out: dict, expect: Stops) -> list[str]:
    """Violations of the expected, clear error."""
    exc = out["error"]
    msg = str(exc)
    bad = []
    if not any(f"load step {k} " in msg for k in expect.steps()):
        bad.append(f"expected load step {' or '.join(map(str, expect.steps()))}: {msg[:200]}")
    if not any(kind in msg for kind in expect.kinds()):
        bad.append(f"expected '{' or '.join(expect.kinds())}': {msg[:200]}")
    if not exc.reason:
        bad.append("the SolverError has no reason")
    elif expect.reasons() and not any(r in exc.reason or r in msg for r in expect.reasons()):
        bad.append(f"expected the reason '{' or '.join(expect.reasons())}', got {exc.reason!r}")
    if "nan" in msg.lower().split() or "nan" in exc.reason.lower().split():
        bad.append(f"NaN in the error: {msg[:200]}")
    for i, s in enumerate(out.get("partial") or []):  # steps solved before the failure are clean
        for key in ("Q", "P_c0", "A_c", "h_c"):
            if not _finite(getattr(s, key)):
                bad.append(f"partial step {i + 1}: {key} not finite")
    return bad


def sensitive_converged(name: str, method: str, out: dict) -> list[str]:
    """Violations of a round-off sensitive pair that converged: the physical checks, and the
    agreement with the case's reference where one of them converges (all of them may be round-off
    sensitive too: then there is no converged state to compare with)."""
    ref = reference(name, method)
    return check_physics(out, method) + (agreement(out, ref) if ref is not None else [])


def assert_case(name: str, method: str) -> dict:
    expect = CASES[name].outcome(method)
    out = run_case(name, method)
    assert out["status"] != "crash", (f"{name} / {method}: {type(out['error']).__name__} escaped the solver: "
                                      f"{out['error']}")
    if isinstance(expect, Rejected):
        assert out["status"] == "input error", f"{name}: expected an InputError, got {out['status']}"
        assert expect.key in str(out["error"]), str(out["error"])
        return out
    assert out["status"] != "input error", f"{name}: unexpected InputError {out.get('error')}"
    if isinstance(expect, Sensitive):  # either outcome, each clean
        bad = sensitive_converged(name, method, out) if out["status"] == "ok" else check_error(
            out, Stops(expect.steps(), DNC))
        assert not bad, f"{name} / {method}: " + "; ".join(bad)
    elif isinstance(expect, Converges):
        assert out["status"] == "ok", f"{name} / {method}: expected convergence, got: {str(out['error'])[:300]}"
        bad = check_physics(out, method) + agreement(out, reference(name, method))
        assert not bad, f"{name} / {method}: " + "; ".join(bad)
    else:
        assert out["status"] == "solver error", f"{name} / {method}: expected {expect}, but the ramp converged"
        bad = check_error(out, expect)
        assert not bad, f"{name} / {method}: " + "; ".join(bad)
    return out


# ---- the tests ----------------------------------------------------------------------------------
def _params():
    out = []
    for name, case in CASES.items():
        for m in METHODS:
            marks = [] if m in case.fast else [pytest.mark.slow]
            if m in case.known_bug:
                marks.append(pytest.mark.xfail(strict=True, raises=AssertionError, reason=case.known_bug[m]))
            out.append(pytest.param(name, m, marks=marks, id=f"{name}-{m}"))
    return out


@pytest.mark.parametrize("name,method", _params())
def test_case(name, method):
    assert_case(name, method)


def test_closure_names_the_load_step():
    """The near-closure choice: the run stops with a closure message naming the load step, and
    keeps the steps solved before it (the partial result that `run` writes)."""
    from monolithic_fsi.case.simulation import run_scene

    name = "near closure under suction, Bernoulli-Poiseuille (E/2, Pe 0 to -1500, Ps = 0)"
    scene = load_scene(None, BASE + list(CASES[name].overrides) + ["coupling.method='iqnils'", "coupling.max_cuts=1"])
    with pytest.raises(SolverError) as info:
        run_scene(scene)
    msg = str(info.value)
    assert "gap closed" in msg and "load step" in msg, msg
    assert "Pe = " in msg
    partial = info.value.partial
    assert partial.complete is False and 1 <= len(partial.steps) < scene.loading.steps
    for s in partial.steps:
        assert _finite([s.Q, s.P_c0, s.A_c]) and min(s.h_c) > 0


def test_bad_values_raise_input_error_naming_the_key():
    for ov, key in [(["wall.E=0"], "wall.E"), (["wall.nu=0.5", "wall.element='hex1'"], "wall.nu"),
                    (["loading.P_ext=-1"], "loading.P_ext"), (["loading.Pe_max=3001"], "loading.Pe_max"),
                    (["geometry.h_c0=0"], "geometry.h_c0"), (["loading.steps=0"], "loading.steps"),
                    (["wall.nu=nan"], "wall.nu"), (["coupling.method='picard'"], "coupling.method"),
                    (["coupling.method='segregated'", "coupling.jacobian='bernoulli'"], "coupling.jacobian")]:
        with pytest.raises(InputError) as info:
            scene = load_scene(None, ov)
            from monolithic_fsi.coupling.registry import make_solver

            make_solver(scene.coupling)
        assert key in str(info.value), (ov, str(info.value))


def test_bernoulli_solve_flux_with_fluxes_of_mixed_signs():
    from monolithic_fsi.fluid.bernoulli import Bernoulli

    x = np.linspace(-0.01, 0.01, 21)
    h = np.vstack([1e-3 + 10 * x**2] * 2)
    for viscous in (False, True):
        sol = Bernoulli(viscous=viscous).solve_flux(x, h, np.array([1e-4, -1e-4]), p_in=100.0)
        assert np.all(np.isfinite(sol.p)) and np.allclose(sol.p[:, 0], 100.0)


# ---- the outcome table of docs/stability.md -------------------------------------------------------
def outcome_cell(name: str, method: str, out: dict) -> str:
    expect = CASES[name].outcome(method)
    if out["status"] == "crash":
        return f"**BUG** {type(out['error']).__name__}: {str(out['error'])[:50]}"
    if out["status"] == "input error":
        return "InputError: " + str(out["error"]).split(":")[0][:40]
    if out["status"] == "ok":
        its = sum(s.iterations for s in out["steps"])
        unconv = sum(not s.converged for s in out["steps"])
        cell = f"ok {its} it, {out['marches']} m"
        if out["cuts"]:
            cell += f", {out['cuts']} cut"
        if unconv:
            cell += f" ({unconv} unconv.)"
        bad = (sensitive_converged(name, method, out) if isinstance(expect, Sensitive) else
               check_physics(out, method) + (agreement(out, reference(name, method)) if isinstance(expect, Converges)
                                             else []))
        bad += ["expected to stop"] if isinstance(expect, Stops) else []
    else:
        msg = str(out["error"])
        kind = "closure" if isinstance(out["error"], GapClosedError) or "gap closed" in msg else "no conv."
        step = msg.split(")")[0].replace("load step ", "step ").replace("(Pe = ", "Pe=")
        cell = f"{kind}: {step}); {out['error'].reason[:40]}" if msg.startswith("load step") else f"{kind}: {msg[:40]}"
        bad = (check_error(out, expect) if isinstance(expect, Stops) else
               check_error(out, Stops(expect.steps(), DNC)) if isinstance(expect, Sensitive) else
               ["expected to converge"])
    if bad:
        tag = "**KNOWN BUG**" if method in CASES[name].known_bug else "**UNEXPECTED**"
        cell = f"{tag} {cell} ({'; '.join(bad)[:80]})"
    return cell.replace("|", "\\|")  # (a Markdown table cell: "max|R|" in a reason)


def main(names: list[str]) -> None:
    names = names or list(CASES)
    print("| case | " + " | ".join(METHODS) + " |")
    print("|---|" + "---|" * len(METHODS))
    for name in names:
        cells, t = [], 0.0
        for m in METHODS:
            out = run_case(name, m)
            t += out["time"]
            cells.append(outcome_cell(name, m, out))
            if out["status"] == "input error":
                cells += [cells[-1]] * (len(METHODS) - 1)
                break
        print(f"| {name} | " + " | ".join(cells) + f" |  <!-- {t:.1f} s -->", flush=True)
        _BUILT.pop(name, None)
        for key in [k for k in _REFERENCE if k[0] == name]:
            del _REFERENCE[key]


if __name__ == "__main__":
    main(sys.argv[1:])
