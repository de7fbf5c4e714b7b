"""Numba kernels of the RNSP channel solver (see docs/rnsp.md for the equations).

Scaled variables (per slice): lengths by L (the slice's minimum gap), velocity by U = |q| / L,
x by L Re (Re = |q| / nu), W by U / Re, pressure by rho U^2. In these variables the flux is 1
and the equations contain no parameter:

    max(u,0)-FLARE  u u_x + (W / h) u_eta = -P_x + u_etaeta / h^2
                    (h u)_x + W_eta = 0,      u = W = 0 at eta = 0 and eta = 1.

Discretization on the eta grid e_0 = 0 < ... < e_{n-1} = 1 (non-uniform), stations x_i:
  * momentum at the interior nodes j = 1..n-2, 3-point first and second eta derivatives;
  * continuity at the mid-points j + 1/2, j = 0..n-2: (W_{j+1} - W_j) + d_j/2 (Dx(hu)_j + Dx(hu)_{j+1}) = 0
    (so the trapezoid flux h sum d_j (u_j + u_{j+1}) / 2 is the same at every station, exactly);
  * x derivatives Dx f_i = a0 f_i + a1 f_{i-1} + a2 f_{i-2}: backward Euler (order 1) or
    variable-step BDF2 (order 2);
  * reversed flow (u < 0): FLARE (the march), or upwinding by the sign of u (the global system).

Unknowns at one station: u_1..u_{n-2}, W_1..W_{n-2}, P. Ordered W_j -> 2j-2, u_j -> 2j-1 the
Newton matrix is banded (2 sub-, 2 super-diagonals) plus one dense column (P) and one border row
(the top continuity equation, which fixes P); it is solved by band LU and a bordering step.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def eta_coefficients(eta):
    """3-point coefficients of d/deta and d2/deta2 at the interior nodes: (n, 3) arrays."""
    n = eta.size
    c1 = np.zeros((n, 3))
    c2 = np.zeros((n, 3))
    for j in range(1, n - 1):
        d1 = eta[j] - eta[j - 1]
        d2 = eta[j + 1] - eta[j]
        c1[j, 0] = -d2 / (d1 * (d1 + d2))
        c1[j, 1] = (d2 - d1) / (d1 * d2)
        c1[j, 2] = d1 / (d2 * (d1 + d2))
        c2[j, 0] = 2.0 / (d1 * (d1 + d2))
        c2[j, 1] = -2.0 / (d1 * d2)
        c2[j, 2] = 2.0 / (d2 * (d1 + d2))
    return c1, c2


@njit(cache=True)
def x_coefficients(x, order):
    """Coefficients (a0, a1, a2) of the backward x derivative at every station, (nx, 3)."""
    nx = x.size
    a = np.zeros((nx, 3))
    for i in range(1, nx):
        h1 = x[i] - x[i - 1]
        if order == 1 or i == 1:
            a[i, 0] = 1.0 / h1
            a[i, 1] = -1.0 / h1
        else:
            h2 = x[i - 1] - x[i - 2]
            a[i, 0] = (2.0 * h1 + h2) / (h1 * (h1 + h2))
            a[i, 1] = -(h1 + h2) / (h1 * h2)
            a[i, 2] = h1 / (h2 * (h1 + h2))
    return a


@njit(cache=True)
def wall_slopes(eta, u):
    """Second-order one-sided du/deta at eta = 0 and at eta = 1 (u = 0 on both walls)."""
    n = eta.size
    e1 = eta[1]
    e2 = eta[2]
    lo = (u[1] * e2 * e2 - u[2] * e1 * e1) / (e1 * e2 * (e2 - e1))
    f1 = 1.0 - eta[n - 2]
    f2 = 1.0 - eta[n - 3]
    # derivative with respect to (1 - eta) at the upper wall, then sign flip
    up = -(u[n - 2] * f2 * f2 - u[n - 3] * f1 * f1) / (f1 * f2 * (f2 - f1))
    return lo, up


_FM = {"contract", "arcp", "nsz"}  # fastmath flags that keep NaN / inf checks valid


@njit(cache=True, inline="always", fastmath=_FM)
def _fit(w, h, dm, fit):
    """Diffusion factor sigma for the eta convection-diffusion operator at cell Peclet number
    Pe = |W| h dm (dm: the larger adjacent eta step): sigma = (1 + (Pe/2)^4)^(1/4).

    sigma >= max(1, Pe/2) keeps the 3-point operator an M-matrix (monotone, no wiggles, no
    spurious station solutions) at any Pe, and sigma - 1 ~ (Pe/2)^4 / 4 = O(d eta^4) where the
    grid resolves the layer, so the scheme stays second order in eta (an exponential fitting
    (Pe/2) coth(Pe/2) would add O(d eta^2) diffusion with a large constant). Returns sigma
    and d sigma / d W.
    """
    if fit <= 0.0:
        return 1.0, 0.0
    z = abs(w) * h * dm / fit
    sg = 1.0 if w >= 0.0 else -1.0
    z2 = z * z
    z4 = z2 * z2
    if z < 0.3:
        # series, relative error < 1e-6 at z = 0.3
        return 1.0 + z4 * (0.25 - 0.09375 * z4), sg * h * dm / fit * z2 * z * (1.0 - 0.75 * z4)
    a = 1.0 + z4
    r = np.sqrt(np.sqrt(a))  # a^(1/4)
    return r, sg * h * dm / fit * z2 * z * r / a


@njit(cache=True, inline="always", fastmath=_FM)
def _flare_c(u, flare, eps):
    """Convection coefficient c(u) in c(u) u_x and dc/du.

    c(u) = u [(1 + flare)/2 tanh(u/eps) + (1 - flare)/2]: equal to u for u >> eps and to
    flare |u| for u << -eps (flare = 1: |u|, flare = 0: the classical FLARE max(u, 0)), and
    smooth across u = 0 so that the Newton iterations do not cycle on a kink.
    """
    A = 0.5 * (1.0 + flare)
    Bc = 0.5 * (1.0 - flare)
    z = u / eps
    if z > 20.0:
        return u, 1.0
    if z < -20.0:
        return -flare * u, -flare
    th = np.tanh(z)
    return u * (A * th + Bc), A * th + Bc + A * z * (1.0 - th * th)


@njit(cache=True, fastmath=_FM)
def _station_newton(eta, c1, c2, h, h1, h2, a0, a1, a2, u, W, Pb, u1, u2, P1, P2,
                    wk, tol, maxit, hist, flare, eps, kap, fit):
    """Newton on one station. u, W, Pb[0] hold the initial guess and receive the solution.

    The Newton system (momentum M_j, j = 1..n-2; continuity C_{j-1/2}, j = 1..n-1; unknowns
    du_j, dW_j, dP) is solved by one forward sweep fused with the assembly: the relations
    du_j = e_j du_{j+1} + f_j + dP f2_j and dW_j = g_j du_{j+1} + k_j + dP k2_j are carried
    upward from the lower wall (du_0 = dW_0 = 0); the top continuity row (dW_{n-1} = 0) then
    fixes dP, and a backward sweep gives du, dW. This is Gaussian elimination of the banded
    bordered system in the natural order (no pivoting; the pivots D_j contain the diffusion
    term and stay away from zero where the station problem is well posed).

    Returns the number of iterations (> 0), or -(iterations) if not converged (hist receives
    the max-norm of the residual at each iteration). With maxit = 1 and tol = inf this is the
    linearly implicit scheme: one Newton step from the predictor, always accepted.
    wk: work array (11, n); row 10 holds max(d eta) around each node. kap[0]: contraction constant of the Newton iteration measured at
    the last station that took two iterations (|du_2| ~ kap |du_1|^2): a first update with
    kap |du_1|^2 below the tolerance is accepted (its error is below the tolerance).
    kap[1] counts stations since kap was last measured; every 16 stations a second iteration is
    forced to measure it again.
    """
    n = eta.size
    ih = 1.0 / h
    ih2 = ih * ih
    P = Pb[0]
    e = wk[0]
    f = wk[1]
    f2 = wk[2]
    g = wk[3]
    k = wk[4]
    k2 = wk[5]
    ah = a0 * h
    uo = wk[6]
    Wo = wk[7]
    dmx = wk[10]
    Po = P
    dPb = 0.0
    lam = 1.0
    fprev = 0.0
    dprev = 0.0
    for it in range(maxit):
        fmax = 0.0
        dpx = a0 * P + a1 * P1 + a2 * P2
        e[0] = 0.0
        f[0] = 0.0
        f2[0] = 0.0
        g[0] = 0.0
        k[0] = 0.0
        k2[0] = 0.0
        gp = 0.0  # Dx(h u) at node j-1 (zero at the wall)
        for j in range(1, n - 1):
            uj = u[j]
            um = u[j - 1]
            up = u[j + 1]
            ue = c1[j, 0] * um + c1[j, 1] * uj + c1[j, 2] * up
            uee = c2[j, 0] * um + c2[j, 1] * uj + c2[j, 2] * up
            dxu = a0 * uj + a1 * u1[j] + a2 * u2[j]
            wh = W[j] * ih
            # convection c(u) u_x, c(u) = u (u >> eps), flare |u| (u << -eps), smooth between
            cc, dcc = _flare_c(uj, flare, eps)
            conv = cc * dxu
            dconv = dcc * dxu + cc * a0
            sig, dsig = _fit(W[j], h, dmx[j], fit)
            FM = conv + wh * ue + dpx - sig * uee * ih2
            # continuity C_{j-1/2} between nodes j-1 and j
            d = eta[j] - eta[j - 1]
            gj = ah * uj + a1 * h1 * u1[j] + a2 * h2 * u2[j]
            FC = W[j] - W[j - 1] + 0.5 * d * (gp + gj)
            gp = gj
            if abs(FM) > fmax:
                fmax = abs(FM)
            if abs(FC) > fmax:
                fmax = abs(FC)
            s = 0.5 * d * ah
            alpha = wh * c1[j, 0] - sig * c2[j, 0] * ih2
            beta = dconv + wh * c1[j, 1] - sig * c2[j, 1] * ih2
            gamma = wh * c1[j, 2] - sig * c2[j, 2] * ih2
            delta = ue * ih - dsig * uee * ih2
            # dW_j = G du_j + K (+ dP K2), from C_{j-1/2} and the relations at j-1
            G = g[j - 1] - s * (e[j - 1] + 1.0)
            K = k[j - 1] - s * f[j - 1] - FC
            K2 = k2[j - 1] - s * f2[j - 1]
            D = alpha * e[j - 1] + beta + delta * G
            iD = 1.0 / D
            ej = -gamma * iD
            fj = (-FM - alpha * f[j - 1] - delta * K) * iD
            f2j = (-a0 - alpha * f2[j - 1] - delta * K2) * iD
            e[j] = ej
            f[j] = fj
            f2[j] = f2j
            g[j] = G * ej
            k[j] = G * fj + K
            k2[j] = G * f2j + K2
        # top continuity C_{n-3/2} with W_{n-1} = 0 and du_{n-1} = 0
        j = n - 1
        d = eta[j] - eta[j - 1]
        FC = -W[j - 1] + 0.5 * d * gp
        if abs(FC) > fmax:
            fmax = abs(FC)
        hist[it] = fmax
        s = 0.5 * d * ah
        den = s * f2[j - 1] - k2[j - 1]
        # backtracking: a step that increased the residual is halved (up to 1/64)
        if it > 0 and not (fmax <= fprev) and lam > 0.015625:
            lam *= 0.5
            for j in range(1, n - 1):
                u[j] = uo[j] + 0.5 * (u[j] - uo[j])
                W[j] = Wo[j] + 0.5 * (W[j] - Wo[j])
            P = Po + lam * dPb
            Pb[0] = P
            continue
        if not (abs(den) > 1e-300) or not np.isfinite(fmax):
            return -(it + 1)
        fprev = fmax
        lam = 1.0
        dP = (k[j - 1] - s * f[j - 1] - FC) / den
        dmax = 0.0
        umax = 0.0
        dun = 0.0
        for j in range(n - 2, 0, -1):
            du = e[j] * dun + f[j] + dP * f2[j]
            dw = g[j] * dun + k[j] + dP * k2[j]
            dun = du
            uo[j] = u[j]
            Wo[j] = W[j]
            u[j] += du
            W[j] += dw
            if abs(du) > dmax:
                dmax = abs(du)
            if abs(u[j]) > umax:
                umax = abs(u[j])
        Po = P
        dPb = dP
        P += dP
        Pb[0] = P
        if not (np.isfinite(P) and np.isfinite(dmax)):
            return -(it + 1)
        lim = tol * (1.0 + umax)
        if it >= 1 and dprev > 0.0:
            kap[0] = dmax / (dprev * dprev)
            kap[1] = 0.0
        if dmax <= lim and abs(dP) <= tol * (1.0 + abs(P)):
            return it + 1
        if it == 0 and kap[1] < 16.0 and kap[0] * dmax * dmax <= lim:
            kap[1] += 1.0
            return 1
        dprev = dmax
    return -maxit


@njit(cache=True, fastmath=_FM)
def _march_one(k, eta, c1, c2, xh, hh, prof, order, tol, maxit, store_field, out_p, out_lo,
               out_up, status, iters, field, hist_out, flare, eps, fit):
    """March slice k (see march_slices); allocates its own O(ny) work arrays."""
    nx = hh.shape[1]
    n = eta.size
    m = 2 * (n - 2)
    wk = np.zeros((11, n))
    for j in range(1, n - 1):
        wk[10, j] = max(eta[j] - eta[j - 1], eta[j + 1] - eta[j])
    u = np.zeros(n)
    W = np.zeros(n)
    u1 = np.zeros(n)
    u2 = np.zeros(n)
    W1 = np.zeros(n)
    W2 = np.zeros(n)
    u3 = np.zeros(n)
    W3 = np.zeros(n)
    us = np.zeros(n)
    hist = np.zeros(4 * maxit + 1)
    Pb = np.zeros(1)
    kap = np.zeros(2)
    a = x_coefficients(xh[k], order)
    status[k] = 0
    iters[k] = 0
    kap[0] = 1e30
    kap[1] = 0.0
    for j in range(n):
        u1[j] = prof[j] / hh[k, 0]
        u2[j] = u1[j]
        u3[j] = u1[j]
        W[j] = 0.0
        W3[j] = 0.0
        W1[j] = 0.0
        W2[j] = 0.0
    P1 = 0.0
    P2 = 0.0
    P3 = 0.0
    out_p[k, 0] = 0.0
    lo, up = wall_slopes(eta, u1)
    out_lo[k, 0] = lo
    out_up[k, 0] = up
    if store_field:
        for j in range(n):
            field[k, 0, j] = u1[j]
    for i in range(1, nx):
        # predictor: quadratic (linear at i = 2) extrapolation from the previous stations
        if i >= 3:
            X = xh[k, i]
            xa = xh[k, i - 1]
            xb = xh[k, i - 2]
            xc = xh[k, i - 3]
            wa = (X - xb) * (X - xc) / ((xa - xb) * (xa - xc))
            wb = (X - xa) * (X - xc) / ((xb - xa) * (xb - xc))
            wc = (X - xa) * (X - xb) / ((xc - xa) * (xc - xb))
            for j in range(n):
                u[j] = wa * u1[j] + wb * u2[j] + wc * u3[j]
                W[j] = wa * W1[j] + wb * W2[j] + wc * W3[j]
            P = wa * P1 + wb * P2 + wc * P3
        elif i == 2:
            ratio = (xh[k, i] - xh[k, i - 1]) / (xh[k, i - 1] - xh[k, i - 2])
            for j in range(n):
                u[j] = u1[j] + ratio * (u1[j] - u2[j])
                W[j] = W1[j] + ratio * (W1[j] - W2[j])
            P = P1 + ratio * (P1 - P2)
        else:
            for j in range(n):
                u[j] = u1[j]
            P = P1
        Pb[0] = P
        hm2 = hh[k, i - 2] if i >= 2 else hh[k, 0]
        res = _station_newton(eta, c1, c2, hh[k, i], hh[k, i - 1], hm2,
                              a[i, 0], a[i, 1], a[i, 2], u, W, Pb, u1, u2, P1, P2,
                              wk, tol, maxit, hist, flare, eps, kap, fit)
        if res < 0:
            # retry from the previous station's solution (no extrapolation), longer
            iters[k] += -res
            for j in range(n):
                u[j] = u1[j]
                W[j] = W1[j]
            Pb[0] = P1
            kap[0] = 1e30
            res = _station_newton(eta, c1, c2, hh[k, i], hh[k, i - 1], hm2,
                                  a[i, 0], a[i, 1], a[i, 2], u, W, Pb, u1, u2, P1, P2,
                                  wk, tol, 4 * maxit, hist, flare, eps, kap, fit)
        if res < 0:
            # homotopy: reach x_i by S backward-Euler sub-steps from station i-1 (h linear
            # in between); their end state is the initial guess of the station equation
            for S in (4, 16, 64):
                for j in range(n):
                    us[j] = u1[j]
                    u[j] = u1[j]
                    W[j] = W1[j]
                Ps = P1
                Pb[0] = P1
                okk = True
                for sub in range(1, S + 1):
                    dxs = (xh[k, i] - xh[k, i - 1]) / S
                    hs0 = hh[k, i - 1] + (sub - 1) * (hh[k, i] - hh[k, i - 1]) / S
                    hs1 = hh[k, i - 1] + sub * (hh[k, i] - hh[k, i - 1]) / S
                    kap[0] = 1e30
                    r2 = _station_newton(eta, c1, c2, hs1, hs0, hs0, 1.0 / dxs, -1.0 / dxs,
                                         0.0, u, W, Pb, us, us, Ps, Ps, wk, tol,
                                         4 * maxit, hist, flare, eps, kap, fit)
                    iters[k] += abs(r2)
                    if r2 < 0:
                        okk = False
                        break
                    for j in range(n):
                        us[j] = u[j]
                    Ps = Pb[0]
                if okk:
                    kap[0] = 1e30
                    res = _station_newton(eta, c1, c2, hh[k, i], hh[k, i - 1], hm2,
                                          a[i, 0], a[i, 1], a[i, 2], u, W, Pb, u1, u2, P1,
                                          P2, wk, tol, 4 * maxit, hist, flare, eps, kap, fit)
                    if res > 0:
                        break
        if res < 0:
            status[k] = i
            iters[k] += -res
            for t in range(min(-res, hist_out.shape[1])):
                hist_out[k, t] = hist[t]
            break
        iters[k] += res
        P = Pb[0]
        for j in range(n):
            u3[j] = u2[j]
            u2[j] = u1[j]
            u1[j] = u[j]
            W3[j] = W2[j]
            W2[j] = W1[j]
            W1[j] = W[j]
        P3 = P2
        P2 = P1
        P1 = P
        out_p[k, i] = P
        lo, up = wall_slopes(eta, u)
        out_lo[k, i] = lo
        out_up[k, i] = up
        if store_field:
            for j in range(n):
                field[k, i, j] = u[j]


@njit(cache=True)
def march_slices(eta, xh, hh, prof, order, tol, maxit, store_field, out_p, out_lo, out_up,
                 status, iters, field, hist_out, flare, eps, fit):
    """March every slice k from station 0 with the inlet profile ``prof / hh[k, 0]``.

    xh (ns, nx): scaled stations; hh (ns, nx): scaled gaps; prof (n,): inlet profile with unit
    trapezoid integral. Outputs (ns, nx): out_p scaled pressure (0 at the inlet), out_lo/out_up
    du/deta at eta = 0 / 1. status[k] = 0 if fine, else the station index (>= 1) where Newton
    failed; iters[k] = total Newton iterations; hist_out[k] = residual history at the failure.
    If store_field, field[k] (nx, n) receives u.
    """
    ns = hh.shape[0]
    c1, c2 = eta_coefficients(eta)
    for k in range(ns):
        _march_one(k, eta, c1, c2, xh, hh, prof, order, tol, maxit, store_field, out_p,
                   out_lo, out_up, status, iters, field, hist_out, flare, eps, fit)


@njit(cache=True, parallel=True)
def march_slices_par(eta, xh, hh, prof, order, tol, maxit, store_field, out_p, out_lo, out_up,
                     status, iters, field, hist_out, flare, eps, fit):
    """march_slices with the slices distributed over threads (numba prange)."""
    ns = hh.shape[0]
    c1, c2 = eta_coefficients(eta)
    for k in prange(ns):
        _march_one(k, eta, c1, c2, xh, hh, prof, order, tol, maxit, store_field, out_p,
                   out_lo, out_up, status, iters, field, hist_out, flare, eps, fit)


# ----------------------------------------------------------------------------------------------
# Global system: all stations at once (Newton on the whole grid, sparse Jacobian)
# ----------------------------------------------------------------------------------------------

@njit(cache=True)
def global_size(nx, n, qmode):
    return (nx - 1) * (2 * (n - 2) + 1) + (1 if qmode else 0)


@njit(cache=True)
def global_assemble(eta, xh, hh, prof, U, Wf, Pf, Q, qmode, dpt, order, upwind, flare,
                    eps, fit, F, rows, cols, vals):
    """Residual F and Jacobian (COO triplets) of the discrete RNSP on the whole grid.

    Unknowns per station i >= 1 (block of size m + 1, m = 2 (n - 2)): W_j -> 2j-2, u_j -> 2j-1,
    P_i -> m; with qmode the scaled flux Q is the last unknown and the last equation is
    P_{nx-1} = dpt. The inlet station has u_0 = Q prof / h_0, P_0 = 0.
    Reversed flow (u < 0): upwind (forward difference of u_x, exact RNSP) if ``upwind`` except at
    the last station; elsewhere ``flare`` |u| u_x as in the march. Returns the number of triplets.
    """
    nx = xh.size
    n = eta.size
    m = 2 * (n - 2)
    nb = m + 1
    iq = (nx - 1) * nb
    c1, c2 = eta_coefficients(eta)
    ax = x_coefficients(xh, order)
    cnt = 0
    h0 = hh[0]
    for i in range(1, nx):
        base = (i - 1) * nb
        h = hh[i]
        ih = 1.0 / h
        ih2 = ih * ih
        a0 = ax[i, 0]
        a1 = ax[i, 1]
        a2 = ax[i, 2]
        Pm1 = Pf[i - 1]
        Pm2 = Pf[i - 2] if i >= 2 else 0.0
        dpx = a0 * Pf[i] + a1 * Pm1 + a2 * Pm2
        for j in range(1, n - 1):
            r = base + 2 * j - 1
            uj = U[i, j]
            ue = c1[j, 0] * U[i, j - 1] + c1[j, 1] * uj + c1[j, 2] * U[i, j + 1]
            uee = c2[j, 0] * U[i, j - 1] + c2[j, 1] * uj + c2[j, 2] * U[i, j + 1]
            u1 = U[i - 1, j]
            u2 = U[i - 2, j] if i >= 2 else 0.0
            dxu = a0 * uj + a1 * u1 + a2 * u2
            wh = Wf[i, j] * ih
            # convection and its derivatives: (d/du_i, d/du_{i-1}, d/du_{i-2}, d/du_{i+1})
            cb1 = 0.0
            cb2 = 0.0
            cf = 0.0
            if upwind and i < nx - 1:
                # blend of backward (u > 0) and forward (u < 0) differences, smooth in u
                z = uj / eps
                sg = 0.5 * (1.0 + np.tanh(z)) if abs(z) < 20.0 else (1.0 if z > 0 else 0.0)
                dsg = 0.5 * (1.0 - (2.0 * sg - 1.0) ** 2) / eps
                bf = 1.0 / (xh[i + 1] - xh[i])
                dxf = (U[i + 1, j] - uj) * bf
                dxm = sg * dxu + (1.0 - sg) * dxf
                conv = uj * dxm
                cd = dxm + uj * (sg * a0 - (1.0 - sg) * bf + dsg * (dxu - dxf))
                cb1 = uj * sg * a1
                cb2 = uj * sg * a2
                cf = uj * (1.0 - sg) * bf
            else:
                cc, dcc = _flare_c(uj, flare, eps)
                conv = cc * dxu
                cd = dcc * dxu + cc * a0
                cb1 = cc * a1
                cb2 = cc * a2
            sig, dsig = _fit(Wf[i, j], h, max(eta[j] - eta[j - 1], eta[j + 1] - eta[j]), fit)
            F[r] = conv + wh * ue + dpx - sig * uee * ih2
            # current station
            rows[cnt] = r; cols[cnt] = r; vals[cnt] = cd + wh * c1[j, 1] - sig * c2[j, 1] * ih2; cnt += 1
            if j >= 2:
                rows[cnt] = r; cols[cnt] = r - 2; vals[cnt] = wh * c1[j, 0] - sig * c2[j, 0] * ih2; cnt += 1
            if j <= n - 3:
                rows[cnt] = r; cols[cnt] = r + 2; vals[cnt] = wh * c1[j, 2] - sig * c2[j, 2] * ih2; cnt += 1
            rows[cnt] = r; cols[cnt] = r - 1; vals[cnt] = ue * ih - dsig * uee * ih2; cnt += 1
            rows[cnt] = r; cols[cnt] = base + m; vals[cnt] = a0; cnt += 1
            # previous stations (u and P)
            if i - 1 >= 1:
                rows[cnt] = r; cols[cnt] = r - nb; vals[cnt] = cb1; cnt += 1
                rows[cnt] = r; cols[cnt] = base - nb + m; vals[cnt] = a1; cnt += 1
            elif qmode:
                rows[cnt] = r; cols[cnt] = iq; vals[cnt] = cb1 * prof[j] / h0; cnt += 1
            if a2 != 0.0:
                if i - 2 >= 1:
                    rows[cnt] = r; cols[cnt] = r - 2 * nb; vals[cnt] = cb2; cnt += 1
                    rows[cnt] = r; cols[cnt] = base - 2 * nb + m; vals[cnt] = a2; cnt += 1
                elif qmode:
                    rows[cnt] = r; cols[cnt] = iq; vals[cnt] = cb2 * prof[j] / h0; cnt += 1
            if cf != 0.0:
                rows[cnt] = r; cols[cnt] = r + nb; vals[cnt] = cf; cnt += 1
        # continuity C_{j-1/2}, j = 1..n-1 (the last one is the border row P_i)
        for j in range(1, n):
            if j <= n - 2:
                r = base + 2 * j - 2
            else:
                r = base + m
            d = eta[j] - eta[j - 1]
            Fc = 0.0
            if j <= n - 2:
                Fc += Wf[i, j]
                rows[cnt] = r; cols[cnt] = base + 2 * j - 2; vals[cnt] = 1.0; cnt += 1
            if j - 1 >= 1:
                Fc -= Wf[i, j - 1]
                rows[cnt] = r; cols[cnt] = base + 2 * j - 4; vals[cnt] = -1.0; cnt += 1
            for jj in range(j - 1, j + 1):
                if jj < 1 or jj > n - 2:
                    continue
                for kk in range(3):
                    ak = ax[i, kk]
                    if ak == 0.0:
                        continue
                    ii = i - kk
                    if ii < 0:
                        continue
                    cc = 0.5 * d * ak * hh[ii]
                    Fc += cc * U[ii, jj]
                    if ii >= 1:
                        rows[cnt] = r; cols[cnt] = (ii - 1) * nb + 2 * jj - 1; vals[cnt] = cc; cnt += 1
                    elif qmode:
                        rows[cnt] = r; cols[cnt] = iq; vals[cnt] = cc * prof[jj] / h0; cnt += 1
            F[r] = Fc
    if qmode:
        F[iq] = Pf[nx - 1] - dpt
        rows[cnt] = iq; cols[cnt] = (nx - 2) * nb + m; vals[cnt] = 1.0; cnt += 1
    return cnt
