"""numba kernels of the joint motion checks (private; see :mod:`sdfjoint.checks.motion`).

Blocks are dense float32 arrays of signed distances (mm, negative inside) with
voxel (0, 0, 0) at ``lo`` (world, mm) and voxel size ``vox``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..grid import _label_kernels as _lk
from ..grid._kernels import B


def _offsets(radius, vox, shape):
    r = int(math.ceil(radius))
    o = np.arange(-r, r + 1)
    off = np.stack(np.meshgrid(o, o, o, indexing="ij"), axis=-1).reshape(-1, 3)
    q2 = (off ** 2).sum(axis=1)
    keep = (q2 <= (radius + 0.5) ** 2) & (q2 > 0)
    off = np.ascontiguousarray(off[keep], dtype=np.int64)
    dist = (np.sqrt(q2[keep]) * vox).astype(np.float32)
    nx, ny, nz = shape
    lin = (off[:, 0] * ny + off[:, 1]) * nz + off[:, 2]  # (C order)
    return r, off, dist, lin


def part_field(vals, part, which, far, vox, radius, other=-2, other_above=0.0, core=None):
    """The part's own signed distance on the block, and the rest gap to another part (mm).

    Inside the part: its stored value. Elsewhere, within ``radius`` voxels of
    the part: ``min |x − p| + F(p)`` over the part's boundary voxels p (those
    with a 6-neighbour not of the part; the nearest voxel centre of a part is
    always one): the ball B(p, −F(p)) lies in the part, so this is an upper
    bound of the distance to it, within a fraction of a voxel of it; ``far``
    further out. The second result is the smallest voxel-centre distance
    ``min |x − p|`` from the part to the voxels x of part ``other`` whose value
    is above ``other_above`` (the other part's surface shell; inf when none is
    within ``radius``), gathered per slab so that no box-sized array of these
    distances is needed.

    ``core = (cvox, r_src)``: only the boundary voxels within ``r_src`` voxels of
    cvox (fractional voxel coordinates) scatter (the field is exact within
    ``r_src − radius − 1`` of it); the others count for the gap only (where
    the other part is near), and :func:`part_field_rest` adds them later.
    """
    pf = np.empty(vals.shape, dtype=np.float32)
    cls, cells, near_other, _ = classify(part, vals, np.int32(which), np.int32(other), np.float32(other_above),
                                         pf, np.float32(far), True)
    return pf, part_field_classified(vals, cls, cells, near_other, pf, vox, radius, core)


def part_field_classified(vals, cls, cells, near_other, pf, vox, radius, core=None):
    """:func:`part_field` on the voxel classes of :func:`classify` (``pf`` filled by it): the rest gap (mm)."""
    r, off, dist, lin = _offsets(radius, vox, vals.shape)
    cvox, r_src = (np.zeros(3), np.inf) if core is None else core
    # slabs of 2r + 1 along x: no two slabs of one parity write the same voxel
    w = 2 * r + 1
    n_slab = (vals.shape[0] + w - 1) // w
    gmin = np.full(n_slab, np.inf)
    for parity in (0, 1):
        _scatter(vals, cls, off, lin, dist, pf, w, parity, n_slab, gmin, cells, r,
                 np.asarray(cvox, dtype=np.float64), float(r_src) ** 2, 0 if core is None else 1, near_other)
    return float(gmin.min()) if n_slab else float("inf")


def part_field_rest(vals, part, which, far, vox, radius, pf, core, cls=None, cells=None):
    """Completes a :func:`part_field` made with ``core``: the boundary voxels past ``r_src`` scatter too
    (``cls``, ``cells``: :func:`classify`'s, where the caller kept them)."""
    r, off, dist, lin = _offsets(radius, vox, vals.shape)
    if cls is None:
        cls, cells, _, _ = classify(part, vals, np.int32(which), np.int32(-2), np.float32(0.0), pf,
                                    np.float32(far), False)
    w = 2 * r + 1
    n_slab = (vals.shape[0] + w - 1) // w
    gmin = np.full(n_slab, np.inf)
    for parity in (0, 1):
        _scatter(vals, cls, off, lin, dist, pf, w, parity, n_slab, gmin, cells, r,
                 np.asarray(core[0], dtype=np.float64), float(core[1]) ** 2, 2, cells)
    return pf


#: voxel classes of :func:`classify`: not of the part, of ``other`` above ``other_above`` (its surface
#: shell: the rest gap's targets), of the part (the scatter tells its boundary voxels by their neighbours)
C_OUT, C_SHELL, C_INNER = 0, 1, 2


@nb.njit(cache=True, parallel=True)
def classify(part, vals, which, other, other_above, pf, far, fill):
    """Per voxel its class (``C_*``); with ``fill``, ``pf`` = the part's values in it and ``far`` outside;
    per cell of B^3 voxels of the box whether it holds a voxel not of ``which`` and whether it holds
    one of ``other``; per x layer the number of ``C_SHELL`` voxels."""
    nx, ny, nz = part.shape
    cx = (nx + B - 1) // B
    cy = (ny + B - 1) // B
    cz = (nz + B - 1) // B
    cls = np.empty(part.shape, dtype=np.int8)
    out = np.zeros((cx, cy, cz), dtype=np.bool_)
    oth = np.zeros((cx, cy, cz), dtype=np.bool_)
    n_shell = np.zeros(nx, dtype=np.int64)
    for ci in nb.prange(cx):
        for i in range(ci * B, min(ci * B + B, nx)):
            ns = 0
            for j in range(ny):
                for kc in range(cz):
                    a = False
                    b = False
                    for k in range(kc * B, min(kc * B + B, nz)):
                        pq = part[i, j, k]
                        v = vals[i, j, k]
                        isp = pq == which
                        iso = pq == other
                        sh = iso & (v > other_above)
                        if fill:
                            pf[i, j, k] = v if isp else far
                        cls[i, j, k] = C_INNER if isp else (C_SHELL if sh else C_OUT)
                        ns += sh
                        a |= not isp
                        b |= iso
                    if a:
                        out[ci, j // B, kc] = True
                    if b:
                        oth[ci, j // B, kc] = True
            n_shell[i] = ns
    return cls, out, oth, n_shell


@nb.njit(cache=True)
def _any_other_near(cells, i, j, k, r):
    """Whether a cell (of B^3 voxels) within r voxels (a box) of voxel (i, j, k) is marked."""
    cx, cy, cz = cells.shape
    for a in range(max(0, (i - r) // B), min(cx - 1, (i + r) // B) + 1):
        for b in range(max(0, (j - r) // B), min(cy - 1, (j + r) // B) + 1):
            for c in range(max(0, (k - r) // B), min(cz - 1, (k + r) // B) + 1):
                if cells[a, b, c]:
                    return True
    return False


#: sources are visited in tiles of _TILE x _TILE voxels across a slab (the targets they write stay in cache)
_TILE = 8


@nb.njit(cache=True, parallel=True)
def _scatter(vals, cls, off, lin, dist, pf, w, parity, n_slab, gmin, cells, r, cvox, r_src2, select, near_other):
    """The boundary voxels of one parity's slabs scatter (:func:`part_field`; voxel classes of
    :func:`classify`). ``select`` 0: all of them; 1: those within sqrt(``r_src2``) voxels of ``cvox``,
    the others only for the gap where a cell of ``other`` is near (``near_other``); 2: only the
    others, no gap. The updates are branch-free: a target of the part keeps its value (the min with
    +inf), the gap takes the min of the distances to ``C_SHELL`` targets."""
    nx, ny, nz = vals.shape
    n_j = (ny + _TILE - 1) // _TILE
    n_k = (nz + _TILE - 1) // _TILE
    cls_f = cls.reshape(-1)
    pf_f = pf.reshape(-1)
    nq = off.shape[0]
    inf32 = np.float32(np.inf)
    for s in nb.prange((n_slab - parity + 1) // 2):
        g = gmin[2 * s + parity]
        i_lo = (2 * s + parity) * w
        for jb in range(n_j):
            for kb in range(n_k):
                for i in range(i_lo, min(i_lo + w, nx)):
                    for j in range(jb * _TILE, min(jb * _TILE + _TILE, ny)):
                        for k in range(kb * _TILE, min(kb * _TILE + _TILE, nz)):
                            if cls[i, j, k] < C_INNER:
                                continue
                            if not ((i > 0 and cls[i - 1, j, k] < C_INNER)
                                    or (i < nx - 1 and cls[i + 1, j, k] < C_INNER)
                                    or (j > 0 and cls[i, j - 1, k] < C_INNER)
                                    or (j < ny - 1 and cls[i, j + 1, k] < C_INNER)
                                    or (k > 0 and cls[i, j, k - 1] < C_INNER)
                                    or (k < nz - 1 and cls[i, j, k + 1] < C_INNER)):
                                # no 6-neighbour of another part: a boundary voxel only on the block's face
                                if not (i == 0 or i == nx - 1 or j == 0 or j == ny - 1 or k == 0 or k == nz - 1):
                                    continue
                                if not _any_other_near(cells, i, j, k, r):
                                    continue
                            v = vals[i, j, k]
                            if select != 0:
                                d2 = (i - cvox[0]) ** 2 + (j - cvox[1]) ** 2 + (k - cvox[2]) ** 2
                                if select == 2 and d2 <= r_src2:
                                    continue
                                if select == 1 and d2 > r_src2:
                                    # the gap only (the field past the core: part_field_rest)
                                    if _any_other_near(near_other, i, j, k, r):
                                        for q in range(nq):
                                            dq = dist[q]
                                            if dq >= g:
                                                continue
                                            ii = i + off[q, 0]
                                            jj = j + off[q, 1]
                                            kk = k + off[q, 2]
                                            if ii < 0 or ii >= nx or jj < 0 or jj >= ny or kk < 0 or kk >= nz:
                                                continue
                                            if cls[ii, jj, kk] == C_SHELL:
                                                g = dq
                                    continue
                            if r <= i < nx - r and r <= j < ny - r and r <= k < nz - r:
                                # every target inside the block: flat offsets, no bounds tests
                                base = (i * ny + j) * nz + k
                                for q in range(nq):
                                    a = base + lin[q]
                                    c = cls_f[a]
                                    dq = dist[q]
                                    u = dq + v if c < C_INNER else inf32
                                    p = pf_f[a]
                                    pf_f[a] = u if u < p else p
                                    e = dq if c == C_SHELL else inf32
                                    g = e if e < g else g
                                continue
                            for q in range(nq):
                                ii = i + off[q, 0]
                                jj = j + off[q, 1]
                                kk = k + off[q, 2]
                                if ii < 0 or ii >= nx or jj < 0 or jj >= ny or kk < 0 or kk >= nz:
                                    continue
                                c = cls[ii, jj, kk]
                                if c >= C_INNER:
                                    continue
                                dq = dist[q]
                                if c == C_SHELL and dq < g:
                                    g = dq
                                u = dq + v
                                if u < pf[ii, jj, kk]:
                                    pf[ii, jj, kk] = u
        gmin[2 * s + parity] = g


@nb.njit(cache=True, inline="always")
def _trilinear(f, x, y, z, outside):
    """Trilinear value of f at fractional voxel coordinates (``outside`` past the block)."""
    nx, ny, nz = f.shape
    i0 = int(math.floor(x))
    j0 = int(math.floor(y))
    k0 = int(math.floor(z))
    if i0 < 0 or j0 < 0 or k0 < 0 or i0 + 1 >= nx or j0 + 1 >= ny or k0 + 1 >= nz:
        return outside
    tx = x - i0
    ty = y - j0
    tz = z - k0
    c00 = f[i0, j0, k0] * (1 - tx) + f[i0 + 1, j0, k0] * tx
    c10 = f[i0, j0 + 1, k0] * (1 - tx) + f[i0 + 1, j0 + 1, k0] * tx
    c01 = f[i0, j0, k0 + 1] * (1 - tx) + f[i0 + 1, j0, k0 + 1] * tx
    c11 = f[i0, j0 + 1, k0 + 1] * (1 - tx) + f[i0 + 1, j0 + 1, k0 + 1] * tx
    c0 = c00 * (1 - ty) + c10 * ty
    c1 = c01 * (1 - ty) + c11 * ty
    return c0 * (1 - tz) + c1 * tz


@nb.njit(cache=True, parallel=True)
def pose_depths(pf, lo, vox, band, pts, depth, center, rots, shifts):
    """``max(depth − F(x'))`` (mm) per pose, x' = c + R (x − c) + t, F = ``pf`` trilinear.

    pts (N, 3) world mm, depth (N,) mm, rots (M, 3, 3), shifts (M, 3): one pose
    per row; -inf when there are no points.
    """
    m = rots.shape[0]
    out = np.full(m, -np.inf)
    for q in nb.prange(m):
        best = -np.inf
        for p in range(pts.shape[0]):
            wx, wy, wz = _moved(rots, shifts, center, q, pts, p)
            v = _trilinear(pf, (wx - lo[0]) / vox, (wy - lo[1]) / vox, (wz - lo[2]) / vox, band)
            e = depth[p] - v
            if e > best:
                best = e
        out[q] = best
    return out


@nb.njit(cache=True, parallel=True)
def block_bodies(index, tile, local, offset, tile_node, node_body, lo, out):
    """The print's body (``Components`` labels, -1 outside) of every voxel of the box ``out``
    (its corner voxel at ``lo``; int16 or int32, the caller's choice)."""
    shape = out.shape
    for i in nb.prange(shape[0]):
        for j in range(shape[1]):
            for k in range(shape[2]):
                node = _lk._node_nonneg(index, local, offset, tile_node, lo[0] + i, lo[1] + j, lo[2] + k)
                out[i, j, k] = node_body[node] if node >= 0 else -1
    return out




#: slopes s of the field's lower bounds F(x') >= T_s − s ρ' (floor_table)
SLOPES = (1.0, 0.5, 0.0)


@nb.njit(cache=True, parallel=True)
def floor_table(pf, cvox, axis, vox, diag, bw, n_rho, n_z, r_scan, far, n_chunk):
    """Per bin of (ρ, z) (voxels; ρ = |v − c|, z = (v − c)·axis + r_scan, bins ``bw`` wide):
    ``T[b, bz, i] = min (F(v) + s_i φ(ρ) vox)`` (mm) over its voxels v below ``far``, s_i = SLOPES[i].

    c is at fractional voxel coordinates ``cvox``; voxels past ``r_scan`` are
    left out, and so are voxels at ``far`` (the field's cap, most of the box;
    :func:`_bound` accounts for them). φ(ρ) = ρ − diag² / ρ (ρ >= diag), −ρ
    (ρ < diag), where diag bounds the distance from a point x of a cell to the
    cell's corners v: then u·(v − c) >= φ(|v − c|) for the unit u along x − c.
    Empty bins are +inf. ``n_chunk`` slabs along x fill a table each.
    """
    nx, ny, nz = pf.shape
    n_chunk = max(1, min(n_chunk, nx))
    part = np.full((n_chunk, n_rho, n_z, 3), np.inf)
    r2 = r_scan * r_scan
    for t in nb.prange(n_chunk):
        for i in range(t * nx // n_chunk, (t + 1) * nx // n_chunk):
            dx = i - cvox[0]
            for j in range(ny):
                dy = j - cvox[1]
                q = r2 - dx * dx - dy * dy
                if q < 0:
                    continue
                s = math.sqrt(q)
                k0 = max(0, int(math.floor(cvox[2] - s)))
                k1 = min(nz - 1, int(math.ceil(cvox[2] + s)))
                for k in range(k0, k1 + 1):
                    f = pf[i, j, k]
                    if f >= far:
                        continue
                    dz = k - cvox[2]
                    rho = math.sqrt(dx * dx + dy * dy + dz * dz)
                    if rho > r_scan:
                        continue
                    b = int(rho / bw)
                    bz = int((dx * axis[0] + dy * axis[1] + dz * axis[2] + r_scan) / bw)
                    if b >= n_rho or bz < 0 or bz >= n_z:
                        continue
                    phi = (rho - diag * diag / rho if rho >= diag else -rho) * vox
                    h = f + phi
                    if h < part[t, b, bz, 0]:
                        part[t, b, bz, 0] = h
                    h = f + 0.5 * phi
                    if h < part[t, b, bz, 1]:
                        part[t, b, bz, 1] = h
                    if f < part[t, b, bz, 2]:
                        part[t, b, bz, 2] = f
    out = part[0].copy()
    for t in range(1, n_chunk):
        for b in range(n_rho):
            for z in range(n_z):
                for a in range(3):
                    if part[t, b, z, a] < out[b, z, a]:
                        out[b, z, a] = part[t, b, z, a]
    return out


@nb.njit(cache=True, inline="always")
def _floor(t1, th, t0, vox, far, diag, rho):
    """The lower bound (mm) of F at ρ' = ``rho`` (voxels) from one bin's minima (:func:`_bound`)."""
    f1 = t1 - rho * vox
    cap = far - diag * vox  # a corner at far: F(v) + s u·(v − c) >= far + s (ρ' − diag) vox
    if f1 > cap:
        f1 = cap
    fh = th - 0.5 * rho * vox
    cap = far - 0.5 * diag * vox
    if fh > cap:
        fh = cap
    f0 = t0 if t0 < far else far
    if fh > f1:
        f1 = fh
    return f1 if f1 > f0 else f0


@nb.njit(cache=True, inline="always")
def _bound(table, bw, zoff, vox, cap, diag, dep, rho, z):
    """Upper bound (mm) of ``dep − F(x')`` at x' with ρ' = ``rho``, z' = ``z`` (voxels).

    x' in a cell with corners v, weights w_v, and u the unit vector along x' −
    c: for each slope s, F(x') + s ρ' vox = Σ w_v (F(v) + s u·(v − c) vox) >=
    min_v (F(v) + s u·(v − c) vox). A corner below ``far`` is one of the
    voxels of the bins within a diagonal of x''s (ρ and z both move by at
    most the distance), >= T_s there; one at far gives >= far + s (ρ' −
    diag) vox (``cap``: no value of the field, nor the value past the block, is below it).
    """
    b = int(rho / bw)
    bz = int((z + zoff) / bw)
    if b >= table.shape[0] or bz < 0 or bz >= table.shape[1]:
        return np.inf
    f = _floor(table[b, bz, 0], table[b, bz, 1], table[b, bz, 2], vox, cap, diag, rho)
    return dep - f + 1e-6 * vox


@nb.njit(cache=True, inline="always")
def _moved(rots, shifts, center, q, pts, p):
    """x' = c + R (x − c) + t of point p at pose q (the expressions of :func:`pose_depths`, to the last bit)."""
    x = pts[p, 0] - center[0]
    y = pts[p, 1] - center[1]
    z = pts[p, 2] - center[2]
    wx = rots[q, 0, 0] * x + rots[q, 0, 1] * y + rots[q, 0, 2] * z + center[0] + shifts[q, 0]
    wy = rots[q, 1, 0] * x + rots[q, 1, 1] * y + rots[q, 1, 2] * z + center[1] + shifts[q, 1]
    wz = rots[q, 2, 0] * x + rots[q, 2, 1] * y + rots[q, 2, 2] * z + center[2] + shifts[q, 2]
    return wx, wy, wz


@nb.njit(cache=True, parallel=True)
def pose_depths_bounded(pf, lo, vox, band, pts, depth, center, rots, shifts, table, bw, zoff, cap, diag, axis,
                        rho, ub, rigid, reach, is_shift, n_chunk):
    """:func:`pose_depths` with points skipped where a bound of the parent's field shows they cannot count.

    ``table`` holds lower bounds of the field per bin of (ρ', z' + zoff)
    (voxels: ρ' = |x' − c|, z' = (x' − c)·axis, bins ``bw`` wide; see
    :func:`_bound`, ``cap`` and ``diag`` there). A point whose bound ``δ −
    F_lower(x')`` is at most the pose's running maximum (or 0: the caller keeps
    ``max(·, 0)``) cannot change the result and is not read; points are read
    from the highest bound down (in half-voxel levels), so that the maximum is
    found early. With ``rigid`` (the poses are rotations about c), ρ' is the
    point's own ``rho`` (voxels), z' = (x − c)·Rᵀaxis, and ``ub`` a per-point
    bound over every pose, read first. Otherwise, where ``reach`` is given
    (:func:`safe_reach`), a pose with ``is_shift`` (R = I) first skips the
    points it leaves within their safe radius. The result is that of
    :func:`pose_depths` wherever that is positive, and at most 0 where that is.
    """
    m = rots.shape[0]
    n = pts.shape[0]
    out = np.full(m, -np.inf)
    n_chunk = max(1, min(n_chunk, m))
    for t in nb.prange(n_chunk):
        # the points whose bound is above 0, with their bounds (one buffer per chunk of poses)
        idx = np.empty(n, dtype=np.int64)
        bound = np.empty(n)
        for q in range(t, m, n_chunk):
            out[q] = _one_pose(pf, lo, vox, band, pts, depth, center, rots, shifts, table, bw, zoff, cap, diag,
                               axis, rho, ub, rigid, reach, is_shift, q, idx, bound)
    return out


@nb.njit(cache=True)
def _one_pose(pf, lo, vox, band, pts, depth, center, rots, shifts, table, bw, zoff, cap, diag, axis, rho, ub,
              rigid, reach, is_shift, q, idx, bound):
    """Pose q of :func:`pose_depths_bounded` (``idx``, ``bound``: scratch of the points' length)."""
    inv = 1.0 / vox
    # Rᵀ axis / vox: z' of a turned point without turning it
    ax = (rots[q, 0, 0] * axis[0] + rots[q, 1, 0] * axis[1] + rots[q, 2, 0] * axis[2]) * inv
    ay = (rots[q, 0, 1] * axis[0] + rots[q, 1, 1] * axis[1] + rots[q, 2, 1] * axis[2]) * inv
    az = (rots[q, 0, 2] * axis[0] + rots[q, 1, 2] * axis[1] + rots[q, 2, 2] * axis[2]) * inv
    # a pure shift (R = I) with the points' safe radii: t / vox, |t / vox|²
    pure_shift = not rigid and reach.shape[0] == pts.shape[0] and is_shift[q]
    tx = shifts[q, 0] * inv * inv
    ty = shifts[q, 1] * inv * inv
    tz = shifts[q, 2] * inv * inv
    tt = (shifts[q, 0] * shifts[q, 0] + shifts[q, 1] * shifts[q, 1] + shifts[q, 2] * shifts[q, 2]) * inv * inv
    c = 0
    top = -np.inf
    for p in range(pts.shape[0]):
        if rigid:
            if ub[p] <= 0.0:
                continue
            u = _bound(table, bw, zoff, vox, cap, diag, depth[p], rho[p],
                       (pts[p, 0] - center[0]) * ax + (pts[p, 1] - center[1]) * ay + (pts[p, 2] - center[2]) * az)
        else:
            if pure_shift:
                # |x' − c|² = ρ² + 2 (x − c)·t + |t|² (voxels): within the point's safe radius, skipped
                dot = (pts[p, 0] - center[0]) * tx + (pts[p, 1] - center[1]) * ty + (pts[p, 2] - center[2]) * tz
                if 2.0 * dot <= reach[p] - tt:
                    continue
            wx, wy, wz = _moved(rots, shifts, center, q, pts, p)
            rx = (wx - center[0]) * inv
            ry = (wy - center[1]) * inv
            rz = (wz - center[2]) * inv
            u = _bound(table, bw, zoff, vox, cap, diag, depth[p], math.sqrt(rx * rx + ry * ry + rz * rz),
                       rx * axis[0] + ry * axis[1] + rz * axis[2])
        if u > 0.0:
            idx[c] = p
            bound[c] = u
            c += 1
            if u > top and u < np.inf:
                top = u
    best = -np.inf
    hi = np.inf
    level = 0
    while True:
        thr = best if best > 0.0 else 0.0
        if hi <= thr:
            break
        # half-voxel levels down from the highest finite bound (unbounded points, past the table, first)
        lo_ = top - 0.5 * vox * (level + 1) if level < 8 and top > -np.inf else -np.inf
        for a in range(c):
            u = bound[a]
            if u <= thr or u <= lo_ or u > hi:
                continue
            p = idx[a]
            wx, wy, wz = _moved(rots, shifts, center, q, pts, p)
            v = _trilinear(pf, (wx - lo[0]) / vox, (wy - lo[1]) / vox, (wz - lo[2]) / vox, band)
            e = depth[p] - v
            if e > best:
                best = e
                if best > thr:
                    thr = best
        if lo_ == -np.inf:
            break
        hi = lo_
        level += 1
    return best


@nb.njit(cache=True)
def point_bounds(table1, bw, vox, cap, diag, pts, depth, center):
    """Per point: ρ (voxels from c), and the bound of :func:`_bound` at that ρ over every z
    (``table1[b]``: the minimum of ``table[b, :]``), the same for every rotation about c."""
    n = pts.shape[0]
    out = np.empty(n)
    rho_out = np.empty(n)
    inv = 1.0 / vox
    for p in range(n):
        x = (pts[p, 0] - center[0]) * inv
        y = (pts[p, 1] - center[1]) * inv
        z = (pts[p, 2] - center[2]) * inv
        rho = math.sqrt(x * x + y * y + z * z)
        rho_out[p] = rho
        b = int(rho / bw)
        if b >= table1.shape[0]:
            out[p] = np.inf
            continue
        out[p] = depth[p] - _floor(table1[b, 0], table1[b, 1], table1[b, 2], vox, cap, diag, rho) + 1e-6 * vox
    return rho_out, out


@nb.njit(cache=True, parallel=True)
def safe_reach(table1, bw, vox, cap, diag, rho, depth, shift):
    """Per point, ``r² − ρ²`` (voxels²) for the largest r such that the bound of :func:`_bound` over
    every z (``table1``) is at most 0 at every ρ' in [ρ − shift, r): a shift by at most ``shift``
    voxels that leaves |x' − c| below r cannot count; -inf where no such r > ρ exists."""
    n = rho.shape[0]
    out = np.empty(n)
    nb_ = table1.shape[0]
    for p in nb.prange(n):
        b = int(max(rho[p] - shift, 0.0) / bw)
        b_rho = int(rho[p] / bw)
        b_end = int((rho[p] + shift) / bw) + 1  # (no shift takes the point past this bin)
        while b <= b_end and b < nb_:
            f = _floor(table1[b, 0], table1[b, 1], table1[b, 2], vox, cap, diag, (b + 1) * bw)
            if depth[p] - f + 1e-6 * vox > 0.0:
                break
            b += 1
        if b <= b_rho:
            out[p] = -np.inf
        else:
            r = b * bw
            out[p] = r * r - rho[p] * rho[p] - 1e-6 * (1.0 + r * r)
    return out


@nb.njit(cache=True, parallel=True)
def class_voxels(cls, which, count):
    """Indices (N, 3), in C order (as ``np.argwhere(cls == which)``), of the voxels of class ``which``
    (``count``: their number per x layer, :func:`classify`'s for ``C_SHELL``)."""
    nx, ny, nz = cls.shape
    start = np.zeros(nx + 1, dtype=np.int64)
    for i in range(nx):
        start[i + 1] = start[i] + count[i]
    out = np.empty((start[nx], 3), dtype=np.int64)
    for i in nb.prange(nx):
        c = start[i]
        for j in range(ny):
            for k in range(nz):
                if cls[i, j, k] == which:
                    out[c, 0] = i
                    out[c, 1] = j
                    out[c, 2] = k
                    c += 1
    return out


@nb.njit(cache=True)
def within(pts, centres, r, tol):
    """Per point (N, 3): 1 where min over ``centres`` (k, 3) of the distance is <= r − tol, 0 where it is
    > r + tol, 2 between (for the caller to settle in its own arithmetic)."""
    n = pts.shape[0]
    out = np.empty(n, dtype=np.uint8)
    for p in range(n):
        best = np.inf
        for b in range(centres.shape[0]):
            dx = pts[p, 0] - centres[b, 0]
            dy = pts[p, 1] - centres[b, 1]
            dz = pts[p, 2] - centres[b, 2]
            d = dx * dx + dy * dy + dz * dz
            if d < best:
                best = d
        d = math.sqrt(best)
        out[p] = 1 if d <= r - tol else (0 if d > r + tol else 2)
    return out


@nb.njit(cache=True)
def voxel_world(ijk, lo, origin, voxel):
    """``origin + voxel * (ijk + lo)`` (``SparseGrid.voxel_to_world`` of box indices, the same arithmetic)."""
    out = np.empty((ijk.shape[0], 3))
    for p in range(ijk.shape[0]):
        for a in range(3):
            out[p, a] = origin[a] + voxel * np.float64(ijk[p, a] + lo[a])
    return out
