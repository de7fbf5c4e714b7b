"""The coupled problem of one scene: a wall, a flow model, and what every evaluation costs."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..fluid.base import FlowModel, FlowSolution
from .interface import Wall, check_open


@dataclass
class LoadStep:
    """The imposed quantities of one load step."""

    Pe: float  # inlet pressure, Pa
    Ps: float  # outlet pressure, Pa
    P_ext: float  # water pressure, Pa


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
    """What a solver returns for one load step."""

    d: np.ndarray
    flow: FlowSolution  # the flow of the accepted iterate's geometry
    converged: bool
    reason: str
    iterations: int
    residual: float  # max |R| (m) at the end, on the same quantity for every method
    history: list[float] = field(default_factory=list)  # max |R| per iteration, m


class CoupledProblem:
    """d = G(d) = wall.rest(P_ext) + wall.response(p(wall.gap(d))).

    The flow is warm-started from the previous evaluation (its flux), so consecutive calls with
    nearby d are cheap. ``last_flow`` is the flow of the latest evaluation.
    """

    def __init__(self, flow: FlowModel, wall: Wall, x: np.ndarray, h_floor: float | None = None):
        self.flow, self.wall, self.x = flow, wall, np.asarray(x, dtype=float)
        # Inside an evaluation the gap is kept admissible: an iterate that would close the
        # channel is evaluated with h = max(h, h_floor), so every method can step back from it;
        # a converged state that needs the floor is a closure (check_closure).
        self.h_floor = h_floor
        self.counters = Counters()
        self.q_guess: np.ndarray | None = None
        self.last_flow: FlowSolution | None = None
        self._rest_cache: tuple[float, np.ndarray] | None = None

    @property
    def size(self) -> int:
        return self.wall.size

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
        return np.maximum(h, self.h_floor)

    def solve_flow(self, d: np.ndarray, step: LoadStep) -> FlowSolution:
        h = self.admissible_gap(d)
        sol = self.flow.solve_pressure_drop(self.x, h, step.Pe, step.Ps, q_guess=self.q_guess)
        self.q_guess = sol.q.copy()
        self.counters.fluid_marches += sol.marches
        self.last_flow = sol
        return sol

    def solve_flow_flux(self, d: np.ndarray, step: LoadStep, q: np.ndarray) -> FlowSolution:
        """The flow for given slice fluxes (no root find): the monolithic variant's evaluation."""
        h = self.admissible_gap(d)
        sol = self.flow.solve_flux(self.x, h, q, p_in=step.Pe)
        self.counters.fluid_marches += sol.marches
        self.last_flow = sol
        return sol

    def G(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        sol = self.solve_flow(d, step)
        self.counters.G_calls += 1
        return self.rest(step.P_ext) + self.wall.response(sol.p)

    def check_closure(self, d: np.ndarray) -> None:
        """Raise GapClosedError when the accepted state ``d`` closes the channel."""
        floor = 0.0 if self.h_floor is None else self.h_floor
        h = self.wall.gap(d, check=False)
        if not np.all(h > floor):
            check_open(h - floor, self.x, "coupled state (gap below the admissibility floor)")

    def residual(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        """R(d) = d - G(d), m."""
        return d - self.G(d, step)
