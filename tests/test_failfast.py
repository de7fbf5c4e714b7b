"""Failing fast: a load step that cannot converge is stopped by a named test (criteria.StepGuard)
within a budget, with its residual history, and the ramp's cost of a failing load step is bounded.

The problems are built to have a known behaviour. A spring wall (wall/spring.py: d = (P_ext - p) / k
on every station) under a flow whose pressure is linear in the wall's displacement,
p = Pe + a (h - h0) = Pe - a d, has the fixed-point map G(d) = (P_ext - Pe) / k + g d with the gain
g = a / k, whose Picard iteration (SNES nrichardson, the segregated scheme) has the residual
R_k = g^k R_0 exactly: it diverges geometrically for g > 1 and keeps |R| constant for g = -1. Each
flow solve reports one march per slice, so the marches of a solve are its evaluations times the
slices. A flow whose pressure jumps where the wall crosses a displacement (a map with no fixed
point) stops every method.
"""
import math

import numpy as np
import pytest

from monolithic_fsi.coupling.criteria import (DIVERGENCE_RUN, STAGNATION_RATIO, BudgetExhausted, MarchBudget,
                                              ProgressTest, StepGuard)
from monolithic_fsi.coupling.problem import CoupledProblem, LoadStep
from monolithic_fsi.coupling.ramp import solve_ramp
from monolithic_fsi.coupling.registry import make_solver
from monolithic_fsi.coupling.settings import coupling_settings
from monolithic_fsi.fluid.base import FlowModel, FlowSolution, Fluid
from monolithic_fsi.foundation.errors import SolverError
from monolithic_fsi.wall.spring import SpringWall

K = 1e8  # Pa/m, spring stiffness
NS, NX = 2, 5  # slices, stations
P_EXT = -1000.0  # Pa: the rest state moves the wall away from the plate (no floor is ever met)
STEP = LoadStep(Pe=100.0, Ps=0.0, P_ext=P_EXT)


class LinearFlow(FlowModel):
    """p = Pe + a (h - h0) on every station (a in Pa/m), one march per slice; ``jump``: instead,
    p = Pe + jump where the mean displacement exceeds ``d_jump`` and Pe - jump elsewhere."""

    name = "linear test flow"

    def __init__(self, h0, a=0.0, jump=0.0, d_jump=0.0):
        self.fluid, self.h0, self.a, self.jump, self.d_jump = Fluid(), h0, a, jump, d_jump

    def stations(self, x_in, x_out):
        return np.linspace(x_in, x_out, NX)

    def _solution(self, x, h, Pe):
        if self.jump:
            p = Pe + np.where(np.mean(self.h0 - h) > self.d_jump, self.jump, -self.jump) * np.ones_like(h)
        else:
            p = Pe + self.a * (h - self.h0)
        z = np.zeros_like(h)
        return FlowSolution(x=x, p=p, q=np.zeros(h.shape[0]), tau_lower=z, tau_upper=z.copy(),
                            separation_x=[[] for _ in h], reattachment_x=[[] for _ in h], marches=h.shape[0])

    def solve_pressure_drop(self, x, h, p_in, p_out, q_guess=None):
        return self._solution(x, h, p_in)

    def solve_flux(self, x, h, q, p_in=0.0):
        return self._solution(x, h, p_in)


def problem(gain=0.0, jump=0.0):
    x = np.linspace(0.0, 0.01, NX)
    h0 = np.full((NS, NX), 1e-3)
    flow = LinearFlow(h0, a=gain * K, jump=jump, d_jump=-1e-5)
    return CoupledProblem(flow, SpringWall(x, h0, K), h_floor=1e-6)


def solve(pb, method, **keys):
    """One load step from the rest state: (StepOutcome or the SolverError, the problem's counters)."""
    settings = coupling_settings(method=method, cv=1e-12, **keys)
    with make_solver(settings) as solver:
        solver.start(pb)
        try:
            return solver.solve_step(pb, STEP, pb.rest(P_EXT)), pb.counters
        except SolverError as exc:
            return exc, pb.counters


def first_above(factor: float, gain: float) -> int:
    """The first k with |g|^k > factor."""
    return math.floor(math.log(factor) / math.log(abs(gain))) + 1


# ---- the test itself ------------------------------------------------------------------------------
def test_the_progress_test_on_histories_of_known_shape():
    test = ProgressTest(divergence_factor=10.0, stagnation_window=4)
    assert test.verdict([1.0, 0.5, 0.2, 0.1, 0.05, 0.02]) == ""  # converging
    # one wild iterate, then back: not a divergence (IQN-ILS restarts from its best iterate)
    assert test.verdict([1.0, 1e6, 0.5]) == ""
    assert test.verdict([1.0, 20.0, 30.0]).startswith("diverged: max|R| above 10 x the step's first")
    assert "not finite" in test.verdict([1.0, 0.5, float("nan")])
    flat = [1.0, 0.3, 0.3, 0.2, 0.2, 0.2]  # the smallest of the last 4 (0.2) is not below 0.5 x 0.3
    assert test.verdict(flat[:-1]) == ""  # (a window before it: 0.2 < 0.5 x 1.0)
    assert test.verdict(flat).startswith("stagnated: max|R| fell by less than a factor 2 over the last 4")
    assert ProgressTest().verdict([1.0, 1e9, 1e9, 1e9] + [1.0] * 30) == ""  # off by default
    assert STAGNATION_RATIO == 0.5 and DIVERGENCE_RUN == 2


# ---- Picard on a gain > 1: diverged ---------------------------------------------------------------
def test_picard_on_a_gain_above_one_stops_as_diverged_at_the_iteration_the_gain_gives():
    gain, factor = 2.0, 10.0
    out, counters = solve(problem(gain), "nrichardson", divergence_factor=factor, stagnation_window=0,
                          max_iterations=50)
    assert not out.converged
    assert "DIVERGED_DTOL" in out.reason and "diverged: max|R| above 10 x the step's first" in out.reason
    # R_k = g^k R_0: the last DIVERGENCE_RUN iterates above factor x R_0 first at k = first_above + 1
    k = first_above(factor, gain) + DIVERGENCE_RUN - 1
    assert out.iterations == k and len(out.history) == k + 1
    np.testing.assert_allclose(out.history, out.history[0] * gain ** np.arange(k + 1), rtol=1e-9)
    assert counters.fluid_marches == NS * counters.G_calls and counters.G_calls == k + 1
    assert all(math.isfinite(v) for v in out.history) and "nan" not in out.reason.lower()


def test_aitken_stops_on_a_map_with_no_fixed_point_as_stagnated():
    window = 5
    out, _ = solve(problem(jump=2000.0), "aitken", stagnation_window=window, divergence_factor=0.0,
                   max_iterations=200)
    assert not out.converged and out.reason.startswith("stagnated: max|R| fell by less than a factor 2 over the "
                                                        f"last {window} iterations")
    h = out.history
    assert window < len(h) < 200 and min(h[-window:]) > STAGNATION_RATIO * min(h[:-window])
    assert ProgressTest(stagnation_window=window).verdict(h[:-1]) == ""  # the first iteration it holds


# ---- Picard on a gain of -1: stagnated, exactly one window in -------------------------------------
@pytest.mark.parametrize("method", ["nrichardson", "iqnils"])
def test_an_oscillating_or_jumping_map_stops_as_stagnated_after_the_window(method):
    window = 6
    pb = problem(gain=-1.0) if method == "nrichardson" else problem(jump=2000.0)
    out, counters = solve(pb, method, stagnation_window=window, divergence_factor=0.0, max_iterations=100,
                          jacobian="none")
    assert not out.converged and "stagnated: max|R| fell by less than a factor 2 over the last 6" in out.reason
    if method == "nrichardson":  # |R_k| = |R_0|: the test holds once the history is one window long
        assert "DIVERGED_USER" in out.reason
        assert out.iterations == window and counters.G_calls == window + 1
        np.testing.assert_allclose(out.history, out.history[0], rtol=1e-9)
    else:
        assert window < len(out.history) < 100
        h = out.history
        assert min(h[-window:]) > STAGNATION_RATIO * min(h[:-window])


# ---- the march budget -----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["segregated", "aitken", "iqnils", "nrichardson", "newtonls", "monolithic"])
def test_the_march_budget_stops_every_method_with_its_reason_and_history(method):
    budget = 4  # marches per slice: every evaluation costs one per slice, so 4 evaluations
    out, counters = solve(problem(jump=2000.0), method, march_budget=budget, stagnation_window=0,
                          divergence_factor=0.0, max_iterations=100, iterations=100, jacobian="none")
    reason = out.reason
    assert "march budget 8 (4 per slice) reached" in reason, reason
    assert not getattr(out, "converged", False)
    assert counters.fluid_marches == budget * NS  # stopped at the evaluation that spent it
    assert isinstance(out, BudgetExhausted) or "DIVERGED_FUNCTION_COUNT" in reason or method == "aitken"
    assert out.history and all(math.isfinite(v) for v in out.history)


def test_the_budget_is_per_slice():
    pb = problem()
    assert MarchBudget(7).limit(pb) == 7 * NS and MarchBudget(0).limit(pb) == 0
    guard = StepGuard(budget=MarchBudget(3))
    guard.begin(pb)
    pb.G(pb.rest(P_EXT), STEP)
    pb.G(pb.rest(P_EXT), STEP)
    assert guard.spent == 2 * NS and guard.exhausted() == ""
    pb.G(pb.rest(P_EXT), STEP)
    assert guard.exhausted().startswith("march budget 6 (3 per slice) reached: 6 fluid marches spent")
    with pytest.raises(BudgetExhausted):
        guard.spend()


# ---- the ramp: a failing load step is cut, at a bounded cost --------------------------------------
def test_a_failing_load_step_is_cut_and_costs_max_cuts_plus_one_stopped_solves():
    window, cuts = 5, 2
    pb = problem(gain=-1.0)
    settings = coupling_settings(method="nrichardson", cv=1e-12, stagnation_window=window, divergence_factor=0.0,
                                 max_cuts=cuts, predictor="constant")
    with pytest.raises(SolverError) as info:
        solve_ramp(pb, [STEP], settings)
    err = info.value
    msg = str(err)
    assert f"load step 1 (Pe = 100 Pa) did not converge after {cuts} cut(s)" in msg
    assert msg.count("stagnated: max|R| fell by less than a factor 2") == cuts + 1
    assert "stagnated" in err.reason and len(err.history) == window + 1
    # every sub-step fails at once (the map oscillates at any load), so no sub-step is kept: the
    # load step costs its max_cuts + 1 stopped solves, each of window + 1 evaluations
    assert pb.counters.G_calls == (cuts + 1) * (window + 1)


def test_a_cut_goes_on_from_the_sub_steps_it_solved():
    # a map that converges (gain 0.5) below Pe = 60 Pa and jumps (no fixed point) above: the first
    # sub-step of two converges, the second fails; the next cut solves only the last two quarters
    class Switching(LinearFlow):
        def _solution(self, x, h, Pe):
            self.jump = 2000.0 if Pe > 60.0 else 0.0
            return super()._solution(x, h, Pe)

    x = np.linspace(0.0, 0.01, NX)
    h0 = np.full((NS, NX), 1e-3)
    pb = CoupledProblem(Switching(h0, a=0.5 * K, d_jump=-1e-5), SpringWall(x, h0, K), h_floor=1e-6)
    solved = []

    class Recording(type(make_solver(coupling_settings(method="aitken")))):
        def solve_step(self, problem, step, d0):
            out = super().solve_step(problem, step, d0)
            solved.append((step.Pe, out.converged))
            return out

    settings = coupling_settings(method="aitken", cv=1e-12, stagnation_window=5, max_cuts=2, max_iterations=100)
    with pytest.raises(SolverError):
        solve_ramp(pb, [STEP], settings, solver=Recording(make_solver(settings).settings))
    assert solved == [(100.0, False), (50.0, True), (100.0, False), (75.0, False)]


def test_a_closure_met_on_the_way_names_the_failed_load_step():
    # at the full increment the map converges to a state through the plate (a strong suction
    # C below Pe = 100 Pa: the floored gap holds it there), at the halves it has no fixed point
    # (a jump): the halves stop as stagnated, and the load step is reported as closed, with the
    # closure's reason, the stagnations listed after it
    class ClosingOrJumping(LinearFlow):
        def _solution(self, x, h, Pe):
            if Pe > 75.0:
                self.jump = 0.0
                sol = super()._solution(x, h, Pe)
                sol.p[:] -= 1e5
                return sol
            self.jump = 2000.0
            return super()._solution(x, h, Pe)

    x = np.linspace(0.0, 0.01, NX)
    h0 = np.full((NS, NX), 1e-3)
    pb = CoupledProblem(ClosingOrJumping(h0, a=0.5 * K, d_jump=-1e-5), SpringWall(x, h0, K), h_floor=1e-6)
    settings = coupling_settings(method="aitken", cv=1e-12, stagnation_window=5, max_cuts=2, max_iterations=100)
    with pytest.raises(SolverError) as info:
        solve_ramp(pb, [STEP], settings)
    msg = str(info.value)
    assert "load step 1 (Pe = 100 Pa) gap closed after 2 cut(s)" in msg
    assert "closure with 1 sub-step(s)" in msg and msg.count("stagnated: max|R| fell by less than a factor 2") == 2
    assert info.value.reason == "gap closed"
