"""Contact of a linear wall with a rigid flat (wall/contact.py, docs/contact.md): the solvers against
closed-form solutions (a tensioned string and a clamped beam pressed onto a flat, to mesh
resolution, with the orders fitted over meshes refined by 3), complementarity, the two solvers
against each other and against enumeration, bad input, failure reports, and the replica's latex
resting on the plate."""
import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from monolithic_fsi.foundation.errors import InputError, SolverError
from monolithic_fsi.wall.contact import CONTACT_SOLVERS, LinearContact, contact_solver

SOLVERS = CONTACT_SOLVERS.names()
TOL = 1e-12  # wall.contact_tol's default, m


def fitted_order(h, e) -> float:
    """The slope of log |e| against log h (least squares)."""
    return float(np.polyfit(np.log(h), np.log(np.abs(e)), 1)[0])


def check_complementarity(pb: LinearContact, s, tol: float = TOL) -> None:
    """gap >= 0, force >= 0 and their product 0, each at the tolerance of the natural residual."""
    dd = np.diag(pb.D)
    assert np.all(np.isfinite(s.lam)) and np.all(s.lam >= 0)
    assert np.allclose(s.gap, pb.g_free + pb.D @ s.lam, rtol=0, atol=tol)
    assert s.gap.min() >= -tol
    assert s.residual <= tol and np.max(np.abs(np.minimum(s.gap, dd * s.lam))) <= tol
    # lambda_i g_i: either the gap is within tol of 0 or the force opens less than tol on its own
    assert np.all(s.lam * np.abs(s.gap) <= tol * np.maximum(s.lam, np.abs(s.gap) / dd) + 1e-300)


# ---- a tensioned string (membrane strip) on a flat -------------------------------------------
# -T v'' = q - p_c on (0, L), v(0) = v(L) = 0, v <= delta (v downward, the flat delta below the
# supports). Contact over [a, L - a], a = sqrt(2 T delta / q), with p_c = q there; support
# reactions q a; no contact if q L^2 / (8 T) <= delta (docs/contact.md).
L, T, Q = 1.0, 1.0, 1.0
A_STRING = 0.25
DELTA_STRING = Q * A_STRING**2 / (2 * T)
MESHES = (10, 30, 90, 270)  # refined by 3: a / h = 2.5 * 3^k keeps the edge mid-element


def string_problem(n: int, delta: float = DELTA_STRING):
    """Linear elements on n uniform elements: the interior nodes, each a candidate."""
    h = L / n
    m = n - 1
    K = sp.diags([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1]) * (T / h)
    x = np.arange(1, n) * h
    pb = LinearContact.from_stiffness(K, np.full(m, Q * h), sp.identity(m), np.full(m, delta),
                                      area=np.full(m, h), points=x[:, None])
    return pb, x, h


@pytest.mark.parametrize("name", SOLVERS)
def test_string_on_a_flat_contact_length_and_reactions(name):
    solver = contact_solver(name)
    hs, err_a, err_l = [], [], []
    for n in MESHES:
        pb, x, h = string_problem(n)
        s = solver.solve(pb)
        assert s.converged, s.reason
        check_complementarity(pb, s)
        act = np.flatnonzero(s.active)
        x_first = x[act[0]]
        # support reaction of the discrete string (linear elements: exact nodal equation at node 0)
        R = T * s.u[0] / h + Q * h / 2
        # equilibrium: the load is carried by the supports and the flat
        assert s.force == pytest.approx(Q * L - 2 * R, rel=1e-10)
        # the free span is an exact discrete parabola through (0, 0) and (x_first, delta): its reaction
        # is q (a^2 / x_first + x_first) / 2, a second-order error in the edge's position
        assert R / Q == pytest.approx((A_STRING**2 / x_first + x_first) / 2, rel=1e-10)
        assert abs(x_first - A_STRING) <= h
        # the pressure is q at every contact node but the edge ones
        assert np.allclose(s.pressure[act[1:-1]], Q, rtol=1e-9)
        hs.append(h)
        err_a.append(R / Q - A_STRING)
        err_l.append((x[act[-1]] - x_first) - (L - 2 * A_STRING))
    assert all(abs(e) <= 2 * h for e, h in zip(err_l, hs))  # the contact length to mesh resolution
    assert fitted_order(hs, err_l) >= 0.9  # the edge resolved by the nodes: first order
    assert fitted_order(hs, err_a) >= 1.9  # (x_first - a)^2 <= h^2: second order


def test_string_without_contact_is_the_free_solution():
    """A load too small to reach the flat: no force, the displacement exactly the unconstrained one."""
    delta = 1.01 * Q * L**2 / (8 * T)
    for name in SOLVERS:
        pb, x, h = string_problem(30, delta)
        s = contact_solver(name).solve(pb)
        assert s.converged and not s.active.any() and s.force == 0.0 and s.iterations <= 1
        assert np.array_equal(s.u, pb.u_free)
        assert np.allclose(s.u, Q * x * (L - x) / (2 * T), rtol=1e-10)  # the parabola, nodally exact


# ---- a clamped Euler-Bernoulli beam on a flat ------------------------------------------------
# EI w'''' = q - p_c, w = w' = 0 at x = 0 and L, w <= delta. Contact over [a, L - a] with
# a = (72 EI delta / q)^(1/4) when delta < q L^4 / (1152 EI): p_c = q inside, a concentrated
# reaction q a / 3 at each edge, the clamp reactions 2 q a / 3. For q L^4 / (1152 EI) <= delta <
# q L^4 / (384 EI) the beam touches at midspan only, with the force q L / 2 - 192 EI delta / L^3.
EI = 1.0
A_BEAM = 0.25
DELTA_BEAM = Q * A_BEAM**4 / (72 * EI)


def beam_problem(n: int, delta: float = DELTA_BEAM):
    """Hermite cubic elements (w, w' at each node) on n uniform elements, clamped ends; the
    candidates are the interior deflections. Returns the problem, the full stiffness and load
    (for the clamp reaction) and the free DOFs."""
    h = L / n
    ke = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                               [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    fe = Q * np.array([h / 2, h * h / 12, h / 2, -h * h / 12])
    ndof = 2 * (n + 1)
    rows, cols = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    e0 = 2 * np.arange(n)[:, None, None]
    K = sp.csr_matrix((np.tile(ke.ravel(), n), ((e0 + rows).ravel(), (e0 + cols).ravel())), shape=(ndof, ndof))
    f = np.bincount((2 * np.arange(n)[:, None] + np.arange(4)).ravel(), np.tile(fe, n), ndof)
    free = np.arange(2, ndof - 2)
    w = np.arange(2, ndof - 2, 2)
    N = sp.csr_matrix((np.ones(w.size), (np.arange(w.size), np.searchsorted(free, w))), shape=(w.size, free.size))
    pb = LinearContact.from_stiffness(K[free][:, free], f[free], N, np.full(w.size, delta), area=np.full(w.size, h),
                                      points=(np.arange(1, n) * h)[:, None])
    return pb, K, f, free, h


def clamp_reaction(K, f, free, u_free_dofs) -> float:
    u = np.zeros(K.shape[0])
    u[free] = u_free_dofs
    return float(f[0] - (K @ u)[0])  # upward force of the clamp at x = 0


@pytest.mark.parametrize("name", SOLVERS)
def test_clamped_beam_on_a_flat_contact_length_and_edge_reactions(name):
    solver = contact_solver(name)
    hs, err_a, err_l, err_edge, err_force = [], [], [], [], []
    for n in MESHES[1:]:
        pb, K, f, free, h = beam_problem(n)
        s = solver.solve(pb)
        assert s.converged, s.reason
        check_complementarity(pb, s)
        x = pb.points[:, 0]
        act = np.flatnonzero(s.active)
        x_first = x[act[0]]
        R = clamp_reaction(K, f, free, s.u)
        # equilibrium, to the round-off of the contact forces: D's condition number ~ (L / h)^4 times eps
        assert s.force == pytest.approx(Q * L - 2 * R, rel=10 * np.linalg.cond(pb.D) * np.finfo(float).eps)
        # the concentrated edge reaction: the contact force of a half span beyond q over its contact
        edge = s.force / 2 - Q * (L / 2 - x_first)
        hs.append(h)
        err_a.append(1.5 * R / Q - A_BEAM)  # a from the clamp reaction 2 q a / 3
        err_l.append((x[act[-1]] - x_first) - (L - 2 * A_BEAM))
        err_edge.append(edge - Q * A_BEAM / 3)
        err_force.append(s.force - Q * (L - 4 * A_BEAM / 3))
    assert all(abs(e) <= 2 * h for e, h in zip(err_l, hs))  # the contact length to mesh resolution
    assert all(abs(e) <= Q * h for e, h in zip(err_edge, hs))  # the edge force: its share of one element
    assert fitted_order(hs, err_l) >= 0.9 and fitted_order(hs, err_edge) >= 0.9
    # the clamp reaction and the total contact force are integrals of the solution: they converge
    # faster than the edge's position (approaching second order, docs/contact.md)
    assert fitted_order(hs, err_a) >= 1.5 and fitted_order(hs, err_force) >= 1.5


@pytest.mark.parametrize("name", SOLVERS)
def test_clamped_beam_touching_at_midspan_carries_the_closed_form_force(name):
    """Between q L^4 / (1152 EI) and q L^4 / (384 EI) the beam touches at one point: Hermite
    elements are nodally exact for a uniform load and a point force at a node, so the force is
    the closed form's to round-off."""
    delta = 0.5 * (Q * L**4 / (1152 * EI) + Q * L**4 / (384 * EI))
    pb, K, f, free, h = beam_problem(20, delta)
    s = contact_solver(name).solve(pb)
    assert s.converged
    assert np.flatnonzero(s.active).tolist() == [int(np.argmin(np.abs(pb.points[:, 0] - L / 2)))]
    assert s.force == pytest.approx(Q * L / 2 - 192 * EI * delta / L**3, rel=1e-9)


# ---- complementarity, agreement, the safeguard ----------------------------------------------
def enumerated(pb: LinearContact) -> np.ndarray:
    """The LCP's solution by trying every active set (a small problem)."""
    m = pb.size
    for A in itertools.product([False, True], repeat=m):
        A = np.array(A)
        lam = np.zeros(m)
        if A.any():
            lam[A] = np.linalg.solve(pb.D[np.ix_(A, A)], -pb.g_free[A])
        g = pb.g_free + pb.D @ lam
        if np.all(lam >= 0) and np.all(g[~A] >= 0):
            return lam
    raise AssertionError("no active set solves the LCP")


def test_an_active_set_cycle_is_resolved_by_lawson_hanson():
    """A positive definite D (not the inverse of an M-matrix) on which the primal-dual active set
    method comes back to a set it met: the safeguard finds the unique solution."""
    A = np.array([[1.4, 0.9, 0.7], [0.7, 2.2, 0.7], [-0.3, -2.4, -0.9]])
    pb = LinearContact(A @ A.T + 0.1 * np.eye(3), [0.1, 1.6, -1.8])
    exact = enumerated(pb)
    s = contact_solver("active_set").solve(pb)
    assert s.converged and "Lawson-Hanson" in s.reason
    check_complementarity(pb, s)
    assert np.allclose(s.lam, exact, rtol=1e-12, atol=1e-14)
    v = contact_solver("vi").solve(pb)
    assert v.converged and np.allclose(v.lam, exact, rtol=1e-12, atol=1e-14)


def test_the_solvers_agree_on_random_problems():
    rng = np.random.default_rng(3)
    for m in (6, 40):
        B = rng.standard_normal((m, m))
        pb = LinearContact(B @ B.T / m + 0.05 * np.eye(m), rng.standard_normal(m))
        sols = [contact_solver(name).solve(pb) for name in SOLVERS]
        for s in sols:
            assert s.converged, s.reason
            check_complementarity(pb, s)
        assert all(np.array_equal(s.active, sols[0].active) for s in sols)
        assert all(np.max(np.abs(s.gap - sols[0].gap)) <= 2 * TOL for s in sols)
        if m <= 6:
            assert np.allclose(sols[0].lam, enumerated(pb), rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("name", SOLVERS)
def test_a_failed_solve_reports_its_reason_and_history(name):
    pb, x, h = string_problem(90)  # the active set needs more than 3 updates from no contact
    s = contact_solver(name, contact_max_iterations=3).solve(pb)
    assert not s.converged and s.reason
    assert 1 <= len(s.history) <= 4 and np.all(np.isfinite(s.history))
    assert np.all(np.isfinite(s.lam)) and np.all(s.lam >= 0) and np.isfinite(s.residual) and s.residual > TOL
    with pytest.raises(SolverError) as info:
        s.raise_if_failed()
    assert info.value.history == s.history


def test_a_warm_start_from_the_solution_takes_one_iteration():
    pb, x, h = string_problem(90)
    for name in SOLVERS:
        solver = contact_solver(name)
        s = solver.solve(pb)
        again = solver.solve(pb, s.lam)
        assert again.converged and again.iterations <= 1 and np.array_equal(again.active, s.active)


# ---- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize("values, message", [
    ({"contact_tol": -1e-9}, r"wall\.contact_tol = -1e-09 m: outside the allowed range \(0, inf\) m"),
    ({"contact_tol": 0.0}, r"wall\.contact_tol = 0\.0 m: outside the allowed range \(0, inf\) m"),
    ({"contact_tol": float("nan")}, r"wall\.contact_tol = nan: expected a finite number in \(0, inf\) m"),
    ({"contact_max_iterations": 0}, r"wall\.contact_max_iterations = 0: outside the allowed range \[1, 100000\]"),
    ({"contact_max_iterations": 2.5}, r"wall\.contact_max_iterations = 2\.5: expected a finite integer"),
    ({"contact_petsc_options": {}}, r"wall\.contact_petsc_options: not a key of the contact solver 'active_set'"),
])
def test_bad_settings_are_input_errors_naming_the_key_and_range(values, message):
    with pytest.raises(InputError, match=message):
        contact_solver("active_set", **values)


def test_bad_solver_and_petsc_options_are_input_errors():
    with pytest.raises(InputError, match=r"wall\.contact_solver = 'simplex': unknown; allowed values are 'active_set', 'vi'"):
        contact_solver("simplex")
    with pytest.raises(InputError, match=r"snes_type = 'newtonls' is not a VI solver"):
        contact_solver("vi", contact_petsc_options={"snes_type": "newtonls"})
    with pytest.raises(InputError, match=r"wall\.contact_tol"):
        contact_solver("vi", contact_tol=-1.0)
    assert contact_solver("vi", contact_petsc_options={"snes_type": "vinewtonssls"}).options_left() == []


def test_bad_problems_are_input_errors():
    with pytest.raises(InputError, match=r"D has shape \(3, 4\), expected \(3, 3\)"):
        LinearContact(np.ones((3, 4)), np.zeros(3))
    with pytest.raises(InputError, match="not symmetric"):
        LinearContact([[1.0, 0.5], [0.0, 1.0]], np.zeros(2))
    with pytest.raises(InputError, match="not positive definite"):
        LinearContact([[1.0, 1.0], [1.0, 1.0]], np.zeros(2))
    with pytest.raises(InputError, match="non-finite"):
        LinearContact(np.eye(2), [0.0, np.inf])
    with pytest.raises(InputError, match=r"area must hold 2 positive areas"):
        LinearContact(np.eye(2), np.zeros(2), area=[1.0, 0.0])
    with pytest.raises(InputError, match=r"K has shape \(3, 3\), N \(2, 4\)"):
        LinearContact.from_stiffness(sp.identity(3), np.ones(3), sp.csr_matrix((2, 4)), np.zeros(2))
    with pytest.raises(InputError, match="lam0 has 2 entries, the problem 3 points"):
        contact_solver().solve(LinearContact(np.eye(3), np.zeros(3)), np.zeros(2))


# ---- the replica's latex on the plate --------------------------------------------------------
@pytest.fixture(scope="module")
def replica():
    """The replica's linear wall on a coarse mesh (the default mesh: docs/contact.md)."""
    from monolithic_fsi.case.build import build
    from monolithic_fsi.scene import load_scene

    models = build(load_scene(None, ["wall.n_circ=8", "wall.n_axial=6", "wall.contact='none'"]))
    yield models.wall
    models.wall.close()


def test_the_replica_rests_on_the_plate_at_1500_pa(replica):
    from monolithic_fsi.wall.contact import WallContact

    wall = replica
    assert wall.gap(wall.rest(1500.0), check=False).min() < 0  # unconstrained, the latex crosses the plate
    results = {name: WallContact(wall, name).solve(1500.0) for name in SOLVERS}
    r = results["active_set"]
    s = r.solution
    assert s.converged and r.closed and s.force > 0
    assert s.min_gap >= -TOL and r.free_min_gap >= -TOL and s.residual <= TOL
    assert np.all(s.lam >= 0) and np.all(s.pressure >= 0)
    region = r.region()
    assert region["points"] >= 1 and abs(region["x"][0]) < wall.a and abs(region["z"][0]) < wall.b
    assert r.A_c > 0  # part of the latex rests on the plate, the duct's sides stay open
    v = results["vi"]
    assert v.solution.converged and np.array_equal(v.solution.active, s.active)
    assert np.max(np.abs(v.solution.gap - s.gap)) <= 2 * TOL and np.max(np.abs(v.d - r.d)) <= 2 * TOL

    # the working set gives the LCP's solution over every candidate (all columns computed)
    full = WallContact(wall)
    full._ensure(np.ones(full.size, dtype=bool))
    c = full.candidates
    D = full._W[c["rows"]]
    pb = LinearContact(D, c["g0"] + wall.rest(1500.0)[c["rows"]], area=c["area"])
    every = contact_solver().solve(pb)
    assert every.converged and np.array_equal(every.active, s.active)
    assert np.max(np.abs(every.gap - s.gap)) <= 2 * TOL


def test_the_replica_below_contact_is_its_free_state(replica):
    from monolithic_fsi.wall.contact import WallContact

    r = WallContact(replica).solve(300.0)
    assert not r.closed and r.rounds == 0 and r.columns == 0
    assert np.array_equal(r.d, replica.rest(300.0)) and r.A_c == replica.area(replica.rest(300.0))


def test_the_wall_contact_needs_the_linear_fe_wall():
    from monolithic_fsi.wall.contact import WallContact
    from monolithic_fsi.wall.rigid import RigidWall

    with pytest.raises(InputError, match="needs the linear finite-element wall"):
        WallContact(RigidWall(np.linspace(-1e-2, 1e-2, 5), np.ones((1, 5))))
