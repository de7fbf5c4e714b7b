"""Results a user can trust: every bad input is caught before anything is computed (exit 2, one
message naming the parameter and what is allowed, no output written); a run says which load
steps did not converge (summary, warnings, CSV; --strict: exit 3); a failed run writes its reason
and residual history; every JSON file carries its provenance and validates against the one
schema; a command's files are written as a set (docs/outputs.md)."""
import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from monolithic_fsi.commands import EXIT_INPUT, EXIT_SOLVER, main
from monolithic_fsi.foundation.io import FileSet, atomic_write_text

SCHEMA = Path(__file__).parents[1] / "monolithic_fsi" / "data" / "schema" / "results.schema.json"
MESHES = Path(__file__).parents[1] / "meshes"
RIGID = ["--set", "wall.model=rigid", "--set", "flow.model=bernoulli"]
SMALL = ["--set", "flow.nx=60", "--set", "flow.ny=40", "--set", "wall.n_circ=6", "--set", "wall.n_axial=4",
         "--set", "geometry.slices=3", "--set", "loading.steps=4", "--set", 'wall.element="hex2"']


def validate(path: Path) -> dict:
    import jsonschema

    data = json.loads(Path(path).read_text())
    jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    return data


def listing(directory: Path) -> set[str]:
    return {p.name for p in directory.iterdir()} if directory.exists() else set()


# ------------------------------------------------------------------------------------ bad input
def _bad_inputs(tmp: Path):
    """(command line, fragment of the message) of bad inputs; each must exit 2 and write nothing."""
    (tmp / "a_file").write_text("x")
    (tmp / "a_dir").mkdir()
    (tmp / "latin1.toml").write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    (tmp / "garbage.vtu").write_text("not a mesh")
    import meshio

    m = meshio.read(MESHES / "replica_15x10x1.vtu")
    m.points = m.points * 1e3  # the same mesh in mm
    meshio.write(tmp / "in_mm.vtu", m)
    out = ["--output-dir", str(tmp / "out")]
    snes = ["--set", 'coupling.method="anderson"']
    return [
        (["run", *RIGID, *snes, *out, "--", "-snes_type", "bogus"], "-snes_type bogus"),
        (["run", *RIGID, *snes, *out, "--", "-snes_atol", "abc"], "-snes_atol abc"),
        (["run", *RIGID, *snes, *out, "--", "snes_atol", "1e-3"], "'snes_atol' is not an option"),
        (["run", *RIGID, *snes, "--set", 'coupling.petsc_options.snes_max_it="many"', *out], "-snes_max_it many"),
        (["run", *RIGID, "--output-dir", str(tmp / "a_file")], "--output-dir"),
        (["run", *RIGID, "--output-dir", str(tmp / "a_file" / "sub")], "is a file"),
        (["run", *RIGID, *out, "--json", str(tmp / "a_dir")], "--json"),
        (["run", str(tmp / "latin1.toml"), *out], "not UTF-8"),
        (["run", "--set", f'wall.mesh="{tmp / "garbage.vtu"}"', *out], "could not be read"),
        (["run", "--set", f'wall.mesh="{tmp / "in_mm.vtu"}"', *out], "does not fit the scene's window"),
        (["run", *RIGID, "--set", "geometry.x_c16=0.02", *out], "geometry.x_c16"),
        (["run", *RIGID, "--set", "loading.steps=0", *out], "loading.steps"),
        (["scene", "check", "--set", f'wall.mesh="{tmp / "in_mm.vtu"}"'], "does not fit"),
        (["scene", "check", *snes, "--", "-snes_type", "bogus"], "-snes_type bogus"),
        (["compare", *RIGID, "--slices", "5,x", *out], "--slices"),
        (["compare", *RIGID, "--methods", "anderson,qn", *out, "--", "-snes_linesearch_type", "nope"],
         "-snes_linesearch_type nope"),
        (["compare", *RIGID, "--methods", "anderson,bogus", *out], "coupling.method = 'bogus'"),
        (["stability", *RIGID, *out], "wall.model = 'rigid'"),
        (["dynamic", "--output-dir", str(tmp / "a_file")], "--output-dir"),
        (["validate", "--quick", "--output-dir", str(tmp / "a_file")], "--output-dir"),
        (["validate", "--quick", "--output-dir", str(tmp / "out"), "--docs", str(tmp / "a_dir")], "--docs"),
        (["mesh", "-o", str(tmp / "a_dir" / "x.txt")], "-o"),
        (["mesh", "-o", str(tmp / "a_file" / "m.vtu")], "is not a directory"),
        (["tradeoff", "--quick", "--output-dir", str(tmp / "a_file")], "--output-dir"),
        (["run", *out, "--set", "wall.contact_tol=-1e-9"], "wall.contact_tol"),
        (["run", *out, "--set", "wall.contact='table'"], "wall.contact = 'table'"),
        (["closure", "pcrit", *out, "--bracket", "3000:0"], "bracket"),
        (["closure", "pcrit", *out, "--tol", "-1"], "tol"),
        (["closure", "pcrit", *out, "--control", "E"], "control"),
    ]


def test_every_bad_input_exits_2_with_one_message_and_writes_nothing(tmp_path, capsys):
    cases = _bad_inputs(tmp_path)
    before = listing(tmp_path)
    for argv, fragment in cases:
        code = main(argv)
        err = capsys.readouterr().err
        assert code == EXIT_INPUT, (argv, code, err)
        lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and fragment in lines[0], (argv, err)
        assert "Traceback" not in err and "\n[0] " not in err, err  # PETSc's call trace is not the message
        assert listing(tmp_path) == before, (argv, listing(tmp_path) - before)  # nothing written, no directory made
        assert listing(tmp_path / "a_dir") == set()


def test_a_mesh_file_of_the_scene_builds_the_same_wall_as_the_generated_mesh():
    """The mesh check accepts the scene's own mesh, and the probe density follows the mesh: the
    paper's mesh read from meshes/ gives the generated wall's gaps to round-off."""
    from monolithic_fsi.case.build import build
    from monolithic_fsi.scene import load_scene

    common = ["wall.n_circ=15", "wall.n_axial=10", "wall.n_thick=1", 'wall.element="hex1"']
    generated = build(load_scene(None, common))
    read = build(load_scene(None, common[:3] + ['wall.element="hex1"', "wall.n_circ=3",
                                                f'wall.mesh="{MESHES / "replica_15x10x1.vtu"}"']))
    d = generated.wall.rest(300.0)
    assert np.max(np.abs(read.wall.gap(read.wall.rest(300.0)) - generated.wall.gap(d))) < 1e-12


def test_tradeoff_never_overwrites_another_scenes_sweep(tmp_path, capsys):
    sweep = tmp_path / "replica_tradeoff.json"
    atomic_write_text(sweep, json.dumps({"fingerprint": "0123456789abcdef", "scene": "other.toml", "base": [],
                                         "reference": [], "records": []}))
    before = sweep.read_bytes()
    code = main(["tradeoff", "--quick", "--in-process", "--output-dir", str(tmp_path), "-q"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and "holds the sweep of another scene" in err and "--fresh" in err
    assert sweep.read_bytes() == before and listing(tmp_path) == {"replica_tradeoff.json"}


# ------------------------------------------------------------------------------ convergence policy
def test_unconverged_steps_are_stated_in_summary_warnings_csv_and_strict_exits_3(tmp_path, capsys):
    """The paper's scheme with one iteration per step cannot meet cv = 1e-3 mm on a flowing step
    (the first change is the whole load increment's deflection): every such step is named."""
    argv = ["run", *SMALL, "--set", 'coupling.method="segregated"', "--set", "coupling.iterations=1",
            "--output-dir", str(tmp_path), "-q"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    data = validate(tmp_path / "replica.json")
    bad = data["unconverged_steps"]
    assert bad and data["converged"] is False and data["complete"] is True
    assert f"{len(bad)} of {len(data['steps'])} load steps NOT converged" in out
    for i in bad:
        assert any(w.startswith(f"load step {i} ") and "did not converge" in w for w in data["warnings"])
        assert f"warning: load step {i} " in err
    with open(tmp_path / "replica_curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [i + 1 for i, r in enumerate(rows) if r["converged"] == "False"] == bad
    assert float(rows[-1]["residual [m]"]) == pytest.approx(data["steps"][-1]["residual"])
    assert main([*argv, "--strict"]) == EXIT_SOLVER
    err = capsys.readouterr().err
    assert "--strict" in err and "did not meet the convergence criterion" in err
    assert (tmp_path / "replica.json").is_file()  # the results are written either way


def test_a_converged_run_says_so_and_passes_strict(tmp_path, capsys):
    argv = ["run", *SMALL, "--set", 'coupling.method="anderson"', "--output-dir", str(tmp_path), "-q", "--strict",
            "--", "-snes_anderson_mm", "3"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    data = validate(tmp_path / "replica.json")
    assert data["converged"] is True and data["unconverged_steps"] == []
    assert "all 4 load steps converged" in out
    # an option PETSc never used (misspelt) is reported, as PETSc's -options_left would
    assert data["options_left"] == ["snes_anderson_mm"] and "-snes_anderson_mm" in err
    assert data["provenance"]["petsc_options"] == {"snes_anderson_mm": "3"}


def test_a_failed_run_writes_its_reason_and_residual_history(tmp_path, capsys):
    argv = ["run", *SMALL, "--set", 'coupling.method="anderson"', "--set", "coupling.max_iterations=1",
            "--set", "coupling.max_cuts=0", "--output-dir", str(tmp_path), "-q"]
    assert main(argv) == EXIT_SOLVER
    err = capsys.readouterr().err
    data = validate(tmp_path / "replica.json")
    f = data["failure"]
    assert data["complete"] is False and f["load_step"] == len(data["steps"]) + 1
    assert "DIVERGED_MAX_IT" in f["reason"] and "reason: DIVERGED_MAX_IT" in err
    assert len(f["residual_history"]) == 2 and f["residual_history"][-1] > 1e-6  # PETSc's its 0 and 1
    manifest = validate(tmp_path / "replica.manifest.json")
    assert manifest["complete"] is False


# ------------------------------------------------------------------------------ provenance, schema
def test_rigid_and_elastic_runs_write_one_schema_with_their_provenance(tmp_path, capsys):
    from monolithic_fsi.case.provenance import resolved_scene
    from monolithic_fsi.scene import load_scene

    keys = []
    for name, argv in (("rigid", RIGID), ("elastic", SMALL)):
        out = tmp_path / name
        assert main(["run", *argv, "--set", "loading.P_ext=200", "--output-dir", str(out), "-q"]) == 0
        data = validate(out / "replica.json")
        prov = data["provenance"]
        overrides = [a for a in argv if a != "--set"] + ["loading.P_ext=200"]
        assert prov["overrides"] == overrides and prov["scene_source"] == "builtin:replica"
        expected = resolved_scene(load_scene(None, overrides))
        expected["output"]["directory"] = str(out)
        assert prov["scene"] == json.loads(json.dumps(expected))
        assert data["units"]["A_c"] == "m^2" and data["units"]["Q"] == "m^3/s"
        keys.append(sorted(data) + sorted(data["steps"][1]) + sorted(data["steps"][1]["flow"][0]))
        with open(out / "replica_curves.csv") as fh:
            header = next(csv.reader(fh))
        assert header[:6] == ["Pe [Pa]", "Ps [Pa]", "Q [m^3/s]", "P_c0 [Pa]", "P_c16 [Pa]", "A_c [m^2]"]
    assert keys[0] == keys[1]  # one layout for every scene kind


# ------------------------------------------------------------------------------------- file sets
def test_a_run_replaces_the_previous_set_whole(tmp_path, capsys):
    argv = ["run", *SMALL, "--output-dir", str(tmp_path), "-q"]
    assert main(argv) == 0
    assert (tmp_path / "replica_wall.pvd").is_file() and (tmp_path / "replica_flow.pvd").is_file()
    assert main([*argv, "--set", "output.vtu=false", "--set", "output.png=false"]) == 0
    capsys.readouterr()
    manifest = validate(tmp_path / "replica.manifest.json")
    names = {f["name"] for f in manifest["files"]}
    assert names == {"replica.json", "replica_curves.csv", "replica_throat.csv"}
    assert listing(tmp_path) == names | {"replica.manifest.json"}  # the old plot and wall are gone, no staging
    for f in manifest["files"]:
        assert hashlib.sha256((tmp_path / f["name"]).read_bytes()).hexdigest() == f["sha256"]


def test_a_set_whose_writer_fails_leaves_the_previous_set_untouched(tmp_path):
    with FileSet(tmp_path, "case") as fs:
        atomic_write_text(fs.staging / "case.json", "{}")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(RuntimeError):
        with FileSet(tmp_path, "case") as fs:
            atomic_write_text(fs.staging / "case.json", '{"new": 1}')
            raise RuntimeError("the writer failed")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_dynamic_run_that_stops_early_says_why_exits_3_and_writes_its_last_state(tmp_path, capsys):
    """At P_ext = 1500 Pa the water pushes the soft window onto the plate: IDA stops when the gap
    closes, as the steady solver stops (GapClosedError, exit 3), with the last state written."""
    argv = ["dynamic", "--set", 'flow.model="bernoulli_poiseuille"', "--set", "flow.nx=60", "--set", "wall.n_circ=6",
            "--set", "wall.n_axial=4", "--set", "loading.Pe_max=3000", "--set", "loading.P_ext=1500",
            "--set", "wall.contact='none'", "--output-dir", str(tmp_path), "-q"]  # (the wall without an obstacle)
    for key, value in dict(modes=3, ritz_loads=1, t_end=0.2, t_ramp=0.1, sample_dt=0.02, rtol=1e-4, zeta=0.5,
                           vtu_every=2).items():
        argv += ["--set", f"dynamics.{key}={value}"]
    assert main(argv) == EXIT_SOLVER
    out, err = capsys.readouterr()
    assert "STOPPED at t = " in out and "the gap closes" in out and "reason: gap closed" in err
    data = validate(tmp_path / "replica_dynamic.json")
    assert data["complete"] is False and "gap closes" in data["stopped"]
    t_stop = data["ida"]["t_end"]
    assert t_stop < 0.2 and data["samples"][-1]["t"] == pytest.approx(t_stop)
    with open(tmp_path / "replica_dynamic.csv") as fh:
        assert float(list(csv.DictReader(fh))[-1]["t [s]"]) == pytest.approx(t_stop)
    pvd = (tmp_path / "replica_dynamic.pvd").read_text()
    assert f'timestep="{t_stop:.6g}"' in pvd  # the last state's wall
    assert validate(tmp_path / "replica_dynamic.manifest.json")["complete"] is False


def test_ctrl_c_inside_a_petsc_callback_is_an_interrupt_not_a_solver_failure():
    """KeyboardInterrupt raised in the residual that SNES calls comes out as itself (exit 130 at
    the command line), not as a failed load step that the ramp would cut and retry."""
    from monolithic_fsi.coupling.snes import PetscSolver, merged_options

    solver = PetscSolver("anderson", 2, merged_options("anderson", {}), 1e-10, 20)
    calls = []

    def residual(x):  # R(x) = x - cos(x) until the user presses Ctrl-C at the third evaluation
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return x - np.cos(x), None

    try:
        with pytest.raises(KeyboardInterrupt):
            solver.solve(residual, np.zeros(2))
        assert len(calls) == 3
        run = solver.solve(lambda x: (x - np.cos(x), None), np.zeros(2))  # the solver is whole afterwards
        assert run.code > 0 and np.allclose(run.x, 0.7390851332, atol=1e-8)
    finally:
        solver.close()
