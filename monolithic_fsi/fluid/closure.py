"""Flow through a duct whose slices may be closed: a slice whose narrowest gap is at or below the
closure gap carries no flux; the others carry the flow of the model (docs/closure.md).

A closed slice is the limit of an open one whose throat closes: its flux vanishes and, the air at
rest on both sides, the pressure is the imposed upstream one up to the contact and the imposed
downstream one after it: the pressure of the creeping flow of vanishing flux through the film
(``closed_pressure``), linear over the closed stretch where the latex lies on the plate (the
contact force, not the air, holds the wall there). The closure gap (``flow.closed_gap``) is a
physical bound, not a numerical floor: the flux that a gap that thin would carry is stated in
docs/closure.md.

Between the closed and the open slice the flow is made continuous in the gap: a slice whose
narrowest gap h_min lies in (closed_gap, 2 closed_gap) carries w times the open flow's flux and
the blend w p_open + (1 - w) p_closed of the two pressures, w = h_min / closed_gap - 1. Without it
the wall's load jumps when a slice closes, the coupled map has no fixed point near the closing
load and the iterates chatter between the two states (measured: docs/closure.md).

The numerical floor that keeps an iterate's gap positive inside a coupling evaluation
(case/build.py H_FLOOR) lies below the closure gap, so a floored slice is always a closed one.
"""
from __future__ import annotations

import numpy as np

from .base import FlowModel, FlowSolution, no_flow


def closed_slices(h: np.ndarray, closed_gap: float) -> np.ndarray:
    """The slices (bool, (n_slices,)) whose narrowest gap is at or below ``closed_gap`` (m)."""
    return np.min(np.atleast_2d(h), axis=1) <= closed_gap


def closing_weight(h: np.ndarray, closed_gap: float) -> np.ndarray:
    """The weight w (n_slices,) of the open flow: 0 for a closed slice, 1 for an open one whose
    narrowest gap is at least 2 closed_gap, h_min / closed_gap - 1 between them."""
    return np.clip(np.min(np.atleast_2d(h), axis=1) / closed_gap - 1.0, 0.0, 1.0)


FILM_FLOOR = 1e-2  # the film's gap in the closed pressure is floored at this fraction of closed_gap


def closed_pressure(x: np.ndarray, h: np.ndarray, closed_gap: float, p_in: float, p_out: float) -> np.ndarray:
    """The pressure (nx,) of one closed slice of gap h (nx,) on the stations x: that of the creeping
    (lubrication) flow of vanishing flux through the slice, p = p_in - (p_in - p_out) F(x), F the
    share of the resistance int h^-3 dx upstream of x, the film's gap floored at FILM_FLOOR
    closed_gap. The closed stretch, a gap near 0, holds the whole resistance: p is p_in upstream of
    it, p_out downstream, linear in x over it; and p is continuous in h, so the wall's load moves
    continuously as the stretch grows or a slice closes (a pressure set station by station jumps
    when a station joins the stretch, and the coupled map then has no fixed point)."""
    x = np.asarray(x, dtype=float)
    r = np.maximum(np.asarray(h, dtype=float), FILM_FLOOR * closed_gap) ** -3.0
    F = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(x))])
    return p_in - (p_in - p_out) * F / F[-1]


def closed_extent(x: np.ndarray, h: np.ndarray, closed_gap: float) -> tuple[float, float] | None:
    """(first, last) x (m) of the closed stations of one slice's gap h (nx,), or None if open."""
    shut = np.flatnonzero(np.asarray(h) <= closed_gap)
    return None if shut.size == 0 else (float(x[shut[0]]), float(x[shut[-1]]))


def solve_drop_closing(model: FlowModel, x: np.ndarray, h: np.ndarray, p_in: float, p_out: float,
                       closed_gap: float, q_guess: np.ndarray | None = None) -> FlowSolution:
    """``model.solve_pressure_drop`` on the open slices of h (n_slices, nx), the closed ones at rest
    (closed_pressure, q = 0), those in the band above the closure gap blended (closing_weight).
    ``info["closed"]``, ``info["closing"]``: the indices of the closed and of the blended slices."""
    h = np.atleast_2d(np.asarray(h, dtype=float))
    w = closing_weight(h, closed_gap)
    if np.all(w == 1.0):
        sol = model.solve_pressure_drop(x, h, p_in, p_out, q_guess=q_guess)
        sol.info["closed"], sol.info["closing"] = [], []
        return sol
    shut = w == 0.0
    out = no_flow(np.asarray(x, dtype=float), h, p_in, info={"closed": np.flatnonzero(shut).tolist(),
                                                            "closing": np.flatnonzero((w > 0) & (w < 1)).tolist()})
    for k in np.flatnonzero(w < 1.0):
        out.p[k] = closed_pressure(x, h[k], closed_gap, p_in, p_out)
    open_ = np.flatnonzero(~shut)
    if open_.size:
        guess = None if q_guess is None else np.asarray(q_guess, dtype=float)[open_]
        sol = model.solve_pressure_drop(x, h[open_], p_in, p_out, q_guess=guess)
        wk = w[open_, None]
        out.p[open_] = wk * sol.p + (1.0 - wk) * out.p[open_]
        out.q[open_] = w[open_] * sol.q
        out.tau_lower[open_], out.tau_upper[open_] = wk * sol.tau_lower, wk * sol.tau_upper
        for j, k in enumerate(open_):
            out.separation_x[k] = list(sol.separation_x[j]) if sol.separation_x else []
            out.reattachment_x[k] = list(sol.reattachment_x[j]) if sol.reattachment_x else []
        out.marches = sol.marches
        out.info = {**sol.info, "closed": out.info["closed"], "closing": out.info["closing"],
                    "open_slices": open_.tolist()}
    return out
