"""An approximate Jacobian of the coupled residual from a cheap flow model: the physics-based
preconditioner of the coupling methods (coupling.jacobian = "bernoulli").

The residual is R(d) = d - G(d), G(d) = rest + C p(h(d)), with C the wall's (linear) response to
the air pressure, h the gap on the flow stations and p the pressure of the imposed drop. Its
Jacobian J = I - C B P, with B = dp/dh of the flow and P = dh/dd of the wall geometry, is out of
reach for the real flow model (one march per gap value). Here B is taken from a quasi-1D model
(fluid/recovery.py: Bernoulli up to the narrowest gap, then a partial pressure recovery, same
drop Pe - Ps, closed form, no march) whose recovery is calibrated on the real flow of the state
where B is built. It keeps what drives the coupling: the suction of the constriction grows like
q^2 / h^2 and the flux adjusts to the imposed drop. A drop towards the inlet (Pe < Ps: inspiration
in the replica's analogy) is the model's forward flow on the mirrored channel (x -> -x, inlet and
outlet swapped: fluid/recovery.py), so B, its recovery and the model's fluxes (q < 0) are the
mirror images of those of the expiratory problem with the pressures swapped. The rest is exact
linear algebra:

    M = P C          the gap change per pascal on each loaded station (Wall.gap_compliance: built
                     once per P_ext by multi-right-hand-side wall solves, its columns by finite
                     differences of h);
    J^-1 r = r + C B (I - M B)^-1 P r        (Woodbury: only a dense system of the size of the
                     gap stations inside the window, a few hundred, is factorized).

Applying J^-1 costs one wall solve and two gap evaluations, no march; building B costs one
model solve per gap station. B is sparse (a station's pressure moves with its own gap and,
through the flux, with the throat's: one entry per column and one full column per slice), so M B
is formed as a sparse product; the dense algebra left (the LU of I - M B, the power iteration of
its spectral radius, the solves) runs on one BLAS thread (``one_blas_thread``). Safeguards: the
loop gain M B is capped at a spectral radius of 0.8 (a model that believes the coupling unstable
turns the Newton step around), and a step changes no gap by more than 30 %. How close the
model's loop gain is to the real flow's, and where it saves iterations and where it costs them
(the default replica, a soft wall, a near-critical spring window), is measured in
docs/coupling.md; on a soft wall it helps only because the trust test (below) keeps it out of the
steps that start far from their solution.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from ..foundation.blas import one_blas_thread
from ..fluid.base import Fluid
from ..fluid.recovery import model_sensitivity, recovery_flow, recovery_of
from .problem import CoupledProblem, LoadStep


def spectral_radius(A: np.ndarray, iterations: int = 40, seed: int = 0) -> float:
    """|largest eigenvalue| of a square matrix by the power method: the mean growth of ||A^k v||
    over the second half of the iterations (after the transient of the start vector), which holds
    for a complex pair too; 0 for a nilpotent or empty A."""
    if A.size == 0:
        return 0.0
    v = np.random.default_rng(seed).normal(size=A.shape[0])
    v /= np.linalg.norm(v)
    log_growth = 0.0
    for k in range(iterations):
        v = A @ v
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return 0.0
        if k >= iterations // 2:
            log_growth += np.log(nv)
        v /= nv
    return float(np.exp(log_growth / (iterations - iterations // 2)))


class ModelJacobian:
    """J^-1 of R(d) = d - G(d) with the flow sensitivity of the Bernoulli-Poiseuille model."""

    def __init__(self, problem: CoupledProblem, fluid: Fluid, friction: float = 0.0):
        self.problem, self.fluid = problem, fluid
        # The Poiseuille loss of the model (1: fully developed) is off by default: its h^-3
        # sensitivity is not that of RNSP's developing boundary layers, and on a soft wall it puts
        # a spurious real eigenvalue into the model's loop gain that the real flow does not have,
        # where the inviscid model keeps the real flow's complex pair (measured: docs/coupling.md).
        self.friction = friction
        self.shape = problem.wall.pressure_shape
        self.columns = problem.wall.loaded_columns()
        self._factor = None
        self._no_flow = False  # the model's step has no pressure drop (B = 0, J = I)
        self.updates = 0
        self.kappa = np.zeros(self.shape[0])  # pressure recovery per slice (0: the free jet)
        self.max_gap_change = 0.3  # largest relative gap change of one model step
        self.trust_gap_change = 0.25  # largest relative gap change of a step's first residual
        self.rho_max = 0.8  # largest spectral radius of the model's loop gain M B
        self.gain_scale, self.loop_gain = 1.0, 0.0
        self.limited = 0  # steps that the limit shortened

    def update(self, d: np.ndarray, step: LoadStep, flow=None) -> None:
        """Rebuild B at the state d of the load step and factorize I - M B; ``flow`` (the real
        flow at d, if known) calibrates the pressure recovery of the model."""
        M, rows = self.problem.wall.gap_compliance(step.P_ext)
        ns, nx = self.shape
        h = self.problem.admissible_gap(d)
        self._rows = rows
        self._no_flow = step.Pe == step.Ps
        if self._no_flow:
            # no pressure drop, no flow: the pressure is Pe whatever the gap, B = 0 and J = I
            # exactly (what the sensitivities and the LU of I would give, without computing them)
            self.gain_scale, self.loop_gain = 1.0, 0.0
            self._B = sp.csr_matrix((self.columns.size, rows.size))
            self._Bq = np.zeros((ns, rows.size))
            self._factor = None
            self._d = d.copy()
            self._h = self.problem.wall.gap(d, check=False)
            self.updates += 1
            return
        if flow is not None and np.any(flow.q):
            self.kappa = recovery_of(self.problem.x, h, flow.p, flow.q, self.fluid, self.friction)
        # B = d p[columns] / d h[rows], block diagonal by slice and sparse within a block (a
        # station's pressure moves with its own gap and, through the flux, with the throat's): its
        # non-zero entries only, so that the loop gain M B is a sparse product
        entries, at_row, at_col = [], [], []
        Bq = np.zeros((ns, rows.size))  # d q_k / d h[rows]
        col_slice, col_x = np.divmod(self.columns, nx)
        row_slice, row_x = np.divmod(rows, nx)
        for k in range(ns):
            rk = np.nonzero(row_slice == k)[0]
            ck = np.nonzero(col_slice == k)[0]
            if rk.size and ck.size:
                Sk, gk = model_sensitivity(self.problem.x, h[k], step.Pe, step.Ps, self.fluid, self.kappa[k], row_x[rk],
                                           friction=self.friction)
                block = Sk[col_x[ck]]
                i, j = np.nonzero(block)
                entries.append(block[i, j])
                at_row.append(ck[i])
                at_col.append(rk[j])
                Bq[k, rk] = gk
        B = sp.csr_matrix((np.concatenate([np.zeros(0)] + entries),
                           (np.concatenate([np.zeros(0, int)] + at_row), np.concatenate([np.zeros(0, int)] + at_col))),
                          shape=(self.columns.size, rows.size))
        # the loop gain: gap change per gap change through flow and wall; (B^T M^T)^T sums each
        # entry over the non-zero entries of a column of B only (M^T made C-contiguous: scipy's
        # product with a Fortran-ordered operand takes a path twenty times slower)
        loop = (B.T.tocsr() @ np.ascontiguousarray(M.T)).T
        with one_blas_thread():
            rho = spectral_radius(loop)
            # The model overestimates the gain near the critical coupling (on a soft local-spring
            # window it believes a stable coupling unstable: docs/coupling.md), and such a model
            # turns the Newton step around. Its gain is capped at rho_max.
            self.gain_scale = min(1.0, self.rho_max / rho) if rho > 0 else 1.0
            self.loop_gain = rho
            self._B = B * self.gain_scale
            self._Bq = Bq * self.gain_scale
            self._factor = la.lu_factor(np.eye(rows.size) - loop * self.gain_scale)
        self._d = d.copy()
        self._h = self.problem.wall.gap(d, check=False)  # the gap at the model's state
        self.updates += 1

    def solve(self, r: np.ndarray) -> np.ndarray:
        """J^-1 r (m), the Newton correction being -J^-1 R, limited so that the step changes no gap
        by more than ``max_gap_change`` of its value: near the model's own instability (I - M B
        nearly singular) its step can be far larger than the real one, and a step that closes the
        channel has no flow."""
        step = self._solve(r)
        h = self._h
        dh = self.problem.wall.gap(self._d - step, check=False) - h
        worst = float(np.max(np.abs(dh) / np.maximum(h, 1e-300)))
        if worst > self.max_gap_change:
            step = step * (self.max_gap_change / worst)
            self.limited += 1
        return step

    def trusted(self, d: np.ndarray, R: np.ndarray) -> bool:
        """Whether a linear model built at d can be trusted for a step whose first residual is R:
        no gap may change by more than ``trust_gap_change`` of itself. A step that starts a large
        fraction of the gap away from its solution (the first flowing step on a soft wall) is
        beyond the reach of the linear model, and the chord model built there diverges; the steps
        of the default scene start close enough to use it (measured: docs/coupling.md)."""
        wall = self.problem.wall
        # the gap at the model's own state is known (StepPreconditioner asks at that state)
        h = self._h if self.updates and np.array_equal(d, self._d) else wall.gap(d, check=False)
        dh = wall.gap(d - R, check=False) - h
        return bool(np.max(np.abs(dh) / np.maximum(h, 1e-300)) <= self.trust_gap_change)

    def _solve(self, r: np.ndarray) -> np.ndarray:
        wall = self.problem.wall
        if self._no_flow:
            y = np.zeros(self.columns.size)  # B = 0
        else:
            scale = max(float(np.max(np.abs(r))), 1e-300)
            t = 1e-7 / scale  # P r by a difference over a 1e-7 m displacement (the gap is nearly linear)
            Pr = (wall.gap(self._d + t * r, check=False) - self._h).ravel() / t
            with one_blas_thread():
                y = self._B @ la.lu_solve(self._factor, Pr[self._rows])
        p = np.zeros(self.shape[0] * self.shape[1])
        p[self.columns] = y
        return r + wall.model_response(p.reshape(self.shape))

    def model_flux(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        """The slice fluxes of the Bernoulli-Poiseuille model on the gap of d (m^2/s; < 0 towards
        the inlet, for Pe < Ps)."""
        h = self.problem.admissible_gap(d)
        return recovery_flow(self.problem.x, h, step.Pe, step.Ps, self.kappa, self.fluid, self.friction)[1]

    def flux_change(self, d: np.ndarray, d_new: np.ndarray) -> np.ndarray:
        """The change of the slice fluxes (m^2/s) that the model predicts for the gap change from
        d to d_new at the same imposed drop."""
        wall = self.problem.wall
        dh = wall.gap(d_new, check=False).ravel() - wall.gap(d, check=False).ravel()
        return self._Bq @ dh[self._rows]


class StepPreconditioner:
    """J^-1 applied to the nested residual R(d) = d - G(d) of one problem. The model is built at
    the first evaluation of each load step, where the flow that calibrates it is known, and kept
    for the step (the chord method: the preconditioned map stays smooth, which the secant
    methods on top of it need); with ``every_evaluation`` it is rebuilt at every evaluation
    (Newton's method with the model's Jacobian). The chord is the default: rebuilding at every
    evaluation saved nothing on the default scene and made the secant methods stall on a
    near-critical spring window where the chord converged (measured: docs/coupling.md)."""

    def __init__(self, every_evaluation: bool = False, friction: float = 0.0):
        self.friction = friction
        self.jac: ModelJacobian | None = None
        self._step: LoadStep | None = None
        self._fresh = False
        self.every_evaluation = every_evaluation  # Newton (True) or the chord method of a step

    def start(self, problem: CoupledProblem, step: LoadStep) -> None:
        if self.jac is None or self.jac.problem is not problem:
            self.jac = ModelJacobian(problem, problem.flow.fluid, self.friction)
        self._step, self._fresh, self.active = step, True, True

    def apply(self, d: np.ndarray, R: np.ndarray, flow) -> np.ndarray:
        """J^-1 R, or R itself for the whole step when the step starts too far from its solution
        for a linear model (``trusted``; with ``every_evaluation``, judged at every evaluation)."""
        if self._fresh or self.every_evaluation:  # (Newton judges and rebuilds at every evaluation)
            self.jac.update(d, self._step, flow)
            self.active = self.jac.trusted(d, R)
            self._fresh = False
        return self.jac.solve(R) if self.active else R


PRECONDITIONERS = {"bernoulli": StepPreconditioner}  # the model Jacobians of coupling.jacobian


def make_preconditioner(name: str) -> StepPreconditioner | None:
    """The model Jacobian ``coupling.jacobian`` names, or None for "none"."""
    return None if name == "none" else PRECONDITIONERS[name]()
