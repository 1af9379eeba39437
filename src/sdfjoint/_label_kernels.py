"""numba kernels: connected components of a sparse grid's inside (private; see topology.py).

Two levels, so that memory stays proportional to the bricks: each brick's
inside voxels are labelled locally (6-connectivity, union-find over 512
voxels), then one global union-find joins the local components across brick
faces and with the inside tiles, whose every voxel is inside.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._grid_kernels import B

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
def _union(parent, a, b):
    ra = _find(parent, a)
    rb = _find(parent, b)
    if ra != rb:
        if ra < rb:
            parent[rb] = ra
        else:
            parent[ra] = rb


@nb.njit(cache=True, inline="always")
def _label_brick(br, level, out):
    """Local components (0..n-1) of the inside voxels of one brick into ``out``, -1 outside; n.

    A brick wholly inside or wholly outside (about half of a fabrication
    grid's) is one component or none, without the union-find.
    """
    n_in = 0
    for i in range(B):
        for j in range(B):
            for k in range(B):
                if br[i, j, k] < level:
                    n_in += 1
    if n_in == 0 or n_in == B3:
        fill = -1 if n_in == 0 else 0
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    out[i, j, k] = fill
        return 0 if n_in == 0 else 1
    parent = np.empty(B3, dtype=np.int32)
    for q in range(B3):
        parent[q] = q
    for i in range(B):
        for j in range(B):
            for k in range(B):
                if br[i, j, k] >= level:
                    continue
                q = (i * B + j) * B + k
                if i + 1 < B and br[i + 1, j, k] < level:
                    _union(parent, q, q + B * B)
                if j + 1 < B and br[i, j + 1, k] < level:
                    _union(parent, q, q + B)
                if k + 1 < B and br[i, j, k + 1] < level:
                    _union(parent, q, q + 1)
    remap = np.full(B3, -1, dtype=np.int32)
    n = 0
    for i in range(B):
        for j in range(B):
            for k in range(B):
                q = (i * B + j) * B + k
                if br[i, j, k] >= level:
                    out[i, j, k] = -1
                    continue
                r = _find(parent, q)
                if remap[r] < 0:
                    remap[r] = n
                    n += 1
                out[i, j, k] = remap[r]
    return n


@nb.njit(cache=True, parallel=True)
def local_labels(bricks, level, out, counts, src, prev_local, prev_counts):
    """out[s] = local component (0..n-1) of each inside voxel of brick s, -1 outside.

    Where ``src[s] >= 0`` brick s holds the same values as brick ``src[s]`` of
    an earlier labelling: its labels ``prev_local[src[s]]`` are copied.
    """
    for s in nb.prange(bricks.shape[0]):
        t = src[s]
        if t >= 0:
            out[s] = prev_local[t]
            counts[s] = prev_counts[t]
        else:
            counts[s] = _label_brick(bricks[s], level, out[s])


@nb.njit(cache=True, inline="always")
def _node(index, tile, local, offset, tile_node, i, j, k):
    """Global node of voxel (i, j, k), or -1 when it is outside."""
    nb0, nb1, nb2 = index.shape
    if i < 0 or j < 0 or k < 0:
        return -1
    a = i // B
    b = j // B
    c = k // B
    if a >= nb0 or b >= nb1 or c >= nb2:
        return -1
    s = index[a, b, c]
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


@nb.njit(cache=True, parallel=True)
def body_of_mesh_faces(verts, faces, origin, voxel, index, tile, local, offset, tile_node, node_body, out):
    """Body of every marching cubes face: the inside end of the lattice edge its first vertex lies on.

    A marching cubes vertex has two integral voxel coordinates and one
    fractional (the edge's axis); of the edge's two samples the inside one
    names the body. Vertices not on an edge fall back to the inside corners of
    the cell holding them. -1 where no inside sample is found.
    """
    for q in nb.prange(faces.shape[0]):
        v = faces[q, 0]
        f0 = (verts[v, 0] - origin[0]) / voxel
        f1 = (verts[v, 1] - origin[1]) / voxel
        f2 = (verts[v, 2] - origin[2]) / voxel
        r0 = abs(f0 - np.floor(f0 + 0.5))
        r1 = abs(f1 - np.floor(f1 + 0.5))
        r2 = abs(f2 - np.floor(f2 + 0.5))
        i = int(np.floor(f0 + 0.5))
        j = int(np.floor(f1 + 0.5))
        k = int(np.floor(f2 + 0.5))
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
        node = _node(index, tile, local, offset, tile_node, i, j, k)
        if node < 0:
            node = _node(index, tile, local, offset, tile_node, i1, j1, k1)
        if node < 0:
            ci = int(np.floor(f0))
            cj = int(np.floor(f1))
            ck = int(np.floor(f2))
            for c in range(8):
                node = _node(index, tile, local, offset, tile_node, ci + (c >> 2), cj + ((c >> 1) & 1),
                             ck + (c & 1))
                if node >= 0:
                    break
        out[q] = node_body[node] if node >= 0 else -1


@nb.njit(cache=True, inline="always")
def _face_pairs(index, tile, local, offset, tile_node, s, a, b, c, axis, side, pairs, n, write):
    """Node pairs joined across one face of brick s (consecutive repeats dropped); returns n."""
    nb0, nb1, nb2 = index.shape
    na = a + (1 if (axis == 0 and side == 1) else (-1 if (axis == 0 and side == 0) else 0))
    nbb = b + (1 if (axis == 1 and side == 1) else (-1 if (axis == 1 and side == 0) else 0))
    nc = c + (1 if (axis == 2 and side == 1) else (-1 if (axis == 2 and side == 0) else 0))
    if na < 0 or nbb < 0 or nc < 0 or na >= nb0 or nbb >= nb1 or nc >= nb2:
        return n
    if index[na, nbb, nc] < 0:
        if tile_node[na, nbb, nc] < 0:
            return n  # outside tile beyond this face
    elif side == 0:
        return n  # brick beyond a lower face: joined from that brick
    fixed = B - 1 if side == 1 else 0
    step = 1 if side == 1 else -1
    a0 = a * B
    b0 = b * B
    c0 = c * B
    last_a = -1
    last_b = -1
    for u in range(B):
        for v in range(B):
            if axis == 0:
                li, lj, lk = fixed, u, v
                gi, gj, gk = a0 + fixed + step, b0 + u, c0 + v
            elif axis == 1:
                li, lj, lk = u, fixed, v
                gi, gj, gk = a0 + u, b0 + fixed + step, c0 + v
            else:
                li, lj, lk = u, v, fixed
                gi, gj, gk = a0 + u, b0 + v, c0 + fixed + step
            lab = local[s, li, lj, lk]
            if lab < 0:
                continue
            o = _node(index, tile, local, offset, tile_node, gi, gj, gk)
            if o < 0:
                continue
            me = offset[s] + lab
            if me == last_a and o == last_b:
                continue
            last_a = me
            last_b = o
            if write:
                pairs[n, 0] = me
                pairs[n, 1] = o
            n += 1
    return n


@nb.njit(cache=True, parallel=True)
def face_pair_counts(index, tile, local, offset, tile_node, coords, counts):
    dummy = np.empty((0, 2), dtype=np.int64)
    for s in nb.prange(coords.shape[0]):
        n = 0
        for axis in range(3):
            for side in range(2):
                n = _face_pairs(index, tile, local, offset, tile_node, s, coords[s, 0], coords[s, 1],
                                coords[s, 2], axis, side, dummy, n, False)
        counts[s] = n


@nb.njit(cache=True, parallel=True)
def face_pair_fill(index, tile, local, offset, tile_node, coords, starts, pairs):
    for s in nb.prange(coords.shape[0]):
        view = pairs[starts[s]:]
        n = 0
        for axis in range(3):
            for side in range(2):
                n = _face_pairs(index, tile, local, offset, tile_node, s, coords[s, 0], coords[s, 1],
                                coords[s, 2], axis, side, view, n, True)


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


def global_union_parallel(index, tile, local, offset, tile_node, coords, parent):
    """Join the brick-local labels into bodies: across every brick face (scanned in
    parallel as pairs of nodes to join, repeats dropped) and between neighbouring inside
    tiles; only the unions themselves are serial."""
    counts = np.zeros(len(coords), dtype=np.int64)
    if len(coords):
        face_pair_counts(index, tile, local, offset, tile_node, coords, counts)
    starts = np.zeros(len(coords) + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    pairs = np.empty((int(starts[-1]), 2), dtype=np.int64)
    if len(coords):
        face_pair_fill(index, tile, local, offset, tile_node, coords, starts[:-1], pairs)
    union_pairs_and_tiles(pairs, tile_node, parent)


@nb.njit(cache=True, parallel=True)
def node_sizes(local, offset, n_nodes):
    """Inside voxels of every brick-local node (tiles not included)."""
    size = np.zeros(n_nodes, dtype=np.int64)
    K = local.shape[0]
    for s in nb.prange(K):
        br = local[s]
        o = offset[s]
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
def drop_voxels(bricks, local, offset, node_body, dropped):
    """Inside voxels of the bodies flagged in ``dropped`` become outside (|value|)."""
    for s in nb.prange(bricks.shape[0]):
        for i in range(B):
            for j in range(B):
                for k in range(B):
                    q = local[s, i, j, k]
                    if q >= 0 and dropped[node_body[offset[s] + q]]:
                        bricks[s, i, j, k] = abs(bricks[s, i, j, k])
