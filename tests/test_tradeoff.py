"""`monolithic-fsi tradeoff`: a tiny sweep on a coarse scene (table, plot, Pareto front, resume)."""
from __future__ import annotations

import json

import pytest

from monolithic_fsi.studies import tradeoff
from monolithic_fsi.studies.tradeoff import TradeoffSweep, Variant, pareto_front

COARSE = ["flow.nx=40", "flow.ny=16", "wall.element='hex1'", "wall.n_circ=5", "wall.n_axial=4",
          "geometry.slices=1", "loading.steps=3", "loading.Pe_max=400", "coupling.method='iqnils'"]
REF = ["flow.nx=60", "flow.ny=20", "coupling.cv=1e-9"]
VARIANTS = [Variant("as given", "baseline", ()),
            Variant("bernoulli", "flow", ("flow.model='bernoulli'",)),
            Variant("cv 0.1 mm", "coupling", ("coupling.cv=1e-4",))]


def make_sweep(tmp_path, variants=VARIANTS, **kw) -> TradeoffSweep:
    from monolithic_fsi.output.plots import tradeoff as figure

    return TradeoffSweep(None, list(COARSE), list(REF), list(variants), tmp_path, "t", isolated=False, figure=figure, **kw)


def test_pareto_front():
    pts = [(1.0, 0.5), (2.0, 0.1), (3.0, 0.2), (0.5, 0.9), (4.0, 0.01), (2.0, 0.3)]
    assert pareto_front(pts) == [3, 0, 1, 4]


def test_sweep_writes_table_plot_and_resumes(tmp_path, monkeypatch):
    calls = []
    real = tradeoff.solve_variant

    def counting(scene_arg, overrides, preset=None):
        calls.append(tuple(overrides))
        if len(calls) == 3 and interrupt["on"]:
            raise KeyboardInterrupt  # killed during the third solve (the second variant)
        return real(scene_arg, overrides, preset)

    interrupt = {"on": True}
    monkeypatch.setattr(tradeoff, "solve_variant", counting)
    with pytest.raises(KeyboardInterrupt):
        make_sweep(tmp_path).run()
    from test_trust import validate

    data = validate(tmp_path / "t.json")  # the one schema, with the sweep's provenance
    assert data["provenance"]["overrides"] == list(COARSE)
    assert [r["label"] for r in data["records"]] == ["reference", "as given"]  # streamed as computed
    assert (tmp_path / "t.md").is_file() and (tmp_path / "t.csv").is_file()

    interrupt["on"] = False
    calls.clear()
    summary = make_sweep(tmp_path).run()
    assert len(calls) == 2  # only the two variants left: resumed where it stopped
    rows = {r["label"]: r for r in summary["rows"]}
    assert set(rows) == {"reference", "as given", "bernoulli", "cv 0.1 mm"}
    for label in ("as given", "bernoulli", "cv 0.1 mm"):
        r = rows[label]
        assert r["status"] == "ok" and r["fluid_marches"] >= 0 and r["wall_time_s"] > 0
        for k in ("eps2_A", "epsmax_A", "eps2_P", "epsmax_P", "dAmax_rel"):
            assert 0 <= r[k] < (10 if k == "dAmax_rel" else 1), (label, k, r[k])
        assert r["eps2_A"] <= r["epsmax_A"] + 1e-15
    assert rows["reference"].get("epsmax_A", 0) == pytest.approx(0, abs=1e-15)
    # the front is non-dominated and the presets are the cheapest within their tolerance
    front = summary["front_A"]
    assert front and all(r["pareto_A"] for r in front)
    times = [tradeoff.cost_of(r) for r in front]
    errs = [r["epsmax_A"] for r in front]
    assert times == sorted(times) and errs == sorted(errs, reverse=True)
    for name, tol in (("fast", tradeoff.FAST_TOL), ("accurate", tradeoff.ACCURATE_TOL)):
        p = summary["presets"].get(name)
        ok = [r for r in summary["rows"] if r["kind"] == "variant" and r.get("epsmax_A") is not None
              and r["epsmax_A"] <= tol]
        assert (p is None) == (not ok)
        if p:
            assert tradeoff.cost_of(p) == min(tradeoff.cost_of(r) for r in ok)
    md = (tmp_path / "t.md").read_text()
    assert "Pareto front" in md and "| bernoulli |" in md and "## Presets" in md
    csv_lines = (tmp_path / "t.csv").read_text().splitlines()
    assert csv_lines[0].startswith("setting,knob,status") and len(csv_lines) == 5
    png = (tmp_path / "t.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # a third run has nothing to do
    calls.clear()
    make_sweep(tmp_path).run()
    assert calls == []
    # another scene (or reference) does not reuse the results
    other = TradeoffSweep(None, COARSE + ["wall.E=2e6"], list(REF), VARIANTS[:1], tmp_path, "t", isolated=False)
    other.run()
    assert len(calls) == 2


def test_failed_and_skipped_variants_are_reported(tmp_path):
    variants = [Variant("closes", "wall", ("wall.E=1e4", "loading.P_ext=1000", "coupling.max_cuts=0",
                                           "wall.contact='none'")),
                Variant("big grid", "grid", ("flow.nx=2000", "flow.ny=1000"))]
    summary = make_sweep(tmp_path, variants, max_cells=1e5).run()
    rows = {r["label"]: r for r in summary["rows"]}
    assert rows["closes"]["status"] == "failed" and "load step" in rows["closes"]["error"]
    assert rows["big grid"]["status"] == "skipped" and "max-cells" in rows["big grid"]["error"]
    assert "epsmax_A" not in rows["closes"]
    assert "failed: " in (tmp_path / "t.md").read_text()


def test_isolated_process_reports_memory():
    rec = tradeoff.solve_isolated(None, COARSE + ["loading.steps=1"])
    assert rec["status"] == "ok" and rec["peak_rss_mb"] > 10


def test_command_line(tmp_path, capsys):
    from monolithic_fsi.commands import main

    assert main(["tradeoff", "replica", *sum((["--set", s] for s in COARSE), []), "--reference", ",".join(REF),
                 "--quick", "--in-process", "--output-dir", str(tmp_path), "-q"]) == 0
    out = capsys.readouterr().out
    assert "## Presets" in out
    for ext in ("json", "csv", "md", "png"):
        assert (tmp_path / f"replica_tradeoff.{ext}").is_file()
    bad = tmp_path / "bad"
    assert main(["tradeoff", "--set", "wall.E=-1", "--output-dir", str(bad)]) == 2
    assert main(["tradeoff", "--only", "grids", "--output-dir", str(bad)]) == 2
    assert not bad.exists()  # bad input: nothing written


def test_presets_toml_loads_as_scene_tables():
    import tomllib

    from monolithic_fsi.scene import apply_preset, scene_from_dict

    summary = {"presets": {"fast": {"label": "x", "epsmax_A": 0.01, "cpu_time_s": 1.0,
                                    "overrides": ["coupling.method='iqnils'", "coupling.cv=1e-07", "flow.nx=50"]}}}
    data = tomllib.loads(tradeoff.presets_toml(summary))
    assert data["presets"]["fast"] == {"coupling": {"method": "iqnils", "cv": 1e-07}, "flow": {"nx": 50}}
    scene = scene_from_dict(apply_preset(data, "fast"))
    assert scene.coupling.method == "iqnils" and scene.flow.nx == 50
