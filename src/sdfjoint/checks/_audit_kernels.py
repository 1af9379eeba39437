"""numba kernels of the print checks (private; see :mod:`sdfjoint.checks.audit`)."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..grid._label_kernels import _find, _union  # union-find root with path compression, join of two roots
# the print mesh's topology kernels, under the names the pipeline and tests know them by here
from ..mesh._defect_kernels import (face_edge_defects, nonmanifold_vertices, shells,  # noqa: F401
                                    vertex_faces_csr, vertex_shells)
from ..mesh._topology_kernels import det3


# --------------------------------------------------------------------------- #
# parts and shells of the print mesh
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, parallel=True)
def face_bodies(faces, vertex_body, body, n):
    """``body[q]`` = the body of face q's first corner; returns the faces of every body -1 .. n-2
    (``out[b + 1]``)."""
    m = faces.shape[0]
    nch = max(1, min(64, m // 65536))
    part = np.zeros((nch, n), dtype=np.int64)
    for ch in nb.prange(nch):
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            b = vertex_body[faces[q, 0]]
            body[q] = b
            part[ch, b + 1] += 1
    out = np.zeros(n, dtype=np.int64)
    for ch in range(nch):
        out += part[ch]
    return out


@nb.njit(cache=True)
def remap_bodies(body, remap):
    """``body[q] = remap[body[q] + 1]`` in place."""
    for q in range(body.shape[0]):
        body[q] = remap[body[q] + 1]


# --------------------------------------------------------------------------- #
# per-part counts and samples of the print checks (audit.part_topology, audit.part_bodies)
# --------------------------------------------------------------------------- #
def face_chunks(n_faces: int) -> int:
    """Contiguous face ranges of the per-part kernels."""
    return int(max(1, min(64, n_faces // 65536)))


@nb.njit(cache=True, parallel=True)
def part_face_stats(face_part, bad_face, pinched, n_parts, nch):
    """Per chunk of faces and part: faces, faces on bad edges, faces at pinched vertices (nch, 3, P).

    Labels outside 0 .. n_parts-1 are not counted.
    """
    m = face_part.shape[0]
    out = np.zeros((nch, 3, n_parts), dtype=np.int64)
    for ch in nb.prange(nch):
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            p = face_part[q]
            if p < 0 or p >= n_parts:
                continue
            out[ch, 0, p] += 1
            if bad_face[q]:
                out[ch, 1, p] += 1
            if pinched[q]:
                out[ch, 2, p] += 1
    return out


@nb.njit(cache=True, parallel=True)
def pick_part_faces(face_part, chunk_counts, rank_off, ranks, out):
    """``out[rank_off[p] + i]`` = the face of part p whose rank among p's faces (in face order) is
    ``ranks[rank_off[p] + i]`` (ranks increasing within each part); ``chunk_counts`` (nch, P) are
    the faces of every part in every chunk (:func:`part_face_stats`)."""
    m = face_part.shape[0]
    nch, n_parts = chunk_counts.shape
    for ch in nb.prange(nch):
        seen = np.zeros(n_parts, dtype=np.int64)
        nxt = np.empty(n_parts, dtype=np.int64)
        for p in range(n_parts):
            for c in range(ch):
                seen[p] += chunk_counts[c, p]
            i = rank_off[p]
            while i < rank_off[p + 1] and ranks[i] < seen[p]:
                i += 1
            nxt[p] = i
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            p = face_part[q]
            if p < 0 or p >= n_parts:
                continue
            i = nxt[p]
            if i < rank_off[p + 1] and ranks[i] == seen[p]:
                out[i] = q
                nxt[p] = i + 1
            seen[p] += 1


@nb.njit(cache=True, parallel=True)
def part_face_counts_chunked(face_part, n_parts, nch):
    """Faces of every part 0 .. n_parts-1 in every chunk of faces (nch, P)."""
    m = face_part.shape[0]
    out = np.zeros((nch, n_parts), dtype=np.int64)
    for ch in nb.prange(nch):
        for q in range(ch * m // nch, (ch + 1) * m // nch):
            p = face_part[q]
            if p >= 0 and p < n_parts:
                out[ch, p] += 1
    return out


@nb.njit(cache=True)
def shell_volumes(faces, vertices, ref, root, vol):
    """Signed volume of every connected surface (faces joined through shared vertices).

    ``root[v]`` becomes the union-find root of vertex v (-1 for a vertex no
    face uses) and ``vol[r]`` the signed volume (divergence theorem: the sum
    of ``det(a, b, c) / 6`` over the surface's faces) of the surface rooted at
    r. An outward-oriented closed surface has a positive volume, the wall of a
    sealed cavity inside a solid a negative one. Positions are taken in
    float64 relative to ``ref`` (a closed surface's volume does not depend on
    the origin; a near one keeps the determinants small). Returns the number
    of surfaces.
    """
    nv = vertices.shape[0]
    par = np.empty(nv, dtype=np.int64)
    for v in range(nv):
        par[v] = v
        root[v] = -1
    for q in range(faces.shape[0]):
        _union(par, faces[q, 0], faces[q, 1])
        _union(par, faces[q, 0], faces[q, 2])
    for v in range(nv):
        vol[v] = 0.0
    for q in range(faces.shape[0]):
        i, j, k = faces[q, 0], faces[q, 1], faces[q, 2]
        a0, a1, a2 = vertices[i, 0] - ref[0], vertices[i, 1] - ref[1], vertices[i, 2] - ref[2]
        b0, b1, b2 = vertices[j, 0] - ref[0], vertices[j, 1] - ref[1], vertices[j, 2] - ref[2]
        c0, c1, c2 = vertices[k, 0] - ref[0], vertices[k, 1] - ref[1], vertices[k, 2] - ref[2]
        det = det3(a0, a1, a2, b0, b1, b2, c0, c1, c2)
        r = _find(par, faces[q, 0])
        vol[r] += det / 6.0
        for c in range(3):
            root[faces[q, c]] = r
    n = 0
    for v in range(nv):
        if root[v] == v:
            n += 1
    return n
