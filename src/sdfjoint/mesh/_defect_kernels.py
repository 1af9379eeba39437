"""numba kernels of the print mesh's defects and connected surfaces, in parallel (private; see
:func:`sdfjoint.mesh.topology.mesh_defects`).

The faces around every vertex (CSR, filled in parallel over contiguous face
ranges), the open or mis-oriented edges and the pinched vertices from each
vertex's star in one pass (:func:`star_defects`; :func:`face_edge_defects` and
:func:`nonmanifold_vertices` are the same checks face by face), and the number
of connected surfaces (:func:`shells`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._topology_kernels import join_face
from ..grid._label_kernels import _find, _link  # union-find root with path compression, join of two roots


@nb.njit(cache=True, inline="always")
def _corner(faces, g, v):
    """Which corner (0..2) of face g is vertex v (-1 if none)."""
    for c in range(3):
        if faces[g, c] == v:
            return c
    return -1


@nb.njit(cache=True, parallel=True)
def face_edge_defects(faces, off, vf, bad):
    """``bad[q] = True`` when an edge of face q is not matched by exactly one reversed edge.

    An edge a -> b of a watertight, consistently oriented surface is traversed
    b -> a by exactly one other face and a -> b by none.
    """
    for q in nb.prange(faces.shape[0]):
        for c in range(3):
            a = faces[q, c]
            b = faces[q, (c + 1) % 3]
            n_rev = 0
            n_same = 0
            for k in range(off[a], off[a + 1]):
                g = vf[k]
                if g == q:
                    continue
                ca = _corner(faces, g, a)
                if faces[g, (ca + 2) % 3] == b:  # g has b -> a
                    n_rev += 1
                if faces[g, (ca + 1) % 3] == b:  # g has a -> b
                    n_same += 1
            if n_rev != 1 or n_same != 0:
                bad[q] = True


@nb.njit(cache=True, parallel=True)
def nonmanifold_vertices(faces, off, vf, bad):
    """``bad[v] = True`` when the faces around vertex v do not form one closed fan.

    Walks the fan: from a face with corner (prev, v, next) to the face whose
    corner at v has ``prev`` equal to this ``next``; a vertex whose walk comes
    back before visiting all its faces is a pinch point (two cones touching at
    a vertex), and one whose walk cannot continue lies on a boundary.
    """
    for v in nb.prange(off.shape[0] - 1):
        k0, k1 = off[v], off[v + 1]
        deg = k1 - k0
        if deg == 0:
            continue
        g = vf[k0]
        steps = 0
        while True:
            c = _corner(faces, g, v)
            nxt = faces[g, (c + 1) % 3]
            found = -1
            for k in range(k0, k1):
                h = vf[k]
                ch = _corner(faces, h, v)
                if faces[h, (ch + 2) % 3] == nxt:
                    found = h
                    break
            steps += 1
            if found < 0 or steps > deg:
                bad[v] = True
                break
            if found == vf[k0]:
                if steps != deg:
                    bad[v] = True
                break
            g = found


# --------------------------------------------------------------------------- #
# the vertex-face table in parallel, and both defect checks in one pass over the stars
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def _chunk_counts(faces, nv, nch):
    """cnt[ch, v]: corners at vertex v among the faces of chunk ch (contiguous face ranges; a row per
    chunk, so that the chunks' counters share no cache line)."""
    n = faces.shape[0]
    cnt = np.zeros((nch, nv), dtype=np.int32)
    for ch in nb.prange(nch):
        c_ = cnt[ch]
        for q in range(ch * n // nch, (ch + 1) * n // nch):
            for c in range(3):
                c_[faces[q, c]] += 1
    return cnt


@nb.njit(cache=True, parallel=True)
def _chunk_offsets(cnt, off):
    """off: CSR offsets of the vertex degrees; cnt[ch, v] becomes the exclusive prefix over chunks, plus
    ``off[v]`` when every offset fits int32 (returned: the fill's positions are then ``cnt`` alone)."""
    nch, nv = cnt.shape
    nb_ = max(1, min(256, nv // 16384))
    tot = np.zeros(nb_ + 1, dtype=np.int64)
    for b in nb.prange(nb_):
        s = 0
        for v in range(b * nv // nb_, (b + 1) * nv // nb_):
            acc = 0
            for ch in range(nch):
                c = cnt[ch, v]
                cnt[ch, v] = acc
                acc += c
            off[v + 1] = acc
            s += acc
        tot[b + 1] = s
    for b in range(nb_):
        tot[b + 1] += tot[b]
    absolute = tot[nb_] < 2**31 - 1
    off[0] = 0
    for b in nb.prange(nb_):
        s = tot[b]
        for v in range(b * nv // nb_, (b + 1) * nv // nb_):
            if absolute:
                for ch in range(nch):
                    cnt[ch, v] += s
            s += off[v + 1]
            off[v + 1] = s
    return absolute


@nb.njit(cache=True, parallel=True)
def _chunk_fill(faces, off, cnt, vf, absolute):
    n = faces.shape[0]
    nch = cnt.shape[0]
    for ch in nb.prange(nch):
        c_ = cnt[ch]
        for q in range(ch * n // nch, (ch + 1) * n // nch):
            for c in range(3):
                v = faces[q, c]
                w = c_[v]
                vf[w if absolute else off[v] + w] = q
                c_[v] = w + 1


def vertex_faces_csr(faces, nv):
    """Faces around each vertex, ``vf[off[v]:off[v+1]]`` in increasing face order (int32 ids where
    they fit), counted and filled in parallel over contiguous face ranges: the same table as
    :func:`sdfjoint.mesh._topology_kernels.vertex_faces_csr`."""
    nch = int(max(1, min(nb.get_num_threads(), 4, len(faces) // 65536)))
    cnt = _chunk_counts(faces, nv, nch)
    off = np.empty(nv + 1, dtype=np.int64)
    absolute = bool(_chunk_offsets(cnt, off))
    vf = np.empty(int(off[nv]), dtype=np.int32 if len(faces) < 2**31 - 1 else np.int64)
    _chunk_fill(faces, off, cnt, vf, absolute)
    return off, vf


@nb.njit(cache=True, parallel=True)
def _max_degree(off):
    m = 0
    for v in nb.prange(off.shape[0] - 1):
        m = max(m, off[v + 1] - off[v])
    return m


@nb.njit(cache=True, inline="always")
def _edge_counts(faces, vf, k0, deg, nx, pv, q, b):
    """Faces of the star (other than q) traversing b -> a and a -> b."""
    n_rev = 0
    n_same = 0
    for e in range(deg):
        if vf[k0 + e] == q:
            continue
        if pv[e] == b:
            n_rev += 1
        if nx[e] == b:
            n_same += 1
    return n_rev, n_same


@nb.njit(cache=True, inline="always")
def _fan_pinched(sg, vf, k0, deg):
    """The fan walk of :func:`nonmanifold_vertices` over a star's entries (``sg[e]``: the entry after
    e, -1 if none): does it fail to come back to the first face after visiting all ``deg``?"""
    g = 0
    steps = 0
    while True:
        found = sg[g]
        steps += 1
        if found < 0 or steps > deg:
            return True
        if vf[k0 + found] == vf[k0]:
            return steps != deg
        g = found


@nb.njit(cache=True, inline="always")
def _star_edges_face_by_face(faces, vf, k0, deg, nx, pv, a, bad_face):
    """The edge check of a star holding a face with a repeated corner: face by face, as
    :func:`face_edge_defects`."""
    for e in range(deg):
        q = vf[k0 + e]
        if faces[q, 0] != faces[q, 1] and faces[q, 1] != faces[q, 2] and faces[q, 0] != faces[q, 2]:
            n_rev, n_same = _edge_counts(faces, vf, k0, deg, nx, pv, q, nx[e])
            if n_rev != 1 or n_same != 0:
                bad_face[q] = True
            continue
        first = True  # a face with a repeated corner: each of its corners at a, once
        for e2 in range(e):
            if vf[k0 + e2] == q:
                first = False
                break
        if not first:
            continue
        for c in range(3):
            if faces[q, c] != a:
                continue
            n_rev, n_same = _edge_counts(faces, vf, k0, deg, nx, pv, q, faces[q, (c + 1) % 3])
            if n_rev != 1 or n_same != 0:
                bad_face[q] = True


@nb.njit(cache=True, parallel=True)
def star_defects(faces, off, vf, bad_face, pinched):
    """:func:`face_edge_defects` and faces at :func:`nonmanifold_vertices`, from each vertex's star.

    Every vertex a reads its faces once: the corner after and before a in each
    (``nx``, ``pv``); an edge a -> b of face q is matched when exactly one other
    face of the star has b before a and none has b after a; the fan walk goes
    from a face to the first whose ``pv`` is this one's ``nx``. Faces on a bad
    edge get ``bad_face``, faces around a pinched vertex ``pinched``.
    """
    nv = off.shape[0] - 1
    maxdeg = _max_degree(off)
    nch = max(1, min(1024, nv // 2048))
    for ch in nb.prange(nch):
        nx = np.empty(maxdeg, dtype=np.int64)
        pv = np.empty(maxdeg, dtype=np.int64)
        sg = np.empty(maxdeg, dtype=np.int64)
        for a in range(ch * nv // nch, (ch + 1) * nv // nch):
            k0 = off[a]
            deg = off[a + 1] - k0
            if deg == 0:
                continue
            degenerate = False
            for e in range(deg):
                g = vf[k0 + e]
                f0 = faces[g, 0]
                f1 = faces[g, 1]
                f2 = faces[g, 2]
                # the first corner at a, as _corner finds it (selects, not branches, in the hot loop)
                i0 = f0 == a
                i1 = f1 == a
                nx[e] = f1 if i0 else (f2 if i1 else f0)
                pv[e] = f2 if i0 else (f0 if i1 else f1)
                if f0 == f1 or f1 == f2 or f0 == f2:
                    degenerate = True
            if not degenerate:  # each face once in the star: one sweep gives the counts and the fan's steps
                for e in range(deg):
                    b = nx[e]
                    n_rev = 0
                    n_same = 0  # counts e itself (pv[e] != nx[e]: not degenerate)
                    first = -1
                    for e2 in range(deg - 1, -1, -1):  # no branches: the first match is the last kept
                        mr = pv[e2] == b
                        first = e2 if mr else first
                        n_rev += mr
                        n_same += nx[e2] == b
                    sg[e] = first
                    if n_rev != 1 or n_same != 1:
                        bad_face[vf[k0 + e]] = True
            else:
                _star_edges_face_by_face(faces, vf, k0, deg, nx, pv, a, bad_face)
                for e in range(deg):  # the fan's next entry: the first whose corner before a is e's after
                    sg[e] = -1
                    for e2 in range(deg):
                        if pv[e2] == nx[e]:
                            sg[e] = e2
                            break
            if _fan_pinched(sg, vf, k0, deg):
                for e in range(deg):
                    pinched[vf[k0 + e]] = True


# --------------------------------------------------------------------------- #
# connected surfaces of the print mesh, in parallel over contiguous face ranges
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def vertex_shells(faces, nv, nch):
    """Number of connected surfaces (faces joined through shared vertices), as
    :func:`sdfjoint.mesh._topology_kernels.vertex_connected_shells` counts them.

    Each of ``nch`` contiguous face ranges joins its vertices in a union-find
    of its own (vertex v of range ch is node ``ch * nv + v`` of one forest);
    the surfaces are the ranges' components, less one for every join of two
    of them at a vertex that both ranges use. ``nch * nv`` must fit int32.
    """
    m = faces.shape[0]
    par = np.empty(nch * nv, dtype=np.int32)
    used = np.zeros((nch, nv), dtype=np.bool_)
    for ch in nb.prange(nch):
        o = ch * nv
        u = used[ch]
        for v in range(nv):
            par[o + v] = o + v
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            join_face(par, faces, q, o, u)
    nbk = max(1, min(256, nv // 8192))
    part = np.zeros(nbk, dtype=np.int64)
    shared = np.zeros(nbk, dtype=np.int64)
    for bk in nb.prange(nbk):
        n = 0
        sh = 0
        for v in range(bk * nv // nbk, (bk + 1) * nv // nbk):
            k = 0
            for ch in range(nch):
                if used[ch, v]:
                    k += 1
                    if par[ch * nv + v] == ch * nv + v:
                        n += 1
            sh += k > 1
        part[bk] = n
        shared[bk] = sh
    n = part.sum()
    if shared.sum() == 0:
        return n
    for v in range(nv):  # join the ranges' components at the vertices they share
        first = -1
        for ch in range(nch):
            if not used[ch, v]:
                continue
            if first < 0:
                first = ch * nv + v
                continue
            ra = _find(par, first)
            rb = _find(par, ch * nv + v)
            if ra != rb:
                _link(par, ra, rb)
                n -= 1
    return n


def shells(faces, nv):
    """:func:`vertex_shells` over as many face ranges as threads (at most 4)."""
    nch = int(max(1, min(nb.get_num_threads(), 4, len(faces) // 65536)))
    while nch > 1 and nch * nv >= 2**31 - 1:
        nch -= 1
    return int(vertex_shells(faces, nv, nch))
