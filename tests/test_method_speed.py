"""The default method's dense work made cheaper without changing what it computes: the model
Jacobian's sparse loop gain against the dense formula it replaces, its results independent of the
BLAS thread count, and the one-thread context of the small dense algebra."""
import numpy as np
import pytest
import scipy.linalg as la

from monolithic_fsi.coupling.model_jacobian import ModelJacobian
from monolithic_fsi.foundation import blas
from monolithic_fsi.foundation.blas import one_blas_thread, openblas_controls
from monolithic_fsi.coupling.problem import CoupledProblem, LoadStep
from monolithic_fsi.fluid.base import Fluid
from monolithic_fsi.fluid.bernoulli import Bernoulli
from monolithic_fsi.fluid.recovery import model_sensitivity
from monolithic_fsi.wall.base import Wall

AIR = Fluid()
X = np.linspace(-0.015, 0.016, 201)
STEP = LoadStep(Pe=400.0, Ps=0.0, P_ext=0.0)


class CoupledSpringWall(Wall):
    """Springs coupled along and across the slices: d = C (P_ext - p) with a dense SPD C inside the
    window (the FE wall's compliance is dense too), h = h0 - d. Its response sums in a fixed order
    (no BLAS), so that only the model Jacobian's own algebra could depend on the thread count."""

    def __init__(self, h0: np.ndarray, compliance: float = 2e-6):
        super().__init__(X, h0)
        ns, nx = self.h0.shape
        window = np.abs(X - 0.5e-3) < 0.008
        self.loaded = np.nonzero(np.tile(window, ns))[0]
        xs, zs = np.tile(X, ns)[self.loaded], np.repeat(np.arange(ns), nx)[self.loaded]
        # a smooth positive kernel in (x, slice): dense, symmetric positive definite
        self.C = compliance * np.exp(-((xs[:, None] - xs[None, :]) / 2e-3) ** 2
                                     - 0.5 * (zs[:, None] - zs[None, :]) ** 2)
        self.size = self.h0.size

    def _apply(self, f: np.ndarray) -> np.ndarray:
        d = np.zeros(self.size)
        d[self.loaded] = (self.C * np.asarray(f).ravel()[self.loaded][None, :]).sum(axis=1)
        return d

    def rest(self, P_ext):
        return self._apply(np.full(self.h0.shape, float(P_ext)))

    def response(self, p):
        self.structure_solves += 1
        return -self._apply(p)

    def gap(self, d, check=True):
        return self.h0 - np.reshape(d, self.h0.shape)

    def loaded_columns(self):
        return self.loaded


def problem(slices: int = 3) -> CoupledProblem:
    widths = 1e-3 * (1.0 + 0.2 * np.arange(slices))
    h0 = np.vstack([5e-3 - (5e-3 - w) * np.exp(-((X - 0.5e-3) / 4e-3) ** 2) for w in widths])
    return CoupledProblem(Bernoulli(AIR), CoupledSpringWall(h0))


def dense_inverse_jacobian(pb: CoupledProblem, jac: ModelJacobian, d: np.ndarray, r: np.ndarray) -> np.ndarray:
    """J^-1 r = r + C B (I - M B)^-1 P r with B assembled dense and the system solved densely: the
    formula of the module doc, written out independently of ModelJacobian's sparse algebra."""
    wall = pb.wall
    M, rows = wall.gap_compliance(STEP.P_ext)
    ns, nx = wall.pressure_shape
    h = pb.admissible_gap(d)
    columns = wall.loaded_columns()
    B = np.zeros((columns.size, rows.size))
    col_slice, col_x = np.divmod(columns, nx)
    row_slice, row_x = np.divmod(rows, nx)
    for k in range(ns):
        rk, ck = np.nonzero(row_slice == k)[0], np.nonzero(col_slice == k)[0]
        Sk, _ = model_sensitivity(pb.x, h[k], STEP.Pe, STEP.Ps, AIR, jac.kappa[k], row_x[rk], friction=jac.friction)
        B[np.ix_(ck, rk)] = Sk[col_x[ck]]
    loop = jac.gain_scale * (M @ B)
    t = 1e-7 / np.max(np.abs(r))
    Pr = ((wall.gap(d + t * r) - wall.gap(d)).ravel() / t)[rows]
    y = jac.gain_scale * (B @ la.solve(np.eye(rows.size) - loop, Pr))
    p = np.zeros(ns * nx)
    p[columns] = y
    return r + wall.response(p.reshape(ns, nx))


@pytest.mark.parametrize("friction", [0.0, 1.0])
def test_the_sparse_model_jacobian_is_the_dense_formula(friction):
    # friction 0 (the default): B has one entry per column but the throat's; with the Poiseuille
    # loss a station's pressure moves with every gap upstream of it (dense triangular blocks)
    pb = problem()
    d = pb.rest(STEP.P_ext) + 2e-5 * np.sin(np.linspace(0, 7, pb.size))
    jac = ModelJacobian(pb, AIR, friction=friction)
    jac.update(d, STEP, pb.solve_flow(d, STEP))
    assert jac.loop_gain > 0.05  # a real coupling through the flow
    r = np.random.default_rng(0).normal(scale=1e-6, size=pb.size)
    ref = dense_inverse_jacobian(pb, jac, d, r)
    # the same algebra summed in another order: round-off of a system of a few hundred unknowns
    # whose condition is at most 1 / (1 - rho) = 5
    np.testing.assert_allclose(jac._solve(r), ref, rtol=0, atol=1e-11 * np.max(np.abs(ref)))
    assert jac.trusted(d, r) == (np.max(np.abs(pb.wall.gap(d - r) - pb.wall.gap(d)) / pb.wall.gap(d)) <= 0.25)


def test_without_a_pressure_drop_the_model_jacobian_is_the_identity():
    # Pe = Ps: no flow, the pressure is Pe whatever the gap (B = 0), so J^-1 r = r exactly, as the
    # dense formula gives it, and the model predicts no change of the fluxes
    pb = problem()
    still = LoadStep(Pe=150.0, Ps=150.0, P_ext=0.0)
    d = pb.rest(still.P_ext) + 2e-5 * np.sin(np.linspace(0, 7, pb.size))
    jac = ModelJacobian(pb, AIR)
    jac.update(d, still, pb.solve_flow(d, still))
    r = np.random.default_rng(2).normal(scale=1e-6, size=pb.size)
    np.testing.assert_array_equal(jac.solve(r), r)
    assert jac.loop_gain == 0.0 and jac.gain_scale == 1.0
    np.testing.assert_array_equal(jac.flux_change(d, d + r), np.zeros(pb.wall.pressure_shape[0]))
    h = pb.admissible_gap(d)
    S, g = model_sensitivity(pb.x, h[0], still.Pe, still.Ps, AIR, 0.3, np.arange(40, 160))
    assert not S.any() and not g.any()  # what the skipped sensitivities are


def _set_threads(n: int) -> list[int]:
    controls = openblas_controls()
    before = [int(get()) for _, get in controls]
    for set_threads, _ in controls:
        set_threads(n)
    return before


def test_the_model_jacobian_does_not_depend_on_the_blas_thread_count():
    if not openblas_controls():
        pytest.skip("no OpenBLAS found in this process: the thread count cannot be set")
    pb = problem()
    d = pb.rest(STEP.P_ext) + 2e-5 * np.sin(np.linspace(0, 7, pb.size))
    flow = pb.solve_flow(d, STEP)
    r = np.random.default_rng(1).normal(scale=1e-6, size=pb.size)
    out = []
    saved = _set_threads(1)
    try:
        for n in (1, 2):
            _set_threads(n)
            jac = ModelJacobian(pb, AIR)
            jac.update(d, STEP, flow)
            out.append((jac.loop_gain, jac.solve(r)))
    finally:
        for (set_threads, _), n in zip(openblas_controls(), saved):
            set_threads(n)
    assert out[0][0] == out[1][0]
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_one_blas_thread_sets_one_thread_and_restores_the_count():
    controls = openblas_controls()
    if not controls:
        pytest.skip("no OpenBLAS found in this process")
    saved = _set_threads(2)
    try:
        with one_blas_thread():
            assert [int(get()) for _, get in controls] == [1] * len(controls)
            with one_blas_thread():  # nested: still one, and the outer block's count kept
                pass
            assert [int(get()) for _, get in controls] == [1] * len(controls)
        assert [int(get()) for _, get in controls] == [2] * len(controls)
        with pytest.raises(ZeroDivisionError):
            with one_blas_thread():
                1 / 0
        assert [int(get()) for _, get in controls] == [2] * len(controls)
    finally:
        for (set_threads, _), n in zip(controls, saved):
            set_threads(n)


def test_without_openblas_the_context_changes_nothing(monkeypatch):
    monkeypatch.setattr(blas, "_openblas_controls", [])
    with one_blas_thread():
        x = np.linalg.solve(np.eye(3) * 2.0, np.ones(3))
    np.testing.assert_array_equal(x, 0.5 * np.ones(3))
