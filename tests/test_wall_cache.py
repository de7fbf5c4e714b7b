"""The wall's disk cache (monolithic_fsi/wall/cache.py) and its vectorized assembly (wall/assembly.py).

A warm build is the cold build read back: the very same displacements, bit for bit. The cache is
keyed by everything the entry depends on (each change is a miss; E and a translation of the mesh
are not among them: the wall scales, tests/test_wall_scaling.py), an unreadable entry is rebuilt,
writers that race leave one whole entry, the size stays under its cap (least recently used out).
The vectorized assembly gives scikit-fem's own matrices (compared with its per-entry loop).
"""
import argparse
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
import scipy.sparse as sp
from skfem import Basis, ElementHex1, ElementHex2, FacetBasis

from helpers import paper_mesh_spec
from monolithic_fsi.foundation.errors import InputError
from monolithic_fsi.wall import cache as wall_cache
from monolithic_fsi.wall import elasticity as E
from monolithic_fsi.wall.cache import WallCache
from monolithic_fsi.wall.mesh import shell_mesh, write_mesh

SMALL = dict(n_circ=4, n_axial=3, n_thick=2)  # 24 elements: every element type in well under a second
LATEX = E.Material(1.68e6, 0.45)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """The cache on, in a directory of this test (conftest.py turns it off for the rest)."""
    monkeypatch.delenv("MFSI_NO_CACHE", raising=False)
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path / "cache"))
    return WallCache()


def loads(model):
    """Nodal loads of a water pressure and a varying air pressure (a load touching every DOF type)."""
    return model.water_load(300.0) + model.air_load(lambda x, y, z: 80.0 * np.cos(40.0 * x) * (1 + 30.0 * z))


def build(mesh, element="q2q1", material=LATEX, cache=None, **kw):
    return E.WallModel(mesh, material, element, cache=cache, **kw)


def same_csr(A, B) -> bool:
    A, B = sp.csr_matrix(A), sp.csr_matrix(B)
    return (A.shape == B.shape and np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
            and np.array_equal(A.data, B.data))


def rel_diff(A, B) -> float:
    return abs(sp.csr_matrix(A) - sp.csr_matrix(B)).max() / abs(sp.csr_matrix(B)).max()


# --------------------------------------------------------------------------- vectorized assembly

def _loop_matrices(mesh, element, material):
    """The matrices of scikit-fem's own per-pair loop of the wall's forms on ``mesh``."""
    ub = E.displacement_basis(mesh, element)
    if element == "q2q1":
        pb = Basis(mesh, ElementHex1(), quadrature=ub.quadrature)
        return E.reference_mixed_blocks(ub, pb, material)
    return (E.reference_stiffness_matrix(ub, material),)


@pytest.mark.parametrize("element", ["hex1", "hex2", "q2q1"])
def test_vectorized_assembly_equals_scikit_fems_loop(element):
    """The matrices WallModel assembles (at E_REF on the mesh in its frame) against scikit-fem's
    per-pair loop of the same forms on the same mesh: bit for bit (assembly.py says why); and the
    matrices of the material's E (scaled) against the loop at that E on the scene's mesh: the same
    to round-off (1e-12 relative: a product by E and a translation of the coordinates)."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    model = build(mesh, element)
    unit = model.mixed_unit if element == "q2q1" else (model.K_unit,)
    for new, old in zip(unit, _loop_matrices(model.frame, element, E.Material(E.E_REF, LATEX.nu))):
        assert same_csr(new, old)
    scaled = model.mixed if element == "q2q1" else (model.K,)
    for new, old in zip(scaled, _loop_matrices(mesh, element, LATEX)):
        assert new.shape == old.shape and rel_diff(new, old) <= 1e-12


def test_scalar_and_vector_paths_of_the_assembly_agree():
    """The cold build takes the scalar Hex2 basis (mixed forms) and the scalar facet basis (loads)
    with the vector numbering; the vector bases give the same operators."""
    from monolithic_fsi.wall import assembly

    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    ub, cb = E.displacement_basis(mesh, "q2q1"), E.centre_basis(mesh, "q2q1")
    sb = Basis(mesh, ElementHex2(), intorder=5)
    assert same_csr(assembly.deviatoric_matrix(sb, LATEX.mu, numbering=cb), assembly.deviatoric_matrix(ub, LATEX.mu))
    for name in ("inner", "outer"):
        fv = FacetBasis(mesh, ub.elem, facets=mesh.boundaries[name], intorder=6)
        fs = FacetBasis(mesh, ElementHex2(), facets=mesh.boundaries[name], intorder=6)
        (G0, X0, w0), (G1, X1, w1) = E.pressure_load_operator(fv), E.pressure_load_operator(fs, numbering=cb)
        assert same_csr(G0, G1) and np.array_equal(X0, X1) and np.array_equal(w0, w1)


# --------------------------------------------------------------------------- warm = cold

@pytest.mark.parametrize("element", ["hex1", "q2q1"])
def test_warm_build_gives_the_cold_displacements_bit_for_bit(cache, element):
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    nocache = build(mesh, element)
    cold = build(mesh, element, cache=cache)
    warm = build(mesh, element, cache=cache)
    assert not cold.cache_hit and warm.cache_hit and len(cache.entries()) == 1
    assert "assemble" in cold.timings and "assemble" not in warm.timings
    u = [m.solve(loads(m)) for m in (nocache, cold, warm)]
    assert np.array_equal(u[0], u[1]) and np.array_equal(u[1], u[2]) and np.abs(u[0]).max() > 0
    assert same_csr(cold.K, warm.K) and same_csr(cold.load_operator("outer"), warm.load_operator("outer"))
    assert np.array_equal(cold.von_mises(u[1]), warm.von_mises(u[2]))


def test_warm_scene_build_gives_the_same_coupled_wall(cache):
    """build(scene) twice through the cache: the same interface, loads, probes and gaps (the probe
    lines are an entry of their own)."""
    from monolithic_fsi.case.build import build as build_scene
    from monolithic_fsi.scene import load_scene

    scene = load_scene(None, ["wall.n_circ=6", "wall.n_axial=4", "flow.nx=40", "flow.ny=30"])
    cold, warm = build_scene(scene).wall, build_scene(scene).wall
    assert warm.model.cache_hit and len(cache.entries()) == 2  # the wall and its probe lines
    d = np.random.default_rng(1).standard_normal(cold.size) * 1e-5
    assert np.array_equal(cold.gap(d, check=False), warm.gap(d, check=False))
    assert np.array_equal(cold.rest(300.0), warm.rest(300.0))
    p = np.random.default_rng(2).standard_normal(cold.pressure_shape) * 50.0
    assert np.array_equal(cold.response(p), warm.response(p))
    assert cold.area(d) == warm.area(d)
    solves = [cold.structure_solves, warm.structure_solves]
    M0, rows0 = cold.gap_compliance(300.0)  # computed (one solve per loaded station) and stored
    M1, rows1 = warm.gap_compliance(300.0)  # read back
    # the wall, its probe lines, the response columns at E_REF and the gap compliance at (E, P_ext)
    assert len(cache.entries()) == 4 and np.array_equal(M0, M1) and np.array_equal(rows0, rows1)
    assert warm.structure_solves - solves[1] == cold.structure_solves - solves[0] == cold.loaded_columns().size


def test_scene_option_and_environment_turn_the_cache_off(cache, monkeypatch):
    from monolithic_fsi.case.build import build as build_scene
    from monolithic_fsi.scene import load_scene

    small = ["wall.n_circ=4", "wall.n_axial=3", "flow.nx=30", "flow.ny=20"]
    assert build_scene(load_scene(None, small + ["wall.cache=false"])).wall.model.cache is None
    assert cache.entries() == []
    monkeypatch.setenv("MFSI_NO_CACHE", "1")
    assert wall_cache.default_cache(True) is None
    assert build_scene(load_scene(None, small)).wall.model.cache is None and cache.entries() == []
    monkeypatch.setenv("MFSI_NO_CACHE", "0")
    assert build_scene(load_scene(None, small)).wall.model.cache is not None and len(cache.entries()) == 2


def test_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path / "a"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert wall_cache.cache_dir() == tmp_path / "a"
    monkeypatch.delenv("MFSI_CACHE_DIR")
    assert wall_cache.cache_dir() == tmp_path / "x" / "monolithic_fsi"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert wall_cache.cache_dir() == tmp_path / "home" / ".cache" / "monolithic_fsi"
    assert WallCache().directory == tmp_path / "home" / ".cache" / "monolithic_fsi" / "wall"


# --------------------------------------------------------------------------- invalidation

CHANGES = {
    "n_circ": lambda: (shell_mesh(paper_mesh_spec(**{**SMALL, "n_circ": 5})), "q2q1", LATEX, {}),
    "n_axial": lambda: (shell_mesh(paper_mesh_spec(**{**SMALL, "n_axial": 4})), "q2q1", LATEX, {}),
    "n_thick": lambda: (shell_mesh(paper_mesh_spec(**{**SMALL, "n_thick": 1})), "q2q1", LATEX, {}),
    "element": lambda: (shell_mesh(paper_mesh_spec(**SMALL)), "hex2", LATEX, {}),
    "nu": lambda: (shell_mesh(paper_mesh_spec(**SMALL)), "q2q1", E.Material(1.68e6, 0.4999), {}),
    "dirichlet": lambda: (shell_mesh(paper_mesh_spec(**SMALL)), "q2q1", LATEX,
                          {"dirichlet": {"clamped": "xyz", "inner": "z"}}),
}


@pytest.mark.parametrize("what", sorted(CHANGES))
def test_any_change_of_what_the_wall_depends_on_is_a_miss(cache, what):
    """(E and a translation of the mesh are not among them: the wall scales, tests/test_wall_scaling.py.)"""
    base = build(shell_mesh(paper_mesh_spec(**SMALL)), cache=cache)
    mesh, element, material, kw = CHANGES[what]()
    changed = build(mesh, element, material, cache=cache, **kw)
    assert not changed.cache_hit and changed.cache_key != base.cache_key and len(cache.entries()) == 2
    reference = build(mesh, element, material, **kw)  # no cache
    assert np.array_equal(changed.solve(loads(changed)), reference.solve(loads(reference)))
    assert build(mesh, element, material, cache=cache, **kw).cache_hit  # and that entry is then used


def test_a_changed_mesh_file_of_the_same_name_is_a_miss(cache, tmp_path):
    """The key holds the mesh's arrays, not the file's name: overwriting wall.mesh is a new wall."""
    from monolithic_fsi.case.build import build as build_scene
    from monolithic_fsi.scene import load_scene

    path = tmp_path / "window.vtu"
    write_mesh(path, shell_mesh(paper_mesh_spec(**SMALL)))
    scene = load_scene(None, [f"wall.mesh='{path}'", "flow.nx=30", "flow.ny=20"])
    first = build_scene(scene).wall.model
    write_mesh(path, shell_mesh(paper_mesh_spec(**{**SMALL, "n_axial": 4})))
    second = build_scene(scene).wall.model
    assert not second.cache_hit and second.cache_key != first.cache_key
    assert second.mesh.t.shape[1] == 4 * 4 * 2


@pytest.mark.parametrize("what", ["scipy", "numpy", "scikit-fem", "monolithic_fsi", "code", "simd"])
def test_other_versions_code_or_machine_are_a_miss(cache, monkeypatch, what):
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    base = build(mesh, cache=cache)
    versions = wall_cache.versions()
    monkeypatch.setattr(wall_cache, "versions", lambda: {**versions, what: "other"})
    other = build(mesh, cache=cache)
    assert not other.cache_hit and other.cache_key != base.cache_key


def test_the_code_digest_follows_the_wall_sources():
    from pathlib import Path

    root = Path(wall_cache.__file__).resolve().parents[1]
    sources = sorted(p.relative_to(root).as_posix() for pattern in wall_cache.CODE for p in root.glob(pattern))
    assert "wall/assembly.py" in sources and "wall/elasticity.py" in sources and "foundation/geometry.py" in sources
    assert wall_cache.versions()["code"] == wall_cache.code_digest()


# --------------------------------------------------------------------------- corrupt entries

def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip_bytes(path):
    data = bytearray(path.read_bytes())
    for i in range(len(data) // 3, len(data) // 3 + 64):  # inside the first array's data: a CRC error
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def _other_key(path):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["_key"] = np.array("0" * 64)
    np.savez(path.with_suffix(".tmp.npz"), **arrays)
    os.replace(path.with_suffix(".tmp.npz"), path)


def _wrong_shapes(path):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["A.shape"] = arrays["A.shape"] + 3  # the right key and format, arrays that do not fit the mesh
    np.savez(path.with_suffix(".tmp.npz"), **arrays)
    os.replace(path.with_suffix(".tmp.npz"), path)


def _not_a_zip(path):
    path.write_bytes(b"not an npz file")


@pytest.mark.parametrize("damage", [_truncate, _flip_bytes, _other_key, _wrong_shapes, _not_a_zip],
                         ids=lambda f: f.__name__.strip("_"))
def test_a_corrupt_entry_is_rebuilt_not_used(cache, damage):
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    cold = build(mesh, cache=cache)
    u = cold.solve(loads(cold))
    (path,) = cache.entries()
    damage(path)
    with pytest.warns(wall_cache.IntegrityWarning, match="not used, rebuilt"):  # never silently
        rebuilt = build(mesh, cache=cache)
    assert not rebuilt.cache_hit and "assemble" in rebuilt.timings
    assert np.array_equal(rebuilt.solve(loads(rebuilt)), u)
    again = build(mesh, cache=cache)  # the rebuilt entry is whole again
    assert again.cache_hit and np.array_equal(again.solve(loads(again)), u)


# --------------------------------------------------------------------------- concurrency, size

WRITER = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    from monolithic_fsi.wall.cache import STATS, WallCache
    directory, start, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    cache = WallCache(directory)
    arrays = {"a": np.arange(500_000, dtype=float), "b": np.full(1000, 7.0)}
    while time.time() < start:
        pass
    bad = 0
    for i in range(n):
        cache.store("k" * 64, arrays)
        got = cache.load("k" * 64)
        if got is None or not (np.array_equal(got["a"], arrays["a"]) and np.array_equal(got["b"], arrays["b"])):
            bad += 1
    print(json.dumps({"bad": bad, "corrupt": STATS.rebuilt_corrupt}))
""")


def test_concurrent_writers_leave_one_whole_entry(tmp_path):
    """Three processes write and read the same 4 MB entry 10 times each, all at once: every read
    is the whole entry (none torn, none corrupt), one entry and no temporary file remain."""
    import time

    start = time.time() + 1.5  # all three started (imports done) by then
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path), str(start), "10"],
                              stdout=subprocess.PIPE, text=True) for _ in range(3)]
    results = [json.loads(p.communicate(timeout=300)[0]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert results == [{"bad": 0, "corrupt": 0}] * 3
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == [("k" * 40) + ".npz"]


def test_concurrent_cold_builds_of_the_same_wall(tmp_path):
    """Two processes build the same cold wall at once; both get the uncached displacements and a
    later build reads the entry."""
    code = textwrap.dedent("""
        import sys, numpy as np
        sys.path.insert(0, sys.argv[2])
        from helpers import paper_mesh_spec
        from monolithic_fsi.wall import elasticity as E
        from monolithic_fsi.wall.cache import WallCache
        from monolithic_fsi.wall.mesh import shell_mesh
        m = E.WallModel(shell_mesh(paper_mesh_spec(n_circ=4, n_axial=3, n_thick=2)), E.Material(1.68e6, 0.45),
                        "q2q1", cache=WallCache(sys.argv[1]))
        u = m.solve(m.water_load(300.0))
        np.save(sys.argv[3], u)
    """)
    tests_dir = os.path.dirname(__file__)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "c"), tests_dir, str(tmp_path / f"u{i}.npy")])
             for i in range(2)]
    assert all(p.wait(timeout=300) == 0 for p in procs)
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    reference = build(mesh)
    u_ref = reference.solve(reference.water_load(300.0))
    assert all(np.array_equal(np.load(tmp_path / f"u{i}.npy"), u_ref) for i in range(2))
    warm = build(mesh, cache=WallCache(tmp_path / "c"))
    assert warm.cache_hit and np.array_equal(warm.solve(warm.water_load(300.0)), u_ref)


def test_the_least_recently_used_entries_go_beyond_the_cap(tmp_path):
    arrays = {"a": np.zeros(100_000)}  # 800 kB an entry
    probe = WallCache(tmp_path, cap_bytes=10**9)
    size = probe.store("0" * 64, arrays).stat().st_size
    probe.clear()
    cache = WallCache(tmp_path, cap_bytes=int(2.5 * size))  # room for two
    for i, k in enumerate(("a" * 64, "b" * 64)):
        os.utime(cache.store(k, arrays), (1000.0 + i, 1000.0 + i))
    assert cache.load("a" * 64) is not None  # a hit: "a" is now the most recently used
    cache.store("c" * 64, arrays)
    assert {p.name[0] for p in cache.entries()} == {"a", "c"}  # "b", the least recently used, went
    assert cache.info()["bytes"] <= cache.cap_bytes
    assert cache.clear() == 2 and cache.entries() == []


def test_an_unwritable_cache_does_not_stop_a_build(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory would be")
    model = build(shell_mesh(paper_mesh_spec(**SMALL)), cache=WallCache(blocker / "wall"))
    assert not model.cache_hit and model.solve(loads(model)).size == model.n_dofs


# --------------------------------------------------------------------------- the command

def _cache_cli(argv):
    from monolithic_fsi.commands import cache as cache_command

    parser = argparse.ArgumentParser(prog="monolithic-fsi")
    cache_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args, [])


def test_cache_info_and_clear(cache, capsys):
    build(shell_mesh(paper_mesh_spec(**SMALL)), cache=cache)
    assert _cache_cli(["cache", "info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["entries"] == 1 and info["directory"] == str(cache.directory) and info["bytes"] > 0
    assert _cache_cli(["cache", "info"]) == 0
    assert str(cache.directory) in capsys.readouterr().out
    assert _cache_cli(["cache", "clear"]) == 0
    assert "removed 1 cache entry" in capsys.readouterr().out and cache.entries() == []
    with zipfile.ZipFile(cache.directory.parent / "stray.zip", "w"):
        pass  # the command removes the wall cache's entries, nothing else of the directory
    assert _cache_cli(["cache", "clear"]) == 0 and (cache.directory.parent / "stray.zip").exists()


def test_the_cap_follows_the_environment_and_old_temporary_files_go(tmp_path, monkeypatch):
    import time

    monkeypatch.setenv("MFSI_CACHE_MAX_MB", "1.5")
    assert WallCache(tmp_path).cap_bytes == int(1.5 * 1024 * 1024)
    monkeypatch.setenv("MFSI_CACHE_MAX_MB", "")
    assert WallCache(tmp_path).cap_bytes == wall_cache.DEFAULT_MAX_MB * 1024 * 1024
    cache = WallCache(tmp_path, cap_bytes=10**9)
    old, fresh = tmp_path / ".x.npz.old.tmp", tmp_path / ".y.npz.new.tmp"  # writers' temporary files
    old.write_bytes(b"killed writer")
    fresh.write_bytes(b"a writer at work")
    stale = time.time() - wall_cache.STALE_TMP_S - 10
    os.utime(old, (stale, stale))
    cache.store("a" * 64, {"a": np.zeros(3)})
    assert not old.exists() and fresh.exists()
    assert [p.name for p in cache.entries()] == ["a" * 40 + ".npz"]


# --------------------------------------------------------------------------- the environment checked

def _main(argv):
    from monolithic_fsi import commands

    return commands.main(argv)


@pytest.mark.parametrize("value", ["inf", "-inf", "nan", "-1", "1e12", "many", "0x10"])
def test_a_bad_cap_is_one_error_naming_the_variable(tmp_path, monkeypatch, capsys, value):
    """$MFSI_CACHE_MAX_MB outside [0, MAX_MB] megabytes (inf crashed every build): one error line
    naming the variable and the range, exit 2, from the cache command and from a run that would
    build a wall through the cache (before anything is computed or written)."""
    monkeypatch.delenv("MFSI_NO_CACHE", raising=False)
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MFSI_CACHE_MAX_MB", value)
    with pytest.raises(InputError, match=r"\$MFSI_CACHE_MAX_MB = .*outside the allowed range \[0, 1e\+09\]"):
        wall_cache.max_bytes()
    assert _main(["cache", "info"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: $MFSI_CACHE_MAX_MB")
    out = tmp_path / "out"
    assert _main(["run", "--set", "wall.model='rigid'", "--set", "flow.model='bernoulli'", "--output-dir",
                  str(out), "-q"]) == 0  # no wall to cache: the variable is not read
    capsys.readouterr()
    assert _main(["run", "--set", "wall.n_circ=4", "--set", "wall.n_axial=3", "--set", "flow.nx=30",
                  "--set", "flow.ny=20", "--output-dir", str(tmp_path / "out2"), "-q"]) == 2
    assert "$MFSI_CACHE_MAX_MB" in capsys.readouterr().err and not (tmp_path / "out2").exists()


@pytest.mark.parametrize("value", ["0", "1.5", "1e3"])
def test_caps_in_range_are_taken(tmp_path, monkeypatch, value):
    monkeypatch.setenv("MFSI_CACHE_MAX_MB", value)
    assert WallCache(tmp_path).cap_bytes == int(float(value) * 1024 * 1024)


def test_a_cache_directory_that_is_a_file_is_one_error(tmp_path, monkeypatch, capsys):
    """$MFSI_CACHE_DIR naming a file, or under a file, or with a file where its wall/ directory
    goes (a traceback before): one error naming it, exit 2, the file untouched."""
    monkeypatch.delenv("MFSI_NO_CACHE", raising=False)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "wall").write_text("a file where the wall's entries go")
    for value, fragment in ((blocker, "exists and is not a directory"), (blocker / "sub", "cannot be created"),
                            (tmp_path / "c", "exists and is not a directory")):
        monkeypatch.setenv("MFSI_CACHE_DIR", str(value))
        for action in ("info", "clear"):
            assert _main(["cache", action]) == 2
            err = capsys.readouterr().err.splitlines()
            assert len(err) == 1 and err[0].startswith("error: ") and fragment in err[0], err
    assert blocker.read_text() == "not a directory"
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path / "new" / "cache"))  # made when first written
    assert _main(["cache", "info"]) == 0 and not (tmp_path / "new").exists()


@pytest.mark.parametrize("value,off", [("1", True), ("TRUE", True), ("yes", True), ("on", True), ("0", False),
                                       ("false", False), ("No", False), ("off", False), ("", False)])
def test_the_off_switch_takes_the_usual_words(monkeypatch, value, off):
    monkeypatch.setenv("MFSI_NO_CACHE", value)
    assert wall_cache.disabled_by_env() is off


def test_another_off_switch_is_one_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("MFSI_NO_CACHE", "maybe")
    assert _main(["cache", "info"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "$MFSI_NO_CACHE = 'maybe': not one of the allowed values" in err[0]
