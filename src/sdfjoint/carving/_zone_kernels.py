"""numba kernels behind :func:`sdfjoint.carving.hulls.build_zone` (private).

A joint's *zone* (§5.3, :mod:`sdfjoint.carving.hulls`) is the piece of the body around
the joint that its cut goes through, as a signed distance stack in the joint
frame. Building it takes three steps, each one kernel here:

* :func:`zone_piece` — the 6-connected piece of ``{F < 0} ∩ {ρ <= reach}`` on
  the zone's lattice that contains the joint centre, found by a flood fill
  from the centre that samples the fabrication grid F only where the fill
  goes (trilinear, exactly as ``_grid_kernels.sample_trilinear``), and stops
  at the first sample of the piece that lies too far from the axis;
* :func:`dilate_in_plane` — that piece grown by two lattice steps within each
  cross-section (L1 ball of radius 2, as two iterations of the 2D cross);
* :func:`signed_edt` — its exact signed Euclidean distance transform on the
  anisotropic lattice (negative inside), by the separable algorithm of
  Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions"
  (Theory of Computing 8, 2012): a two-sweep 1D scan along the first axis,
  then the lower envelope of parabolas along the other two, in parallel over
  rows and planes.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..grid._kernels import B, brick_trilinear, trilinear_vox
from ..joints._row import A0, B0, DZ, STEP, Z0, ZK

#: piece search outcomes (``zone_piece``'s status)
PIECE_OK = 0
PIECE_CENTRE_OUTSIDE = 1
PIECE_TOO_WIDE = 2

_INF = 1e300


@nb.njit(cache=True, inline="always")
def _inside(index, tile, bricks, band, origin, voxel, x, y, z):
    """F(x, y, z) < 0 with F trilinear in the voxel centres (``sample_trilinear``'s arithmetic).

    When the 2×2×2 stencil lies in one tile, or in unallocated tiles of one
    sign, F there is ``tile · band`` times weights summing to one, so its sign
    is the tiles' and the lookups are skipped; when it lies in one brick, its
    eight values are read from that brick directly (the sum of
    ``trilinear_vox``, term by term in its order).
    """
    fx = (x - origin[0]) / voxel
    fy = (y - origin[1]) / voxel
    fz = (z - origin[2]) / voxel
    i0 = int(np.floor(fx))
    j0 = int(np.floor(fy))
    k0 = int(np.floor(fz))
    if i0 >= 0 and j0 >= 0 and k0 >= 0:
        a = i0 // B
        b = j0 // B
        c = k0 // B
        li = i0 - a * B
        lj = j0 - b * B
        lk = k0 - c * B
        if (a < index.shape[0] and b < index.shape[1] and c < index.shape[2]
                and li < B - 1 and lj < B - 1 and lk < B - 1):
            s = index[a, b, c]
            if s < 0:
                return tile[a, b, c] < 0
            return brick_trilinear(bricks, s, li, lj, lk, fx - i0, fy - j0, fz - k0) < 0
        # a stencil across tiles that are all unallocated with one sign has that sign
        a1 = (i0 + 1) // B
        b1 = (j0 + 1) // B
        c1 = (k0 + 1) // B
        if a1 < index.shape[0] and b1 < index.shape[1] and c1 < index.shape[2]:
            t0 = tile[a, b, c]
            uniform = True
            for q in range(8):
                aa = a1 if q & 4 else a
                bb = b1 if q & 2 else b
                cc = c1 if q & 1 else c
                if index[aa, bb, cc] >= 0 or tile[aa, bb, cc] != t0:
                    uniform = False
                    break
            if uniform:
                return t0 < 0
    return trilinear_vox(index, tile, bricks, band, fx, fy, fz) < 0


#: pops the fill makes on one thread before it splits its stack between the threads
_SERIAL_POPS = 2048
#: a thread runs at least this many pops before it stops for a thread that ran dry
_MIN_POPS = 512


@nb.njit(cache=True)
def _fill(index, tile, bricks, band, origin, voxel, base, vx, rho, reach, far, m, state, stack, tail,
          budget, idle, wide, rmax, t, bits):
    """Depth-first fill from ``stack[:tail]`` (one thread's part of :func:`zone_piece`).

    A lattice point joins the piece (``state`` 2, pushed) when ``rho <= reach``
    and F < 0 there, else it is marked 1. Stops when the stack is empty (then
    sets ``idle``), after ``budget`` pops, after ``_MIN_POPS`` pops once another
    thread is idle, or when ``wide`` is set; a point with ``rho > far`` sets it.
    ``rmax[t]`` keeps the largest ``rho`` this thread added. Stack entries are
    ``(k << 2 bits) | (i << bits) | j`` (shifts, not divisions). Returns the tail.

    Several threads may run this on one ``state`` at once: a point that two of
    them reach together is sampled by both, with the same outcome, so the
    marks do not depend on the interleaving.
    """
    K = state.shape[0]
    M = state.shape[1]
    pops = 0
    rm = rmax[t]
    mask = (1 << bits) - 1
    while tail > 0 and pops < budget and wide[0] == 0:
        if pops >= _MIN_POPS and idle[0] != 0:
            break
        tail -= 1
        pops += 1
        q = stack[tail]
        k = q >> (2 * bits)
        i = (q >> bits) & mask
        j = q & mask
        # in-plane moves away from the axis go last, so they are popped first: a
        # piece that is too wide is found sooner
        si = 1 if i >= m else -1
        sj = 1 if j >= m else -1
        for e in range(6):
            kk = k
            ii = i
            jj = j
            if e == 0:
                kk -= 1
            elif e == 1:
                kk += 1
            elif e == 2:
                ii -= si
            elif e == 3:
                jj -= sj
            elif e == 4:
                ii += si
            else:
                jj += sj
            if kk < 0 or kk >= K or ii < 0 or ii >= M or jj < 0 or jj >= M:
                continue
            if state[kk, ii, jj] != 0:
                continue
            r = rho[ii, jj]
            ok = r <= reach
            if ok:
                x = base[kk, ii, 0] + vx[jj, 0]
                y = base[kk, ii, 1] + vx[jj, 1]
                z = base[kk, ii, 2] + vx[jj, 2]
                ok = _inside(index, tile, bricks, band, origin, voxel, x, y, z)
            if not ok:
                state[kk, ii, jj] = 1
                continue
            state[kk, ii, jj] = 2
            rm = max(rm, r)
            if r > far:
                wide[0] = 1
                break
            stack[tail] = (kk << (2 * bits)) | (ii << bits) | jj
            tail += 1
    if tail == 0:
        idle[0] = 1
    rmax[t] = rm
    return tail


def zone_piece(index, tile, bricks, band, origin, voxel, c, n, u, v, zs, ax, rho, reach, far, k0, m):
    """The piece of the body around the joint on the zone lattice (module docstring).

    Lattice point (k, i, j) is ``c + zs[k] n + ax[i] u + ax[j] v`` (world mm);
    ``rho[i, j]`` its distance from the axis. A point belongs to the piece when
    F < 0 there, ``rho <= reach`` and it is 6-connected to (k0, m, m) through
    such points. The fill stops as soon as a point of the piece has
    ``rho > far``.

    The fill is depth first: on one thread for its first ``_SERIAL_POPS``
    points, then on all, each thread on its own stack over the shared marks,
    the stacks rebalanced whenever one runs dry. The piece, the status and, for
    PIECE_OK, ``rho_max`` do not depend on the order in which points are
    visited (the piece is the connected component; with PIECE_TOO_WIDE the
    piece returned is the part found before the stop).

    Returns
    -------
    piece : (K, M, M) bool ndarray
    status : int
        PIECE_OK, PIECE_CENTRE_OUTSIDE or PIECE_TOO_WIDE.
    rho_max : float
        Largest ``rho`` over the piece (mm).
    """
    return _zone_piece(index, tile, bricks, band, origin, voxel, c, n, u, v, zs, ax, rho, reach, far, k0, m,
                       nb.get_num_threads())


@nb.njit(cache=True, parallel=True)
def _zone_piece(index, tile, bricks, band, origin, voxel, c, n, u, v, zs, ax, rho, reach, far, k0, m, T):
    """:func:`zone_piece` on ``T`` threads."""
    K = zs.shape[0]
    M = ax.shape[0]
    # 0 not yet looked at, 1 not in the piece, 2 in the piece
    state = np.zeros((K, M, M), dtype=np.uint8)
    # world coordinates as c + zs[k] n + ax[i] u + ax[j] v, summed in that order
    base = np.empty((K, M, 3))
    vx = np.empty((M, 3))
    for j in range(M):
        for d in range(3):
            vx[j, d] = ax[j] * v[d]
    for k in range(K):
        for i in range(M):
            for d in range(3):
                base[k, i, d] = c[d] + zs[k] * n[d] + ax[i] * u[d]
    x = base[k0, m, 0] + vx[m, 0]
    y = base[k0, m, 1] + vx[m, 1]
    z = base[k0, m, 2] + vx[m, 2]
    if not (rho[m, m] <= reach and _inside(index, tile, bricks, band, origin, voxel, x, y, z)):
        return state == 2, PIECE_CENTRE_OUTSIDE, 0.0
    state[k0, m, m] = 2
    if rho[m, m] > far:
        return state == 2, PIECE_TOO_WIDE, rho[m, m]
    stacks = np.empty((T, K * M * M), dtype=np.int64)  # a thread pushes a point at most once
    bits = 1
    while (1 << bits) < M:
        bits += 1
    tails = np.zeros(T, dtype=np.int64)
    rmax = np.full(T, rho[m, m])
    idle = np.zeros(1, dtype=np.int64)
    wide = np.zeros(1, dtype=np.int64)
    stacks[0, 0] = (k0 << (2 * bits)) | (m << bits) | m
    tails[0] = _fill(index, tile, bricks, band, origin, voxel, base, vx, rho, reach, far, m, state,
                     stacks[0], 1, _SERIAL_POPS, idle, wide, rmax, 0, bits)
    while wide[0] == 0:
        total = 0
        for t in range(T):
            total += tails[t]
        if total == 0:
            break
        # hand the top half of the longest stack to each thread that ran dry
        for t in range(T):
            if tails[t] == 0:
                s = 0
                for w in range(T):
                    if tails[w] > tails[s]:
                        s = w
                h = tails[s] // 2
                if h > 0:
                    stacks[t, :h] = stacks[s, tails[s] - h:tails[s]]
                    tails[s] -= h
                    tails[t] = h
        # a thread left without points counts as dry: the others stop soon to share theirs
        idle[0] = 0
        for t in range(T):
            if tails[t] == 0:
                idle[0] = 1
        for t in nb.prange(T):
            if tails[t] > 0:
                tails[t] = _fill(index, tile, bricks, band, origin, voxel, base, vx, rho, reach, far, m,
                                 state, stacks[t], tails[t], K * M * M, idle, wide, rmax, t, bits)
    rho_max = rmax.max()
    return state == 2, PIECE_TOO_WIDE if wide[0] != 0 else PIECE_OK, rho_max


@nb.njit(cache=True)
def _grow_row(row, out):
    """``out[j] = row[j − 1] | row[j] | row[j + 1]`` (within the row)."""
    n = row.shape[0]
    for j in range(n):
        v = row[j]
        if j > 0:
            v |= row[j - 1]
        if j < n - 1:
            v |= row[j + 1]
        out[j] = v


@nb.njit(cache=True, parallel=True)
def dilate_in_plane(piece):
    """``piece`` grown by L1 distance 2 within each slice ``[k]`` (two 2D cross dilations).

    Per slice: r1 and r2 are the rows grown by one and by two along j; row i of
    the result is r2[i] | r1[i ± 1] | piece[i ± 2].
    """
    K, M0, M1 = piece.shape
    out = np.empty_like(piece)
    for k in nb.prange(K):
        m = piece[k].view(np.uint8)
        r1 = np.zeros((M0, M1), dtype=np.uint8)
        r2 = np.zeros((M0, M1), dtype=np.uint8)
        for i in range(M0):
            _grow_row(m[i], r1[i])
            _grow_row(r1[i], r2[i])
        o = out[k].view(np.uint8)
        for i in range(M0):
            for j in range(M1):
                v = r2[i, j]
                if i > 0:
                    v |= r1[i - 1, j]
                if i < M0 - 1:
                    v |= r1[i + 1, j]
                if i > 1:
                    v |= m[i - 2, j]
                if i < M0 - 2:
                    v |= m[i + 2, j]
                o[i, j] = v
    return out


@nb.njit(cache=True, inline="always")
def _envelope(f, n, w2, v, zb, out, hq):
    """out[q] = min_p f[p] + w2 (q − p)² (Felzenszwalb–Huttenlocher); f ≥ _INF means no feature.

    ``hq[q]`` holds f[q] + w2 q², computed once per feature (each intersection reads it).
    """
    k = -1
    for q in range(n):
        fq = f[q]
        if fq >= _INF:
            continue
        h = fq + w2 * q * q
        hq[q] = h
        if k < 0:
            k = 0
            v[0] = q
            zb[0] = -_INF
            zb[1] = _INF
            continue
        while True:
            p = v[k]
            s = (h - hq[p]) / (2.0 * w2 * (q - p))
            if s <= zb[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        zb[k] = s
        zb[k + 1] = _INF
    if k < 0:
        for q in range(n):
            out[q] = _INF
        return
    k = 0
    for q in range(n):
        while zb[k + 1] < q:
            k += 1
        p = v[k]
        out[q] = w2 * (q - p) * (q - p) + f[p]


@nb.njit(cache=True, parallel=True)
def _sq_edt(feature, want, s0, s1, s2, root):
    """Squared distance (mm²) from every lattice point to the nearest point where
    ``feature == want``, spacing (s0, s1, s2); _INF where there is none. With
    ``root`` the distance itself (mm).

    Axis 0 by two sweeps (rows of planes, in parallel over i), then axes 2 and 1
    by lower envelopes within each plane k (in parallel over k), so that every
    pass reads memory that is contiguous or within one plane; the square root
    over each plane once its envelopes are done (one contiguous loop).
    """
    K, M0, M1 = feature.shape
    g = np.empty((K, M0, M1))
    for i in nb.prange(M0):
        last = np.full(M1, -1, dtype=np.int64)
        for k in range(K):
            for j in range(M1):
                if feature[k, i, j] == want:
                    last[j] = k
                g[k, i, j] = _INF if last[j] < 0 else k - last[j]
        last[:] = -1
        for k in range(K - 1, -1, -1):
            for j in range(M1):
                if feature[k, i, j] == want:
                    last[j] = k
                dd = g[k, i, j]
                if last[j] >= 0 and last[j] - k < dd:
                    dd = last[j] - k
                g[k, i, j] = _INF if dd >= _INF else (dd * s0) * (dd * s0)
    w2 = s2 * s2
    w1 = s1 * s1
    L = max(M0, M1)
    for k in nb.prange(K):
        f = np.empty(L)
        o = np.empty(L)
        hq = np.empty(L)
        vv = np.empty(L, dtype=np.int64)
        zb = np.empty(L + 1)
        for i in range(M0):
            _envelope(g[k, i], M1, w2, vv, zb, o, hq)
            for j in range(M1):
                g[k, i, j] = o[j]
        for j in range(M1):
            for i in range(M0):
                f[i] = g[k, i, j]
            _envelope(f, M0, w1, vv, zb, o, hq)
            for i in range(M0):
                g[k, i, j] = o[i]
        if root:
            gk = g[k]
            for i in range(M0):
                for j in range(M1):
                    gk[i, j] = math.sqrt(gk[i, j])
    return g


@nb.njit(cache=True)
def _inside_part(mask, din, lo, out):
    """out = −sqrt(din) on the mask (din on the box from lo)."""
    K, M0, M1 = din.shape
    for k in range(K):
        for i in range(M0):
            for j in range(M1):
                if mask[k + lo[0], i + lo[1], j + lo[2]]:
                    out[k + lo[0], i + lo[1], j + lo[2]] = -math.sqrt(din[k, i, j])


def signed_edt(mask: np.ndarray, sampling: tuple[float, float, float]) -> np.ndarray:
    """Exact signed Euclidean distance (mm) of a boolean stack, negative inside.

    Equals ``edt(~mask) − edt(mask)`` with ``scipy.ndimage.distance_transform_edt``
    and the same ``sampling``: outside, the distance to the nearest point of
    the mask; inside, minus the distance to the nearest point outside it. The
    inside part is computed only on the mask's bounding box grown by one point,
    which holds every inside point's nearest outside point (the box's faces
    lie outside the mask). ``mask`` must hold points of both kinds.

    Parameters
    ----------
    mask : (K, M0, M1) bool ndarray
    sampling : (3,) float
        Lattice spacing along each axis (mm).
    """
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    s0, s1, s2 = (float(s) for s in sampling)
    idx = np.nonzero(mask.any(axis=(1, 2)))[0], np.nonzero(mask.any(axis=(0, 2)))[0], \
        np.nonzero(mask.any(axis=(0, 1)))[0]
    if any(len(a) == 0 for a in idx):
        raise ValueError("signed_edt needs a non-empty mask")
    lo = np.array([max(int(a[0]) - 1, 0) for a in idx], dtype=np.int64)
    hi = np.array([min(int(a[-1]) + 2, s) for a, s in zip(idx, mask.shape)], dtype=np.int64)
    sub = np.ascontiguousarray(mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]])
    if sub.all():
        raise ValueError("signed_edt needs points outside the mask")
    out = _sq_edt(mask, True, s0, s1, s2, True)  # outside: the distance to the mask
    _inside_part(mask, _sq_edt(sub, False, s0, s1, s2, False), lo, out)
    return out


@nb.njit(cache=True, inline="always")
def zone_lookup(prm, zone, a, b, z, k_off):
    """Trilinear look-up at local (a, b, z) in the ``prm[ZK]`` layers of ``zone`` from ``k_off``.

    Layers 0 .. ZK − 1 are the zone's side walls (signed distance, mm); a
    sampled hull's layers follow (k_off = ZK). Outside the stack the value at
    the nearest stack point plus the distance to it (the stack is padded so
    that this is far).
    """
    K = int(prm[ZK])
    M0 = zone.shape[1]
    M1 = zone.shape[2]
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
        kk = k_off + min(k0 + dk, K - 1)
        for di in range(2):
            wi = ti if di == 1 else 1.0 - ti
            for dj in range(2):
                wj = tj if dj == 1 else 1.0 - tj
                acc += wk * wi * wj * zone[kk, i0 + di, j0 + dj]
    return acc + math.sqrt(ek * ek + ei * ei + ej * ej)
