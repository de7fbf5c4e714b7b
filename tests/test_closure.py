"""Closure as a result: slices that carry no flux, the wall resting on the plate in a coupled ramp,
and the run reporting where the duct closed (docs/closure.md, docs/outputs.md)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from monolithic_fsi.fluid.base import Fluid
from monolithic_fsi.fluid.bernoulli import Bernoulli
from monolithic_fsi.fluid.closure import closed_extent, closed_pressure, closed_slices, solve_drop_closing

SCHEMA = Path(__file__).parents[1] / "monolithic_fsi" / "data" / "schema" / "results.schema.json"
RHO = 1.2


def channel(throats, nx=81):
    """Slices of a 2D channel with the throat gaps ``throats`` (m) at x = 0, inlet gap 4 mm."""
    x = np.linspace(-0.01, 0.01, nx)
    h = np.array([4e-3 - (4e-3 - t) * np.exp(-(x / 2e-3) ** 2) for t in throats])
    return x, h


def test_a_closed_slice_carries_no_flux_and_the_others_their_own_flow():
    x, h = channel([1e-3, 5e-6, 0.5e-3])
    h[1, 38:43] = 2e-6  # a closed stretch of five stations
    model = Bernoulli(Fluid(rho=RHO))
    sol = solve_drop_closing(model, x, h, 300.0, 0.0, closed_gap=1e-5)
    assert sol.info["closed"] == [1] and sol.q[1] == 0.0
    alone = model.solve_pressure_drop(x, h[[0, 2]], 300.0, 0.0)
    assert np.array_equal(sol.q[[0, 2]], alone.q) and np.array_equal(sol.p[[0, 2]], alone.p)
    # the closed slice: the air at rest on either side (to the resistance of the open gap, 1e-9 of the
    # film's here), linear over the closed stretch (a uniform film: the trapezoid is exact)
    p = sol.p[1]
    shut = np.flatnonzero(h[1] <= 1e-5)
    wide = h[1] >= 1e-3
    assert np.allclose(p[wide & (x < 0)], 300.0, rtol=0, atol=1e-6) and np.allclose(p[wide & (x > 0)], 0.0, atol=1e-6)
    slope = np.diff(p[shut]) / np.diff(x[shut])
    assert np.allclose(slope, slope[0], rtol=1e-9) and slope[0] < 0
    assert closed_extent(x, h[1], 1e-5) == (x[shut[0]], x[shut[-1]])
    assert closed_extent(x, h[0], 1e-5) is None
    # no slice closed: the model's own solution, untouched
    both = solve_drop_closing(model, x, h[[0, 2]], 300.0, 0.0, closed_gap=1e-5)
    assert both.info["closed"] == [] and np.array_equal(both.q, alone.q)
    # reversed flow: the same on the mirrored side
    rev = solve_drop_closing(model, x, h, 0.0, 300.0, closed_gap=1e-5)
    assert rev.q[1] == 0.0 and rev.p[1][0] == 0.0 and rev.p[1][-1] == 300.0


def test_the_flux_falls_continuously_to_zero_as_a_slice_closes():
    """Above twice the closure gap a slice carries the model's flow (Bernoulli: q = h_s sqrt(2 D /
    (rho (1 - h_s^2 / h_in^2))) exactly, the throat on a station); between the closure gap and
    twice it the flux is w times that, w = h_s / closed_gap - 1, so it reaches 0 continuously at
    the closure gap; below, none. The flow it neglects is at most the inviscid h sqrt(2 D / rho) of
    a gap of 2 closed_gap."""
    D, cg = 400.0, 1e-5
    model = Bernoulli(Fluid(rho=RHO))

    def flux(h_s):
        x, h = channel([h_s], nx=161)
        return solve_drop_closing(model, x, h, D, 0.0, closed_gap=cg).q[0], h[0, 0]

    for h_s in (2.0 * cg, 3.0 * cg, 1.5 * cg, 1.001 * cg):
        q, h_in = flux(h_s)
        exact = h_s * np.sqrt(2 * D / (RHO * (1 - (h_s / h_in) ** 2)))
        assert q == pytest.approx(min(1.0, h_s / cg - 1.0) * exact, rel=1e-12)
        if h_s <= 2 * cg:  # (1 - h_s^2 / h_in^2)^(-1/2) - 1 is below 1e-4 here
            assert q <= 1.0001 * 2 * cg * np.sqrt(2 * D / RHO)
    assert flux(0.999 * cg)[0] == 0.0 and flux(1.001 * cg)[0] < 1e-3 * flux(2 * cg)[0]


def test_the_closed_pressure_is_exact_on_a_uniform_film_and_continuous_in_the_gap():
    x = np.sort(np.random.default_rng(1).uniform(-1e-2, 1e-2, 41))
    p = closed_pressure(x, np.full(x.size, 3e-6), 1e-5, 100.0, -50.0)
    assert np.allclose(p, 100.0 - 150.0 * (x - x[0]) / (x[-1] - x[0]), rtol=0, atol=1e-11)
    # a station that joins the closed stretch moves the pressure by as little as its gap moves
    xs, h = channel([5e-6], nx=81)
    h = h[0]
    i = int(np.argmin(h)) + 3
    for side in (1.0 - 1e-9, 1.0 + 1e-9):
        g = h.copy()
        g[i] = 1e-5 * side
        base = h.copy()
        base[i] = 1e-5
        assert np.max(np.abs(closed_pressure(xs, g, 1e-5, 100.0, 0.0) - closed_pressure(xs, base, 1e-5, 100.0, 0.0))) \
            < 1e-6
    assert closed_slices(h[None, :], 1e-5).tolist() == [True]


# ---- the coupled replica -----------------------------------------------------------------------
COARSE = ["flow.nx=60", "flow.ny=30", "geometry.slices=3", "wall.n_circ=8", "wall.n_axial=6"]


@pytest.fixture(scope="module")
def resting():
    """The coarse replica at P_ext = 1500 Pa, expiration to 800 Pa in 4 steps: the latex rests on the
    plate at rest."""
    from monolithic_fsi.case.simulation import run_scene
    from monolithic_fsi.scene import load_scene

    return run_scene(load_scene(None, COARSE + ["loading.P_ext=1500", "loading.steps=4"]))


def test_the_replica_closed_at_rest_runs_its_ramp_with_the_wall_on_the_plate(resting):
    r = resting
    assert r.complete and r.converged
    first = r.steps[0]
    assert first.touching and first.closed and first.Q == 0.0
    c = first.contact
    assert c["points"] >= 1 and c["force"] > 0 and c["residual"] <= 1e-12 and c["max_pressure"] > 0
    # the centre slice is closed, the sides stay open: A_c > 0 (the window's clamped sides)
    assert 1 in first.closed_slices and first.A_c > 0
    for s in r.steps:
        # a closed slice carries no flux; every slice's gap stays on or above the plate at the contact
        # points (the probe lines between them may dip by the interpolation only)
        assert all(s.flow[k].q == 0.0 for k in s.closed_slices)
        if s.contact and s.contact["points"]:  # on the window, off its clamped rim (|x| < window_a = 12 mm)
            assert -12e-3 < s.contact["x"][0] <= s.contact["x"][1] < 12e-3
    ev = r.closure
    assert ev["touch"]["step"] == 1 and ev["closed"]["step"] == 1 and ev["closed"]["slices"] == first.closed_slices
    # the flux rises with Pe once the slices that are open carry it
    Q = r.curve("Q")
    assert np.all(np.diff(Q) > 0)


def test_without_contact_the_same_state_is_a_failed_step():
    from monolithic_fsi.case.simulation import run_scene
    from monolithic_fsi.foundation.errors import SolverError
    from monolithic_fsi.scene import load_scene

    with pytest.raises(SolverError, match="gap closed"):
        run_scene(load_scene(None, COARSE + ["loading.P_ext=1500", "loading.steps=2", "wall.contact='none'",
                                             "coupling.max_cuts=0"]))


def test_run_reports_the_closure_and_exits_0(tmp_path, capsys):
    import jsonschema

    from monolithic_fsi.commands import main

    args = ["run", "--quiet", "--output-dir", str(tmp_path), "--set", "output.png=false", "--set", "output.vtu=false",
            "--set", "loading.P_ext=1500", "--set", "loading.steps=2", "--set", "loading.Pe_max=200"]
    for kv in COARSE:
        args += ["--set", kv]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "touches the plate at Pe = 0 Pa (step 1, P_ext = 1500 Pa)" in out
    assert "closed at Pe = 0 Pa (step 1)" in out
    data = json.loads((tmp_path / "replica.json").read_text())
    jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    assert data["closure"]["closed"]["step"] == 1 and data["steps"][0]["contact"]["points"] >= 1


def test_a_closure_gap_below_the_numerical_floor_is_refused_before_anything_is_built(tmp_path, capsys):
    from monolithic_fsi.commands import main

    assert main(["run", "--quiet", "--output-dir", str(tmp_path / "out"), "--set", "flow.closed_gap=1e-7"]) == 2
    assert "flow.closed_gap = 1e-07 m: must be above the coupling's numerical floor" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert main(["run", "--quiet", "--output-dir", str(tmp_path / "out"), "--set", "flow.closed_gap=-1e-6"]) == 2
    assert "flow.closed_gap" in capsys.readouterr().err


def test_the_dynamics_refuse_a_wall_resting_on_the_plate():
    from monolithic_fsi.dynamics.runs import build_reduced
    from monolithic_fsi.foundation.errors import SolverError
    from monolithic_fsi.scene import load_scene

    with pytest.raises(SolverError, match=r"do not model the wall resting on the plate: at P_ext = 1500 Pa"):
        build_reduced(load_scene(None, COARSE + ["loading.P_ext=1500"]))
