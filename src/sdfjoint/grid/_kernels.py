"""numba kernels behind :mod:`sdfjoint.grid.sparse` (private).

All kernels take the grid's raw arrays: ``index`` (coarse int32, -1 where no
brick), ``tile`` (coarse int8 sign of unallocated bricks, -1 inside / +1
outside), ``bricks`` (K, B, B, B float32) and the band (mm).
"""

from __future__ import annotations

import numba as nb
import numpy as np

B = 8  # brick edge in voxels (as OpenVDB's leaf nodes)


#: :func:`brick_of`'s slot for a voxel outside the lattice (-1 is a tile).
OFF_LATTICE = -2


@nb.njit(cache=True, inline="always")
def brick_of(index, i, j, k):
    """Slot of the brick holding voxel (i, j, k) (-1: a tile, ``OFF_LATTICE``) and its coarse cell."""
    nb0, nb1, nb2 = index.shape
    if i < 0 or j < 0 or k < 0:
        return OFF_LATTICE, 0, 0, 0
    a = i // B
    b = j // B
    c = k // B
    if a >= nb0 or b >= nb1 or c >= nb2:
        return OFF_LATTICE, a, b, c
    return index[a, b, c], a, b, c


@nb.njit(cache=True)
def brick_origin(coords, s):
    """Voxel index of brick ``s``'s first voxel (its brick coordinates times B)."""
    return coords[s, 0] * B, coords[s, 1] * B, coords[s, 2] * B


@nb.njit(cache=True, inline="always")
def voxel_value(index, tile, bricks, band, i, j, k):
    """Value of voxel (i, j, k); outside the lattice counts as outside (+band)."""
    s, a, b, c = brick_of(index, i, j, k)
    if s == OFF_LATTICE:
        return band
    if s < 0:
        return band * tile[a, b, c]
    return bricks[s, i - a * B, j - b * B, k - c * B]


@nb.njit(cache=True, inline="always")
def trilinear_vox(index, tile, bricks, band, fx, fy, fz):
    """Trilinear interpolation of the voxel-centre values at continuous voxel coordinates."""
    i0 = int(np.floor(fx))
    j0 = int(np.floor(fy))
    k0 = int(np.floor(fz))
    tx = fx - i0
    ty = fy - j0
    tz = fz - k0
    acc = 0.0
    for q in range(8):
        acc += corner_weight(tx, ty, tz, q) * voxel_value(index, tile, bricks, band, i0 + (q >> 2),
                                                          j0 + ((q >> 1) & 1), k0 + (q & 1))
    return acc


@nb.njit(cache=True)
def corner_weight(tx, ty, tz, q):
    """Trilinear weight of stencil corner ``q`` = 4 di + 2 dj + dk at fractions (tx, ty, tz)."""
    wx = tx if q & 4 else 1.0 - tx
    wy = ty if q & 2 else 1.0 - ty
    wz = tz if q & 1 else 1.0 - tz
    return wx * wy * wz


@nb.njit(cache=True)
def brick_trilinear(bricks, s, li, lj, lk, tx, ty, tz):
    """:func:`trilinear_vox` where the 2×2×2 stencil from voxel (li, lj, lk) lies in brick ``s``."""
    acc = 0.0
    for q in range(8):
        acc += corner_weight(tx, ty, tz, q) * bricks[s, li + (q >> 2), lj + ((q >> 1) & 1), lk + (q & 1)]
    return acc


@nb.njit(cache=True, parallel=True)
def sample_trilinear(index, tile, bricks, band, origin, voxel, points, out):
    """Trilinear interpolation of voxel-centre values at world points (mm)."""
    for p in nb.prange(points.shape[0]):
        out[p] = trilinear_vox(index, tile, bricks, band, (points[p, 0] - origin[0]) / voxel,
                               (points[p, 1] - origin[1]) / voxel, (points[p, 2] - origin[2]) / voxel)


@nb.njit(cache=True, parallel=True)
def fill_dense(index, tile, bricks, band, lo, out):
    """Copy voxels lo .. lo + out.shape of the sparse grid into a dense block."""
    n0, n1, n2 = out.shape
    for i in nb.prange(n0):
        for j in range(n1):
            for k in range(n2):
                out[i, j, k] = voxel_value(
                    index, tile, bricks, band, lo[0] + i, lo[1] + j, lo[2] + k
                )


@nb.njit(cache=True, parallel=True)
def max_at_crossings(index, tile, bricks, band, coords, slots, f_index, f_tile, f_bricks, f_band,
                     origin_shift, out):
    """Largest value of grid F at the zero crossings of grid G along lattice edges.

    The crossings are where marching cubes puts its vertices (linear
    interpolation along each edge whose ends differ in sign); G's arrays come
    first, F's second (same voxel size; F's voxel (i, j, k) is G's voxel
    (i, j, k) + origin_shift). ``out[q]`` receives the maximum over G's brick
    ``slots[q]``: its voxels' edges towards +x, +y, +z, and towards −x, −y, −z
    where the neighbour is a tile (an edge into a brick is that brick's own).
    """
    nb0, nb1, nb2 = index.shape
    for q in nb.prange(slots.shape[0]):
        s = slots[q]
        best = -np.inf
        a0, b0, c0 = brick_origin(coords, s)
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    gi = a0 + i
                    gj = b0 + j
                    gk = c0 + k
                    v0 = bricks[s, i, j, k]
                    for e in range(6):
                        axis = e // 2
                        sg = 1 if e % 2 == 0 else -1
                        if sg < 0:  # only across the brick's lower faces, into tiles
                            la = i if axis == 0 else (j if axis == 1 else k)
                            if la != 0:
                                continue
                            ta = coords[s, 0] - (1 if axis == 0 else 0)
                            tb = coords[s, 1] - (1 if axis == 1 else 0)
                            tc = coords[s, 2] - (1 if axis == 2 else 0)
                            if 0 <= ta < nb0 and 0 <= tb < nb1 and 0 <= tc < nb2 and index[ta, tb, tc] >= 0:
                                continue
                        ni = gi + (sg if axis == 0 else 0)
                        nj = gj + (sg if axis == 1 else 0)
                        nk = gk + (sg if axis == 2 else 0)
                        li = ni - a0
                        lj = nj - b0
                        lk = nk - c0
                        if 0 <= li < B and 0 <= lj < B and 0 <= lk < B:
                            v1 = bricks[s, li, lj, lk]  # inside the brick: no lookup
                        else:
                            v1 = voxel_value(index, tile, bricks, band, ni, nj, nk)
                        if (v0 < 0) == (v1 < 0):
                            continue
                        t = v0 / (v0 - v1)
                        fi = gi + origin_shift[0]
                        fj = gj + origin_shift[1]
                        fk = gk + origin_shift[2]
                        f0 = voxel_value(f_index, f_tile, f_bricks, f_band, fi, fj, fk)
                        f1 = voxel_value(f_index, f_tile, f_bricks, f_band, fi + (ni - gi),
                                         fj + (nj - gj), fk + (nk - gk))
                        fv = f0 + t * (f1 - f0)
                        if fv > best:
                            best = fv
        out[q] = best


@nb.njit(cache=True, parallel=True)
def uniform_bricks(bricks, band, out_all, in_all):
    """Per brick: all voxels >= band (out_all) / all <= -band (in_all)."""
    for s in nb.prange(bricks.shape[0]):
        br = bricks[s]
        o = True
        n = True
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    w = br[i, j, k]
                    if w < band:
                        o = False
                    if w > -band:
                        n = False
            if not o and not n:
                break
        out_all[s] = o
        in_all[s] = n


@nb.njit(cache=True)
def move_kept(bricks, coords, keep):
    """Move the kept bricks (and coords) to the front, in order; returns how many."""
    w = 0
    for s in range(bricks.shape[0]):
        if not keep[s]:
            continue
        if w != s:
            bricks[w] = bricks[s]
            coords[w] = coords[s]
        w += 1
    return w
