"""numba kernels: parallel marching cubes over a sparse grid's blocks (private; see extract.py).

The lattice of samples is cut into *blocks* of ``B**3`` cells: block ``b``
holds the cells whose lower corner lies in ``B*b .. B*b + B - 1`` (blocks
``-1 .. nbr - 1`` along each axis, so that the layer of outside samples at
``-1`` and ``n`` closes solids touching the lattice boundary). A block owns the
lattice edges that start at one of its cells' lower corners, so every edge
crossing of the level gets exactly one vertex, numbered by its owner in the
order (cell x, y, z; edge axis):

0. ``brick_bits``: the inside bits of every brick, one byte per row of ``B``
   samples along z, and whether the brick holds samples on each side (bricks
   with one sign only, and tiles, are never read again);
1. ``count_blocks``: from those bytes, every block's ``(B+1)**2`` rows of
   ``B+1`` bits, the crossing edges of each row as a 24-bit mask (bit
   ``3 z + axis``) with the row's first rank, and the block's numbers of
   vertices and triangles;
2. (prefix sums in numpy give each block its first vertex and triangle);
3. ``block_fill``: the owned vertices (linear interpolation along the edge, as
   Lorensen & Cline 1987) and every cell's triangles; a vertex id is the
   owner's first vertex + its row's rank + the crossings before it in the row
   (a popcount), so an edge on an upper face is looked up in the neighbour's
   row masks directly.

Only cells with corners on both sides are visited (found by bit operations on
whole rows). The mesh comes out welded (one vertex per lattice edge), indexed,
and consistently oriented; no chunk seams, no sort.

The case table is the classic 256-case table (``casesClassic`` of Lewiner et
al. 2003, imported from scikit-image as data). It decides a cube face's
ambiguity from the face's own four corners, the same way in both cubes that
share it, so the surface is closed and every edge has exactly two faces.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from llvmlite import ir
from numba.extending import intrinsic

from ..grid._kernels import B

B1 = B + 1
assert B == 8, "row masks hold one byte per row"

# Corner offsets (x, y, z) of the classic table's cube corners 0..7.
_CORNERS = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                     (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], dtype=np.int64)
# Edges 0..11: lower corner offset (x, y, z) and axis.
_EDGES = np.array([(0, 0, 0, 0), (1, 0, 0, 1), (0, 1, 0, 0), (0, 0, 0, 1),
                   (0, 0, 1, 0), (1, 0, 1, 1), (0, 1, 1, 0), (0, 0, 1, 1),
                   (0, 0, 0, 2), (1, 0, 0, 2), (1, 1, 0, 2), (0, 1, 0, 2)], dtype=np.int64)


@intrinsic
def _popc(typingctx, x):
    """Number of set bits (LLVM ctpop)."""
    def codegen(context, builder, sig, args):
        return builder.ctpop(args[0])
    return x(x), codegen


@intrinsic
def _ctz(typingctx, x):
    """Index of the lowest set bit (LLVM cttz; x != 0)."""
    def codegen(context, builder, sig, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))
    return x(x), codegen


def case_table() -> tuple[np.ndarray, np.ndarray]:
    """(256, 16) int8 triangle table (edge ids, -1 terminated) and (256,) triangle counts."""
    import base64

    from skimage.measure import _marching_cubes_lewiner_luts as luts

    shape, text = luts.CASESCLASSIC
    tab = np.frombuffer(base64.decodebytes(text.encode("utf-8")), dtype=np.int8).reshape(shape).copy()
    ntri = np.array([int((row >= 0).sum()) // 3 for row in tab], dtype=np.int64)
    return tab, ntri


_TABLES = None


def pair_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The case table indexed by *pair code* ``p`` (two bits, z and z + 1, per corner column).

    ``p`` packs the inside bits of a cell's corner columns (x, y), (x+1, y),
    (x+1, y+1), (x, y+1) as two bits each (lower, upper), which is how the row
    masks give them; ``case[p]`` is the classic case index. Per ``p``:
    ``ntri`` triangles, ``nedge`` distinct edges ``edge[p, j]`` (packed
    ``dx | dy << 1 | dz << 2 | axis << 3``), and ``tri[p, 3 t + k]`` the corner
    ``k`` of triangle ``t`` as an index into those edges, already in the
    outward order (0, 2, 1) of the classic table's inward winding.
    """
    global _TABLES
    if _TABLES is None:
        tab, ntri_c = case_table()
        col = (0, 1, 2, 3)  # corner of each column at z; corner + 4 at z + 1
        case = np.zeros(256, dtype=np.int64)
        for p in range(256):
            c = 0
            for k, corner in enumerate(col):
                if (p >> (2 * k)) & 1:
                    c |= 1 << corner
                if (p >> (2 * k + 1)) & 1:
                    c |= 1 << (corner + 4)
            case[p] = c
        ntri = ntri_c[case].copy()
        nedge = np.zeros(256, dtype=np.int64)
        edge = np.zeros((256, 12), dtype=np.int64)
        tri = np.zeros((256, 15), dtype=np.int64)
        for p in range(256):
            row = [int(e) for e in tab[case[p]] if e >= 0]
            used: list[int] = []
            for e in row:
                if e not in used:
                    used.append(e)
            nedge[p] = len(used)
            for j, e in enumerate(used):
                dx, dy, dz, a = _EDGES[e]
                edge[p, j] = dx | (dy << 1) | (dz << 2) | (a << 3)
            for t in range(len(row) // 3):
                for k, src in enumerate((0, 2, 1)):
                    tri[p, 3 * t + k] = used.index(row[3 * t + src])
        spread = np.zeros(256, dtype=np.int64)  # bit i -> bit 3 i
        for m in range(256):
            spread[m] = sum(1 << (3 * i) for i in range(8) if (m >> i) & 1)
        _TABLES = (ntri, nedge, edge, tri, spread)
    return _TABLES


@nb.njit(cache=True, parallel=True)
def brick_bits(bricks, level, eps, bits, flags):
    """Inside bits of every brick (after nudging: value < level - eps).

    ``bits[s, x*B + y]`` bit z: sample (x, y, z) of brick ``s`` is inside;
    ``flags[s]`` bit 0: the brick holds an inside sample, bit 1: an outside one.
    """
    lo = level - eps
    for s in nb.prange(bricks.shape[0]):
        anyin = 0
        allin = 0xFF
        for x in range(B):
            for y in range(B):
                m = 0
                for z in range(B):
                    if bricks[s, x, y, z] < lo:
                        m |= 1 << z
                bits[s, x * B + y] = m
                anyin |= m
                allin &= m
        f = 0
        if anyin != 0:
            f |= 1
        if allin != 0xFF:
            f |= 2
        flags[s] = f


@nb.njit(cache=True)
def _slots(index, tile, band, b0, b1, b2, sl, tv):
    """Slots of the 2x2x2 bricks a block reads (-1: tile or outside) and their tile values."""
    nb0, nb1, nb2 = index.shape
    for i in range(8):
        a = b0 + (i & 1)
        bb = b1 + ((i >> 1) & 1)
        c = b2 + (i >> 2)
        s = -1
        t = band
        if a >= 0 and bb >= 0 and c >= 0 and a < nb0 and bb < nb1 and c < nb2:
            s = index[a, bb, c]
            if s < 0:
                t = band * tile[a, bb, c]
        sl[i] = s
        tv[i] = t


@nb.njit(cache=True)
def _rows(bits, sl, tv, lo, rows):
    """rows[x, y] bit z (x, y, z = 0 .. B): the block's sample (x, y, z) is inside."""
    tm = np.empty(8, dtype=np.int64)
    for i in range(8):
        tm[i] = 0x1FF if tv[i] < lo else 0
    for x in range(B1):
        for y in range(B1):
            i = (x >> 3) | ((y >> 3) << 1)
            k = (x & 7) * B + (y & 7)
            s = sl[i]
            if s >= 0:
                r = np.int64(bits[s, k])
            else:
                r = tm[i] & 0xFF
            s2 = sl[i | 4]
            if s2 >= 0:
                r |= (np.int64(bits[s2, k]) & 1) << 8
            else:
                r |= (tm[i | 4] & 1) << 8
            rows[x, y] = r


@nb.njit(cache=True)
def _row_quad(rows, x, y):
    """The inside bits of rows (x, y), (x + 1, y), (x, y + 1) and (x + 1, y + 1): a column of cells."""
    return rows[x, y], rows[x + 1, y], rows[x, y + 1], rows[x + 1, y + 1]


@nb.njit(cache=True)
def _crossed_cells(r, rx, ry, rxy):
    """Bit z set where cell z of a column (rows r, rx, ry, rxy of inside bits at
    (x, y), (x+1, y), (x, y+1), (x+1, y+1)) has corners of both signs."""
    a4 = r & rx & ry & rxy
    o4 = r | rx | ry | rxy
    return (o4 | (o4 >> 1)) & ~(a4 & (a4 >> 1)) & 0xFF


@nb.njit(cache=True)
def _cell_case(r, rx, ry, rxy, z):
    """The marching-cubes case (8 corner bits) of cell z of that column."""
    return (((r >> z) & 3) | (((rx >> z) & 3) << 2) | (((rxy >> z) & 3) << 4)
            | (((ry >> z) & 3) << 6))


@nb.njit(cache=True, parallel=True)
def count_blocks(index, tile, bits, band, level, eps, blocks, ntri, spread, rowmask, rowbase, nv, nt):
    """Per block: row crossing masks and first ranks, vertices owned (``nv``) and triangles (``nt``).

    ``rowmask[q, x*B + y]`` bit ``3 z + a``: the edge from sample (x, y, z)
    along axis ``a`` crosses the level; ``rowbase[q, x*B + y]``: crossings of
    the rows before it.
    """
    lo = level - eps
    nblk = blocks.shape[0]
    nchunk = (nblk + 63) // 64
    for ch in nb.prange(nchunk):
        rows = np.empty((B1, B1), dtype=np.int64)
        sl = np.empty(8, dtype=np.int64)
        tv = np.empty(8, dtype=np.float32)
        for q in range(ch * 64, min(nblk, ch * 64 + 64)):
            _slots(index, tile, band, blocks[q, 0], blocks[q, 1], blocks[q, 2], sl, tv)
            _rows(bits, sl, tv, lo, rows)
            cv = 0
            ct = 0
            for x in range(B):
                for y in range(B):
                    r, rx, ry, rxy = _row_quad(rows, x, y)
                    m = (spread[(r ^ rx) & 0xFF] | (spread[(r ^ ry) & 0xFF] << 1)
                         | (spread[(r ^ (r >> 1)) & 0xFF] << 2))
                    k = x * B + y
                    rowmask[q, k] = m
                    rowbase[q, k] = cv
                    cv += _popc(m)
                    act = _crossed_cells(r, rx, ry, rxy)
                    while act != 0:
                        z = _ctz(act)
                        act &= act - 1
                        p = _cell_case(r, rx, ry, rxy, z)
                        ct += ntri[p]
            nv[q] = cv
            nt[q] = ct


@nb.njit(cache=True)
def _value(bricks, sl, tv, lo, hi, x, y, z):
    """Nudged sample (x, y, z = 0 .. B) of a block."""
    i = (x >> 3) | ((y >> 3) << 1) | ((z >> 3) << 2)
    s = sl[i]
    v = tv[i] if s < 0 else bricks[s, x & 7, y & 7, z & 7]
    return hi if (v >= lo) & (v < hi) else v


_AXIS0 = sum(1 << (3 * z) for z in range(B))  # row mask bits of the edges along x
_AXIS1 = _AXIS0 << 1


@nb.njit(cache=True)
def _load_row(bricks, sl, tv, lo, hi, x, y, out, off, n):
    """out[off + z] = nudged sample (x, y, z) of a block, z = 0 .. n - 1 (x, y <= B, n <= B + 1)."""
    i = (x >> 3) | ((y >> 3) << 1)
    s = sl[i]
    if s >= 0:
        xi = x & 7
        yi = y & 7
        for z in range(B):
            v = bricks[s, xi, yi, z]
            out[off + z] = hi if (v >= lo) & (v < hi) else v
    else:
        v = tv[i]
        v = hi if (v >= lo) & (v < hi) else v
        for z in range(B):
            out[off + z] = v
    if n > B:
        out[off + B] = _value(bricks, sl, tv, lo, hi, x, y, B)


@nb.njit(cache=True)
def _fill_block(q, index, tile, bricks, bits, band, level, eps, blocks, block_map, rowmask, rowbase,
                nt, voff, toff, origin, voxel, ntri, nedge, edge, tri, verts, faces,
                rows, sl, tv, nbq, ids, vals, pos):
    """Vertices and triangles of block ``q``; returns its edge references without a vertex."""
    lo = level - eps
    hi = level + eps
    lev = np.float64(level)
    b0 = blocks[q, 0]
    b1 = blocks[q, 1]
    b2 = blocks[q, 2]
    _slots(index, tile, band, b0, b1, b2, sl, tv)
    g = voff[q]
    for k in range(B * B):
        m = np.int64(rowmask[q, k])
        if m == 0:
            continue
        x = k >> 3
        y = k & 7
        # the row's samples z = 0 .. B and those of rows x + 1 and y + 1 (z < B), nudged
        _load_row(bricks, sl, tv, lo, hi, x, y, vals, 0, B1)
        if m & _AXIS0:
            _load_row(bricks, sl, tv, lo, hi, x + 1, y, vals, B1, B)
        if m & _AXIS1:
            _load_row(bricks, sl, tv, lo, hi, x, y + 1, vals, 2 * B1, B)
        fx = float(B * b0 + x)
        fy = float(B * b1 + y)
        while m != 0:
            bit = _ctz(m)
            m &= m - 1
            z = bit // 3
            a = bit - 3 * z
            v0 = vals[z]
            v1 = vals[z + B1 * a + B1 - (3 * B1 - 1) * (a >> 1)]  # rows x+1, y+1; z+1 for a = 2
            t = (lev - v0) / (np.float64(v1) - v0)
            pos[0] = fx
            pos[1] = fy
            pos[2] = float(B * b2 + z)
            pos[a] += t
            verts[g, 0] = origin[0] + voxel * pos[0]
            verts[g, 1] = origin[1] + voxel * pos[1]
            verts[g, 2] = origin[2] + voxel * pos[2]
            g += 1
    if nt[q] == 0:
        return 0
    bad = 0
    _rows(bits, sl, tv, lo, rows)
    for i in range(8):
        nbq[i] = block_map[b0 + 1 + (i & 1), b1 + 1 + ((i >> 1) & 1), b2 + 1 + (i >> 2)]
    f = toff[q]
    for x in range(B):
        for y in range(B):
            r, rx, ry, rxy = _row_quad(rows, x, y)
            act = _crossed_cells(r, rx, ry, rxy)
            while act != 0:
                z = _ctz(act)
                act &= act - 1
                p = _cell_case(r, rx, ry, rxy, z)
                for j in range(nedge[p]):
                    e = edge[p, j]
                    lx = x + (e & 1)
                    ly = y + ((e >> 1) & 1)
                    lz = z + ((e >> 2) & 1)
                    nq = nbq[(lx >> 3) | ((ly >> 3) << 1) | ((lz >> 3) << 2)]
                    gid = 0
                    if nq < 0:
                        bad += 1
                    else:
                        row = ((lx & 7) << 3) | (ly & 7)
                        sh = 3 * (lz & 7) + (e >> 3)
                        mm = np.int64(rowmask[nq, row])
                        if (mm >> sh) & 1 == 0:
                            bad += 1
                        else:
                            gid = voff[nq] + rowbase[nq, row] + _popc(mm & ((1 << sh) - 1))
                    ids[j] = gid
                for u in range(ntri[p]):
                    faces[f, 0] = ids[tri[p, 3 * u]]
                    faces[f, 1] = ids[tri[p, 3 * u + 1]]
                    faces[f, 2] = ids[tri[p, 3 * u + 2]]
                    f += 1
    return bad


@nb.njit(cache=True, parallel=True)
def block_fill(index, tile, bricks, bits, band, level, eps, blocks, block_map, rowmask, rowbase,
               nv, nt, voff, toff, origin, voxel, ntri, nedge, edge, tri, verts, faces):
    """Owned vertices (world mm) and triangles (welded vertex ids) of every block; returns
    the number of edge references that found no vertex (0 unless the block list is incomplete)."""
    nblk = blocks.shape[0]
    nchunk = (nblk + 63) // 64
    missing = 0
    for ch in nb.prange(nchunk):
        rows = np.empty((B1, B1), dtype=np.int64)
        sl = np.empty(8, dtype=np.int64)
        tv = np.empty(8, dtype=np.float32)
        nbq = np.empty(8, dtype=np.int64)
        ids = np.empty(12, dtype=np.int64)
        vals = np.empty(3 * B1, dtype=np.float32)
        pos = np.empty(3, dtype=np.float64)
        bad = 0
        for q in range(ch * 64, min(nblk, ch * 64 + 64)):
            if nv[q] != 0 or nt[q] != 0:
                bad += _fill_block(q, index, tile, bricks, bits, band, level, eps, blocks, block_map,
                                   rowmask, rowbase, nt, voff, toff, origin, voxel, ntri, nedge, edge,
                                   tri, verts, faces, rows, sl, tv, nbq, ids, vals, pos)
        missing += bad
    return missing
