"""numba kernels of the six-ray winding number (private; see :mod:`sdfjoint.mesh.winding`).

Everything here works in *voxel units*: triangle vertices are given as
``(v - origin) / voxel``, so voxel ``(i, j, k)`` sits at integer coordinates.

The six-ray count is a six-direction quadrature of the generalised winding
number (Jacobson, Kavan & Sorkine-Hornung 2013): ``total = sum over the rays
+-x, +-y, +-z of the signed crossing count``; ``w = total / 6`` and a point is
inside iff ``total > 3`` (``w > 0.5``). Each ray is shifted by a fixed sub-voxel
perturbation, and :func:`_cover` counts a ray through an edge shared by two
triangles for exactly one of them.

Arbitrary points are tested against triangles *binned* by their projection on
each axis plane (CSR per axis, :func:`count_bins`, :func:`fill_bins`,
:func:`csr_from_keys`); the ray primitives here are shared with the grid's
sign and the triangle classification of :mod:`sdfjoint.solid.fabrication`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

# Fixed sub-voxel shift of every ray (in voxel units) so that rays through voxel
# centres do not hit edges and vertices of meshes that sit on the lattice.
DELTA_U = 1.4142135623730951e-7
DELTA_W = 1.7320508075688772e-7

# --------------------------------------------------------------------------- #
# ray primitives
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
# binned rays for arbitrary points
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def extent(tv, f, d):
    """Smallest and largest coordinate ``d`` of the corners of triangle f."""
    return (min(tv[f, 0, d], min(tv[f, 1, d], tv[f, 2, d])),
            max(tv[f, 0, d], max(tv[f, 1, d], tv[f, 2, d])))


@nb.njit(cache=True, inline="always")
def clip_range(lo, hi, n):
    """The index range [lo, hi] clipped to [0, n - 1]."""
    return max(lo, 0), min(hi, n - 1)


@nb.njit(cache=True, inline="always")
def _bin_range(tv, f, d, h, n):
    mn, mx = extent(tv, f, d)
    return clip_range(int(np.floor(mn / h)), int(np.floor(mx / h)), n)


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


@nb.njit(cache=True, inline="always")
def _shifted(axis, x, y, z):
    """A point's coordinates (a, u, w) along the rays of ``axis``, u and w shifted as the rays are."""
    pa, pu, pw = _along(axis, x, y, z)
    return pa, pu + DELTA_U, pw + DELTA_W


@nb.njit(cache=True, inline="always")
def _ray(axis, x, y, z, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """The rays +-``axis`` from (x, y, z): the plane's axes u, w and bins (offsets, triangles), the
    point along the rays (:func:`_shifted`) and its bin (-1 off the lattice)."""
    u = (axis + 1) % 3
    w = (axis + 2) % 3
    boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
    pa, pu, pw = _shifted(axis, x, y, z)
    return u, w, boff, btri, pa, pu, pw, _ray_bin(pu, pw, h, nbs, u, w)


@nb.njit(cache=True)
def _point_total(x, y, z, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """Six-ray signed crossing total at a point (voxel units) from the bins."""
    tot = 0
    for axis in range(3):
        u, w, boff, btri, pa, pu, pw, bb = _ray(axis, x, y, z, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)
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
            u, w, boff, btri, pa, pu, pw, bb = _ray(axis, pts[p, 0], pts[p, 1], pts[p, 2], h, nbs,
                                                    boff0, btri0, boff1, btri1, boff2, btri2)
            n = 0 if bb < 0 else boff[bb + 1] - boff[bb]
            if best < 0 or n < best_n:
                best, best_n, best_bin = axis, n, bb
        tot = 0
        on_surface = False
        if best_bin >= 0:
            u, w, boff, btri, pa, pu, pw, bb = _ray(best, pts[p, 0], pts[p, 1], pts[p, 2], h, nbs,
                                                    boff0, btri0, boff1, btri1, boff2, btri2)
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
