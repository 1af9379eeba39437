"""numba kernels: connected components of a sparse grid's inside (private; see labels.py).

Two levels, so that memory stays proportional to the bricks: each brick's
inside voxels are labelled locally (6-connectivity, union-find over 512
voxels), then one global union-find joins the local components across brick
faces and with the inside tiles, whose every voxel is inside.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._kernels import OFF_LATTICE, B, brick_of

B3 = B * B * B


@nb.njit(cache=True, inline="always")
def _find(parent, x):
    root = x
    while parent[root] != root:
        root = parent[root]
    while parent[x] != root:
        nxt = parent[x]
        parent[x] = root
        x = nxt
    return root


@nb.njit(cache=True, inline="always")
def _link(parent, ra, rb):
    """Join the trees of roots ra != rb under the lower of the two; returns it."""
    if ra < rb:
        parent[rb] = ra
        return ra
    parent[ra] = rb
    return rb


@nb.njit(cache=True, inline="always")
def _union(parent, a, b):
    ra = _find(parent, a)
    rb = _find(parent, b)
    if ra != rb:
        _link(parent, ra, rb)


def _run_table():
    """Runs of set bits of every byte: ``RUNS[m, r] = (first, last)`` bit of run r, ``NRUN[m]`` runs."""
    runs = np.zeros((256, 4, 2), dtype=np.int8)
    nrun = np.zeros(256, dtype=np.int8)
    for m in range(256):
        k = 0
        while k < 8:
            if m >> k & 1:
                k0 = k
                while k < 8 and m >> k & 1:
                    k += 1
                runs[m, nrun[m]] = (k0, k - 1)
                nrun[m] += 1
            else:
                k += 1
    return runs, nrun


RUNS, NRUN = _run_table()


@nb.njit(cache=True)
def _label_brick(br, level, out, runs_t, nrun_t, rlo, rhi, par, lab, rstart, lsize, inside):
    """Local components (0..n-1) of the inside voxels of one brick into ``out``, -1 outside; n.

    The inside voxels of every row (i, j, 0..B-1) are a byte of bits whose
    runs (``runs_t``) are the nodes of a union-find over at most ``B**3 / 2``
    runs: a run joins the overlapping runs of rows (i, j-1) and (i-1, j).
    Components are numbered in the order of their first voxel (i, j, k), and
    ``lsize[l]`` gets the voxels of component l (l < len(lsize)). A brick
    wholly inside or wholly outside (about half of a fabrication grid's) is
    one component or none, without the union-find. ``inside``: scratch of B**3.
    """
    flat = br.reshape(B3)
    oflat = out.reshape(B3)
    for q in range(B3):  # compares apart from the bits: vectorised
        inside[q] = flat[q] < level
    n_in = 0
    for q in range(B3):
        n_in += inside[q]
    if n_in == 0 or n_in == B3:
        fill = -1 if n_in == 0 else 0
        for q in range(B3):
            oflat[q] = fill
        if n_in == B3 and lsize.shape[0] > 0:
            lsize[0] = B3
        return 0 if n_in == 0 else 1
    nr = 0
    for r in range(B * B):
        m = 0
        for k in range(B):
            m |= inside[r * B + k] << k
        rstart[r] = nr
        for t in range(nrun_t[m]):
            rlo[nr] = runs_t[m, t, 0]
            rhi[nr] = runs_t[m, t, 1]
            par[nr] = nr
            nr += 1
    rstart[B * B] = nr
    for r in range(B * B):
        a1 = rstart[r + 1]
        if rstart[r] == a1:
            continue
        for nbr in range(2):
            if nbr == 0:
                if r % B == 0:
                    continue
                q = r - 1  # row (i, j-1)
            else:
                if r < B:
                    continue
                q = r - B  # row (i-1, j)
            a = rstart[r]
            b = rstart[q]
            b1 = rstart[q + 1]
            while a < a1 and b < b1:
                if rhi[a] < rlo[b]:
                    a += 1
                elif rhi[b] < rlo[a]:
                    b += 1
                else:
                    _union(par, a, b)
                    if rhi[a] < rhi[b]:
                        a += 1
                    else:
                        b += 1
    n = 0
    for t in range(nr):
        lab[t] = -1
    for q in range(B3):
        oflat[q] = -1
    for r in range(B * B):
        for t in range(rstart[r], rstart[r + 1]):
            root = _find(par, t)
            if lab[root] < 0:
                lab[root] = n
                if n < lsize.shape[0]:
                    lsize[n] = 0
                n += 1
            lt = lab[root]
            if lt < lsize.shape[0]:
                lsize[lt] += rhi[t] - rlo[t] + 1
            for k in range(r * B + rlo[t], r * B + rhi[t] + 1):
                oflat[k] = lt
    return n


#: Components per brick whose sizes :func:`local_labels` keeps (more: counted by :func:`node_sizes`).
NSIZE = 4


@nb.njit(cache=True)
def move_labels(local, src):
    """``local[s] = local[src[s]]`` in place, s increasing, where ``src[s] >= s`` (a compacted pool:
    every slot read before it is written)."""
    for s in range(src.shape[0]):
        t = src[s]
        if t > s:
            local[s] = local[t]


@nb.njit(cache=True, parallel=True)
def local_labels(bricks, level, out, counts, src, prev_local, prev_counts, sizes, runs_t, nrun_t, copy=True):
    """out[s] = local component (0..n-1) of each inside voxel of brick s, -1 outside.

    Where ``src[s] >= 0`` brick s holds the same values as brick ``src[s]`` of
    an earlier labelling: its labels ``prev_local[src[s]]`` are copied (not when
    ``copy`` is False: :func:`move_labels` put them there). Otherwise
    ``sizes[s, l]`` gets the voxels of component l < NSIZE.
    """
    K = bricks.shape[0]
    nch = max(1, min(256, K // 64))
    for ch in nb.prange(nch):
        rlo = np.empty(B3 // 2, dtype=np.int32)
        rhi = np.empty(B3 // 2, dtype=np.int32)
        par = np.empty(B3 // 2, dtype=np.int32)
        lab = np.empty(B3 // 2, dtype=np.int32)
        rstart = np.empty(B * B + 1, dtype=np.int32)
        inside = np.empty(B3, dtype=np.uint8)
        for s in range(ch * K // nch, (ch + 1) * K // nch):
            t = src[s]
            if t >= 0:
                if copy:
                    out[s] = prev_local[t]
                counts[s] = prev_counts[t]
            else:
                counts[s] = _label_brick(bricks[s], level, out[s], runs_t, nrun_t, rlo, rhi, par, lab, rstart,
                                         sizes[s], inside)


@nb.njit(cache=True, inline="always")
def _node(index, tile, local, offset, tile_node, i, j, k):
    """Global node of voxel (i, j, k), or -1 when it is outside."""
    s, a, b, c = brick_of(index, i, j, k)
    if s == OFF_LATTICE:
        return -1
    if s < 0:
        return tile_node[a, b, c]
    lab = local[s, i - a * B, j - b * B, k - c * B]
    if lab < 0:
        return -1
    return offset[s] + lab


@nb.njit(cache=True)
def roots(parent, out):
    for x in range(parent.shape[0]):
        out[x] = _find(parent, x)


#: log2 of the brick edge (voxel -> brick by shifts where the voxel is known >= 0).
SHIFT = B.bit_length() - 1
assert 1 << SHIFT == B


@nb.njit(cache=True, inline="always")
def _node_nonneg(index, local, offset, tile_node, i, j, k):
    """:func:`_node` by shifts and masks (the same node)."""
    if i < 0 or j < 0 or k < 0:
        return -1
    a = i >> SHIFT
    b = j >> SHIFT
    c = k >> SHIFT
    if a >= index.shape[0] or b >= index.shape[1] or c >= index.shape[2]:
        return -1
    s = index[a, b, c]
    if s < 0:
        return tile_node[a, b, c]
    lab = local[s, i & (B - 1), j & (B - 1), k & (B - 1)]
    if lab < 0:
        return -1
    return offset[s] + lab


@nb.njit(cache=True, parallel=True)
def body_of_vertices(verts, origin, voxel, index, local, offset, tile_node, node_body, out):
    """Body of every marching cubes vertex: the inside end of the lattice edge it lies on.

    A marching cubes vertex has two integral voxel coordinates and one
    fractional (the edge's axis); of the edge's two samples the inside one
    names the body. Vertices not on an edge fall back to the inside corners of
    the cell holding them. -1 where no inside sample is found.
    """
    for v in nb.prange(verts.shape[0]):
        f0 = (verts[v, 0] - origin[0]) / voxel
        f1 = (verts[v, 1] - origin[1]) / voxel
        f2 = (verts[v, 2] - origin[2]) / voxel
        n0 = np.floor(f0 + 0.5)
        n1 = np.floor(f1 + 0.5)
        n2 = np.floor(f2 + 0.5)
        r0 = abs(f0 - n0)
        r1 = abs(f1 - n1)
        r2 = abs(f2 - n2)
        i = int(n0)
        j = int(n1)
        k = int(n2)
        i1, j1, k1 = i, j, k
        if r0 >= r1 and r0 >= r2:
            i = int(np.floor(f0))
            i1 = i + 1
        elif r1 >= r2:
            j = int(np.floor(f1))
            j1 = j + 1
        else:
            k = int(np.floor(f2))
            k1 = k + 1
        node = _node_nonneg(index, local, offset, tile_node, i, j, k)
        if node < 0:
            node = _node_nonneg(index, local, offset, tile_node, i1, j1, k1)
        if node < 0:
            ci = int(np.floor(f0))
            cj = int(np.floor(f1))
            ck = int(np.floor(f2))
            for c in range(8):
                node = _node_nonneg(index, local, offset, tile_node, ci + (c >> 2), cj + ((c >> 1) & 1),
                                    ck + (c & 1))
                if node >= 0:
                    break
        out[v] = node_body[node] if node >= 0 else -1


@nb.njit(cache=True, inline="always")
def _face_label(local, s, axis, fixed, u, v):
    """Local label of brick s at (u, v) of its face layer ``fixed`` across ``axis``."""
    if axis == 0:
        return local[s, fixed, u, v]
    if axis == 1:
        return local[s, u, fixed, v]
    return local[s, u, v, fixed]


@nb.njit(cache=True)
def _brick_pairs(index, local, offset, counts, tile_node, coords, s, pairs, n, write, seen):
    """Node pairs joined across the faces of brick s: with the brick beyond each upper face, and with
    the inside tile beyond any face; each distinct pair once per face (``seen``: scratch of B*B
    pairs). Returns n plus the pairs written (``pairs[n:]`` when ``write``)."""
    if counts[s] == 0:
        return n
    nb0, nb1, nb2 = index.shape
    a = coords[s, 0]
    b = coords[s, 1]
    c = coords[s, 2]
    o = offset[s]
    one = counts[s] == 1
    for axis in range(3):
        for side in range(2):
            d = 1 if side == 1 else -1
            na = a + (d if axis == 0 else 0)
            nbb = b + (d if axis == 1 else 0)
            nc = c + (d if axis == 2 else 0)
            if na < 0 or nbb < 0 or nc < 0 or na >= nb0 or nbb >= nb1 or nc >= nb2:
                continue
            t = index[na, nbb, nc]
            tn = -1
            if t < 0:
                tn = tile_node[na, nbb, nc]
                if tn < 0:
                    continue  # outside tile beyond this face
            elif side == 0 or counts[t] == 0:
                continue  # brick beyond a lower face: joined from that brick
            fixed = B - 1 if side == 1 else 0
            other = 0 if side == 1 else B - 1
            ot = offset[t] if t >= 0 else 0
            stop = one and (t < 0 or counts[t] == 1)  # at most one pair
            ns = 0
            for u in range(B):
                for v in range(B):
                    lab = _face_label(local, s, axis, fixed, u, v)
                    if lab < 0:
                        continue
                    if t < 0:
                        nd = tn
                    else:
                        lb = _face_label(local, t, axis, other, u, v)
                        if lb < 0:
                            continue
                        nd = ot + lb
                    me = o + lab
                    dup = False
                    for e in range(ns):
                        if seen[e, 0] == me and seen[e, 1] == nd:
                            dup = True
                            break
                    if dup:
                        continue
                    seen[ns, 0] = me
                    seen[ns, 1] = nd
                    ns += 1
                    if write:
                        pairs[n, 0] = me
                        pairs[n, 1] = nd
                    n += 1
                    if stop:
                        break
                if stop and ns:
                    break
    return n


#: Pairs per brick that :func:`face_pair_counts` keeps for :func:`face_pair_fill` (more: found again).
PCAP = 6


@nb.njit(cache=True, parallel=True)
def face_pair_counts(index, local, offset, counts, tile_node, coords, out, keep):
    """out[s]: the pairs of brick s (:func:`_brick_pairs`); the first ``keep.shape[1]`` of them into
    ``keep[s]`` (int32 node ids)."""
    K = coords.shape[0]
    cap = keep.shape[1]
    nch = max(1, min(256, K // 64))
    for ch in nb.prange(nch):
        seen = np.empty((B * B, 2), dtype=np.int64)
        buf = np.empty((6 * B * B, 2), dtype=np.int64)
        for s in range(ch * K // nch, (ch + 1) * K // nch):
            n = _brick_pairs(index, local, offset, counts, tile_node, coords, s, buf, 0, True, seen)
            out[s] = n
            for e in range(min(n, cap)):
                keep[s, e, 0] = buf[e, 0]
                keep[s, e, 1] = buf[e, 1]


@nb.njit(cache=True, parallel=True)
def face_pair_fill(index, local, offset, counts, tile_node, coords, starts, n_pairs, keep, pairs):
    K = coords.shape[0]
    cap = keep.shape[1]
    nch = max(1, min(256, K // 64))
    for ch in nb.prange(nch):
        seen = np.empty((B * B, 2), dtype=np.int64)
        for s in range(ch * K // nch, (ch + 1) * K // nch):
            w = starts[s]
            if n_pairs[s] <= cap:
                for e in range(n_pairs[s]):
                    pairs[w + e, 0] = keep[s, e, 0]
                    pairs[w + e, 1] = keep[s, e, 1]
            else:
                _brick_pairs(index, local, offset, counts, tile_node, coords, s, pairs[w:], 0, True, seen)


@nb.njit(cache=True)
def union_pairs_and_tiles(pairs, tile_node, parent):
    """Serial union of the collected brick-face pairs, then inside tiles with inside tiles."""
    for q in range(pairs.shape[0]):
        _union(parent, pairs[q, 0], pairs[q, 1])
    nb0, nb1, nb2 = tile_node.shape
    for a in range(nb0):
        for b in range(nb1):
            for c in range(nb2):
                t = tile_node[a, b, c]
                if t < 0:
                    continue
                if a + 1 < nb0 and tile_node[a + 1, b, c] >= 0:
                    _union(parent, t, tile_node[a + 1, b, c])
                if b + 1 < nb1 and tile_node[a, b + 1, c] >= 0:
                    _union(parent, t, tile_node[a, b + 1, c])
                if c + 1 < nb2 and tile_node[a, b, c + 1] >= 0:
                    _union(parent, t, tile_node[a, b, c + 1])


def global_union_parallel(index, local, offset, counts, tile_node, coords, parent):
    """Join the brick-local labels into bodies: across every brick face (scanned in
    parallel as pairs of nodes to join, repeats dropped) and between neighbouring inside
    tiles; only the unions themselves are serial."""
    K = len(coords)
    n_pairs = np.zeros(K, dtype=np.int64)
    keep = np.empty((K, PCAP if len(parent) < 2**31 - 1 else 0, 2), dtype=np.int32)  # node ids as int32
    if K:
        face_pair_counts(index, local, offset, counts, tile_node, coords, n_pairs, keep)
    starts = np.zeros(K + 1, dtype=np.int64)
    np.cumsum(n_pairs, out=starts[1:])
    pairs = np.empty((int(starts[-1]), 2), dtype=np.int64)
    if K:
        face_pair_fill(index, local, offset, counts, tile_node, coords, starts[:-1], n_pairs, keep, pairs)
    del keep
    union_pairs_and_tiles(pairs, tile_node, parent)


@nb.njit(cache=True, parallel=True)
def node_sizes(local, offset, counts, src, sizes, prev_size, prev_offset, n_nodes):
    """Inside voxels of every brick-local node (tiles not included): those :func:`local_labels` kept
    (``sizes``), those of an earlier labelling for its copied bricks (``prev_size`` at
    ``prev_offset``), the others counted."""
    size = np.zeros(n_nodes, dtype=np.int64)
    K = local.shape[0]
    for s in nb.prange(K):
        o = offset[s]
        n = counts[s]
        t = src[s]
        if t >= 0:
            po = prev_offset[t]
            for q in range(n):
                size[o + q] = prev_size[po + q]
        elif n <= NSIZE:
            for q in range(n):
                size[o + q] = sizes[s, q]
        else:
            br = local[s]
            for i in range(B):
                for j in range(B):
                    for k in range(B):
                        lab = br[i, j, k]
                        if lab >= 0:
                            size[o + lab] += 1  # nodes of brick s are its own: no race
    return size


@nb.njit(cache=True, parallel=True)
def surface_voxel_counts(bricks, local, near, out):
    """out[s]: inside voxels of brick s (local label >= 0) with |value| < near."""
    for s in nb.prange(bricks.shape[0]):
        n = 0
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    if local[s, i, j, k] >= 0 and abs(bricks[s, i, j, k]) < near:
                        n += 1
        out[s] = n


@nb.njit(cache=True, parallel=True)
def surface_voxel_fill(bricks, local, near, start, lo_world, voxel, offset, node_body, pts, vals, body):
    """The voxels :func:`surface_voxel_counts` counts, brick s's from ``start[s]``, in voxel order:
    world centre, |value| and body."""
    for s in nb.prange(bricks.shape[0]):
        w = start[s]
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    q = local[s, i, j, k]
                    v = bricks[s, i, j, k]
                    if q >= 0 and abs(v) < near:
                        pts[w, 0] = lo_world[s, 0] + i * voxel
                        pts[w, 1] = lo_world[s, 1] + j * voxel
                        pts[w, 2] = lo_world[s, 2] + k * voxel
                        vals[w] = abs(v)
                        body[w] = node_body[offset[s] + q]
                        w += 1


@nb.njit(cache=True, parallel=True)
def set_body_voxels(bricks, local, offset, node_body, chosen, sign, least):
    """Voxels of the bodies flagged in ``chosen`` take ``sign * max(|value|, least)``.

    ``sign = 1, least = 0``: a dropped body's inside becomes outside (|value|);
    ``sign = -1``: a filled cavity becomes inside, at least ``least`` deep
    (:mod:`sdfjoint.solid.voids`). A brick none of whose nodes is chosen (its nodes:
    ``offset[s]`` up to the next brick's) is not read.
    """
    K = bricks.shape[0]
    for s in nb.prange(K):
        if s + 1 < K:
            hit = False
            for q in range(offset[s], offset[s + 1]):
                if chosen[node_body[q]]:
                    hit = True
                    break
            if not hit:
                continue
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    q = local[s, i, j, k]
                    if q >= 0 and chosen[node_body[offset[s] + q]]:
                        bricks[s, i, j, k] = sign * max(abs(bricks[s, i, j, k]), least)
