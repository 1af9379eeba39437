"""numba kernels that classify triangles as boundary or buried (private; see
:mod:`sdfjoint.solid.fabrication`).

A triangle (or a piece of one) bounds the solid if the six-ray winding number
(:mod:`sdfjoint.mesh._winding_kernels`) is > 1/2 on one side of it and < 1/2 on
the other, probed at seven points just in front of and behind it. Pieces of
triangles that cross another piece get their ray candidates listed once
(:func:`candidate_lists`), for the per-voxel check of pass 2.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mesh._winding_kernels import (DELTA_U, DELTA_W, _along, _axis_bins, _crossing, _list_count, _ray,
                                     _ray_bin, _shifted, _tri_box, extent)
from ..mesh.query import edge_cross


@nb.njit(cache=True)
def _axis_pair(axis, x, y, z, x2, y2, z2, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """Signed crossings of the rays +-``axis`` from two points, walking their bin once when both
    points fall in it."""
    u, w, boff, btri, pa, pu, pw, b1 = _ray(axis, x, y, z, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)
    qa, qu, qw = _shifted(axis, x2, y2, z2)
    b2 = _ray_bin(qu, qw, h, nbs, u, w)
    t1 = 0
    t2 = 0
    if b1 >= 0 and b1 == b2:
        for k in range(boff[b1], boff[b1 + 1]):
            f = btri[k]
            t1 += _crossing(tv, f, u, w, axis, pa, pu, pw)
            t2 += _crossing(tv, f, u, w, axis, qa, qu, qw)
    else:
        if b1 >= 0:
            t1 = _list_count(btri, boff[b1], boff[b1 + 1], tv, u, w, axis, pa, pu, pw)
        if b2 >= 0:
            t2 = _list_count(btri, boff[b2], boff[b2 + 1], tv, u, w, axis, qa, qu, qw)
    return t1, t2


@nb.njit(cache=True)
def _point_total_pair(x, y, z, x2, y2, z2, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """Six-ray totals at two points, walking each bin once when both
    points fall in it (the two probes of :func:`_separates` are 2e-5 voxel
    apart)."""
    t1 = 0
    t2 = 0
    for axis in range(3):
        a1, a2 = _axis_pair(axis, x, y, z, x2, y2, z2, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)
        t1 += a1
        t2 += a2
    return t1, t2


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def _span(lo, hi, shift, h, n):
    """Bins [i0, i1] (clamped to [0, n)) that shifted coordinates in [lo, hi] fall in."""
    return max(int(np.floor((lo + shift) / h)), 0), min(int(np.floor((hi + shift) / h)), n - 1)


@nb.njit(cache=True)
def _piece_box(pieces, f, lo, hi):
    """Bounding box of piece f grown by ``_PIECE_MARGIN`` (into lo, hi)."""
    for d in range(3):
        mn, mx = extent(pieces, f, d)
        lo[d] = mn - _PIECE_MARGIN
        hi[d] = mx + _PIECE_MARGIN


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
        boff, btri = _axis_bins(axis, boff0, btri0, boff1, btri1, boff2, btri2)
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


@nb.njit(cache=True)
def candidate_bounds(pieces, cls, h, nbs, boff0, boff1, boff2, bound):
    """:func:`_piece_bound` of each mixed piece (``cls == 1``; 0 for the others)."""
    for f in range(pieces.shape[0]):
        bound[f] = _piece_bound(pieces, f, h, nbs, boff0, boff1, boff2) if cls[f] == 1 else 0


@nb.njit(cache=True)
def candidate_lists(pieces, cls, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2,
                    start, lst, aoff):
    """:func:`_piece_fill` of each mixed piece f from ``lst[start[f]]`` on (an
    empty range for the others)."""
    for f in range(pieces.shape[0]):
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


@nb.njit(cache=True)
def _unit_normal(tv, f):
    nx, ny, nz = edge_cross(tv[f, 0, 0], tv[f, 0, 1], tv[f, 0, 2], tv[f, 1, 0], tv[f, 1, 1], tv[f, 1, 2],
                            tv[f, 2, 0], tv[f, 2, 1], tv[f, 2, 2])
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nn == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return nx / nn, ny / nn, nz / nn, nn


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def _separates_closed(x, y, z, nx, ny, nz, axis, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """:func:`_separates` on a watertight mesh, from the two rays +-``axis`` only.

    On a closed, consistently oriented mesh every ray's signed crossing count
    is the (integer) winding number itself, so the pair of rays along one axis
    counts ``2 w`` and a side is inside iff that count exceeds 1.
    """
    tp, tm = _axis_pair(axis, x + nx, y + ny, z + nz, x - nx, y - ny, z - nz, tv, h, nbs,
                        boff0, btri0, boff1, btri1, boff2, btri2)
    return (tp > 1 and tm < 1) or (tp < 1 and tm > 1)


@nb.njit(cache=True)
def _classify_piece(pieces, f, tv, eps, closed, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2):
    """2 (boundary), 1 (mixed) or 0 (buried) for piece f, see :func:`classify`; ``closed``: each probe
    from the two rays along the axis of the piece's largest normal component, as
    :func:`classify_closed`."""
    nx, ny, nz, nn = _unit_normal(pieces, f)
    if nn == 0.0:
        return 0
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
        if closed:
            sep = _separates_closed(sx, sy, sz, nx, ny, nz, ax, tv, h, nbs,
                                    boff0, btri0, boff1, btri1, boff2, btri2)
        else:
            sep = _separates(sx, sy, sz, nx, ny, nz, tv, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)
        if sep:
            n_sep += 1
        if 0 < n_sep <= smp:  # some do and some do not: mixed, whatever the rest say
            break
    return 2 if n_sep == 7 else (1 if n_sep > 0 else 0)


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
        cls[f] = _classify_piece(pieces, f, tv, eps, False, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)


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
        cls[f] = _classify_piece(pieces, f, tv, eps, True, h, nbs, boff0, btri0, boff1, btri1, boff2, btri2)
