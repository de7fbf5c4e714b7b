"""The clinical quantities of closure: the tube law A_c(P_ext) of the wall without flow, the
pressure-flow curve of a scene, and the critical pressure at which the duct closes, bracketed and
bisected on coupled solves (docs/closure.md: "The tube law", "The pressure-flow curve of a scene",
"The critical pressure").

The tube law (``tube_law``) is the wall alone under the water pressure P_ext (no air flow): for a
wall that rests on the plate (PlateContact) each point is the contact solve, past closure too
(the contact points, force and surface, A_c, the narrowest gap of every slice and the slices it
closes); a wall without contact has no state past the point where its gap reaches the plate, so
its tube law stops there and says so (``stopped``), with the closing P_ext interpolated linearly
between the last two points.

The critical pressure (``critical_pressure``) is the value of a control pressure at which an
event first happens: ``P_ext`` at a given inlet pressure Pe (the scene's ramp solved to that
Pe), or ``Pe`` at a given P_ext (the ramp to that Pe; inspiration is Pe < 0). The events are
``touch`` (a contact force on the plate), ``closed`` (some slice carries no flux: its narrowest
gap <= flow.closed_gap) and ``occluded`` (every slice closed: Q = 0). Each evaluation is a coupled
solve of its ramp from a cold start (the wall's factor reused), read at its last load step; the
event must happen at one end of the bracket and not at the other, and the bracket is halved until
its half-width is at most the tolerance: the result is its midpoint, within that half-width of
the switch of the computed event (assumed to switch once inside the bracket). When the event is
the same at both ends the result is "not bracketed", with the state at both ends; a solve that
fails stops the bisection, and the result says so with the failure (it is not taken for an
event). A wall without contact whose ramp fails because its gap crosses the plate is closed
there (the gap is below the admissibility floor, itself below flow.closed_gap): that counts as
the event ``closed`` (and ``occluded`` for a single slice); ``touch`` needs a wall that rests on
the plate.

The pressure-flow curve (``flow_curve``) is ``limitation.pressure_flow_curve`` on a scene's built
models, driven in expiration or inspiration, with which of its states are closed.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..case.build import Models
from ..case.results import contact_summary
from ..case.simulation import solve
from ..foundation.errors import GapClosedError, InputError, SolverError
from ..foundation.loading import LoadStep, ramp
from ..foundation.progress import silent
from ..scene import Scene, with_values
from ..wall.capabilities import PlateContact
from .limitation import PressureFlowCurve, driving_step, pressure_flow_curve

# the events a critical pressure bisects on, and what each means
EVENTS = {"touch": "the wall touches the plate (a contact force)",
          "closed": "a slice carries no flux (its narrowest gap <= flow.closed_gap)",
          "occluded": "every slice is closed (Q = 0)"}
# the control pressures, and the scene key whose range each must lie in
CONTROLS = {"P_ext": "loading.P_ext", "Pe": "loading.Pe_max"}


# ---- the tube law -------------------------------------------------------------------------------
@dataclass
class TubeLawPoint:
    """The wall under P_ext without flow (SI)."""

    P_ext: float  # Pa
    A_c: float  # m^2, the wall's A_c (Wall.area) of the state
    min_gap: list[float]  # m, the narrowest gap of each slice on the flow stations
    closed_slices: list[int]  # 0-based: the slices whose narrowest gap is <= closed_gap
    contact: dict | None  # a wall on the plate: case.results.contact_summary of its contact solve
    time_s: float = 0.0  # the wall's solve

    @property
    def touching(self) -> bool:
        return bool(self.contact and self.contact["points"])

    @property
    def closed(self) -> bool:
        return bool(self.closed_slices)


@dataclass
class TubeLaw:
    """A_c(P_ext) of a wall without flow; ``stopped``: why the scan ended before its last P_ext
    ("": it did not)."""

    wall: str  # the wall's class
    contact: bool  # the wall rests on the plate (PlateContact)
    closed_gap: float  # m
    requested: list[float]  # Pa, the P_ext asked for
    points: list[TubeLawPoint] = field(default_factory=list)
    stopped: str = ""
    closing_P_ext: float | None = None  # Pa, a wall without contact: where its narrowest gap reaches 0 (interpolated)
    failed: bool = False  # the scan stopped at a failed solve of the wall (not at closure)

    @property
    def P_ext(self) -> np.ndarray:
        return np.array([p.P_ext for p in self.points])

    @property
    def A_c(self) -> np.ndarray:
        return np.array([p.A_c for p in self.points])

    def first(self, what: str) -> tuple[float | None, float | None]:
        """(the last P_ext before, the first P_ext at) which the wall is ``what`` ("touching" or
        "closed"); None where the scan has no such point."""
        at = next((i for i, p in enumerate(self.points) if getattr(p, what)), None)
        if at is None:
            return (self.points[-1].P_ext if self.points else None), None
        return (self.points[at - 1].P_ext if at > 0 else None), self.points[at].P_ext

    def to_dict(self) -> dict:
        return {"wall": self.wall, "contact": self.contact, "closed_gap": self.closed_gap,
                "requested": list(self.requested), "points": [asdict(p) for p in self.points],
                "stopped": self.stopped, "failed": self.failed, "closing_P_ext": self.closing_P_ext,
                "first_touch": list(self.first("touching")), "first_closed": list(self.first("closed"))}


def _closed_gap(models: Models) -> float:
    g = models.problem.closed_gap
    return float(models.scene.flow.closed_gap if g is None else g)


def check_pressures(values, what: str) -> np.ndarray:
    """Finite values, strictly increasing, at least one: InputError naming ``what`` otherwise."""
    try:
        v = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected numbers (Pa), got {values!r}") from None
    if v.size < 1 or not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0):
        raise InputError(f"{what}: expected at least one finite value (Pa), strictly increasing; got "
                         f"{', '.join(f'{x:g}' for x in v) or 'none'}")
    return v


def check_tube_law(scene: Scene, P_exts, what: str = "tube law: P_ext") -> np.ndarray:
    """The water pressures of a tube law, checked before anything is solved: at least one, finite,
    strictly increasing, in loading.P_ext's range; InputError naming ``what`` otherwise."""
    P = check_pressures(P_exts, what)
    for v in (P[0], P[-1]):
        _in_range(scene, "P_ext", float(v), what)
    return P


def tube_law(models: Models, P_exts, progress=silent) -> TubeLaw:
    """A_c(P_ext) of the built wall without flow at the water pressures ``P_exts`` (Pa, strictly
    increasing, each >= 0: loading.P_ext's range), with the contact of a wall on the plate (module
    doc). A failed solve of the wall ends the scan (``failed``, ``stopped`` its message)."""
    P = check_tube_law(models.scene, P_exts)
    wall, closed_gap = models.wall, _closed_gap(models)
    contact = wall.has(PlateContact)
    out = TubeLaw(wall=type(wall).__name__, contact=contact, closed_gap=closed_gap, requested=P.tolist())
    wall.reset()
    for v in P:
        t0 = time.perf_counter()
        try:
            if contact:
                state = wall.contact_state(float(v))
                d, h, summary = state.d, state.gap, contact_summary(state)
            else:
                d = wall.rest(float(v))
                h, summary = wall.gap(d, check=False), None
        except SolverError as exc:
            out.stopped, out.failed = f"P_ext = {v:g} Pa: the wall's solve failed: {exc}", True
            break
        h_min = np.min(h, axis=1)
        if not contact and float(h_min.min()) <= 0.0:
            out.stopped = (f"the gap closes between P_ext = {out.points[-1].P_ext:g} and {v:g} Pa" if out.points
                           else f"the gap is closed at P_ext = {v:g} Pa") + \
                (f" (narrowest gap {h_min.min():.3e} m: the wall, {out.wall}, has no contact with the plate and "
                 "crosses it; wall.contact = 'plate' rests it there): the tube law stops")
            if out.points:
                a, b = out.points[-1], (float(v), float(h_min.min()))
                ga = min(a.min_gap)
                out.closing_P_ext = float(a.P_ext + (b[0] - a.P_ext) * ga / (ga - b[1]))
            break
        point = TubeLawPoint(P_ext=float(v), A_c=float(wall.area(d)), min_gap=h_min.tolist(),
                             closed_slices=np.flatnonzero(h_min <= closed_gap).tolist(), contact=summary,
                             time_s=time.perf_counter() - t0)
        out.points.append(point)
        c = point.contact
        progress(f"tube law: P_ext = {v:7.1f} Pa, A_c = {point.A_c * 1e6:8.4f} mm^2, narrowest gap "
                 f"{min(point.min_gap) * 1e3:9.5f} mm" + (f", closed slices {point.closed_slices}" if point.closed
                                                          else "")
                 + (f", contact: {c['points']} points, {c['force'] * 1e3:.4g} mN" if c and c["points"] else ""))
    if out.stopped:
        progress(f"tube law: {out.stopped}")
    return out


# ---- the pressure-flow curve --------------------------------------------------------------------
# how the duct is driven (studies/limitation.py): the upstream end held, the downstream one lowered
ORIENTATIONS = {"expiration": "from the inlet x_in to the outlet: Pe = upstream held, Ps = upstream - D",
                "inspiration": "from the outlet towards the inlet: Ps = upstream held, Pe = upstream - D"}


@dataclass
class FlowCurve:
    """Q against the driving pressure D of a scene (``limitation.pressure_flow_curve``), with how
    it was driven and which of its states are closed (a slice without flux)."""

    orientation: str
    upstream: float  # Pa, the pressure held at the upstream end
    P_ext: float  # Pa
    closed_gap: float  # m
    wall: str
    contact: bool  # the wall rests on the plate
    method: str  # the coupling method
    curve: PressureFlowCurve

    @property
    def closed(self) -> np.ndarray:
        """Per point: the narrowest gap is at or below closed_gap (a slice carries no flux)."""
        return self.curve.h_min <= self.closed_gap

    def to_dict(self) -> dict:
        steps = [driving_step(float(D), self.upstream, self.P_ext, self.orientation == "inspiration")
                 for D in self.curve.drop]
        return {"orientation": self.orientation, "orientation_meaning": ORIENTATIONS[self.orientation],
                "upstream": self.upstream, "P_ext": self.P_ext, "closed_gap": self.closed_gap, "wall": self.wall,
                "contact": self.contact, "method": self.method, **self.curve.to_dict(),
                "Pe": [s.Pe for s in steps], "Ps": [s.Ps for s in steps], "closed": self.closed.tolist()}


def flow_curve(models: Models, drops, *, orientation: str = "expiration", upstream: float = 0.0,
               P_ext: float | None = None, coupling=None, refine: int = 1) -> FlowCurve:
    """The pressure-flow curve of the built scene at the water pressure P_ext (None: the scene's),
    driven in ``orientation`` (ORIENTATIONS) with the upstream pressure held at ``upstream`` (Pa),
    by the scene's coupling unless ``coupling`` is given; its maximum refined ``refine`` times."""
    if orientation not in ORIENTATIONS:
        raise InputError(f"flow curve: orientation = {orientation!r}: unknown; allowed values are "
                         f"{', '.join(repr(o) for o in ORIENTATIONS)}")
    scene = models.scene
    P_ext = scene.loading.P_ext if P_ext is None else float(P_ext)
    _in_range(scene, "P_ext", P_ext, "flow curve: P_ext")
    if not math.isfinite(float(upstream)):
        raise InputError(f"flow curve: upstream = {upstream!r} Pa: expected a finite number")
    coupling = scene.coupling if coupling is None else coupling
    problem = models.problem.fresh()
    curve = pressure_flow_curve(problem, drops, upstream=float(upstream), P_ext=P_ext,
                                towards_inlet=orientation == "inspiration", coupling=coupling, refine=refine)
    return FlowCurve(orientation=orientation, upstream=float(upstream), P_ext=P_ext, closed_gap=_closed_gap(models),
                     wall=type(models.wall).__name__, contact=models.wall.has(PlateContact), method=coupling.method,
                     curve=curve)


# ---- the critical pressure ----------------------------------------------------------------------
@dataclass
class Evaluation:
    """One coupled solve of the critical-pressure search: the ramp to (Pe, P_ext), read at its last
    load step (SI; the numbers are None where the solve failed before it)."""

    control: float  # Pa, the value of the control pressure
    Pe: float  # Pa
    P_ext: float  # Pa
    event: bool | None  # the event happened at the last step (None: undecided, the solve failed)
    closed: bool | None
    touching: bool | None
    occluded: bool | None
    closed_slices: list[int] | None
    A_c: float | None  # m^2
    Q: float | None  # m^3/s
    min_gap: float | None  # m, the narrowest gap on the flow stations at the last step
    contact: dict | None
    iterations: int  # coupling iterations of the ramp (the steps it solved)
    fluid_marches: int
    steps: int  # load steps of the ramp
    solved_steps: int
    converged: bool  # every solved step met the convergence test
    wall_time_s: float
    error: str = ""  # the failure's message ("": solved)
    reason: str = ""
    gap_closed: bool = False  # the ramp failed because the gap crossed the plate (a wall without contact)
    bracket: tuple[float, float] | None = None  # Pa, the bracket after this evaluation


@dataclass
class CriticalPressure:
    """The control value at which the event first happens (module doc)."""

    control: str  # "P_ext" or "Pe"
    at: dict  # the other pressure: {"Pe": ...} or {"P_ext": ...}, Pa
    event: str
    bracket: tuple[float, float]  # Pa, as given
    tol: float  # Pa
    steps: int  # loading.steps: the load steps of each ramp (one for a ramp to Pe = 0)
    status: str = ""  # "found", "not bracketed" or "solver failure"
    value: float | None = None  # Pa, the midpoint of the final bracket ("found")
    half_width: float | None = None  # Pa, half the final bracket: value +- half_width
    final_bracket: tuple[float, float] | None = None  # Pa
    direction: str = ""  # "above" / "below": the side of the value on which the event happens
    message: str = ""
    evaluations: list[Evaluation] = field(default_factory=list)

    @property
    def found(self) -> bool:
        return self.status == "found"

    @property
    def failed(self) -> bool:
        return self.status == "solver failure"

    def to_dict(self) -> dict:
        return {"control": self.control, "at": dict(self.at), "event": self.event,
                "event_meaning": EVENTS[self.event], "bracket": list(self.bracket), "tol": self.tol,
                "steps": self.steps, "status": self.status, "value": self.value, "half_width": self.half_width,
                "final_bracket": None if self.final_bracket is None else list(self.final_bracket),
                "direction": self.direction, "message": self.message,
                "evaluations": [{**asdict(e), "bracket": None if e.bracket is None else list(e.bracket)}
                                for e in self.evaluations]}


def _in_range(scene: Scene, control: str, value: float, what: str) -> None:
    """InputError unless ``value`` lies in the range of the scene key of the control pressure."""
    key = CONTROLS[control]
    name = "Pe_max" if control == "Pe" else "P_ext"
    try:
        with_values(scene, loading={name: float(value)})
    except InputError as exc:
        raise InputError(f"{what} = {value:g} Pa: outside the range of {key} ({exc})") from None


def check_critical_input(scene: Scene, *, control: str, at: float | None, bracket, tol, event: str,
                         contact: bool) -> tuple[float, tuple[float, float], float]:
    """Every check of a critical-pressure search before anything is solved: (at, bracket, tol),
    with ``at`` the scene's value when None. ``contact``: the wall rests on the plate."""
    if control not in CONTROLS:
        raise InputError(f"critical pressure: control = {control!r}: unknown; allowed values are "
                         f"{', '.join(repr(c) for c in CONTROLS)} (the water pressure, or the inlet pressure)")
    if event not in EVENTS:
        raise InputError(f"critical pressure: event = {event!r}: unknown; allowed values are "
                         + ", ".join(f"{k!r} ({v})" for k, v in EVENTS.items()))
    if event == "touch" and not contact:
        raise InputError("critical pressure: event = 'touch' needs a wall that rests on the plate (wall.model = "
                         "'elastic', wall.kinematics = 'small', wall.contact = 'plate'); this wall has no contact: "
                         "use event 'closed'")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise InputError(f"critical pressure: tol = {tol!r}: expected a number of Pa in (0, inf)") from None
    if not (math.isfinite(tol) and tol > 0):
        raise InputError(f"critical pressure: tol = {tol!r} Pa: outside the allowed range (0, inf)")
    try:
        lo, hi = (float(v) for v in bracket)
    except (TypeError, ValueError):
        raise InputError(f"critical pressure: bracket = {bracket!r}: expected two numbers (lo, hi) in Pa") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise InputError(f"critical pressure: bracket = ({lo:g}, {hi:g}) Pa: expected finite lo < hi (an empty or "
                         "reversed bracket has nothing to bisect)")
    other = "Pe" if control == "P_ext" else "P_ext"
    if at is None:
        at = scene.loading.Pe_max if other == "Pe" else scene.loading.P_ext
    try:
        at = float(at)
    except (TypeError, ValueError):
        raise InputError(f"critical pressure: {other} = {at!r}: expected a number of Pa") from None
    for v in (lo, hi):
        _in_range(scene, control, v, f"critical pressure: bracket end {control}")
    _in_range(scene, other, at, f"critical pressure: {other}")
    return at, (lo, hi), tol


def ramp_to(scene: Scene, Pe: float, P_ext: float) -> list[LoadStep]:
    """The scene's ramp (loading.steps steps, its outlet law) to the inlet pressure Pe at the water
    pressure P_ext; one step at Pe = 0 (the rest state: every step of a ramp to 0 is the same)."""
    values = [0.0] if Pe == 0 else ramp(Pe, scene.loading.steps)
    return scene.load_steps(values, P_ext=P_ext)


def _gap_crossed(exc: BaseException) -> bool:
    while exc is not None:
        if isinstance(exc, GapClosedError):
            return True
        exc = exc.__cause__
    return False


def evaluate(models: Models, steps: list[LoadStep], event: str, coupling=None, control: float = float("nan")
             ) -> Evaluation:
    """One coupled solve of ``steps`` from a cold start, and the event at its last step."""
    fresh = replace(models, problem=models.problem.fresh())
    last_step = steps[-1]
    n_slices = models.slices.count
    t0 = time.perf_counter()
    try:
        res = solve(fresh, steps=steps, coupling=coupling)
        error, reason = "", ""
    except SolverError as exc:
        res, error, reason = exc.partial, str(exc), exc.reason
        crossed = _gap_crossed(exc) and not models.wall.has(PlateContact)
        solved = res.steps if res is not None else []
        totals = res.totals if res is not None else None
        closed = True if crossed else None
        occluded = (True if n_slices == 1 else None) if crossed else None
        decided = {"closed": closed, "occluded": occluded, "touch": None}[event]
        return Evaluation(control=control, Pe=last_step.Pe, P_ext=last_step.P_ext, event=decided, closed=closed,
                          touching=None, occluded=occluded, closed_slices=None, A_c=None, Q=None, min_gap=None,
                          contact=None, iterations=totals.iterations if totals else 0,
                          fluid_marches=totals.fluid_marches if totals else 0, steps=len(steps),
                          solved_steps=len(solved), converged=all(s.converged for s in solved),
                          wall_time_s=time.perf_counter() - t0, error=error, reason=reason, gap_closed=crossed)
    s = res.steps[-1]
    occluded = len(s.closed_slices) == n_slices
    flags = {"touch": s.touching, "closed": s.closed, "occluded": occluded}
    min_gap = float(min(min(f.h) for f in s.flow))  # on the flow stations, where closed_gap applies
    return Evaluation(control=control, Pe=s.Pe, P_ext=s.P_ext, event=bool(flags[event]), closed=s.closed,
                      touching=s.touching, occluded=occluded, closed_slices=list(s.closed_slices), A_c=s.A_c, Q=s.Q,
                      min_gap=min_gap, contact=s.contact, iterations=res.totals.iterations,
                      fluid_marches=res.totals.fluid_marches, steps=len(steps), solved_steps=len(res.steps),
                      converged=res.converged, wall_time_s=time.perf_counter() - t0)


def critical_pressure(models: Models, *, control: str = "P_ext", at: float | None = None, bracket=(0.0, 3000.0),
                      tol: float = 10.0, event: str = "closed", coupling=None, progress=silent) -> CriticalPressure:
    """The value of the control pressure (``P_ext`` at the inlet pressure ``at``, or ``Pe`` at the
    water pressure ``at``; None: the scene's loading.Pe_max / loading.P_ext) at which ``event``
    first happens, bisected in ``bracket`` (Pa) until half the bracket is at most ``tol`` (Pa), on
    coupled solves of the scene's ramp with ``coupling`` (default the scene's) (module doc). Bad
    input is an InputError before anything is solved."""
    scene = models.scene
    at, (lo, hi), tol = check_critical_input(scene, control=control, at=at, bracket=bracket, tol=tol, event=event,
                                             contact=models.wall.has(PlateContact))
    other = "Pe" if control == "P_ext" else "P_ext"
    out = CriticalPressure(control=control, at={other: at}, event=event, bracket=(lo, hi), tol=tol,
                           steps=scene.loading.steps)

    def run(v: float) -> Evaluation:
        Pe, P_ext = (at, v) if control == "P_ext" else (v, at)
        steps = ramp_to(scene, Pe, P_ext)
        e = evaluate(models, steps, event, coupling, control=v)
        out.evaluations.append(e)
        state = ("FAILED: " + e.error if e.event is None else
                 f"{event} = {'yes' if e.event else 'no'}" + (" (gap through the plate)" if e.gap_closed else ""))
        numbers = "" if e.A_c is None else (f", A_c = {e.A_c * 1e6:.4f} mm^2, Q = {e.Q:.4e} m^3/s, closed slices "
                                            f"{e.closed_slices}")
        progress(f"critical {control}: evaluation {len(out.evaluations)}: {control} = {v:g} Pa at {other} = {at:g} "
                 f"Pa ({len(steps)} steps): {state}{numbers}, {e.iterations} iterations, {e.wall_time_s:.1f} s")
        return e

    def failed(e: Evaluation, where: tuple[float, float]) -> CriticalPressure:
        out.status, out.final_bracket, e.bracket = "solver failure", where, where
        out.message = (f"the solve at {control} = {e.control:g} Pa failed ({e.reason or 'no reason'}): {e.error}; the "
                       f"bisection stopped with the bracket [{where[0]:g}, {where[1]:g}] Pa")
        return out

    e_lo = run(lo)
    if e_lo.event is None:
        return failed(e_lo, (lo, hi))
    e_hi = run(hi)
    if e_hi.event is None:
        return failed(e_hi, (lo, hi))
    e_lo.bracket = e_hi.bracket = (lo, hi)
    if e_lo.event == e_hi.event:
        out.status, out.final_bracket = "not bracketed", (lo, hi)

        def state(e):
            return (f"A_c = {e.A_c * 1e6:.4f} mm^2, Q = {e.Q:.4e} m^3/s" if e.A_c is not None
                    else "the gap crossed the plate")

        happens = "happens" if e_lo.event else "does not happen"
        out.message = (f"the event '{event}' {happens} at both ends of the bracket [{lo:g}, {hi:g}] Pa of {control} "
                       f"(at {other} = {at:g} Pa): {state(e_lo)} at {lo:g} Pa, {state(e_hi)} at {hi:g} Pa; the "
                       "critical value, if any, lies outside it")
        return out
    out.direction = "above" if e_hi.event else "below"
    while (hi - lo) / 2 > tol:
        mid = 0.5 * (lo + hi)
        e = run(mid)
        if e.event is None:
            return failed(e, (lo, hi))
        if e.event == e_lo.event:
            lo = mid
        else:
            hi = mid
        e.bracket = (lo, hi)
    out.status, out.final_bracket = "found", (lo, hi)
    out.value, out.half_width = 0.5 * (lo + hi), 0.5 * (hi - lo)
    out.message = (f"{event}: {control} = {out.value:g} +- {out.half_width:g} Pa at {other} = {at:g} Pa (the event "
                   f"happens {out.direction} it)")
    return out
