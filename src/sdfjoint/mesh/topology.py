"""Topology of a print mesh: open or mis-oriented edges and pinched vertices, per face.

A closed, consistently oriented surface traverses every edge once in each
direction and has one closed fan of faces around every vertex; the checks run
on each vertex's star in parallel (:mod:`sdfjoint.mesh._defect_kernels`).
"""

from __future__ import annotations

import numpy as np

from . import _defect_kernels as _dk

__all__ = ["mesh_defects"]


def mesh_defects(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Per face: on an open or mis-oriented edge; touching a pinched (non-manifold) vertex.

    An edge a -> b of a closed, consistently oriented surface is traversed
    b -> a by exactly one other face and a -> b by none; a vertex is manifold
    when its faces form one closed fan. Both from each vertex's star, in one
    parallel pass (:func:`sdfjoint.mesh._defect_kernels.star_defects`).
    """
    faces = mesh.faces
    off, vf = _dk.vertex_faces_csr(faces, len(mesh.vertices))
    bad_face = np.zeros(len(faces), dtype=np.bool_)
    pinched = np.zeros(len(faces), dtype=np.bool_)
    _dk.star_defects(faces, off, vf, bad_face, pinched)
    return bad_face, pinched
