"""Numba kernels of the closed-mesh path of ``sdfjoint verify``.

Reading and cleaning a print mesh of millions of triangles
(:func:`sdfjoint.checks.files.verify_files`) in single numba passes, without
row-wise numpy passes (``np.cross`` over (F, 3) copies, ``np.lexsort`` of
every corner).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mesh.query import edge_cross


@nb.njit(cache=True, parallel=True)
def nondegenerate(v, f, keep):
    """``keep[i]``: triangle i has three distinct vertices and a non-zero normal
    (``np.cross`` of its edges from corner 0, the same float operations)."""
    for i in nb.prange(f.shape[0]):
        a = f[i, 0]
        b = f[i, 1]
        c = f[i, 2]
        if a == b or b == c or c == a:
            keep[i] = False
            continue
        nx, ny, nz = edge_cross(v[a, 0], v[a, 1], v[a, 2], v[b, 0], v[b, 1], v[b, 2], v[c, 0], v[c, 1], v[c, 2])
        keep[i] = nx != 0.0 or ny != 0.0 or nz != 0.0


@nb.njit(cache=True, parallel=True)
def projected_areas(tv):
    """(sum of triangle areas, sum of the three axis-projected areas), voxel^2."""
    n = tv.shape[0]
    area = np.zeros(n)
    proj = np.zeros(n)
    for i in nb.prange(n):
        cx, cy, cz = edge_cross(tv[i, 0, 0], tv[i, 0, 1], tv[i, 0, 2], tv[i, 1, 0], tv[i, 1, 1], tv[i, 1, 2],
                                tv[i, 2, 0], tv[i, 2, 1], tv[i, 2, 2])
        nx = abs(cx) * 0.5
        ny = abs(cy) * 0.5
        nz = abs(cz) * 0.5
        area[i] = np.sqrt(nx * nx + ny * ny + nz * nz)
        proj[i] = nx + ny + nz
    return area.sum(), proj.sum()


@nb.njit(cache=True, inline="always")
def _mix(x):
    x ^= x >> np.uint64(33)
    x *= np.uint64(0xFF51AFD7ED558CCD)
    x ^= x >> np.uint64(33)
    x *= np.uint64(0xC4CEB9FE1A85EC53)
    x ^= x >> np.uint64(33)
    return x


@nb.njit(cache=True, inline="always")
def _empty_table(n):
    """An open-addressing table (-1: empty) of a power of two >= 2 n slots, and its index mask."""
    size = 1
    while size < 2 * n:
        size *= 2
    return np.full(size, -1, dtype=np.int64), np.uint64(size - 1)


@nb.njit(cache=True)
def _insert_row(table, mask, keys, i):
    """The first row of ``keys`` (N, 3) in ``table`` equal to row ``i``, or ``i`` after inserting it.

    Open addressing with linear probing on the hash of the row's three words;
    ``table`` holds row indices (-1: empty).
    """
    a = keys[i, 0]
    b = keys[i, 1]
    c = keys[i, 2]
    h = _mix(np.uint64(a) ^ _mix(np.uint64(b) ^ _mix(np.uint64(c)))) & mask
    while True:
        j = table[h]
        if j < 0:
            table[h] = i
            return i
        if keys[j, 0] == a and keys[j, 1] == b and keys[j, 2] == c:
            return j
        h = (h + np.uint64(1)) & mask


@nb.njit(cache=True)
def weld_rows(rows, inv):
    """Weld bit-identical rows of ``rows`` (N, 3) unsigned ints (uint32 or uint64).

    Open addressing on the three words; ``inv[i]`` gets the welded index of
    row i (in order of first appearance). Returns the first row of each welded
    vertex.
    """
    n = rows.shape[0]
    table, mask = _empty_table(n)
    first = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        j = _insert_row(table, mask, rows, i)
        if j == i:
            first[m] = i
            inv[i] = m
            m += 1
        else:
            inv[i] = inv[j]
    return first[:m].copy()


def weld_bits(bits, inv):
    """Weld corners with bit-identical float32 positions (``bits``: (N, 3) uint32); see :func:`weld_rows`."""
    return weld_rows(bits, inv)


def weld_values(v, inv):
    """Weld rows of ``v`` (N, 3) float64 with equal values (-0.0 == 0.0; no NaN); see :func:`weld_rows`.

    Adding 0.0 turns -0.0 into 0.0, after which equal values have equal bits.
    """
    return weld_rows(np.ascontiguousarray(np.asarray(v, dtype=np.float64) + 0.0).view(np.uint64), inv)


@nb.njit(cache=True)
def first_of_cycles(f):
    """Triangles (M, 3) int64 that are the first with their three vertices in
    the same cyclic order (a duplicate of opposite orientation is another key)."""
    n = f.shape[0]
    table, mask = _empty_table(n)
    keep = np.zeros(n, dtype=np.bool_)
    cf = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        a = f[i, 0]
        b = f[i, 1]
        c = f[i, 2]
        if b < a and b <= c:
            a, b, c = b, c, a
        elif c < a and c < b:
            a, b, c = c, a, b
        cf[i, 0] = a
        cf[i, 1] = b
        cf[i, 2] = c
        keep[i] = _insert_row(table, mask, cf, i) == i
    return keep
