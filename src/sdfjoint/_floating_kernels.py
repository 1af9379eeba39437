"""numba kernels behind :mod:`sdfjoint.floating` (private): the surface voxels of
the fabrication solid's bodies grouped by body, their boxes, and box queries
for the gap search between a floating piece and the rest (§3.1)."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def gather_boxes(pts, vals, order, cuts, out_pts, out_vals, lo, hi):
    """``out_pts = pts[order]``, ``out_vals = vals[order]`` and each body's box
    (min and max of its points over ``cuts``) in one pass."""
    for i in range(cuts.shape[0] - 1):
        for d in range(3):
            lo[i, d] = np.inf
            hi[i, d] = -np.inf
        for q in range(cuts[i], cuts[i + 1]):
            k = order[q]
            out_vals[q] = vals[k]
            for d in range(3):
                x = pts[k, d]
                out_pts[q, d] = x
                if x < lo[i, d]:
                    lo[i, d] = x
                if x > hi[i, d]:
                    hi[i, d] = x


@nb.njit(cache=True)
def in_box(pts, lo, hi):
    """Indices (ascending) of the points with ``lo <= p <= hi`` in every coordinate."""
    n = 0
    for k in range(pts.shape[0]):
        if (pts[k, 0] >= lo[0] and pts[k, 0] <= hi[0] and pts[k, 1] >= lo[1] and pts[k, 1] <= hi[1]
                and pts[k, 2] >= lo[2] and pts[k, 2] <= hi[2]):
            n += 1
    out = np.empty(n, dtype=np.int64)
    n = 0
    for k in range(pts.shape[0]):
        if (pts[k, 0] >= lo[0] and pts[k, 0] <= hi[0] and pts[k, 1] >= lo[1] and pts[k, 1] <= hi[1]
                and pts[k, 2] >= lo[2] and pts[k, 2] <= hi[2]):
            out[n] = k
            n += 1
    return out
