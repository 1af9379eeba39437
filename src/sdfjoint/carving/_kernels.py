"""numba kernels for joint hulls and CSG on the sparse grid (private; see hulls.py).

A hull is described by a float64 parameter row (layout in
:mod:`sdfjoint.joints._row`; shared fields written by ``hulls.JointHull.params``,
each type's own by its ``fill_params``). ``hull_sdf_point`` dispatches on the
row's KERNEL to the type's own hull (``ball_hull_sdf_point`` here, the hinges'
in ``_hinge_kernels``, or a hull sampled on the zone's lattice for a type with
no compiled one, ``sampled_hull_sdf_point``), then applies the friction bumps
of any type (``bumps_sdf``, §5.3). A ball-and-socket's
elliptical range (BALLX0 block) replaces the opening cone K(α + β) by
Ω ⊕ α (``elliptic_opening_sdf``; geometry in :mod:`sdfjoint.joints.ball`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..grid._kernels import B
from . import _hinge_kernels as _hk
from ._zone_kernels import zone_lookup

from ..joints._row import (ALPHA, AX, AY, AZ, BETA, BUMP0, BX_CA, BX_CAB, BX_CTB, BX_ELLIPTIC, BX_EXACT,
                          BX_PHIA, BX_PHIB, BX_PHIMIN, BX_SA, BX_SAB, BX_STB, CX, CY, CZ, D, FX, FY, FZ, H,
                          KERNEL, NBUMP, NX, NY, NZ, R, RBUMP, RMAX, RP, UX, UY, UZ, VX, VY, VZ, ZK, ZLO, ZTOP,
                          frame_coord)
from ..joints.registry import KERNEL_BALL, KERNEL_DEEP_HINGE, KERNEL_HINGE, KERNEL_SAMPLED


@nb.njit(cache=True, inline="always")
def cone_sdf(rho, z, st, ct):
    """Signed distance to the solid cone {angle from +z <= theta}, apex at 0, theta < 90°.

    ``st``, ``ct``: sin theta, cos theta.
    """
    t = rho * st + z * ct
    if t < 0.0:
        return math.sqrt(rho * rho + z * z)
    return rho * ct - z * st




@nb.njit(cache=True)
def hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the joint hull (the removed volume), negative inside; by type.

    The type's own hull H, then the friction bumps (generic, :func:`bumps_sdf`).
    """
    hs = type_hull_sdf_point(prm, zone, x, y, z)
    if prm[NBUMP] > 0.5:
        hs = bumps_sdf(prm, hs, x, y, z)
    return hs


@nb.njit(cache=True, inline="always")
def type_hull_sdf_point(prm, zone, x, y, z):
    """The joint type's own hull H (no friction bumps), negative inside."""
    if prm[KERNEL] == KERNEL_HINGE:
        return _hk.hinge_hull_sdf_point(prm, zone, x, y, z)
    if prm[KERNEL] == KERNEL_DEEP_HINGE:
        return _hk.deep_hinge_hull_sdf_point(prm, zone, x, y, z)
    if prm[KERNEL] == KERNEL_SAMPLED:
        return sampled_hull_sdf_point(prm, zone, x, y, z)
    return ball_hull_sdf_point(prm, zone, x, y, z)


@nb.njit(cache=True)
def sampled_hull_sdf_point(prm, zone, x, y, z):
    """A hull sampled on the zone's lattice (layers ZK .. 2 ZK − 1 of ``zone``) within the zone.

    ``max(zone, slab, H_type)``: the type's own hull (``Joint.local_hull_sdf``)
    read back trilinearly, cut to the zone as the compiled hulls are.
    """
    zz = frame_coord(prm, x, y, z, NX)
    a = frame_coord(prm, x, y, z, UX)
    b = frame_coord(prm, x, y, z, VX)
    side = zone_lookup(prm, zone, a, b, zz, 0)
    own = zone_lookup(prm, zone, a, b, zz, int(prm[ZK]))
    return max(max(side, max(prm[ZLO] - zz, zz - prm[ZTOP])), own)


@nb.njit(cache=True, inline="always")
def bumps_reach(prm, x, y, z, margin):
    """True when some friction bump's dimple comes within ``margin`` of (x, y, z).

    Farther than that from every dimple B(b_i, r_b + d), :func:`bumps_sdf`
    changes the hull only where it is beyond ±margin anyway (its dimple and
    bump terms then both exceed margin), so a value clamped to the band
    ``margin`` is the same without them.
    """
    reach = prm[RBUMP] + prm[D] + margin
    for i in range(int(prm[NBUMP] + 0.5)):
        ex = x - prm[BUMP0 + 3 * i]
        ey = y - prm[BUMP0 + 3 * i + 1]
        ez = z - prm[BUMP0 + 3 * i + 2]
        if ex * ex + ey * ey + ez * ez <= reach * reach:
            return True
    return False


@nb.njit(cache=True, inline="always")
def bumps_sdf(prm, hs, x, y, z):
    """Friction bumps (§5.3) applied to a hull's signed distance hs: H' = (H ∪ dimples) \\ bumps.

    Bump i is the sphere B(b_i, r_b) (kept: it stays on the positive part); its
    dimple B(b_i, r_b + d) is cut from the negative part only: the part of it
    outside the sphere S(c, |b_i − c|) through the bump's centre, so that the
    positive part around the bump (inside that sphere: the ball, or a hinge's
    pin/toroid at its outermost points) keeps its material and the bump stays
    attached. Gap bump–socket: d.
    """
    rb = prm[RBUMP]
    rd = rb + prm[D]
    qx = x - prm[CX]
    qy = y - prm[CY]
    qz = z - prm[CZ]
    rx = math.sqrt(qx * qx + qy * qy + qz * qz)
    dim = 1e30
    bump = 1e30
    for i in range(int(prm[NBUMP] + 0.5)):
        bx = prm[BUMP0 + 3 * i] - prm[CX]
        by = prm[BUMP0 + 3 * i + 1] - prm[CY]
        bz = prm[BUMP0 + 3 * i + 2] - prm[CZ]
        ex = qx - bx
        ey = qy - by
        ez = qz - bz
        dist = math.sqrt(ex * ex + ey * ey + ez * ez)
        rc = math.sqrt(bx * bx + by * by + bz * bz)
        dim = min(dim, max(dist - rd, rc - rx))
        bump = min(bump, dist - rb)
    return max(min(hs, dim), -bump)


@nb.njit(cache=True, inline="always")
def _ellipse_phi(pa, pb, th):
    c = math.cos(th)
    s = math.sin(th)
    den = math.sqrt((pa * c) ** 2 + (pb * s) ** 2)
    if den <= 0.0:
        return 0.0
    return pa * pb / den


@nb.njit(cache=True, inline="always")
def _boundary_dot(ux, uy, uz, pa, pb, th):
    """u · b(θ), b(θ) the range's boundary direction at azimuth θ (local x=f, y=a, z=n)."""
    ph = _ellipse_phi(pa, pb, th)
    sp = math.sin(ph)
    return sp * (math.cos(th) * ux + math.sin(th) * uy) + math.cos(ph) * uz


@nb.njit(cache=True)
def elliptic_opening_sdf(prm, lx, ly, lz, rr):
    """Signed distance to the elliptical opening Ω ⊕ α (a union of cones at c), negative inside.

    (lx, ly, lz) is the point in the local frame (x=f, y=a, z=n), rr its distance
    from c. With σ the signed angle from its direction to Ω (max of u·b(θ) over
    the boundary: 32 samples then golden-section search; unimodal outside a
    convex Ω), the union of the neck cones K_m(α), m ∈ Ω, is at distance
    R sin(σ − α) (R beyond 90°). σ is bracketed by the tilt minus φmax / φmin;
    when that bound is already EXACT_WITHIN (mm) from the surface it is returned.
    """
    pa = prm[BX_PHIA]
    pb = prm[BX_PHIB]
    alpha = prm[ALPHA]
    phimax = prm[BETA]
    phimin = prm[BX_PHIMIN]
    far = prm[BX_EXACT]
    if rr < 1e-12:
        return 0.0
    ux = lx / rr
    uy = ly / rr
    uz = lz / rr
    tilt = math.acos(min(1.0, max(-1.0, uz)))
    lo = _angle_sdf(rr, tilt - phimax - alpha)
    if lo >= far:
        return lo
    hi = _angle_sdf(rr, tilt - phimin - alpha)
    if hi <= -far:
        return hi
    n = 32
    best = -2.0
    bt = 0.0
    for k in range(n):
        th = 2.0 * math.pi * k / n
        dd = _boundary_dot(ux, uy, uz, pa, pb, th)
        if dd > best:
            best = dd
            bt = th
    a = bt - 2.0 * math.pi / n
    b = bt + 2.0 * math.pi / n
    g = 0.3819660112501051
    x1 = a + g * (b - a)
    x2 = b - g * (b - a)
    f1 = _boundary_dot(ux, uy, uz, pa, pb, x1)
    f2 = _boundary_dot(ux, uy, uz, pa, pb, x2)
    for _ in range(24):
        if f1 > f2:
            b = x2
            x2 = x1
            f2 = f1
            x1 = a + g * (b - a)
            f1 = _boundary_dot(ux, uy, uz, pa, pb, x1)
        else:
            a = x1
            x1 = x2
            f1 = f2
            x2 = b - g * (b - a)
            f2 = _boundary_dot(ux, uy, uz, pa, pb, x2)
    best = max(best, f1, f2)
    ang = math.acos(min(1.0, max(-1.0, best)))
    if tilt <= _ellipse_phi(pa, pb, math.atan2(uy, ux)):
        ang = -ang
    return _angle_sdf(rr, ang - alpha)


@nb.njit(cache=True, inline="always")
def _angle_sdf(rr, x):
    """Signed distance from a point at distance rr from a cone's apex, at angle x outside it."""
    if x >= 0.5 * math.pi:
        return rr
    if x <= -0.5 * math.pi:
        return -rr
    return rr * math.sin(x)


@nb.njit(cache=True)
def ball_hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the removed volume (the joint hull) of a ball-and-socket.

    Negative inside the hull. See hulls.py for the regions.
    """
    return ball_hull_sdf_above(prm, zone, x, y, z, -np.inf)


@nb.njit(cache=True, inline="always")
def ball_hull_sdf_above(prm, zone, x, y, z, t):
    """:func:`ball_hull_sdf_point` where ``-H > t`` may hold; elsewhere a value
    ``H'`` with ``-H' <= t`` (the zone is not read there).

    ``H = max(zone, -pk, -ck)``, so ``-H <= min(pk, ck, -slab)`` with the
    zone's z slab ``slab <= zone``: when that bound is at most ``t`` the
    carve's ``max(F, -H)`` with ``F >= t`` cannot change, and the zone's
    trilinear look-up is skipped. With ``t = -inf`` it is ``H`` everywhere.
    """
    qx = x - prm[CX]
    qy = y - prm[CY]
    qz = z - prm[CZ]
    zz = qx * prm[NX] + qy * prm[NY] + qz * prm[NZ]
    px = qx - zz * prm[NX]
    py = qy - zz * prm[NY]
    pz = qz - zz * prm[NZ]
    rho = math.sqrt(px * px + py * py + pz * pz)
    rr = math.sqrt(qx * qx + qy * qy + qz * qz)
    r = prm[R]
    rp = prm[RP]
    h = prm[H]
    beta = prm[BETA]
    d = prm[D]
    # parent keeps {z <= h} minus cavity S(c, r) minus the opening: the cone
    # K(alpha + beta) for a constant range, Omega (+) alpha for an elliptical one
    if prm[BX_ELLIPTIC] > 0.5:
        lx = qx * prm[FX] + qy * prm[FY] + qz * prm[FZ]
        ly = qx * prm[AX] + qy * prm[AY] + qz * prm[AZ]
        opening = elliptic_opening_sdf(prm, lx, ly, zz, rr)
    else:
        opening = cone_sdf(rho, zz, prm[BX_SAB], prm[BX_CAB])
    cav = min(rr - r, opening)
    pk = max(zz - h, -cav)
    # child keeps ball S(c, r') u (K(alpha) eroded by d) u T
    zt0 = (h + d) / math.cos(beta)
    ck = min(rr - rp, cone_sdf(rho, zz, prm[BX_SA], prm[BX_CA]) + d)
    ck = min(ck, cone_sdf(rho, zz - zt0, prm[BX_STB], prm[BX_CTB]))
    slab = max(prm[ZLO] - zz, zz - prm[ZTOP])
    if min(min(pk, ck), -slab) <= t:
        return max(slab, max(-pk, -ck))
    a = qx * prm[UX] + qy * prm[UY] + qz * prm[UZ]
    b = qx * prm[VX] + qy * prm[VY] + qz * prm[VZ]
    side = zone_lookup(prm, zone, a, b, zz, 0)
    zn = max(side, slab)
    return max(zn, max(-pk, -ck))


@nb.njit(cache=True)
def joint_volume_sdf_point(prm, zone, x, y, z):
    """Hull united with the inscribed sphere S(c, r_max): the volume a joint needs (§5.4)."""
    hs = hull_sdf_point(prm, zone, x, y, z)
    qx = x - prm[CX]
    qy = y - prm[CY]
    qz = z - prm[CZ]
    return min(hs, math.sqrt(qx * qx + qy * qy + qz * qz) - prm[RMAX])


@nb.njit(cache=True, parallel=True)
def hull_sdf_points(prm, zone, pts, out):
    for i in nb.prange(pts.shape[0]):
        out[i] = hull_sdf_point(prm, zone, pts[i, 0], pts[i, 1], pts[i, 2])


@nb.njit(cache=True, parallel=True)
def joint_volume_sdf_points(prm, zone, pts, out):
    for i in nb.prange(pts.shape[0]):
        out[i] = joint_volume_sdf_point(prm, zone, pts[i, 0], pts[i, 1], pts[i, 2])


@nb.njit(cache=True, parallel=True)
def carve_bricks(bricks, slots, lo_world, voxel, band, prm, zone):
    """bricks[s] = max(bricks[s], -hull) voxel by voxel, clamped to [-band, band].

    Bricks farther than the band from every friction bump's dimple skip the
    bumps (:func:`bumps_reach`: the clamped result is the same). Voxels already
    at +band are left alone, and a ball joint's zone is read only where the
    rest of its hull could still raise the value (:func:`ball_hull_sdf_above`).
    """
    half_diag = 0.5 * math.sqrt(3.0) * (B - 1) * voxel
    ball = prm[KERNEL] == KERNEL_BALL
    for q in nb.prange(slots.shape[0]):
        s = slots[q]
        cx = lo_world[q, 0] + 0.5 * (B - 1) * voxel
        cy = lo_world[q, 1] + 0.5 * (B - 1) * voxel
        cz = lo_world[q, 2] + 0.5 * (B - 1) * voxel
        with_bumps = prm[NBUMP] > 0.5 and bumps_reach(prm, cx, cy, cz, band + half_diag)
        for i in range(B):
            x = lo_world[q, 0] + i * voxel
            for j in range(B):
                y = lo_world[q, 1] + j * voxel
                for k in range(B):
                    zc = lo_world[q, 2] + k * voxel
                    cur = bricks[s, i, j, k]
                    if cur >= band:
                        continue  # the clamped -H is at most band: no change
                    if with_bumps:
                        v = -hull_sdf_point(prm, zone, x, y, zc)
                    elif ball:
                        v = -ball_hull_sdf_above(prm, zone, x, y, zc, cur)
                    else:
                        v = -type_hull_sdf_point(prm, zone, x, y, zc)
                    if v > band:
                        v = band
                    if v > cur:
                        bricks[s, i, j, k] = v
