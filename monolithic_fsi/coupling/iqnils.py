"""IQN-ILS: interface quasi-Newton with an approximation of the inverse Jacobian from a least-
squares model (Degroote, Bathe & Vierendeels 2009), as in preCICE and CoCoNuT, with the secant
information of the previous load steps reused.

For a fixed-point map x -> H(x) with residual r = H(x) - x, every evaluation adds the pairs
Delta r = r_k - r_{k-1} and Delta x~ = H(x_k) - H(x_{k-1}) to the columns of V and W. The next
iterate is x_{k+1} = H(x_k) + W c with c = argmin ||V c + r_k||, which is the quasi-Newton step
on the subspace seen so far (and a relaxed Picard step while V is empty). The columns of the
last ``reuse`` load steps are kept, newest first, so that a load step starts with the model of
the previous ones: that is where the method saves most evaluations on a smooth load ramp
(measured: docs/coupling.md).
Nearly dependent columns are dropped (QR with a relative threshold) to keep the least-squares
problem well posed. Two safeguards against a model that has gone wrong: when the first update of
a step, the one computed from the reused columns alone, does not reduce the residual (or leads
where the map cannot be evaluated), the reused columns are dropped and the step goes on from its
start as without reuse; and when a residual exceeds ``restart_factor`` times the smallest one of
the step, every column is dropped and the iteration restarts with a relaxed Picard step from the
best iterate. PETSc has no such reuse across solves; this small class is the reason the method
exists here. A ``guard`` (criteria.StepGuard) stops a solve whose residual history diverges or
stagnates, or that spends its march budget, before the iteration cap (its reason in ``stopped``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..foundation.errors import GapClosedError, SolverError
from .criteria import DIVERGENCE_FACTOR, MARCH_BUDGET, STAGNATION_WINDOW, BudgetExhausted, ResidualTest, StepGuard
from .problem import StepOutcome
from .registry import INNER, InnerSolver, StepSolver, register


@dataclass
class _History:
    V: list[np.ndarray] = field(default_factory=list)  # Delta r columns, newest first
    W: list[np.ndarray] = field(default_factory=list)  # Delta x~ columns


class IQNILS:
    """The quasi-Newton iteration on a map H, tested by ``test`` (a criteria.ResidualTest)."""

    def __init__(self, test: ResidualTest, max_it: int, reuse: int = 2, omega0: float = 0.5, max_columns: int = 60,
                 filter_rtol: float = 1e-8, restart_factor: float = 10.0, guard: StepGuard | None = None):
        self.test, self.max_it, self.reuse = test, max_it, reuse
        self.guard = guard
        self.stopped = ""  # why the guard stopped the last solve ("" if it did not)
        self.restart_factor = restart_factor
        self.omega0, self.max_columns, self.filter_rtol = omega0, max_columns, filter_rtol
        self._past: list[_History] = []  # the histories of the previous load steps
        self.max_backtracks, self.backtracks = 4, 0
        self.dropped = False  # whether the last solve dropped the reused columns

    def _step(self, current: _History, r: np.ndarray) -> np.ndarray | None:
        """W c with c = argmin ||V c + r|| over the kept columns, or None without columns (a
        least-squares problem of a few columns: on one BLAS thread, foundation.blas.one_blas_thread)."""
        from ..foundation.blas import one_blas_thread

        with one_blas_thread():
            return self._least_squares_step(current, r)

    def _least_squares_step(self, current: _History, r: np.ndarray) -> np.ndarray | None:
        V = current.V + [v for h in reversed(self._past) for v in h.V]
        W = current.W + [w for h in reversed(self._past) for w in h.W]
        if not V:
            return None
        keep_n = min(self.max_columns, r.size)  # no more columns than unknowns (newest first)
        V, W = np.array(V[:keep_n]).T, np.array(W[:keep_n]).T
        # drop columns that are (nearly) combinations of newer ones: QR, keep |R_ii| large
        Q, R = np.linalg.qr(V)
        d = np.abs(np.diag(R))
        keep = d > self.filter_rtol * max(d.max(initial=0.0), 1e-300)
        if not np.any(keep):
            return None
        if not np.all(keep):
            V, W = V[:, keep], W[:, keep]
            Q, R = np.linalg.qr(V)
        c = np.linalg.solve(R, -(Q.T @ r))
        return W @ c

    def solve(self, H, x0: np.ndarray):
        """Iterate from x0. ``H(x)`` returns the map's value, or (value, max |R|) when the
        convergence test is on another residual than H(x) - x (a preconditioned map). Returns
        (x, r, converged, k, history) with x the last evaluated iterate and r = H(x) - x;
        afterwards ``dropped`` says whether the reused columns were dropped (``_drop_reused``) and
        ``stopped`` why the guard stopped the solve before its cap ("" if it did not)."""
        current = _History()
        x = x0.copy()
        history: list[float] = []
        x_prev_t = r_prev = start = None
        best = (np.inf, x, None)  # (max |r|, iterate, residual)
        reused, self.dropped = bool(self._past), False  # with reuse the first update is the old model's
        self.stopped = ""
        for k in range(self.max_it + 1):
            try:
                x, xt = self._evaluate(H, x, best[1] if best[2] is not None else None)
            except SolverError as exc:
                if isinstance(exc, (GapClosedError, BudgetExhausted)) or not (k == 1 and reused):
                    raise
                # the reused model's first update led where the map cannot be evaluated
                (x_prev_t, r_prev, x), current = self._drop_reused(start), _History()
                x, xt = self._evaluate(H, x, start[0])
            xt, rmax = xt if isinstance(xt, tuple) else (xt, None)
            r = xt - x
            history.append(rmax if rmax is not None else float(np.max(np.abs(r))) if r.size else 0.0)
            if self.test.met(history[-1], history[0]):
                self._keep(current)
                return x, r, True, k, history
            self.stopped = self.guard.check(history) if self.guard is not None else ""
            if self.stopped:
                self._keep(current)
                return x, r, False, k, history
            if k == self.max_it:
                break
            if k == 1 and reused and not self.dropped and history[1] >= history[0]:
                (x_prev_t, r_prev, x), current = self._drop_reused(start), _History()
                continue
            if history[-1] > self.restart_factor * best[0]:  # diverging: forget the model, restart
                self._past, current = [], _History()
                x = best[1] + self.omega0 * best[2]
                x_prev_t = r_prev = None
                continue
            if history[-1] < best[0]:
                best = (history[-1], x, r)
            if k == 0:
                start = (x, xt, r)
            if r_prev is not None:
                current.V.insert(0, r - r_prev)
                current.W.insert(0, xt - x_prev_t)
            correction = self._step(current, r)
            x_new = x + self.omega0 * r if correction is None else xt + correction
            x_prev_t, r_prev, x = xt, r, x_new
        self._keep(current)
        return x, r, False, self.max_it, history

    def _drop_reused(self, start):
        """Forget the previous steps' columns and go on from the start (x0, H(x0), r0) as without
        reuse: (the previous value and residual of the next pair, the next iterate). Called when the
        first update of a reusing solve, the one computed from the previous steps' columns alone,
        does not reduce the residual (or leads where the map cannot be evaluated): those columns
        are secants of a map that is no longer this one, and the least-squares model, which weighs
        every column alike, would go on mixing them into every later update of the step."""
        self._past, self.dropped = [], True
        x0, xt0, r0 = start
        return xt0, r0, x0 + self.omega0 * r0

    def _evaluate(self, H, x: np.ndarray, x_best: np.ndarray | None):
        """(x, H(x)), x moved back towards the best iterate while the evaluation fails: a step can
        land on a geometry where the flow has no solution (the march and its fallback fail) even
        though the coupled solution is near; the first evaluation's failure is the caller's."""
        for attempt in range(self.max_backtracks + 1):
            try:
                return x, H(x)
            except (GapClosedError, BudgetExhausted):
                raise
            except SolverError:
                if x_best is None or attempt == self.max_backtracks:
                    raise
                self.backtracks += 1
                x = x_best + 0.5 * (x - x_best)
        raise AssertionError("unreachable")

    def describe_drop(self) -> str:
        """The note a step's reason gets when its solve dropped the reused columns ("" if not)."""
        return "; the reused secant columns dropped (their first update did not reduce max |R|)" if self.dropped else ""

    def _keep(self, current: _History) -> None:
        if self.reuse > 0 and current.V:
            self._past.append(current)
            self._past = self._past[-self.reuse:]



@register("iqnils")
class NestedIQNILS(StepSolver):
    """One load step of the nested problem d = G(d) (a flux root find per slice in every G) by
    IQN-ILS, optionally on the model-preconditioned map d - J^-1 R(d) (``jacobian``: a model
    Jacobian of model_jacobian.py), tested on max |R| in both cases. With the model Jacobian it is
    the package's default method (``coupling.jacobian = "auto"``: measured, docs/coupling.md)."""

    default_jacobian = "bernoulli"

    @dataclass(frozen=True)
    class Settings:
        cv: float = 1e-6
        max_iterations: int = 50
        reuse: int = 1
        jacobian: str = "none"
        divergence_factor: float = DIVERGENCE_FACTOR
        stagnation_window: int = STAGNATION_WINDOW
        march_budget: int = MARCH_BUDGET

    def __init__(self, settings, guard: StepGuard | None = None):
        """``guard``: a StepGuard that its owner begins (the monolithic method's nested solve
        spends the monolithic step's budget); by default the solver's own, of its settings,
        begun at every step."""
        from .model_jacobian import make_preconditioner

        super().__init__(settings)
        self.pre = make_preconditioner(settings.jacobian)
        self.guard, self._begins_guard = (guard, False) if guard is not None else (StepGuard.of(settings), True)
        self.qn = IQNILS(ResidualTest(settings.cv), settings.max_iterations, reuse=settings.reuse,
                         omega0=1.0 if self.pre is not None else 0.5, guard=self.guard)

    def solve_step(self, problem, step, d0: np.ndarray) -> StepOutcome:
        flows = {}
        if self.pre is not None:
            self.pre.start(problem, step)
        if self._begins_guard:
            self.guard.begin(problem)

        def H(d):
            g = problem.G(d, step)
            flows[d.tobytes()] = problem.last_flow
            self.guard.spend()
            if self.pre is None:
                return g
            R = d - g  # the model-Newton map d - J^-1 R, tested on max |R|
            return d - self.pre.apply(d, R, problem.last_flow), float(np.max(np.abs(R)))

        d, r, ok, k, hist = self.qn.solve(H, d0)
        reason = f"{self.qn.test.describe()} after {k} iterations" if ok else \
            self.qn.stopped or f"iteration cap {k} reached"
        reason += self.qn.describe_drop()
        return StepOutcome(d=d, flow=flows[d.tobytes()], converged=ok, reason=reason, iterations=k,
                           residual=hist[-1], history=hist)


class IQNInner(InnerSolver):
    """Our IQN-ILS on the flux-augmented system, its secant information reused across steps."""

    def __init__(self, *, mono, settings, method, options):
        super().__init__(mono=mono, settings=settings, method=method, options=options)
        # with a model Jacobian the map is Newton-like: its first step is taken whole
        self.iqn = IQNILS(mono.test, mono.budget, reuse=settings.reuse,
                          omega0=1.0 if settings.jacobian != "none" else 0.5, guard=mono.guard)

    def solve_step(self, problem, step, d0):
        system = self.mono.flux_system(problem, step, d0)
        X, r, ok, k, hist = self.iqn.solve(system.map(), system.X0)
        flow = system.flows[X.tobytes()]
        self.mono.accepted(problem, step, X[:system.n], flow.q, ok)
        reason = f"{self.mono.test.describe()} after {k} iterations" if ok else \
            self.iqn.stopped or f"iteration cap {k} reached"
        reason += self.iqn.describe_drop()
        return StepOutcome(d=X[:system.n], flow=flow, converged=ok, reason=reason, iterations=k,
                           residual=hist[-1], history=hist)


INNER.add("iqnils", IQNInner, doc="IQN-ILS on the flux-augmented system, secant information reused across load steps "
          "(the default)")
