"""The skinned mesh that loading produces and every later stage reads (§3.1).

This module holds only the data type so that stages can depend on it without
importing file-format code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LeftOut:
    """A piece of the input that is not part of the character, and why."""

    name: str
    reason: str


@dataclass
class SkinnedMesh:
    """A character with linear-blend-skinning weights over a link tree (§3.1, eq. 1).

    Geometry is in the *print frame*: millimetres, Z up (glTF's +Y becomes +Z),
    rest pose, scaled so that the character is ``height`` mm tall along Z and
    stands on z = 0, centred on x = y = 0.

    Attributes
    ----------
    vertices : (V, 3) float64 ndarray
        Rest-pose positions in mm (print frame), duplicate vertices welded.
    faces : (F, 3) int64 ndarray
        Triangles indexing ``vertices``; degenerate (repeated index) faces removed.
    weights : (V, L) float32 ndarray
        Skinning weights w_il, non-negative, each row summing to 1.
    piece : (V,) int32 ndarray
        Index into ``pieces`` of the input primitive each vertex came from.
    pieces : list of str
        Names of the input primitives kept ("mesh/primitive" style).
    link_names : list of str
        Name of each link l (the joint node's name, or ``node<i>``).
    link_parent : (L,) int64 ndarray
        P(l): index of the parent link, -1 for a root (P(r) = omega).
    link_node : (L,) int64 ndarray
        Source node index of each link (glTF node).
    mm_per_unit : float
        Scale applied from source units (after node transforms) to mm.
    left_out : list of LeftOut
        Meshes in the file that are not part of the character.
    source : str
        Path of the input file.
    info : dict
        What was found in the file (counts of meshes, skins, primitives, ...), for reports.
    """

    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    piece: np.ndarray
    pieces: list[str]
    link_names: list[str]
    link_parent: np.ndarray
    link_node: np.ndarray
    mm_per_unit: float
    left_out: list[LeftOut] = field(default_factory=list)
    source: str = ""
    info: dict = field(default_factory=dict)

    @property
    def n_links(self) -> int:
        return len(self.link_names)

    def link_depth(self) -> np.ndarray:
        """Distance of each link from its root in P (root = 0)."""
        depth = np.full(self.n_links, -1, dtype=np.int64)
        for l in range(self.n_links):
            d, p, seen = 0, l, 0
            while self.link_parent[p] >= 0:
                p = int(self.link_parent[p])
                d += 1
                seen += 1
                if seen > self.n_links:
                    raise ValueError("cycle in the link tree")
            depth[l] = d
        return depth
