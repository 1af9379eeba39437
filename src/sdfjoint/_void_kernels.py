"""numba kernels of the sealed-void fill (private; see :mod:`sdfjoint.voids`)."""

from __future__ import annotations

import numba as nb

from ._grid_kernels import B


@nb.njit(cache=True, parallel=True)
def fill_voxels(bricks, local, offset, node_body, void, least):
    """Voxels of the bodies flagged in ``void`` (labels of the negated grid) become inside.

    A void voxel's value v (>= 0 on the original grid) becomes
    ``-max(|v|, least)``: inside, and never near the level, so no
    surface is left where the cavity was. Bricks none of whose nodes is a
    void (its nodes: ``offset[s]`` up to the next brick's) are not read.
    """
    K = bricks.shape[0]
    for s in nb.prange(K):
        if s + 1 < K:
            hit = False
            for q in range(offset[s], offset[s + 1]):
                if void[node_body[q]]:
                    hit = True
                    break
            if not hit:
                continue
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    q = local[s, i, j, k]
                    if q >= 0 and void[node_body[offset[s] + q]]:
                        bricks[s, i, j, k] = -max(abs(bricks[s, i, j, k]), least)
