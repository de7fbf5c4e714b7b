"""The clinical quantities of closure (studies/closure.py, commands/closure.py, docs/closure.md):
the tube law against an independent contact solve, the critical pressure's bisection against
closed forms and against the tube law, bad input refused before anything is computed, and the
JSON of every closure command valid against the package's schema.

The closed form of the bisection: a wall on local springs (wall/spring.py), h = h0 + (p - P_ext)/k.
At rest (Pe = Ps = 0, no flow) its narrowest gap is min(h0) - P_ext / k, and a slice is closed when
that is <= closed_gap: the duct closes at P_ext* = k (min(h0) - closed_gap) exactly, which the
bisection must find within its half-bracket. With the Bernoulli jet flow driven forwards (Pe > Ps =
0) the jet holds the throat at Ps, so at a P_ext below P_ext* no inlet pressure closes the duct
(its narrowest gap stays >= min(h0) - P_ext / k > closed_gap): a Pe bracket is not bracketed.
(Past P_ext* with flow the discrete jet has more than one state, closed or open with the jet a
station downstream: docs/closure.md, "The critical pressure"; no closed form is asserted there.)
"""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from monolithic_fsi.case.build import H_FLOOR, build
from monolithic_fsi.commands import EXIT_INPUT, main
from monolithic_fsi.coupling.problem import CoupledProblem
from monolithic_fsi.foundation.errors import InputError
from monolithic_fsi.scene import load_scene
from monolithic_fsi.studies.closure import critical_pressure, tube_law
from monolithic_fsi.wall.capabilities import PlateContact
from monolithic_fsi.wall.spring import SpringWall

SCHEMA = Path(__file__).parents[1] / "monolithic_fsi" / "data" / "schema" / "results.schema.json"
COARSE = ["flow.nx=60", "flow.ny=30", "geometry.slices=3", "wall.n_circ=8", "wall.n_axial=6"]
COARSE_CLI = [a for kv in COARSE for a in ("--set", kv)]
K = 6e5  # Pa/m: the spring channel closes near 1100 Pa
CV = 1e-9  # m: the coupling's stopping test on the spring channel


def validate(path: Path) -> dict:
    import jsonschema

    data = json.loads(Path(path).read_text())
    jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    return data


@pytest.fixture(scope="module")
def replica():
    """The coarse replica with its linear wall resting on the plate (the default wall.contact)."""
    models = build(load_scene(None, COARSE))
    assert models.wall.has(PlateContact)
    yield models
    models.wall.close()


def spring_channel(extra=()):
    """The replica's stations and undeformed gap on local springs of stiffness K, Bernoulli flow,
    one slice, the outlet at Ps = 0 (module doc)."""
    scene = load_scene(None, ["wall.model='rigid'", "flow.model='bernoulli'", "geometry.slices=1",
                              "loading.outlet='constant'", "loading.Ps=0", "loading.steps=4", f"coupling.cv={CV}",
                              *extra])
    models = build(scene)
    x, h0 = models.x, models.wall.h0
    wall = SpringWall(x, h0, K, slice_z=models.slices.z, slice_width=models.slices.width)
    problem = CoupledProblem(models.flow, wall, h_floor=H_FLOOR * float(h0.min()), closed_gap=scene.flow.closed_gap)
    return replace(models, wall=wall, problem=problem)


# ---- (a) the tube law of the linear wall on the plate ---------------------------------------------
def test_the_tube_law_is_the_contact_solve_and_decreases_and_touches_where_the_bisection_says(replica):
    from monolithic_fsi.wall.contact import WallContact

    P = np.linspace(0.0, 2000.0, 11)
    law = tube_law(replica, P)
    assert not law.stopped and law.contact and [p.P_ext for p in law.points] == P.tolist()
    # an independent contact solve (a new WallContact: no warm start, its own columns) at each P_ext
    fresh = WallContact(replica.wall)
    for p in law.points:
        ref = fresh.solve(p.P_ext)
        assert p.A_c == pytest.approx(ref.A_c, rel=1e-12, abs=0)
        assert p.contact["points"] == int(ref.solution.active.sum())
        assert p.min_gap == pytest.approx(np.min(ref.gap, axis=1).tolist(), abs=1e-15)
        assert p.closed_slices == np.flatnonzero(np.min(ref.gap, axis=1) <= law.closed_gap).tolist()
    A = law.A_c
    assert np.all(np.diff(A) < 0) and A[-1] > 0  # decreasing, and open at the duct's sides past contact
    assert law.points[0].contact["points"] == 0 and law.points[-1].touching  # it reaches the plate in the scan

    # the bisection on 'touch' on coupled solves without flow (Pe = 0): the tube law agrees at both
    # ends of its final bracket (no contact at its lower end, contact at its upper end), and the first
    # contact of the tube law's grid lies above the result's lower end
    tol = 10.0
    r = critical_pressure(replica, control="P_ext", at=0.0, bracket=(0.0, 3000.0), tol=tol, event="touch")
    assert r.found and r.direction == "above" and r.half_width <= tol
    lo, hi = r.final_bracket
    ends = tube_law(replica, [lo, hi])
    assert not ends.points[0].touching and ends.points[1].touching
    before, first = law.first("touching")
    assert before <= r.value + r.half_width and first >= r.value - r.half_width
    # every evaluation is reported: its control, whether it touched, its A_c and iterations
    assert len(r.evaluations) == 2 + int(np.ceil(np.log2(3000.0 / (2 * tol))))
    for e in r.evaluations:
        alone = tube_law(replica, [e.control]).points[0]
        assert e.touching == alone.touching and e.event == alone.touching and e.iterations >= 0
        assert e.A_c == pytest.approx(alone.A_c, rel=1e-9)


def test_a_wall_without_contact_stops_its_tube_law_where_its_gap_closes():
    models = spring_channel()
    h_min = float(models.wall.h0.min())
    law = tube_law(models, np.linspace(0.0, 2000.0, 11))
    assert law.stopped and "gap closes" in law.stopped and not law.failed and not law.contact
    assert law.points[-1].P_ext < K * h_min <= law.points[-1].P_ext + 200.0
    # the springs are linear: the interpolated closing P_ext is k min(h0) to round-off
    assert law.closing_P_ext == pytest.approx(K * h_min, rel=1e-12)
    for p in law.points:
        assert min(p.min_gap) == pytest.approx(h_min - p.P_ext / K, rel=1e-12)
    with pytest.raises(InputError, match="touch"):
        critical_pressure(models, control="P_ext", at=0.0, bracket=(0.0, 2000.0), tol=1.0, event="touch")


# ---- (b) the bisection on the closed form ---------------------------------------------------------
def test_the_bisection_finds_the_closing_p_ext_of_the_spring_channel_at_rest():
    models = spring_channel()
    h_min = float(models.wall.h0.min())
    exact = K * (h_min - models.problem.closed_gap)
    tol = 1.0
    r = critical_pressure(models, control="P_ext", at=0.0, bracket=(0.0, 2000.0), tol=tol, event="closed")
    assert r.found and r.direction == "above" and r.half_width <= tol
    assert abs(r.value - exact) <= r.half_width
    lo, hi = r.final_bracket
    assert lo < exact <= hi
    assert len(r.evaluations) == 2 + int(np.ceil(np.log2(2000.0 / (2 * tol))))
    for e in r.evaluations:
        assert e.steps == 1 and e.Q in (0.0, None)  # a ramp to Pe = 0 is its rest state: one step, no flow
        if e.gap_closed:  # a wall without contact: past k (min h0 - floor) its rest state crosses the plate
            assert e.event and e.control > K * (h_min - models.problem.h_floor)
        else:
            assert e.closed == (e.control >= exact) == e.event
            assert e.min_gap == pytest.approx(h_min - e.control / K, rel=0, abs=1e-15)
    # 'occluded' is 'closed' for a single slice
    occ = critical_pressure(models, control="P_ext", at=0.0, bracket=(0.0, 2000.0), tol=tol, event="occluded")
    assert occ.found and abs(occ.value - exact) <= occ.half_width and occ.value == r.value


def test_an_event_that_does_not_happen_in_the_bracket_is_not_bracketed():
    models = spring_channel()
    exact = K * (float(models.wall.h0.min()) - models.problem.closed_gap)
    # the closed form's closure does not depend on Pe: below P_ext* no Pe closes the duct
    r = critical_pressure(models, control="Pe", at=0.5 * exact, bracket=(0.0, 800.0), tol=10.0, event="closed")
    assert r.status == "not bracketed" and r.value is None and len(r.evaluations) == 2
    assert not any(e.event for e in r.evaluations) and all(e.A_c is not None for e in r.evaluations)
    assert "does not happen at both ends" in r.message and "A_c =" in r.message


# ---- (c) bad input: exit 2, nothing written ------------------------------------------------------------
BAD = [
    (["pcrit", "--tol", "0"], "tol"),
    (["pcrit", "--tol", "-5"], "tol"),
    (["pcrit", "--bracket", "3000:0"], "bracket"),
    (["pcrit", "--bracket", "100:100"], "bracket"),
    (["pcrit", "--bracket", "0"], "--bracket"),
    (["pcrit", "--control", "Ps"], "control = 'Ps'"),
    (["pcrit", "--event", "shut"], "event = 'shut'"),
    (["pcrit", "--bracket=-100:1000"], "loading.P_ext"),
    (["pcrit", "--control", "Pe", "--bracket=-5000:0"], "loading.Pe_max"),
    (["pcrit", "--control", "Pe", "--at-pe", "100"], "--at-pe"),
    (["pcrit", "--event", "touch", "--set", "wall.contact='none'"], "touch"),
    (["tube-law", "--p-ext", "2000:0:x"], "--p-ext"),
    (["tube-law", "--p-ext", "500,100"], "strictly increasing"),
    (["tube-law", "--p-ext=-10:100:3"], "loading.P_ext"),
    (["flow-curve", "--drops", "0"], "--drops"),
    (["flow-curve", "--drops", "0,50,20"], "increasing"),
]


@pytest.mark.parametrize("argv, fragment", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_and_writes_nothing(argv, fragment, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["closure", *argv, *COARSE_CLI, "--output-dir", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT, err
    assert fragment in err
    assert not out.exists() or not any(out.iterdir())


# ---- (d) the JSON of each command validates against the schema -------------------------------------------
def test_the_closure_commands_write_schema_valid_sets(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["closure", "tube-law", *COARSE_CLI, "--p-ext", "0:2000:5", "--output-dir", str(out), "-q"]) == 0
    assert main(["closure", "pcrit", *COARSE_CLI, "--at-pe", "0", "--bracket", "1000:1600", "--tol", "50",
                 "--event", "touch", "--output-dir", str(out), "-q"]) == 0
    assert main(["closure", "flow-curve", *COARSE_CLI, "--set", "flow.model='bernoulli_poiseuille'", "--drops",
                 "0:400:3", "--refine", "0", "--output-dir", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "first contact between" in printed and "found: touch" in printed and "Q_max" in printed
    for kind in ("tube_law", "pcrit", "flow_curve"):
        doc = validate(out / f"replica_{kind}.json")
        assert doc["schema"] == f"monolithic_fsi.closure_{kind}" and doc["units"]
        manifest = validate(out / f"replica_{kind}.manifest.json")
        assert {f["name"] for f in manifest["files"]} == {f"replica_{kind}.{e}" for e in ("json", "csv", "png")}
    tube = json.loads((out / "replica_tube_law.json").read_text())
    assert tube["points"][-1]["contact"]["points"] > 0 and tube["first_touch"][1] is not None
    pcrit = json.loads((out / "replica_pcrit.json").read_text())
    assert pcrit["status"] == "found" and pcrit["half_width"] <= 50
    assert tube["first_touch"][0] <= pcrit["value"] + pcrit["half_width"]
