"""Wall dynamics: modal reduction of the latex window, IDA time integration, linear stability.

The paper's model is quasi-static (DESIGN.md 4); this module adds the inertia of the wall and
of the water, damping, and integrates the coupled system in time under an inlet pressure Pe(t),
with the flow kept quasi-steady. docs/dynamics.md has the model, its assumptions and numbers.

Model (SI units)
----------------
* Structure: u = u_rest(P_ext) + Phi q, with u_rest the static response to the water pressure
  and Phi the first ``modes`` eigenvectors of K phi = omega^2 M phi on the free DOFs (clamped
  window). Modal equations, one per mode (Phi is M-orthogonal):
      m_i q_i'' + c_i q_i' + k_i q_i = phi_i . F_air(q, q', t),   k_i = omega_i^2 m_i.
  Each mode is scaled so that max |phi| over the outer (wet) surface is 1: q_i is a length (m).
* Mass: M = rho_wall (u, v) over the latex (scikit-fem, consistent mass), plus the added mass
  of the water inside the tube, m_a (u.n)(v.n) on the inner surface (m_a in kg/m^2):
  ``added_mass = 'panel'``: m_a = rho_water / k_1, the added mass of a panel mode of wavenumber
  k_1 = pi sqrt(1/(2a)^2 + 1/(2b)^2) (the first half-wave over the window 2a x 2b) on a deep
  layer of incompressible, inviscid water (potential flow, phi ~ exp(-k r); the tube radius
  24.5 mm >> 1/k_1 = 4.6 mm); 'value': m_a given; 'none'. ``added_mass_factor`` scales it.
* K: the wall's stiffness; for the mixed q2q1 element the pressure is condensed implicitly
  (each K^-1 product is one saddle solve with a zero pressure load, WallModel._solve_free),
  so the modal problem is the one of the displacement-only condensed stiffness.
* Damping: modal, c_i = 2 zeta omega_i m_i, or Rayleigh C = alpha M + beta K
  (zeta_i = alpha / (2 omega_i) + beta omega_i / 2).
* Air: quasi-steady flow (RNSP or Bernoulli) on the instantaneous gap, plus the flux that the
  moving wall displaces, by a quasi-1D inviscid correction (``flux_correction``):
  upstream of the separation point x_s (the minimum gap) the flux is q(x) = q_s' + W(x),
  W(x) = int_x^{x_s} dh/dt dx'; q_s' makes Bernoulli between the inlet (p = Pe) and x_s hold
  with the steady pressure drop; the pressure is p_model + dp with
  dp(x) = -rho/2 (q(x)^2 - q_s^2)/h(x)^2 + rho/2 (q_in^2 - q_s^2)/h_in^2, dp = 0 in the jet.
  The unsteady inertia of the air (rho d/dt int u dx) is neglected (quasi-steady, Strouhal
  O(1e-3) in the paper).
* Time integration: IDA (SUNDIALS, scikit-sundae) on the first-order residual
  [q' - v, M v' + C v + K q - f(q, v, t)] with a Jacobian from finite differences of f, frozen
  between refreshes (modified Newton).
* Stability: at the equilibria q* of K q = f(q, 0) along the Pe ramp, the eigenvalues of
  [[0, I], [-M^-1 (K - df/dq), -M^-1 (C - df/dq')]], by directional derivatives of the flow
  force along each mode (central differences). The first Pe where max Re(lambda) > 0 is the
  predicted onset: flutter (complex pair) or divergence (a real eigenvalue).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import InputError, SolverError
from .scene import Dynamics, check_dynamics


# ----------------------------------------------------------------------------------------------
# Scene section
# ----------------------------------------------------------------------------------------------
def dynamics_of(scene) -> Dynamics:
    """The scene's [dynamics] section."""
    return scene.dynamics


def inlet_pressure(dyn: Dynamics, Pe_max: float) -> Callable[[float], float]:
    """Pe(t) of the scene (Pa)."""
    if dyn.inlet == "ramp":
        P0, T = dyn.Pe_start, dyn.t_ramp
        return lambda t: P0 + (Pe_max - P0) * min(max(t / T, 0.0), 1.0)
    if dyn.inlet == "step":
        return lambda t: Pe_max
    ts, ps = np.asarray(dyn.table_t, float), np.asarray(dyn.table_Pe, float)
    return lambda t: float(np.interp(t, ts, ps))


# ----------------------------------------------------------------------------------------------
# Mass, added mass, modes
# ----------------------------------------------------------------------------------------------
def mass_matrix(basis, rho: float) -> sp.csr_matrix:
    """Consistent mass rho (u, v) of a vector scikit-fem basis (kg)."""
    from skfem import BilinearForm, asm
    from skfem.helpers import dot

    @BilinearForm
    def form(u, v, w):
        return rho * dot(u, v)

    return asm(form, basis).tocsr()


def added_mass_matrix(mesh, elem, facets, m_a: float, intorder: int = 6) -> sp.csr_matrix:
    """m_a (u.n)(v.n) over the facets (the wet inner surface), m_a in kg/m^2."""
    from skfem import BilinearForm, FacetBasis, asm
    from skfem.helpers import dot

    fb = FacetBasis(mesh, elem, facets=facets, intorder=intorder)

    @BilinearForm
    def form(u, v, w):
        return m_a * dot(u, w.n) * dot(v, w.n)

    return asm(form, fb).tocsr()


def panel_added_mass(rho_water: float, a: float, b: float) -> float:
    """rho / k of the first half-wave over a 2a x 2b window (kg/m^2)."""
    k = math.pi * math.sqrt(1.0 / (2 * a) ** 2 + 1.0 / (2 * b) ** 2)
    return rho_water / k


def added_mass_per_area(dyn: Dynamics, window_a: float, window_b: float) -> float:
    if dyn.added_mass == "none":
        return 0.0
    base = dyn.added_mass_value if dyn.added_mass == "value" else panel_added_mass(dyn.rho_water, window_a, window_b)
    return base * dyn.added_mass_factor


@dataclass
class ModalBasis:
    """The reduced wall: modes on every DOF (N x m), modal masses and stiffnesses."""

    phi: np.ndarray  # (N, m), zero on the fixed DOFs, max |phi| on the outer surface = 1
    omega: np.ndarray  # (m,) rad/s
    mass: np.ndarray  # (m,) modal masses phi^T M phi, kg
    timings: dict = field(default_factory=dict)

    @property
    def frequencies(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def stiffness(self) -> np.ndarray:
        return self.omega ** 2 * self.mass

    def damping(self, dyn: Dynamics) -> np.ndarray:
        """Modal damping coefficients c_i (kg/s)."""
        if dyn.damping == "modal":
            zeta = np.full_like(self.omega, dyn.zeta)
        else:
            zeta = dyn.rayleigh_alpha / (2 * self.omega) + dyn.rayleigh_beta * self.omega / 2
        return 2 * zeta * self.omega * self.mass


def compute_modes(model, M: sp.spmatrix, n_modes: int, scale_dofs: np.ndarray | None = None,
                  static_loads: np.ndarray | None = None, drop_tol: float = 1e-6) -> ModalBasis:
    """First ``n_modes`` modes of K phi = omega^2 M phi on the free DOFs of a WallModel, optionally
    augmented with the static responses K^-1 F of the loads ``static_loads`` (N x r): a
    load-dependent Ritz basis (Wilson), re-diagonalized, so that the static response to those
    loads is exact in the reduced model.

    Shift-invert Lanczos (scipy eigsh, sigma = 0) with the wall's stored factor as the inverse
    operator: for q2q1 it applies the condensed displacement compliance (saddle solve with zero
    pressure load), so no condensed matrix is formed; K X is never needed beyond K phi = w M phi
    and K K^-1 F = F.
    """
    import scipy.linalg as sla

    t0 = time.perf_counter()
    free = model.free
    n = free.size
    if not 1 <= n_modes < n - 1:
        raise InputError(f"dynamics.modes = {n_modes}: must be in [1, {n - 2}] for this mesh")
    Mff = sp.csr_matrix(M)[free][:, free].tocsr()
    opinv = spla.LinearOperator((n, n), matvec=lambda v: model._solve_free(np.asarray(v).ravel()), dtype=float)

    def _no_matvec(v):  # not used by ARPACK in shift-invert mode
        raise RuntimeError("eigsh: A @ v is not needed in shift-invert mode")

    A = spla.LinearOperator((n, n), matvec=_no_matvec, dtype=float)
    try:
        w, V = spla.eigsh(A, k=n_modes, M=Mff, sigma=0.0, OPinv=opinv, which="LM", tol=1e-10)
    except (spla.ArpackNoConvergence, RuntimeError) as exc:
        raise SolverError(f"modal analysis: eigsh did not converge ({exc})", reason="eigsh") from exc
    order = np.argsort(w)
    w, V = w[order], V[:, order]
    if np.any(w <= 0):
        raise SolverError(f"modal analysis: non-positive eigenvalue {w.min():.3e}; is the wall clamped?",
                          reason="eigsh")
    V = V / np.sqrt(np.einsum("ni,ni->i", V, Mff @ V))  # M-orthonormal
    n_static = 0
    if static_loads is not None and np.size(static_loads):
        F = np.asarray(static_loads, float).reshape(model.basis.N, -1)[free]
        S = model._solve_free(F)
        S = S.reshape(n, -1)
        MV = Mff @ V
        Cc = MV.T @ S
        S1 = S - V @ Cc  # M-orthogonal to the modes
        KS1 = F - (MV * w) @ Cc
        G = S1.T @ (Mff @ S1)
        g, U = np.linalg.eigh(0.5 * (G + G.T))
        keep = g > drop_tol * g.max() if g.size and g.max() > 0 else np.zeros(0, bool)
        T = U[:, keep] / np.sqrt(g[keep])
        X2, KX2 = S1 @ T, KS1 @ T
        n_static = X2.shape[1]
        if n_static:
            X = np.hstack([V, X2])
            Kr = np.zeros((X.shape[1],) * 2)
            Kr[:n_modes, :n_modes] = np.diag(w)
            Kr[:n_modes, n_modes:] = V.T @ KX2
            Kr[n_modes:, :n_modes] = Kr[:n_modes, n_modes:].T
            Kr[n_modes:, n_modes:] = X2.T @ KX2
            Kr = 0.5 * (Kr + Kr.T)
            Mr = X.T @ (Mff @ X)
            w, Y = sla.eigh(Kr, 0.5 * (Mr + Mr.T))
            V = X @ Y
    m = V.shape[1]
    phi = np.zeros((model.basis.N, m))
    phi[free] = V
    sel = np.arange(model.basis.N) if scale_dofs is None else np.asarray(scale_dofs)
    for i in range(m):
        j = int(np.argmax(np.abs(phi[sel, i])))
        phi[:, i] /= phi[sel[j], i]  # largest component +1
    mass = np.einsum("ni,ni->i", phi, M @ phi)
    return ModalBasis(phi=phi, omega=np.sqrt(w), mass=mass,
                      timings={"eigsh": time.perf_counter() - t0, "n_eigenmodes": n_modes, "n_static": n_static})


# ----------------------------------------------------------------------------------------------
# IDA wrapper: M q'' + C q' + K q = f(t, q, q')
# ----------------------------------------------------------------------------------------------
@dataclass
class IntegrationResult:
    t: np.ndarray  # (n,) internal step times (the first is t0)
    q: np.ndarray  # (n, m)
    v: np.ndarray  # (n, m)
    stats: dict


def integrate_second_order(mass, damping, stiffness, force: Callable, t_span: tuple[float, float], q0, v0, *,
                           force_jacobian: Callable | None = None, rtol: float = 1e-6, atol=1e-9,
                           max_step: float = 0.0, max_steps: int = 200000, tstops=(),
                           stop_check: Callable | None = None,
                           progress: Callable[[str], None] = lambda m: None) -> IntegrationResult:
    """Integrate M q'' + C q' + K q = force(t, q, v) with IDA (SUNDIALS BDF, variable order/step).

    ``mass``, ``damping``, ``stiffness``: (m, m) arrays or (m,) diagonals. ``force_jacobian(t, q, v)``
    returns (df/dq, df/dv) (may be approximate: IDA's modified Newton only needs it to converge);
    None: zero (a linear oscillator with a time-dependent load). ``atol`` scalar or (2 m,).
    Every internal step is recorded; ``stats`` has IDA's steps, residual and Jacobian evaluations
    and the wall time. ``tstops``: times the integrator must not step over (kinks of Pe(t)).
    """
    from sksundae.ida import IDA

    def as_mat(a, m):
        a = np.asarray(a, float)
        return np.diag(a) if a.ndim == 1 else a.reshape(m, m)

    q0 = np.atleast_1d(np.asarray(q0, float))
    m = q0.size
    v0 = np.zeros(m) if v0 is None else np.atleast_1d(np.asarray(v0, float))
    Mm, Cm, Km = as_mat(mass, m), as_mat(damping, m), as_mat(stiffness, m)
    n_force = [0]

    def resfn(t, y, yp, res):
        q, v = y[:m], y[m:]
        n_force[0] += 1
        res[:m] = yp[:m] - v
        res[m:] = Mm @ yp[m:] + Cm @ v + Km @ q - force(t, q, v)

    def jacfn(t, y, yp, res, cj, JJ):
        q, v = y[:m], y[m:]
        if force_jacobian is None:
            Fq = Fv = 0.0
        else:
            Fq, Fv = force_jacobian(t, np.array(q), np.array(v))
        JJ[:m, :m] = cj * np.eye(m)
        JJ[:m, m:] = -np.eye(m)
        JJ[m:, :m] = Km - Fq
        JJ[m:, m:] = Cm - Fv + cj * Mm

    t0, t1 = float(t_span[0]), float(t_span[1])
    acc0 = np.linalg.solve(Mm, force(t0, q0, v0) - Cm @ v0 - Km @ q0)
    n_force[0] += 1
    opts = dict(rtol=rtol, atol=atol, jacfn=jacfn, max_num_steps=max_steps)
    if max_step > 0:
        opts["max_step"] = max_step
    solver = IDA(resfn, **opts)
    wall0 = time.perf_counter()
    solver.init_step(t0, np.concatenate([q0, v0]), np.concatenate([v0, acc0]))
    ts, ys = [t0], [np.concatenate([q0, v0])]
    stops = sorted(s for s in tstops if t0 < s < t1) + [t1]
    steps, njev, t, last_report = 0, 0, t0, wall0
    stopped = ""
    for stop in stops:
        if stopped:
            break
        while t < stop * (1 - 1e-14) - 1e-300:
            r = solver.step(stop, method="onestep", tstop=stop)
            if not r.success:
                raise SolverError(f"IDA failed at t = {t:.6g} s: {r.message}", reason=f"IDA status {r.status}",
                                  partial=IntegrationResult(np.array(ts), np.array(ys)[:, :m],
                                                            np.array(ys)[:, m:], {"steps": steps}))
            t = float(np.atleast_1d(r.t)[-1])
            ts.append(t)
            ys.append(np.array(np.atleast_2d(r.y)[-1]))
            steps += 1
            njev = int(r.njev)
            if stop_check is not None:
                stopped = stop_check(t, ys[-1][:m], ys[-1][m:]) or ""
                if stopped:
                    progress(f"IDA stopped at t = {t:.5g} s: {stopped}")
                    break
            if steps >= max_steps:
                raise SolverError(f"IDA: {max_steps} steps reached at t = {t:.6g} s (dynamics.max_steps)",
                                  reason="max steps")
            now = time.perf_counter()
            if now - last_report > 10:
                progress(f"IDA: t = {t:.4f} s, {steps} steps, {n_force[0]} force evaluations")
                last_report = now
        if stop != t1 and not stopped:  # a kink of the load: restart the BDF history there
            y_now = ys[-1]
            acc = np.linalg.solve(Mm, force(t, y_now[:m], y_now[m:]) - Cm @ y_now[m:] - Km @ y_now[:m])
            n_force[0] += 1
            solver.init_step(t, y_now, np.concatenate([y_now[m:], acc]))
    Y = np.array(ys)
    tt = np.array(ts)
    h = np.diff(tt)
    stats = {"steps": steps, "residual_evaluations": n_force[0], "jacobian_evaluations": njev,
             "restarts": len(stops) - 1, "stopped": stopped, "t_end": float(tt[-1]), "min_step": float(h.min()) if h.size else 0.0,
             "max_step": float(h.max()) if h.size else 0.0, "wall_time_s": time.perf_counter() - wall0,
             "rtol": rtol, "atol": np.asarray(atol).tolist()}
    return IntegrationResult(tt, Y[:, :m], Y[:, m:], stats)


def resample(res: IntegrationResult, t_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q, v at the times t_out by cubic Hermite interpolation between internal steps."""
    t, q, v = res.t, res.q, res.v
    i = np.clip(np.searchsorted(t, t_out, side="right") - 1, 0, t.size - 2)
    h = t[i + 1] - t[i]
    s = ((t_out - t[i]) / h)[:, None]
    h = h[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    qo = h00 * q[i] + h10 * h * v[i] + h01 * q[i + 1] + h11 * h * v[i + 1]
    vo = (1 - s) * v[i] + s * v[i + 1]
    return qo, vo


# ----------------------------------------------------------------------------------------------
# The reduced coupled model
# ----------------------------------------------------------------------------------------------
def flux_corrected_pressure(x, h, hdot, p, q_s, rho: float) -> np.ndarray:
    """p + dp: the pressure with the flux displaced by the moving wall (module docstring).

    x (nx,), h, hdot, p (ns, nx), q_s (ns,) the steady fluxes. Separation at the minimum gap.
    """
    out = np.array(p, dtype=float, copy=True)
    for k in range(h.shape[0]):
        hk, hd = h[k], hdot[k]
        i_s = int(np.argmin(hk))
        if i_s == 0:
            continue
        xs, hs, hds = x[:i_s + 1], hk[:i_s + 1], hd[:i_s + 1]
        seg = 0.5 * (hds[1:] + hds[:-1]) * np.diff(xs)
        W = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])  # int_x^{x_s} hdot dx'
        Q = W[0]
        h_in, h_s = hs[0], hs[-1]
        A = 1 / h_s**2 - 1 / h_in**2
        if A <= 0:
            continue
        qs = float(q_s[k])
        b = Q / h_in**2
        disc = b * b + A * (Q * Q / h_in**2 + qs * qs * A)
        qs_new = (b + math.copysign(math.sqrt(max(disc, 0.0)), qs if qs != 0 else 1.0)) / A
        qx = qs_new + W
        q_in = qs_new + Q
        out[k, :i_s + 1] += -0.5 * rho * (qx**2 - qs**2) / hs**2 + 0.5 * rho * (q_in**2 - qs**2) / h_in**2
    return out


class ReducedFSI:
    """The coupled wall-flow system in modal coordinates q (m) for one scene.

    ``force(q, v, Pe, Ps)`` is the generalized air force (N) on the modes; ``problem`` is the
    coupling's CoupledProblem (flow, FE wall, stations) and ``basis`` the ModalBasis.
    """

    def __init__(self, problem, slices, basis: ModalBasis, dyn: Dynamics, P_ext: float, rho_air: float,
                 outlet: Callable[[float], float]):
        self.problem, self.slices, self.basis, self.dyn = problem, slices, basis, dyn
        self.P_ext, self.rho_air, self.outlet = P_ext, rho_air, outlet
        wall = problem.wall
        self.d_rest = wall.rest(P_ext)
        self.phi_out = basis.phi[wall.outer]  # (n_outer, m)
        self.load_T = np.asarray((sp.csc_matrix(wall._load).T @ basis.phi))  # (ns*nx, m)
        self.m = basis.omega.size
        self.Mq, self.Kq, self.Cq = basis.mass, basis.stiffness, basis.damping(dyn)
        self.flow_solves = 0
        self.last_flow = None

    # -- geometry and force ------------------------------------------------------------------------
    def d(self, q: np.ndarray) -> np.ndarray:
        return self.d_rest + self.phi_out @ q

    def gap(self, q: np.ndarray) -> np.ndarray:
        return self.problem.admissible_gap(self.d(q))

    def gap_rate(self, q: np.ndarray, v: np.ndarray, h: np.ndarray) -> np.ndarray:
        vmax = float(np.max(np.abs(self.phi_out @ v))) if np.any(v) else 0.0
        if vmax == 0.0:
            return np.zeros_like(h)
        s = 1e-8 / vmax  # a 10 nm displacement along the velocity
        return (self.problem.wall.gap(self.d(q + s * v), check=False) - self.problem.wall.gap(self.d(q), check=False)) / s

    def pressure(self, q, v, Pe: float, Ps: float):
        """(p (ns, nx), flow solution) at the state (q, v)."""
        h = self.gap(q)
        sol = self.problem.flow.solve_pressure_drop(self.problem.x, h, Pe, Ps, q_guess=self.problem.q_guess)
        if np.all(np.isfinite(sol.q)):
            self.problem.q_guess = sol.q.copy()
        self.flow_solves += 1
        self.last_flow = sol
        p = sol.p
        if self.dyn.flux_correction and np.any(v):
            p = flux_corrected_pressure(self.problem.x, h, self.gap_rate(q, v, h), p, sol.q, self.rho_air)
        return p, sol

    def force(self, q, v, Pe: float, Ps: float | None = None) -> np.ndarray:
        Ps = self.outlet(Pe) if Ps is None else Ps
        p, _ = self.pressure(q, v, Pe, Ps)
        return self.load_T.T @ p.ravel()

    def jacobian(self, q, v, Pe: float, Ps: float | None = None, central: bool = False, velocity: bool = True):
        """(df/dq, df/dv) by directional derivatives along each mode (finite differences)."""
        Ps = self.outlet(Pe) if Ps is None else Ps
        eps = self.dyn.fd_step
        m = self.m
        f0 = self.force(q, v, Pe, Ps)
        base = self.last_flow
        Fq = np.zeros((m, m))
        Fv = np.zeros((m, m))
        for j in range(m):
            e = np.zeros(m)
            e[j] = eps
            if central:
                Fq[:, j] = (self.force(q + e, v, Pe, Ps) - self.force(q - e, v, Pe, Ps)) / (2 * eps)
            else:
                Fq[:, j] = (self.force(q + e, v, Pe, Ps) - f0) / eps
            if velocity and self.dyn.flux_correction:
                ev = e * self.basis.omega[j]  # a velocity of the size of the step times omega
                # the flux correction is evaluated on the same (frozen) flow: derivative of dp only
                Fv[:, j] = self._velocity_derivative(q, v, ev, base)
        return Fq, Fv

    def _velocity_derivative(self, q, v, dv, sol) -> np.ndarray:
        """d f / d v along dv (the flow depends on v only through the flux correction); ``sol`` is
        the steady flow at q."""
        h = self.gap(q)
        hd0 = self.gap_rate(q, v, h)
        n = np.linalg.norm(dv)
        p1 = flux_corrected_pressure(self.problem.x, h, hd0 + self.gap_rate(q, dv, h), sol.p, sol.q, self.rho_air)
        p2 = flux_corrected_pressure(self.problem.x, h, hd0 - self.gap_rate(q, dv, h), sol.p, sol.q, self.rho_air)
        return self.load_T.T @ (p1 - p2).ravel() / (2 * n)

    # -- equilibria and stability -----------------------------------------------------------------
    def equilibrium(self, Pe: float, q0: np.ndarray | None = None, tol: float = 1e-9, max_iter: int = 30):
        """q* with K q* = f(q*, 0) (Newton with a finite-difference Jacobian); tol in m."""
        Ps = self.outlet(Pe)
        q = np.zeros(self.m) if q0 is None else np.array(q0, float)
        z = np.zeros(self.m)
        J = None
        for it in range(max_iter):
            r = self.Kq * q - self.force(q, z, Pe, Ps)
            if J is None or it % 3 == 0:
                Fq, _ = self.jacobian(q, z, Pe, Ps, velocity=False)
                J = np.diag(self.Kq) - Fq
            dq = np.linalg.solve(J, -r)
            q = q + dq
            if np.max(np.abs(dq)) < tol:
                return q, it + 1
        raise SolverError(f"modal equilibrium at Pe = {Pe:g} Pa: Newton did not converge "
                          f"(last |dq| = {np.max(np.abs(dq)):.3e} m)", reason="equilibrium")

    def eigenvalues(self, q: np.ndarray, Pe: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eigenvalues (1/s) of the linearized system at the equilibrium q, and (Fq, Fv)."""
        Fq, Fv = self.jacobian(q, np.zeros(self.m), Pe, central=True)
        m = self.m
        Minv = 1.0 / self.Mq
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:, :m] = -Minv[:, None] * (np.diag(self.Kq) - Fq)
        A[m:, m:] = -Minv[:, None] * (np.diag(self.Cq) - Fv)
        lam = np.linalg.eigvals(A)
        return lam[np.argsort(-lam.real)], Fq, Fv

    # -- outputs ----------------------------------------------------------------------------------
    def area(self, q) -> float:
        return self.problem.wall.area(self.d(q))


# ----------------------------------------------------------------------------------------------
# Scene level
# ----------------------------------------------------------------------------------------------
def build_reduced(scene, dyn: Dynamics | None = None, progress=lambda m: None):
    """(ReducedFSI, info dict) of a scene: coupled problem, masses, modes."""
    from .coupling.driver import build_coupled

    dyn = dynamics_of(scene) if dyn is None else dyn
    check_dynamics(dyn)
    if scene.wall.model != "elastic":
        raise InputError("dynamics needs wall.model = 'elastic' (a rigid wall has no dynamics)")
    t0 = time.perf_counter()
    problem, slices = build_coupled(scene)
    model = problem.wall.model
    g = scene.geometry
    t1 = time.perf_counter()
    M = mass_matrix(model.basis, dyn.rho_wall)
    m_a = added_mass_per_area(dyn, g.window_a, g.window_b)
    if m_a > 0:
        M = (M + added_mass_matrix(model.mesh, model.basis.elem, model.mesh.boundaries["inner"], m_a)).tocsr()
    t2 = time.perf_counter()
    loads = None
    if dyn.ritz_loads:
        from .coupling.problem import LoadStep

        cols = []
        for k in range(1, dyn.ritz_loads + 1):
            Pe = scene.loading.Pe_max * k / dyn.ritz_loads
            sol = problem.solve_flow(problem.rest(scene.loading.P_ext),
                                     LoadStep(Pe, scene.outlet_pressure(Pe), scene.loading.P_ext))
            cols.append(problem.wall._load @ sol.p.ravel())
        loads = np.column_stack(cols)
    basis = compute_modes(model, M, dyn.modes, scale_dofs=problem.wall.outer, static_loads=loads)
    t3 = time.perf_counter()
    red = ReducedFSI(problem, slices, basis, dyn, scene.loading.P_ext, scene.flow.rho, scene.outlet_pressure)
    info = {"added_mass_per_area": m_a, "wall_mass_per_area": dyn.rho_wall * scene.wall.thickness,
            "frequencies_Hz": basis.frequencies.tolist(), "modal_mass": basis.mass.tolist(),
            "damping_ratio": (basis.damping(dyn) / (2 * basis.omega * basis.mass)).tolist(),
            "timings": {"build_coupled": t1 - t0, "mass": t2 - t1, "modes": t3 - t2}}
    progress(f"reduced model: {dyn.modes} modes + {basis.timings['n_static']} static vectors, f = " + ", ".join(f"{f:.1f}" for f in basis.frequencies[:6])
             + f" Hz ..., added mass {m_a:.3f} kg/m^2 vs latex {info['wall_mass_per_area']:.3f} kg/m^2 "
             f"({t3 - t0:.1f} s)")
    return red, info


def stability_curve(red: ReducedFSI, Pe_values, progress=lambda m: None) -> dict:
    """Equilibria and eigenvalues along the Pe values; the onset (first crossing) if any."""
    rows = []
    q = np.zeros(red.m)
    for Pe in Pe_values:
        q, its = red.equilibrium(float(Pe), q)
        lam, Fq, Fv = red.eigenvalues(q, float(Pe))
        lead = lam[0]
        sol = red.last_flow
        rows.append({"Pe": float(Pe), "Ps": red.outlet(float(Pe)), "A_c": red.area(q), "q": q.tolist(),
                     "newton_iterations": its, "max_real": float(lead.real), "freq_Hz": abs(lead.imag) / (2 * np.pi),
                     "eigenvalues_real": lam.real.tolist(), "eigenvalues_imag": lam.imag.tolist(),
                     "Q": float(np.sum(sol.q * red.slices.width)) if sol is not None else float("nan")})
        progress(f"Pe = {Pe:7.1f} Pa: A_c = {rows[-1]['A_c'] * 1e6:.3f} mm^2, max Re(lambda) = {lead.real:+.4g} 1/s "
                 f"at {rows[-1]['freq_Hz']:.1f} Hz")
    return {"curve": rows, "onset": find_onset(rows)}


def find_onset(rows: list[dict]) -> dict | None:
    """The first Pe where max Re(lambda) crosses zero (linear interpolation between points)."""
    for a, b in zip(rows, rows[1:]):
        if a["max_real"] <= 0 < b["max_real"]:
            s = -a["max_real"] / (b["max_real"] - a["max_real"])
            kind = "flutter" if b["freq_Hz"] > 0 else "divergence"
            return {"Pe": a["Pe"] + s * (b["Pe"] - a["Pe"]), "kind": kind, "freq_Hz": b["freq_Hz"],
                    "bracket": [a["Pe"], b["Pe"]]}
    if rows and rows[0]["max_real"] > 0:
        return {"Pe": rows[0]["Pe"], "kind": "unstable at the first point", "freq_Hz": rows[0]["freq_Hz"],
                "bracket": [rows[0]["Pe"], rows[0]["Pe"]]}
    return None


def run_stability(scene, progress=lambda m: None, dyn: Dynamics | None = None) -> dict:
    t0 = time.perf_counter()
    dyn = dynamics_of(scene) if dyn is None else dyn
    red, info = build_reduced(scene, dyn, progress)
    Pe_values = np.linspace(0.0, scene.loading.Pe_max, dyn.stability_points)
    res = stability_curve(red, Pe_values, progress)
    res.update(scene=scene.name, flow_model=red.problem.flow.name, dynamics=asdict(dyn), model=info,
               flow_solves=red.flow_solves, wall_time_s=time.perf_counter() - t0)
    return res


def run_dynamic(scene, progress=lambda m: None, dyn: Dynamics | None = None, red=None, info=None) -> dict:
    """Integrate the scene's Pe(t) from the equilibrium at Pe(0); results at every sample_dt."""
    t0 = time.perf_counter()
    dyn = dynamics_of(scene) if dyn is None else dyn
    if red is None:
        red, info = build_reduced(scene, dyn, progress)
    Pe_of = inlet_pressure(dyn, scene.loading.Pe_max)
    Pe0 = dyn.Pe_start
    q0, _ = red.equilibrium(Pe0)
    m = red.m
    cache = {"t": -np.inf, "Pe": None, "J": None, "calls_at_t": 0}

    def force(t, q, v):
        return red.force(np.asarray(q), np.asarray(v), Pe_of(t))

    def force_jacobian(t, q, v):
        Pe = Pe_of(t)
        stale = (cache["J"] is None or abs(t - cache["t"]) > dyn.jacobian_refresh
                 or abs(Pe - cache["Pe"]) > 0.05 * max(abs(scene.loading.Pe_max), 1.0))
        if cache["J"] is not None and t == cache["t"]:
            cache["calls_at_t"] += 1
            stale = stale or cache["calls_at_t"] > 1  # repeated failures at one time: refresh
        if stale:
            cache.update(t=t, Pe=Pe, J=red.jacobian(q, v, Pe), calls_at_t=0)
        return cache["J"]

    floor = red.problem.h_floor or 0.0

    def closed(t, q, v):
        h = red.problem.wall.gap(red.d(q), check=False)
        return f"the gap closes (min h = {h.min():.3e} m <= {floor:.3e} m)" if not np.all(h > floor) else ""

    w1 = float(red.basis.omega[0])
    atol = np.concatenate([np.full(m, dyn.atol), np.full(m, dyn.atol * w1)])
    kinks = [dyn.t_ramp] if dyn.inlet == "ramp" else (list(dyn.table_t) if dyn.inlet == "table" else [])
    n0 = red.flow_solves
    res = integrate_second_order(red.Mq, red.Cq, red.Kq, force, (0.0, dyn.t_end), q0, np.zeros(m),
                                 force_jacobian=force_jacobian, rtol=dyn.rtol, atol=atol, max_step=dyn.max_step,
                                 max_steps=dyn.max_steps, tstops=kinks, progress=progress, stop_check=closed)
    res.stats["flow_solves"] = red.flow_solves - n0
    t_last = float(res.t[-1])
    n_out = int(math.floor(t_last / dyn.sample_dt + 1e-9)) + 1
    t_out = np.minimum(np.arange(n_out) * dyn.sample_dt, t_last)
    qs, vs = resample(res, t_out)
    samples = []
    for t, q, v in zip(t_out, qs, vs):
        Pe = Pe_of(float(t))
        samples.append(sample_record(red, float(t), q, v, Pe, scene.geometry.x_c16))
    # the area along every internal step (cheap: no flow solve)
    A_steps = [red.area(q) for q in res.q]
    out = {"scene": scene.name, "flow_model": red.problem.flow.name, "dynamics": asdict(dyn), "model": info,
           "samples": samples, "ida": res.stats,
           "steps": {"t": res.t.tolist(), "A_c": A_steps, "Pe": [Pe_of(float(t)) for t in res.t],
                     "q": res.q.tolist()},
           "wall_time_s": time.perf_counter() - t0}
    out["_reduced"] = red
    return out


def sample_record(red: ReducedFSI, t: float, q, v, Pe: float, x_c16: float) -> dict:
    from .quantities import sensor_pressure, total_flux

    Ps = red.outlet(Pe)
    p, sol = red.pressure(q, v, Pe, Ps)
    sol.p = p
    return {"t": t, "Pe": Pe, "Ps": Ps, "A_c": red.area(q), "Q": total_flux(sol, red.slices),
            "P_c0": sensor_pressure(sol, red.slices, 0.0), "P_c16": sensor_pressure(sol, red.slices, x_c16),
            "q": np.asarray(q).tolist(), "v": np.asarray(v).tolist()}


# ----------------------------------------------------------------------------------------------
# Output files
# ----------------------------------------------------------------------------------------------
DYNAMIC_COLUMNS = ["t", "Pe", "Ps", "Q", "P_c0", "P_c16", "A_c"]


def write_dynamic(results: dict, scene, out_dir: Path, quasi_static: dict | None = None) -> list[Path]:
    from .io import atomic_savefig, atomic_write_csv, atomic_write_json, atomic_write_text

    out_dir = Path(out_dir)
    red = results.pop("_reduced", None)
    name = f"{scene.name}_dynamic"
    written = []
    o = scene.output
    if o.json:
        written.append(atomic_write_json(out_dir / f"{name}.json", results))
    if o.csv:
        rows = [[s[c] for c in DYNAMIC_COLUMNS] for s in results["samples"]]
        written.append(atomic_write_csv(out_dir / f"{name}.csv", DYNAMIC_COLUMNS, rows))
    if o.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        st = results["steps"]
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        a1.plot(st["t"], np.array(st["A_c"]) * 1e6, "-", color="0.6", lw=0.7, label="IDA steps")
        a1.plot([s["t"] for s in results["samples"]], [s["A_c"] * 1e6 for s in results["samples"]], "ok", ms=3,
                label=f"samples ({results['dynamics']['sample_dt']:g} s)")
        a1.set_xlabel("t (s)")
        a1.set_ylabel("A_c (mm$^2$)")
        a1.legend()
        a2.plot(st["Pe"], np.array(st["A_c"]) * 1e6, "-", color="0.6", lw=0.7, label="dynamic")
        if quasi_static:
            c = quasi_static["curve"]
            a2.plot([r["Pe"] for r in c], [r["A_c"] * 1e6 for r in c], "s--k", ms=3, label="quasi-static (modal)")
        a2.set_xlabel("Pe (Pa)")
        a2.set_ylabel("A_c (mm$^2$)")
        a2.legend()
        for a in (a1, a2):
            a.grid(alpha=0.3)
        fig.suptitle(f"{scene.name}: dynamic run, {results['flow_model']}")
        fig.tight_layout()
        written.append(atomic_savefig(fig, out_dir / f"{name}.png", dpi=120))
        plt.close(fig)
    every = results["dynamics"].get("vtu_every", 0)
    if o.vtu and every and red is not None:
        from .io import atomic_write_files

        wall = red.problem.wall
        model = wall.model
        u_rest = model.solve(model.water_load(red.P_ext))
        entries = []
        for i, s in enumerate(results["samples"][::every]):
            u = u_rest + red.basis.phi @ np.asarray(s["q"])
            f = out_dir / f"{name}_{i:04d}.vtu"
            atomic_write_files(f, lambda tmp, u=u: model.write_fields(tmp, u))
            entries.append(f'  <DataSet timestep="{s["t"]:.6g}" file="{f.name}"/>')
            written.append(f)
        pvd = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n <Collection>\n'
               + "\n".join(entries) + "\n </Collection>\n</VTKFile>\n")
        written.append(atomic_write_text(out_dir / f"{name}.pvd", pvd))
    return written


def write_stability(results: dict, scene, out_dir: Path) -> list[Path]:
    from .io import atomic_savefig, atomic_write_csv, atomic_write_json

    out_dir = Path(out_dir)
    name = f"{scene.name}_stability"
    written = []
    if scene.output.json:
        written.append(atomic_write_json(out_dir / f"{name}.json", results))
    if scene.output.csv:
        cols = ["Pe", "Ps", "Q", "A_c", "max_real", "freq_Hz"]
        written.append(atomic_write_csv(out_dir / f"{name}.csv", cols,
                                        [[r[c] for c in cols] for r in results["curve"]]))
    if scene.output.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        c = results["curve"]
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        Pe = [r["Pe"] for r in c]
        a1.plot(Pe, [r["max_real"] for r in c], "o-k")
        a1.axhline(0, color="r", lw=0.8)
        a1.set_xlabel("Pe (Pa)")
        a1.set_ylabel("max Re($\\lambda$) (1/s)")
        a2.plot(Pe, [r["A_c"] * 1e6 for r in c], "o-k")
        a2.set_xlabel("Pe (Pa)")
        a2.set_ylabel("A_c (mm$^2$), modal equilibrium")
        for a in (a1, a2):
            a.grid(alpha=0.3)
        fig.tight_layout()
        written.append(atomic_savefig(fig, out_dir / f"{name}.png", dpi=120))
        plt.close(fig)
    return written


# ----------------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------------
def _scene_args(p) -> None:
    from .cli import _scene_arg  # the scene, --set and --preset, as every scene command

    _scene_arg(p)
    p.add_argument("--output-dir", help="directory for the results (default: output.directory)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


def _load(args):
    from .cli import _load as load

    return load(args)


def cmd_stability(args, petsc_args=()) -> int:
    import sys

    from .progress import Progress

    scene = _load(args)
    res = run_stability(scene, Progress(not args.quiet))
    print(f"# {scene.name}: linear stability of the equilibria ({res['flow_model']}, {res['dynamics']['modes']} modes, "
          f"zeta = {res['dynamics']['zeta']:g}, added mass {res['model']['added_mass_per_area']:.3g} kg/m^2)")
    print(f"{'Pe (Pa)':>9} {'Ps (Pa)':>8} {'A_c (mm2)':>10} {'max Re (1/s)':>13} {'f (Hz)':>8}")
    for r in res["curve"]:
        print(f"{r['Pe']:9.1f} {r['Ps']:8.1f} {r['A_c'] * 1e6:10.4f} {r['max_real']:13.5g} {r['freq_Hz']:8.2f}")
    on = res["onset"]
    if on:
        print(f"onset: Pe = {on['Pe']:.1f} Pa ({on['kind']}, {on['freq_Hz']:.1f} Hz), between "
              f"{on['bracket'][0]:g} and {on['bracket'][1]:g} Pa")
    else:
        print(f"onset: none up to Pe = {res['curve'][-1]['Pe']:g} Pa (every equilibrium is stable)")
    for path in write_stability(res, scene, Path(args.output_dir or scene.output.directory)):
        print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_dynamic(args, petsc_args=()) -> int:
    import sys

    from .progress import Progress

    scene = _load(args)
    progress = Progress(not args.quiet)
    res = run_dynamic(scene, progress)
    qs = None
    if scene.output.png:
        red = res["_reduced"]
        dyn = dynamics_of(scene)
        qs = stability_curve(red, np.linspace(0, scene.loading.Pe_max, dyn.stability_points)) if args.with_stability else None
    for path in write_dynamic(res, scene, Path(args.output_dir or scene.output.directory), qs):
        print(f"wrote {path}", file=sys.stderr)
    s = res["ida"]
    last = res["samples"][-1]
    print(f"{scene.name}: dynamic run to t = {last['t']:g} s, {s['steps']} IDA steps, {s['residual_evaluations']} "
          f"residual and {s['jacobian_evaluations']} Jacobian evaluations, {s['flow_solves']} flow solves, "
          f"{res['wall_time_s']:.1f} s")
    print(f"last sample: Pe = {last['Pe']:g} Pa, A_c = {last['A_c'] * 1e6:.4f} mm^2, Q = {last['Q']:.4e} m^3/s")
    return 0


def register_stability(subparsers) -> None:
    p = subparsers.add_parser("stability", help="linear stability of the equilibria along the Pe ramp; the onset Pe")
    _scene_args(p)
    p.set_defaults(func=cmd_stability)


def register_dynamic(subparsers) -> None:
    p = subparsers.add_parser("dynamic", help="integrate the wall in time (IDA) under the scene's Pe(t)")
    _scene_args(p)
    p.add_argument("--with-stability", action="store_true",
                   help="also compute the modal quasi-static curve for the A_c(Pe) plot")
    p.set_defaults(func=cmd_dynamic)
