"""The coupled problem of one scene: a wall, a flow model, its warm start and what it costs."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..fluid.base import FlowModel, FlowSolution
from ..fluid.closure import closed_slices, solve_drop_closing
from ..foundation.errors import SolverError
from ..foundation.loading import LoadStep
from ..wall.base import Wall, check_open
from ..wall.capabilities import PlateContact

__all__ = ["CoupledProblem", "Counters", "LoadStep", "StepOutcome"]


@dataclass
class Counters:
    G_calls: int = 0  # evaluations of the fixed-point map
    fluid_marches: int = 0  # single-slice flow solves, as reported by the flow model
    monolithic_fallbacks: int = 0  # monolithic: load steps solved by the nested method instead
    predictor_fallbacks: int = 0  # steps solved again from the last state: the extrapolation failed

    def snapshot(self) -> tuple[int, int]:
        return self.G_calls, self.fluid_marches


@dataclass
class StepOutcome:
    """What a step solver returns for one load step: the accepted interface displacement and the
    flow on its geometry, judged by the same residual for every method."""

    d: np.ndarray
    flow: FlowSolution  # the flow of the accepted state's geometry
    converged: bool
    reason: str
    iterations: int
    residual: float  # max |R| (m) at the accepted state
    history: list[float] = field(default_factory=list)  # max |R| per iteration, m


class CoupledProblem:
    """d = G(d) = wall.displacement(P_ext, p(wall.gap(d))) (= wall.rest(P_ext) + wall.response(p) for a wall
    linear in the loads).

    The problem owns the warm start of the flow: every evaluation starts the flux root find from
    the fluxes of the previous one (``flux_guess``), so consecutive calls with nearby d are cheap;
    a solver that knows better fluxes hands them over with ``remember_fluxes``. ``last_flow`` is
    the flow of the latest evaluation.

    A slice whose narrowest gap is at or below ``closed_gap`` (m; None: no slice is ever closed)
    carries no flux (fluid/closure.py). A wall that rests on the plate (PlateContact) makes closing
    a state like any other; a wall that would cross it makes a state below the floor a closure
    (GapClosedError, ``check_closure``).
    """

    def __init__(self, flow: FlowModel, wall: Wall, h_floor: float | None = None, closed_gap: float | None = None):
        self.flow, self.wall, self.x = flow, wall, wall.x
        # Inside an evaluation the gap is kept admissible: an iterate that would close the
        # channel is evaluated with h = max(h, h_floor), so every method can step back from it;
        # a converged state that needs the floor is a closure (check_closure).
        self.h_floor = h_floor
        self.closed_gap = closed_gap
        self.counters = Counters()
        self._flux_guess: np.ndarray | None = None
        self.last_flow: FlowSolution | None = None
        self._rest_cache: tuple[float, np.ndarray] | None = None

    def fresh(self) -> "CoupledProblem":
        """The same flow model and wall (the wall's factor is reused) with new counters and no warm
        start at all (the flow model's and the wall's own memory are cleared too: Wall.reset), so
        that a method's cost and result do not depend on what was solved before it."""
        self.flow.reset_warm_start()
        self.wall.reset()
        return CoupledProblem(self.flow, self.wall, h_floor=self.h_floor, closed_gap=self.closed_gap)

    @property
    def size(self) -> int:
        return self.wall.size

    # -- warm start ---------------------------------------------------------------------------
    @property
    def flux_guess(self) -> np.ndarray | None:
        """The fluxes (n_slices,) the next flow solve starts from, or None."""
        return self._flux_guess

    def remember_fluxes(self, q: np.ndarray | None) -> None:
        """Start the next flow solves from the fluxes q (None: from the flow model's own guess)."""
        self._flux_guess = None if q is None else np.array(q, dtype=float)

    # -- evaluations --------------------------------------------------------------------------
    def rest(self, P_ext: float) -> np.ndarray:
        if self._rest_cache is None or self._rest_cache[0] != P_ext:
            self._rest_cache = (P_ext, self.wall.rest(P_ext))
        return self._rest_cache[1]

    def admissible_gap(self, d: np.ndarray) -> np.ndarray:
        """The gap the flow is solved on: the wall's, floored at h_floor when one is set."""
        h = self.wall.gap(d, check=self.h_floor is None)
        if self.h_floor is None:
            return h
        if not np.all(np.isfinite(h)):
            check_open(h, self.x, "iterate")  # raises GapClosedError: the step is cut
        return self.floored(h)

    def floored(self, h: np.ndarray) -> np.ndarray:
        """A gap as the flow is solved on it: h, floored at h_floor when one is set."""
        return h if self.h_floor is None else np.maximum(h, self.h_floor)

    def solve_flow(self, d: np.ndarray, step: LoadStep) -> FlowSolution:
        """The flow of the imposed drop on the geometry of d (a flux root find per slice)."""
        h = self.admissible_gap(d)
        if self.closed_gap is None:
            sol = self.flow.solve_pressure_drop(self.x, h, step.Pe, step.Ps, q_guess=self._flux_guess)
        else:
            sol = solve_drop_closing(self.flow, self.x, h, step.Pe, step.Ps, self.closed_gap,
                                     q_guess=self._flux_guess)
        self._flux_guess = sol.q.copy()
        self.counters.fluid_marches += sol.marches
        self.last_flow = sol
        return sol

    def solve_flow_flux(self, d: np.ndarray, step: LoadStep, q: np.ndarray) -> FlowSolution:
        """The flow for given slice fluxes (no root find): the monolithic variant's evaluation. A
        closed slice has no flux to impose: SolverError (the monolithic method solves that step
        nested instead)."""
        h = self.admissible_gap(d)
        if self.closed_gap is not None and closed_slices(h, self.closed_gap).any():
            raise SolverError("a slice is closed: its flux is not an unknown", reason="slice closed")
        sol = self.flow.solve_flux(self.x, h, q, p_in=step.Pe)
        self.counters.fluid_marches += sol.marches
        self.last_flow = sol
        return sol

    def G(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        sol = self.solve_flow(d, step)
        self.counters.G_calls += 1
        return self.wall.displacement(step.P_ext, sol.p)

    def residual(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        """R(d) = d - G(d), m."""
        return d - self.G(d, step)

    def check_closure(self, d: np.ndarray) -> None:
        """Raise GapClosedError when the accepted state ``d`` closes the channel through the plate
        (a wall that rests on the plate never does: its closed slices are a result)."""
        if self.wall.has(PlateContact):
            return
        floor = 0.0 if self.h_floor is None else self.h_floor
        h = self.wall.gap(d, check=False)
        if not np.all(h > floor):
            check_open(h - floor, self.x, "coupled state (gap below the admissibility floor)")
