"""numba kernels behind :func:`sdfjoint.joints.ball.optimize_ball_socket` (private).

The critical areas (A1, A2, A3) of a ball-and-socket at one (r, h) (§5.2,
eq. 4-6; definitions in :mod:`sdfjoint.joints.ball`, whose vectorised
``ball_socket_areas`` these follow operation by operation), their minimum on
the normalised square (u, v), the 32×32 grid search, and Nelder–Mead on
−min A_i, written as scipy's ``_minimize_neldermead`` (non-adaptive: ρ = 1,
χ = 2, ψ = ½, σ = ½; stable order of the simplex; convergence on xatol and
fatol) so that a call here walks the simplex scipy would.

An elliptical range is passed as its γ table (``joints._gamma_table``: γ on
``N_THETA`` azimuths for neck angles α in [0, 90°]); ``tab`` of shape (1, 1)
means a constant range of half-angle ``phi``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_HALF_PI = 0.5 * math.pi


@nb.njit(cache=True)
def neck_radius(r, h, d, beta):
    """ρ* of A3 (``joints._neck_radius`` for one r, h)."""
    rp = r - d
    alpha = math.acos(min(max(h / r, -1.0), 1.0))
    zt = (h + d) / math.cos(beta)
    ta = math.tan(alpha)
    c0 = d / math.cos(alpha)
    A = 1.0 + ta * ta
    Bq = -2.0 * ta * c0
    C = c0 * c0 - rp * rp
    disc = max(Bq * Bq - 4 * A * C, 0.0)
    z_star = (-Bq + math.sqrt(disc)) / (2 * A)
    z_star = min(max(z_star, 0.0), rp)
    rho_cross = math.sqrt(max(rp * rp - z_star * z_star, 0.0))
    rho_cross = max(rho_cross, z_star * ta - c0)
    if beta > 0:
        rho_cross = max(rho_cross, (z_star - zt) / math.tan(beta))
    if rp * ta - c0 <= 0:
        return 0.0
    return rho_cross


@nb.njit(cache=True)
def areas(r, h, r_max, d, phi, tab, dalpha):
    """(A1, A2, A3) mm² at (r, h); NaN where eq. 4's constraints fail."""
    nan = np.nan
    rp = r - d
    s = math.sqrt(max(r * r - rp * rp, 0.0))
    if not ((r < r_max) and (r > d) and (h < rp) and (h > s)):
        return nan, nan, nan
    alpha = math.acos(min(max(h / r, -1.0), 1.0))
    ring = 0.5 * (r_max * r_max - r * r)
    if tab.shape[1] == 1:
        g = alpha + phi
        if g >= _HALF_PI:
            a1 = 0.0
            top = -1.0
        else:
            a1 = 2 * math.pi * ring
            top = min(h, rp / math.tan(g))
        a2 = 2.0 * math.pi * rp * max(0.0, top - s)
    else:
        n = tab.shape[1]
        dth = 2 * math.pi / n
        f = min(max(alpha / dalpha, 0.0), tab.shape[0] - 1.000001)
        j = int(f)
        w = f - j
        # |{θ : γ(θ) >= 90°}| with γ linear between samples, and the lip's integral
        both = 0
        frac = 0.0
        acc = 0.0
        g0 = tab[j, 0] * (1 - w) + tab[j + 1, 0] * w
        gk = g0
        for k in range(n):
            gn = g0 if k == n - 1 else tab[j, k + 1] * (1 - w) + tab[j + 1, k + 1] * w
            e0 = gk - _HALF_PI
            e1 = gn - _HALF_PI
            if e0 >= 0 and e1 >= 0:
                both += 1
            elif (e0 >= 0) != (e1 >= 0):
                pos = e0 if e0 >= 0 else e1
                frac += abs(pos) / max(abs(e0) + abs(e1), 1e-300)
            cot = math.cos(gk) / max(math.sin(gk), 1e-300)
            acc += max(0.0, min(h, rp * cot) - s)
            gk = gn
        W = dth * (both + frac)
        a1 = ring * (2 * math.pi - W)
        a2 = rp * dth * acc
    a3 = math.pi * neck_radius(r, h, d, phi) ** 2
    return a1, a2, a3


@nb.njit(cache=True)
def uv_to_rh(u, v, r_max, d):
    """(r, h) of the normalised coordinates (``joints._uv_to_rh``)."""
    r = d + u * (r_max - d)
    rp = r - d
    s = math.sqrt(max(r * r - rp * rp, 0.0))
    return r, s + v * (rp - s)


@nb.njit(cache=True)
def min_area_uv(u, v, r_max, d, phi, tab, dalpha):
    """min(A1, A2, A3) at (u, v) clipped to [0, 1]², 0 where infeasible."""
    r, h = uv_to_rh(min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0), r_max, d)
    a1, a2, a3 = areas(r, h, r_max, d, phi, tab, dalpha)
    m = _fmin(_fmin(a1, a2), a3)
    return 0.0 if math.isnan(m) else m


@nb.njit(cache=True, inline="always")
def _fmin(a, b):
    """np.fmin: the smaller, ignoring a NaN."""
    if math.isnan(a):
        return b
    if math.isnan(b):
        return a
    return a if a <= b else b


@nb.njit(cache=True)
def grid_search(n, r_max, d, phi, tab, dalpha):
    """Best of the n×n cell centres ((i + ½)/n, (k + ½)/n): (min area, u, v), first maximum."""
    best = -np.inf
    bu = 0.0
    bv = 0.0
    for i in range(n):
        u = (i + 0.5) / n
        for k in range(n):
            v = (k + 0.5) / n
            m = min_area_uv(u, v, r_max, d, phi, tab, dalpha)
            if m > best:
                best = m
                bu = u
                bv = v
    return best, bu, bv


@nb.njit(cache=True, inline="always")
def _sort3(sim, fsim):
    # stable insertion sort of the 3 vertices by value (numpy's argsort on 3 elements)
    for a in range(1, 3):
        b = a
        while b > 0 and fsim[b] < fsim[b - 1]:
            fsim[b], fsim[b - 1] = fsim[b - 1], fsim[b]
            for t in range(2):
                sim[b, t], sim[b - 1, t] = sim[b - 1, t], sim[b, t]
            b -= 1


@nb.njit(cache=True)
def nelder_mead(sim, r_max, d, phi, tab, dalpha, xatol, fatol, maxiter):
    """Minimise −min_area_uv from the simplex ``sim`` (3, 2) as scipy's Nelder–Mead does.

    Returns the best vertex (u, v), unclipped, and the number of evaluations.
    """
    sim = sim.copy()
    fsim = np.empty(3)
    nfev = 0
    for k in range(3):
        fsim[k] = -min_area_uv(sim[k, 0], sim[k, 1], r_max, d, phi, tab, dalpha)
        nfev += 1
    _sort3(sim, fsim)
    xbar = np.empty(2)
    xr = np.empty(2)
    xe = np.empty(2)
    xc = np.empty(2)
    it = 1
    while it < maxiter:
        dx = 0.0
        df = 0.0
        for j in range(1, 3):
            for t in range(2):
                dx = max(dx, abs(sim[j, t] - sim[0, t]))
            df = max(df, abs(fsim[0] - fsim[j]))
        if dx <= xatol and df <= fatol:
            break
        for t in range(2):
            xbar[t] = (sim[0, t] + sim[1, t]) / 2
            xr[t] = (1 + 1) * xbar[t] - 1 * sim[2, t]
        fxr = -min_area_uv(xr[0], xr[1], r_max, d, phi, tab, dalpha)
        nfev += 1
        if fxr < fsim[0]:
            for t in range(2):
                xe[t] = (1 + 2) * xbar[t] - 2 * sim[2, t]
            fxe = -min_area_uv(xe[0], xe[1], r_max, d, phi, tab, dalpha)
            nfev += 1
            if fxe < fxr:
                sim[2, 0], sim[2, 1], fsim[2] = xe[0], xe[1], fxe
            else:
                sim[2, 0], sim[2, 1], fsim[2] = xr[0], xr[1], fxr
        elif fxr < fsim[1]:
            sim[2, 0], sim[2, 1], fsim[2] = xr[0], xr[1], fxr
        else:
            shrink = False
            if fxr < fsim[2]:
                for t in range(2):
                    xc[t] = (1 + 0.5 * 1) * xbar[t] - 0.5 * 1 * sim[2, t]
                fxc = -min_area_uv(xc[0], xc[1], r_max, d, phi, tab, dalpha)
                nfev += 1
                if fxc <= fxr:
                    sim[2, 0], sim[2, 1], fsim[2] = xc[0], xc[1], fxc
                else:
                    shrink = True
            else:
                for t in range(2):
                    xc[t] = (1 - 0.5) * xbar[t] + 0.5 * sim[2, t]
                fxc = -min_area_uv(xc[0], xc[1], r_max, d, phi, tab, dalpha)
                nfev += 1
                if fxc < fsim[2]:
                    sim[2, 0], sim[2, 1], fsim[2] = xc[0], xc[1], fxc
                else:
                    shrink = True
            if shrink:
                for j in range(1, 3):
                    for t in range(2):
                        sim[j, t] = sim[0, t] + 0.5 * (sim[j, t] - sim[0, t])
                    fsim[j] = -min_area_uv(sim[j, 0], sim[j, 1], r_max, d, phi, tab, dalpha)
                    nfev += 1
        it += 1
        _sort3(sim, fsim)
    return sim[0, 0], sim[0, 1], nfev
