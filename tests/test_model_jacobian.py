"""The model Jacobian (coupling.jacobian = "bernoulli"): its quasi-1D flow, its linear algebra, and
Newton's quadratic convergence when the model is the flow itself."""
import numpy as np
import pytest

from monolithic_fsi.wall.spring import SpringWall
from monolithic_fsi.coupling.problem import CoupledProblem, LoadStep
from monolithic_fsi.fluid.base import Fluid
from monolithic_fsi.fluid.bernoulli import Bernoulli
from monolithic_fsi.fluid.recovery import model_sensitivity, recovery_flow, recovery_of

AIR = Fluid()
X = np.linspace(-0.015, 0.016, 201)


def throat(h_min=1.0e-3, h_far=5e-3, width=4e-3):
    """A smooth constriction with its (unique) minimum at x = 0.5 mm."""
    return (h_far - (h_far - h_min) * np.exp(-((X - 0.5e-3) / width) ** 2))[None, :]


def test_no_recovery_is_the_bernoulli_jet_model():
    # kappa = 0: no recovery downstream of the throat, the free jet of fluid/bernoulli.py (the
    # recovery model keeps the Poiseuille loss downstream too, so the check is inviscid)
    inviscid = Fluid(rho=1.2, nu=1e-30)
    h = np.vstack([throat(), throat(0.6e-3, 4e-3, 3e-3)])
    p, q = recovery_flow(X, h, 300.0, 20.0, 0.0, inviscid)
    ref = Bernoulli(inviscid).solve_pressure_drop(X, h, 300.0, 20.0)
    assert np.allclose(q, ref.q, rtol=1e-12)
    assert np.allclose(p, ref.p, rtol=0, atol=1e-9 * 300)


def test_the_drop_is_met_and_full_inviscid_recovery_has_no_loss():
    h = throat()
    p, q = recovery_flow(X, h, 300.0, 20.0, 0.6, AIR)
    assert p[0, 0] == pytest.approx(300.0) and p[0, -1] == pytest.approx(20.0, abs=1e-9)
    # inviscid, full recovery: p + rho u^2 / 2 is the same everywhere (Bernoulli on the whole
    # duct), in a duct that narrows from inlet to outlet so that the drop has a flux
    h = throat() * (1 - 0.3 * (X - X[0]) / (X[-1] - X[0]))
    p, q = recovery_flow(X, h, 300.0, 20.0, 1.0, Fluid(rho=1.2, nu=1e-30))
    total = p + 0.5 * 1.2 * (q[:, None] / h) ** 2
    assert np.ptp(total) < 1e-9 * 300


def test_recovery_of_inverts_the_model():
    h = np.vstack([throat(), throat(0.8e-3, 6e-3, 5e-3)])
    kappa = np.array([0.37, 0.81])
    p, q = recovery_flow(X, h, 500.0, 0.0, kappa, AIR)
    assert np.allclose(recovery_of(X, h, p, q, AIR), kappa, rtol=1e-9)
    p, q = recovery_flow(X, h, 500.0, 0.0, kappa, AIR, friction=0.0)
    assert np.allclose(recovery_of(X, h, p, q, AIR, friction=0.0), kappa, rtol=1e-9)


def test_model_sensitivity_matches_a_central_difference():
    h = throat()[0]
    step = LoadStep(Pe=400.0, Ps=0.0, P_ext=0.0)
    j = np.array([40, 90, 150])  # upstream, near the throat, downstream (not the minimum itself)
    S, g = model_sensitivity(X, h, step.Pe, step.Ps, AIR, 0.5, j)
    for col, i in enumerate(j):
        e = np.zeros_like(h)
        e[i] = 1e-8
        p1, q1 = recovery_flow(X, (h + e)[None], 400.0, 0.0, 0.5, AIR)
        p0, q0 = recovery_flow(X, (h - e)[None], 400.0, 0.0, 0.5, AIR)
        assert np.allclose(S[:, col], (p1 - p0)[0] / 2e-8, rtol=1e-4, atol=1e-6 * np.abs(S[:, col]).max())
        assert g[col] == pytest.approx((q1 - q0)[0] / 2e-8, rel=1e-4)


def test_gap_compliance_of_local_springs_is_their_flexibility():
    k = 2e5
    mask = np.where(np.abs(X) < 5e-3, 1.0, 0.0)
    wall = SpringWall(X, throat(), k, mask=mask)
    cols = wall.loaded_columns()
    M, rows = wall.gap_compliance(0.0)
    assert np.array_equal(rows, cols)  # only the stations on springs move
    assert np.allclose(M, np.eye(cols.size) / k, rtol=1e-6, atol=1e-12 / k)


def test_model_newton_converges_quadratically_when_the_model_is_the_flow():
    # Bernoulli-Poiseuille flow in a converging channel (minimum gap at the outlet: no jet), on
    # springs: the model (with its Poiseuille loss on) is then the flow and its Jacobian exact,
    # so Newton's method with it, d <- d - J(d)^-1 R(d), converges quadratically
    from test_coupling_spring import L, OIL, P_EXT, P_IN, P_OUT, exact_flux, h_rest

    from monolithic_fsi.coupling.model_jacobian import StepPreconditioner

    k = 1.5e4
    x = np.linspace(0.0, L, 401)
    step = LoadStep(P_IN, P_OUT, P_EXT)

    def problem():
        return CoupledProblem(Bernoulli(OIL, viscous=True, nx=401), SpringWall(x, h_rest(x)[None, :], k),
                              h_floor=1e-7)

    pb = problem()
    pre = StepPreconditioner(every_evaluation=True, friction=1.0)  # the model with the flow's loss
    pre.start(pb, step)
    d, r = pb.rest(P_EXT), []
    for _ in range(12):
        R = pb.residual(d, step)
        r.append(np.max(np.abs(R)))
        if r[-1] < 1e-13:
            break
        d = d - pre.apply(d, R, pb.last_flow)
    r = np.array(r)
    assert r[-1] < 1e-13 and pb.last_flow.q[0] == pytest.approx(exact_flux(k), rel=1e-4)
    big = r[r > 1e-11]  # above the round-off of the finite-difference Jacobian
    orders = np.log(big[2:] / big[1:-1]) / np.log(big[1:-1] / big[:-2])
    assert orders[-1] > 1.8, r


def test_the_model_is_not_trusted_for_a_step_that_starts_far_from_its_solution():
    from monolithic_fsi.coupling.model_jacobian import ModelJacobian

    wall = SpringWall(X, throat(), 2e5)
    pb = CoupledProblem(Bernoulli(AIR), wall)
    jac = ModelJacobian(pb, AIR)
    d = np.zeros(X.size)
    h = throat()[0]
    assert jac.trusted(d, 0.1 * h)  # the first residual would change the gap by 10 %
    assert not jac.trusted(d, 0.5 * h)  # by 50 %: beyond a linear model
