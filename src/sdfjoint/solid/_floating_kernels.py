"""numba kernels behind :mod:`sdfjoint.solid.floating` (private): the surface voxels of
the fabrication solid's bodies grouped by body and their boxes, for the gap
search between a floating piece and the rest (§3.1)."""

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
