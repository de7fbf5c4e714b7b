"""The command line: help everywhere, stdout for results, exit 2 for bad input."""
import json
import subprocess
import sys

import pytest

from monolithic_fsi.commands import main


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "monolithic_fsi", *args], capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


def test_help_on_every_command():
    for args in ([], ["scene"], ["scene", "show"], ["scene", "check"], ["run"]):
        code, out, _ = run_cli(*args, "--help")
        assert code == 0 and "usage:" in out


def test_scene_show_prints_the_replica(capsys):
    assert main(["scene", "show"]) == 0
    out = capsys.readouterr().out
    assert "[geometry]" in out and "D = 0.049" in out and "E = 1680000.0" in out and "paper" in out


def test_scene_check_negative_thickness_exits_2_naming_key_and_range(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[wall]\nthickness = -0.3e-3\n")
    code, out, err = run_cli("scene", "check", str(f))
    assert code == 2 and out == ""
    assert "wall.thickness" in err and "-0.0003" in err and "(0, inf)" in err


def test_scene_check_good_scene(tmp_path):
    code, out, _ = run_cli("scene", "check", "replica", "--set", "loading.P_ext=100")
    assert code == 0 and "is valid" in out


def test_rigid_bernoulli_run_writes_results(tmp_path):
    out_json = tmp_path / "r.json"
    code = main(["run", "--quiet", "--set", "wall.model=rigid", "--set", "flow.model=bernoulli",
                 "--output-dir", str(tmp_path), "--json", str(out_json)])
    assert code == 0
    data = json.loads(out_json.read_text())
    assert len(data["steps"]) == 8 and data["totals"]["fluid_marches"] == 0
    step = data["steps"][3]
    for key in ("Pe", "Ps", "Q", "P_c0", "P_c16", "A_c", "flow"):
        assert key in step
    assert set(step["flow"][0]) >= {"x", "p", "q", "tau_lower", "tau_upper", "separation_x"}
    assert (tmp_path / "replica_curves.csv").is_file() and (tmp_path / "replica_curves.png").is_file()


def test_mesh_command_writes_the_papers_mesh_and_its_parameters(tmp_path):
    import meshio

    out = tmp_path / "sub" / "paper.vtu"
    assert main(["mesh", "-o", str(out)]) == 0
    m = meshio.read(out)
    assert m.cells[0].type == "hexahedron" and len(m.cells[0].data) == 150
    params = json.loads(out.with_suffix(".json").read_text())
    assert params["elements"] == 150 and params["n_thick"] == 1 and params["window_a"] == 0.012
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temporary left


def test_rigid_rnsp_scene_solves_the_flow_only(tmp_path):
    # a rigid wall assembles no finite elements: the structure module is never imported
    script = (
        "import sys, json\n"
        "from monolithic_fsi.commands import main\n"
        f"code = main(['run', '-q', '--set', 'wall.model=rigid', '--set', 'loading.steps=3', '--output-dir', r'{tmp_path}'])\n"
        "assert code == 0\n"
        "print(json.dumps({'structure': 'monolithic_fsi.wall.elasticity' in sys.modules, 'skfem': 'skfem' in sys.modules}))\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"structure": False, "skfem": False}
    data = json.loads((tmp_path / "replica.json").read_text())
    steps = data["steps"]
    assert [s["Pe"] for s in steps] == [0.0, 400.0, 800.0]
    assert steps[0]["Q"] == 0.0 and 0 < steps[1]["Q"] < steps[2]["Q"]
    assert data["totals"]["fluid_marches"] > 0 and data["totals"]["structure_solves"] == 0
    assert len(steps[1]["flow"]) == 5 and steps[1]["flow"][2]["separation_x"]
