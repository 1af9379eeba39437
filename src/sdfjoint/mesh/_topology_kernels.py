"""numba kernels of the print mesh's topology (private; see :class:`sdfjoint.mesh.extract.PrintMesh`).

Signed volume, the faces around each vertex (CSR), the edge-manifold test from
each vertex's star and the face components through shared edges.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..grid._label_kernels import _find, _link  # union-find root with path compression, join of two roots


@nb.njit(cache=True, inline="always")
def det3(ax, ay, az, bx, by, bz, cx, cy, cz):
    """det(a, b, c): six times the signed volume of the tetrahedron (0, a, b, c)."""
    return ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)


@nb.njit(cache=True, parallel=True)
def signed_volume(verts, faces):
    """Sum over faces of det(v0, v1, v2) / 6 (divergence theorem)."""
    acc = 0.0
    for q in nb.prange(faces.shape[0]):
        a = faces[q, 0]
        b = faces[q, 1]
        c = faces[q, 2]
        acc += det3(verts[a, 0], verts[a, 1], verts[a, 2], verts[b, 0], verts[b, 1], verts[b, 2],
                    verts[c, 0], verts[c, 1], verts[c, 2])
    return acc / 6.0


@nb.njit(cache=True, inline="always")
def _has_directed(faces, g, a, b):
    """Does face g traverse the directed edge a -> b?"""
    for c in range(3):
        if faces[g, c] == a and faces[g, (c + 1) % 3] == b:
            return True
    return False


@nb.njit(cache=True)
def face_components(faces, off, vf):
    """Connected components of faces through shared edges (union-find).

    Returns labels 0 .. n-1 in order of first appearance, and n.
    """
    m = faces.shape[0]
    parent = np.arange(m)
    for q in range(m):
        for c in range(3):
            a = faces[q, c]
            b = faces[q, (c + 1) % 3]
            for k in range(off[a], off[a + 1]):
                g = vf[k]
                if g <= q:
                    continue
                if faces[g, 0] == b or faces[g, 1] == b or faces[g, 2] == b:
                    ra = _find(parent, q)
                    rb = _find(parent, g)
                    if ra != rb:
                        parent[rb] = ra
    labels = np.full(m, -1, dtype=np.int64)
    root_label = np.full(m, -1, dtype=np.int64)
    n = 0
    for q in range(m):
        r = _find(parent, q)
        if root_label[r] < 0:
            root_label[r] = n
            n += 1
        labels[q] = root_label[r]
    return labels, n


@nb.njit(cache=True)
def _fill_vertex_faces(faces, off, vf):
    pos = off[:-1].copy()
    for q in range(faces.shape[0]):
        for c in range(3):
            v = faces[q, c]
            vf[pos[v]] = q
            pos[v] += 1


def vertex_faces_csr(faces, nv):
    """CSR of the faces around each vertex (``vf`` int32 where the faces fit): faces of v are
    ``vf[off[v]:off[v+1]]``; counted and filled in numba, with no int64 copy of the faces."""
    off = np.zeros(nv + 1, dtype=np.int64)
    _count_vertex_faces(faces, off)
    np.cumsum(off, out=off)
    vf = np.empty(int(off[nv]), dtype=np.int32 if len(faces) < 2**31 - 1 else np.int64)
    _fill_vertex_faces(faces, off, vf)
    return off, vf


@nb.njit(cache=True)
def _count_vertex_faces(faces, off):
    for q in range(faces.shape[0]):
        for c in range(3):
            off[faces[q, c] + 1] += 1


@nb.njit(cache=True, inline="always")
def join_face(parent, faces, q, o, used):
    """Join the corners of face q (union-find nodes ``o`` + vertex, lower roots kept) and mark them used."""
    a = faces[q, 0]
    used[a] = True
    ra = _find(parent, o + a)
    for c in range(1, 3):
        b = faces[q, c]
        used[b] = True
        rb = _find(parent, o + b)
        if ra != rb:
            ra = _link(parent, ra, rb)


@nb.njit(cache=True)
def vertex_connected_shells(faces, nv):
    """Number of connected surfaces (faces joined through shared vertices; for a manifold
    mesh the same as through shared edges)."""
    parent = np.arange(nv).astype(np.int32)
    used = np.zeros(nv, dtype=np.bool_)
    for q in range(faces.shape[0]):
        join_face(parent, faces, q, 0, used)
    n = 0
    for v in range(nv):
        if used[v] and _find(parent, v) == v:
            n += 1
    return n


@nb.njit(cache=True)
def range_fill_vertex_faces(faces, v0, v1, off):
    """The face ids of the CSR whose offsets ``off`` (vertices v0 .. v1 - 1) are given."""
    n = v1 - v0
    pos = off[:-1].copy()
    vf = np.empty(off[n], dtype=np.int32)
    for q in range(faces.shape[0]):
        for c in range(3):
            v = faces[q, c]
            if v >= v0 and v < v1:
                vf[pos[v - v0]] = q
                pos[v - v0] += 1
    return vf


@nb.njit(cache=True, parallel=True)
def star_edge_defects(faces, v0, v1, off, vf):
    """Directed edges a -> b with tail a in v0 .. v1 - 1 (found in a's star) that are not
    matched by exactly one reversed edge, or that another face also traverses the same way."""
    bad = 0
    for a in nb.prange(v0, v1):
        s0 = off[a - v0]
        s1 = off[a - v0 + 1]
        for k in range(s0, s1):
            q = vf[k]
            if faces[q, 0] == faces[q, 1] or faces[q, 1] == faces[q, 2] or faces[q, 2] == faces[q, 0]:
                bad += 1  # a face with a repeated corner closes nothing
                continue
            c = 0
            while faces[q, c] != a:
                c += 1
            b = faces[q, (c + 1) % 3]
            n_rev = 0
            n_same = 0
            for m in range(s0, s1):
                g = vf[m]
                if g == q:
                    continue
                if _has_directed(faces, g, b, a):
                    n_rev += 1
                if _has_directed(faces, g, a, b):
                    n_same += 1
            if n_rev != 1 or n_same != 0:
                bad += 1
    return bad
