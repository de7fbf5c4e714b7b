"""A quasi-1D channel flow with a partial pressure recovery downstream of the throat.

Upstream of the narrowest station x_s, Bernoulli with a Poiseuille loss:

    p = p_in - rho q^2 / 2 (1/h^2 - 1/h_in^2) - 12 f mu q I(x),        I(x) = int_in^x h^-3 dx;

downstream, the fraction kappa of the dynamic pressure is recovered as the channel widens:

    p = p_s + kappa rho q^2 / 2 (1/h_s^2 - 1/h^2) - 12 f mu q (I(x) - I(x_s)).

kappa = 0 is the free jet of the Bernoulli model and 1 full recovery; f (``friction``) scales the
fully developed Poiseuille loss, which the developing boundary layers of a short constriction do
not reach (f = 0: inviscid). An imposed drop gives a quadratic in q with a closed-form root: no
march. Its purpose: the flow sensitivity dp/dh of the model Jacobian (coupling/model_jacobian.py),
where kappa is calibrated per slice on the real flow (``recovery_of``) so that the model has the
real flow's pressure rise from the throat to the outlet.

Flow towards the inlet (Pe < Ps, or q < 0: inspiration in the replica's analogy) is the same
model on the mirrored channel (x -> -x, the stations reversed, inlet and outlet swapped), as every
flow model solves it (fluid/base.py ``mirror_solution``): the throat's jet then points towards
x[0] and the recovery is that from the throat to x[0]. ``recovery_flow``, ``recovery_profile``,
``recovery_of`` and ``model_sensitivity`` take either direction.

Its velocity field (``velocity_field``, for the field output) is the implied self-similar
profile: Poiseuille when the loss factor f > 0 (the loss is that profile's), the plug u = q/h
when f = 0 (inviscid).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import cumulative_trapezoid

from .base import (FlowField, FlowModel, FlowSolution, Fluid, check_channel, mirror_solution, no_flow,
                   self_similar_field, single_slice, stack_solutions)


def _loss_integral(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """I(x) = int_{x_0}^x h^-3 dx' of every row of h (trapezoid rule), shape of h."""
    return cumulative_trapezoid(h ** -3, x, axis=1, initial=0)


def _terms(x, h, kappa, fluid: Fluid, friction):
    """What both directions of the model need: the loss viscosity per row (n_rows, 1), the
    narrowest station, 1/h^2, I(x), kappa per row and 1/h_s^2 at the narrowest station."""
    mu = fluid.mu * np.broadcast_to(np.asarray(friction, dtype=float), (h.shape[0],))[:, None]
    i_s = np.argmin(h, axis=1)
    inv2 = 1.0 / h**2
    kappa = np.broadcast_to(np.asarray(kappa, dtype=float), (h.shape[0],))
    # the friction-free model (friction 0, the default) multiplies the loss integral by zero: not computed
    I = _loss_integral(x, h) if np.any(mu) else np.zeros_like(h)
    return mu, i_s, inv2, I, kappa, inv2[np.arange(h.shape[0]), i_s]


def _mirrored(x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirrored channel (x -> -x, stations reversed): its inlet is the outlet of (x, h)."""
    return -x[::-1], h[:, ::-1]


def recovery_flow(x: np.ndarray, h: np.ndarray, Pe: float, Ps: float, kappa: np.ndarray | float,
                  fluid: Fluid, friction: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) of the recovery model for the gaps h (m, shape (n_rows, nx)) and the pressures Pe at
    x[0] and Ps at x[-1]: p (n_rows, nx) in Pa, q (n_rows,) in m^2/s, q such that p(x_out) = Ps.
    Pe > Ps gives q > 0; Pe < Ps the flow towards x[0], q < 0, the forward flow of the mirrored
    channel with the pressures swapped (the module doc); Pe = Ps no flow."""
    if Pe < Ps:
        p, q = recovery_flow(*_mirrored(x, h), Ps, Pe, kappa, fluid, friction)
        return p[:, ::-1], -q
    rho = fluid.rho
    mu, i_s, inv2, I, kappa, hs2 = _terms(x, h, kappa, fluid, friction)
    jet = 0.5 * rho * (hs2 - inv2[:, 0])  # the inertial loss without recovery
    # recovery never takes more than 95 % of the jet's loss: a drop always needs a flux
    a = np.maximum(jet - 0.5 * rho * kappa * (hs2 - inv2[:, -1]), 0.05 * np.abs(jet))
    b = 12.0 * mu[:, 0] * I[:, -1]
    dp = Pe - Ps
    denominator = b + np.sqrt(b * b + 4.0 * a * dp)
    q = np.divide(2.0 * dp, denominator, out=np.zeros_like(denominator), where=denominator > 0)
    return recovery_profile(x, h, q, Pe, kappa, fluid, friction), q


def recovery_profile(x: np.ndarray, h: np.ndarray, q: np.ndarray, p_in: float, kappa: np.ndarray | float,
                     fluid: Fluid, friction: np.ndarray | float = 1.0) -> np.ndarray:
    """The pressure (n_rows, nx) of the recovery model for the fluxes q (n_rows,) and p(x_0) = p_in;
    the rows with q < 0 flow towards x[0]: the mirrored channel's profile, shifted to p(x_0) = p_in."""
    q = np.asarray(q, dtype=float)
    back = q < 0
    if np.any(back):
        kappa_rows = np.broadcast_to(np.asarray(kappa, dtype=float), q.shape)
        friction_rows = np.broadcast_to(np.asarray(friction, dtype=float), q.shape)
        p = np.empty(h.shape)
        fwd = ~back
        if np.any(fwd):
            p[fwd] = recovery_profile(x, h[fwd], q[fwd], p_in, kappa_rows[fwd], fluid, friction_rows[fwd])
        mirrored = recovery_profile(*_mirrored(x, h[back]), -q[back], 0.0, kappa_rows[back], fluid,
                                    friction_rows[back])[:, ::-1]
        p[back] = mirrored + (p_in - mirrored[:, :1])
        return p
    rho = fluid.rho
    mu, i_s, inv2, I, kappa, hs2 = _terms(x, h, kappa, fluid, friction)
    q = q[:, None]
    upstream = p_in - 0.5 * rho * q**2 * (inv2 - inv2[:, :1]) - 12.0 * mu * q * I
    p_s = np.take_along_axis(upstream, i_s[:, None], axis=1)
    downstream = p_s + kappa[:, None] * 0.5 * rho * q**2 * (hs2[:, None] - inv2) \
        - 12.0 * mu * q * (I - np.take_along_axis(I, i_s[:, None], axis=1))
    after = np.arange(x.size)[None, :] > i_s[:, None]
    return np.where(after, downstream, upstream)


def recovery_of(x: np.ndarray, h: np.ndarray, p: np.ndarray, q: np.ndarray, fluid: Fluid,
                friction: np.ndarray | float = 1.0) -> np.ndarray:
    """kappa of each slice (n_slices,) such that the recovery model (with the loss factor
    ``friction``) has the pressure rise of the given flow (p, q on gaps h) from the narrowest
    station to the outlet of the flow (x[-1]; x[0] for the slices with q < 0, which are taken on
    the mirrored channel); clipped to [0, 1]."""
    q = np.asarray(q, dtype=float)
    back = q < 0
    if np.any(back):
        friction_rows = np.broadcast_to(np.asarray(friction, dtype=float), q.shape)
        kappa = np.empty(q.shape)
        fwd = ~back
        if np.any(fwd):
            kappa[fwd] = recovery_of(x, h[fwd], p[fwd], q[fwd], fluid, friction_rows[fwd])
        xm, hm = _mirrored(x, h[back])
        kappa[back] = recovery_of(xm, hm, p[back][:, ::-1], -q[back], fluid, friction_rows[back])
        return kappa
    rho = fluid.rho
    mu = fluid.mu * np.broadcast_to(np.asarray(friction, dtype=float), (h.shape[0],))
    rows = np.arange(h.shape[0])
    i_s = np.argmin(h, axis=1)
    I = _loss_integral(x, h) if np.any(mu) else np.zeros_like(h)  # multiplied by mu = 0: not computed
    dyn = 0.5 * rho * q**2 * (h[rows, i_s] ** -2 - h[:, -1] ** -2)
    rise = p[:, -1] - p[rows, i_s] + 12.0 * mu * np.abs(q) * (I[:, -1] - I[rows, i_s])
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(dyn > 0, rise / dyn, 0.0)
    return np.clip(np.nan_to_num(kappa), 0.0, 1.0)


def model_sensitivity(x: np.ndarray, h: np.ndarray, Pe: float, Ps: float, fluid: Fluid, kappa: float,
                      stations: np.ndarray, rel_step: float = 1e-6,
                      friction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(dp(x_i)/dh(x_j), dq/dh(x_j)) of the recovery model at the imposed drop, for one slice gap
    h (nx,) and the gap stations j in ``stations``: shapes (nx, len(stations)) in Pa/m and
    (len(stations),) in m/s. One-sided differences that narrow the gap, so that the narrowest
    station stays the narrowest. Either sign of the drop (recovery_flow: Pe < Ps is the mirrored
    channel's flow, so these are the mirrored channel's sensitivities with the stations reversed)."""
    dh = rel_step * h[stations]
    H = np.repeat(h[None, :], stations.size + 1, axis=0)
    H[1 + np.arange(stations.size), stations] -= dh
    p, q = recovery_flow(x, H, Pe, Ps, kappa, fluid, friction)
    return ((p[1:] - p[0]) / (-dh)[:, None]).T, (q[1:] - q[0]) / (-dh)


class RecoveryFlow(FlowModel):
    """The recovery model as a flow model: closed form, no march (``marches`` stays 0)."""

    name = "recovery"

    field_ny = 41  # points across the gap of the implied velocity field (velocity_field)

    def __init__(self, fluid: Fluid = Fluid(), kappa: float = 0.3, friction: float = 0.0, nx: int = 400):
        self.fluid, self.kappa, self.friction, self.nx = fluid, float(kappa), float(friction), int(nx)

    def velocity_field(self, x, h, q, p_in: float = 0.0) -> FlowField:
        """The implied field of one slice (module doc): Poiseuille if friction > 0, else the plug."""
        x, h = single_slice(x, h)
        return self_similar_field(self.solve_flux(x, h, float(q), p_in), h[0],
                                  "poiseuille" if self.friction > 0 else "plug", self.field_ny)

    def stations(self, x_in: float, x_out: float) -> np.ndarray:
        return np.linspace(x_in, x_out, self.nx)

    def _solution(self, x, h, p, q) -> FlowSolution:
        zeros = np.zeros_like(h)
        return FlowSolution(x=x, p=p, q=q, tau_lower=zeros, tau_upper=zeros.copy(),
                            separation_x=[[] for _ in q], reattachment_x=[[] for _ in q], marches=0,
                            info={"model": self.name, "kappa": self.kappa})

    def solve_pressure_drop(self, x, h, p_in, p_out, q_guess=None) -> FlowSolution:
        x, h = check_channel(x, h)
        if p_in == p_out:
            return no_flow(x, h, p_in)
        if p_in < p_out:
            return mirror_solution(self.solve_pressure_drop(-x[::-1], h[:, ::-1], p_out, p_in), shift=0.0)
        p, q = recovery_flow(x, h, p_in, p_out, self.kappa, self.fluid, self.friction)
        return self._solution(x, h, p, q)

    def solve_flux(self, x, h, q, p_in: float = 0.0) -> FlowSolution:
        x, h = check_channel(x, h)
        q = np.broadcast_to(np.asarray(q, dtype=float), (h.shape[0],)).copy()
        if np.any(q < 0) and np.any(q > 0):
            return stack_solutions([self.solve_flux(x, h[k:k + 1], q[k:k + 1], p_in) for k in range(q.size)],
                                   info={"model": self.name})
        if np.any(q < 0):
            sol = self.solve_flux(-x[::-1], h[:, ::-1], -q, p_in=0.0)
            return mirror_solution(sol, shift=p_in - sol.p[:, -1])
        return self._solution(x, h, recovery_profile(x, h, q, p_in, self.kappa, self.fluid, self.friction), q)
