"""numba kernels of the simplification's deviation measure (private; see :mod:`sdfjoint.mesh.simplify`).

Triangles are bucketed by the cell (edge ``h``) of their centroid on a
hashed lattice (sorted cell keys, no dense array over the box); a point's
distance is the least exact point-triangle distance over the buckets within
``ring`` cells, so any triangle within ``ring * h - extent`` of the point is
seen, where extent is the largest centroid-to-corner distance.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .query import dist2_point_triangle


@nb.njit(cache=True, inline="always")
def _key(i, j, k, dims):
    return (i * dims[1] + j) * dims[2] + k


@nb.njit(cache=True, parallel=True)
def centroid_keys(V, F, lo, inv_h, dims, keys, cen, rad):
    """``keys[q]``: hashed cell of face q's centroid ``cen[q]``; ``rad[q]``: the largest
    centroid-to-corner distance (a ball holding the triangle). Returns the largest of them."""
    m = F.shape[0]
    for q in nb.prange(m):
        cx = (V[F[q, 0], 0] + V[F[q, 1], 0] + V[F[q, 2], 0]) / 3.0
        cy = (V[F[q, 0], 1] + V[F[q, 1], 1] + V[F[q, 2], 1]) / 3.0
        cz = (V[F[q, 0], 2] + V[F[q, 1], 2] + V[F[q, 2], 2]) / 3.0
        e = 0.0
        for c in range(3):
            d = ((V[F[q, c], 0] - cx) ** 2 + (V[F[q, c], 1] - cy) ** 2 + (V[F[q, c], 2] - cz) ** 2) ** 0.5
            e = max(e, d)
        cen[q, 0], cen[q, 1], cen[q, 2] = cx, cy, cz
        rad[q] = e
        i = int((cx - lo[0]) * inv_h)
        j = int((cy - lo[1]) * inv_h)
        k = int((cz - lo[2]) * inv_h)
        keys[q] = _key(min(max(i, 0), dims[0] - 1), min(max(j, 0), dims[1] - 1), min(max(k, 0), dims[2] - 1), dims)
    return rad.max() if m else 0.0


@nb.njit(cache=True, inline="always")
def _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad):
    """The least squared distance from p to the faces of bucket s, below ``best`` (a face whose
    ball lies farther than the best so far is not measured)."""
    for t in range(ustart[s], ustart[s + 1]):
        q = order[t]
        g = ((cen[q, 0] - px) ** 2 + (cen[q, 1] - py) ** 2 + (cen[q, 2] - pz) ** 2) ** 0.5 - rad[q]
        if g > 0.0 and g * g >= best:
            continue
        a, b, c = F[q, 0], F[q, 1], F[q, 2]
        d2 = dist2_point_triangle(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1],
                                  V[b, 2], V[c, 0], V[c, 1], V[c, 2])
        if d2 < best:
            best = d2
    return best


@nb.njit(cache=True, parallel=True)
def window_distance(P, V, F, order, ukeys, ustart, cen, rad, lo, inv_h, dims, ring, cap2, out):
    """``out[p]``: distance from point p to the nearest bucketed triangle within ``ring`` cells, at most sqrt(cap2).

    ``order`` lists the faces by cell key; ``ukeys`` are the distinct keys and
    ``ustart`` where each one's faces start in ``order`` (one more entry at
    the end). The point's own cell is scanned first, so that the balls of
    most faces elsewhere already lie beyond the best distance.
    """
    nk = ukeys.shape[0]
    for p in nb.prange(P.shape[0]):
        px, py, pz = P[p, 0], P[p, 1], P[p, 2]
        ci = min(max(int((px - lo[0]) * inv_h), 0), dims[0] - 1)
        cj = min(max(int((py - lo[1]) * inv_h), 0), dims[1] - 1)
        ck = min(max(int((pz - lo[2]) * inv_h), 0), dims[2] - 1)
        best = cap2
        own = _key(ci, cj, ck, dims)
        s = np.searchsorted(ukeys, own)
        if s < nk and ukeys[s] == own:
            best = _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad)
        for i in range(max(ci - ring, 0), min(ci + ring, dims[0] - 1) + 1):
            for j in range(max(cj - ring, 0), min(cj + ring, dims[1] - 1) + 1):
                for k in range(max(ck - ring, 0), min(ck + ring, dims[2] - 1) + 1):
                    key = _key(i, j, k, dims)
                    if key == own:
                        continue
                    s = np.searchsorted(ukeys, key)
                    if s >= nk or ukeys[s] != key:
                        continue
                    best = _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad)
        out[p] = best ** 0.5
