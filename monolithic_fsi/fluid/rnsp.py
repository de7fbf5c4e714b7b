"""RNSP: reduced Navier-Stokes / Prandtl channel flow (Lagree), paper eq. 2.

Steady, 2D, p_y = 0, no slip on the plate y = 0 and on the wall y = h(x). Prandtl mapping
eta = y / h(x); W = v - eta h' u. Equations, discretization and the measured accuracy and cost
are in docs/rnsp.md. Two solvers share the same discrete equations upstream of separation:

* ``march``: station by station from the inlet, Newton on each station (u, W and the pressure
  coupled, flux conserved exactly), numba kernel (rnsp_kernel.march_slices). Reversed flow:
  u u_x -> flare |u| u_x where u < 0 (flare = 1 by default; flare = 0 is the classical FLARE
  'drop', which makes the march ill posed in long bubbles, see docs/rnsp.md).
* ``global``: Newton on the whole grid at once (sparse Jacobian, SuperLU), reversed flow
  upwinded by the sign of u (the exact RNSP convection, with upstream influence in the bubble);
  FLARE only at the last station (outflow). For an imposed pressure drop the flux is one more
  unknown, so no outer root find is needed.
* ``auto``: the march; a slice whose march fails (a station Newton that does not converge or
  turns non-finite) is marched again with a stronger cell-Peclet limiter (x0.5, x0.25), then
  solved with the global Newton from the partial march. Two bounds keep a failing fallback cheap:
  a flux root find that failed from a start far from the lubrication flux (the warm start of
  another geometry) is done again from it first (``_restart_cold``), and the global Newton of
  the fallback gives up when it has not reduced its residual tenfold in its first iterations
  (AUTO_GLOBAL_TRIAL).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..foundation.errors import InputError, SolverError
from .base import FlowField, FlowModel, FlowSolution, Fluid, check_channel, sign_changes, single_slice
from .grids import eta_grid, x_grid
from . import rnsp_kernel as K

_SOLVERS = ("auto", "march", "global")
AUTO_GLOBAL_MAX_POINTS = 200_000  # grid points beyond which 'auto' does not fall back to 'global'
# A flux root find that fails from a start this far (a factor) from the lubrication flux is done
# again from the lubrication flux before any fallback (RNSP._restart_cold). The lubrication flux
# (Poiseuille and a Bernoulli jet loss at the throat) is within a factor 2 of the solution on the
# replica's gaps; a start off by more comes from another geometry: measured, docs/coupling.md
# ("Failing fast").
COLD_RESTART_RATIO = 10.0
# The automatic fallback's global Newton gives up when its |F| is not below AUTO_GLOBAL_TRIAL_FALL of
# its start after AUTO_GLOBAL_TRIAL iterations: the fallbacks that converged were below 2e-3 of it
# by then, those that went on to fail (their line search) above 0.3 (measured: docs/coupling.md,
# "Failing fast"); 'global' chosen explicitly keeps its max_global_newton iterations.
AUTO_GLOBAL_TRIAL = 5
AUTO_GLOBAL_TRIAL_FALL = 0.1

_PROFILES = ("poiseuille", "flat")


@dataclass
class MarchClock:
    """What the marches of one RNSP model have cost so far (``RNSP.clock``; for benchmarks).

    ``calls`` of the march kernel, ``slices`` marched in them (every march: those of the root
    finds and those that start a global Newton), their station Newton ``iterations``, ``seconds`` in
    the kernel (one perf_counter pair a call), and ``solve_seconds``: the time of the flow solves
    that made the calls (solve_pressure_drop, solve_flux: the ``time`` of their infos). ``record``:
    a list to which every call appends its inputs (x, h, q, field, fit), to replay them; None (the
    default) keeps nothing.
    """

    calls: int = 0
    slices: int = 0
    iterations: int = 0
    seconds: float = 0.0
    solve_seconds: float = 0.0
    record: list | None = None

    def reset(self) -> None:
        """Zero the counts (and empty the record, if one is kept)."""
        self.calls = self.slices = self.iterations = 0
        self.seconds = self.solve_seconds = 0.0
        if self.record is not None:
            self.record.clear()

    def add(self, seconds: float, iters: np.ndarray, inputs: tuple) -> None:
        """One kernel call: its time, the station Newton iterations of its slices, its inputs."""
        self.calls += 1
        self.slices += iters.size
        self.iterations += int(iters.sum())
        self.seconds += seconds
        if self.record is not None:
            self.record.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in inputs))


class RNSP(FlowModel):
    """RNSP channel flow on an nx x ny grid (x stations x eta points).

    Parameters
    ----------
    fluid : Fluid (rho, nu)
    nx, ny : stations and eta points (ny counts both walls)
    x_cluster : sinh clustering of the stations around ``x_center`` (0 = uniform)
    y_cluster : tanh clustering of eta at both walls (0 = uniform)
    inlet_profile : 'poiseuille' or 'flat'
    solver : 'auto' (march, global where the march fails), 'march', 'global'
    tol : relative tolerance of the pressure drop in the flux root find (march)
    x_order : 2 (BDF2, default) or 1 (backward Euler) in x
    flare : coefficient of |u| u_x where u < 0 in the march (1: default, 0: classical FLARE)
    flare_eps : width (in units of q / h_min) of the smooth switch between u u_x and
        flare |u| u_x (and between backward and forward differences in the global solver)
    fit : exponential fitting of the eta diffusion at large cell Peclet number |W| h d eta
        (keeps the eta operator monotone; O(d eta^2), so second order is kept)
    newton_tol : tolerance of the station Newton (estimated error of u, scaled by max |u|)
    global_tol : tolerance of the global Newton (update of u, scaled)
    upwind : reversed-flow treatment of the global solver (True: upwind; False: as the march)
    return_field : put u (ns, nx, ny) in m/s and eta in FlowSolution.info
    warm_start : reuse the previous solution of the same shape (q guess; global initial guess)
    parallel : march the slices on several threads (numba prange); off by default: it was
        slower on a shared 2-core machine (measured: docs/rnsp.md)

    ``clock`` (a :class:`MarchClock`) counts the marches and the time spent in them.
    """

    name = "rnsp"

    def __init__(self, fluid: Fluid | None = None, nx: int = 100, ny: int = 140,
                 x_cluster: float = 3.0, y_cluster: float = 1.5,
                 inlet_profile: str = "poiseuille", solver: str = "auto", tol: float = 1e-6, *,
                 x_center: float = 0.0, x_order: int = 2, flare: float = 1.0, flare_eps: float = 1e-3,
                 fit: bool = True,
                 newton_tol: float = 1e-6, max_newton: int = 30, global_tol: float = 1e-9,
                 max_global_newton: int = 40, upwind: bool = True, return_field: bool = False,
                 warm_start: bool = True, max_root_iter: int = 40, parallel: bool = False):
        self.fluid = fluid if fluid is not None else Fluid()
        if not (self.fluid.rho > 0 and self.fluid.nu > 0):
            raise InputError(f"RNSP fluid: rho and nu must be > 0, got {self.fluid}")
        if solver not in _SOLVERS:
            raise InputError(f"RNSP solver: must be one of {_SOLVERS}, got {solver!r}")
        if inlet_profile not in _PROFILES:
            raise InputError(f"RNSP inlet_profile: must be one of {_PROFILES}, got {inlet_profile!r}")
        if x_order not in (1, 2):
            raise InputError(f"RNSP x_order: must be 1 or 2, got {x_order!r}")
        if not (0.0 <= flare <= 1.0):
            raise InputError(f"RNSP flare: must be in [0, 1], got {flare!r}")
        for nm, v in (("tol", tol), ("newton_tol", newton_tol), ("global_tol", global_tol),
                      ("flare_eps", flare_eps)):
            if not (v > 0 and np.isfinite(v)):
                raise InputError(f"RNSP {nm}: must be a finite number > 0, got {v!r}")
        self.nx = int(nx)
        self.ny = int(ny)
        self.x_cluster = float(x_cluster)
        self.y_cluster = float(y_cluster)
        self.x_center = float(x_center)
        self.inlet_profile = inlet_profile
        self.solver = solver
        self.tol = float(tol)
        self.x_order = int(x_order)
        self.flare = float(flare)
        self.flare_eps = float(flare_eps)
        self.fit = 2.0 * float(fit)
        self.newton_tol = float(newton_tol)
        self.max_newton = int(max_newton)
        self.global_tol = float(global_tol)
        self.max_global_newton = int(max_global_newton)
        self.upwind = bool(upwind)
        self.return_field = bool(return_field)
        self.warm_start = bool(warm_start)
        self.max_root_iter = int(max_root_iter)
        self.parallel = bool(parallel)
        # validates ny, y_cluster, nx, x_cluster
        self.eta = eta_grid(self.ny, self.y_cluster)
        x_grid(-1.0, 1.0, self.nx, self.x_cluster, 0.0)
        self.prof = self._inlet_shape(self.eta, inlet_profile)
        self._warm: dict = {}
        self.clock = MarchClock()

    # ------------------------------------------------------------------------------ helpers
    @staticmethod
    def _inlet_shape(eta: np.ndarray, kind: str) -> np.ndarray:
        if kind == "poiseuille":
            p = eta * (1.0 - eta)
        else:
            p = np.ones_like(eta)
            p[0] = p[-1] = 0.0
        return p / np.trapezoid(p, eta)

    def stations(self, x_in: float, x_out: float) -> np.ndarray:
        return x_grid(x_in, x_out, self.nx, self.x_cluster, self.x_center)

    def _scales(self, x, h, q):
        """Per-slice scales: L = min gap, U = q / L, Re = q / nu; scaled x and h."""
        L = h.min(axis=1)
        U = q / L
        Re = q / self.fluid.nu
        xh = (x - x[0])[None, :] / (L * Re)[:, None]
        hh = h / L[:, None]
        return L, U, Re, np.ascontiguousarray(xh), np.ascontiguousarray(hh)

    _LIMITER_RETRY = (0.5, 0.25)  # auto: march again with a stronger Peclet limiter first

    def _march_fit(self, factor, x, h, q, field=False):
        """_march with the Peclet limiter threshold scaled by ``factor`` (< 1: stronger)."""
        fit0 = self.fit
        try:
            self.fit = fit0 * factor
            return self._march(x, h, q, field=field)
        finally:
            self.fit = fit0

    def _march(self, x, h, q, field=False):
        """March all slices (forward, q > 0). Returns dimensional results, p relative to inlet."""
        ns, nx = h.shape
        n = self.eta.size
        L, U, Re, xh, hh = self._scales(x, h, q)
        P = np.zeros((ns, nx))
        lo = np.zeros((ns, nx))
        up = np.zeros((ns, nx))
        status = np.zeros(ns, dtype=np.int64)
        iters = np.zeros(ns, dtype=np.int64)
        fld = np.zeros((ns, nx, n)) if field else np.zeros((1, 1, 1))
        hist = np.zeros((ns, self.max_newton + 1))
        kern = K.march_slices_par if (self.parallel and ns > 1) else K.march_slices
        t0 = time.perf_counter()
        kern(self.eta, xh, hh, self.prof, self.x_order, self.newton_tol,
                       self.max_newton, bool(field), P, lo, up, status, iters, fld, hist,
                       self.flare, self.flare_eps, self.fit)
        self.clock.add(time.perf_counter() - t0, iters, (x, h, np.asarray(q, dtype=float), bool(field), self.fit))
        rho, mu = self.fluid.rho, self.fluid.mu
        out = dict(p=rho * (U ** 2)[:, None] * P,
                   tau_lower=mu * (U / L)[:, None] * lo / hh,
                   tau_upper=-mu * (U / L)[:, None] * up / hh,
                   status=status, iters=iters, hist=hist, L=L, U=U, Re=Re)
        if field:
            out["u"] = fld * U[:, None, None]
        return out

    def _lubrication_q(self, x, h, dp):
        """Starting flux for dp > 0: Poiseuille resistance + a Bernoulli jet loss at h_min."""
        rho, mu = self.fluid.rho, self.fluid.mu
        a = 12.0 * mu * np.trapezoid(1.0 / h ** 3, x, axis=1)
        b = 0.5 * rho / h.min(axis=1) ** 2
        return 2.0 * dp / (a + np.sqrt(a * a + 4.0 * b * dp))

    # ------------------------------------------------------------------------------ forward
    def _root_find_fwd(self, x, h, dp, q0, beta0=None):
        """Flux of every slice for the pressure drop dp > 0 (march + quadratic-model secant).

        Delta p(q) is close to a q + b q^2 (viscous + inertial): with two evaluations the model
        is fitted exactly and solved for q; with one, the curvature b of the previous solve
        (``beta0``, warm start) or else the line through the Poiseuille intercept a (q -> 0) is
        used. Slices converge independently; converged ones are not marched again. Returns
        (q, last march results per slice, marches, iterations, failed slices, not converged,
        histories, last curvature per slice).
        """
        ns = h.shape[0]
        a_lub = 12.0 * self.fluid.mu * np.trapezoid(1.0 / h ** 3, x, axis=1)
        q = np.array(q0, dtype=float)
        hist_q = [[] for _ in range(ns)]
        hist_d = [[] for _ in range(ns)]
        active = np.arange(ns)
        done = np.zeros(ns, bool)
        failed = {}
        best = {}
        marches = 0
        iters = 0
        betas = np.full(ns, np.nan) if beta0 is None else np.array(beta0, dtype=float)
        alphas = np.full(ns, np.nan)
        while active.size and iters < self.max_root_iter:
            iters += 1
            r = self._march(x, h[active], q[active], field=False)
            marches += active.size
            nxt = []
            for a_i, k in enumerate(active):
                if r["status"][a_i] != 0:
                    failed[k] = (q[k], int(r["status"][a_i]), r["hist"][a_i])
                    continue
                d = -r["p"][a_i, -1]
                if abs(d - dp) <= self.tol * dp and np.isfinite(betas[k]):
                    # the model through the converged point, for the next call (warm start)
                    alphas[k] = d / q[k] - betas[k] * q[k]
                best[k] = {key: (val[a_i] if isinstance(val, np.ndarray) and val.shape[:1] == (active.size,) else val)
                           for key, val in r.items()}
                hist_q[k].append(q[k])
                hist_d[k].append(d)
                if abs(d - dp) <= self.tol * dp:
                    done[k] = True
                    continue
                qs, ds = hist_q[k], hist_d[k]
                g1 = ds[-1] / qs[-1]
                if len(qs) >= 2 and qs[-1] != qs[-2]:
                    g0 = ds[-2] / qs[-2]
                    beta = (g1 - g0) / (qs[-1] - qs[-2])
                    alpha = g1 - beta * qs[-1]
                elif np.isfinite(betas[k]):
                    beta = betas[k]
                    alpha = g1 - beta * qs[-1]
                else:
                    alpha = a_lub[k]
                    beta = (g1 - alpha) / qs[-1]
                betas[k] = beta
                alphas[k] = alpha
                qn = _solve_quadratic(alpha, beta, dp)
                if not (np.isfinite(qn) and qn > 0):
                    qn = qs[-1] * dp / ds[-1]  # fall back: scale by the ratio (g constant)
                # keep the step within a factor 3 (robustness far from the root)
                qn = float(np.clip(qn, qs[-1] / 3.0, 3.0 * qs[-1]))
                q[k] = qn
                nxt.append(k)
            active = np.array(nxt, dtype=int)
        not_conv = [int(k) for k in range(ns) if not done[k] and k not in failed]
        return q, best, marches, iters, failed, not_conv, (hist_q, hist_d), (alphas, betas)

    # ------------------------------------------------------------------------------ global
    def _global_slice(self, x, h1, q_ref, dpt_pa, init, qmode):
        """Global Newton on one slice (forward orientation, q_ref > 0).

        qmode: the flux is unknown and p(x_out) - p(x_in) = -dpt_pa (Pa) is imposed; otherwise
        the flux is q_ref. init: dict with dimensional fields u (nx, n), W (nx, n) in m/s,
        p (nx,) relative to the inlet, q. Returns dict like _march plus fields and history.
        """
        n_grid = x.size * self.eta.size
        if self.solver == "auto" and n_grid > AUTO_GLOBAL_MAX_POINTS:
            # the sparse LU of the whole grid outgrows the machine's memory on the paper's
            # 2000 x 1000 (measured: docs/stability.md, bug 0)
            raise SolverError(f"RNSP march failed and the grid ({x.size} x {self.eta.size} = {n_grid} points) is "
                              f"too large for the automatic global fallback (at most {AUTO_GLOBAL_MAX_POINTS}); "
                              "use a coarser grid, or flow.solver = 'global' explicitly", reason="march failed")
        nx = x.size
        n = self.eta.size
        m = 2 * (n - 2)
        nb = m + 1
        rho, mu, nu = self.fluid.rho, self.fluid.mu, self.fluid.nu
        L = h1.min()
        U = q_ref / L
        Re = q_ref / nu
        xh = np.ascontiguousarray((x - x[0]) / (L * Re))
        hh = np.ascontiguousarray(h1 / L)
        Us = np.ascontiguousarray(init["u"] / U)
        Ws = np.ascontiguousarray(init["W"] * Re / U)
        Ps = np.ascontiguousarray(init["p"] / (rho * U * U))
        Q = float(init.get("q", q_ref) / q_ref) if qmode else 1.0
        Us[0] = Q * self.prof / hh[0]
        Us[:, 0] = Us[:, -1] = 0.0
        Ws[:, 0] = Ws[:, -1] = 0.0
        Ws[0] = 0.0
        Ps[0] = 0.0
        dpt = -dpt_pa / (rho * U * U)
        N = K.global_size(nx, n, qmode)
        F = np.zeros(N)
        cap = (nx - 1) * nb * 12 + 16
        rows = np.zeros(cap, dtype=np.int64)
        cols = np.zeros(cap, dtype=np.int64)
        vals = np.zeros(cap)

        def assemble(Us, Ws, Ps, Q):
            nnz = K.global_assemble(self.eta, xh, hh, self.prof, Us, Ws, Ps, Q, bool(qmode),
                                    dpt, self.x_order, self.upwind, self.flare, self.flare_eps,
                                    self.fit, F, rows, cols, vals)
            return F.copy(), nnz

        def unpack(X, Us, Ws, Ps, Q, step):
            Xr = X[: (nx - 1) * nb].reshape(nx - 1, nb)
            U2, W2, P2 = Us.copy(), Ws.copy(), Ps.copy()
            W2[1:, 1:n - 1] += step * Xr[:, 0:m:2]
            U2[1:, 1:n - 1] += step * Xr[:, 1:m:2]
            P2[1:] += step * Xr[:, m]
            Q2 = Q + step * X[-1] if qmode else Q
            if qmode:
                U2[0] = Q2 * self.prof / hh[0]
            return U2, W2, P2, Q2

        hist = []
        Fv, nnz = assemble(Us, Ws, Ps, Q)
        fn = float(np.linalg.norm(Fv))
        hist.append(fn)
        converged = False
        t0 = time.perf_counter()
        it = 0
        lu = None
        fresh = False
        nfact = 0
        for it in range(1, self.max_global_newton + 1):
            # chord Newton: the factor is kept while it reduces |F| by 5x per step, rebuilt
            # otherwise (and whenever a step with an old factor fails)
            for attempt in range(2):
                if lu is None:
                    if attempt:  # the triplets hold a rejected trial state: re-assemble
                        Fv, nnz = assemble(Us, Ws, Ps, Q)
                    J = sp.csc_matrix((vals[:nnz], (rows[:nnz], cols[:nnz])), shape=(N, N))
                    try:
                        lu = spla.splu(J, permc_spec="COLAMD")
                    except RuntimeError as exc:  # singular factor
                        raise SolverError(f"RNSP global Newton: singular Jacobian at iteration "
                                          f"{it}: {exc}", reason="singular Jacobian",
                                          history=hist) from exc
                    fresh = True
                    nfact += 1
                dX = lu.solve(-Fv)
                ok = bool(np.all(np.isfinite(dX)))
                if ok:
                    du = np.abs(dX[: (nx - 1) * nb].reshape(nx - 1, nb)[:, 1:m:2]).max()
                    small = du <= self.global_tol * (1.0 + np.abs(Us).max())
                    step = 1.0
                    for _ls in range(12 if fresh else 3):
                        U2, W2, P2, Q2 = unpack(dX, Us, Ws, Ps, Q, step)
                        F2, nnz2 = assemble(U2, W2, P2, Q2)
                        f2 = float(np.linalg.norm(F2))
                        if small or (np.isfinite(f2) and f2 < (1.0 - 1e-4 * step) * fn):
                            break
                        step *= 0.5
                    else:
                        ok = False
                if ok:
                    break
                if fresh:
                    raise SolverError(f"RNSP global Newton: line search failed at iteration {it} "
                                      f"(|F| = {fn:.3e})", reason="line search", history=hist)
                lu = None  # retry with a new factor
            if not small and f2 > 0.2 * fn:
                lu = None
            fresh = False
            Us, Ws, Ps, Q, Fv, nnz, fn = U2, W2, P2, Q2, F2, nnz2, f2
            hist.append(fn)
            if small:
                converged = True
                break
            if self.solver == "auto" and it == AUTO_GLOBAL_TRIAL and fn > AUTO_GLOBAL_TRIAL_FALL * hist[0]:
                raise SolverError(f"RNSP global Newton (the automatic fallback): |F| = {fn:.3e} after {it} "
                                  f"iterations, above {AUTO_GLOBAL_TRIAL_FALL:g} of its start ({hist[0]:.3e}): given "
                                  "up", reason="global Newton stalled", history=hist)
        if not converged:
            raise SolverError(f"RNSP global Newton: no convergence in {self.max_global_newton} "
                              f"iterations (|F| = {fn:.3e})", reason="max iterations",
                              history=hist)
        q = Q * q_ref
        lo = np.zeros(nx)
        upw = np.zeros(nx)
        for i in range(nx):
            lo[i], upw[i] = K.wall_slopes(self.eta, Us[i])
        # flux conservation check (trapezoid flux of every station, scaled)
        flux = hh * np.trapezoid(Us, self.eta, axis=1)
        return dict(p=rho * U * U * Ps, tau_lower=mu * (U / L) * lo / hh,
                    tau_upper=-mu * (U / L) * upw / hh, q=q, newton=it, history=hist,
                    time=time.perf_counter() - t0, residual=fn, factorizations=nfact,
                    flux_error=float(np.abs(flux - Q).max() / abs(Q)),
                    u=Us * U, W=Ws * U / Re, n_unknowns=N)

    def _fields_from_march(self, x, h1, q):
        """Initial guess for the global Newton: march with the field; fill failed stations."""
        r = self._march(x, h1[None, :], np.array([q]), field=True)
        u = r["u"][0].copy()
        p = r["p"][0].copy()
        st = int(r["status"][0])
        if st:
            # continue the last converged profile, scaled to the local gap; pressure linear
            last = st - 1
            for i in range(st, x.size):
                u[i] = u[last] * h1[last] / h1[i]
            slope = (p[last] - p[max(last - 1, 0)]) / max(x[last] - x[max(last - 1, 0)], 1e-300)
            p[st:] = p[last] + slope * (x[st:] - x[last])
        W = self._w_from_u(x, h1, u)
        return dict(u=u, W=W, p=p, q=q), st

    def _w_from_u(self, x, h1, u):
        """Dimensional W = v - eta h' u (m/s) from continuity, W = -int_0^eta (h u)_x d eta
        (backward differences in x, trapezoid in eta): an initial guess for the global Newton."""
        hu = h1[:, None] * u
        dhu = np.zeros_like(hu)
        dhu[1:] = (hu[1:] - hu[:-1]) / np.diff(x)[:, None]
        d = np.diff(self.eta)
        W = np.zeros_like(u)
        W[:, 1:] = -np.cumsum(0.5 * d[None, :] * (dhu[:, :-1] + dhu[:, 1:]), axis=1)
        W[:, -1] = 0.0
        return W

    # ------------------------------------------------------------------------------ public
    def solve_flux(self, x, h, q, p_in: float = 0.0) -> FlowSolution:
        x, h = check_channel(x, h)
        ns, nx = h.shape
        q = np.broadcast_to(np.asarray(q, dtype=float), (ns,)).copy() if np.ndim(q) == 0 else np.asarray(q, dtype=float)
        if q.shape != (ns,):
            raise InputError(f"RNSP solve_flux: q must be a scalar or have shape ({ns},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("RNSP solve_flux: q has non-finite values")
        if not np.isfinite(p_in):
            raise InputError(f"RNSP solve_flux: p_in must be finite, got {p_in!r}")
        field = self.return_field
        t0 = time.perf_counter()
        out = _Empty(ns, nx, self.eta.size, field)
        info = dict(solver=[""] * ns, model="rnsp", grid=(nx, self.ny), x_order=self.x_order,
                    flare=self.flare, upwind=self.upwind, fallback={}, newton={})
        marches = 0
        for sgn in (1, -1):
            idx = np.nonzero(np.sign(q) == sgn)[0]
            if idx.size == 0:
                continue
            xs, hs = (x, h[idx]) if sgn > 0 else (-x[::-1], h[idx][:, ::-1])
            res, m_ = self._solve_flux_fwd(xs, hs, np.abs(q[idx]), field, info, idx)
            marches += m_
            for a_i, k in enumerate(idx):
                p_rel = res["p"][a_i]
                tl, tu = res["tau_lower"][a_i], res["tau_upper"][a_i]
                if sgn > 0:
                    out.p[k] = p_in + p_rel
                    out.tl[k], out.tu[k] = tl, tu
                else:
                    pr = p_rel[::-1]
                    out.p[k] = p_in + pr - pr[0]
                    out.tl[k], out.tu[k] = -tl[::-1], -tu[::-1]
                out.sep[k], out.rea[k], out.walls[k] = _separation(xs, tl, tu, sgn)
                if field:
                    out.u[k] = res["u"][a_i] if sgn > 0 else -res["u"][a_i][::-1]
        for k in np.nonzero(q == 0)[0]:
            out.p[k] = p_in
            info["solver"][k] = "none (q = 0)"
        info["time"] = time.perf_counter() - t0
        self.clock.solve_seconds += info["time"]
        return out.solution(x, q, marches, info, self.eta)

    def _solve_flux_fwd(self, x, h, q, field, info, idx):
        res = self._march(x, h, q, field=field or self.solver == "global")
        marches = h.shape[0]
        todo = []
        for a_i, k in enumerate(idx):
            st = int(res["status"][a_i])
            if self.solver == "global":
                todo.append(a_i)
            elif st:
                if self.solver == "march":
                    raise SolverError(
                        f"RNSP march: station Newton failed at x = {x[st]:.6g} m (slice {k}, "
                        f"q = {q[a_i]:.4g} m^2/s, Re = {q[a_i] / self.fluid.nu:.4g})",
                        reason="station Newton", history=list(res["hist"][a_i]))
                info["fallback"][int(k)] = f"march failed at x = {x[st]:.6g} m (station {st})"
                todo.append(a_i)
            else:
                info["solver"][k] = "march"
                info["newton"][int(k)] = int(res["iters"][a_i])
        if self.solver == "auto" and todo and self.fit > 0:
            for factor in self._LIMITER_RETRY:
                if not todo:
                    break
                sub = np.array(todo)
                r2 = self._march_fit(factor, x, h[sub], q[sub], field=field)
                marches += sub.size
                for b_i, a_i in enumerate(sub):
                    if int(r2["status"][b_i]) == 0:
                        k = idx[a_i]
                        for key in ("p", "tau_lower", "tau_upper"):
                            res[key][a_i] = r2[key][b_i]
                        if field:
                            res["u"][a_i] = r2["u"][b_i]
                        info["solver"][k] = f"march (Peclet limiter x{factor:g})"
                        info["newton"][int(k)] = int(r2["iters"][b_i])
                        todo.remove(a_i)
        for a_i in todo:
            k = idx[a_i]
            init, st = self._init_global(x, h[a_i], q[a_i], int(k))
            g = self._global_slice(x, h[a_i], q[a_i], 0.0, init, qmode=False)
            marches += 1
            self._store_warm(x, int(k), g)
            for key in ("p", "tau_lower", "tau_upper"):
                res[key][a_i] = g[key]
            if field:
                res.setdefault("u", np.zeros((h.shape[0], x.size, self.eta.size)))
                res["u"][a_i] = g["u"]
            info["solver"][k] = "global"
            info["newton"][int(k)] = g["newton"]
            info.setdefault("global", {})[int(k)] = dict(residual=g["residual"],
                                                         flux_error=g["flux_error"],
                                                         history=g["history"],
                                                         time=g["time"], newton=g["newton"],
                                                         n_unknowns=g["n_unknowns"],
                                                         factorizations=g["factorizations"])
        return res, marches

    def _init_global(self, x, h1, q, k):
        """Initial guess for the global Newton of slice k: the previous global solution of the
        same slice and shape (warm start, rescaled to the flux q) or a march."""
        w = self._warm.get((x.size, self.eta.size, k)) if self.warm_start else None
        if w is not None and np.allclose(w["x"], x, rtol=0, atol=1e-12 * (1 + np.abs(x).max())):
            r = q / w["q"]
            return dict(u=w["u"] * r, W=w["W"] * r, p=w["p"] * r * r, q=q), 0
        return self._fields_from_march(x, h1, q)

    def reset_warm_start(self) -> None:
        self._warm.clear()

    def velocity_field(self, x, h, q, p_in: float = 0.0) -> FlowField:
        """The field of one slice at the imposed flux: ``solve_flux`` with the field returned
        (``return_field``), the same march (or fallback) and so the same pressure and shear.

        The grid is the solver's: y = eta h(x) on its eta points. u is the solver's. v from the
        solver's own discrete continuity (rnsp_kernel): with the stream function psi_j = h sum_{m<j}
        d_m (u_m + u_{m+1}) / 2 (the trapezoid flux below eta_j, so psi = q on the wall), the
        mapped transverse velocity is W = -D_x psi, D_x the march's backward difference (BDF2 or
        backward Euler, ``x_order``, along the flow; W = 0 at the first station as in the march),
        which is the W of the solver's continuity equations exactly; then v = W + eta h'(x) u with
        h' by second-order differences. v = 0 on both walls (W = 0 and u = 0 there). The solve
        leaves the warm start as it was."""
        x, h = single_slice(x, h)
        q = float(q)
        saved = self.return_field, dict(self._warm)
        self.return_field = True
        try:
            sol = self.solve_flux(x, h, q, p_in)
        finally:
            self.return_field, self._warm = saved
        u = np.asarray(sol.info["u"][0], dtype=float)  # (nx, ny)
        eta = self.eta
        fwd = q >= 0  # in the flow direction (the march's), mirrored back below
        xs, hs, us = (x, h[0], u) if fwd else (-x[::-1], h[0, ::-1], -u[::-1])
        psi = np.zeros_like(us)
        psi[:, 1:] = hs[:, None] * np.cumsum(0.5 * (us[:, 1:] + us[:, :-1]) * np.diff(eta)[None, :], axis=1)
        a = K.x_coefficients(np.ascontiguousarray(xs), self.x_order)
        W = np.zeros_like(us)
        W[1:] = -(a[1:, 0, None] * psi[1:] + a[1:, 1, None] * psi[:-1])
        W[2:] -= a[2:, 2, None] * psi[:-2]
        v = W + eta[None, :] * np.gradient(hs, xs, edge_order=2)[:, None] * us
        v = v if fwd else v[::-1]
        return FlowField(x=x, y=h[0][:, None] * eta[None, :], u=u, v=v, p=sol.p[0].copy(), q=q,
                         tau_lower=sol.tau_lower[0].copy(), tau_upper=sol.tau_upper[0].copy(), kind="computed")

    def _store_warm(self, x, k, g):
        if self.warm_start:
            self._warm[(x.size, self.eta.size, k)] = dict(x=x.copy(), u=g["u"], W=g["W"],
                                                          p=g["p"], q=g["q"])

    def solve_pressure_drop(self, x, h, p_in: float, p_out: float, q_guess=None) -> FlowSolution:
        x, h = check_channel(x, h)
        ns, nx = h.shape
        if not (np.isfinite(p_in) and np.isfinite(p_out)):
            raise InputError(f"RNSP solve_pressure_drop: p_in, p_out must be finite, got {p_in!r}, {p_out!r}")
        if q_guess is not None:
            q_guess = np.broadcast_to(np.asarray(q_guess, dtype=float), (ns,)).copy()
            if not np.all(np.isfinite(q_guess)):
                raise InputError("RNSP solve_pressure_drop: q_guess has non-finite values")
        field = self.return_field
        t0 = time.perf_counter()
        out = _Empty(ns, nx, self.eta.size, field)
        info = dict(solver=[""] * ns, model="rnsp", grid=(nx, self.ny), x_order=self.x_order,
                    flare=self.flare, upwind=self.upwind, fallback={}, newton={})
        dp = float(p_in) - float(p_out)
        q = np.zeros(ns)
        if dp == 0.0:
            out.p[:] = p_in
            info["solver"] = ["none (p_in == p_out)"] * ns
            info["time"] = time.perf_counter() - t0
            self.clock.solve_seconds += info["time"]
            return out.solution(x, q, 0, info, self.eta)
        sgn = 1 if dp > 0 else -1
        xs, hs = (x, h) if sgn > 0 else (-x[::-1], h[:, ::-1])
        p0 = p_in if sgn > 0 else p_out
        qg = None
        if q_guess is not None and np.all(q_guess * sgn > 0):
            qg = np.abs(q_guess)
        elif self.warm_start and ("q", ns, sgn) in self._warm:
            qg = self._warm[("q", ns, sgn)].copy()
        if qg is None:
            qg = self._lubrication_q(xs, hs, abs(dp))
        res, qa, marches = self._solve_dp_fwd(xs, hs, abs(dp), qg, field, info,
                                              user_guess=q_guess is not None)
        if self.warm_start:
            self._warm[("q", ns, sgn)] = qa.copy()
        for k in range(ns):
            pr = p0 + res["p"][k]
            tl, tu = res["tau_lower"][k], res["tau_upper"][k]
            if sgn > 0:
                out.p[k], out.tl[k], out.tu[k] = pr, tl, tu
            else:
                out.p[k], out.tl[k], out.tu[k] = pr[::-1], -tl[::-1], -tu[::-1]
            out.sep[k], out.rea[k], out.walls[k] = _separation(xs, tl, tu, sgn)
            if field:
                out.u[k] = res["u"][k] if sgn > 0 else -res["u"][k][::-1]
        q = sgn * qa
        info["time"] = time.perf_counter() - t0
        self.clock.solve_seconds += info["time"]
        return out.solution(x, q, marches, info, self.eta)

    def _solve_dp_fwd(self, x, h, dp, qg, field, info, user_guess=False):
        """The flow of every slice for the drop dp > 0 in the flow direction: the march's flux root
        find; where it fails, SolverError ('march'), or ('auto') the root find again with a
        stronger Peclet limiter, then the global Newton; every slice by the global Newton
        ('global'). Returns (p, tau_lower, tau_upper, u per slice; fluxes; marches)."""
        ns, nx = h.shape
        n = self.eta.size
        res = dict(p=np.zeros((ns, nx)), tau_lower=np.zeros((ns, nx)),
                   tau_upper=np.zeros((ns, nx)), u=np.zeros((ns, nx, n)) if field else None)
        qa = np.zeros(ns)
        qg, beta0, key = self._drop_model_start(x, ns, dp, qg, user_guess)
        found = _RootFind(*self._root_find_fwd(x, h, dp, qg, beta0))
        if self.solver != "global":
            self._restart_cold(x, h, dp, qg, found)
        if self.warm_start:
            self._warm[key] = found.model
        info["root_iterations"] = found.iterations
        info["root_history"] = {int(k): (found.history[0][k], found.history[1][k]) for k in range(ns)}
        todo = self._take_marches(x, dp, found, res, qa, info)
        retried, marches = self._retry_with_limiter(x, h, dp, found, todo, res, qa, info, field)
        marches += found.marches
        if field:
            marches += self._march_fields(x, h, qa, res, [k for k in range(ns) if k not in todo and k not in retried])
        marches += self._global_drop(x, h, dp, found, todo, res, qa, info, field)
        return res, qa, marches

    def _restart_cold(self, x, h, dp, q0, found) -> None:
        """The root find again, from the model's own start (the lubrication flux, no drop model),
        for the slices whose root find from a start that differs from it by more than
        COLD_RESTART_RATIO (a guess, the warm start) failed or did not converge; ``found`` takes its
        results for them. A start from another geometry, such as
        the flux of the previous coupling iterate on a throat that has since closed to the
        coupling's floor, can exceed what the gap carries by orders of magnitude: the march fails
        at its first flux, and the fallbacks that start from that failed march (the limiter, the
        global Newton) fail too, at a cost of seconds, where the march from the lubrication flux
        converges (measured: docs/coupling.md, "Failing fast")."""
        bad = sorted(set(found.failed) | set(found.not_converged))
        if not bad:
            return
        cold = self._lubrication_q(x, h[bad], dp)
        redo = [k for k, qc in zip(bad, cold) if not 1.0 / COLD_RESTART_RATIO < q0[k] / qc < COLD_RESTART_RATIO]
        if not redo:
            return
        sub = np.array(redo)
        q2, best2, marches, iters, failed2, nc2, (hq2, hd2), (al2, be2) = self._root_find_fwd(
            x, h[sub], dp, self._lubrication_q(x, h[sub], dp))
        found.marches += marches
        found.iterations += iters
        for b_i, k in enumerate(sub):
            found.q[k] = q2[b_i]
            found.failed.pop(k, None)
            if k in found.not_converged:
                found.not_converged.remove(k)
            if b_i in failed2:
                found.failed[k] = failed2[b_i]
            elif b_i in nc2:
                found.not_converged.append(int(k))
            else:
                found.best[k] = best2[b_i]
            found.history[0][k], found.history[1][k] = hq2[b_i], hd2[b_i]
            found.model[0][k], found.model[1][k] = al2[b_i], be2[b_i]
        found.not_converged.sort()

    def _drop_model_start(self, x, ns, dp, qg, user_guess):
        """The warm start of a root find: (the fluxes to start from, the curvatures of the slices'
        drop models alpha q + beta q^2 kept from the last root find or None, the key they are
        kept under). Without a user guess, the start is the flux each model gives for dp, where
        it gives one."""
        key = ("beta", ns, float(x[0]))  # x[0] distinguishes the mirrored solves
        model = self._warm.get(key) if self.warm_start else None
        if model is None:
            return qg, None, key
        if not user_guess:  # predict the flux of this pressure drop from the last model
            qm = np.array([_solve_quadratic(a, b, dp) for a, b in zip(*model)])
            ok = np.isfinite(qm) & (qm > 0)
            qg = np.where(ok, qm, qg)
        return qg, model[1], key

    def _take_marches(self, x, dp, found, res, qa, info):
        """Copy the root find's converged marches into res and qa; returns the slices left to the
        fallbacks (every one for 'global'; for 'auto' those whose march failed or whose root find
        did not converge, for 'march' those raise SolverError)."""
        todo = []
        for k in range(qa.size):
            if k in found.failed or k in found.not_converged:
                if self.solver == "march":
                    raise self._march_error(x, dp, k, found)
                info["fallback"][k] = (f"march failed at x = {x[found.failed[k][1]]:.6g} m"
                                       if k in found.failed else "flux root find did not converge")
                todo.append(k)
            elif self.solver == "global":
                todo.append(k)
            else:
                b = found.best[k]
                res["p"][k], res["tau_lower"][k], res["tau_upper"][k] = b["p"], b["tau_lower"], b["tau_upper"]
                qa[k] = found.q[k]
                info["solver"][k] = "march"
        return todo

    def _march_error(self, x, dp, k, found) -> SolverError:
        """The error of solver 'march' for slice k: its station Newton failed, or its root find."""
        if k in found.failed:
            qk, st, hist = found.failed[k]
            return SolverError(
                f"RNSP march: station Newton failed at x = {x[st]:.6g} m (slice {k}, "
                f"q = {qk:.4g} m^2/s, Re = {qk / self.fluid.nu:.4g})",
                reason="station Newton", history=list(hist))
        return SolverError(f"RNSP flux root find: no convergence in {found.iterations} marches "
                           f"(slice {k})", reason="root find",
                           history=[abs(d - dp) / dp for d in found.history[1][k]])

    def _retry_with_limiter(self, x, h, dp, found, todo, res, qa, info, field):
        """'auto': the root find again, with the Peclet limiter scaled by each of _LIMITER_RETRY in
        turn, for the slices of ``todo`` (removed from it where it converges). Returns (the slices
        so solved, marches)."""
        retried, marches = [], 0
        if not (self.solver == "auto" and todo and self.fit > 0):
            return retried, marches
        for factor in self._LIMITER_RETRY:
            if not todo:
                break
            fit0 = self.fit
            try:
                self.fit = fit0 * factor
                marches += self._limiter_root_find(factor, x, h, dp, found, todo, retried, res, qa, info, field)
            finally:
                self.fit = fit0
        return retried, marches

    def _limiter_root_find(self, factor, x, h, dp, found, todo, retried, res, qa, info, field):
        """One retry of _retry_with_limiter, with the limiter already set; returns its marches."""
        sub = np.array(todo)
        q2, best2, marches, _, failed2, nc2, _, _ = self._root_find_fwd(
            x, h[sub], dp, np.array([found.failed[k][0] if k in found.failed else found.q[k] for k in sub]))
        for b_i, k in enumerate(sub):
            if b_i in failed2 or b_i in nc2:
                continue
            b = best2[b_i]
            res["p"][k], res["tau_lower"][k], res["tau_upper"][k] = b["p"], b["tau_lower"], b["tau_upper"]
            qa[k] = q2[b_i]
            info["solver"][k] = f"march (Peclet limiter x{factor:g})"
            if field:
                r = self._march(x, h[k:k + 1], qa[k:k + 1], field=True)
                marches += 1
                res["u"][k] = r["u"][0]
            todo.remove(k)
            retried.append(k)
        return marches

    def _march_fields(self, x, h, qa, res, ok) -> int:
        """March the slices ``ok`` once more at their fluxes for the velocity field; returns the
        marches."""
        if not ok:
            return 0
        r = self._march(x, h[ok], qa[ok], field=True)
        res["u"][ok] = r["u"]
        return len(ok)

    def _global_drop(self, x, h, dp, found, todo, res, qa, info, field) -> int:
        """The global Newton with the flux unknown for the slices of ``todo``, each from its warm
        start or the march; returns the solves (one a slice)."""
        for k in todo:
            qk = found.failed[k][0] if k in found.failed else found.q[k]
            init, st = self._init_global(x, h[k], qk, int(k))
            g = self._global_slice(x, h[k], qk, dp, init, qmode=True)
            self._store_warm(x, int(k), g)
            res["p"][k], res["tau_lower"][k], res["tau_upper"][k] = g["p"], g["tau_lower"], g["tau_upper"]
            qa[k] = g["q"]
            if field:
                res["u"][k] = g["u"]
            info["solver"][k] = "global"
            info.setdefault("global", {})[k] = dict(residual=g["residual"],
                                                    flux_error=g["flux_error"],
                                                    history=g["history"], newton=g["newton"],
                                                    time=g["time"], n_unknowns=g["n_unknowns"],
                                                    factorizations=g["factorizations"])
        return len(todo)


@dataclass
class _RootFind:
    """What RNSP._root_find_fwd returns, by name."""

    q: np.ndarray  # the last flux of every slice
    best: dict  # slice -> its last successful march
    marches: int
    iterations: int
    failed: dict  # slice -> (q, station where its march failed, Newton history)
    not_converged: list
    history: tuple  # (fluxes, drops) per slice
    model: tuple  # (alphas, betas) per slice


def _solve_quadratic(alpha, beta, dp):
    """Positive root of alpha q + beta q^2 = dp."""
    if abs(beta) < 1e-14 * abs(alpha) or beta == 0.0:
        return dp / alpha if alpha > 0 else np.nan
    disc = alpha * alpha + 4.0 * beta * dp
    if disc < 0:
        return np.nan
    return 2.0 * dp / (alpha + np.sqrt(disc))


def _separation(xs, tl, tu, sgn):
    """Separation and reattachment points (in the flow direction) on both walls."""
    walls = {}
    sep, rea = [], []
    for name, t in (("lower", tl), ("upper", tu)):
        s = [float(v) for v in (np.asarray(sign_changes(xs, t, -1)) * sgn)]
        r = [float(v) for v in (np.asarray(sign_changes(xs, t, +1)) * sgn)]
        walls[name] = dict(separation=s, reattachment=r)
        sep += s
        rea += r
    return sorted(sep), sorted(rea), walls


class _Empty:
    def __init__(self, ns, nx, n, field):
        self.p = np.zeros((ns, nx))
        self.tl = np.zeros((ns, nx))
        self.tu = np.zeros((ns, nx))
        self.sep = [[] for _ in range(ns)]
        self.rea = [[] for _ in range(ns)]
        self.walls = [dict(lower=dict(separation=[], reattachment=[]),
                           upper=dict(separation=[], reattachment=[])) for _ in range(ns)]
        self.u = np.zeros((ns, nx, n)) if field else None

    def solution(self, x, q, marches, info, eta):
        info["walls"] = self.walls
        if self.u is not None:
            info["u"] = self.u
            info["eta"] = eta
        return FlowSolution(x=x, p=self.p, q=np.asarray(q, dtype=float), tau_lower=self.tl,
                            tau_upper=self.tu, separation_x=self.sep, reattachment_x=self.rea,
                            marches=int(marches), info=info)
