"""What scales is not assembled again (monolithic_fsi/wall/elasticity.py, module docstring).

At a fixed nu the linear wall is linear in E: K(E) = E K_1, and for the mixed Q2-Q1 element the
saddle system at E is the E = 1 Pa one with the displacement divided by E and the same pressure.
The wall is assembled, stored and factorised at E_REF = 1 Pa on the mesh in its own frame (a
translation such as geometry.h_c0 is the same entry), and every run applies E exactly:

- at E a power of two the scaling is exact in floating point too: the E-scaled displacements and
  pressures are bit for bit those of a direct assembly at that E (the proof that the path is the
  scaling law and nothing else);
- at any E they solve the system assembled directly at E on the scene's mesh to round-off: a
  componentwise backward error within 10 times that of the direct solve (or of the machine
  epsilon), and displacements within 1e-9 of the direct ones (the direct solve's own
  sensitivity: two orderings of it differ by up to 3e-10 on these meshes, and cond(K) reaches
  7e6 for hex2 on the thin shell);
- a new E or h_c0 reads the cache (no assembly, no probe-line search, no response solves; in one
  process one factor for every E), a new nu does not; cold, warm and uncached walls give the same
  numbers bit for bit.
"""
import numpy as np
import pytest
import scipy.sparse.linalg as spla
from skfem import Basis, ElementHex1, ElementHex2

from helpers import paper_mesh_spec
from monolithic_fsi.wall import elasticity as E
from monolithic_fsi.wall.cache import WallCache
from monolithic_fsi.wall.mesh import shell_mesh

SMALL = dict(n_circ=4, n_axial=3, n_thick=2)  # 24 elements
NU = {"hex1": 0.45, "hex2": 0.45, "q2q1": 0.499}
SCENE = ["wall.n_circ=6", "wall.n_axial=4", "flow.nx=40", "flow.ny=30"]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """The cache on, in a directory of this test, and no factor kept from an earlier test."""
    monkeypatch.delenv("MFSI_NO_CACHE", raising=False)
    monkeypatch.setenv("MFSI_CACHE_DIR", str(tmp_path / "cache"))
    E._FACTORS.clear()
    yield WallCache()
    E._FACTORS.clear()


@pytest.fixture
def counts(monkeypatch):
    """Counters of the expensive parts: assemblies, factorisations, probe-point searches, unit
    response solves (compliance_unit calls)."""
    n = {"assemble": 0, "factorize": 0, "search": 0, "response": 0}

    def counting(name, fn):
        def wrapper(*args, **kwargs):
            n[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(E, "mixed_blocks", counting("assemble", E.mixed_blocks))
    monkeypatch.setattr(E, "stiffness_matrix", counting("assemble", E.stiffness_matrix))
    monkeypatch.setattr(E.WallModel, "_factorize", counting("factorize", E.WallModel._factorize))
    monkeypatch.setattr(E, "surface_points_xz", counting("search", E.surface_points_xz))
    monkeypatch.setattr(E.WallModel, "compliance_unit", counting("response", E.WallModel.compliance_unit))
    return n


def loads(model):
    """Nodal loads of a water pressure and a varying air pressure (touching every DOF type)."""
    return model.water_load(300.0) + model.air_load(lambda x, y, z: 80.0 * np.cos(40.0 * x) * (1 + 30.0 * z))


def direct(model, mesh, F):
    """(the free displacements, the pressure or None, the system, its right-hand side) of the wall
    assembled directly at the model's E on ``mesh``, factorised as WallModel does."""
    el, mat, free = model.element, model.material, model.free
    if el == "q2q1":
        sb = Basis(mesh, ElementHex2(), intorder=5)
        pb = Basis(mesh, ElementHex1(), quadrature=sb.quadrature)
        S = model._saddle(*E.mixed_blocks(sb, pb, mat, numbering=model.dofs))
        b = np.concatenate([F[free], np.zeros(S.shape[0] - free.size)])
    else:
        S = E.stiffness_matrix(E.displacement_basis(mesh, el), mat)[free][:, free].tocsc()
        b = F[free]
    x = spla.splu(S, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(b)
    return x[:free.size], (x[free.size:] if el == "q2q1" else None), S, b


def backward_error(S, x, b) -> float:
    """Componentwise (Oettli-Prager) backward error of x for S x = b: max_i |b - S x|_i / (|S| |x| + |b|)_i,
    invariant under the scaling of the rows (the saddle system's blocks scale as E and 1 / E)."""
    return float(np.max(np.abs(S @ x - b) / (abs(S) @ np.abs(x) + np.abs(b))))


# --------------------------------------------------------------------------- the scaling law

@pytest.mark.parametrize("element", ["hex1", "hex2", "q2q1"])
def test_at_a_power_of_two_the_scaled_wall_is_the_direct_assembly_bit_for_bit(element):
    """E = 2^21 Pa: every product by E and division by E is exact, so the E_REF matrices times E
    are the matrices assembled at E, and the solve (K_1^-1 F / E; for q2q1 the E = 1 saddle
    system's u_1 / E and its pressure q = p unscaled) gives the direct displacements and pressure
    bit for bit."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    model = E.WallModel(mesh, E.Material(2.0 ** 21, NU[element]), element)
    F = loads(model)
    u = model.solve(F)
    u_direct, p_direct, _, _ = direct(model, model.frame, F)
    assert np.array_equal(u[model.free], u_direct) and np.abs(u).max() > 0
    if element == "q2q1":
        assert np.array_equal(model.last_pressure, p_direct) and np.abs(p_direct).max() > 0


@pytest.mark.parametrize("E_Pa", [2.7e6, 3.3e3])
@pytest.mark.parametrize("element", ["hex1", "hex2", "q2q1"])
def test_at_any_E_the_scaled_wall_solves_the_direct_system_to_round_off(element, E_Pa):
    """On the scene's mesh (not translated) at E: the E-scaled solution is as backward stable in the
    directly assembled system as its own direct solve, and its displacements agree to 1e-9."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    model = E.WallModel(mesh, E.Material(E_Pa, NU[element]), element)
    F = loads(model)
    u = model.solve(F)[model.free]
    u_direct, p_direct, S, b = direct(model, mesh, F)
    x = u if p_direct is None else np.concatenate([u, model.last_pressure])
    xd = u_direct if p_direct is None else np.concatenate([u_direct, p_direct])
    assert backward_error(S, x, b) <= 10 * max(backward_error(S, xd, b), np.finfo(float).eps)
    assert np.abs(u - u_direct).max() <= 1e-9 * np.abs(u_direct).max()


def test_the_displacement_scales_as_one_over_E():
    """u(E) = u(E') E' / E for the same loads (to round-off), the pressure of q2q1 does not change."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    a, b = (E.WallModel(mesh, E.Material(v, 0.499), "q2q1") for v in (1.68e6, 4.2e6))
    ua, ub = a.solve(loads(a)), b.solve(loads(b))
    assert np.abs(ub * 4.2e6 - ua * 1.68e6).max() <= 1e-14 * np.abs(ua * 1.68e6).max()
    b.solve(loads(b))
    pb = b.last_pressure.copy()
    a.solve(loads(a))
    assert np.abs(pb - a.last_pressure).max() <= 1e-14 * np.abs(pb).max()


# --------------------------------------------------------------------------- the cache

@pytest.mark.parametrize("element", ["hex1", "q2q1"])
def test_a_new_E_reads_the_cache_and_one_factor_serves_every_E(cache, counts, element):
    """A sweep over E in one process: one assembly, one factorisation, one entry; each wall's
    displacements are bit for bit those of the same E built without the cache."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    walls = [E.WallModel(mesh, E.Material(v, NU[element]), element, cache=cache) for v in (1.68e6, 2.5e6, 9.1e5)]
    assert counts["assemble"] == 1 and counts["factorize"] == 1 and len(cache.entries()) == 1
    assert [w.cache_hit for w in walls] == [False, True, True]
    assert [w.factor_reused for w in walls] == [False, True, True]
    assert all(w.lu is walls[0].lu for w in walls) and len({w.cache_key for w in walls}) == 1
    assert all("assemble" not in w.timings and "factorize" not in w.timings for w in walls[1:])
    for w in walls:
        alone = E.WallModel(mesh, w.material, element)
        assert np.array_equal(w.solve(loads(w)), alone.solve(loads(alone)))


def test_a_new_E_in_a_new_process_reads_the_entry_and_factorises_it(cache, counts):
    """The factor is kept in the process only: without it (a new process) the entry is read and
    factorised, with the same displacements as the process that kept it."""
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    first = E.WallModel(mesh, E.Material(1.68e6, 0.499), "q2q1", cache=cache)
    E._FACTORS.clear()  # what a new process starts with
    other = E.WallModel(mesh, E.Material(2.5e6, 0.499), "q2q1", cache=cache)
    assert other.cache_hit and not other.factor_reused and counts["assemble"] == 1 and counts["factorize"] == 2
    kept = E.WallModel(mesh, E.Material(2.5e6, 0.499), "q2q1", cache=cache)
    assert kept.factor_reused and np.array_equal(kept.solve(loads(kept)), other.solve(loads(other)))
    assert np.abs(first.solve(loads(first))).max() > 0


def test_a_new_nu_is_a_new_entry(cache, counts):
    mesh = shell_mesh(paper_mesh_spec(**SMALL))
    a = E.WallModel(mesh, E.Material(1.68e6, 0.45), "q2q1", cache=cache)
    b = E.WallModel(mesh, E.Material(1.68e6, 0.4999), "q2q1", cache=cache)
    assert not b.cache_hit and not b.factor_reused and b.cache_key != a.cache_key
    assert counts["assemble"] == 2 and counts["factorize"] == 2 and len(cache.entries()) == 2


def test_a_translated_mesh_is_the_same_entry(cache, counts):
    """The window moved up by 1.3 mm (what geometry.h_c0 does): the same frame, the same key, no
    assembly; the displacements are those of the translated mesh built alone, bit for bit, and
    those of the untranslated one to round-off (the same frame: here bit for bit too)."""
    spec = paper_mesh_spec(**SMALL)
    low, high = shell_mesh(spec), shell_mesh(spec.with_counts(y_axis=spec.y_axis + 1.3e-3))
    assert not np.array_equal(low.p, high.p)
    a = E.WallModel(low, E.Material(1.68e6, 0.499), "q2q1", cache=cache)
    b = E.WallModel(high, E.Material(1.68e6, 0.499), "q2q1", cache=cache)
    assert b.cache_hit and b.cache_key == a.cache_key and counts["assemble"] == 1
    assert np.array_equal(a.frame.p, b.frame.p)
    assert np.allclose(b.quadrature_points("outer") - a.quadrature_points("outer"),
                       np.array([[0.0], [1.3e-3], [0.0]]), rtol=0, atol=1e-15)
    alone = E.WallModel(high, E.Material(1.68e6, 0.499), "q2q1")
    assert np.array_equal(b.solve(loads(b)), alone.solve(loads(alone)))
    assert np.array_equal(b.solve(loads(b)), a.solve(loads(a)))


def _scene_wall(overrides):
    from monolithic_fsi.case.build import build as build_scene
    from monolithic_fsi.scene import load_scene

    return build_scene(load_scene(None, SCENE + overrides)).wall


def test_a_new_E_of_the_scene_assembles_nothing_and_solves_nothing_for_the_compliance(cache, counts):
    """The coupled wall at a new E: the wall, its probe lines and the response columns of its gap
    compliance (at E_REF) are read; only the gap compliance at the new E (its finite differences
    about the rest state, which moves with P_ext / E) is computed. Bit for bit the uncached numbers."""
    a = _scene_wall(["wall.E=1.68e6"])
    Ma, _ = a.gap_compliance(300.0)
    before = dict(counts)
    b = _scene_wall(["wall.E=2.4e6"])
    Mb, rows = b.gap_compliance(300.0)
    assert b.model.cache_hit and b.model.factor_reused
    assert counts["assemble"] == before["assemble"] and counts["factorize"] == before["factorize"]
    assert counts["search"] == before["search"] and counts["response"] == before["response"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MFSI_NO_CACHE", "1")
        alone = _scene_wall(["wall.E=2.4e6"])
        M_alone, rows_alone = alone.gap_compliance(300.0)
    assert np.array_equal(Mb, M_alone) and np.array_equal(rows, rows_alone)
    assert b.structure_solves == alone.structure_solves  # a cached column counts as a solve
    assert np.array_equal(b.rest(300.0), alone.rest(300.0))
    # the compliance at (E, P_ext) is the E_REF one at P_ext / E divided by E: at P_ext scaled with E
    Mc, _ = _scene_wall(["wall.E=2.4e6"]).gap_compliance(300.0 * 2.4e6 / 1.68e6)
    assert np.abs(Mc * 2.4e6 - Ma * 1.68e6).max() <= 1e-6 * np.abs(Ma * 1.68e6).max()


def test_a_new_h_c0_assembles_nothing(cache, counts):
    """geometry.h_c0 translates the window: the wall, the probe lines (found in the mesh's frame)
    and the response columns are read; the gap compliance, which differentiates the gap h0 + the
    probed motion (and on the plate a rest state that touches it at h_c0), is keyed by h_c0 and
    computed. The numbers are those of the scene built without the cache, bit for bit."""
    a = _scene_wall(["geometry.h_c0=1.84e-3"])
    a.gap_compliance(300.0)
    before = dict(counts)
    b = _scene_wall(["geometry.h_c0=2.3e-3"])
    Mb, rows = b.gap_compliance(300.0)
    assert b.model.cache_hit and b.model.cache_key == a.model.cache_key
    assert counts["assemble"] == before["assemble"] and counts["factorize"] == before["factorize"]
    assert counts["search"] == before["search"] and counts["response"] == before["response"]
    assert b._geometry_key != a._geometry_key  # the gap compliance's key holds h_c0
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MFSI_NO_CACHE", "1")
        alone = _scene_wall(["geometry.h_c0=2.3e-3"])
        M_alone, rows_alone = alone.gap_compliance(300.0)
    assert np.array_equal(Mb, M_alone) and np.array_equal(rows, rows_alone)
    d = np.random.default_rng(3).standard_normal(b.size) * 1e-5
    assert np.array_equal(b.gap(d, check=False), alone.gap(d, check=False))
    assert np.array_equal(b.rest(300.0), alone.rest(300.0))
    # the window moved by 0.46 mm: the same probed motion, the gap 0.46 mm wider
    assert np.allclose(b.gap(d, check=False) - a.gap(d, check=False), 0.46e-3, rtol=0, atol=1e-12)


def test_the_key_holds_nu_the_mesh_and_the_element_not_E_nor_a_translation(cache):
    """E and a translation out of the key, nu, the mesh's shape and the element in (the other
    dependencies, the Dirichlet set, the code digest and the versions: tests/test_wall_cache.py)."""
    spec = paper_mesh_spec(**SMALL)
    mesh = shell_mesh(spec)
    key = {}
    for label, m, el, mat in (("base", mesh, "q2q1", E.Material(1.68e6, 0.499)),
                              ("E", mesh, "q2q1", E.Material(3.0e6, 0.499)),
                              ("h_c0", shell_mesh(spec.with_counts(y_axis=spec.y_axis + 7e-4)), "q2q1",
                               E.Material(1.68e6, 0.499)),
                              ("nu", mesh, "q2q1", E.Material(1.68e6, 0.45)),
                              ("mesh", shell_mesh(spec.with_counts(n_circ=5)), "q2q1", E.Material(1.68e6, 0.499)),
                              ("thickness", shell_mesh(spec.with_counts(thickness=0.4e-3)), "q2q1",
                               E.Material(1.68e6, 0.499)),
                              ("element", mesh, "hex2", E.Material(1.68e6, 0.499))):
        key[label] = E.WallModel(m, mat, el, cache=cache).cache_key
    assert key["E"] == key["base"] and key["h_c0"] == key["base"]
    assert len({key[k] for k in ("base", "nu", "mesh", "thickness", "element")}) == 5
    assert len(cache.entries()) == 5


@pytest.mark.parametrize("contact", ["plate", "none"])
def test_the_finite_differences_at_once_are_the_loop_of_the_base_bit_for_bit(contact):
    """FEWall's gap compliance (every column's finite difference at once) against Wall.gap_compliance
    (one gap evaluation per column) on the same wall: the same numbers."""
    from monolithic_fsi.wall.base import Wall

    wall = _scene_wall([f"wall.contact='{contact}'"])
    M, rows = wall.gap_compliance(300.0)
    wall._gap_compliance.clear()
    M_loop, rows_loop = Wall.gap_compliance(wall, 300.0)
    assert np.array_equal(M, M_loop) and np.array_equal(rows, rows_loop) and np.abs(M).max() > 0


def test_a_response_entry_that_does_not_fit_is_rebuilt_with_a_warning(cache):
    """An entry of the response columns under the right key whose array does not fit the wall (a
    valid npz, its digest right): not used, an IntegrityWarning, the columns solved again."""
    from monolithic_fsi.wall.cache import IntegrityWarning

    first = _scene_wall([])
    M0, _ = first.gap_compliance(300.0)
    (path,) = [p for p in cache.entries() if "C" in np.load(p).files]
    k = str(np.load(path)["_key"])
    cache.store(k, {"C": np.zeros((3, 2))})
    other = _scene_wall(["wall.E=2.0e6"])  # a new E: the gap compliance is computed from the columns
    with pytest.warns(IntegrityWarning, match="not used, rebuilt"):
        M1, _ = other.gap_compliance(300.0 * 2.0e6 / 1.68e6)
    assert np.abs(M1 * 2.0e6 - M0 * 1.68e6).max() <= 1e-6 * np.abs(M0 * 1.68e6).max()
    assert np.load(path)["C"].shape == (other.size, other.loaded_columns().size)  # rewritten whole
