"""The one interface that every flow model implements.

A *channel* is the 2D duct of one slice: the flat plate at y = 0 and the wall at y = h(x) > 0,
from the inlet x[0] to the outlet x[-1]. Slices of a scene share the stations x and the imposed
pressures, and are solved together: ``h`` has shape (n_slices, nx).

Units are SI throughout: x, h in m; p in Pa (gauge, relative to the atmosphere); q is the flux per
unit width in m^2/s; wall shear stresses in Pa.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Fluid:
    """Air properties. Defaults: standard air near 20 C (assumed, docs/assumptions.md)."""

    rho: float = 1.2  # kg/m^3
    nu: float = 1.5e-5  # kinematic viscosity, m^2/s

    @property
    def mu(self) -> float:
        return self.rho * self.nu


@dataclass
class FlowSolution:
    """Result of one flow solve for all slices of a scene."""

    x: np.ndarray  # (nx,) stations, m
    p: np.ndarray  # (ns, nx) pressure on the stations, Pa; p[:, 0] is the inlet pressure
    q: np.ndarray  # (ns,) flux per unit width, m^2/s (negative: flow towards the inlet)
    tau_lower: np.ndarray  # (ns, nx) wall shear stress on the plate, Pa (> 0 for forward flow)
    tau_upper: np.ndarray  # (ns, nx) wall shear stress on the wall y = h, Pa (> 0 forward)
    # per slice, m: the points of both walls, sorted (RNSP separates on the plate at the same x as
    # on the wall, by the Prandtl transposition symmetry of its equations: the x then appears
    # twice); per wall in info["walls"] where the model provides it
    separation_x: list[list[float]] = field(default_factory=list)
    reattachment_x: list[list[float]] = field(default_factory=list)
    marches: int = 0  # number of single-slice flow solves (marches, or Newton solves) used
    info: dict = field(default_factory=dict)  # model-specific diagnostics (iterations, ...)

    def pressure_at(self, x0: float) -> np.ndarray:
        """Pressure of every slice at x = x0 (linear interpolation), Pa, shape (ns,)."""
        return np.array([np.interp(x0, self.x, p_k) for p_k in self.p])


def stack_solutions(sols: list[FlowSolution], info: dict | None = None) -> FlowSolution:
    """One FlowSolution of several slices from single-slice solutions on the same stations."""
    return FlowSolution(x=sols[0].x, p=np.vstack([s.p for s in sols]), q=np.concatenate([s.q for s in sols]),
                        tau_lower=np.vstack([s.tau_lower for s in sols]),
                        tau_upper=np.vstack([s.tau_upper for s in sols]),
                        separation_x=[row for s in sols for row in s.separation_x],
                        reattachment_x=[row for s in sols for row in s.reattachment_x],
                        marches=sum(s.marches for s in sols), info=info or {})


class FlowModel(ABC):
    """A steady 2D channel-flow model: the contract every flow model of the package keeps.

    * ``fluid`` (a :class:`Fluid`) and ``name`` are attributes of every model.
    * ``stations(x_in, x_out)``: the stations x (m) on which the model wants the gap.
    * ``solve_pressure_drop(x, h, p_in, p_out, q_guess=None)`` imposes p(x[0]) = p_in and
      p(x[-1]) = p_out on every slice of ``h`` (shape (n_slices, nx)) and finds each slice's flux.
      p_in > p_out gives q > 0; p_in < p_out reversed flow, q < 0 (the mirrored channel); p_in =
      p_out no flow, q = 0 and p = p_in everywhere, with no march. ``q_guess`` (n_slices,) is an
      optional start of the flux root find; a model may also keep its own warm start.
    * ``solve_flux(x, h, q, p_in=0.0)`` imposes the fluxes (scalar or (n_slices,), of either sign,
      slices flowing both ways allowed) and the inlet pressure, no root find.
    * Both return a :class:`FlowSolution` on the given stations; ``marches`` counts the single-slice
      flow solves spent (the cost the coupling reports). Bad input raises InputError; a flow the
      model cannot solve raises SolverError with its reason.
    * ``reset_warm_start()`` forgets what earlier solves left for later ones, so that a run's cost
      does not depend on what was solved before it.
    """

    name: str = "abstract"
    fluid: Fluid

    def reset_warm_start(self) -> None:
        """Forget the warm start of earlier solves (stateless models: nothing to forget)."""

    @abstractmethod
    def stations(self, x_in: float, x_out: float) -> np.ndarray:
        """The x stations (m) on which this model wants the gap h to be given."""

    @abstractmethod
    def solve_pressure_drop(self, x: np.ndarray, h: np.ndarray, p_in: float, p_out: float,
                            q_guess: np.ndarray | None = None) -> FlowSolution:
        """The flow of every slice for the imposed inlet and outlet pressures (Pa)."""

    @abstractmethod
    def solve_flux(self, x: np.ndarray, h: np.ndarray, q: np.ndarray | float,
                   p_in: float = 0.0) -> FlowSolution:
        """The flow of every slice for the imposed fluxes (m^2/s) and inlet pressure (Pa)."""


def no_flow(x: np.ndarray, h: np.ndarray, p: float, info: dict | None = None) -> FlowSolution:
    """The solution of an imposed drop of zero: no flux, the pressure p everywhere, no march."""
    ns = h.shape[0]
    return FlowSolution(x=x, p=np.full(h.shape, float(p)), q=np.zeros(ns), tau_lower=np.zeros(h.shape),
                        tau_upper=np.zeros(h.shape), separation_x=[[] for _ in range(ns)],
                        reattachment_x=[[] for _ in range(ns)], marches=0, info=dict(info or {}))


def mirror_solution(sol: FlowSolution, shift) -> FlowSolution:
    """Map a solution on the mirrored channel (x -> -x, stations reversed) back to the original
    channel, adding ``shift`` (Pa, scalar or per slice) to the pressure: how every model solves a
    flow towards the inlet with its forward solver."""
    shift = np.asarray(shift, dtype=float).reshape(-1, 1) if np.ndim(shift) else shift
    return FlowSolution(
        x=-sol.x[::-1], p=sol.p[:, ::-1] + shift, q=-sol.q, tau_lower=-sol.tau_lower[:, ::-1],
        tau_upper=-sol.tau_upper[:, ::-1],
        separation_x=[sorted(-s for s in row) for row in sol.separation_x],
        reattachment_x=[sorted(-s for s in row) for row in sol.reattachment_x],
        marches=sol.marches, info=dict(sol.info, mirrored=True))


def check_channel(x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate stations and gaps; return them as float arrays, h with shape (ns, nx).

    Raises InputError naming the cause: non-finite values, x not strictly increasing, h <= 0.
    """
    x = np.asarray(x, dtype=float)
    h = np.atleast_2d(np.asarray(h, dtype=float))
    if x.ndim != 1 or x.size < 3:
        raise InputError(f"channel stations x: need a 1D array of at least 3 points, got shape {x.shape}")
    if h.shape[-1] != x.size:
        raise InputError(f"channel gap h: last dimension {h.shape[-1]} does not match {x.size} stations")
    if not np.all(np.isfinite(x)):
        raise InputError("channel stations x: non-finite values (NaN or inf)")
    if not np.all(np.isfinite(h)):
        bad = np.argwhere(~np.isfinite(h))[0]
        raise InputError(f"channel gap h: non-finite value at slice {bad[0]}, x = {x[bad[1]]:.6g} m")
    if np.any(np.diff(x) <= 0):
        i = int(np.argmax(np.diff(x) <= 0))
        raise InputError(f"channel stations x: must be strictly increasing, x[{i}] = {x[i]:.6g} m >= x[{i+1}] = {x[i+1]:.6g} m")
    if np.any(h <= 0):
        k, i = np.argwhere(h <= 0)[0]
        raise InputError(f"channel gap h: must be > 0 m (the channel is closed), got h = {h[k, i]:.6g} m "
                         f"at slice {k}, x = {x[i]:.6g} m")
    return x, h


def sign_changes(x: np.ndarray, f: np.ndarray, direction: int) -> list[float]:
    """x positions where f crosses zero: direction=-1 from + to - (separation), +1 from - to +."""
    s = np.sign(f)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    out = []
    for i in idx:
        if (direction < 0 and f[i] > 0) or (direction > 0 and f[i] < 0):
            out.append(float(x[i] - f[i] * (x[i + 1] - x[i]) / (f[i + 1] - f[i])))
    return out
