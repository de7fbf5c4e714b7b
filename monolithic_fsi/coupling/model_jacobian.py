"""An approximate Jacobian of the coupled residual from a cheap flow model: the physics-based
preconditioner of the coupling methods (coupling.jacobian = "bernoulli").

The residual is R(d) = d - G(d), G(d) = rest + C p(h(d)), with C the wall's (linear) response to
the air pressure, h the gap on the flow stations and p the pressure of the imposed drop. Its
Jacobian J = I - C B P, with B = dp/dh of the flow and P = dh/dd of the wall geometry, is out of
reach for the real flow model (one march per gap value). Here B is taken from a quasi-1D model
(``recovery_flow``: Bernoulli up to the narrowest gap, then a partial pressure recovery, same
drop Pe - Ps, closed form, no march) whose recovery is calibrated on the real flow of the state
where B is built. It keeps what drives the coupling: the suction of the constriction grows like
q^2 / h^2 and the flux adjusts to the imposed drop. The rest is exact linear algebra:

    M = P C          the gap change per pascal on each loaded station (built once per P_ext by
                     multi-right-hand-side wall solves, its columns by finite differences of h);
    J^-1 r = r + C B (I - M B)^-1 P r        (Woodbury: only a dense system of the size of the
                     gap stations inside the window, a few hundred, is factorized).

Applying J^-1 costs one wall solve and two gap evaluations, no march; building B costs one
model solve per gap station. Safeguards: the loop gain M B is capped at a spectral radius of
0.8 (a model that believes the coupling unstable turns the Newton step around), and a step
changes no gap by more than 30 %. Measured (docs/coupling.md): on the default replica the
model's leading loop-gain eigenvalues are 0.31 +- 0.26i against the real 0.30 +- 0.29i, and
every method needs about 2 iterations per load step; on a soft wall (E = 0.5 MPa) it helps
the nested methods once the trust test (below) keeps it out of the steps that start far away,
and on a near-critical spring window it slows IQN-ILS down (40 iterations instead of 32).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la

from ..fluid.base import Fluid
from .interface import Wall
from .problem import CoupledProblem, LoadStep


def gap_compliance(wall: Wall, d_ref: np.ndarray, columns: np.ndarray, shape: tuple[int, int],
                   probe_displacement: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """(M, rows): M[i, j] = d h_rows[i] / d p_columns[j] (m/Pa) at d_ref, restricted to the gap
    stations that move (``rows``, flat indices of the (n_slices, nx) gap)."""
    C = wall.response_columns(columns)  # (size, n_columns), m/Pa
    h_ref = wall.gap(d_ref, check=False).ravel()
    M = np.empty((h_ref.size, columns.size))
    for j in range(columns.size):
        # the gap is nearly linear in d (the deformed curve is resampled): a difference over a
        # displacement of probe_displacement keeps the linearization error at that scale
        t = probe_displacement / max(float(np.max(np.abs(C[:, j]))), 1e-300)
        M[:, j] = (wall.gap(d_ref + t * C[:, j], check=False).ravel() - h_ref) / t
    rows = np.nonzero(np.any(M != 0.0, axis=1))[0]
    return M[rows], rows


def recovery_flow(x: np.ndarray, h: np.ndarray, Pe: float, Ps: float, kappa: np.ndarray | float,
                  fluid: Fluid, friction: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) of the quasi-1D channel flow with a partial pressure recovery, for gaps h (m, n_rows, nx).

    Upstream of the narrowest station x_s, Bernoulli with a Poiseuille loss:
        p = Pe - rho q^2 / 2 (1/h^2 - 1/h_in^2) - 12 f mu q I(x),   I(x) = int_in^x h^-3;
    downstream, the fraction kappa of the dynamic pressure is recovered as the channel widens:
        p = p_s + kappa rho q^2 / 2 (1/h_s^2 - 1/h^2) - 12 f mu q (I(x) - I(x_s)),
    kappa = 0 being the free jet of the Bernoulli model and 1 full recovery; f (``friction``)
    scales the fully developed Poiseuille loss (1), which the developing boundary layers of a
    short constriction do not reach. q meets p_out = Ps."""
    rho = fluid.rho
    mu = fluid.mu * np.broadcast_to(np.asarray(friction, dtype=float), (h.shape[0],))[:, None]
    rows = np.arange(h.shape[0])
    i_s = np.argmin(h, axis=1)
    inv2 = 1.0 / h**2
    I = np.zeros_like(h)
    I[:, 1:] = np.cumsum(0.5 * (h[:, 1:] ** -3 + h[:, :-1] ** -3) * np.diff(x), axis=1)
    kappa = np.broadcast_to(np.asarray(kappa, dtype=float), (h.shape[0],))
    hs2 = inv2[rows, i_s]
    jet = 0.5 * rho * (hs2 - inv2[:, 0])  # the inertial loss without recovery
    # recovery never takes more than 95 % of the jet's loss: a drop always needs a flux
    a = np.maximum(jet - 0.5 * rho * kappa * (hs2 - inv2[:, -1]), 0.05 * np.abs(jet))
    b = 12.0 * mu[:, 0] * I[:, -1]
    dp = Pe - Ps
    denominator = b + np.sqrt(b * b + 4.0 * a * dp)
    q = np.divide(2.0 * dp, denominator, out=np.zeros_like(denominator), where=denominator > 0)
    q = q[:, None]
    upstream = Pe - 0.5 * rho * q**2 * (inv2 - inv2[:, :1]) - 12.0 * mu * q * I
    p_s = np.take_along_axis(upstream, i_s[:, None], axis=1)
    downstream = p_s + kappa[:, None] * 0.5 * rho * q**2 * (hs2[:, None] - inv2) \
        - 12.0 * mu * q * (I - np.take_along_axis(I, i_s[:, None], axis=1))
    after = np.arange(x.size)[None, :] > i_s[:, None]
    return np.where(after, downstream, upstream), q[:, 0]


def recovery_of(x: np.ndarray, h: np.ndarray, p: np.ndarray, q: np.ndarray, fluid: Fluid,
                friction: np.ndarray | float = 1.0) -> np.ndarray:
    """kappa of each slice (n_slices,) such that the recovery model (with the loss factor
    ``friction``) has the pressure rise of the given flow (p, q on gaps h) from the narrowest
    station to the outlet; clipped to [0, 1]."""
    rho = fluid.rho
    mu = fluid.mu * np.broadcast_to(np.asarray(friction, dtype=float), (h.shape[0],))
    rows = np.arange(h.shape[0])
    i_s = np.argmin(h, axis=1)
    I = np.zeros_like(h)
    I[:, 1:] = np.cumsum(0.5 * (h[:, 1:] ** -3 + h[:, :-1] ** -3) * np.diff(x), axis=1)
    dyn = 0.5 * rho * q**2 * (h[rows, i_s] ** -2 - h[:, -1] ** -2)
    rise = p[:, -1] - p[rows, i_s] + 12.0 * mu * np.abs(q) * (I[:, -1] - I[rows, i_s])
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(dyn > 0, rise / dyn, 0.0)
    return np.clip(np.nan_to_num(kappa), 0.0, 1.0)


def model_sensitivity(x: np.ndarray, h: np.ndarray, step: LoadStep, fluid: Fluid, kappa: float,
                      stations: np.ndarray, rel_step: float = 1e-6,
                      friction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(dp(x_i)/dh(x_j), dq/dh(x_j)) of the recovery model at the imposed drop, for one slice gap
    h (nx,) and the gap stations j in ``stations``: shapes (nx, len(stations)) in Pa/m and
    (len(stations),) in m/s. One-sided differences that narrow the gap, so that the narrowest
    station stays the narrowest."""
    dh = rel_step * h[stations]
    H = np.repeat(h[None, :], stations.size + 1, axis=0)
    H[1 + np.arange(stations.size), stations] -= dh
    p, q = recovery_flow(x, H, step.Pe, step.Ps, kappa, fluid, friction)
    return ((p[1:] - p[0]) / (-dh)[:, None]).T, (q[1:] - q[0]) / (-dh)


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
        # sensitivity is not that of RNSP's developing boundary layers, and on the soft replica
        # (E = 0.5 MPa) it put a spurious real eigenvalue -0.62 into the model's loop gain, where
        # the real one has a complex pair of modulus 0.67 that the inviscid model gets as 0.55
        # (the default scene: 0.41 against 0.41; docs/coupling.md).
        self.friction = friction
        # P_ext -> (M, rows); kept on the wall, which every problem built on it shares (the
        # methods of one `compare` run), since M depends on the wall and P_ext only
        if not hasattr(problem.wall, "_gap_compliance_cache"):
            problem.wall._gap_compliance_cache = {}
        self._M: dict[float, tuple[np.ndarray, np.ndarray]] = problem.wall._gap_compliance_cache
        self.shape = problem.wall.gap(problem.rest(0.0), check=False).shape
        self.columns = problem.wall.loaded_columns(self.shape)
        self._factor = None
        self.updates = 0
        self.kappa = np.zeros(self.shape[0])  # pressure recovery per slice (0: the free jet)
        self.max_gap_change = 0.3  # largest relative gap change of one model step
        self.trust_gap_change = 0.25  # largest relative gap change of a step's first residual
        self.rho_max = 0.8  # largest spectral radius of the model's loop gain M B
        self.gain_scale, self.loop_gain = 1.0, 0.0
        self.limited = 0  # steps that the limit shortened

    def _gap_compliance(self, P_ext: float):
        if P_ext not in self._M:
            self._M[P_ext] = gap_compliance(self.problem.wall, self.problem.rest(P_ext), self.columns, self.shape)
        return self._M[P_ext]

    def update(self, d: np.ndarray, step: LoadStep, flow=None) -> None:
        """Rebuild B at the state d of the load step and factorize I - M B; ``flow`` (the real
        flow at d, if known) calibrates the pressure recovery of the model."""
        M, rows = self._gap_compliance(step.P_ext)
        ns, nx = self.shape
        h = self.problem.admissible_gap(d)
        if flow is not None and np.any(flow.q):
            self.kappa = recovery_of(self.problem.x, h, flow.p, flow.q, self.fluid, self.friction)
        B = np.zeros((self.columns.size, rows.size))  # d p[columns] / d h[rows]
        Bq = np.zeros((ns, rows.size))  # d q_k / d h[rows]
        col_slice, col_x = np.divmod(self.columns, nx)
        row_slice, row_x = np.divmod(rows, nx)
        for k in range(ns):
            rk = np.nonzero(row_slice == k)[0]
            ck = np.nonzero(col_slice == k)[0]
            if rk.size and ck.size:
                Sk, gk = model_sensitivity(self.problem.x, h[k], step, self.fluid, self.kappa[k], row_x[rk],
                                           friction=self.friction)
                B[np.ix_(ck, rk)] = Sk[col_x[ck]]
                Bq[k, rk] = gk
        self._rows = rows
        loop = M @ B  # the loop gain: gap change per gap change through flow and wall
        rho = spectral_radius(loop)
        # The model overestimates the gain near the critical coupling (on a soft local-spring
        # window its rho is 1.28 where the real map's is 0.86): a model that believes the
        # coupling unstable turns the Newton step around. Its gain is capped at rho_max.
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
        no gap may change by more than ``trust_gap_change`` of itself. On the soft wall
        (E = 0.5 MPa) the first flowing step starts 0.98 mm from its solution over a 1.4 mm gap,
        and the chord model built there diverged (docs/coupling.md); on the default scene the
        steps start 0.1-0.2 mm away."""
        h = self.problem.wall.gap(d, check=False)
        dh = self.problem.wall.gap(d - R, check=False) - h
        return bool(np.max(np.abs(dh) / np.maximum(h, 1e-300)) <= self.trust_gap_change)

    def _solve(self, r: np.ndarray) -> np.ndarray:
        wall = self.problem.wall
        scale = max(float(np.max(np.abs(r))), 1e-300)
        t = 1e-7 / scale  # P r by a difference over a 1e-7 m displacement (the gap is nearly linear)
        Pr = (wall.gap(self._d + t * r, check=False) - self._h).ravel() / t
        y = self._B @ la.lu_solve(self._factor, Pr[self._rows])
        p = np.zeros(self.shape[0] * self.shape[1])
        p[self.columns] = y
        return r + wall.response(p.reshape(self.shape))

    def model_flux(self, d: np.ndarray, step: LoadStep) -> np.ndarray:
        """The slice fluxes of the Bernoulli-Poiseuille model on the gap of d (m^2/s)."""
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
    (Newton's method with the model's Jacobian). Measured on the default scene: 314 marches for
    iqnils either way; on a near-critical spring window the per-evaluation model made the
    secant methods stall at 1e-5 m where the chord converged (docs/coupling.md)."""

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
