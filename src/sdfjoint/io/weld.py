"""Weld a loaded mesh: the "repair" step of §3.1.

Duplicate vertices (closer than :data:`WELD_RELATIVE` of the bounding-box
diagonal) are merged and the faces they make degenerate are dropped, so that
the surface the later stages voxelise is connected where the file split it
(per-face normals or UV seams duplicate vertices).
"""

from __future__ import annotations

import numpy as np

__all__ = ["WELD_RELATIVE", "weld"]

#: Weld tolerance, relative to the bounding-box diagonal.
WELD_RELATIVE = 1e-6


def weld(
    positions: np.ndarray, faces: np.ndarray, weights: np.ndarray, piece: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Merge vertices that quantise to the same cell of size `tol`.

    Merged weights are averaged and renormalised; position and piece are the
    first vertex's.  Faces with a repeated index are dropped, then vertices no
    face uses.  The first-occurrence order of the vertices is kept.
    """
    keys = np.round((positions - positions.min(axis=0)) / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    group = rank[inverse]  # new index of every old vertex, in first-occurrence order
    n = len(order)

    merged = np.zeros((n, weights.shape[1]))
    np.add.at(merged, group, weights)
    sums = merged.sum(axis=1, keepdims=True)
    merged /= np.where(sums > 0, sums, 1.0)

    faces = group[faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    dropped = int(np.count_nonzero(~keep))
    faces = faces[keep]

    firsts = first[order]
    used = np.zeros(n, dtype=bool)
    used[faces.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    return (
        positions[firsts][used],
        remap[faces].astype(np.int64),
        merged[used],
        piece[firsts][used].astype(np.int32),
        dropped,
    )
