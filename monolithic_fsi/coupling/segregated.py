"""The paper's segregated scheme, and Aitken's dynamic relaxation of it.

Segregated (Chouly et al. 2009, 2.3): at each load step, up to ``it`` iterations of
d <- d + omega (G(d) - d) (omega = 1 in the paper), stopped as soon as the largest displacement
change is below ``cv``. When the cap ``it`` is reached first the step is accepted anyway, as
the paper does, and reported as not converged.

Aitken (Irons-Tuck, as in preCICE and Kuettler & Wall 2008): the same update with
omega_{k+1} = -omega_k r_k . (r_{k+1} - r_k) / |r_{k+1} - r_k|^2, where r = G(d) - d.
"""
from __future__ import annotations

import numpy as np

from .problem import CoupledProblem, LoadStep, StepOutcome


def _max_abs(v: np.ndarray) -> float:
    return float(np.max(np.abs(v))) if v.size else 0.0


def segregated_step(problem: CoupledProblem, step: LoadStep, d0: np.ndarray, *, iterations: int, cv: float,
                    relaxation: float = 1.0, aitken: bool = False, omega_max: float = 1.0,
                    criterion: str = "change") -> StepOutcome:
    """One load step of d <- d + omega (G(d) - d).

    ``criterion`` = "change": stop when max |delta d| = max |omega r| < cv (the paper's test);
    "residual": stop when max |r| < cv (the test of every other method, for a fair comparison).
    """
    d = d0.copy()
    omega = relaxation
    r_prev = None
    history: list[float] = []
    for k in range(1, iterations + 1):
        r = problem.G(d, step) - d
        flow = problem.last_flow
        change = _max_abs(r)
        history.append(change)
        if aitken and r_prev is not None:
            dr = r - r_prev
            denom = float(dr @ dr)
            if denom > 0:
                omega = float(np.clip(-omega * float(r_prev @ dr) / denom, -omega_max, omega_max))
                if abs(omega) < 1e-3:  # a vanishing omega stalls the iteration: restart it
                    omega = relaxation
        step_vec = omega * r
        d = d + step_vec
        r_prev = r
        if (_max_abs(step_vec) if criterion == "change" else change) < cv:
            return StepOutcome(d=d, flow=flow, converged=True, reason=f"max |delta d| < cv after {k} iterations",
                               iterations=k, residual=change, history=history)
    return StepOutcome(d=d, flow=flow, converged=False,
                       reason=f"iteration cap it = {iterations} reached (max |delta d| = {history[-1]:.3e} m)",
                       iterations=iterations, residual=history[-1], history=history)
