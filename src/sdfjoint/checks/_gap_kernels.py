"""numba kernels of the gap check between print parts (private; see :func:`sdfjoint.checks.parts.min_gaps_labelled`).

The gap of a pair of parts is the smallest exact point-triangle distance
(Ericson, *Real-Time Collision Detection*, 5.1.5) from a vertex of the smaller
part to a triangle of the larger, counted up to ``within``. Only the pair's
smallest distance (and the lowest vertex reaching it) is wanted, not every
vertex's, so the search for each vertex is bounded by the best distance of its
pair found so far, first on a sample of the vertices, then on all of them.

Triangles are binned, by centroid, on a two-level grid: the coarse lattice of
the candidate masks (dense map of its occupied cells) and ``sub**3`` sub-cells
in each. Every occupied cell and sub-cell keeps its tight bounding box and a
slab (the range of its corners along the mean normal of its triangles), every
triangle its box and plane; each gives a lower bound on the distance (a box's
distance, a slab's or a plane's offset). A vertex visits the occupied coarse
cells within its reach, nearest bound first, then the sub-cells and triangles
whose bounds are within its pair's best so far; only those get the exact
distance. The gaps are those of the exhaustive search: the same exact
distance function, and a bound skips only what is farther (by a relative
slack far above rounding).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mesh.query import closest_point_triangle, edge_cross

#: Relative slack of every box test (a box is skipped only when clearly farther
#: than the bound), so that rounding never drops a triangle at the bound.
_SLACK = 1e-9


# --------------------------------------------------------------------------- #
# candidates: part of each vertex, masks of parts per coarse cell
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def vertex_part_and_edge(verts, faces, face_part, out, n_parts):
    """``out[v]`` = part of a face using vertex v (racy where faces disagree); returns the longest
    edge and the faces of every part 0 .. n_parts-1 (other labels are not counted).

    Where all faces of every vertex share their part (:func:`faces_wanted` counts
    the corners where not) the result is the serial one.
    """
    m = faces.shape[0]
    nch = max(1, min(64, m // 65536))
    cnt = np.zeros((nch, n_parts), dtype=np.int64)
    e2 = np.zeros(nch)
    for ch in nb.prange(nch):
        best = 0.0
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            p = face_part[q]
            a = faces[q, 0]
            b = faces[q, 1]
            c = faces[q, 2]
            out[a] = p
            out[b] = p
            out[c] = p
            if p >= 0 and p < n_parts:
                cnt[ch, p] += 1
            best = max(best, max(_d2(verts, a, b), max(_d2(verts, b, c), _d2(verts, c, a))))
        e2[ch] = best
    counts = np.zeros(n_parts, dtype=np.int64)
    for ch in range(nch):
        counts += cnt[ch]
    return np.sqrt(e2.max()), counts


@nb.njit(cache=True, inline="always")
def _d2(verts, a, b):
    dx = verts[a, 0] - verts[b, 0]
    dy = verts[a, 1] - verts[b, 1]
    dz = verts[a, 2] - verts[b, 2]
    return dx * dx + dy * dy + dz * dz


@nb.njit(cache=True, parallel=True)
def bounds(verts):
    """Smallest and largest coordinate of the vertices, (2, 3)."""
    n = verts.shape[0]
    nch = max(1, min(256, n // 4096))
    part = np.empty((nch, 6))
    for ch in nb.prange(nch):
        lo0 = lo1 = lo2 = np.inf
        hi0 = hi1 = hi2 = -np.inf
        for v in range(ch * n // nch, (ch + 1) * n // nch):
            x = verts[v, 0]
            y = verts[v, 1]
            z = verts[v, 2]
            lo0 = min(lo0, x)
            hi0 = max(hi0, x)
            lo1 = min(lo1, y)
            hi1 = max(hi1, y)
            lo2 = min(lo2, z)
            hi2 = max(hi2, z)
        part[ch, 0] = lo0
        part[ch, 1] = lo1
        part[ch, 2] = lo2
        part[ch, 3] = hi0
        part[ch, 4] = hi1
        part[ch, 5] = hi2
    out = np.empty((2, 3))
    for d in range(3):
        out[0, d] = part[:, d].min()
        out[1, d] = part[:, 3 + d].max()
    return out


@nb.njit(cache=True, inline="always")
def _cell_of(verts, v, lo, inv, shape):
    i = min(max(int((verts[v, 0] - lo[0]) * inv), 0), shape[0] - 1)
    j = min(max(int((verts[v, 1] - lo[1]) * inv), 0), shape[1] - 1)
    k = min(max(int((verts[v, 2] - lo[2]) * inv), 0), shape[2] - 1)
    return i, j, k


@nb.njit(cache=True)
def vertex_part(faces, face_part, out):
    """out[v] = part of (one of) the faces using vertex v (a face's corners share its part)."""
    for q in range(faces.shape[0]):
        p = face_part[q]
        out[faces[q, 0]] = p
        out[faces[q, 1]] = p
        out[faces[q, 2]] = p


@nb.njit(cache=True)
def part_cell_masks(verts, vpart, bit_of, lo, inv, mask):
    """mask[cell] |= bit of the part of every vertex in it (bit 0: vertex not measured)."""
    shape = mask.shape
    for v in range(verts.shape[0]):
        b = bit_of[vpart[v]] if vpart[v] >= 0 else 0
        if b == 0:
            continue
        i, j, k = _cell_of(verts, v, lo, inv, shape)
        mask[i, j, k] |= b


@nb.njit(cache=True, parallel=True)
def part_cell_masks_racy(verts, vpart, bit_of, lo, inv, mask):
    """``mask[cell] |= bit`` of every vertex's part, in parallel (a concurrent update may be lost:
    :func:`gap_candidates` counts the vertices missing)."""
    shape = mask.shape
    for v in nb.prange(verts.shape[0]):
        p = vpart[v]
        b = bit_of[p] if p >= 0 else 0
        if b == 0:
            continue
        i, j, k = _cell_of(verts, v, lo, inv, shape)
        if (mask[i, j, k] & b) == 0:
            mask[i, j, k] |= b


@nb.njit(cache=True, parallel=True)
def _dilate_axis(src, dst, r, axis):
    n0, n1, n2 = src.shape
    if axis == 0:
        for j in nb.prange(n1):
            for i in range(n0):
                for k in range(n2):
                    acc = np.int64(0)
                    for a in range(max(i - r, 0), min(i + r + 1, n0)):
                        acc |= src[a, j, k]
                    dst[i, j, k] = acc
    elif axis == 1:
        for i in nb.prange(n0):
            for j in range(n1):
                for k in range(n2):
                    acc = np.int64(0)
                    for a in range(max(j - r, 0), min(j + r + 1, n1)):
                        acc |= src[i, a, k]
                    dst[i, j, k] = acc
    else:
        for i in nb.prange(n0):
            for j in range(n1):
                for k in range(n2):
                    acc = np.int64(0)
                    for a in range(max(k - r, 0), min(k + r + 1, n2)):
                        acc |= src[i, j, a]
                    dst[i, j, k] = acc


def dilate_masks(mask: np.ndarray, r: int) -> np.ndarray:
    """OR of the masks within ``r`` cells along every axis (the box of side 2r + 1, clamped)."""
    a = np.empty_like(mask)
    b = np.empty_like(mask)
    _dilate_axis(mask, a, r, 0)
    _dilate_axis(a, b, r, 1)
    _dilate_axis(b, a, r, 2)
    return a


@nb.njit(cache=True, parallel=True)
def gap_candidates(verts, vpart, bit_of, bigger_of, lo, inv, mask, dil, cand):
    """cand[v] = bits of the larger parts with a vertex within ``r`` cells of vertex v
    (``dil``: the part masks dilated by r cells, :func:`dilate_masks`). Returns how many
    vertices miss their own bit in ``mask`` (a lost update of :func:`part_cell_masks_racy`)."""
    shape = dil.shape
    missing = 0
    for v in nb.prange(verts.shape[0]):
        p = vpart[v]
        b = bit_of[p] if p >= 0 else 0
        cand[v] = 0
        if b == 0:
            continue
        i, j, k = _cell_of(verts, v, lo, inv, shape)
        if (mask[i, j, k] & b) == 0:
            missing += 1
        cand[v] = dil[i, j, k] & bigger_of[p]
    return missing


@nb.njit(cache=True)
def spread_candidates(verts, cand_v, cand_m, lo, inv, r, want):
    """want[cell] |= cand bits within ``r`` cells of every candidate vertex (``cand_v``, bits ``cand_m``)."""
    shape = want.shape
    seen = np.zeros(shape, dtype=np.int64)
    for t in range(cand_v.shape[0]):
        m = cand_m[t]
        i, j, k = _cell_of(verts, cand_v[t], lo, inv, shape)
        if (seen[i, j, k] | m) == seen[i, j, k]:
            continue
        seen[i, j, k] |= m
        for a in range(max(i - r, 0), min(i + r + 1, shape[0])):
            for bb in range(max(j - r, 0), min(j + r + 1, shape[1])):
                for c in range(max(k - r, 0), min(k + r + 1, shape[2])):
                    want[a, bb, c] |= m


@nb.njit(cache=True, parallel=True)
def faces_wanted(verts, faces, face_part, vpart, bit_of, lo, inv, want, out):
    """out[q]: face q's part bit is wanted in the cell of its first corner. Returns the number of
    face corners whose vertex part (:func:`vertex_part_and_edge`) is not the face's part."""
    shape = want.shape
    conflicts = 0
    for q in nb.prange(faces.shape[0]):
        p = face_part[q]
        for c in range(3):
            if vpart[faces[q, c]] != p:
                conflicts += 1
        b = bit_of[p] if p >= 0 else 0
        out[q] = False
        if b == 0:
            continue
        i, j, k = _cell_of(verts, faces[q, 0], lo, inv, shape)
        out[q] = (want[i, j, k] & b) != 0
    return conflicts


# --------------------------------------------------------------------------- #
# the two-level grid of one part's triangles
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def _face_cells(verts, faces, fids, lo, inv, shape, sub, flat, subi):
    for t in nb.prange(fids.shape[0]):
        q = fids[t]
        a = faces[q, 0]
        b = faces[q, 1]
        c = faces[q, 2]
        ii = 0
        si = 0
        for d in range(3):
            x = ((verts[a, d] + verts[b, d] + verts[c, d]) / 3.0 - lo[d]) * inv
            i = min(max(int(x), 0), shape[d] - 1)
            s = min(max(int((x - i) * sub), 0), sub - 1)
            ii = ii * shape[d] + i
            si = si * sub + s
        flat[t] = ii
        subi[t] = si


@nb.njit(cache=True)
def _sort_cells(flat, subi, cmap, nsub):
    """Counting sort of the faces by (occupied coarse cell, sub-cell); fills ``cmap`` (flat lattice,
    all -1 before)."""
    n = flat.shape[0]
    comp = np.empty(n, dtype=np.int64)
    nc = 0
    for t in range(n):
        c = cmap[flat[t]]
        if c < 0:
            c = nc
            cmap[flat[t]] = c
            nc += 1
        comp[t] = c
    cnt = np.zeros(nc * nsub + 1, dtype=np.int64)
    for t in range(n):
        cnt[comp[t] * nsub + subi[t] + 1] += 1
    nne = 0
    for k in range(nc * nsub):
        if cnt[k + 1] > 0:
            nne += 1
        cnt[k + 1] += cnt[k]
    order = np.empty(n, dtype=np.int64)
    pos = cnt[:-1].copy()
    for t in range(n):
        k = comp[t] * nsub + subi[t]
        order[pos[k]] = t
        pos[k] += 1
    cs_off = np.empty(nc + 1, dtype=np.int64)
    s_start = np.empty(nne + 1, dtype=np.int64)
    m = 0
    for c in range(nc):
        cs_off[c] = m
        for s in range(nsub):
            k = c * nsub + s
            if cnt[k + 1] > cnt[k]:
                s_start[m] = cnt[k]
                m += 1
    cs_off[nc] = m
    s_start[m] = n
    return order, cs_off, s_start


@nb.njit(cache=True, parallel=True)
def _gather(verts, faces, fids, order, tf, pl, tb):
    """Face ``tf[m]`` of slot m, its plane ``pl[:, m]`` (unit normal and offset; zero when degenerate)
    and box ``tb[:, m]`` (min 0..2, max 3..5)."""
    for m in nb.prange(order.shape[0]):
        q = fids[order[m]]
        tf[m] = q
        a = faces[q, 0]
        b = faces[q, 1]
        c = faces[q, 2]
        for d in range(3):
            tb[d, m] = min(verts[a, d], min(verts[b, d], verts[c, d]))
            tb[3 + d, m] = max(verts[a, d], max(verts[b, d], verts[c, d]))
        nx, ny, nz = _area_normal(verts, a, b, c)
        nx, ny, nz = _unit_or_zero(nx, ny, nz)
        pl[0, m] = nx
        pl[1, m] = ny
        pl[2, m] = nz
        pl[3, m] = nx * verts[a, 0] + ny * verts[a, 1] + nz * verts[a, 2]


@nb.njit(cache=True, inline="always")
def _unit_or_zero(nx, ny, nz):
    """(nx, ny, nz) scaled to unit length; zeros when its length is 0 or not finite."""
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if ln > 0.0 and np.isfinite(ln):
        return nx / ln, ny / ln, nz / ln
    return 0.0, 0.0, 0.0


@nb.njit(cache=True, inline="always")
def _area_normal(verts, a, b, c):
    return edge_cross(verts[a, 0], verts[a, 1], verts[a, 2], verts[b, 0], verts[b, 1], verts[b, 2],
                      verts[c, 0], verts[c, 1], verts[c, 2])


@nb.njit(cache=True, parallel=True)
def _range_boxes(verts, faces, tf, tb, start, box):
    """Box and slab ``box[:, k]`` of triangles ``start[k]:start[k+1]``: min 0..2, max 3..5, unit
    normal 6..8 (the sum of the area normals; zero when it vanishes) and the range 9..10 of that
    normal times the corners (a lower bound on the distance to any of them: the gap of ``n . p``
    to that range)."""
    for k in nb.prange(start.shape[0] - 1):
        for d in range(3):
            lo = np.inf
            hi = -np.inf
            for m in range(start[k], start[k + 1]):
                lo = min(lo, tb[d, m])
                hi = max(hi, tb[3 + d, m])
            box[d, k] = lo
            box[3 + d, k] = hi
        nx = 0.0
        ny = 0.0
        nz = 0.0
        for m in range(start[k], start[k + 1]):
            q = tf[m]
            ax, ay, az = _area_normal(verts, faces[q, 0], faces[q, 1], faces[q, 2])
            nx += ax
            ny += ay
            nz += az
        nx, ny, nz = _unit_or_zero(nx, ny, nz)
        lo = np.inf
        hi = -np.inf
        for m in range(start[k], start[k + 1]):
            q = tf[m]
            for c in range(3):
                v = faces[q, c]
                h = nx * verts[v, 0] + ny * verts[v, 1] + nz * verts[v, 2]
                lo = min(lo, h)
                hi = max(hi, h)
        box[6, k] = nx
        box[7, k] = ny
        box[8, k] = nz
        box[9, k] = lo
        box[10, k] = hi


def build_cells(verts, faces, fids, lo, inv, shape, sub, cmap=None):
    """The two-level grid (module docstring) of the triangles ``faces[fids]``.

    ``cmap``, when given, is a flat int32 lattice of -1 to fill (reset it with
    :func:`clear_cells` to use it again).

    Returns ``(cmap, cbox, cs_off, s_start, sbox, tf, pl, tb, flat)``: the
    flat lattice map from a coarse cell to its occupied index (-1: no
    triangle), each occupied cell's box (:func:`_range_boxes`, by column) and
    range of occupied sub-cells, each sub-cell's range of triangles and box,
    the triangles in that order: face ids, planes (4, T) and boxes (6, T), and
    the coarse cell of every face (in ``fids`` order).
    """
    n = len(fids)
    flat = np.empty(n, dtype=np.int64)
    subi = np.empty(n, dtype=np.int64)
    shape_a = np.asarray(shape, dtype=np.int64)
    _face_cells(verts, faces, fids, lo, inv, shape_a, sub, flat, subi)
    if cmap is None:
        cmap = np.full(int(np.prod(shape_a)), -1, dtype=np.int32)
    order, cs_off, s_start = _sort_cells(flat, subi, cmap, sub ** 3)
    del subi
    tf = np.empty(n, dtype=np.int64)
    pl = np.empty((4, n))
    tb = np.empty((6, n))
    _gather(verts, faces, fids, order, tf, pl, tb)
    sbox = np.empty((11, len(s_start) - 1))
    _range_boxes(verts, faces, tf, tb, s_start, sbox)
    cbox = np.empty((11, len(cs_off) - 1))
    _range_boxes(verts, faces, tf, tb, s_start[cs_off], cbox)
    return cmap, cbox, cs_off, s_start, sbox, tf, pl, tb, flat


@nb.njit(cache=True)
def clear_cells(cmap, flat):
    """Set the cells of the faces' coarse cells ``flat`` back to -1."""
    for t in range(flat.shape[0]):
        cmap[flat[t]] = -1


# --------------------------------------------------------------------------- #
# the bounded search
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def _lower_d2(box, k, px, py, pz):
    """Lower bound on the squared distance from p to what box ``k`` holds: its box and its slab
    (no branches: the loops over sub-cells vectorise)."""
    dx = max(max(box[0, k] - px, px - box[3, k]), 0.0)
    dy = max(max(box[1, k] - py, py - box[4, k]), 0.0)
    dz = max(max(box[2, k] - pz, pz - box[5, k]), 0.0)
    d = dx * dx + dy * dy + dz * dz
    h = box[6, k] * px + box[7, k] * py + box[8, k] * pz
    g = max(max(h - box[10, k], box[9, k] - h), 0.0)
    return max(d, g * g)


@nb.njit(cache=True, parallel=True)
def pair_query(verts, faces, pts, slot, bound2, stride, nchunks, lo, inv, shape, cmap, cbox, cs_off, s_start,
               sbox, tf, pl, tb, ov, out_d2, out_v):
    """Smallest squared distance (and lowest vertex) per slot, from vertices ``pts`` to the grid's triangles.

    Vertex ``pts[t]`` (every ``stride``-th one) belongs to slot ``slot[t]``;
    only distances up to ``bound2[slot]`` (squared, inclusive) count. Chunk
    ``ch`` of the points writes ``out_d2[ch, s]`` (inf: none) and
    ``out_v[ch, s]`` (-1: none); the vertices of a chunk are taken in order
    and a later one replaces an equal distance only when its index is lower.
    ``ov`` bounds how far a triangle reaches from its centroid.
    """
    n = pts.shape[0]
    nsl = bound2.shape[0]
    n1 = shape[1]
    n2 = shape[2]
    bmax = 0.0
    for s in range(nsl):
        bmax = max(bmax, bound2[s])
    reach_max = np.sqrt(bmax * (1.0 + _SLACK)) + ov
    w = int(2.0 * reach_max * inv) + 2
    cap = w * w * w
    max_sub = 1
    for c in range(cs_off.shape[0] - 1):
        max_sub = max(max_sub, cs_off[c + 1] - cs_off[c])
    max_tri = 1
    for m in range(s_start.shape[0] - 1):
        max_tri = max(max_tri, s_start[m + 1] - s_start[m])
    for ch in nb.prange(nchunks):
        t0 = ch * n // nchunks
        t1 = (ch + 1) * n // nchunks
        best = bound2.copy()
        bv = np.full(nsl, -1, dtype=np.int64)
        cl = np.empty(cap, dtype=np.int64)
        cd = np.empty(cap)
        lb = np.empty(max_sub)
        hh = np.empty(max_tri)
        t = ((t0 + stride - 1) // stride) * stride
        while t < t1:
            v = pts[t]
            s = slot[t]
            px = verts[v, 0]
            py = verts[v, 1]
            pz = verts[v, 2]
            cur = best[s]
            lim = cur * (1.0 + _SLACK) + 1e-300
            reach = np.sqrt(lim) + ov
            i0 = max(int(np.floor((px - reach - lo[0]) * inv)), 0)
            i1 = min(int(np.floor((px + reach - lo[0]) * inv)), shape[0] - 1)
            j0 = max(int(np.floor((py - reach - lo[1]) * inv)), 0)
            j1 = min(int(np.floor((py + reach - lo[1]) * inv)), n1 - 1)
            k0 = max(int(np.floor((pz - reach - lo[2]) * inv)), 0)
            k1 = min(int(np.floor((pz + reach - lo[2]) * inv)), n2 - 1)
            nl = 0
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    base = (i * n1 + j) * n2
                    for k in range(k0, k1 + 1):
                        c = cmap[base + k]
                        if c < 0:
                            continue
                        dd = _lower_d2(cbox, c, px, py, pz)
                        if dd > lim:
                            continue
                        e = nl
                        while e > 0 and cd[e - 1] > dd:
                            cd[e] = cd[e - 1]
                            cl[e] = cl[e - 1]
                            e -= 1
                        cd[e] = dd
                        cl[e] = c
                        nl += 1
            pb = np.inf
            for e in range(nl):
                if cd[e] > lim:
                    break
                c = cl[e]
                m0 = cs_off[c]
                for m in range(m0, cs_off[c + 1]):
                    lb[m - m0] = _lower_d2(sbox, m, px, py, pz)
                for m in range(m0, cs_off[c + 1]):
                    if lb[m - m0] > lim:
                        continue
                    u0 = s_start[m]
                    u1 = s_start[m + 1]
                    for u in range(u0, u1):  # lower bounds (plane, box) without branches: vectorised
                        h = pl[0, u] * px + pl[1, u] * py + pl[2, u] * pz - pl[3, u]
                        gx = max(max(tb[0, u] - px, px - tb[3, u]), 0.0)
                        gy = max(max(tb[1, u] - py, py - tb[4, u]), 0.0)
                        gz = max(max(tb[2, u] - pz, pz - tb[5, u]), 0.0)
                        hh[u - u0] = max(h * h, gx * gx + gy * gy + gz * gz)
                    for u in range(u0, u1):
                        if hh[u - u0] > lim:
                            continue
                        q = tf[u]
                        va = faces[q, 0]
                        vb = faces[q, 1]
                        vc = faces[q, 2]
                        qx, qy, qz = closest_point_triangle(
                            px, py, pz, verts[va, 0], verts[va, 1], verts[va, 2], verts[vb, 0], verts[vb, 1],
                            verts[vb, 2], verts[vc, 0], verts[vc, 1], verts[vc, 2])
                        dd = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
                        if dd < pb:
                            pb = dd
                            if pb < cur:
                                lim = pb * (1.0 + _SLACK) + 1e-300
            if pb <= cur and (pb < cur or bv[s] < 0 or v < bv[s]):
                best[s] = pb
                bv[s] = v
            t += stride
        for s in range(nsl):
            out_d2[ch, s] = best[s] if bv[s] >= 0 else np.inf
            out_v[ch, s] = bv[s]
