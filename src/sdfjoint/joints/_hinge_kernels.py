"""numba kernels behind :func:`sdfjoint.joints.hinge.optimize_hinge` (private).

The hinge's objective min(A1, A2, A3) at one normalised point u ∈ [0, 1]³
(§5.2, eq. 5; geometry and areas in :mod:`sdfjoint.joints.hinge`, whose vectorised
``hinge_geometry``, ``_strip_integral``, ``parent_section``, ``_a3`` (with its
floor) and ``_a3_search`` these follow operation by operation), the zoomed
grid's best cell, and Nelder–Mead on −min A_i in any dimension, written as
scipy's ``_minimize_neldermead`` (non-adaptive, stable order of the simplex),
so that a call here walks the simplex scipy would.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_HALF_PI = 0.5 * math.pi
_Z_SAMPLES = 33
_Z_LEVELS = 4


@nb.njit(cache=True)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@nb.njit(cache=True)
def _strip(m, e, r_max, hb):
    """∫_{−hb}^{hb} max(0, min(Y(x), e) − m) dx, Y(x) = sqrt(r_max² − x²) (hinge._strip_integral)."""
    rr = r_max * r_max
    xe = math.sqrt(max(rr - e * e, 0.0))
    xm = math.sqrt(max(rr - m * m, 0.0))
    x1 = min(hb, xe)
    x2 = min(hb, xm)
    g1 = 0.5 * (x1 * math.sqrt(max(rr - x1 * x1, 0.0)) + rr * math.asin(_clip(x1 / r_max, -1.0, 1.0)))
    g2 = 0.5 * (x2 * math.sqrt(max(rr - x2 * x2, 0.0)) + rr * math.asin(_clip(x2 / r_max, -1.0, 1.0)))
    val = 2.0 * ((e - m) * x1 + g2 - g1 - m * (x2 - x1))
    if e > m:
        return max(val, 0.0)
    return 0.0


@nb.njit(cache=True)
def _geometry(R, r, d, gamma_f, gamma_b):
    """(p, L, w, α, ρ_o) of hinge.hinge_geometry."""
    p = r - d
    L = R - d
    w = L - r
    alpha = math.asin(_clip(w / L, -1.0, 1.0)) + math.asin(_clip(d / L, -1.0, 1.0))
    h = L * math.cos(alpha)
    hd = h + d
    z2 = max((hd + w * math.sin(gamma_f)) / math.cos(gamma_f), (hd + w * math.sin(gamma_b)) / math.cos(gamma_b))
    rn = z2 / math.cos(alpha) + d
    ro = rn + d
    return p, L, w, alpha, ro


@nb.njit(cache=True)
def _section(z0, R, b, p, ro, alpha, r_max, gamma_f, gamma_b):
    """S(z0) of hinge.parent_section."""
    az = abs(z0)
    c = math.sqrt(max(R * R - z0 * z0, 0.0))
    pin = math.sqrt(max(p * p - z0 * z0, 0.0))
    e = math.sqrt(max(ro * ro - z0 * z0, 0.0))
    red = 0.0
    s = math.pi * r_max * r_max - 2.0 * b * c + 2.0 * b * pin
    for q in range(2):
        gam = gamma_f if q == 0 else gamma_b
        delta = alpha + gam - _HALF_PI
        r = 0.0
        if delta > 0:
            m = max(c, az / math.tan(delta))
            if not math.isfinite(m):
                m = e
            r = _strip(m, e, r_max, 0.5 * b)
        if q == 0:
            red = r
        else:
            s = s - red - r
    return s


@nb.njit(cache=True)
def _a3_search(R, b, p, ro, alpha, r_max, gamma_f, gamma_b):
    """min over t ∈ [0, 1] of S(−t p), nested samples (hinge._a3_search)."""
    lo = 0.0
    hi = 1.0
    best = np.inf
    best_t = 0.0
    for _ in range(_Z_LEVELS):
        sk = np.inf
        tk = 0.0
        for k in range(_Z_SAMPLES):
            t = lo + (hi - lo) * (k / (_Z_SAMPLES - 1))
            S = _section(-t * p, R, b, p, ro, alpha, r_max, gamma_f, gamma_b)
            if math.isnan(S):
                S = np.inf
            if S < sk or k == 0:
                sk = S
                tk = t
        if sk < best:
            best = sk
            best_t = tk
        spacing = (hi - lo) / (_Z_SAMPLES - 1)
        lo = max(best_t - spacing, 0.0)
        hi = min(best_t + spacing, 1.0)
    return best


@nb.njit(cache=True)
def min_area_u(u0, u1, u2, r_max, d, gamma_f, gamma_b):
    """min(A1, A2, A3) at normalised (u0, u1, u2) (hinge._min_area_u; 0 where infeasible)."""
    e = 1e-12
    v0 = e + (1 - 2 * e) * u0
    v1 = e + (1 - 2 * e) * u1
    v2 = e + (1 - 2 * e) * u2
    r = d + v0 * (r_max - d)
    r_hi = math.sqrt(max(r_max * r_max - d * d, 0.0))
    R = r + d + v1 * (r_hi - r - d)
    b_hi = 2.0 * math.sqrt(max(r_max * r_max - R * R, 0.0))
    b = 2 * d + v2 * (b_hi - 2 * d)
    if not ((r > d) and (R > d + r) and (r_max * r_max > 0.25 * b * b + R * R) and (b > 2 * d)):
        return 0.0
    a1 = 2.0 * math.pi * (r - d) ** 2
    a2 = 2.0 * (b - 2 * d) * (R - d - r)
    m12 = min(a1, a2)
    p, L, w, alpha, ro = _geometry(R, r, d, gamma_f, gamma_b)
    a3 = math.pi * r_max * r_max - 2.0 * b * math.sqrt(max(R * R - p * p, 0.0))
    # a bound of A3 that includes the swings: above min(A1, A2), A3 is not needed
    lb = math.pi * r_max * r_max
    side = _strip(0.0, ro, r_max, 0.5 * b)
    for q in range(2):
        gam = gamma_f if q == 0 else gamma_b
        lb -= side if alpha + gam > _HALF_PI else b * R
    if lb >= m12:
        a3 = lb
    elif alpha + max(gamma_f, gamma_b) > _HALF_PI:
        a3 = _a3_search(R, b, p, ro, alpha, r_max, gamma_f, gamma_b)
    m = min(m12, a3)
    return max(m, 0.0)


@nb.njit(cache=True, parallel=True)
def grid_best(ax0, ax1, ax2, r_max, d, gamma_f, gamma_b):
    """The first maximum of min_area_u over the grid ax0 × ax1 × ax2: (value, i, j, k)."""
    n0, n1, n2 = ax0.shape[0], ax1.shape[0], ax2.shape[0]
    M = np.empty((n0, n1, n2))
    for i in nb.prange(n0):
        for j in range(n1):
            for k in range(n2):
                M[i, j, k] = min_area_u(ax0[i], ax1[j], ax2[k], r_max, d, gamma_f, gamma_b)
    best = -np.inf
    bi = bj = bk = 0
    for i in range(n0):
        for j in range(n1):
            for k in range(n2):
                if M[i, j, k] > best:
                    best = M[i, j, k]
                    bi, bj, bk = i, j, k
    return best, bi, bj, bk


@nb.njit(cache=True)
def _neg(x, r_max, d, gamma_f, gamma_b):
    return -min_area_u(_clip(x[0], 0.0, 1.0), _clip(x[1], 0.0, 1.0), _clip(x[2], 0.0, 1.0),
                       r_max, d, gamma_f, gamma_b)


@nb.njit(cache=True)
def _sort(sim, fsim):
    # stable insertion sort of the vertices by value (numpy's argsort on few elements)
    n = fsim.shape[0]
    for a in range(1, n):
        b = a
        while b > 0 and fsim[b] < fsim[b - 1]:
            fsim[b], fsim[b - 1] = fsim[b - 1], fsim[b]
            for t in range(sim.shape[1]):
                sim[b, t], sim[b - 1, t] = sim[b - 1, t], sim[b, t]
            b -= 1


@nb.njit(cache=True)
def nelder_mead(sim, r_max, d, gamma_f, gamma_b, xatol, fatol, maxiter):
    """Minimise −min_area_u from the simplex ``sim`` (N + 1, N) as scipy's Nelder–Mead does.

    Returns the best vertex (unclipped), its value and the number of evaluations.
    """
    sim = sim.copy()
    N = sim.shape[1]
    fsim = np.empty(N + 1)
    nfev = 0
    for k in range(N + 1):
        fsim[k] = _neg(sim[k], r_max, d, gamma_f, gamma_b)
        nfev += 1
    _sort(sim, fsim)
    xbar = np.empty(N)
    xr = np.empty(N)
    xe = np.empty(N)
    xc = np.empty(N)
    it = 1
    while it < maxiter:
        dx = 0.0
        df = 0.0
        for j in range(1, N + 1):
            for t in range(N):
                dx = max(dx, abs(sim[j, t] - sim[0, t]))
            df = max(df, abs(fsim[0] - fsim[j]))
        if dx <= xatol and df <= fatol:
            break
        for t in range(N):
            acc = sim[0, t]
            for j in range(1, N):
                acc = acc + sim[j, t]
            xbar[t] = acc / N
            xr[t] = (1 + 1) * xbar[t] - 1 * sim[N, t]
        fxr = _neg(xr, r_max, d, gamma_f, gamma_b)
        nfev += 1
        if fxr < fsim[0]:
            for t in range(N):
                xe[t] = (1 + 2) * xbar[t] - 2 * sim[N, t]
            fxe = _neg(xe, r_max, d, gamma_f, gamma_b)
            nfev += 1
            if fxe < fxr:
                sim[N, :] = xe
                fsim[N] = fxe
            else:
                sim[N, :] = xr
                fsim[N] = fxr
        elif fxr < fsim[N - 1]:
            sim[N, :] = xr
            fsim[N] = fxr
        else:
            shrink = False
            if fxr < fsim[N]:
                for t in range(N):
                    xc[t] = (1 + 0.5 * 1) * xbar[t] - 0.5 * 1 * sim[N, t]
                fxc = _neg(xc, r_max, d, gamma_f, gamma_b)
                nfev += 1
                if fxc <= fxr:
                    sim[N, :] = xc
                    fsim[N] = fxc
                else:
                    shrink = True
            else:
                for t in range(N):
                    xc[t] = (1 - 0.5) * xbar[t] + 0.5 * sim[N, t]
                fxc = _neg(xc, r_max, d, gamma_f, gamma_b)
                nfev += 1
                if fxc < fsim[N]:
                    sim[N, :] = xc
                    fsim[N] = fxc
                else:
                    shrink = True
            if shrink:
                for j in range(1, N + 1):
                    for t in range(N):
                        sim[j, t] = sim[0, t] + 0.5 * (sim[j, t] - sim[0, t])
                    fsim[j] = _neg(sim[j], r_max, d, gamma_f, gamma_b)
                    nfev += 1
        it += 1
        _sort(sim, fsim)
    return sim[0].copy(), fsim[0], nfev
