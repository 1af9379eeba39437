"""numba kernels for joint hulls and CSG on the sparse grid (private; see carve.py).

A hull is described by a float64 parameter row (layout below; shared fields
written by ``carve.JointHull.params``, each type's own by ``joint.fill_params``).
``hull_sdf_point`` dispatches on the row's TYPE to the type's own hull
(``ball_hull_sdf_point`` here, the hinge's in ``_hinge_kernels``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._grid_kernels import B

# parameter row layout: fields shared by every joint type, then one block per type
(CX, CY, CZ, NX, NY, NZ, R, RP, H, ALPHA, BETA, D, RCUT, ZLO, ZTOP, RMAX,
 UX, UY, UZ, VX, VY, VZ, A0, B0, Z0, STEP, DZ) = range(27)
#: joint type code: 0 ball-and-socket, 1 hinge
TYPE = 27
#: joint frame [a, n, f] (§5.2 User-Intervention): a = hinge axis, f = theta 0
AX, AY, AZ, FX, FY, FZ = range(28, 34)
#: hinge block (owned by _hinge_kernels): HINGE0 .. HINGE0 + 19
HINGE0 = 34
#: ball-and-socket extensions (elliptical opening etc.): BALLX0 .. BALLX0 + 11
BALLX0 = 54
#: friction bumps: count, radius r_b, then up to MAX_BUMPS centres (world x, y, z)
NBUMP = 66
RBUMP = 67
BUMP0 = 68
MAX_BUMPS = 16
NPARAM = BUMP0 + 3 * MAX_BUMPS
TYPE_BALL = 0.0
TYPE_HINGE = 1.0


@nb.njit(cache=True, inline="always")
def zone_lookup(prm, zone, a, b, z):
    """Signed distance (mm) to the zone's side walls at local (a, b, z).

    Trilinear in the stack; outside the stack the value at the nearest stack
    point plus the distance to it (the stack is padded so that this is far).
    """
    K, M0, M1 = zone.shape
    fk = (z - prm[Z0]) / prm[DZ]
    fi = (a - prm[A0]) / prm[STEP]
    fj = (b - prm[B0]) / prm[STEP]
    ek = max(0.0, -fk, fk - (K - 1)) * prm[DZ]
    ei = max(0.0, -fi, fi - (M0 - 1)) * prm[STEP]
    ej = max(0.0, -fj, fj - (M1 - 1)) * prm[STEP]
    fk = min(max(fk, 0.0), K - 1.0)
    fi = min(max(fi, 0.0), M0 - 1.0)
    fj = min(max(fj, 0.0), M1 - 1.0)
    k0 = min(int(fk), K - 2) if K > 1 else 0
    i0 = min(int(fi), M0 - 2)
    j0 = min(int(fj), M1 - 2)
    tk = fk - k0
    ti = fi - i0
    tj = fj - j0
    acc = 0.0
    for dk in range(2):
        wk = tk if dk == 1 else 1.0 - tk
        kk = min(k0 + dk, K - 1)
        for di in range(2):
            wi = ti if di == 1 else 1.0 - ti
            for dj in range(2):
                wj = tj if dj == 1 else 1.0 - tj
                acc += wk * wi * wj * zone[kk, i0 + di, j0 + dj]
    return acc + math.sqrt(ek * ek + ei * ei + ej * ej)


@nb.njit(cache=True, inline="always")
def cone_sdf(rho, z, theta):
    """Signed distance to the solid cone {angle from +z <= theta}, apex at 0, theta < 90°."""
    st = math.sin(theta)
    ct = math.cos(theta)
    t = rho * st + z * ct
    if t < 0.0:
        return math.sqrt(rho * rho + z * z)
    return rho * ct - z * st


@nb.njit(cache=True)
def hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the joint hull (the removed volume), negative inside; by type."""
    return ball_hull_sdf_point(prm, zone, x, y, z)


@nb.njit(cache=True)
def ball_hull_sdf_point(prm, zone, x, y, z):
    """Signed distance to the removed volume (the joint hull) of a ball-and-socket.

    Negative inside the hull. See carve.py for the regions.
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
    alpha = prm[ALPHA]
    beta = prm[BETA]
    d = prm[D]
    # parent keeps {z <= h} minus cavity S(c, r) minus opening cone K(alpha + beta)
    cav = min(rr - r, cone_sdf(rho, zz, alpha + beta))
    pk = max(zz - h, -cav)
    # child keeps ball S(c, r') u (K(alpha) eroded by d) u T
    zt0 = (h + d) / math.cos(beta)
    ck = min(rr - rp, cone_sdf(rho, zz, alpha) + d)
    ck = min(ck, cone_sdf(rho, zz - zt0, 0.5 * math.pi - beta))
    a = qx * prm[UX] + qy * prm[UY] + qz * prm[UZ]
    b = qx * prm[VX] + qy * prm[VY] + qz * prm[VZ]
    side = zone_lookup(prm, zone, a, b, zz)
    zn = max(side, max(prm[ZLO] - zz, zz - prm[ZTOP]))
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
    """bricks[s] = max(bricks[s], -hull) voxel by voxel, clamped to [-band, band]."""
    for q in nb.prange(slots.shape[0]):
        s = slots[q]
        for i in range(B):
            x = lo_world[q, 0] + i * voxel
            for j in range(B):
                y = lo_world[q, 1] + j * voxel
                for k in range(B):
                    zc = lo_world[q, 2] + k * voxel
                    v = -hull_sdf_point(prm, zone, x, y, zc)
                    if v > band:
                        v = band
                    if v > bricks[s, i, j, k]:
                        bricks[s, i, j, k] = v
