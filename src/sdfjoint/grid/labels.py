"""Connected bodies of a sparse grid's solid (values < 0, 6-connected voxels).

Used to count the separate bodies of the fabrication solid and the parts of the
carved character, and to say which part a point belongs to, without meshing.
Memory grows with the bricks (a 16-bit local label per brick voxel plus one node
per local component and per inside tile), not with the bounding box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _label_kernels as _k
from .sparse import SparseGrid


@dataclass
class Components:
    """Connected components of a grid's inside.

    Attributes
    ----------
    count : int
        Number of separate bodies.
    voxels : (count,) int64 ndarray
        Inside voxels of each body (tiles count ``BRICK**3``), largest first.
    """

    grid: SparseGrid
    local: np.ndarray
    offset: np.ndarray
    tile_node: np.ndarray
    node_body: np.ndarray
    count: int
    voxels: np.ndarray
    #: Inside voxels of every brick-local node (offset[s] + local label), for a later ``reuse``.
    local_size: np.ndarray | None = None

    def detached(self) -> "Components":
        """The same labels on a snapshot of the grid's layout (no values): the grid may change after."""
        g = self.grid
        snap = SparseGrid(g.voxel, g.origin.copy(), g.band, g.index.copy(), g.tile.copy(),
                          np.zeros((0,) + g.bricks.shape[1:], dtype=g.bricks.dtype), g.coords.copy())
        return Components(snap, self.local, self.offset, self.tile_node, self.node_body, self.count,
                          self.voxels, self.local_size)

    def body_of_surface_points(self, points: np.ndarray) -> np.ndarray:
        """Body of the inside corners of the voxel cell holding each point (mesh vertices), -1 if none."""
        g = self.grid
        f = np.floor(g.world_to_voxel(np.asarray(points, dtype=np.float64).reshape(-1, 3))).astype(np.int64)
        out = np.full(len(f), -1, dtype=np.int64)
        for n, (i, j, k) in enumerate(f):
            for di in (0, 1):
                for dj in (0, 1):
                    for dk in (0, 1):
                        node = _k._node(g.index, g.tile, self.local, self.offset, self.tile_node,
                                        i + di, j + dj, k + dk)
                        if node >= 0 and out[n] < 0:
                            out[n] = self.node_body[node]
        return out

    def representative_points(self) -> np.ndarray:
        """One world point inside each body (a voxel centre), (count, 3)."""
        g = self.grid
        B = g.bricks.shape[1]
        _, first = np.unique(self.node_body, return_index=True)  # one node per body, by body
        pts = np.empty((self.count, 3))
        n_local = len(self.node_body) - int((self.tile_node >= 0).sum())
        tiles = np.argwhere(self.tile_node >= 0)
        tile_ids = self.tile_node[self.tile_node >= 0]
        for body, node in enumerate(first):
            if node >= n_local:  # an inside tile: its first voxel
                abc = tiles[np.searchsorted(tile_ids, node)]
                pts[body] = g.voxel_to_world(abc * B)
            else:  # a brick's local component: one of its voxels
                s_ = int(np.searchsorted(self.offset, node, side="right") - 1)
                ijk = np.argwhere(self.local[s_] == node - self.offset[s_])[0]
                pts[body] = g.voxel_to_world(ijk + g.coords[s_] * B)
        return pts

    def body_of_points(self, points: np.ndarray) -> np.ndarray:
        """Body index (0 = largest) of the voxel nearest each point, -1 outside."""
        g = self.grid
        ijk = np.round(g.world_to_voxel(np.asarray(points, dtype=np.float64).reshape(-1, 3))).astype(np.int64)
        out = np.full(len(ijk), -1, dtype=np.int64)
        for n, (i, j, k) in enumerate(ijk):
            node = _k._node(g.index, g.tile, self.local, self.offset, self.tile_node, i, j, k)
            if node >= 0:
                out[n] = self.node_body[node]
        return out


def components(grid: SparseGrid, *, level: float = 0.0,
               reuse: "tuple[Components, np.ndarray] | None" = None, in_place: bool = False) -> Components:
    """Label the connected bodies of ``grid``'s solid {value < level}.

    ``reuse=(earlier, changed)``: ``earlier`` labels (same level) of a grid whose
    bricks hold the same values as ``grid``'s except where the brick-lattice
    mask ``changed`` is set (a carve's touched bricks): the other bricks' local
    labels are copied instead of recomputed. ``in_place``: the new labels are
    written over ``earlier``'s (no second label array; ``earlier`` is spent),
    which works when ``grid``'s pool is ``earlier``'s compacted (every kept
    brick at or before its earlier slot, :meth:`SparseGrid.compact`);
    otherwise they are copied.
    """
    K = grid.n_bricks
    counts = np.zeros(K, dtype=np.int64)
    sizes = np.empty((K, _k.NSIZE), dtype=np.int32)
    src = np.full(K, -1, dtype=np.int64)
    prev_local, prev_counts = np.empty((0,) + grid.bricks.shape[1:], dtype=np.int16), counts[:0]
    prev_size, prev_offset = counts[:0], counts[:0]
    local = None
    if reuse is not None and K and reuse[0].local_size is not None:
        prev, changed = reuse
        c = grid.coords
        pi = prev.grid.index[c[:, 0], c[:, 1], c[:, 2]].astype(np.int64)
        src = np.where(changed[c[:, 0], c[:, 1], c[:, 2]], -1, pi)
        prev_local, prev_size, prev_offset = prev.local, prev.local_size, prev.offset
        prev_counts = np.diff(np.append(prev.offset, len(prev.local_size)))
        kept = np.flatnonzero(src >= 0)
        if in_place and K <= len(prev.local) and bool((src[kept] >= kept).all()):
            local = prev.local[:K]
            _k.move_labels(local, src)
    copy = local is None
    if copy:
        local = np.empty((K,) + (grid.bricks.shape[1:]), dtype=np.int16)
    if K:
        _k.local_labels(grid.bricks, np.float32(level), local, counts, src, prev_local, prev_counts, sizes,
                        _k.RUNS, _k.NRUN, copy)
    offset = np.zeros(K, dtype=np.int64)
    if K:
        offset[1:] = np.cumsum(counts)[:-1]
    n_local = int(counts.sum())
    inside_tiles = (grid.index < 0) & (grid.tile < 0)
    tile_node = np.full(grid.index.shape, -1, dtype=np.int64)
    nt = int(inside_tiles.sum())
    tile_node[inside_tiles] = n_local + np.arange(nt)
    parent = np.arange(n_local + nt, dtype=np.int64)
    coords = grid.coords.astype(np.int64, order="C")  # C order: one compiled kernel for every grid
    _k.global_union_parallel(grid.index, local, offset, counts, tile_node, coords, parent)
    root = np.empty_like(parent)
    _k.roots(parent, root)
    # voxel count per node
    size = _k.node_sizes(local, offset, counts, src, sizes, prev_size, prev_offset, n_local + nt)
    del sizes
    size[n_local:] = grid.bricks.shape[1] ** 3
    uniq, inv = np.unique(root, return_inverse=True)
    body_size = np.bincount(inv, weights=size).astype(np.int64)
    order = np.argsort(-body_size, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    node_body = rank[inv]
    return Components(grid, local, offset, tile_node, node_body, int(len(uniq)), body_size[order],
                      size[:n_local].copy())


def set_bodies_outside(grid: SparseGrid, comps: Components, drop: np.ndarray) -> None:
    """Set the inside voxels and inside tiles of bodies ``drop`` outside, in place (then compact)."""
    if len(drop) == 0:
        return
    dropped = np.zeros(comps.count, dtype=np.bool_)
    dropped[drop] = True
    if grid.n_bricks:
        _k.set_body_voxels(grid.bricks, comps.local, comps.offset, comps.node_body.astype(np.int64), dropped,
                           np.float32(1.0), np.float32(0.0))
    tiles = comps.tile_node >= 0
    if tiles.any():
        kill = tiles.copy()
        kill[tiles] = dropped[comps.node_body[comps.tile_node[tiles]]]
        grid.tile[kill] = 1
    grid.compact()


def drop_bodies(grid: SparseGrid, comps: Components, drop: np.ndarray) -> Components:
    """Set bodies ``drop`` of ``comps`` (the labels of ``grid``) outside, in place, and label again.

    Only the bricks that held a dropped body are labelled from their values;
    the others keep their labels, moved in place as the grid's pool is
    compacted (``comps`` is spent). The same result as :func:`components` of
    the changed grid: removing whole bodies neither joins nor splits the rest.
    """
    drop = np.asarray(drop, dtype=np.int64)
    if len(drop) == 0:
        return comps
    if comps.local_size is None or comps.grid is not grid:
        set_bodies_outside(grid, comps, drop)
        return components(grid)
    dropped = np.zeros(comps.count, dtype=np.bool_)
    dropped[drop] = True
    n_local = len(comps.local_size)
    per_brick = np.diff(np.append(comps.offset, n_local))
    slots = np.repeat(np.arange(len(per_brick)), per_brick)[dropped[comps.node_body[:n_local]]]
    changed = np.zeros(grid.index.shape, dtype=np.bool_)
    c = grid.coords[slots]
    changed[c[:, 0], c[:, 1], c[:, 2]] = True
    earlier = comps.detached()  # the layout before compacting
    set_bodies_outside(grid, comps, drop)
    return components(grid, reuse=(earlier, changed), in_place=True)
