"""numba kernels behind :mod:`sdfjoint.solid.fabrication` (private).

Everything here works in *voxel units*: triangle vertices are given as
``(v - origin) / voxel``, so voxel ``(i, j, k)`` sits at integer coordinates.

Groups of kernels:

* **band marking / rasterisation** (pass 1 and pass 2): triangle-box overlap
  tests against bricks dilated by the band, then exact point-triangle distances
  for voxels in the slab within the band of each triangle's plane;
* **column crossings** (sign): for each axis, every lattice column (a line along
  the axis through voxel centres, shifted by a tiny fixed perturbation) gets the
  sorted list of its signed crossings with the mesh in CSR form, with running
  sums of the crossing signs, so that the signed crossing count of the rays
  ``+axis`` and ``-axis`` from any voxel is two binary-search/walk look-ups;
  then ties (w = 1/2) are resolved from neighbours and specks removed;
* **binned rays** (arbitrary points): the same six-ray count for arbitrary
  points, against triangles binned by their projection on each axis plane;
  used to classify triangles (boundary / buried) and by
  :func:`sdfjoint.solid.fabrication.winding_numbers`;
* **print mesh clean-up** for :mod:`sdfjoint.mesh.extract`: face checks, signed
  volume, edge-manifold test and face components.

The six-ray count is a six-direction quadrature of the generalised winding
number (Jacobson, Kavan & Sorkine-Hornung 2013): ``total = sum over the rays
+-x, +-y, +-z of the signed crossing count``; ``w = total / 6`` and a point is
inside iff ``total > 3`` (``w > 0.5``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..grid._kernels import B, voxel_value
from ..mesh.query import closest_point_triangle

# Fixed sub-voxel shift of every ray (in voxel units) so that rays through voxel
# centres do not hit edges and vertices of meshes that sit on the lattice.
DELTA_U = 1.4142135623730951e-7
DELTA_W = 1.7320508075688772e-7


# --------------------------------------------------------------------------- #
# shared helpers
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _edge(pu, pw, qu, qw, xu, xw):
    """Edge function of directed edge p->q at x, *exactly* antisymmetric in p, q.

    Evaluated always from the lexicographically smaller endpoint so that two
    triangles sharing an edge get bit-identical (negated) values; returns the
    value and +1 if p->q is the canonical direction, else -1.
    """
    if pu < qu or (pu == qu and pw < qw):
        return (qu - pu) * (xw - pw) - (qw - pw) * (xu - pu), 1
    return -((pu - qu) * (xw - qw) - (pw - qw) * (xu - qu)), -1


@nb.njit(cache=True, inline="always")
def _projection(tv, f, u, w):
    """Triangle f projected on the (u, w) plane: its corners and twice its signed area."""
    au = tv[f, 0, u]
    aw = tv[f, 0, w]
    bu = tv[f, 1, u]
    bw = tv[f, 1, w]
    cu = tv[f, 2, u]
    cw = tv[f, 2, w]
    return au, aw, bu, bw, cu, cw, (bu - au) * (cw - aw) - (bw - aw) * (cu - au)


@nb.njit(cache=True, inline="always")
def _cover(tv, f, u, w, xu, xw):
    """Does the projection of triangle f on the (u, w) plane cover (xu, xw)?

    Returns ``(sign, la, lb, lc)``: sign 0 if not covered, else the sign of
    the triangle normal's component along the projection axis (for the cyclic
    axis order (a, u, w)), and the barycentric coordinates of the hit.
    Points on a shared edge are counted by exactly one of the two triangles.
    """
    au, aw, bu, bw, cu, cw, area = _projection(tv, f, u, w)
    if area == 0.0:
        return 0, 0.0, 0.0, 0.0
    sg = 1 if area > 0.0 else -1
    e0, d0 = _edge(au, aw, bu, bw, xu, xw)
    v = e0 * sg
    if v < 0.0 or (v == 0.0 and sg * d0 <= 0):
        return 0, 0.0, 0.0, 0.0
    e1, d1 = _edge(bu, bw, cu, cw, xu, xw)
    v = e1 * sg
    if v < 0.0 or (v == 0.0 and sg * d1 <= 0):
        return 0, 0.0, 0.0, 0.0
    e2, d2 = _edge(cu, cw, au, aw, xu, xw)
    v = e2 * sg
    if v < 0.0 or (v == 0.0 and sg * d2 <= 0):
        return 0, 0.0, 0.0, 0.0
    s = e0 + e1 + e2
    if s == 0.0:
        return 0, 0.0, 0.0, 0.0
    return sg, e1 / s, e2 / s, e0 / s


@nb.njit(cache=True)
def csr_from_keys(keys, vals, nkeys):
    """Counting sort of ``vals`` by integer ``keys`` in [0, nkeys): (offsets, vals)."""
    off = np.zeros(nkeys + 1, dtype=np.int64)
    for k in range(keys.shape[0]):
        off[keys[k] + 1] += 1
    for i in range(nkeys):
        off[i + 1] += off[i]
    pos = off[:-1].copy()
    out = np.empty(vals.shape[0], dtype=vals.dtype)
    for k in range(keys.shape[0]):
        kk = keys[k]
        out[pos[kk]] = vals[k]
        pos[kk] += 1
    return off, out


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
    nx = e0y * e1z - e0z * e1y
    ny = e0z * e1x - e0x * e1z
    nz = e0x * e1y - e0y * e1x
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
    mn = min(tv[f, 0, d], min(tv[f, 1, d], tv[f, 2, d])) - band
    mx = max(tv[f, 0, d], max(tv[f, 1, d], tv[f, 2, d])) + band
    lo = int(np.floor(mn / B))
    hi = int(np.floor(mx / B))
    if lo < 0:
        lo = 0
    if hi > nbr_d - 1:
        hi = nbr_d - 1
    return lo, hi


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
        base0 = coords[s, 0] * B
        base1 = coords[s, 1] * B
        base2 = coords[s, 2] * B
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
            e1x = bx - ax
            e1y = by - ay
            e1z = bz - az
            e2x = cx - ax
            e2y = cy - ay
            e2z = cz - az
            nx = e1y * e2z - e1z * e2y
            ny = e1z * e2x - e1x * e2z
            nz = e1x * e2y - e1y * e2x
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


# --------------------------------------------------------------------------- #
# sign: signed crossings along lattice columns (CSR per axis)
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _col_range(tv, f, d, delta, n):
    mn = min(tv[f, 0, d], min(tv[f, 1, d], tv[f, 2, d]))
    mx = max(tv[f, 0, d], max(tv[f, 1, d], tv[f, 2, d]))
    lo = int(np.ceil(mn - delta))
    hi = int(np.floor(mx - delta))
    if lo < 0:
        lo = 0
    if hi > n - 1:
        hi = n - 1
    return lo, hi


@nb.njit(cache=True, parallel=True)
def count_crossings(tv, axis, nu, nw, counts):
    """Number of lattice columns along ``axis`` crossed by each triangle."""
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    for f in nb.prange(tv.shape[0]):
        u0, u1 = _col_range(tv, f, u, DELTA_U, nu)
        w0, w1 = _col_range(tv, f, w, DELTA_W, nw)
        n = 0
        for iu in range(u0, u1 + 1):
            for iw in range(w0, w1 + 1):
                sg, la, lb, lc = _cover(tv, f, u, w, iu + DELTA_U, iw + DELTA_W)
                if sg != 0:
                    n += 1
        counts[f] = n


@nb.njit(cache=True, parallel=True)
def fill_crossings(tv, axis, nu, nw, toff, col, t, sgn):
    """Column id, position along the axis and sign of every crossing."""
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    for f in nb.prange(tv.shape[0]):
        u0, u1 = _col_range(tv, f, u, DELTA_U, nu)
        w0, w1 = _col_range(tv, f, w, DELTA_W, nw)
        k = toff[f]
        for iu in range(u0, u1 + 1):
            for iw in range(w0, w1 + 1):
                sg, la, lb, lc = _cover(tv, f, u, w, iu + DELTA_U, iw + DELTA_W)
                if sg != 0:
                    col[k] = iu * nw + iw
                    t[k] = la * tv[f, 0, axis] + lb * tv[f, 1, axis] + lc * tv[f, 2, axis]
                    sgn[k] = sg
                    k += 1


@nb.njit(cache=True)
def sort_crossings(col, t, sgn, ncols):
    """CSR by column, sorted by position, with running sums of the signs.

    Returns ``(off, tt, cum)``: crossings of column c are ``off[c]:off[c+1]``,
    positions ``tt`` ascending, ``cum[k]`` = sum of signs of the column's
    crossings up to and including k.
    """
    off = np.zeros(ncols + 1, dtype=np.int64)
    for k in range(col.shape[0]):
        off[col[k] + 1] += 1
    for i in range(ncols):
        off[i + 1] += off[i]
    pos = off[:-1].copy()
    tt = np.empty(col.shape[0], dtype=np.float64)
    ss = np.empty(col.shape[0], dtype=np.int8)
    for k in range(col.shape[0]):
        c = col[k]
        tt[pos[c]] = t[k]
        ss[pos[c]] = sgn[k]
        pos[c] += 1
    cum = np.empty(col.shape[0], dtype=np.int32)
    _sort_columns(off, tt, ss, cum)
    return off, tt, cum


@nb.njit(cache=True, parallel=True)
def _sort_columns(off, tt, ss, cum):
    for c in nb.prange(off.shape[0] - 1):
        a = off[c]
        b = off[c + 1]
        m = b - a
        if m == 0:
            continue
        if m > 32:
            idx = np.argsort(tt[a:b])
            t2 = tt[a:b][idx].copy()
            s2 = ss[a:b][idx].copy()
            tt[a:b] = t2
            ss[a:b] = s2
        else:
            for i in range(a + 1, b):
                x = tt[i]
                y = ss[i]
                j = i - 1
                while j >= a and tt[j] > x:
                    tt[j + 1] = tt[j]
                    ss[j + 1] = ss[j]
                    j -= 1
                tt[j + 1] = x
                ss[j + 1] = y
        run = 0
        for i in range(a, b):
            run += ss[i]
            cum[i] = run


@nb.njit(cache=True, inline="always")
def _lower(tt, a, b, x):
    """First index in [a, b) with tt >= x (binary search)."""
    while a < b:
        m = (a + b) >> 1
        if tt[m] < x:
            a = m + 1
        else:
            b = m
    return a


@nb.njit(cache=True, inline="always")
def _col_total(off, tt, cum, c, x):
    """Signed crossing count of the rays +axis and -axis from position x of column c."""
    a = off[c]
    b = off[c + 1]
    if a == b:
        return 0
    p = _lower(tt, a, b, x)
    q = p
    while q < b and tt[q] <= x:
        q += 1
    s_all = cum[b - 1]
    s_lt = cum[p - 1] if p > a else 0
    s_le = cum[q - 1] if q > a else 0
    return s_all - s_le - s_lt


@nb.njit(cache=True, inline="always")
def _walk_column(off, tt, cum, c, ba, vals):
    """Six-ray contributions of one column at positions ba .. ba + B - 1 into ``vals``."""
    a = off[c]
    b = off[c + 1]
    if a == b:
        for la in range(B):
            vals[la] = 0
        return
    s_all = cum[b - 1]
    p = _lower(tt, a, b, float(ba))
    s_lt = cum[p - 1] if p > a else 0
    if p == b or tt[p] > ba + B - 1:
        # no crossing next to this brick: the same count for all its voxels
        v = s_all - 2 * s_lt
        for la in range(B):
            vals[la] = v
        return
    for la in range(B):
        x = float(ba + la)
        while p < b and tt[p] < x:
            p += 1
        q = p
        while q < b and tt[q] <= x:
            q += 1
        s_lt = cum[p - 1] if p > a else 0
        s_le = cum[q - 1] if q > a else 0
        vals[la] = s_all - s_le - s_lt


@nb.njit(cache=True, parallel=True)
def sign_bricks(bricks, coords, shape, off0, tt0, cum0, off1, tt1, cum1, off2, tt2, cum2,
                floor, tie):
    """Six-ray winding sign of every voxel of every allocated brick.

    Column-wise: one binary search per column and brick, then a walk over its
    ``B`` voxels. Voxels with ``total > 3`` (w > 0.5) become ``-max(d, floor)``
    (inside; never a zero that could read as outside). ``tie`` is set where
    ``total == 3`` exactly (w = 1/2, left outside here).
    """
    fl = np.float32(floor)
    n0 = shape[0]
    n1 = shape[1]
    n2 = shape[2]
    for s in nb.prange(coords.shape[0]):
        tot = np.zeros((B, B, B), dtype=np.int32)
        vals = np.empty(B, dtype=np.int32)
        b0 = coords[s, 0] * B
        b1 = coords[s, 1] * B
        b2 = coords[s, 2] * B
        # axis 0: columns (j, k), walk i
        for lj in range(B):
            for lk in range(B):
                _walk_column(off0, tt0, cum0, (b1 + lj) * n2 + (b2 + lk), b0, vals)
                for li in range(B):
                    tot[li, lj, lk] += vals[li]
        # axis 1: columns (k, i), walk j
        for li in range(B):
            for lk in range(B):
                _walk_column(off1, tt1, cum1, (b2 + lk) * n0 + (b0 + li), b1, vals)
                for lj in range(B):
                    tot[li, lj, lk] += vals[lj]
        # axis 2: columns (i, j), walk k
        for li in range(B):
            for lj in range(B):
                _walk_column(off2, tt2, cum2, (b0 + li) * n1 + (b1 + lj), b2, vals)
                for lk in range(B):
                    tot[li, lj, lk] += vals[lk]
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    t = tot[i, j, k]
                    tie[s, i, j, k] = t == 3
                    if t > 3:
                        v = bricks[s, i, j, k]
                        bricks[s, i, j, k] = -v if v > fl else -fl


@nb.njit(cache=True, parallel=True)
def sign_tiles(index, tile, bricks, shape, off0, tt0, cum0, off1, tt1, cum1, off2, tt2, cum2,
               tie, tile_tie):
    """Six-ray winding sign of every coarse cell at voxel ``B/2`` of its brick
    (tiles); allocated bricks get the sign of their voxel (B/2, B/2, B/2).
    ``tile_tie`` flags cells whose sign is a tie (w = 1/2, left outside)."""
    nb0, nb1, nb2 = index.shape
    n0 = shape[0]
    n1 = shape[1]
    n2 = shape[2]
    h = B // 2
    for a in nb.prange(nb0):
        for b in range(nb1):
            for c in range(nb2):
                s = index[a, b, c]
                if s >= 0:
                    tile[a, b, c] = 1 if bricks[s, h, h, h] > 0 else -1
                    tile_tie[a, b, c] = tie[s, h, h, h]
                    continue
                i = a * B + h
                j = b * B + h
                k = c * B + h
                tot = _col_total(off0, tt0, cum0, j * n2 + k, float(i))
                tot += _col_total(off1, tt1, cum1, k * n0 + i, float(j))
                tot += _col_total(off2, tt2, cum2, i * n1 + j, float(k))
                tile[a, b, c] = -1 if tot > 3 else 1
                tile_tie[a, b, c] = tot == 3


# --------------------------------------------------------------------------- #
# binned rays for arbitrary points
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _bin_range(tv, f, d, h, n):
    mn = min(tv[f, 0, d], min(tv[f, 1, d], tv[f, 2, d]))
    mx = max(tv[f, 0, d], max(tv[f, 1, d], tv[f, 2, d]))
    lo = int(np.floor(mn / h))
    hi = int(np.floor(mx / h))
    if lo < 0:
        lo = 0
    if hi > n - 1:
        hi = n - 1
    return lo, hi


@nb.njit(cache=True, inline="always")
def _bin_outside(pu, pw, qu, qw, sg, lu, lw, hu, hw):
    """Is the box [lu, hu] x [lw, hw] strictly outside the half-plane of edge
    p->q that a triangle of orientation ``sg`` covers (``sg * edge >= 0``)?
    The edge function is affine, so its largest value over the box is at a
    corner. Edges shorter than 1e-3 voxel never exclude (rounding)."""
    du = qu - pu
    dw = qw - pw
    if abs(du) + abs(dw) < 1e-3:
        return False
    m = -np.inf
    for c in range(4):
        xu = lu if (c & 1) == 0 else hu
        xw = lw if (c & 2) == 0 else hw
        e = sg * (du * (xw - pw) - dw * (xu - pu))
        if e > m:
            m = e
    return m < 0.0


@nb.njit(cache=True, inline="always")
def _tri_box(tv, f, u, w, lu, lw, hu, hw):
    """Can the projection of triangle f on the (u, w) plane cover a point of the
    box [lu, hu] x [lw, hw]? Conservative (edge half-planes against the box's
    corners; a triangle whose projection has zero area covers nothing, as in
    :func:`_cover`)."""
    au, aw, bu, bw, cu, cw, area = _projection(tv, f, u, w)
    if area == 0.0:
        return False
    sg = 1.0 if area > 0.0 else -1.0
    if _bin_outside(au, aw, bu, bw, sg, lu, lw, hu, hw):
        return False
    if _bin_outside(bu, bw, cu, cw, sg, lu, lw, hu, hw):
        return False
    if _bin_outside(cu, cw, au, aw, sg, lu, lw, hu, hw):
        return False
    return True


@nb.njit(cache=True, inline="always")
def _tri_bin(tv, f, u, w, h, iu, iw):
    """Can a point of bin (iu, iw) (the (u, w) plane, edge ``h``) be covered by
    the projection of triangle f? (:func:`_tri_box` on the bin grown by 1e-6
    voxel.)"""
    return _tri_box(tv, f, u, w, iu * h - 1e-6, iw * h - 1e-6,
                    (iu + 1) * h + 1e-6, (iw + 1) * h + 1e-6)


@nb.njit(cache=True, parallel=True)
def count_bins(tv, axis, h, nbu, nbw, counts):
    """Bins of the (u, w) plane of ``axis`` that the projection of each triangle
    may cover (bounding box, then the three edge half-planes: exact up to a
    1e-6 voxel margin, so every covered point's bin lists the triangle)."""
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    for f in nb.prange(tv.shape[0]):
        u0, u1 = _bin_range(tv, f, u, h, nbu)
        w0, w1 = _bin_range(tv, f, w, h, nbw)
        n = 0
        for iu in range(u0, u1 + 1):
            for iw in range(w0, w1 + 1):
                if _tri_bin(tv, f, u, w, h, iu, iw):
                    n += 1
        counts[f] = n


@nb.njit(cache=True, parallel=True)
def fill_bins(tv, axis, h, nbu, nbw, toff, key, val):
    """Write the (bin, triangle) pairs counted by :func:`count_bins`."""
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    for f in nb.prange(tv.shape[0]):
        u0, u1 = _bin_range(tv, f, u, h, nbu)
        w0, w1 = _bin_range(tv, f, w, h, nbw)
        k = toff[f]
        for iu in range(u0, u1 + 1):
            for iw in range(w0, w1 + 1):
                if _tri_bin(tv, f, u, w, h, iu, iw):
                    key[k] = iu * nbw + iw
                    val[k] = f
                    k += 1


@nb.njit(cache=True, inline="always")
def _along(axis, x, y, z):
    """A point's coordinates (a, u, w) for the rays along ``axis`` (cyclic order)."""
    if axis == 0:
        return x, y, z
    if axis == 1:
        return y, z, x
    return z, x, y


@nb.njit(cache=True, inline="always")
def _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2):
    """The bins (CSR offsets, triangles) of the (u, w) plane of ``axis``."""
    if axis == 0:
        return boff0, btri0
    if axis == 1:
        return boff1, btri1
    return boff2, btri2


@nb.njit(cache=True, inline="always")
def _ray_bin(pu, pw, h, nbs, u, w):
    """The bin of (already shifted) plane coordinates (pu, pw); -1 off the lattice."""
    iu = int(np.floor(pu / h))
    iw = int(np.floor(pw / h))
    if iu < 0 or iw < 0 or iu >= nbs[u] or iw >= nbs[w]:
        return -1
    return iu * nbs[w] + iw


@nb.njit(cache=True)
def _point_total(x, y, z, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """Six-ray signed crossing total at a point (voxel units) from the bins."""
    tot = 0
    for axis in range(3):
        u = (axis + 1) % 3
        w = (axis + 2) % 3
        boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
        pa, pu, pw = _along(axis, x, y, z)
        pu += DELTA_U
        pw += DELTA_W
        bb = _ray_bin(pu, pw, h, nbs, u, w)
        if bb >= 0:
            tot += _list_count(btri, boff[bb], boff[bb + 1], tv, u, w, axis, pa, pu, pw)
    return tot


@nb.njit(cache=True, parallel=True)
def point_totals(pts, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2, out):
    """Six-ray totals (integer, w = total / 6) at points given in voxel units."""
    for p in nb.prange(pts.shape[0]):
        out[p] = _point_total(pts[p, 0], pts[p, 1], pts[p, 2], tv, h, nbs,
                              boff0, btri0, boff1, btri1, boff2, btri2)


@nb.njit(cache=True, parallel=True)
def point_totals_closed(pts, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2, out):
    """:func:`point_totals` for a watertight, consistently oriented mesh ``tv``.

    Every ray's signed crossing count is then the winding number itself, so
    each point uses the two rays of one axis (the one whose bin at the point
    lists the fewest triangles) and ``out`` is three times their count, the
    six-ray total of the same point. A point on the surface along that axis
    (a hit at its own coordinate) gets the six-ray total instead, ties as
    :func:`point_totals` gives them.
    """
    for p in nb.prange(pts.shape[0]):
        best = -1
        best_n = 0
        best_bin = -1
        for axis in range(3):
            u = (axis + 1) % 3
            w = (axis + 2) % 3
            boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
            pa, pu, pw = _along(axis, pts[p, 0], pts[p, 1], pts[p, 2])
            bb = _ray_bin(pu + DELTA_U, pw + DELTA_W, h, nbs, u, w)
            n = 0 if bb < 0 else boff[bb + 1] - boff[bb]
            if best < 0 or n < best_n:
                best, best_n, best_bin = axis, n, bb
        tot = 0
        on_surface = False
        if best_bin >= 0:
            u = (best + 1) % 3
            w = (best + 2) % 3
            boff, btri = _axis_bins(best, boff0, btri0, boff1, btri1, boff2, btri2)
            pa, pu, pw = _along(best, pts[p, 0], pts[p, 1], pts[p, 2])
            pu += DELTA_U
            pw += DELTA_W
            for e in range(boff[best_bin], boff[best_bin + 1]):
                f = btri[e]
                sg, la, lb, lc = _cover(tv, f, u, w, pu, pw)
                if sg == 0:
                    continue
                t = la * tv[f, 0, best] + lb * tv[f, 1, best] + lc * tv[f, 2, best]
                if t > pa:
                    tot += sg
                elif t < pa:
                    tot -= sg
                else:
                    on_surface = True
                    break
        if on_surface:
            # on the surface along this axis: the six rays, as point_totals
            out[p] = _point_total(pts[p, 0], pts[p, 1], pts[p, 2], tv, h, nbs,
                                  boff0, btri0, boff1, btri1, boff2, btri2)
        else:
            out[p] = 3 * tot


@nb.njit(cache=True, inline="always")
def _crossing(tv, f, u, w, axis, pa, pu, pw):
    """Signed crossing of triangle f with the rays +-axis from (pa, pu, pw): +-1
    by the side it is hit on and its orientation, 0 if missed."""
    sg, la, lb, lc = _cover(tv, f, u, w, pu, pw)
    if sg == 0:
        return 0
    t = la * tv[f, 0, axis] + lb * tv[f, 1, axis] + lc * tv[f, 2, axis]
    if t > pa:
        return sg
    if t < pa:
        return -sg
    return 0


@nb.njit(cache=True, inline="always")
def _list_count(lst, a0, a1, tv, u, w, axis, pa, pu, pw):
    """Signed crossings of the rays +-axis from one point, over triangles ``lst[a0:a1]``."""
    tot = 0
    for e in range(a0, a1):
        tot += _crossing(tv, lst[e], u, w, axis, pa, pu, pw)
    return tot


@nb.njit(cache=True)
def _point_total_pair(x, y, z, x2, y2, z2, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """:func:`_point_total` at two points, walking each bin once when both
    points fall in it (the two probes of :func:`_separates` are 2e-5 voxel
    apart)."""
    t1 = 0
    t2 = 0
    for axis in range(3):
        u = (axis + 1) % 3
        w = (axis + 2) % 3
        boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
        pa, pu, pw = _along(axis, x, y, z)
        qa, qu, qw = _along(axis, x2, y2, z2)
        pu += DELTA_U
        pw += DELTA_W
        qu += DELTA_U
        qw += DELTA_W
        b1 = _ray_bin(pu, pw, h, nbs, u, w)
        b2 = _ray_bin(qu, qw, h, nbs, u, w)
        if b1 >= 0 and b1 == b2:
            for k in range(boff[b1], boff[b1 + 1]):
                f = btri[k]
                t1 += _crossing(tv, f, u, w, axis, pa, pu, pw)
                t2 += _crossing(tv, f, u, w, axis, qa, qu, qw)
        else:
            if b1 >= 0:
                t1 += _list_count(btri, boff[b1], boff[b1 + 1], tv, u, w, axis, pa, pu, pw)
            if b2 >= 0:
                t2 += _list_count(btri, boff[b2], boff[b2 + 1], tv, u, w, axis, qa, qu, qw)
    return t1, t2


@nb.njit(cache=True, inline="always")
def _separates(x, y, z, nx, ny, nz, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """Is one of x + n and x - n inside (six-ray winding > 1/2) and the other
    outside (< 1/2)? A side with w = 1/2 exactly (an open sheet inside a
    closed piece, or a card outside everything) does not count."""
    tp, tm = _point_total_pair(x + nx, y + ny, z + nz, x - nx, y - ny, z - nz, tv, h, nbs,
                               boff0, btri0, boff1, btri1, boff2, btri2)
    return (tp > 3 and tm < 3) or (tp < 3 and tm > 3)


#: Margin (voxels) of the box around a piece's probe points (they lie within
#: the piece, ``eps`` in front of or behind it, plus the rays' shift).
_PIECE_MARGIN = 1e-4


@nb.njit(cache=True, inline="always")
def _span(lo, hi, shift, h, n):
    """Bins [i0, i1] (clamped to [0, n)) that shifted coordinates in [lo, hi] fall in."""
    return max(int(np.floor((lo + shift) / h)), 0), min(int(np.floor((hi + shift) / h)), n - 1)


@nb.njit(cache=True, inline="always")
def _piece_box(pieces, f, lo, hi):
    """Bounding box of piece f grown by ``_PIECE_MARGIN`` (into lo, hi)."""
    for d in range(3):
        lo[d] = min(pieces[f, 0, d], min(pieces[f, 1, d], pieces[f, 2, d])) - _PIECE_MARGIN
        hi[d] = max(pieces[f, 0, d], max(pieces[f, 1, d], pieces[f, 2, d])) + _PIECE_MARGIN


@nb.njit(cache=True)
def _piece_bound(pieces, f, h, nbs, boff0, boff1, boff2):
    """Entries of the bins spanned by piece f's box: an upper bound of its
    candidates (:func:`_piece_fill`)."""
    lo = np.empty(3)
    hi = np.empty(3)
    _piece_box(pieces, f, lo, hi)
    total = 0
    for axis in range(3):
        u = (axis + 1) % 3
        w = (axis + 2) % 3
        boff = boff0 if axis == 0 else (boff1 if axis == 1 else boff2)
        iu0, iu1 = _span(lo[u], hi[u], DELTA_U, h, nbs[u])
        iw0, iw1 = _span(lo[w], hi[w], DELTA_W, h, nbs[w])
        for iu in range(iu0, iu1 + 1):
            for iw in range(iw0, iw1 + 1):
                bb = iu * nbs[w] + iw
                total += boff[bb + 1] - boff[bb]
    return total


@nb.njit(cache=True)
def _piece_fill(pieces, f, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2, lst, k, aoff):
    """Per axis, the triangles of ``tv`` whose projection may cover a probe
    point near piece f (a point of its box, :func:`_piece_box`): the union of
    the bins the box spans, each triangle once, filtered by :func:`_tri_box`
    against the box. Axis ``a``'s are written to ``lst[aoff[a]:aoff[a + 1]]``
    from ``lst[k]`` on. A point of the box gets the same six-ray total from
    them as from its bin (they hold every triangle that covers it, once)."""
    lo = np.empty(3)
    hi = np.empty(3)
    _piece_box(pieces, f, lo, hi)
    aoff[0] = k
    for axis in range(3):
        u = (axis + 1) % 3
        w = (axis + 2) % 3
        if axis == 0:
            boff, btri = boff0, btri0
        elif axis == 1:
            boff, btri = boff1, btri1
        else:
            boff, btri = boff2, btri2
        iu0, iu1 = _span(lo[u], hi[u], DELTA_U, h, nbs[u])
        iw0, iw1 = _span(lo[w], hi[w], DELTA_W, h, nbs[w])
        lu = lo[u] + DELTA_U
        lw = lo[w] + DELTA_W
        hu = hi[u] + DELTA_U
        hw = hi[w] + DELTA_W
        a0 = k
        for iu in range(iu0, iu1 + 1):
            for iw in range(iw0, iw1 + 1):
                bb = iu * nbs[w] + iw
                for e in range(boff[bb], boff[bb + 1]):
                    t = btri[e]
                    if _tri_box(tv, t, u, w, lu, lw, hu, hw):
                        lst[k] = t
                        k += 1
        if (iu1 > iu0 or iw1 > iw0) and k - a0 > 1:
            # a triangle listed in several of the spanned bins: keep it once
            lst[a0:k].sort()
            m = a0 + 1
            for e in range(a0 + 1, k):
                if lst[e] != lst[m - 1]:
                    lst[m] = lst[e]
                    m += 1
            k = m
        aoff[axis + 1] = k


@nb.njit(cache=True, parallel=True)
def candidate_bounds(pieces, cls, h, nbs, boff0, boff1, boff2, bound):
    """:func:`_piece_bound` of each mixed piece (``cls == 1``; 0 for the others)."""
    for f in nb.prange(pieces.shape[0]):
        bound[f] = _piece_bound(pieces, f, h, nbs, boff0, boff1, boff2) if cls[f] == 1 else 0


@nb.njit(cache=True, parallel=True)
def candidate_lists(pieces, cls, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2,
                    start, lst, aoff):
    """:func:`_piece_fill` of each mixed piece f from ``lst[start[f]]`` on (an
    empty range for the others)."""
    for f in nb.prange(pieces.shape[0]):
        if cls[f] == 1:
            _piece_fill(pieces, f, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2,
                        lst, start[f], aoff[f])
        else:
            for a in range(4):
                aoff[f, a] = start[f]


@nb.njit(cache=True)
def _separates_listed(x, y, z, nx, ny, nz, tv, h, nbs, lst, off):
    """:func:`_separates` with a piece's candidates ``lst[off[a]:off[a + 1]]``
    from :func:`candidate_lists` (x +- n must lie in the piece's box)."""
    tp = 0
    tm = 0
    for axis in range(3):
        u = (axis + 1) % 3
        w = (axis + 2) % 3
        pa, pu, pw = _along(axis, x, y, z)
        da, du, dw = _along(axis, nx, ny, nz)
        for side in range(2):
            sgn = 1.0 if side == 0 else -1.0
            qa = pa + sgn * da
            qu = pu + sgn * du + DELTA_U
            qw = pw + sgn * dw + DELTA_W
            if _ray_bin(qu, qw, h, nbs, u, w) < 0:
                continue
            c = _list_count(lst, off[axis], off[axis + 1], tv, u, w, axis, qa, qu, qw)
            if side == 0:
                tp += c
            else:
                tm += c
    return (tp > 3 and tm < 3) or (tp < 3 and tm > 3)


@nb.njit(cache=True, inline="always")
def _unit_normal(tv, f):
    e1x = tv[f, 1, 0] - tv[f, 0, 0]
    e1y = tv[f, 1, 1] - tv[f, 0, 1]
    e1z = tv[f, 1, 2] - tv[f, 0, 2]
    e2x = tv[f, 2, 0] - tv[f, 0, 0]
    e2y = tv[f, 2, 1] - tv[f, 0, 1]
    e2z = tv[f, 2, 2] - tv[f, 0, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nn == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return nx / nn, ny / nn, nz / nn, nn


@nb.njit(cache=True, inline="always")
def _face_sample(pieces, f, smp, gx, gy, gz):
    """Sample ``smp`` (0..6) of face f for the buried test: its centroid (0), a corner (1..3) or an
    edge midpoint (4..6), each pulled 5 % towards the centroid ``g`` so that it lies inside the face."""
    if smp == 0:
        tx, ty, tz = gx, gy, gz
    elif smp < 4:
        v = smp - 1
        tx, ty, tz = pieces[f, v, 0], pieces[f, v, 1], pieces[f, v, 2]
    else:
        v = smp - 4
        v2 = (v + 1) % 3
        tx = 0.5 * (pieces[f, v, 0] + pieces[f, v2, 0])
        ty = 0.5 * (pieces[f, v, 1] + pieces[f, v2, 1])
        tz = 0.5 * (pieces[f, v, 2] + pieces[f, v2, 2])
    return gx + 0.95 * (tx - gx), gy + 0.95 * (ty - gy), gz + 0.95 * (tz - gz)


@nb.njit(cache=True, parallel=True)
def classify(pieces, tv, eps, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2, cls):
    """Which triangles (or pieces of them) bound the solid of the mesh ``tv``?

    At seven points of each of ``pieces`` (centroid, 95 % of the way to each
    vertex and to each edge midpoint) the six-ray winding number of ``tv``
    (binned) is evaluated ``eps`` voxels in front of and behind it. ``cls`` = 2
    if all seven separate inside from outside (boundary), 0 if none does
    (buried in an overlapping piece, or a stray face outside everything), 1 if
    some do (crosses another piece); the samples stop once both kinds are seen.
    """
    for f in nb.prange(pieces.shape[0]):
        nx, ny, nz, nn = _unit_normal(pieces, f)
        if nn == 0.0:
            cls[f] = 0
            continue
        nx *= eps
        ny *= eps
        nz *= eps
        gx = (pieces[f, 0, 0] + pieces[f, 1, 0] + pieces[f, 2, 0]) / 3.0
        gy = (pieces[f, 0, 1] + pieces[f, 1, 1] + pieces[f, 2, 1]) / 3.0
        gz = (pieces[f, 0, 2] + pieces[f, 1, 2] + pieces[f, 2, 2]) / 3.0
        n_sep = 0
        for smp in range(7):
            sx, sy, sz = _face_sample(pieces, f, smp, gx, gy, gz)
            if _separates(sx, sy, sz, nx, ny, nz, tv, h, nbs,
                          boff0, btri0, boff1, btri1, boff2, btri2):
                n_sep += 1
            if 0 < n_sep <= smp:  # some do and some do not: mixed, whatever the rest say
                break
        cls[f] = 2 if n_sep == 7 else (1 if n_sep > 0 else 0)


@nb.njit(cache=True, inline="always")
def _separates_closed(x, y, z, nx, ny, nz, axis, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """:func:`_separates` on a watertight mesh, from the two rays +-``axis`` only.

    On a closed, consistently oriented mesh every ray's signed crossing count
    is the (integer) winding number itself, so the pair of rays along one axis
    counts ``2 w`` and a side is inside iff that count exceeds 1.
    """
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
    pa, pu, pw = _along(axis, x + nx, y + ny, z + nz)
    qa, qu, qw = _along(axis, x - nx, y - ny, z - nz)
    pu += DELTA_U
    pw += DELTA_W
    qu += DELTA_U
    qw += DELTA_W
    b1 = _ray_bin(pu, pw, h, nbs, u, w)
    b2 = _ray_bin(qu, qw, h, nbs, u, w)
    tp = 0
    tm = 0
    if b1 >= 0 and b1 == b2:
        for k in range(boff[b1], boff[b1 + 1]):
            f = btri[k]
            tp += _crossing(tv, f, u, w, axis, pa, pu, pw)
            tm += _crossing(tv, f, u, w, axis, qa, qu, qw)
    else:
        if b1 >= 0:
            tp = _list_count(btri, boff[b1], boff[b1 + 1], tv, u, w, axis, pa, pu, pw)
        if b2 >= 0:
            tm = _list_count(btri, boff[b2], boff[b2 + 1], tv, u, w, axis, qa, qu, qw)
    return (tp > 1 and tm < 1) or (tp < 1 and tm > 1)


@nb.njit(cache=True, parallel=True)
def classify_closed(pieces, tv, eps, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2, cls):
    """:func:`classify` for a watertight, consistently oriented mesh ``tv``.

    The same seven samples and probes; each probe's winding number comes from
    the two rays along the axis of the piece's largest normal component (one
    ray is exact on a closed mesh, see :func:`_separates_closed`). The rays
    within a piece's own plane are never walked: on axis-aligned faces (boxes,
    cylinders) they run along the face, whose triangles all fall in the same
    bins, so the six-ray count walks each column of such a face once per
    triangle of it.
    """
    for f in nb.prange(pieces.shape[0]):
        nx, ny, nz, nn = _unit_normal(pieces, f)
        if nn == 0.0:
            cls[f] = 0
            continue
        ax = 0
        if abs(ny) > abs(nx):
            ax = 1
        if abs(nz) > max(abs(nx), abs(ny)):
            ax = 2
        nx *= eps
        ny *= eps
        nz *= eps
        gx = (pieces[f, 0, 0] + pieces[f, 1, 0] + pieces[f, 2, 0]) / 3.0
        gy = (pieces[f, 0, 1] + pieces[f, 1, 1] + pieces[f, 2, 1]) / 3.0
        gz = (pieces[f, 0, 2] + pieces[f, 1, 2] + pieces[f, 2, 2]) / 3.0
        n_sep = 0
        for smp in range(7):
            sx, sy, sz = _face_sample(pieces, f, smp, gx, gy, gz)
            if _separates_closed(sx, sy, sz, nx, ny, nz, ax, tv, h, nbs,
                                 boff0, btri0, boff1, btri1, boff2, btri2):
                n_sep += 1
            if 0 < n_sep <= smp:
                break
        cls[f] = 2 if n_sep == 7 else (1 if n_sep > 0 else 0)


@nb.njit(cache=True, parallel=True)
def find_specks(index, tile, bricks, coords, band, near, flip):
    """Voxels (|value| < ``near``) whose sign differs from at least five of
    their six face neighbours: isolated one- and two-voxel specks of the
    winding-number sign (its six-ray estimate is 1/2 +- 1/6 next to open sheets
    buried in a closed piece)."""
    for s in nb.prange(coords.shape[0]):
        b0 = coords[s, 0] * B
        b1 = coords[s, 1] * B
        b2 = coords[s, 2] * B
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    v = bricks[s, i, j, k]
                    flip[s, i, j, k] = False
                    if abs(v) >= near:
                        continue
                    inside = v < 0
                    gi = b0 + i
                    gj = b1 + j
                    gk = b2 + k
                    opp = 0
                    for d in range(6):
                        if d == 0:
                            w = voxel_value(index, tile, bricks, band, gi - 1, gj, gk)
                        elif d == 1:
                            w = voxel_value(index, tile, bricks, band, gi + 1, gj, gk)
                        elif d == 2:
                            w = voxel_value(index, tile, bricks, band, gi, gj - 1, gk)
                        elif d == 3:
                            w = voxel_value(index, tile, bricks, band, gi, gj + 1, gk)
                        elif d == 4:
                            w = voxel_value(index, tile, bricks, band, gi, gj, gk - 1)
                        else:
                            w = voxel_value(index, tile, bricks, band, gi, gj, gk + 1)
                        if (w < 0) != inside:
                            opp += 1
                    flip[s, i, j, k] = opp >= 5


@nb.njit(cache=True, parallel=True)
def apply_flips(bricks, flip, floor):
    """Flip the sign of the flagged voxels (inside values at least ``floor``)."""
    fl = np.float32(floor)
    for s in nb.prange(bricks.shape[0]):
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    if flip[s, i, j, k]:
                        v = bricks[s, i, j, k]
                        if v < 0:
                            bricks[s, i, j, k] = -v
                        else:
                            bricks[s, i, j, k] = -v if v > fl else -fl


@nb.njit(cache=True, inline="always")
def _face_neighbour(d, i, j, k):
    """The d-th (0..5: -x, +x, -y, +y, -z, +z) face neighbour of cell (i, j, k)."""
    if d == 0:
        return i - 1, j, k
    if d == 1:
        return i + 1, j, k
    if d == 2:
        return i, j - 1, k
    if d == 3:
        return i, j + 1, k
    if d == 4:
        return i, j, k - 1
    return i, j, k + 1


@nb.njit(cache=True, inline="always")
def _tie_at(index, tie, i, j, k):
    """Is voxel (i, j, k) an unresolved tie? (Tiles and the outside never are.)"""
    nb0, nb1, nb2 = index.shape
    if i < 0 or j < 0 or k < 0:
        return False
    a = i // B
    b = j // B
    c = k // B
    if a >= nb0 or b >= nb1 or c >= nb2:
        return False
    s = index[a, b, c]
    if s < 0:
        return False
    return tie[s, i - a * B, j - b * B, k - c * B]


@nb.njit(cache=True, parallel=True)
def resolve_ties(index, tile, bricks, coords, band, tie, tie_next, floor):
    """One sweep of tie resolution: every tie voxel (w = 1/2 exactly) with
    resolved face neighbours takes their majority sign (inside on a draw only
    if more are inside: draws stay outside). Returns the number resolved."""
    fl = np.float32(floor)
    count = 0
    for s in nb.prange(coords.shape[0]):
        b0 = coords[s, 0] * B
        b1 = coords[s, 1] * B
        b2 = coords[s, 2] * B
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    tie_next[s, i, j, k] = tie[s, i, j, k]
                    if not tie[s, i, j, k]:
                        continue
                    gi = b0 + i
                    gj = b1 + j
                    gk = b2 + k
                    n_in = 0
                    n_out = 0
                    for d in range(6):
                        ii, jj, kk = _face_neighbour(d, gi, gj, gk)
                        if _tie_at(index, tie, ii, jj, kk):
                            continue
                        if voxel_value(index, tile, bricks, band, ii, jj, kk) < 0:
                            n_in += 1
                        else:
                            n_out += 1
                    if n_in + n_out == 0:
                        continue
                    tie_next[s, i, j, k] = False
                    count += 1
                    if n_in > n_out:
                        v = bricks[s, i, j, k]
                        bricks[s, i, j, k] = -v if v > fl else -fl
    return count


@nb.njit(cache=True, parallel=True)
def resolve_tile_ties(index, tile, cells, tie, tie_next):
    """One sweep of tie resolution on the coarse grid, over the tie ``cells``
    (M, 3): a tie tile with resolved face neighbours takes their majority sign
    (draws stay outside). Allocated bricks are never changed here (their
    voxels are resolved by :func:`resolve_ties`). Returns the number resolved."""
    nb0, nb1, nb2 = index.shape
    count = 0
    for q in nb.prange(cells.shape[0]):
        a = cells[q, 0]
        b = cells[q, 1]
        c = cells[q, 2]
        if not tie[a, b, c] or index[a, b, c] >= 0:
            continue
        n_in = 0
        n_out = 0
        for d in range(6):
            aa, bb, cc = _face_neighbour(d, a, b, c)
            if aa < 0 or bb < 0 or cc < 0 or aa >= nb0 or bb >= nb1 or cc >= nb2:
                n_out += 1
                continue
            if tie[aa, bb, cc]:
                continue
            if tile[aa, bb, cc] < 0:
                n_in += 1
            else:
                n_out += 1
        if n_in + n_out == 0:
            continue
        count += 1
        tie_next[a, b, c] = False
        tile[a, b, c] = -1 if n_in > n_out else 1
    return count


# --------------------------------------------------------------------------- #
# print mesh clean-up (extract)
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def signed_volume(verts, faces):
    """Sum over faces of det(v0, v1, v2) / 6 (divergence theorem)."""
    acc = 0.0
    for q in nb.prange(faces.shape[0]):
        a = faces[q, 0]
        b = faces[q, 1]
        c = faces[q, 2]
        ax, ay, az = verts[a, 0], verts[a, 1], verts[a, 2]
        bx, by, bz = verts[b, 0], verts[b, 1], verts[b, 2]
        cx, cy, cz = verts[c, 0], verts[c, 1], verts[c, 2]
        acc += ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
    return acc / 6.0


@nb.njit(cache=True, inline="always")
def _has_directed(faces, g, a, b):
    """Does face g traverse the directed edge a -> b?"""
    for c in range(3):
        if faces[g, c] == a and faces[g, (c + 1) % 3] == b:
            return True
    return False


@nb.njit(cache=True, inline="always")
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@nb.njit(cache=True)
def face_components(faces, off, vf):
    """Connected components of faces through shared edges (union-find).

    Returns labels 0 .. n-1 in order of first appearance, and n.
    """
    m = faces.shape[0]
    parent = np.arange(m)
    for q in range(m):
        for c in range(3):
            a = faces[q, c]
            b = faces[q, (c + 1) % 3]
            for k in range(off[a], off[a + 1]):
                g = vf[k]
                if g <= q:
                    continue
                if faces[g, 0] == b or faces[g, 1] == b or faces[g, 2] == b:
                    ra = _find(parent, q)
                    rb = _find(parent, g)
                    if ra != rb:
                        parent[rb] = ra
    labels = np.full(m, -1, dtype=np.int64)
    root_label = np.full(m, -1, dtype=np.int64)
    n = 0
    for q in range(m):
        r = _find(parent, q)
        if root_label[r] < 0:
            root_label[r] = n
            n += 1
        labels[q] = root_label[r]
    return labels, n


@nb.njit(cache=True)
def _fill_vertex_faces(faces, off, vf):
    pos = off[:-1].copy()
    for q in range(faces.shape[0]):
        for c in range(3):
            v = faces[q, c]
            vf[pos[v]] = q
            pos[v] += 1


def vertex_faces_csr(faces, nv):
    """CSR of the faces around each vertex (``vf`` int32 where the faces fit): faces of v are
    ``vf[off[v]:off[v+1]]``; counted and filled in numba, with no int64 copy of the faces."""
    off = np.zeros(nv + 1, dtype=np.int64)
    _count_vertex_faces(faces, off)
    np.cumsum(off, out=off)
    vf = np.empty(int(off[nv]), dtype=np.int32 if len(faces) < 2**31 - 1 else np.int64)
    _fill_vertex_faces(faces, off, vf)
    return off, vf


@nb.njit(cache=True)
def _count_vertex_faces(faces, off):
    for q in range(faces.shape[0]):
        for c in range(3):
            off[faces[q, c] + 1] += 1


@nb.njit(cache=True, inline="always")
def _find32(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@nb.njit(cache=True)
def vertex_connected_shells(faces, nv):
    """Number of connected surfaces (faces joined through shared vertices; for a manifold
    mesh the same as through shared edges)."""
    parent = np.arange(nv).astype(np.int32)
    used = np.zeros(nv, dtype=np.bool_)
    for q in range(faces.shape[0]):
        a = faces[q, 0]
        used[a] = True
        ra = _find32(parent, a)
        for c in range(1, 3):
            b = faces[q, c]
            used[b] = True
            rb = _find32(parent, b)
            if ra != rb:
                if ra < rb:
                    parent[rb] = ra
                else:
                    parent[ra] = rb
                    ra = rb
    n = 0
    for v in range(nv):
        if used[v] and _find32(parent, v) == v:
            n += 1
    return n


@nb.njit(cache=True)
def range_fill_vertex_faces(faces, v0, v1, off):
    """The face ids of the CSR whose offsets ``off`` (vertices v0 .. v1 - 1) are given."""
    n = v1 - v0
    pos = off[:-1].copy()
    vf = np.empty(off[n], dtype=np.int32)
    for q in range(faces.shape[0]):
        for c in range(3):
            v = faces[q, c]
            if v >= v0 and v < v1:
                vf[pos[v - v0]] = q
                pos[v - v0] += 1
    return vf


@nb.njit(cache=True, parallel=True)
def star_edge_defects(faces, v0, v1, off, vf):
    """Directed edges a -> b with tail a in v0 .. v1 - 1 (found in a's star) that are not
    matched by exactly one reversed edge, or that another face also traverses the same way."""
    bad = 0
    for a in nb.prange(v0, v1):
        s0 = off[a - v0]
        s1 = off[a - v0 + 1]
        for k in range(s0, s1):
            q = vf[k]
            if faces[q, 0] == faces[q, 1] or faces[q, 1] == faces[q, 2] or faces[q, 2] == faces[q, 0]:
                bad += 1  # a face with a repeated corner closes nothing
                continue
            c = 0
            while faces[q, c] != a:
                c += 1
            b = faces[q, (c + 1) % 3]
            n_rev = 0
            n_same = 0
            for m in range(s0, s1):
                g = vf[m]
                if g == q:
                    continue
                if _has_directed(faces, g, b, a):
                    n_rev += 1
                if _has_directed(faces, g, a, b):
                    n_same += 1
            if n_rev != 1 or n_same != 0:
                bad += 1
    return bad
