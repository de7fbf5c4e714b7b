"""Results of a solved load ramp, as data: per load step and per run.

``StepResult`` holds what users read off a load step (sensor pressures, flux, h_c(z), A_c, the
flow profile of every slice) and what it cost and how it ended (iterations, marches, residual,
converged, reason); ``RunResult`` a whole ramp. ``to_dict`` gives the JSON of ``monolithic-fsi
run`` (SI units); ``curve(name)`` the values of one quantity along the ramp.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..coupling.problem import CoupledProblem
from ..coupling.ramp import StepRecord
from ..fluid.closure import closed_extent
from ..wall.capabilities import PlateContact
from ..foundation.geometry import Slices, constriction_area_slices, constriction_height
from .quantities import sensor_pressure, total_flux


@dataclass
class SliceFlow:
    """The flow of one slice on the stations (SI): pressure, gap, flux, wall shear stresses."""

    x: list[float]
    p: list[float]
    h: list[float]
    q: float
    tau_lower: list[float]
    tau_upper: list[float]
    separation_x: list[float]
    reattachment_x: list[float]


@dataclass
class StepResult:
    Pe: float  # Pa
    Ps: float  # Pa
    P_ext: float  # Pa
    Q: float  # m^3/s
    P_c0: float  # Pa, sensor p1 at x = 0
    P_c16: float  # Pa, sensor p2
    A_c: float  # m^2, integral of h_c(z) across the duct
    A_c_slices: float  # m^2, h_c of each slice times its width
    h_c: list[float]  # m, per slice
    x_c: list[float]  # m, where h_c is reached, per slice
    z: list[float]  # m, slice centres
    h_c_area: list[float]  # m, h_c(z) on the lines of A_c
    z_area: list[float]  # m
    flow: list[SliceFlow]
    iterations: int
    fluid_marches: int
    G_calls: int
    residual: float  # m, max |R| at the accepted state
    converged: bool
    reason: str
    residual_history: list[float] = field(default_factory=list)
    load_cuts: int = 0
    closed_slices: list[int] = field(default_factory=list)  # 0-based: the slices that carry no flux
    closed_x: list[float] | None = None  # m, [first, last] station of the closed stretch over those slices
    contact: dict | None = None  # the wall on the plate (a wall with PlateContact): contact_summary

    @property
    def closed(self) -> bool:
        """The duct is closed somewhere across it: a slice carries no flux."""
        return bool(self.closed_slices)

    @property
    def touching(self) -> bool:
        """The wall rests on the plate at some point (its contact force is positive)."""
        return bool(self.contact and self.contact["points"])

    def to_dict(self) -> dict:
        return asdict(self)


def contact_summary(state) -> dict:
    """The contact of a ``wall.contact.WallContactResult`` as a run's JSON holds it (SI): the points
    in contact, the extent of the contact along x and across z (m), its surface (m^2), the total
    force (N), the largest pressure (Pa), the smallest gap of the points off the plate (m), the
    complementarity residual (m) and the solver's iterations."""
    r = state.region()
    s = state.solution
    return {"points": r["points"], "x": list(r["x"]) if r["x"] else None, "z": list(r["z"]) if r["z"] else None,
            "area": float(r["area_m2"] or 0.0), "force": float(r["force_N"]),
            "max_pressure": float(r["max_pressure_Pa"]),
            "free_min_gap": float(state.free_min_gap) if np.isfinite(state.free_min_gap) else None,
            "residual": float(s.residual), "iterations": int(s.iterations)}


@dataclass
class RunTotals:
    method: str
    fluid_marches: int
    G_calls: int
    structure_solves: int
    monolithic_fallbacks: int
    predictor_fallbacks: int
    iterations: int
    wall_time_s: float


@dataclass
class Failure:
    """Why a ramp stopped: the failed load step, the method's reason (PETSc's converged reason for
    the SNES methods) and the residual history of its last attempt (m)."""

    message: str
    reason: str
    residual_history: list[float]
    load_step: int  # 1-based index of the failed step in the ramp
    Pe: float  # Pa, its inlet pressure


@dataclass
class RunResult:
    scene: str
    method: str
    flow_model: str
    complete: bool  # False: the ramp stopped at a failed load step (the steps before it are here)
    warnings: list[str]  # fidelity, the steps that did not converge, the PETSc options left unused
    steps: list[StepResult]
    totals: RunTotals
    failure: Failure | None = None  # set when complete is False
    options_left: list[str] = field(default_factory=list)  # PETSc options that PETSc never used

    @property
    def unconverged(self) -> list[int]:
        """The 0-based indices of the accepted steps that did not meet the convergence test."""
        return [i for i, s in enumerate(self.steps) if not s.converged]

    @property
    def converged(self) -> bool:
        """Every load step solved and every one met the convergence test."""
        return self.complete and not self.unconverged

    @property
    def closure(self) -> dict | None:
        """The first load steps at which the duct touches the plate, closes and opens again after
        closing, as events (None if it never touches nor closes): {"touch", "closed", "reopened"},
        each None or the step (1-based), its Pe (Pa) and where (contact extent, closed slices and
        stretch, m)."""
        touch = next((i for i, s in enumerate(self.steps) if s.touching), None)
        closed = next((i for i, s in enumerate(self.steps) if s.closed), None)
        if touch is None and closed is None:
            return None
        reopened = None if closed is None else next(
            (i for i in range(closed + 1, len(self.steps)) if not self.steps[i].closed), None)

        def event(i):
            if i is None:
                return None
            s = self.steps[i]
            return {"step": i + 1, "Pe": s.Pe, "P_ext": s.P_ext, "slices": list(s.closed_slices),
                    "closed_x": s.closed_x, "contact_x": s.contact["x"] if s.contact else None,
                    "contact_z": s.contact["z"] if s.contact else None, "Q": s.Q, "A_c": s.A_c}
        return {"touch": event(touch), "closed": event(closed), "reopened": event(reopened)}

    def curve(self, name: str) -> np.ndarray:
        """One quantity along the ramp, e.g. curve("A_c")."""
        return np.array([getattr(s, name) for s in self.steps], dtype=float)

    def to_dict(self) -> dict:
        return {**asdict(self), "converged": self.converged, "unconverged_steps": [i + 1 for i in self.unconverged],
                "closure": self.closure}


# The unit of every quantity of a run's JSON and CSV (SI; '1' for a number, '' for text).
UNITS = {"Pe": "Pa", "Ps": "Pa", "P_ext": "Pa", "Q": "m^3/s", "P_c0": "Pa", "P_c16": "Pa", "A_c": "m^2",
         "A_c_slices": "m^2", "h_c": "m", "x_c": "m", "z": "m", "h_c_area": "m", "z_area": "m",
         "flow.x": "m", "flow.p": "Pa", "flow.h": "m", "flow.q": "m^2/s", "flow.tau_lower": "Pa",
         "flow.tau_upper": "Pa", "flow.separation_x": "m", "flow.reattachment_x": "m", "iterations": "1",
         "fluid_marches": "1", "G_calls": "1", "residual": "m", "residual_history": "m", "load_cuts": "1",
         "totals.wall_time_s": "s", "failure.residual_history": "m", "failure.Pe": "Pa", "closed_slices": "1",
         "closed_x": "m", "contact.points": "1", "contact.x": "m", "contact.z": "m", "contact.area": "m^2",
         "contact.force": "N", "contact.max_pressure": "Pa", "contact.free_min_gap": "m", "contact.residual": "m",
         "contact.iterations": "1", "closure.*.Pe": "Pa", "closure.*.P_ext": "Pa", "closure.*.closed_x": "m",
         "closure.*.contact_x": "m", "closure.*.contact_z": "m", "closure.*.Q": "m^3/s", "closure.*.A_c": "m^2"}


def step_result(problem: CoupledProblem, slices: Slices, record: StepRecord, x_c16: float) -> StepResult:
    """The results of one solved load step."""
    o, st = record.outcome, record.step
    sol = o.flow
    h = problem.wall.gap(o.d, check=False)
    h_c, x_c = constriction_height(problem.x, h)
    z_area, hc_area = profile = problem.wall.constriction_profile(o.d)
    flows = [SliceFlow(x=sol.x.tolist(), p=sol.p[k].tolist(), h=h[k].tolist(), q=float(sol.q[k]),
                       tau_lower=sol.tau_lower[k].tolist(), tau_upper=sol.tau_upper[k].tolist(),
                       separation_x=list(sol.separation_x[k]) if sol.separation_x else [],
                       reattachment_x=list(sol.reattachment_x[k]) if sol.reattachment_x else [])
             for k in range(slices.count)]
    shut = list(sol.info.get("closed", []))
    extents = [e for k in shut if (e := closed_extent(problem.x, h[k], problem.closed_gap)) is not None]
    closed_x = [min(e[0] for e in extents), max(e[1] for e in extents)] if extents else None
    contact = (contact_summary(problem.wall.contact_state(st.P_ext, sol.p)) if problem.wall.has(PlateContact)
               else None)
    return StepResult(Pe=st.Pe, Ps=st.Ps, P_ext=st.P_ext, Q=total_flux(sol, slices),
                      P_c0=sensor_pressure(sol, slices, 0.0), P_c16=sensor_pressure(sol, slices, x_c16),
                      A_c=problem.wall.area(o.d, profile), A_c_slices=constriction_area_slices(h_c, slices),
                      h_c=h_c.tolist(), x_c=x_c.tolist(), z=slices.z.tolist(), h_c_area=np.asarray(hc_area).tolist(),
                      z_area=np.asarray(z_area).tolist(), flow=flows, iterations=o.iterations,
                      fluid_marches=record.fluid_marches, G_calls=record.G_calls, residual=o.residual,
                      converged=o.converged, reason=o.reason, residual_history=list(o.history),
                      load_cuts=record.cuts, closed_slices=shut, closed_x=closed_x, contact=contact)


def step_results(problem: CoupledProblem, slices: Slices, records: list[StepRecord], x_c16: float) -> list[StepResult]:
    return [step_result(problem, slices, r, x_c16) for r in records]
