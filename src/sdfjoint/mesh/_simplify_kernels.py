"""numba kernels of the simplification: its edge collapses and its deviation measure (private; see
:mod:`sdfjoint.mesh.simplify`).

**Collapses** (:func:`collapse_within`). A vertex v is collapsed into a
neighbour u (u keeps its place, v's faces take u instead of v, the two faces
on edge vu go) when the mesh stays closed and manifold (the link condition:
u and v share exactly the two neighbours across edge vu), no face flips or
thins to a sliver, and the surface moves by less than the bound. How far it
moves is estimated per collapse and summed per face over the collapses it
has taken part in, so a face's figure bounds its distance from the raw
surface (:func:`_collapse_error`). The bound is raised in steps, so that the
smallest moves are made first, everywhere, before larger ones build on them.

**Deviation measure.** Triangles are bucketed by the cell (edge ``h``) of their centroid on a
hashed lattice (sorted cell keys, no dense array over the box); a point's
distance is the least exact point-triangle distance over the buckets within
``ring`` cells, so any triangle within ``ring * h - extent`` of the point is
seen, where extent is the largest centroid-to-corner distance.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .query import dist2_point_triangle

#: the most faces around one vertex a collapse reads; larger stars are left as they are
STAR_MAX = 64


@nb.njit(cache=True, inline="always")
def _key(i, j, k, dims):
    return (i * dims[1] + j) * dims[2] + k


@nb.njit(cache=True, parallel=True)
def centroid_keys(V, F, lo, inv_h, dims, keys, cen, rad):
    """``keys[q]``: hashed cell of face q's centroid ``cen[q]``; ``rad[q]``: the largest
    centroid-to-corner distance (a ball holding the triangle). Returns the largest of them."""
    m = F.shape[0]
    for q in nb.prange(m):
        cx = (V[F[q, 0], 0] + V[F[q, 1], 0] + V[F[q, 2], 0]) / 3.0
        cy = (V[F[q, 0], 1] + V[F[q, 1], 1] + V[F[q, 2], 1]) / 3.0
        cz = (V[F[q, 0], 2] + V[F[q, 1], 2] + V[F[q, 2], 2]) / 3.0
        e = 0.0
        for c in range(3):
            d = ((V[F[q, c], 0] - cx) ** 2 + (V[F[q, c], 1] - cy) ** 2 + (V[F[q, c], 2] - cz) ** 2) ** 0.5
            e = max(e, d)
        cen[q, 0], cen[q, 1], cen[q, 2] = cx, cy, cz
        rad[q] = e
        i = int((cx - lo[0]) * inv_h)
        j = int((cy - lo[1]) * inv_h)
        k = int((cz - lo[2]) * inv_h)
        keys[q] = _key(min(max(i, 0), dims[0] - 1), min(max(j, 0), dims[1] - 1), min(max(k, 0), dims[2] - 1), dims)
    return rad.max() if m else 0.0


@nb.njit(cache=True, inline="always")
def _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad):
    """The least squared distance from p to the faces of bucket s, below ``best`` (a face whose
    ball lies farther than the best so far is not measured)."""
    for t in range(ustart[s], ustart[s + 1]):
        q = order[t]
        g = ((cen[q, 0] - px) ** 2 + (cen[q, 1] - py) ** 2 + (cen[q, 2] - pz) ** 2) ** 0.5 - rad[q]
        if g > 0.0 and g * g >= best:
            continue
        a, b, c = F[q, 0], F[q, 1], F[q, 2]
        d2 = dist2_point_triangle(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1],
                                  V[b, 2], V[c, 0], V[c, 1], V[c, 2])
        if d2 < best:
            best = d2
    return best


@nb.njit(cache=True, parallel=True)
def window_distance(P, V, F, order, ukeys, ustart, cen, rad, lo, inv_h, dims, ring, cap2, out):
    """``out[p]``: distance from point p to the nearest bucketed triangle within ``ring`` cells, at most sqrt(cap2).

    ``order`` lists the faces by cell key; ``ukeys`` are the distinct keys and
    ``ustart`` where each one's faces start in ``order`` (one more entry at
    the end). The point's own cell is scanned first, so that the balls of
    most faces elsewhere already lie beyond the best distance.
    """
    nk = ukeys.shape[0]
    for p in nb.prange(P.shape[0]):
        px, py, pz = P[p, 0], P[p, 1], P[p, 2]
        ci = min(max(int((px - lo[0]) * inv_h), 0), dims[0] - 1)
        cj = min(max(int((py - lo[1]) * inv_h), 0), dims[1] - 1)
        ck = min(max(int((pz - lo[2]) * inv_h), 0), dims[2] - 1)
        best = cap2
        own = _key(ci, cj, ck, dims)
        s = np.searchsorted(ukeys, own)
        if s < nk and ukeys[s] == own:
            best = _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad)
        for i in range(max(ci - ring, 0), min(ci + ring, dims[0] - 1) + 1):
            for j in range(max(cj - ring, 0), min(cj + ring, dims[1] - 1) + 1):
                for k in range(max(ck - ring, 0), min(ck + ring, dims[2] - 1) + 1):
                    key = _key(i, j, k, dims)
                    if key == own:
                        continue
                    s = np.searchsorted(ukeys, key)
                    if s >= nk or ukeys[s] != key:
                        continue
                    best = _scan_cell(s, px, py, pz, best, V, F, order, ustart, cen, rad)
        out[p] = best ** 0.5


@nb.njit(cache=True)
def _star(v, F, head, nxt, tail, alive, sa, sb, sf, sc):
    """The alive faces (v, a, b) around vertex v, read from its list of corners (dead ones are unlinked).

    Fills ``sa``, ``sb`` (the face's next two corners, in the face's order),
    ``sf`` (the face) and ``sc`` (v's corner in it); returns how many, or -1
    when there are more than STAR_MAX.
    """
    k = head[v]
    prev = -1
    n = 0
    while k != -1:
        f = k // 3
        nk = nxt[k]
        if not alive[f]:
            if prev == -1:
                head[v] = nk
            else:
                nxt[prev] = nk
            if nk == -1:
                tail[v] = prev
        else:
            if n >= STAR_MAX:
                return -1
            c = k - 3 * f
            sa[n] = F[f, (c + 1) % 3]
            sb[n] = F[f, (c + 2) % 3]
            sf[n] = f
            sc[n] = c
            n += 1
            prev = k
        k = nk
    return n


@nb.njit(cache=True, inline="always")
def _cross(V, o, a, b):
    """(a - o) x (b - o) for vertices o, a, b."""
    ax = V[a, 0] - V[o, 0]
    ay = V[a, 1] - V[o, 1]
    az = V[a, 2] - V[o, 2]
    bx = V[b, 0] - V[o, 0]
    by = V[b, 1] - V[o, 1]
    bz = V[b, 2] - V[o, 2]
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@nb.njit(cache=True)
def _flat_star(V, v, n, sa, sb, cos_flat):
    """Whether v's star is flat: every face's normal within the angle of ``cos_flat`` of the star's
    area-weighted normal. Returns (flat, that normal, the largest distance of a ring vertex from the
    plane through v with it)."""
    nx = 0.0
    ny = 0.0
    nz = 0.0
    for j in range(n):
        cx, cy, cz = _cross(V, v, sa[j], sb[j])
        nx += cx
        ny += cy
        nz += cz
    nn = (nx * nx + ny * ny + nz * nz) ** 0.5
    if nn <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    nx /= nn
    ny /= nn
    nz /= nn
    far = 0.0
    for j in range(n):
        cx, cy, cz = _cross(V, v, sa[j], sb[j])
        if cx * nx + cy * ny + cz * nz < cos_flat * (cx * cx + cy * cy + cz * cz) ** 0.5:
            return False, nx, ny, nz, 0.0
        a = sa[j]
        far = max(far, abs((V[a, 0] - V[v, 0]) * nx + (V[a, 1] - V[v, 1]) * ny + (V[a, 2] - V[v, 2]) * nz))
    return True, nx, ny, nz, far


@nb.njit(cache=True)
def _collapse_error(V, v, u, n, sa, sb, flat, nx, ny, nz, far, cos_normal, min_cross, max_edge2):
    """How far collapsing v into its neighbour u moves the surface (mm), or -1 when it must not be done.

    Every face (v, a, b) of the star off edge vu becomes (u, a, b); it must
    keep twice its area above ``min_cross``, its normal within the angle of
    ``cos_normal`` of the old face's (of the star's, when it is flat) and its
    new edge ua no longer than ``sqrt(max_edge2)``.
    A flat star and its new faces both lie within ``far`` of v's plane and
    cover the same polygon (no face flipped), so the move is at most 2 far;
    otherwise it is the larger of u's distance from the old faces' planes and
    v's distance from the new faces.
    """
    err = 0.0
    vd2 = np.inf
    for j in range(n):
        a = sa[j]
        b = sb[j]
        if a == u or b == u:
            continue
        if (V[a, 0] - V[u, 0]) ** 2 + (V[a, 1] - V[u, 1]) ** 2 + (V[a, 2] - V[u, 2]) ** 2 > max_edge2:
            return -1.0
        cx, cy, cz = _cross(V, u, a, b)
        cl = (cx * cx + cy * cy + cz * cz) ** 0.5
        if cl <= min_cross:
            return -1.0
        if flat:
            if cx * nx + cy * ny + cz * nz < cos_normal * cl:
                return -1.0
            continue
        mx, my, mz = _cross(V, v, a, b)
        ml = (mx * mx + my * my + mz * mz) ** 0.5
        if ml <= 0.0 or cx * mx + cy * my + cz * mz < cos_normal * cl * ml:
            return -1.0
        err = max(err, abs((V[u, 0] - V[v, 0]) * mx + (V[u, 1] - V[v, 1]) * my + (V[u, 2] - V[v, 2]) * mz) / ml)
        vd2 = min(vd2, dist2_point_triangle(V[v, 0], V[v, 1], V[v, 2], V[u, 0], V[u, 1], V[u, 2],
                                            V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1], V[b, 2]))
    if flat:
        return 2.0 * far
    return max(err, vd2 ** 0.5)


@nb.njit(cache=True)
def collapse_within(V, F, bounds, cos_flat, cos_normal, min_cross, max_edge2, valence_max):
    """Edge collapses of a closed, oriented, manifold mesh (V, F) within a rising bound.

    For each bound of ``bounds`` (mm, rising) the vertices are visited in
    order until none changes: a vertex whose star changed since it was last
    visited is tried against each neighbour, least error first
    (:func:`_collapse_error` plus the largest error its faces carry), and the
    first collapse within the bound that keeps the mesh manifold is made: the
    link condition holds, the two neighbours across edge vu keep at least
    three faces, and u gets at most ``valence_max`` faces. Vertices never
    move, so a collapse's error is the only one it adds.

    Returns (faces, alive): the faces after the collapses (vertex indices
    into V) and which of them remain.
    """
    nv = V.shape[0]
    nf = F.shape[0]
    F = F.copy()
    # each vertex's corners (3 f + c) in a linked list; a collapse appends v's list to u's
    head = np.full(nv, -1, np.int64)
    tail = np.full(nv, -1, np.int64)
    nxt = np.full(3 * nf, -1, np.int64)
    for f in range(nf):
        for c in range(3):
            v = F[f, c]
            k = 3 * f + c
            if head[v] == -1:
                head[v] = k
            else:
                nxt[tail[v]] = k
            tail[v] = k
    alive = np.ones(nf, np.bool_)
    gone = np.zeros(nv, np.bool_)
    dirty = np.ones(nv, np.bool_)
    ferr = np.zeros(nf)
    mark = np.zeros(nv, np.int64)
    stamp = 0
    sa = np.empty(STAR_MAX, np.int64)
    sb = np.empty(STAR_MAX, np.int64)
    sf = np.empty(STAR_MAX, np.int64)
    sc = np.empty(STAR_MAX, np.int64)
    ua = np.empty(STAR_MAX, np.int64)
    ub = np.empty(STAR_MAX, np.int64)
    uf = np.empty(STAR_MAX, np.int64)
    uc = np.empty(STAR_MAX, np.int64)
    cand = np.empty(STAR_MAX, np.int64)
    cerr = np.empty(STAR_MAX)
    faces_left = nf
    for bound in bounds:
        dirty[:] = True
        done = 1
        while done:
            done = 0
            for v in range(nv):
                if gone[v] or not dirty[v] or faces_left <= 8:
                    continue
                dirty[v] = False
                n = _star(v, F, head, nxt, tail, alive, sa, sb, sf, sc)
                if n < 3:
                    continue
                carried = 0.0
                for j in range(n):
                    carried = max(carried, ferr[sf[j]])
                if carried >= bound:
                    continue
                flat, nx, ny, nz, far = _flat_star(V, v, n, sa, sb, cos_flat)
                if flat and carried + 2.0 * far > bound:
                    flat = False
                nc = 0
                if flat:  # every neighbour moves the surface alike: try them in turn, checking each when tried
                    for j in range(n):
                        cand[j] = j
                        cerr[j] = carried + 2.0 * far
                    nc = n
                else:  # the least error first
                    for j in range(n):
                        e = _collapse_error(V, v, sa[j], n, sa, sb, flat, nx, ny, nz, far, cos_normal, min_cross,
                                            max_edge2)
                        if e >= 0.0 and carried + e <= bound:
                            i = nc
                            while i > 0 and cerr[i - 1] > carried + e:
                                cand[i] = cand[i - 1]
                                cerr[i] = cerr[i - 1]
                                i -= 1
                            cand[i] = j
                            cerr[i] = carried + e
                            nc += 1
                for i in range(nc):
                    u = sa[cand[i]]
                    if flat and _collapse_error(V, v, u, n, sa, sb, flat, nx, ny, nz, far, cos_normal, min_cross,
                                                max_edge2) < 0.0:
                        continue
                    x = sb[cand[i]]
                    y = -1
                    for j in range(n):
                        if sb[j] == u:
                            y = sa[j]
                    m = _star(u, F, head, nxt, tail, alive, ua, ub, uf, uc)
                    if y < 0 or m < 3 or m + n - 4 > valence_max:
                        continue
                    stamp += 1
                    for j in range(m):
                        mark[ua[j]] = stamp
                    common = 0
                    for j in range(n):
                        if mark[sa[j]] == stamp:
                            common += 1
                    if common != 2:
                        continue
                    if _star(x, F, head, nxt, tail, alive, ua, ub, uf, uc) <= 3:
                        continue
                    if _star(y, F, head, nxt, tail, alive, ua, ub, uf, uc) <= 3:
                        continue
                    for j in range(n):
                        f = sf[j]
                        if sa[j] == u or sb[j] == u:
                            alive[f] = False
                            faces_left -= 1
                        else:
                            F[f, sc[j]] = u
                            ferr[f] = cerr[i]
                        dirty[sa[j]] = True
                    if head[u] == -1:
                        head[u] = head[v]
                    else:
                        nxt[tail[u]] = head[v]
                    tail[u] = tail[v]
                    head[v] = -1
                    gone[v] = True
                    done += 1
                    break
    return F, alive
