"""The finite-strain wall on the plate (wall/finite.py with ``contact``, wall/hyperelastic.py's
bounded SNES, docs/contact.md "The finite-strain wall on the plate").

The finite wall's plate contact is a variational inequality in its own Newton solve (vinewtonrsls,
u_y >= -y0 at the outer nodes). Verified here: at loads where the finite wall is within ~1 % of the
linear one it rests on the plate as the linear wall's LCP (``WallContact``) does, within bounds
derived from the two walls' difference measured without contact; it agrees with the LCP of its own
tangent about its free state to second order; complementarity holds at the solver's tolerance;
a load that keeps it off the plate gives the free wall's state to round-off; the replica rests on
the plate once the load reaches it; bad input is an InputError.
"""
from __future__ import annotations

import numpy as np
import pytest

from monolithic_fsi.case.build import undeformed_gap
from monolithic_fsi.foundation.errors import InputError, SolverError
from monolithic_fsi.foundation.geometry import make_slices
from monolithic_fsi.scene import load_scene
from monolithic_fsi.wall.contact import ContactSettings, WallContact, plate_candidates
from monolithic_fsi.wall.elasticity import Material, WallModel
from monolithic_fsi.wall.fe import FEWall
from monolithic_fsi.wall.finite import FiniteFEWall
from monolithic_fsi.wall.hyperelastic import HyperelasticModel, make_material
from monolithic_fsi.wall.registry import wall_mesh

COARSE = ["wall.n_circ=8", "wall.n_axial=6"]  # the coarse replica mesh of tests/test_contact.py
TOL = ContactSettings().contact_tol  # m
# a gap at rest small enough that the plate is reached at a load where the finite wall is within
# ~1 % of the linear one (measured below, not assumed): h_c0 = 7 um, P_ext = 8 Pa
SMALL_GAP = ["geometry.h_c0=7e-6"]
P_SMALL = 8.0


def walls(overrides, contact=ContactSettings(), options=None):
    """(linear FEWall, finite wall with ``contact``, finite wall without contact) of one scene, on
    one linear model (the same mesh, element and DOFs), built without the flow: the walls alone."""
    scene = load_scene(None, list(overrides))
    g, w = scene.geometry, scene.wall
    x = np.linspace(g.x_in, g.x_out, 201)
    h0, slices = undeformed_gap(scene, x), make_slices(g.duct_width, g.slices)
    mesh = wall_mesh(scene)
    model = WallModel(mesh, Material(E=w.E, nu=w.nu), element=w.element, cache=None)
    adapter = dict(window_a=g.window_a, window_b=g.window_b, R=g.D / 2, h_c0=g.h_c0, n_circ=w.n_circ,
                   duct_width=g.duct_width)

    def finite(settings, opts=None):
        hyper = HyperelasticModel(mesh, make_material(w.material, w.E, w.nu), element=w.element, options=opts)
        return FiniteFEWall(model, hyper, x, h0, slices, contact=settings, **adapter)

    return FEWall(model, x, h0, slices, **adapter), finite(contact, options), finite(None)


@pytest.fixture(scope="module")
def small():
    out = walls(COARSE + SMALL_GAP)
    yield out
    for w in out[1:]:
        w.close()


@pytest.fixture(scope="module")
def replica():
    out = walls(COARSE)
    yield out
    for w in out[1:]:
        w.close()


def tangent_compliance(wall: FiniteFEWall, state, dofs: np.ndarray) -> np.ndarray:
    """D_T (m/N): the y displacements at ``dofs`` under unit upward forces there, by the tangent of
    ``state`` (the free wall's small motions about it)."""
    F = np.zeros((wall.hyper.n_unknowns, dofs.size))
    F[dofs, np.arange(dofs.size)] = 1.0
    return wall.hyper.tangent_solve(F, state)[dofs]


def check_complementarity(wall: FiniteFEWall, result, state) -> None:
    """Gaps >= -tol, forces >= 0 and only where the gap is 0, the residual R at the candidates off
    the plate within the Newton tolerance (its last 2-norm bounds every entry), R >= -that on the
    plate (a node held there is not pulled up), the natural residual within contact_tol."""
    s = result.solution
    c = plate_candidates(wall)
    R, _ = wall.hyper.residual(state.z, state.loads)
    Rc, newton_tol = R[c["dofs"]], s.history[-1]
    on = s.gap <= 0.0
    assert s.converged and s.residual <= TOL
    assert np.all(s.gap >= -TOL) and np.all(s.lam >= 0) and np.all(s.gap[s.lam > 0] <= TOL)
    assert np.all(np.abs(Rc[~on]) <= newton_tol) and np.all(Rc[on] >= -newton_tol)
    assert np.array_equal(s.lam[on], np.maximum(Rc[on], 0.0)) and not s.lam[~on].any()
    assert np.allclose(s.gap, c["points"][:, 1] + state.z[c["dofs"]], rtol=0, atol=1e-18)


def test_small_loads_rest_on_the_plate_as_the_linear_wall_does(small):
    """At P_ext = 8 Pa with h_c0 = 7 um the finite wall is within ~1 % of the linear one and both
    rest on the plate. On the linear contact set A the forces of both are lambda = D_AA^-1 (-g_A)
    (the finite one to first order in its contact displacement), so the relative difference of the
    total force is bounded by (1 + a) / (1 - b) - 1, a = max_A |g_f - g_l| / max_A (-g_l) (the
    free penetrations' difference) and b = ||D_l^-1 (D_T - D_l)||_2 (the compliances'), both
    measured without contact; a node in one contact set only is within delta_c of switching
    (delta_c = max |d_f - d_l| + bound * penetration: the free difference plus that of the contact
    displacement), and A_c differs by at most the window's width 2b times delta_c."""
    lin, fin, off = small
    c = plate_candidates(fin)
    rows, dofs, y0 = c["rows"], c["dofs"], c["points"][:, 1]
    dl, df = lin.rest(P_SMALL), off.rest(P_SMALL)
    eps = np.max(np.abs(df[rows] - dl[rows])) / np.max(np.abs(dl[rows]))
    assert eps < 0.02  # the regime of the test: finite and linear within ~1 %

    contact = WallContact(lin)
    contact.candidates["g0"] = y0.copy()  # the linear wall on the same bound as the finite one: the nodes' heights
    rl, rf = contact.solve(P_SMALL), fin.contact_state(P_SMALL)
    sl, sf = rl.solution, rf.solution
    A = sl.active
    assert sl.converged and sf.converged and A.any() and sf.active.any()
    check_complementarity(fin, rf, fin.rest_state(P_SMALL))

    gl, gf = y0 + dl[rows], y0 + df[rows]
    pen = float(np.max(-gl[A]))
    a = float(np.max(np.abs(gf[A] - gl[A]))) / pen
    Dl = lin.model.compliance(lin.model.selector(dofs[A]), lin.model.selector(dofs[A]).T)
    Dt = tangent_compliance(off, off.rest_state(P_SMALL), dofs[A])
    b = float(np.linalg.norm(np.linalg.solve(Dl, Dt - Dl), 2))
    assert b < 1.0
    bound = (1 + a) / (1 - b) - 1
    assert abs(sf.force / sl.force - 1) <= bound, (sf.force, sl.force, a, b)

    delta_c = float(np.max(np.abs(df[rows] - dl[rows]))) + bound * pen
    D = fin.point_compliance()
    assert np.allclose(D[A], np.diag(Dl), rtol=1e-10, atol=0)
    only = sl.active ^ sf.active
    assert np.all(sl.gap[only] + sl.lam[only] * D[only] <= delta_c)  # one of the two terms is 0
    assert abs(rf.A_c - rl.A_c) <= 2 * fin.b * delta_c

    # the LCP of the finite wall's own tangent about its free state predicts its forces to second
    # order: the tangent changes by b over the load's displacement, by about b pen / max|d| over
    # the contact's
    lam_t = np.linalg.solve(Dt, -gf[A])
    assert np.all(lam_t > 0)
    assert abs(sf.force / lam_t.sum() - 1) <= b * pen / np.max(np.abs(dl[rows]))


def test_off_the_plate_the_bounded_solve_is_the_free_one(replica):
    """At P_ext = 1500 Pa the finite replica stays off the plate (its free state's lowest node is
    0.75 mm above it on this mesh: docs/contact.md), so the bounded solve (vinewtonrsls) gives the
    free solve's (newtonls) state: each is within its own Newton correction K_T^-1 R of the exact
    root, so they differ by at most the sum of the two corrections (and round-off)."""
    _, fin, off = replica
    P = 1500.0
    free = off.rest_state(P)
    c = plate_candidates(fin)
    assert np.min(c["points"][:, 1] + free.z[c["dofs"]]) > 0
    r = fin.contact_state(P)
    bounded = fin.rest_state(P)
    # the free solve first: it stays off the plate, so it is the result (the same SNES, bit for bit)
    assert fin.hyper.snes_type == "newtonls" and off.hyper.snes_type == "newtonls"
    assert not r.closed and r.solution.force == 0.0 and r.solution.converged
    assert np.array_equal(bounded.z, free.z)
    # the variational inequality gives the same state: each is within its own Newton correction
    # K_T^-1 R of the exact root, so they differ by at most the sum of the two (and round-off)
    fin.hyper.set_lower_bounds(c["dofs"], -c["points"][:, 1])
    vi, _ = fin.hyper.solve(P, 0.0, start=fin.hyper.unloaded)
    assert fin.hyper.snes_type == "vinewtonrsls"
    fin.hyper.set_lower_bounds(None)
    corrections = [np.abs(fin.hyper.tangent_solve(fin.hyper.residual(s.z, s.loads)[0], s)) for s in (vi, free)]
    N = fin.hyper.N
    for block in (slice(0, N), slice(N, None)):  # the displacements (m), the scaled pressures
        bound = corrections[0][block].max() + corrections[1][block].max() \
            + 4 * np.finfo(float).eps * np.abs(free.z[block]).max()
        assert np.max(np.abs(vi.z[block] - free.z[block])) <= bound
    assert np.array_equal(r.d, bounded.z[fin.interface_dofs])
    assert abs(r.A_c - off.area(off.interface_displacement(free))) <= 1e-12 * r.A_c


def test_the_finite_replica_rests_on_the_plate_once_the_load_reaches_it(replica):
    """At P_ext = 4500 Pa the free finite replica crosses the plate; with contact it rests on it:
    complementarity at the solver's tolerance, the contact patch around the window's lowest line
    (x = 0), the duct's sides open (A_c > 0), every solve bounded (rest, displacement)."""
    lin, fin, off = replica
    P = 4500.0
    c = plate_candidates(fin)
    free = off.rest_state(P)
    assert np.min(c["points"][:, 1] + free.z[c["dofs"]]) < 0  # free, the latex would cross the plate
    r = fin.contact_state(P)
    check_complementarity(fin, r, fin.rest_state(P))
    s = r.solution
    region = r.region()
    assert r.closed and s.force > 0 and region["points"] >= 1
    assert abs(region["x"][0]) < fin.a and abs(region["x"][1]) < fin.a and abs(region["z"][0]) < fin.b
    assert np.any(np.abs(s.points[s.active, 0]) < 1e-12)  # the lowest line touches
    assert r.A_c > 0 and r.free_min_gap > 0
    assert s.solver == "snes vinewtonrsls" and s.iterations >= 1 and s.history[-1] < s.history[0]
    # rest() and displacement() are the bounded solves
    assert np.array_equal(fin.rest(P), r.d)
    d = fin.displacement(P, np.zeros(fin.pressure_shape))
    assert np.min(c["points"][:, 1] + d[c["rows"]]) >= 0.0
    assert np.max(np.abs(d - r.d)) <= 1e-9 * np.max(np.abs(r.d))


def test_contact_input_is_checked():
    lin, fin, off = walls(COARSE, contact=None)
    with pytest.raises(InputError, match="contact_state needs the plate contact"):
        fin.contact_state(100.0)
    mesh_model = lin.model
    with pytest.raises(InputError, match="contact must be a ContactSettings"):
        FiniteFEWall(mesh_model, off.hyper, lin.x, lin.h0, lin.slices, contact="plate", window_a=lin.a,
                     window_b=lin.b, R=lin.R, h_c0=lin.h_c0, n_circ=8)
    with pytest.raises(InputError, match="wall.contact_tol"):
        FiniteFEWall(mesh_model, off.hyper, lin.x, lin.h0, lin.slices, contact=ContactSettings(contact_tol=-1.0),
                     window_a=lin.a, window_b=lin.b, R=lin.R, h_c0=lin.h_c0, n_circ=8)
    # a SNES type that ignores the bounds is refused before any solve result is used
    with pytest.raises(InputError, match="does not take the plate's bounds"):
        walls(COARSE, options={"snes_type": "newtonls"})
    with pytest.raises(InputError, match="free displacement DOFs"):
        off.hyper.set_lower_bounds(off.hyper.fixed[:1], [0.0])
    # contact_max_iterations caps each SNES solve: one Newton step cannot meet rtol = 1e-10 from any
    # increment, so the continuation fails with PETSc's reason and the residual history
    _, capped, _ = walls(COARSE, contact=ContactSettings(contact_max_iterations=1))
    with pytest.raises(SolverError, match="DIVERGED_MAX_IT") as info:
        capped.contact_state(1500.0)
    assert info.value.reason == "DIVERGED_MAX_IT" and len(info.value.history) == 2
    for w in (fin, off, capped):
        w.close()
