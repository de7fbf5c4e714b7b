"""The monolithic variant: the slice fluxes join the displacement as unknowns of one system.

Unknowns X = [d, q_1..q_N]. Residuals:
    R_d = d - G_q(d, q)                    G_q: the flow solved for the given fluxes (one march
                                           per slice, no root find), pressure to displacement;
    R_q = s (p_k(x_out) - Ps),  k = 1..N   the imposed pressure drop of each slice,
with s (m/Pa) the largest wall displacement per pascal of uniform air pressure, so that R_q is
the displacement that the pressure mismatch would cause: both parts are in metres and the same
test max |R| < cv judges them. Each residual evaluation costs exactly one march per slice.
Solved by SNES (default Newton-Krylov, matrix-free); any SNES type and option passes through.
"""
from __future__ import annotations

import numpy as np

from .problem import CoupledProblem, LoadStep, StepOutcome
from .snes import merged_options, outcome_of, snes_solve


class MonolithicSolver:
    def __init__(self, cv: float, max_it: int, options: dict | None = None, extra_args: list[str] | None = None):
        options = dict(options or {})
        self.method = options.pop("snes_type", None) or "newtonls"
        self.cv, self.max_it = cv, max_it
        self.options = merged_options(self.method, options, extra_args)
        self._scale: float | None = None

    def pressure_scale(self, problem: CoupledProblem) -> float:
        if self._scale is None:
            unit = np.ones((problem.wall.gap(problem.rest(0.0), check=False).shape[0], problem.x.size))
            self._scale = float(np.max(np.abs(problem.wall.response(unit))))
        return self._scale

    def solve_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        n = d0.size
        if problem.q_guess is None:  # one nested solve to start the fluxes
            problem.solve_flow(d0, step)
        q0 = np.asarray(problem.q_guess, dtype=float).copy()
        s = self.pressure_scale(problem)
        q_ref = max(float(np.max(np.abs(q0))), 1e-12)  # fluxes are scaled to O(1) unknowns

        def residual(X):
            d, q = X[:n], X[n:] * q_ref
            sol = problem.solve_flow_flux(d, step, q)
            problem.counters.G_calls += 1
            r_d = d - (problem.rest(step.P_ext) + problem.wall.response(sol.p))
            r_q = s * (sol.p[:, -1] - step.Ps)
            return np.concatenate([r_d, r_q]), sol

        run = snes_solve(residual, np.concatenate([d0, q0 / q_ref]), self.method, self.cv, self.max_it,
                         self.options)
        problem.q_guess = run.x[n:] * q_ref
        return outcome_of(run, run.x[:n], run.extra, self.cv)
