"""The monolithic variant: the slice fluxes join the displacement as unknowns of one system.

Unknowns X = [d, q_1..q_N]. Residuals:
    R_d = d - G_q(d, q)                    G_q: the flow solved for the given fluxes (one march
                                           per slice, no root find), pressure to displacement;
    R_q = s (Ps - p_k(x_out)),  k = 1..N   the imposed pressure drop of each slice,
with s (m/Pa) the largest wall displacement per pascal of uniform air pressure, so that R_q is
the displacement that the pressure mismatch would cause: both parts are in metres and the same
test max |R| < cv judges them. The flux unknowns are scaled to metres too, q~ = s (dp_out/dq) q,
so that dR_q/dq~ = 1 like the identity part of dR_d/dd (without it the Krylov solver of the
Newton step sees a condition number of ~1e3 and stalls). With that scaling x - R(x) is also a
sensible fixed-point map (a frozen-slope Newton update of each flux beside d <- G(d)), so the
fixed-point accelerators (anderson, ngmres, qn) apply to the monolithic system as well. Each residual evaluation costs exactly
one march per slice; starting a load step costs one nested solve and one march per slice for
dp_out/dq. Solved by SNES (default Newton-Krylov, matrix-free); any SNES type and option passes
through (``-snes_type`` included).
"""
from __future__ import annotations

import numpy as np

from ..errors import SolverError

from .problem import CoupledProblem, LoadStep, StepOutcome
from .quasi_newton import IQNILS
from .snes import merged_options, outcome_of, parse_petsc_args, snes_solve


class MonolithicSolver:
    """``inner``: "iqnils" (our quasi-Newton with reuse across load steps, the default) or any SNES
    type (also chosen by the PETSc option snes_type, which wins)."""

    def __init__(self, cv: float, max_it: int, options: dict | None = None, extra_args: list[str] | None = None,
                 inner: str = "iqnils", reuse: int = 2):
        options = dict(options or {})
        cli = parse_petsc_args(extra_args or [])
        self.method = cli.pop("snes_type", None) or options.pop("snes_type", None) or inner
        self.cv, self.max_it = cv, max_it
        self.options = merged_options(self.method, {**options, **cli}, None)  # command line wins
        self.iqn = IQNILS(cv, max_it, reuse=reuse) if self.method == "iqnils" else None
        self._scale: float | None = None
        self._slope: np.ndarray | None = None  # d p_out / d q of the slices, reused across steps
        self._slope_q: np.ndarray | None = None
        self._dp_prev: float = 0.0

    def pressure_scale(self, problem: CoupledProblem) -> float:
        if self._scale is None:
            unit = np.ones((problem.wall.gap(problem.rest(0.0), check=False).shape[0], problem.x.size))
            self._scale = float(np.max(np.abs(problem.wall.response(unit))))
            if not self._scale > 0:
                raise SolverError("monolithic: the wall does not move under the air pressure (zero response): "
                                  "nothing to couple", reason="rigid wall")
        return self._scale

    def flux_scale(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """d p_out / d q of every slice at (d0, q0), by one forward difference (Pa s/m^2)."""
        dq = 1e-4 * np.maximum(np.abs(q0), 1e-3 * max(float(np.max(np.abs(q0))), 1e-6))
        p0 = problem.solve_flow_flux(d0, step, q0).p[:, -1]
        p1 = problem.solve_flow_flux(d0, step, q0 + dq).p[:, -1]
        slope = (p1 - p0) / dq
        return np.where(slope < 0, slope, -np.abs(slope).max(initial=1.0))

    def solve_step(self, problem: CoupledProblem, step: LoadStep, d0: np.ndarray) -> StepOutcome:
        n = d0.size
        q_prev = problem.q_guess
        if q_prev is None or not np.any(q_prev):  # no flux yet: one nested solve starts the fluxes
            q0 = problem.solve_flow(d0, step).q.copy()
        else:  # the previous step's fluxes, scaled like Bernoulli's q ~ sqrt(dp)
            dp_prev = self._dp_prev if self._dp_prev else abs(step.Pe - step.Ps)
            q0 = q_prev * np.sqrt(abs(step.Pe - step.Ps) / max(dp_prev, 1e-12))
        self._dp_prev = abs(step.Pe - step.Ps)
        s = self.pressure_scale(problem)
        if self._slope is None or not np.allclose(q0, self._slope_q, rtol=0.5):
            self._slope, self._slope_q = self.flux_scale(problem, step, d0, q0), q0.copy()
        c = -s * self._slope  # m per (m^2/s); p_out falls as q grows

        def residual(X):
            d, q = X[:n], X[n:] / c
            sol = problem.solve_flow_flux(d, step, q)
            problem.counters.G_calls += 1
            r_d = d - (problem.rest(step.P_ext) + problem.wall.response(sol.p))
            r_q = s * (step.Ps - sol.p[:, -1])
            return np.concatenate([r_d, r_q]), sol

        X0 = np.concatenate([d0, q0 * c])
        if self.iqn is not None:
            flows = {}

            def H(X):
                r, sol = residual(X)
                flows[X.tobytes()] = sol
                return X - r

            X, r, ok, k, hist = self.iqn.solve(H, X0)
            problem.q_guess = X[n:] / c
            reason = f"max |R| < cv after {k} iterations" if ok else f"iteration cap {k} reached"
            return StepOutcome(d=X[:n], flow=flows[X.tobytes()], converged=ok, reason=reason, iterations=k,
                               residual=hist[-1], history=hist)
        run = snes_solve(residual, X0, self.method, self.cv, self.max_it, self.options)
        problem.q_guess = run.x[n:] / c
        return outcome_of(run, run.x[:n], run.extra, self.cv)
