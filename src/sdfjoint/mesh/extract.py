"""Print mesh: marching cubes on the sparse grid.

The last geometric stage of the pipeline of Bächer et al. (2012): the carved
signed distance grid of the fabrication mesh (§3.1, §5.3) becomes a closed,
consistently oriented triangle mesh for printing. Marching cubes (the classic
256-case table) runs in parallel on blocks of one brick's cells, only where the
level is crossed (:mod:`sdfjoint.mesh._mc_kernels`); each lattice edge's vertex is
made once, so the mesh comes out welded and oriented outward (negative inside).
The files are written by :mod:`sdfjoint.mesh.write`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from . import _topology_kernels as _tk
from ..errors import SettingsError
from ..grid.sparse import BRICK, SparseGrid
from .write import MESH_SUFFIXES, write_mesh  # noqa: F401  (callers that import the writer from here)

__all__ = ["PrintMesh", "extract_mesh"]

#: Samples closer than this (in voxels) to the level are moved to level + it,
#: so that no marching cubes vertex lands exactly on a sample.
_NUDGE = 1e-3


@dataclass
class PrintMesh:
    """A triangle mesh for printing, in mm.

    Attributes
    ----------
    vertices : (N, 3) float64 ndarray
        Positions in mm.
    faces : (M, 3) int32 ndarray
        Triangles, counter-clockwise seen from outside (int64 only for meshes
        of more than 2**31 - 1 vertices).
    """

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3))
        index_t = np.int32 if len(self.vertices) < 2**31 - 1 else np.int64
        self.faces = np.ascontiguousarray(np.asarray(self.faces, dtype=index_t).reshape(-1, 3))

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def to_trimesh(self):
        """The mesh as a :class:`trimesh.Trimesh` (no processing, same arrays)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def volume(self) -> float:
        """Signed volume in mm^3 (divergence theorem; positive when oriented outward)."""
        if not len(self.faces):
            return 0.0
        return float(_tk.signed_volume(self.vertices, self.faces))

    def area(self) -> float:
        """Surface area in mm^2."""
        if not len(self.faces):
            return 0.0
        t = self.vertices[self.faces]
        return float(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum() / 2)

    def _vertex_faces(self):
        """Faces around each vertex (CSR), cached for the current ``faces`` array."""
        cache = self.__dict__.get("_vf_cache")
        if cache is None or cache[0] is not self.faces:
            cache = (self.faces, _tk.vertex_faces_csr(self.faces, len(self.vertices)))
            self.__dict__["_vf_cache"] = cache
        return cache[1]

    def is_watertight(self) -> bool:
        """Every edge shared by exactly two faces that traverse it in opposite directions."""
        if not len(self.faces):
            return False
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            return False
        cache = self.__dict__.get("_vf_cache")
        if cache is not None and cache[0] is self.faces:
            off, vf = cache[1]
            return int(_tk.star_edge_defects(self.faces, 0, len(self.vertices), off, vf)) == 0
        # not cached: the faces around a range of vertices at a time (a big mesh's whole
        # table would take 12 bytes a face), each directed edge checked at its tail
        nv = len(self.vertices)
        deg = np.zeros(nv + 1, dtype=np.int64)
        _tk._count_vertex_faces(self.faces, deg)  # no int64 copy of the faces, as bincount makes
        deg = deg[1:]
        chunks = max(1, -(-3 * len(self.faces) // (1 << 25)))
        step = -(-nv // chunks)
        for v0 in range(0, nv, step):
            v1 = min(nv, v0 + step)
            off = np.zeros(v1 - v0 + 1, dtype=np.int64)
            np.cumsum(deg[v0:v1], out=off[1:])
            vf = _tk.range_fill_vertex_faces(self.faces, v0, v1, off)
            if int(_tk.star_edge_defects(self.faces, v0, v1, off, vf)):
                return False
        return True

    def face_components(self) -> tuple[np.ndarray, int]:
        """Connected surface of each face (through shared edges) and how many there are."""
        if not len(self.faces):
            return np.zeros(0, dtype=np.int64), 0
        off, vf = self._vertex_faces()
        labels, n = _tk.face_components(self.faces, off, vf)
        return labels, int(n)

    def submesh(self, face_mask: np.ndarray) -> "PrintMesh":
        """The faces selected by ``face_mask`` with only the vertices they use."""
        return self._compact(self.faces[face_mask])

    def _compact(self, f: np.ndarray) -> "PrintMesh":
        """Faces ``f`` (of this mesh's vertices) with only the vertices they use, renumbered in order."""
        used = np.zeros(len(self.vertices), dtype=bool)
        used[f] = True
        remap = np.cumsum(used, dtype=np.int64) - 1
        return PrintMesh(self.vertices[used], remap[f])

    def split(self) -> list["PrintMesh"]:
        """Connected bodies (faces connected through shared edges), largest first."""
        m = len(self.faces)
        if m == 0:
            return []
        off, vf = self._vertex_faces()
        labels, n = _tk.face_components(self.faces, off, vf)
        if n == 1:
            return [PrintMesh(self.vertices.copy(), self.faces.copy())]
        order = np.argsort(labels, kind="stable")
        bounds = np.searchsorted(labels[order], np.arange(n + 1))
        out = []
        for b in range(n):
            out.append(self._compact(self.faces[order[bounds[b]:bounds[b + 1]]]))
        out.sort(key=lambda pm: -pm.n_faces)
        return out

    def solids(self) -> list["PrintMesh"]:
        """Printed parts: each outward shell together with the cavity walls it encloses.

        :meth:`split` gives connected surfaces; a part with an internal cavity
        (a socket around its ball, say) has two: its outer shell (positive
        volume) and the cavity wall (negative volume). Each cavity wall is
        given to the smallest shell that contains it (winding number at one of
        its vertices); shells are never merged. Largest volume first.
        """
        from .winding import winding_numbers

        comps = self.split()
        vols = np.array([c.volume() for c in comps])
        shells = [i for i in range(len(comps)) if vols[i] >= 0]
        groups = {i: [i] for i in shells}
        lo = {i: comps[i].vertices.min(axis=0) for i in shells}
        hi = {i: comps[i].vertices.max(axis=0) for i in shells}
        for j in range(len(comps)):
            if vols[j] >= 0:
                continue
            p = comps[j].vertices[:1]
            owner = None
            for i in sorted(shells, key=lambda i: vols[i]):
                if (p < lo[i]).any() or (p > hi[i]).any():
                    continue
                if winding_numbers(comps[i].vertices, comps[i].faces, p)[0] > 0.5:
                    owner = i
                    break
            if owner is None:  # an inverted shell of its own (should not happen)
                groups[j] = [j]
            else:
                groups[owner].append(j)
        out = []
        for members in groups.values():
            vs, fs, n = [], [], 0
            for j in members:
                vs.append(comps[j].vertices)
                fs.append(comps[j].faces + n)
                n += len(comps[j].vertices)
            out.append(PrintMesh(np.concatenate(vs), np.concatenate(fs)))
        out.sort(key=lambda pm: -pm.volume())
        return out


# --------------------------------------------------------------------------- #
# extraction
# --------------------------------------------------------------------------- #
def extract_mesh(
    grid: SparseGrid,
    *,
    level: float = 0.0,
    chunk_bricks: int = 4,
    progress: Optional[Callable[[str, float], None]] = None,
) -> PrintMesh:
    """Marching cubes (Lorensen & Cline's classic cases) print mesh of the level set ``grid == level``.

    Parameters
    ----------
    grid : SparseGrid
        Signed distance grid, negative inside (as built by
        :func:`sdfjoint.solid.fabrication.build_fabrication_grid` and carved).
    level : float, optional
        Iso value in mm (``< 0`` gives an inset surface).
    chunk_bricks : int, optional
        Must be >= 1; does not change the mesh (blocks of one brick's cells
        are polygonised in parallel).
    progress : callable, optional
        ``progress("extract", fraction)``.

    Returns
    -------
    PrintMesh
        Vertices in world mm, faces oriented outward. The mesh is closed
        (watertight) wherever the level set is: the lattice is padded with one
        layer of outside samples, so even a solid touching the lattice boundary
        is capped there.

    Notes
    -----
    Only blocks whose samples (bricks and tiles) hold values on both sides of
    the level are polygonised (:mod:`sdfjoint.mesh._mc_kernels`); tiles read as
    ``±band``. Every lattice edge that crosses the level gets one vertex,
    computed once by the block that owns it, so the mesh is welded as it is
    built. Samples within ``1e-3`` voxel of the level are moved just above it,
    so every vertex lies strictly inside its edge and no face is degenerate.
    Faces follow the field's gradient (counter-clockwise seen from the
    positive side); bodies with cavities keep inward-facing cavity walls.
    """
    from . import _mc_kernels as _mk

    cb = int(chunk_bricks)
    if cb < 1:
        raise SettingsError(f"chunk_bricks must be >= 1, got {chunk_bricks}")
    level = float(level)
    eps = _NUDGE * grid.voxel
    band32, level32, eps32 = np.float32(grid.band), np.float32(level), np.float32(eps)
    lo32 = level32 - eps32  # after nudging: value < lo32 -> inside, else outside (as the kernels)
    nbr = np.array(grid.index.shape, dtype=np.int64)

    # per brick: the inside bit of every sample, and does it hold samples inside / outside?
    neg = (grid.tile.astype(np.float32) * band32) < lo32
    pos = ~neg
    bits = np.empty((grid.n_bricks, BRICK * BRICK), dtype=np.uint8)
    if grid.n_bricks:
        flags = np.empty(grid.n_bricks, dtype=np.uint8)
        _mk.brick_bits(grid.bricks, level32, eps32, bits, flags)
        c = grid.coords
        neg[c[:, 0], c[:, 1], c[:, 2]] = (flags & 1) != 0
        pos[c[:, 0], c[:, 1], c[:, 2]] = (flags & 2) != 0
        del flags
    outside_neg = bool(band32 < lo32)  # samples beyond the lattice read +band
    pad = [(1, 1)] * 3
    negp = np.pad(neg, pad, constant_values=outside_neg)
    posp = np.pad(pos, pad, constant_values=not outside_neg)
    del neg, pos
    # block b (-1 .. nbr-1) reads the samples of bricks b and b + 1: padded p = b + 1 and p + 1
    for ax in range(3):
        lo_ = [slice(None)] * 3
        hi_ = [slice(None)] * 3
        lo_[ax] = slice(0, -1)
        hi_[ax] = slice(1, None)
        negp = negp[tuple(lo_)] | negp[tuple(hi_)]
        posp = posp[tuple(lo_)] | posp[tuple(hi_)]
    blocks = np.argwhere(negp & posp).astype(np.int64) - 1
    del negp, posp
    ntri, nedge, edge, tri, spread = _mk.pair_tables()
    nv = np.zeros(len(blocks), dtype=np.int64)
    nt = np.zeros(len(blocks), dtype=np.int64)
    rowmask = np.empty((len(blocks), BRICK * BRICK), dtype=np.int32)
    rowbase = np.empty((len(blocks), BRICK * BRICK), dtype=np.int16)
    if len(blocks):
        _mk.count_blocks(grid.index, grid.tile, bits, band32, level32, eps32, blocks, ntri, spread,
                         rowmask, rowbase, nv, nt)
    if progress is not None:
        progress("extract", 0.2)
    n_verts, n_faces = int(nv.sum()), int(nt.sum())
    if n_faces == 0:
        if progress is not None:
            progress("extract", 1.0)
        return PrintMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    # blocks without crossings (nv = nt = 0) add nothing: offsets as over the blocks kept
    voff = np.zeros(len(blocks), dtype=np.int64)
    toff = np.zeros(len(blocks), dtype=np.int64)
    np.cumsum(nv[:-1], out=voff[1:])
    np.cumsum(nt[:-1], out=toff[1:])
    block_map = np.full(tuple(nbr + 2), -1, dtype=np.int32)
    block_map[blocks[:, 0] + 1, blocks[:, 1] + 1, blocks[:, 2] + 1] = np.arange(len(blocks), dtype=np.int32)
    verts = np.empty((n_verts, 3), dtype=np.float64)
    faces = np.empty((n_faces, 3), dtype=np.int32 if n_verts < 2**31 - 1 else np.int64)
    missing = _mk.block_fill(grid.index, grid.tile, grid.bricks, bits, band32, level32, eps32, blocks,
                             block_map, rowmask, rowbase, nv, nt, voff, toff,
                             np.asarray(grid.origin, dtype=np.float64), float(grid.voxel),
                             ntri, nedge, edge, tri, verts, faces)
    if missing:  # cannot happen: every block with a crossing is in the list
        raise RuntimeError(f"marching cubes: {missing} edge crossings without a vertex")
    del rowmask, rowbase, block_map, bits
    mesh = PrintMesh(verts, faces)
    if progress is not None:
        progress("extract", 1.0)
    return mesh
