"""numba kernels: parallel marching cubes over a sparse grid's blocks (private; see extract.py).

The lattice of samples is cut into *blocks* of ``B**3`` cells: block ``b``
holds the cells whose lower corner lies in ``B*b .. B*b + B - 1`` (blocks
``-1 .. nbr - 1`` along each axis, so that the layer of outside samples at
``-1`` and ``n`` closes solids touching the lattice boundary). A block owns the
lattice edges that start at one of its cells' lower corners, so every edge
crossing of the level gets exactly one vertex, numbered by its owner:

1. ``count_blocks``: crossing edges owned and triangles of every block;
2. (prefix sums in numpy give each block its first vertex and triangle);
3. ``block_vertices``: the owned vertices (linear interpolation along the
   edge, as Lorensen & Cline 1987) and, for the edges on the block's three
   lower faces (the ones the -x/-y/-z neighbours' cells also use), their
   ranks in a small per-block table;
4. ``block_triangles``: each cell's triangles from the case table, with
   vertex ids from the block itself or from its neighbour's lower-face table.

The mesh comes out welded (one vertex per lattice edge), indexed, and
consistently oriented; no chunk seams, no sort.

The case table is the classic 256-case table (``casesClassic`` of Lewiner et
al. 2003, imported from scikit-image as data). It decides a cube face's
ambiguity from the face's own four corners, the same way in both cubes that
share it, so the surface is closed and every edge has exactly two faces.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._grid_kernels import B

B1 = B + 1

# Corner offsets (x, y, z) of the classic table's cube corners 0..7.
_CORNERS = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                     (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], dtype=np.int64)
# Edges 0..11: lower corner offset (x, y, z) and axis.
_EDGES = np.array([(0, 0, 0, 0), (1, 0, 0, 1), (0, 1, 0, 0), (0, 0, 0, 1),
                   (0, 0, 1, 0), (1, 0, 1, 1), (0, 1, 1, 0), (0, 0, 1, 1),
                   (0, 0, 0, 2), (1, 0, 0, 2), (1, 1, 0, 2), (0, 1, 0, 2)], dtype=np.int64)


def case_table() -> tuple[np.ndarray, np.ndarray]:
    """(256, 16) int8 triangle table (edge ids, -1 terminated) and (256,) triangle counts."""
    import base64

    from skimage.measure import _marching_cubes_lewiner_luts as luts

    shape, text = luts.CASESCLASSIC
    tab = np.frombuffer(base64.decodebytes(text.encode("utf-8")), dtype=np.int8).reshape(shape).copy()
    ntri = np.array([int((row >= 0).sum()) // 3 for row in tab], dtype=np.int64)
    return tab, ntri


@nb.njit(cache=True, inline="always")
def _gather(index, tile, bricks, band, level, eps, b0, b1, b2, out):
    """Samples ``B*b .. B*b + B`` of the block (tiles and outside filled in), nudged off the level."""
    nb0, nb1, nb2 = index.shape
    hi = level + eps
    lo = level - eps
    for di in range(2):
        a = b0 + di
        xs = 0 if di == 0 else B
        xe = B if di == 0 else B1
        for dj in range(2):
            bb = b1 + dj
            ys = 0 if dj == 0 else B
            ye = B if dj == 0 else B1
            for dk in range(2):
                c = b2 + dk
                zs = 0 if dk == 0 else B
                ze = B if dk == 0 else B1
                s = -1
                tv = band
                if a >= 0 and bb >= 0 and c >= 0 and a < nb0 and bb < nb1 and c < nb2:
                    s = index[a, bb, c]
                    if s < 0:
                        tv = band * tile[a, bb, c]
                for x in range(xs, xe):
                    for y in range(ys, ye):
                        for z in range(zs, ze):
                            v = tv if s < 0 else bricks[s, x - xs, y - ys, z - zs]
                            if v >= lo and v < hi:
                                v = hi
                            out[x, y, z] = v


@nb.njit(cache=True, inline="always")
def _cube_index(v, x, y, z, level):
    c = 0
    if v[x, y, z] < level:
        c |= 1
    if v[x + 1, y, z] < level:
        c |= 2
    if v[x + 1, y + 1, z] < level:
        c |= 4
    if v[x, y + 1, z] < level:
        c |= 8
    if v[x, y, z + 1] < level:
        c |= 16
    if v[x + 1, y, z + 1] < level:
        c |= 32
    if v[x + 1, y + 1, z + 1] < level:
        c |= 64
    if v[x, y + 1, z + 1] < level:
        c |= 128
    return c


@nb.njit(cache=True, parallel=True)
def count_blocks(index, tile, bricks, band, level, eps, blocks, ntri_table, nv, nt):
    """Per block: crossing edges it owns (``nv``) and triangles of its cells (``nt``)."""
    nblk = blocks.shape[0]
    nchunk = (nblk + 63) // 64
    for ch in nb.prange(nchunk):
        v = np.empty((B1, B1, B1), dtype=np.float32)
        for q in range(ch * 64, min(nblk, ch * 64 + 64)):
            _gather(index, tile, bricks, band, level, eps, blocks[q, 0], blocks[q, 1], blocks[q, 2], v)
            cv = 0
            ct = 0
            for x in range(B):
                for y in range(B):
                    for z in range(B):
                        ins = v[x, y, z] < level
                        if (v[x + 1, y, z] < level) != ins:
                            cv += 1
                        if (v[x, y + 1, z] < level) != ins:
                            cv += 1
                        if (v[x, y, z + 1] < level) != ins:
                            cv += 1
                        ct += ntri_table[_cube_index(v, x, y, z, level)]
            nv[q] = cv
            nt[q] = ct


@nb.njit(cache=True, inline="always")
def _own_ranks(v, level, own):
    """own[x, y, z, axis] = rank of the block's crossing edge among those it owns, -1 if none."""
    r = 0
    for x in range(B):
        for y in range(B):
            for z in range(B):
                ins = v[x, y, z] < level
                own[x, y, z, 0] = -1
                own[x, y, z, 1] = -1
                own[x, y, z, 2] = -1
                if (v[x + 1, y, z] < level) != ins:
                    own[x, y, z, 0] = r
                    r += 1
                if (v[x, y + 1, z] < level) != ins:
                    own[x, y, z, 1] = r
                    r += 1
                if (v[x, y, z + 1] < level) != ins:
                    own[x, y, z, 2] = r
                    r += 1


@nb.njit(cache=True, parallel=True)
def block_vertices(index, tile, bricks, band, level, eps, blocks, voff, origin, voxel, verts, face_rank):
    """Owned vertices of every block (world mm) and ranks of the edges on its lower faces.

    ``face_rank[q, f, u, w, s]``: face ``f`` (local coordinate ``f`` == 0),
    ``u, w`` the other two local coordinates in axis order, ``s`` which of the
    other two axes the edge runs along.
    """
    nblk = blocks.shape[0]
    nchunk = (nblk + 63) // 64
    for ch in nb.prange(nchunk):
        v = np.empty((B1, B1, B1), dtype=np.float32)
        own = np.empty((B, B, B, 3), dtype=np.int32)
        for q in range(ch * 64, min(nblk, ch * 64 + 64)):
            b0 = blocks[q, 0]
            b1 = blocks[q, 1]
            b2 = blocks[q, 2]
            _gather(index, tile, bricks, band, level, eps, b0, b1, b2, v)
            _own_ranks(v, level, own)
            base = voff[q]
            for x in range(B):
                for y in range(B):
                    for z in range(B):
                        for a in range(3):
                            r = own[x, y, z, a]
                            if r < 0:
                                continue
                            v0 = v[x, y, z]
                            if a == 0:
                                v1 = v[x + 1, y, z]
                            elif a == 1:
                                v1 = v[x, y + 1, z]
                            else:
                                v1 = v[x, y, z + 1]
                            t = (np.float64(level) - v0) / (np.float64(v1) - v0)
                            px = float(B * b0 + x)
                            py = float(B * b1 + y)
                            pz = float(B * b2 + z)
                            if a == 0:
                                px += t
                            elif a == 1:
                                py += t
                            else:
                                pz += t
                            g = base + r
                            verts[g, 0] = origin[0] + voxel * px
                            verts[g, 1] = origin[1] + voxel * py
                            verts[g, 2] = origin[2] + voxel * pz
            for u in range(B):
                for w in range(B):
                    face_rank[q, 0, u, w, 0] = own[0, u, w, 1]
                    face_rank[q, 0, u, w, 1] = own[0, u, w, 2]
                    face_rank[q, 1, u, w, 0] = own[u, 0, w, 0]
                    face_rank[q, 1, u, w, 1] = own[u, 0, w, 2]
                    face_rank[q, 2, u, w, 0] = own[u, w, 0, 0]
                    face_rank[q, 2, u, w, 1] = own[u, w, 0, 1]


@nb.njit(cache=True, parallel=True)
def block_triangles(index, tile, bricks, band, level, eps, blocks, block_map, voff, toff,
                    face_rank, tri_table, edges, faces):
    """Triangles of every block's cells, with welded vertex ids; returns the number of
    edge references that found no vertex (0 unless the block list is incomplete)."""
    nblk = blocks.shape[0]
    nchunk = (nblk + 63) // 64
    missing = 0
    for ch in nb.prange(nchunk):
        v = np.empty((B1, B1, B1), dtype=np.float32)
        own = np.empty((B, B, B, 3), dtype=np.int32)
        ids = np.empty(12, dtype=np.int64)
        bad = 0
        for q in range(ch * 64, min(nblk, ch * 64 + 64)):
            b0 = blocks[q, 0]
            b1 = blocks[q, 1]
            b2 = blocks[q, 2]
            _gather(index, tile, bricks, band, level, eps, b0, b1, b2, v)
            _own_ranks(v, level, own)
            t = toff[q]
            for x in range(B):
                for y in range(B):
                    for z in range(B):
                        c = _cube_index(v, x, y, z, level)
                        if c == 0 or c == 255:
                            continue
                        for e in range(12):
                            ids[e] = -1
                        m = 0
                        while m < 16 and tri_table[c, m] >= 0:
                            for corner in range(3):
                                e = tri_table[c, m + corner]
                                if ids[e] < 0:
                                    lx = x + edges[e, 0]
                                    ly = y + edges[e, 1]
                                    lz = z + edges[e, 2]
                                    a = edges[e, 3]
                                    if lx < B and ly < B and lz < B:
                                        r = own[lx, ly, lz, a]
                                        g = voff[q] + r if r >= 0 else -1
                                    else:
                                        ox = 1 if lx >= B else 0
                                        oy = 1 if ly >= B else 0
                                        oz = 1 if lz >= B else 0
                                        nq = block_map[b0 + 1 + ox, b1 + 1 + oy, b2 + 1 + oz]
                                        g = -1
                                        if nq >= 0:
                                            lx -= B * ox
                                            ly -= B * oy
                                            lz -= B * oz
                                            if ox == 1:
                                                r = face_rank[nq, 0, ly, lz, 0 if a == 1 else 1]
                                            elif oy == 1:
                                                r = face_rank[nq, 1, lx, lz, 0 if a == 0 else 1]
                                            else:
                                                r = face_rank[nq, 2, lx, ly, 0 if a == 0 else 1]
                                            if r >= 0:
                                                g = voff[nq] + r
                                    if g < 0:
                                        bad += 1
                                        g = 0
                                    ids[e] = g
                            # the classic table's winding with bit = inside gives inward
                            # normals: store (0, 2, 1) so faces turn counter-clockwise outward
                            faces[t, 0] = ids[tri_table[c, m]]
                            faces[t, 1] = ids[tri_table[c, m + 2]]
                            faces[t, 2] = ids[tri_table[c, m + 1]]
                            t += 1
                            m += 3
        missing += bad
    return missing


@nb.njit(cache=True, parallel=True)
def brick_min_max(bricks, bmin, bmax):
    """Smallest and largest value of every brick."""
    for s in nb.prange(bricks.shape[0]):
        lo = np.inf
        hi = -np.inf
        br = bricks[s]
        for x in range(B):
            for y in range(B):
                for z in range(B):
                    w = br[x, y, z]
                    if w < lo:
                        lo = w
                    if w > hi:
                        hi = w
        bmin[s] = lo
        bmax[s] = hi
