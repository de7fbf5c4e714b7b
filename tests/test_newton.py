"""The monolithic Newton system over the finite-strain wall (coupling/newton.py): its Jacobian is
the derivative of its residual, Newton converges quadratically on a load step, and the ramp agrees
with the paper's segregated scheme converged far below the tolerance."""
import numpy as np
import pytest

from monolithic_fsi.case.build import build
from monolithic_fsi.coupling import newton as N
from monolithic_fsi.coupling.monolithic import MonolithicSolver
from monolithic_fsi.foundation.errors import InputError
from monolithic_fsi.case.simulation import solve
from monolithic_fsi.scene import load_scene

CHEAP = ['wall.kinematics="finite"', "wall.contact='none'", "flow.model='bernoulli_poiseuille'", "flow.nx=80",
         "wall.n_circ=10",
         "wall.n_axial=6", "loading.P_ext=300.0", "loading.steps=4", "loading.Pe_max=400.0"]
NEWTON = ["coupling.method='monolithic'", "coupling.inner='newton'", "coupling.jacobian='none'"]


@pytest.fixture(scope="module")
def first_step():
    scene = load_scene(None, CHEAP + NEWTON + ["coupling.cv=1e-8"])
    models = build(scene)
    problem, wall = models.problem, models.wall
    step = scene.load_steps()[1]
    wall.rest_state(step.P_ext)
    solver = MonolithicSolver(MonolithicSolver.Settings(cv=1e-8, inner="newton"))
    q0 = solver.initial_fluxes(problem, step, wall.rest(step.P_ext))
    return problem, wall, step, q0, solver.pressure_scale(problem)


def test_jacobian_action_is_the_derivative_of_the_residual(first_step):
    """J v against (F(X + h v) - F(X)) / h: the difference's error falls as h (first order) to
    the directional difference's own, in both the wall's and the fluxes' directions."""
    from petsc4py import PETSc

    problem, wall, step, q0, _ = first_step
    nw, ns = wall.n_free, q0.size
    # the residual of the module docstring, written out here (not the solver's NewtonSystem)
    c = float(np.sum(wall.model.quadrature_weights("outer"))) / (wall.interface_dofs.size / 3)
    assert wall.area_per_interface_node() == c

    def evaluate(X):
        sol = problem.solve_flow_flux(wall.interface_of(X[:nw]), step, X[nw:])
        R, _ = wall.equilibrium_residual(X[:nw], step.P_ext, sol.p)
        return sol, np.concatenate([R, c * (sol.p[:, -1] - step.Ps)])

    X0 = np.concatenate([wall.current_unknowns(), q0])
    system = N.NewtonSystem(problem, step)
    assert np.array_equal(system.evaluate(X0)[1], evaluate(X0)[1])
    jac = N.MatrixFreeJacobian(system)
    jac.update(X0)
    F0 = evaluate(X0)[1]
    rng = np.random.default_rng(3)
    for part in (slice(0, nw), slice(nw, nw + ns)):
        v = np.zeros(nw + ns)
        v[part] = rng.standard_normal(v[part].size) * (1e-6 if part.start == 0 else 1e-3)
        xv, yv = PETSc.Vec().createWithArray(v.copy()), PETSc.Vec().createSeq(nw + ns)
        jac.mult(None, xv, yv)
        Jv = yv.getArray().copy()
        errors = [np.linalg.norm((evaluate(X0 + h * v)[1] - F0) / h - Jv) / np.linalg.norm(Jv) for h in (1e-1, 1e-2)]
        print(part, errors)
        assert errors[1] < 0.2 * errors[0] and errors[1] < 1e-3, errors


def test_the_newton_system_asks_the_wall_for_its_declared_capability(first_step):
    """A wall that does not declare NewtonSystemWall is refused, whatever attributes it has."""
    from types import SimpleNamespace

    from monolithic_fsi.wall.rigid import RigidWall

    problem, wall, *_ = first_step
    N.WallFlowNewton.check_wall(problem)
    rigid = RigidWall(np.linspace(0.0, 0.02, 5), np.full((1, 5), 1e-3))
    rigid.equilibrium_residual = wall.equilibrium_residual  # the attribute alone is not the capability
    with pytest.raises(InputError, match="kinematics = 'finite'"):
        N.WallFlowNewton.check_wall(SimpleNamespace(wall=rigid))


def test_newton_converges_quadratically_on_a_load_step(first_step):
    problem, wall, step, q0, scale = first_step
    newton = N.WallFlowNewton(1e-8, 15)
    out, stats = newton.solve(problem, step, q0, scale)
    r = np.array(stats.history)
    print(stats)
    assert out is not None and out.converged and out.residual < 1e-8
    assert stats.iterations <= 8
    # the asymptotic range: each residual about the square of the one before, r_{k+1} = C r_k^2
    tail = [k for k in range(1, len(r) - 1) if r[k] < 1e-2 * r[0] and r[k + 1] > 1e3 * np.finfo(float).eps * r[0]]
    assert tail, r
    orders = [np.log(r[k + 1] / r[k]) / np.log(r[k] / r[k - 1]) for k in tail]
    # above the golden ratio, the order of any secant method: Newton (2, a little less with the
    # inexact GMRES solve and the directional difference of the flow)
    assert all(1.65 < o < 2.6 for o in orders), (orders, r)


def test_ramp_agrees_with_the_converged_segregated_scheme():
    """The accepted states of both are fixed points of the same map within their tolerances: A_c
    within W (cv_newton + cv_ref) / (1 - rho) (tests/test_stability.py's bound, rho = 0.9)."""
    newton = solve(build(load_scene(None, CHEAP + NEWTON + ["coupling.cv=1e-8"])))
    ref_scene = load_scene(None, CHEAP + ["coupling.method='segregated'", "coupling.iterations=60",
                                          "coupling.cv=1e-10"])
    ref = solve(build(ref_scene))
    W = ref_scene.geometry.duct_width
    for a, b in zip(newton.steps, ref.steps):
        assert a.converged and b.converged
        assert abs(a.A_c - b.A_c) <= W * (1e-8 + 1e-10) / (1 - 0.9), (a.Pe, a.A_c, b.A_c)
    assert newton.totals.monolithic_fallbacks == 0
    assert all("Newton over the wall" in s.reason for s in newton.steps[1:])


def test_the_linear_wall_is_refused(tmp_path, capsys):
    """Bad input: refused by the scene check, before any model is built; exit 2, no file written."""
    from monolithic_fsi.commands import main

    linear = [o for o in CHEAP if "kinematics" not in o] + NEWTON
    with pytest.raises(InputError, match="kinematics = 'finite'"):
        load_scene(None, linear)
    out = tmp_path / "out"
    assert main(["run", "replica", *sum((["--set", o] for o in linear), []), "--output-dir", str(out), "-q"]) == 2
    assert "coupling.inner = 'newton'" in capsys.readouterr().err and not out.exists()
