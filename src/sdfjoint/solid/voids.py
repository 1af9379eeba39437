"""Sealed voids of the fabrication solid (§3.1): find them and make them solid.

A *sealed void* is a connected region of the outside (values > 0,
6-connected voxels) that does not reach the edge of the grid: a cavity
enclosed by the solid. Characters get them from closed inner shells (a mouth
or helmet modelled as a closed surface inside the body) and from overlapping
pieces whose union encloses a pocket. A printer cannot clear them: resin and
PolyJet printers trap liquid resin or support material inside. The paper's
fabrication mesh is one "manifold, closed surface mesh" unifying the input's
components (§3.1); :func:`fill_voids` makes the grid's solid have no other
boundary than its outer one.

The outside's bodies are labelled by :func:`sdfjoint.grid.labels.components` on
the negated grid (its inside is the original outside); every body that holds
a tile or corner voxel on the lattice's boundary is the exterior, every other
one is a void and is set inside (its voxels take ``-|value|``, at least half
a voxel deep, its tiles become inside tiles). Sign convention: negative inside, millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grid.sparse import SparseGrid


@dataclass
class VoidFill:
    """What :func:`fill_voids` found and did.

    Attributes
    ----------
    count : int
        Sealed voids found.
    volume_mm3 : float
        Their total volume (voxels times voxel³).
    filled : bool
        Whether they were made solid (False when only counted).
    largest_mm3 : float
        Volume of the largest void (0 when there is none).
    """

    count: int
    volume_mm3: float
    filled: bool
    largest_mm3: float = 0.0

    def to_json(self) -> dict:
        return {"count": self.count, "volume_mm3": round(self.volume_mm3, 3),
                "largest_mm3": round(self.largest_mm3, 3), "filled": self.filled}


def _exterior_bodies(grid: SparseGrid, comps) -> set[int]:
    """Bodies of ``comps`` (labels of the negated grid) that reach the lattice's boundary."""
    out: set[int] = set()
    tn = comps.tile_node
    faces = [tn[0], tn[-1], tn[:, 0], tn[:, -1], tn[:, :, 0], tn[:, :, -1]]
    nodes = np.concatenate([f.ravel() for f in faces])
    nodes = nodes[nodes >= 0]
    out.update(int(b) for b in np.unique(comps.node_body[nodes]))
    n = np.array(grid.shape) - 1
    corners = np.array([[a, b, c] for a in (0, n[0]) for b in (0, n[1]) for c in (0, n[2])], dtype=np.float64)
    body = comps.body_of_points(grid.voxel_to_world(corners))
    out.update(int(b) for b in body if b >= 0)
    return out


def fill_voids(grid: SparseGrid, *, fill: bool = True) -> VoidFill:
    """Find the sealed voids of ``grid``'s solid and, with ``fill``, make them solid in place.

    Parameters
    ----------
    grid : SparseGrid
        A signed distance grid (mm, negative inside); changed in place when
        ``fill`` is set and a void exists.
    fill : bool
        Make the voids solid; otherwise only count them.

    Returns
    -------
    VoidFill
    """
    from ..grid import _label_kernels as _lk
    from ..grid.labels import components

    # the outside, zero samples included, labelled as the inside of the negated grid
    grid.bricks *= np.float32(-1.0)
    grid.tile *= np.int8(-1)
    try:
        comps = components(grid, level=_ZERO_INCLUDED)
    finally:
        grid.bricks *= np.float32(-1.0)
        grid.tile *= np.int8(-1)
    exterior = _exterior_bodies(grid, comps)
    voids = np.array([b for b in range(comps.count) if b not in exterior], dtype=np.int64)
    vol = comps.voxels[voids].astype(np.float64) * grid.voxel ** 3 if len(voids) else np.zeros(0)
    if fill and len(voids):
        void = np.zeros(comps.count, dtype=np.bool_)
        void[voids] = True
        if grid.n_bricks:
            _lk.set_body_voxels(grid.bricks, comps.local, comps.offset, comps.node_body.astype(np.int64), void,
                                np.float32(-1.0), np.float32(_LEAST * grid.voxel))
        tiles = comps.tile_node >= 0
        if tiles.any():
            fill_t = tiles.copy()
            fill_t[tiles] = void[comps.node_body[comps.tile_node[tiles]]]
            grid.tile[fill_t] = -1
        grid.compact()
    return VoidFill(count=int(len(voids)), volume_mm3=float(vol.sum()), filled=bool(fill and len(voids)),
                    largest_mm3=float(vol.max()) if len(vol) else 0.0)


#: Level of the negated grid's labelling: just above 0, so samples exactly on the surface count as outside.
_ZERO_INCLUDED = 1e-30
#: Least depth (in voxels) of a filled sample: a filled cavity leaves no sample near the level
#: (marching cubes moves samples within 1e-3 voxel of it, sdfjoint.mesh.extract).
_LEAST = 0.5
