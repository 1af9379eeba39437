"""From posed pieces of a file to the :class:`SkinnedMesh` of §3.1: what every loader shares.

A loader (glTF in :mod:`.character`, assimp in :mod:`.assimp`) reads the
file's meshes into :class:`Part` objects, each posed in the rest pose in the
file's Y-up world with dense weights over the links.  :class:`PartsReader`
checks them the same way for every format and assembles the character: the
parts are joined, rotated from Y up to the print frame's Z up, welded (the
repair step of §3.1, :mod:`.weld`), scaled to the requested height, stood on
z = 0 and centred on x = y = 0.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, SettingsError
from .skinned import LeftOut, SkinnedMesh
from .weld import WELD_RELATIVE, weld

__all__ = ["MAX_WEIGHT_BYTES", "Part", "PartsReader", "check_height", "nearest_link", "placed", "rigid_part"]

log = logging.getLogger(__name__)

#: Weights this far below zero are float noise and are clipped; lower is an error.
NEGATIVE_WEIGHT_TOL = 1e-6
#: Largest dense per-part weight table (vertices x links, float64) sdfjoint builds.
MAX_WEIGHT_BYTES = 4 << 30


def check_height(height: Any) -> float:
    """`height` (mm) as a float; anything but a finite positive number is a :class:`SettingsError`."""
    if isinstance(height, bool):
        raise SettingsError(f"height must be a positive number of millimetres, got {height!r}")
    try:
        value = float(height)
    except (TypeError, ValueError):
        raise SettingsError(f"height must be a positive number of millimetres, got {height!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise SettingsError(f"height must be a positive number of millimetres, got {height!r}")
    return value


@dataclass
class Part:
    """One kept mesh piece, posed, in the file's world coordinates (Y up)."""

    label: str
    positions: np.ndarray  # (n, 3) float64
    triangles: np.ndarray  # (m, 3) int64
    weights: np.ndarray  # (n, L) float64, rows sum to 1
    skinned: bool
    influences: int


def nearest_link(node: int, parent: list[int], link_of_node: dict[int, int]) -> int:
    """Link index of `node` or of its nearest ancestor (by `parent`, -1 at a root) that is a link, -1 if none."""
    while node >= 0:
        if node in link_of_node:
            return link_of_node[node]
        node = parent[node]
    return -1


def placed(positions: np.ndarray, world: np.ndarray) -> np.ndarray:
    """`positions` (n, 3) moved by the (4, 4) transform `world`."""
    return positions @ world[:3, :3].T + world[:3, 3]


def rigid_part(label: str, positions: np.ndarray, triangles: np.ndarray, world: np.ndarray, link: int,
               n_links: int) -> Part:
    """A rigid piece: placed by its node's `world` transform, wholly (weight 1) on `link`."""
    weights = np.zeros((len(positions), n_links))
    weights[:, link] = 1.0
    return Part(label, placed(positions, world), triangles, weights, False, 1)


class PartsReader:
    """Checks and assembly shared by the loaders; a subclass sets ``name`` (the file's name, for messages)."""

    name: str

    def fail(self, message: str) -> InputError:
        return InputError(f"{self.name}: {message}")

    # -- checks of a part ----------------------------------------------------

    def check_positions(self, positions: np.ndarray, subject: str) -> None:
        if not np.all(np.isfinite(positions)):
            bad = int(np.count_nonzero(~np.all(np.isfinite(positions), axis=1)))
            raise self.fail(f"{subject} has {bad} vertices with NaN or infinite positions")

    def check_weight_memory(self, n: int, n_links: int, subject: str) -> None:
        """Refuse a dense (vertices x links) weight table larger than :data:`MAX_WEIGHT_BYTES`."""
        need = n * n_links * 8
        if need > MAX_WEIGHT_BYTES:
            raise self.fail(
                f"{subject} has {n} vertices over {n_links} links: its weight table would need "
                f"{need / 2**30:.1f} GiB (limit {MAX_WEIGHT_BYTES / 2**30:.0f} GiB)"
            )

    def checked_weights(self, weights: np.ndarray, subject: str) -> np.ndarray:
        """Skinning weights as stored, finite and not negative (float noise below zero clipped)."""
        if not np.all(np.isfinite(weights)):
            raise self.fail(f"{subject} has NaN or infinite skinning weights")
        if weights.size and weights.min() < -NEGATIVE_WEIGHT_TOL:
            raise self.fail(f"{subject} has negative skinning weights (down to {weights.min():.3g})")
        return np.clip(weights, 0.0, None)

    def normalised_weights(self, weights: np.ndarray, subject: str) -> np.ndarray:
        """Rows of `weights` scaled to sum to 1; a vertex whose weights are all zero is an error."""
        total = weights.sum(axis=1)
        zero = total <= 0
        if zero.any():
            raise self.fail(
                f"{subject} has {int(zero.sum())} of {len(weights)} vertices whose skinning weights are all zero"
            )
        return weights / total[:, None]

    # -- the character -------------------------------------------------------

    def assemble(
        self, parts: list[Part], height: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict, float]:
        """Vertices (mm, print frame), faces, float32 weights, piece of each vertex, counts and scale."""
        positions = np.concatenate([p.positions for p in parts])
        weights = np.concatenate([p.weights for p in parts])
        piece = np.concatenate([np.full(len(p.positions), i, dtype=np.int32) for i, p in enumerate(parts)])
        offsets = np.cumsum([0] + [len(p.positions) for p in parts])
        faces = np.concatenate([p.triangles + offsets[i] for i, p in enumerate(parts)])
        if len(faces) == 0:
            raise self.fail("the character has no triangles")

        # glTF Y up -> print frame Z up: (x, y, z) -> (x, -z, y), a proper rotation.
        positions = np.stack([positions[:, 0], -positions[:, 2], positions[:, 1]], axis=1)

        # Keep only vertices that some triangle uses.
        used = np.unique(faces)
        remap = np.full(len(positions), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        positions, weights, piece, faces = positions[used], weights[used], piece[used], remap[faces]
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        diagonal = float(np.linalg.norm(hi - lo))
        if hi[2] - lo[2] <= 0 or diagonal <= 0:
            raise self.fail("the character is flat along its up axis (glTF +Y), so it has no height")
        n_before = len(positions)
        positions, faces, weights, piece, dropped = weld(positions, faces, weights, piece, WELD_RELATIVE * diagonal)
        if len(faces) == 0:
            raise self.fail(f"all {dropped} triangles of the character are degenerate (repeated vertices)")

        lo, hi = positions.min(axis=0), positions.max(axis=0)
        if hi[2] - lo[2] <= 0:
            raise self.fail("the character is flat along its up axis (glTF +Y), so it has no height")
        scale = height / float(hi[2] - lo[2])
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        vertices = (positions - centre) * scale
        vertices[:, 2] = np.maximum(vertices[:, 2], 0.0)  # exact floor despite rounding
        counts = {
            "vertices_before_weld": int(n_before),
            "vertices_after_weld": int(len(vertices)),
            "triangles": int(len(faces)),
            "degenerate_faces_dropped": int(dropped),
        }
        log.debug("welded %d -> %d vertices, dropped %d degenerate faces", n_before, len(vertices), dropped)
        return vertices, faces, weights.astype(np.float32), piece, counts, float(scale)

    def skinned_mesh(
        self, parts: list[Part], left_out: list[LeftOut], height: float, *, link_names: list[str],
        link_parent: np.ndarray, link_node: list[int], source: str, meshes: int, skins: int,
        found_first: dict[str, Any] | None = None, found_last: dict[str, Any] | None = None,
    ) -> SkinnedMesh:
        """The assembled character (:meth:`assemble`); its ``info`` holds `found_first`, the counts every
        loader reports, `found_last`, then the weld's counts."""
        vertices, faces, weights, piece, counts, mm_per_unit = self.assemble(parts, height)
        n_skinned = sum(p.skinned for p in parts)
        info = {
            **(found_first or {}),
            "meshes": meshes,
            "primitives": len(parts),
            "skinned_primitives": n_skinned,
            "rigid_primitives": len(parts) - n_skinned,
            "skins": skins,
            "links": len(link_names),
            "influences": max(p.influences for p in parts),
            "left_out": len(left_out),
            **(found_last or {}),
            **counts,
        }
        return SkinnedMesh(
            vertices=vertices,
            faces=faces,
            weights=weights,
            piece=piece,
            pieces=[p.label for p in parts],
            link_names=link_names,
            link_parent=link_parent,
            link_node=np.array(link_node, dtype=np.int64),
            mm_per_unit=mm_per_unit,
            left_out=left_out,
            source=source,
            info=info,
        )
