"""numba kernels of the grid's sign (private; see :mod:`sdfjoint.solid.fabrication`).

Everything here works in *voxel units*. For each axis, every lattice column (a
line along the axis through voxel centres, shifted by the rays' fixed
perturbation) gets the sorted list of its signed crossings with the mesh in
CSR form, with running sums of the crossing signs, so that the signed crossing
count of the rays ``+axis`` and ``-axis`` from any voxel is a binary search and
a walk; the six-ray total of the winding number sums the three axes. Ties
(w = 1/2) are then resolved from neighbours and one- and two-voxel specks
removed.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..grid._kernels import B, brick_of, brick_origin, voxel_value
from ..mesh._winding_kernels import DELTA_U, DELTA_W, _cover, clip_range, extent


@nb.njit(cache=True, inline="always")
def _col_range(tv, f, d, delta, n):
    mn, mx = extent(tv, f, d)
    return clip_range(int(np.ceil(mn - delta)), int(np.floor(mx - delta)), n)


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
        b0, b1, b2 = brick_origin(coords, s)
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
# ties and specks
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def find_specks(index, tile, bricks, coords, band, near, flip):
    """Voxels (|value| < ``near``) whose sign differs from at least five of
    their six face neighbours: isolated one- and two-voxel specks of the
    winding-number sign (its six-ray estimate is 1/2 +- 1/6 next to open sheets
    buried in a closed piece)."""
    for s in nb.prange(coords.shape[0]):
        b0, b1, b2 = brick_origin(coords, s)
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
    s, a, b, c = brick_of(index, i, j, k)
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
        b0, b1, b2 = brick_origin(coords, s)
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
