"""numba kernels of the joint motion checks (private; see :mod:`sdfjoint.motion`).

Blocks are dense float32 arrays of signed distances (mm, negative inside) with
voxel (0, 0, 0) at ``lo`` (world, mm) and voxel size ``vox``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import _label_kernels as _lk


def part_field(vals, part, which, far, vox, radius, other=-2, other_above=0.0):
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
    """
    r = int(math.ceil(radius))
    o = np.arange(-r, r + 1)
    off = np.stack(np.meshgrid(o, o, o, indexing="ij"), axis=-1).reshape(-1, 3)
    q2 = (off ** 2).sum(axis=1)
    keep = (q2 <= (radius + 0.5) ** 2) & (q2 > 0)
    off = np.ascontiguousarray(off[keep], dtype=np.int64)
    dist = (np.sqrt(q2[keep]) * vox).astype(np.float32)
    pf = np.full(vals.shape, far, dtype=np.float32)
    # slabs of 2r + 1 along x: no two slabs of one parity write the same voxel
    w = 2 * r + 1
    n_slab = (vals.shape[0] + w - 1) // w
    gmin = np.full(n_slab, np.inf)
    for parity in (0, 1):
        _scatter(vals, part, np.int32(which), off, dist, pf, w, parity, n_slab,
                 np.int32(other), np.float32(other_above), gmin)
    return pf, float(gmin.min()) if n_slab else float("inf")


@nb.njit(cache=True, parallel=True)
def _scatter(vals, part, which, off, dist, pf, w, parity, n_slab, other, other_above, gmin):
    nx, ny, nz = vals.shape
    for s in nb.prange((n_slab - parity + 1) // 2):
        i_lo = (2 * s + parity) * w
        for i in range(i_lo, min(i_lo + w, nx)):
            for j in range(ny):
                for k in range(nz):
                    if part[i, j, k] != which:
                        continue
                    v = vals[i, j, k]
                    pf[i, j, k] = v
                    if not (i == 0 or part[i - 1, j, k] != which or i == nx - 1 or part[i + 1, j, k] != which
                            or j == 0 or part[i, j - 1, k] != which or j == ny - 1
                            or part[i, j + 1, k] != which or k == 0 or part[i, j, k - 1] != which
                            or k == nz - 1 or part[i, j, k + 1] != which):
                        continue
                    for q in range(off.shape[0]):
                        ii = i + off[q, 0]
                        jj = j + off[q, 1]
                        kk = k + off[q, 2]
                        if ii < 0 or ii >= nx or jj < 0 or jj >= ny or kk < 0 or kk >= nz:
                            continue
                        pq = part[ii, jj, kk]
                        if pq == which:
                            continue
                        dq = dist[q]
                        if pq == other and dq < gmin[2 * s + parity] and vals[ii, jj, kk] > other_above:
                            gmin[2 * s + parity] = dq
                        u = dq + v
                        if u < pf[ii, jj, kk]:
                            pf[ii, jj, kk] = u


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
            x = pts[p, 0] - center[0]
            y = pts[p, 1] - center[1]
            z = pts[p, 2] - center[2]
            wx = rots[q, 0, 0] * x + rots[q, 0, 1] * y + rots[q, 0, 2] * z + center[0] + shifts[q, 0]
            wy = rots[q, 1, 0] * x + rots[q, 1, 1] * y + rots[q, 1, 2] * z + center[1] + shifts[q, 1]
            wz = rots[q, 2, 0] * x + rots[q, 2, 1] * y + rots[q, 2, 2] * z + center[2] + shifts[q, 2]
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
                node = _lk._node(index, tile, local, offset, tile_node, lo[0] + i, lo[1] + j, lo[2] + k)
                out[i, j, k] = node_body[node] if node >= 0 else -1
    return out
