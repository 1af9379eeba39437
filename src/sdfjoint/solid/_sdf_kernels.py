"""numba kernels of the narrow-band distance (private; see :mod:`sdfjoint.solid.fabrication`).

Everything here works in *voxel units* (triangle vertices ``(v - origin) / voxel``).
Pass 1 marks the bricks whose voxel centres may lie within the band of a
triangle (separating-axis test against the brick dilated by the band) and
lists the (brick, triangle) pairs; pass 2 computes exact point-triangle
distances for the voxels in the slab within the band of each triangle's plane.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._classify_kernels import _separates_listed
from ..grid._kernels import B, brick_origin
from ..mesh._winding_kernels import clip_range, extent
from ..mesh.query import closest_point_triangle, cross, edge_cross


# --------------------------------------------------------------------------- #
# pass 1: bricks within band of a triangle (triangle / dilated box overlap)
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _axis_test(p0, p1, p2, r):
    mn = min(p0, min(p1, p2))
    mx = max(p0, max(p1, p2))
    return not (mn > r or mx < -r)


@nb.njit(cache=True)
def tri_box_overlap(tv, f, cx, cy, cz, hx, hy, hz):
    """Separating-axis test of triangle f against the box centre c, half-size h.

    Akenine-Moeller's 13 axes (3 box normals, the triangle normal, 9 edge
    cross products); boundary contact counts as overlap.
    """
    v0x = tv[f, 0, 0] - cx
    v0y = tv[f, 0, 1] - cy
    v0z = tv[f, 0, 2] - cz
    v1x = tv[f, 1, 0] - cx
    v1y = tv[f, 1, 1] - cy
    v1z = tv[f, 1, 2] - cz
    v2x = tv[f, 2, 0] - cx
    v2y = tv[f, 2, 1] - cy
    v2z = tv[f, 2, 2] - cz
    # box axes
    if not _axis_test(v0x, v1x, v2x, hx):
        return False
    if not _axis_test(v0y, v1y, v2y, hy):
        return False
    if not _axis_test(v0z, v1z, v2z, hz):
        return False
    e0x = v1x - v0x
    e0y = v1y - v0y
    e0z = v1z - v0z
    e1x = v2x - v1x
    e1y = v2y - v1y
    e1z = v2z - v1z
    e2x = v0x - v2x
    e2y = v0y - v2y
    e2z = v0z - v2z
    # plane
    nx, ny, nz = cross(e0x, e0y, e0z, e1x, e1y, e1z)
    d = nx * v0x + ny * v0y + nz * v0z
    r = hx * abs(nx) + hy * abs(ny) + hz * abs(nz)
    if abs(d) > r:
        return False
    # 9 edge axes: a = e_i x unit_j
    for i in range(3):
        if i == 0:
            ex, ey, ez = e0x, e0y, e0z
        elif i == 1:
            ex, ey, ez = e1x, e1y, e1z
        else:
            ex, ey, ez = e2x, e2y, e2z
        # x-axis cross e: (0, -ez, ey)
        p0 = -ez * v0y + ey * v0z
        p1 = -ez * v1y + ey * v1z
        p2 = -ez * v2y + ey * v2z
        r = hy * abs(ez) + hz * abs(ey)
        if not _axis_test(p0, p1, p2, r):
            return False
        # y-axis cross e: (ez, 0, -ex)
        p0 = ez * v0x - ex * v0z
        p1 = ez * v1x - ex * v1z
        p2 = ez * v2x - ex * v2z
        r = hx * abs(ez) + hz * abs(ex)
        if not _axis_test(p0, p1, p2, r):
            return False
        # z-axis cross e: (-ey, ex, 0)
        p0 = -ey * v0x + ex * v0y
        p1 = -ey * v1x + ex * v1y
        p2 = -ey * v2x + ex * v2y
        r = hx * abs(ey) + hy * abs(ex)
        if not _axis_test(p0, p1, p2, r):
            return False
    return True


@nb.njit(cache=True, inline="always")
def _brick_range(tv, f, d, band, nbr_d):
    mn, mx = extent(tv, f, d)
    return clip_range(int(np.floor((mn - band) / B)), int(np.floor((mx + band) / B)), nbr_d)


@nb.njit(cache=True, parallel=True)
def mark_bricks(tv, tris, band, mark, counts):
    """Pass 1: mark every brick whose voxel centres may lie within ``band`` of a
    triangle (box of its voxel centres dilated by ``band`` overlaps it); count
    the (brick, triangle) pairs of each triangle."""
    nb0, nb1, nb2 = mark.shape
    h = 0.5 * (B - 1) + band
    for q in nb.prange(tris.shape[0]):
        f = tris[q]
        a0, a1 = _brick_range(tv, f, 0, band, nb0)
        b0, b1 = _brick_range(tv, f, 1, band, nb1)
        c0, c1 = _brick_range(tv, f, 2, band, nb2)
        n = 0
        for a in range(a0, a1 + 1):
            for b in range(b0, b1 + 1):
                for c in range(c0, c1 + 1):
                    if tri_box_overlap(tv, f, a * B + 0.5 * (B - 1), b * B + 0.5 * (B - 1),
                                       c * B + 0.5 * (B - 1), h, h, h):
                        mark[a, b, c] = 1
                        n += 1
        counts[q] = n


@nb.njit(cache=True, parallel=True)
def fill_pairs(tv, tris, band, index, toff, pair_slot, pair_tri):
    """Pass 1b: write the (slot, triangle) pairs counted by :func:`mark_bricks`."""
    nb0, nb1, nb2 = index.shape
    h = 0.5 * (B - 1) + band
    for q in nb.prange(tris.shape[0]):
        f = tris[q]
        a0, a1 = _brick_range(tv, f, 0, band, nb0)
        b0, b1 = _brick_range(tv, f, 1, band, nb1)
        c0, c1 = _brick_range(tv, f, 2, band, nb2)
        k = toff[q]
        for a in range(a0, a1 + 1):
            for b in range(b0, b1 + 1):
                for c in range(c0, c1 + 1):
                    if tri_box_overlap(tv, f, a * B + 0.5 * (B - 1), b * B + 0.5 * (B - 1),
                                       c * B + 0.5 * (B - 1), h, h, h):
                        pair_slot[k] = index[a, b, c]
                        pair_tri[k] = f
                        k += 1


# --------------------------------------------------------------------------- #
# pass 2: exact unsigned distance in the band
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _edge_halfplane(pu, pw, qu, qw, orient, band):
    """Inward unit normal m of edge p->q (orient +1 for a counter-clockwise
    triangle) and c such that the edge's half-plane dilated by ``band`` is
    ``m . x >= c``."""
    du = qu - pu
    dw = qw - pw
    ln = np.sqrt(du * du + dw * dw)
    if ln == 0.0:
        return 0.0, 0.0, -np.inf
    mu = -dw * orient / ln
    mw = du * orient / ln
    return mu, mw, mu * pu + mw * pw - band


@nb.njit(cache=True, parallel=True)
def rasterise(bricks, coords, boff, btri, tv, band, voxel, cls, eps,
              tvw, h, nbs, clst, caoff, vcache):
    """Pass 2: per brick, min over its triangles of the exact point-triangle
    distance, for voxels in the slab ``|n . x - c| <= band`` of each triangle's
    plane (dominant normal axis as the slab axis); mm, clamped at ``band``.

    For triangles that cross another piece (``cls == 1``) a closest point only
    counts if it separates inside from outside of the mesh ``tvw``, i.e. if it
    is not buried (six-ray totals over the piece's candidates ``clst``,
    ``caoff`` from :func:`candidate_lists`); ``vcache[f, v]`` (0 unknown, 1
    separates, 2 buried) remembers the answer at vertex v of piece f.
    """
    band2 = band * band
    band_mm = np.float32(band * voxel)
    for s in nb.prange(coords.shape[0]):
        d2 = np.full((B, B, B), band2)
        base0, base1, base2 = brick_origin(coords, s)
        for k in range(boff[s], boff[s + 1]):
            f = btri[k]
            ax = tv[f, 0, 0]
            ay = tv[f, 0, 1]
            az = tv[f, 0, 2]
            bx = tv[f, 1, 0]
            by = tv[f, 1, 1]
            bz = tv[f, 1, 2]
            cx = tv[f, 2, 0]
            cy = tv[f, 2, 1]
            cz = tv[f, 2, 2]
            nx, ny, nz = edge_cross(ax, ay, az, bx, by, bz, cx, cy, cz)
            nn = np.sqrt(nx * nx + ny * ny + nz * nz)
            if nn == 0.0:
                continue
            # per-axis voxel ranges: triangle bbox dilated by band, within the brick
            lo0 = max(base0, int(np.ceil(min(ax, min(bx, cx)) - band)))
            hi0 = min(base0 + B - 1, int(np.floor(max(ax, max(bx, cx)) + band)))
            lo1 = max(base1, int(np.ceil(min(ay, min(by, cy)) - band)))
            hi1 = min(base1 + B - 1, int(np.floor(max(ay, max(by, cy)) + band)))
            lo2 = max(base2, int(np.ceil(min(az, min(bz, cz)) - band)))
            hi2 = min(base2 + B - 1, int(np.floor(max(az, max(bz, cz)) + band)))
            if lo0 > hi0 or lo1 > hi1 or lo2 > hi2:
                continue
            pc = nx * ax + ny * ay + nz * az
            check = cls[f] == 1
            gx3 = (ax + bx + cx) / 3.0
            gy3 = (ay + by + cy) / 3.0
            gz3 = (az + bz + cz) / 3.0
            # a small triangle lies in the ball B(g, rad): a voxel already nearer
            # than |p - g| - rad to another triangle cannot get nearer to this one
            rad = math.sqrt(max((ax - gx3) ** 2 + (ay - gy3) ** 2 + (az - gz3) ** 2,
                                (bx - gx3) ** 2 + (by - gy3) ** 2 + (bz - gz3) ** 2,
                                (cx - gx3) ** 2 + (cy - gy3) ** 2 + (cz - gz3) ** 2))
            ball = rad < band
            enx = nx * eps / nn
            eny = ny * eps / nn
            enz = nz * eps / nn
            anx = abs(nx)
            any_ = abs(ny)
            anz = abs(nz)
            if anx >= any_ and anx >= anz:
                dax = 0
            elif any_ >= anz:
                dax = 1
            else:
                dax = 2
            if dax == 0:
                lod, hid, lou, hiu, low, hiw = lo0, hi0, lo1, hi1, lo2, hi2
                nd, nu, nw = nx, ny, nz
            elif dax == 1:
                lod, hid, lou, hiu, low, hiw = lo1, hi1, lo2, hi2, lo0, hi0
                nd, nu, nw = ny, nz, nx
            else:
                lod, hid, lou, hiu, low, hiw = lo2, hi2, lo0, hi0, lo1, hi1
                nd, nu, nw = nz, nx, ny
            half = band * nn / abs(nd)
            # Rows are further restricted to the projected triangle dilated by
            # the band (projection on the (u, w) plane is 1-Lipschitz): three
            # offset edge half-planes m . x >= c per edge, m the inward normal.
            if dax == 0:
                pu0, pw0, pu1, pw1, pu2, pw2 = ay, az, by, bz, cy, cz
            elif dax == 1:
                pu0, pw0, pu1, pw1, pu2, pw2 = az, ax, bz, bx, cz, cx
            else:
                pu0, pw0, pu1, pw1, pu2, pw2 = ax, ay, bx, by, cx, cy
            orient = 1.0 if nd > 0.0 else -1.0
            m0u, m0w, c0 = _edge_halfplane(pu0, pw0, pu1, pw1, orient, band)
            m1u, m1w, c1 = _edge_halfplane(pu1, pw1, pu2, pw2, orient, band)
            m2u, m2w, c2 = _edge_halfplane(pu2, pw2, pu0, pw0, orient, band)
            for iu in range(lou, hiu + 1):
                wlo = float(low)
                whi = float(hiw)
                ok = True
                for e in range(3):
                    if e == 0:
                        mu, mw, ce = m0u, m0w, c0
                    elif e == 1:
                        mu, mw, ce = m1u, m1w, c1
                    else:
                        mu, mw, ce = m2u, m2w, c2
                    r = ce - mu * iu
                    if mw > 1e-12:
                        wlo = max(wlo, r / mw - 1e-7)
                    elif mw < -1e-12:
                        whi = min(whi, r / mw + 1e-7)
                    elif r > 1e-7:
                        ok = False
                if not ok:
                    continue
                iw0 = max(low, int(np.ceil(wlo)))
                iw1 = min(hiw, int(np.floor(whi)))
                for iw in range(iw0, iw1 + 1):
                    cen = (pc - nu * iu - nw * iw) / nd
                    i0 = max(lod, int(np.ceil(cen - half)))
                    i1 = min(hid, int(np.floor(cen + half)))
                    for idd in range(i0, i1 + 1):
                        if dax == 0:
                            gx, gy, gz = idd, iu, iw
                        elif dax == 1:
                            gx, gy, gz = iw, idd, iu
                        else:
                            gx, gy, gz = iu, iw, idd
                        px = float(gx)
                        py = float(gy)
                        pz = float(gz)
                        li = gx - base0
                        lj = gy - base1
                        lk = gz - base2
                        if ball:
                            # |p - q| >= |p - g| - rad > sqrt(d2) (with a 1e-9 margin
                            # over rounding): dd >= d2, no update
                            lb = math.sqrt((px - gx3) ** 2 + (py - gy3) ** 2 + (pz - gz3) ** 2) - rad
                            if lb > math.sqrt(d2[li, lj, lk]) + 1e-9:
                                continue
                        qx, qy, qz = closest_point_triangle(px, py, pz, ax, ay, az,
                                                            bx, by, bz, cx, cy, cz)
                        dd = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
                        if dd < d2[li, lj, lk]:
                            if check:
                                # a closest point at a vertex is the same point for
                                # every voxel of the vertex's region: probe it once
                                vert = -1
                                if qx == ax and qy == ay and qz == az:
                                    vert = 0
                                elif qx == bx and qy == by and qz == bz:
                                    vert = 1
                                elif qx == cx and qy == cy and qz == cz:
                                    vert = 2
                                if vert >= 0 and vcache[f, vert] != 0:
                                    if vcache[f, vert] == 2:
                                        continue
                                else:
                                    # pull off edges/vertices into the face, then probe
                                    qx += 1e-3 * (gx3 - qx)
                                    qy += 1e-3 * (gy3 - qy)
                                    qz += 1e-3 * (gz3 - qz)
                                    sep = _separates_listed(qx, qy, qz, enx, eny, enz, tvw, h, nbs,
                                                            clst, caoff[f])
                                    if vert >= 0:
                                        vcache[f, vert] = 1 if sep else 2
                                    if not sep:
                                        continue
                            d2[li, lj, lk] = dd
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    v = np.float32(np.sqrt(d2[i, j, k]) * voxel)
                    bricks[s, i, j, k] = v if v < band_mm else band_mm
