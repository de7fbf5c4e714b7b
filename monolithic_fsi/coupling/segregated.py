"""The paper's segregated scheme, and Aitken's dynamic relaxation of it.

Segregated (Chouly et al. 2009, 2.3): at each load step, up to ``it`` passes of
d <- d + omega (G(d) - d) (omega = 1 in the paper), stopped as soon as the largest displacement
change is below ``cv``. When the cap ``it`` is reached first the step is accepted anyway, as the
paper does, and reported as not converged. The accepted state is the displacement after the last
pass; the flow, A_c and the residual reported with it are computed on that displacement (one more
flow solve), so that every number of a step comes from one geometry and the residual is the same
quantity, max |R|, as for every other method. Its semantics are the paper's: it has no progress
test (its it passes are the scheme), but the march budget stops it (criteria.MarchBudget: a
SolverError, so that the ramp halves the step instead of accepting it).

Aitken (Irons-Tuck, as in preCICE and Kuettler & Wall 2008): the same update with
omega_{k+1} = -omega_k r_k . (r_{k+1} - r_k) / |r_{k+1} - r_k|^2, where r = G(d) - d, stopped
on max |r| < cv like the other methods; the accepted state is the last evaluated iterate
(also at the iteration cap), stopped early, as not converged, by the guard's progress test and
march budget (criteria.StepGuard).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .criteria import (DIVERGENCE_FACTOR, MARCH_BUDGET, STAGNATION_WINDOW, ChangeTest, MarchBudget,
                       ResidualTest, StepGuard)
from .problem import CoupledProblem, LoadStep, StepOutcome
from .registry import StepSolver, register


def _max_abs(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0


@register("segregated")
class Segregated(StepSolver):
    """The paper's scheme: ``iterations`` passes at most, stopped on max |delta d| < cv."""

    default_predictor = "constant"
    accepts_unconverged = True

    @dataclass(frozen=True)
    class Settings:
        cv: float = 1e-6
        iterations: int = 6
        relaxation: float = 1.0
        march_budget: int = MARCH_BUDGET

    def __init__(self, settings):
        super().__init__(settings)
        self.guard = StepGuard(budget=MarchBudget(settings.march_budget))  # no progress test: the paper's scheme

    def solve_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        s = self.settings
        test = ChangeTest(s.cv)
        d = d0.copy()
        changes: list[float] = []
        converged = False
        r = None
        self.guard.begin(problem, changes)
        for k in range(1, s.iterations + 1):
            r = problem.G(d, step) - d
            self.guard.spend()
            change = s.relaxation * _max_abs(r)
            changes.append(_max_abs(r))
            d = d + s.relaxation * r
            if test.met(change):
                converged = True
                break
        # the accepted state's own flow and residual (one more evaluation)
        r_acc = problem.G(d, step) - d
        flow = problem.last_flow
        residual = _max_abs(r_acc)
        if converged:
            reason = f"{test.describe()} after {k} iterations"
        else:
            reason = f"iteration cap it = {s.iterations} reached (max |delta d| = {s.relaxation * changes[-1]:.3e} m)"
        return StepOutcome(d=d, flow=flow, converged=converged, reason=reason, iterations=k,
                           residual=residual, history=changes + [residual])


@register("aitken")
class Aitken(StepSolver):
    """Aitken's dynamic relaxation of the segregated update, tested on max |R| < cv."""

    @dataclass(frozen=True)
    class Settings:
        cv: float = 1e-6
        max_iterations: int = 50
        relaxation: float = 1.0
        divergence_factor: float = DIVERGENCE_FACTOR
        stagnation_window: int = STAGNATION_WINDOW
        march_budget: int = MARCH_BUDGET

    omega_max = 1.0  # the relaxation factor is kept in [-1, 1]

    def __init__(self, settings):
        super().__init__(settings)
        self.guard = StepGuard.of(settings)

    def solve_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        s = self.settings
        test = ResidualTest(s.cv)
        start = min(s.relaxation, 0.5)
        omega = start
        d = d0.copy()
        r_prev = None
        history: list[float] = []
        self.guard.begin(problem)
        for k in range(1, s.max_iterations + 1):
            r = problem.G(d, step) - d
            flow = problem.last_flow
            history.append(_max_abs(r))
            if test.met(history[-1], history[0]):
                return StepOutcome(d=d, flow=flow, converged=True, reason=f"{test.describe()} after {k} iterations",
                                   iterations=k, residual=history[-1], history=history)
            stopped = self.guard.check(history)
            if stopped:
                return StepOutcome(d=d, flow=flow, converged=False, reason=stopped, iterations=k,
                                   residual=history[-1], history=history)
            if k == s.max_iterations:
                break
            if r_prev is not None:
                dr = r - r_prev
                denom = float(dr @ dr)
                if denom > 0:
                    omega = float(np.clip(-omega * float(r_prev @ dr) / denom, -self.omega_max, self.omega_max))
                    if abs(omega) < 1e-3:  # a vanishing omega stalls the iteration: restart it
                        omega = start
            d = d + omega * r
            r_prev = r
        return StepOutcome(d=d, flow=flow, converged=False,
                           reason=f"iteration cap {s.max_iterations} reached (max |R| = {history[-1]:.3e} m)",
                           iterations=s.max_iterations, residual=history[-1], history=history)
