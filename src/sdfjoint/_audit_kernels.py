"""numba kernels of the print checks (private; see :mod:`sdfjoint.audit`)."""

from __future__ import annotations

import numba as nb
import numpy as np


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


