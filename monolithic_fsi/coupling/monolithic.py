"""The monolithic variant: the slice fluxes join the displacement as unknowns of one system.

Unknowns X = [d, q~], q~ the slice fluxes in metres (below). One evaluation of the system costs
exactly one march per slice: the flow is solved for the given fluxes (no root find), which gives
the pressure p(x) of each slice and its outlet value p_out, generally not the imposed Ps.

The fixed-point map (a linearized nested solve). With S_k(x) = dp_k(x)/dq_k, the sensitivity of
slice k's pressure profile to its flux, measured once per load step by a forward difference:
    dq_k   = (Ps - p_out,k) / S_k(x_out)          the flux correction that would meet Ps;
    p*_k   = p_k + S_k dq_k                        the pressure with that correction, to first order;
    H(X)   = [displacement(P_ext, p*),  q + dq]      (the wall's: rest(P_ext) + response(p*) if linear).
The wall is thus loaded as if the flux had been corrected, which is, to first order in dq, what
the nested map G(d) of the segregated scheme does with its root find; H is then insensitive to
q to first order, and the quasi-Newton model only has to learn the wall-geometry coupling.
Without the correction (the wall loaded by p at the uncorrected flux) the model must also learn
the flux coupling, and every load step takes more iterations (measured: docs/coupling.md). At a
fixed point dq = 0, p* = p and d = G(d): the solution of the nested problem, whatever S is; S
only shapes the path. Measuring S at each step's start costs one march per slice; S reused from
an earlier step (rescaled by the inertial law dp/dq ~ q) saves that march but costs as much in
extra iterations, so S is measured (docs/coupling.md).

Residual R = X - H(X), judged by the same test as every method, max |R| < cv: the d part is the
displacement change of one more pass (with the corrected pressure, which is the segregated
scheme's quantity to first order); the flux part is scaled to metres, q~ = c q with
c = -s S(x_out) and s the largest wall displacement per pascal of uniform air pressure, so that
|R_q| = s |Ps - p_out| is the displacement the outlet mismatch would cause and dR_q/dq~ = 1 like
the identity part of dR_d/dd (unscaled, the Krylov solver of a Newton step sees a condition
number of ~1e3 and stalls).

Solved by our IQN-ILS (the default, secant information reused across load steps) or by any SNES
type on R (``inner`` or the PETSc option snes_type, which wins), optionally preconditioned by the
model Jacobian (model_jacobian.py; the flux then follows the geometry through the model's dq/dh).
The accepted flow reports p* and q + dq (the flux correction applied to first order); its shear
stresses and separation points are those of the march at q. A step without a drop is solved
exactly with no march; a step that breaks down (no flow for an iterate's fluxes) or needs more
than MONOLITHIC_BUDGET iterations (or whose residual history the guard stops: diverged,
stagnated) is solved again, nested, by IQN-ILS. The march budget (criteria.MarchBudget) is the
step's, the nested solve included: once spent, the step is given up.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..foundation.errors import GapClosedError, SolverError
from ..fluid.base import FlowSolution
from ..fluid.recovery import recovery_flow
from ..wall.capabilities import NewtonSystemWall
from .criteria import DIVERGENCE_FACTOR, MARCH_BUDGET, STAGNATION_WINDOW, BudgetExhausted, ResidualTest, StepGuard
from .iqnils import NestedIQNILS
from .model_jacobian import make_preconditioner
from .problem import CoupledProblem, LoadStep, StepOutcome
from .newton import NewtonBreakdown, WallFlowNewton
from .registry import INNER, InnerSolver, StepSolver, register
from .snes import SnesInner


@dataclass
class FluxSensitivity:
    """dp/dq of every slice's pressure profile, measured at the fluxes ``q`` (Pa s/m^2)."""

    S: np.ndarray  # (n_slices, nx)
    q: np.ndarray  # (n_slices,) fluxes of the measurement, m^2/s

    @property
    def outlet(self) -> np.ndarray:
        return self.S[:, -1]


def measure_sensitivity(problem: CoupledProblem, step: LoadStep, d: np.ndarray, q: np.ndarray,
                        base: FlowSolution, rel_step: float = 1e-4) -> FluxSensitivity:
    """Forward difference of the pressure profiles in q at (d, q); ``base`` is the flow there,
    so the measurement costs one extra march per slice."""
    dq = rel_step * np.maximum(np.abs(q), 1e-3 * max(float(np.max(np.abs(q))), 1e-6))
    dq = np.where(q < 0, -dq, dq)  # step away from q = 0
    S = (problem.solve_flow_flux(d, step, q + dq).p - base.p) / dq[:, None]
    outlet = S[:, -1]
    bad = ~(np.isfinite(outlet) & (outlet < 0))
    if np.any(bad):
        # the outlet pressure must fall as the flux grows; a slice where it does not (a march at
        # its limit) gets no profile correction and the largest outlet slope of the others
        good = outlet[~bad]
        S = np.where(bad[:, None], 0.0, S)
        S[bad, -1] = -np.abs(good).max() if good.size else -1.0
    return FluxSensitivity(S, q.copy())


def corrected_flow(sol: FlowSolution, sens: FluxSensitivity, Ps: float) -> tuple[FlowSolution, np.ndarray]:
    """(the flow with the first-order flux correction that meets Ps, the correction dq)."""
    dq = (Ps - sol.p[:, -1]) / sens.outlet
    return replace(sol, p=sol.p + sens.S * dq[:, None], q=sol.q + dq), dq


# Pressure recovery downstream of the throat assumed for the very first flux estimate of a ramp,
# before any flow is known: a value inside the range that RNSP's calibrated recovery takes on the
# replica over the paper's loads (measured: docs/coupling.md).
FIRST_RECOVERY = 0.3


# Iterations the monolithic system gets per load step before the step is solved nested instead:
# a few times what it needs on the replica (measured: docs/coupling.md); past them its marches
# exceed a whole nested IQN-ILS step (default scene: 75 marches against 45-66), so nested is the bet.
MONOLITHIC_BUDGET = 15


class _Breakdown(Exception):
    """The monolithic system cannot go on (no flow for an iterate's fluxes)."""


@register("monolithic", uses=("inner",))
class MonolithicSolver(StepSolver):
    """The slice fluxes as unknowns beside d, the system solved by the inner solver of
    ``coupling.inner`` (the INNER registry; the PETSc option snes_type, when given, names it and
    wins): IQN-ILS (the default), any SNES type, or "newton": the system that carries the wall's
    own equilibrium residual (newton.py; a wall that provides NewtonSystemWall)."""

    @dataclass(frozen=True)
    class Settings:
        cv: float = 1e-6
        max_iterations: int = 50
        inner: str = "iqnils"
        reuse: int = 1
        jacobian: str = "none"
        petsc_options: dict = field(default_factory=dict)
        divergence_factor: float = DIVERGENCE_FACTOR
        stagnation_window: int = STAGNATION_WINDOW
        march_budget: int = MARCH_BUDGET

    def __init__(self, settings):
        super().__init__(settings)
        options = dict(settings.petsc_options)
        method = options.pop("snes_type", None) or settings.inner
        self.cv, self.max_it = settings.cv, settings.max_iterations
        self.test = ResidualTest(settings.cv)
        self.budget = min(self.max_it, MONOLITHIC_BUDGET)
        self.guard = StepGuard.of(settings)  # the inner solvers' and the nested solve's, begun per step
        # an inner solver by name; a SNES type that is not a registered method (-snes_type) is a SNES
        build = INNER[method].factory if method in INNER else SnesInner
        self.inner: InnerSolver = build(mono=self, settings=settings, method=method, options=options)
        self._nested_solver = None
        self._scale: float | None = None
        self._dp_prev: float = 0.0
        self.jacobian = settings.jacobian
        self.model_jacobian = make_preconditioner(settings.jacobian)  # the model Jacobian (None: none)
        self._prev = None  # (d, load step) of the last converged step, for the flux predictor

    def check(self) -> None:
        self.inner.check()

    def start(self, problem) -> None:
        self.inner.start(problem)

    def options_left(self, options: dict) -> list[str]:
        # snes_type is ours: it chose the inner solver
        used = self.inner.used_options()
        return sorted(k for k in options if k != "snes_type" and k not in used)

    def close(self) -> None:
        self.inner.close()

    def pressure_scale(self, problem: CoupledProblem) -> float:
        """s: the largest wall displacement per pascal of uniform air pressure, m/Pa."""
        if self._scale is None:
            unit = np.ones(problem.wall.pressure_shape)
            self._scale = float(np.max(np.abs(problem.wall.response(unit))))
            if not self._scale > 0:
                raise SolverError("monolithic: the wall does not move under the air pressure (zero response): "
                                  "nothing to couple", reason="rigid wall")
        return self._scale

    @staticmethod
    def flow_at(problem: CoupledProblem, step: LoadStep, d: np.ndarray, q: np.ndarray) -> FlowSolution:
        """The flow of the iterate's fluxes. Where that flux has no solution on this geometry (an
        iterate whose flux is too large for a narrowed throat: the march and its fallback fail)
        the monolithic system has broken down: the step goes to the nested solve."""
        try:
            return problem.solve_flow_flux(d, step, q)
        except GapClosedError:
            raise
        except SolverError as exc:
            raise _Breakdown(f"no flow for the iterate's fluxes ({exc})") from exc

    def initial_fluxes(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> np.ndarray:
        q_prev = problem.flux_guess
        dp = abs(step.Pe - step.Ps)
        if q_prev is None or not np.any(q_prev):
            # no flux yet: the quasi-1D estimate (no march; a nested solve costs a flux root find
            # per slice and saved no iteration: docs/coupling.md)
            h, x = problem.admissible_gap(d0), problem.x
            if step.Pe > step.Ps:
                q0 = recovery_flow(x, h, step.Pe, step.Ps, FIRST_RECOVERY, problem.flow.fluid)[1]
            else:  # towards the inlet: the mirrored channel
                q0 = -recovery_flow(-x[::-1], h[:, ::-1], step.Ps, step.Pe, FIRST_RECOVERY, problem.flow.fluid)[1]
        elif self.model_jacobian is not None and self.model_jacobian.jac is not None and self._prev is not None:
            # the previous fluxes times the quasi-1D model's flux ratio between the previous state
            # and this one: the flux follows both the drop and the geometry
            d_prev, step_prev = self._prev
            model = self.model_jacobian.jac
            ratio = model.model_flux(d0, step) / model.model_flux(d_prev, step_prev)
            q0 = q_prev * np.where(np.isfinite(ratio) & (ratio > 0), ratio, np.sqrt(dp / max(self._dp_prev, 1e-12)))
        else:  # the previous step's fluxes, scaled like Bernoulli's q ~ sqrt(dp)
            q0 = q_prev * np.sqrt(dp / max(self._dp_prev or dp, 1e-12))
        self._dp_prev = dp
        return q0

    def no_flow_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        """No imposed drop: no flux, the air pressure is Pe everywhere, and the coupled state is the
        wall's linear response to it, whatever the geometry (one evaluation, no march)."""
        d = problem.G(d0, step)  # the flow model's own no-flow solution (no march)
        self._dp_prev, self._prev = 0.0, None
        problem.remember_fluxes(np.zeros_like(problem.last_flow.q))
        return StepOutcome(d=d, flow=problem.last_flow, converged=True,
                           reason="no pressure drop: no flow, the wall's response to a uniform pressure",
                           iterations=0, residual=0.0, history=[0.0])

    def solve_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        """One load step: the monolithic system within ``budget`` iterations, else the nested
        IQN-ILS solve of the step (counted in problem.counters.monolithic_fallbacks)."""
        pre = self.model_jacobian
        if pre is not None and pre.jac is not None and pre.jac.problem is not problem:
            self._prev = None  # a new problem: the last state is not this one's
        if step.Pe == step.Ps:
            return self.no_flow_step(problem, step, d0)
        self.guard.begin(problem)
        try:
            outcome = self.inner.solve_step(problem, step, d0)
            if outcome.converged:
                return outcome
            why = outcome.reason
        except _Breakdown as exc:
            outcome, why = None, str(exc)
        exhausted = self.guard.exhausted()
        if exhausted:  # nothing left for the nested solve
            raise BudgetExhausted(f"monolithic: {why}; {exhausted}", reason=exhausted,
                                  history=outcome.history if outcome is not None else [])
        # The nested solve from the step's start: slower per iteration, but its flux always meets
        # the drop (on a soft wall the monolithic system breaks down in the hardest steps, where
        # nested IQN-ILS converges: docs/coupling.md)
        problem.counters.monolithic_fallbacks += 1
        self._prev = None
        problem.remember_fluxes(None)
        nested = self._nested().solve_step(problem, step, d0)
        spent = outcome.iterations if outcome is not None else 0
        return replace(nested, iterations=nested.iterations + spent,
                       reason=f"monolithic: {why}; nested iqnils: {nested.reason}",
                       history=(outcome.history if outcome is not None else []) + nested.history)

    def _nested(self) -> NestedIQNILS:
        if self._nested_solver is None:
            self._nested_solver = NestedIQNILS(NestedIQNILS.Settings(cv=self.cv, max_iterations=self.max_it, reuse=1,
                                                                     jacobian=self.jacobian), guard=self.guard)
        return self._nested_solver

    def flux_system(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> "FluxSystem":
        """The flux-augmented system of one load step from d0 (its first evaluation done)."""
        q0 = self.initial_fluxes(problem, step, d0)
        base = self.flow_at(problem, step, d0, q0)  # also the first evaluation of the map
        sens = measure_sensitivity(problem, step, d0, q0, base)
        c = -self.pressure_scale(problem) * sens.outlet  # m per (m^2/s)
        return FluxSystem(self, problem, step, d0.size, c, sens, np.concatenate([d0, q0 * c]), base)

    def accepted(self, problem: CoupledProblem, step: LoadStep, d: np.ndarray, q: np.ndarray, ok: bool) -> None:
        """Note the fluxes of a step's last iterate (the next step's start) and, when it
        converged, its state (the flux predictor's previous state)."""
        problem.remember_fluxes(q)
        self._prev = (d.copy(), step) if ok else None


class FluxSystem:
    """X = [d, c q] of one load step and its map H (the plain fixed-point map) or, with a model
    Jacobian, the preconditioned map; ``flows`` keeps the corrected flow of the latest iterates."""

    def __init__(self, mono: MonolithicSolver, problem: CoupledProblem, step: LoadStep, n: int, c: np.ndarray,
                 sens: FluxSensitivity, X0: np.ndarray, base: FlowSolution):
        self.mono, self.problem, self.step, self.n, self.c, self.sens, self.X0 = mono, problem, step, n, c, sens, X0
        self.marched = {X0.tobytes(): base}  # the march of each recent iterate; the base is not repeated
        self.flows: dict[bytes, FlowSolution] = {}  # the corrected flow of the latest iterates
        self.pre = mono.model_jacobian
        if self.pre is not None:
            self.pre.start(problem, step)

    def H(self, X: np.ndarray) -> np.ndarray:
        n, c, problem, step = self.n, self.c, self.problem, self.step
        key = X.tobytes()
        sol = self.marched.get(key) or self.mono.flow_at(problem, step, X[:n], X[n:] / c)
        problem.counters.G_calls += 1
        self.mono.guard.spend()
        flow, dq = corrected_flow(sol, self.sens, step.Ps)
        for kept in (self.marched, self.flows):
            if len(kept) > 16:
                kept.pop(next(iter(kept)))
        self.marched[key], self.flows[key] = sol, flow
        return np.concatenate([problem.wall.displacement(step.P_ext, flow.p), (X[n:] / c + dq) * c])

    def preconditioned(self, X: np.ndarray) -> tuple[np.ndarray, float]:
        """The preconditioned map X - J^-1 R(X) and max |R|, the quantity of the test; the plain
        map for a step that starts too far from its solution for the model."""
        n, c, pre = self.n, self.c, self.pre
        HX = self.H(X)
        R = X - HX
        # the model is calibrated on the march at the uncorrected flux
        correction = pre.apply(X[:n], R[:n], self.marched[X.tobytes()])
        if not pre.active:
            return HX, float(np.max(np.abs(R)))
        d_new = X[:n] - correction
        # the flux follows the geometry: the corrected flux of this geometry, moved by the
        # model's flux change for the new one (a frozen flux lags every wall update)
        q_new = HX[n:] / c + pre.jac.flux_change(X[:n], d_new)
        return np.concatenate([d_new, q_new * c]), float(np.max(np.abs(R)))

    def map(self):
        """The map a fixed-point solver iterates: H, or the preconditioned map with a model Jacobian."""
        return self.H if self.pre is None else self.preconditioned

    def residual(self, X: np.ndarray):
        """(R(X), the corrected flow of X[, max |R|]) for a SNES on R."""
        if self.pre is None:
            return X - self.H(X), self.flows[X.tobytes()]
        Y, rmax = self.preconditioned(X)
        return X - Y, self.flows[X.tobytes()], rmax


class NewtonInner(InnerSolver):
    """Newton over the wall's own unknowns and the slice fluxes (newton.py), from the wall's last
    converged state; the predictor's d0 only gives the first fluxes."""

    def __init__(self, *, mono, settings, method, options):
        super().__init__(mono=mono, settings=settings, method=method, options=options)
        self.newton = WallFlowNewton(settings.cv, mono.budget, options, guard=mono.guard)

    def start(self, problem) -> None:
        WallFlowNewton.check_wall(problem)

    def used_options(self) -> set[str]:
        return set(self.newton.used)

    def solve_step(self, problem, step, d0):
        q0 = self.mono.initial_fluxes(problem, step, d0)
        try:
            outcome, stats = self.newton.solve(problem, step, q0, self.mono.pressure_scale(problem))
        except NewtonBreakdown as exc:
            raise _Breakdown(f"Newton: {exc}") from None
        if outcome is None:
            return StepOutcome(d=d0, flow=problem.last_flow, converged=False,
                               reason=f"Newton: {stats.reason} after {stats.iterations} iterations",
                               iterations=stats.iterations, residual=float("inf"), history=stats.history)
        return outcome


INNER.add("newton", NewtonInner, requires=(NewtonSystemWall,),
          doc="Newton over the wall's own unknowns and equilibrium beside the slice fluxes")
