"""The character of a glTF file: which primitives are the skinned mesh of §3.1, posed in the rest pose.

The paper's input (§3.1) is a mesh ``(V, F)`` with linear-blend-skinning weights
``w_il`` over a tree of links ``L`` with parent function ``P``.  In glTF that is

* every primitive with ``JOINTS_n``/``WEIGHTS_n`` on a node with a ``skin``
  (all meshes, all skins), and
* every mesh whose node hangs (at any depth) under a joint node: such a rigid
  piece belongs wholly (weight 1) to its nearest joint ancestor.

Links are the joint nodes of all skins, identified by node index, so several
skins over one skeleton share their links.  Meshes outside the skeleton (a
pedestal, a ground plane) are left out and reported.  A skinned vertex is
posed at ``sum_j w_j G_j B_j v`` (eq. 1 with ``T_l = G_l B_l``), a rigid piece
at ``G_node v``; :mod:`.assemble` then makes the print-frame mesh of them.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from ..errors import InputError
from .accessors import FAN, MODE_NAMES, STRIP, TRIANGLES
from .assemble import Part, nearest_link, rigid_part
from .scene import SceneGraph
from .skinned import LeftOut, SkinnedMesh

__all__ = ["GltfCharacter"]

log = logging.getLogger(__name__)


class GltfCharacter(SceneGraph):
    """Reads the skinned character of one glTF document (:meth:`load`)."""

    def load(self, height: float) -> SkinnedMesh:
        """The character, `height` mm tall in the print frame (see :func:`sdfjoint.io.load.load_skinned`)."""
        self.check_extensions()
        self.check_image_uris()
        if not self.skins:
            raise InputError(
                f"{self.name} has no skin: sdfjoint needs a skinned mesh (JOINTS_0/WEIGHTS_0 over a skeleton)"
            )
        self.read_scene()

        # Links: the joint nodes of all skins, by node index, in order of first appearance.
        self.link_of_node: dict[int, int] = {}
        for joints in self.skin_joints:
            for node in joints:
                self.link_of_node.setdefault(node, len(self.link_of_node))
        link_node = list(self.link_of_node)
        self.n_links = len(link_node)
        link_parent = np.array([self._nearest_link(self.parent[n]) for n in link_node], dtype=np.int64)
        link_names = [self.node_name(n) for n in link_node]

        parts, left_out = self._collect_parts()
        if not parts:
            raise self.fail(
                "no mesh is skinned or hangs under a joint node, so there is no character to load"
            )
        mesh = self.skinned_mesh(
            parts, left_out, height, link_names=link_names, link_parent=link_parent, link_node=link_node,
            source=str(self.doc.path), meshes=len(self.meshes), skins=len(self.skins),
        )
        log.debug("loaded %s: %s", self.name, mesh.info)
        return mesh

    def _nearest_link(self, node: int) -> int:
        return nearest_link(node, self.parent, self.link_of_node)

    def _collect_parts(self) -> tuple[list[Part], list[LeftOut]]:
        order, scene_label = self.scene_nodes()
        parts: list[Part] = []
        left_out: list[LeftOut] = []
        used_meshes: set[int] = set()
        labels: set[str] = set()
        skin_matrices: dict[int, np.ndarray] = {}

        for node_index in order:
            node = self.nodes[node_index]
            if node.mesh is None:
                continue
            m = self.index(node.mesh, len(self.meshes), f"node {node_index}")
            used_meshes.add(m)
            mesh = self.meshes[m]
            mesh_label = mesh.name or node.name or f"mesh{m}"
            node_label = node.name or mesh.name or f"node{node_index}"
            skin = None
            if node.skin is not None:
                skin = self.index(node.skin, len(self.skins), f"the skin of node {node_index}")
            owner = self._nearest_link(node_index)
            primitives = list(mesh.primitives or [])
            if not primitives:
                left_out.append(LeftOut(node_label, f"mesh '{mesh_label}' has no primitives"))
                continue
            kept_here, orphans = 0, []
            for k, prim in enumerate(primitives):
                what = f"primitive {k} of mesh '{mesh_label}'"
                mode = 4 if prim.mode is None else prim.mode
                if mode in MODE_NAMES:
                    left_out.append(
                        LeftOut(f"{mesh_label}/{k}", f"{MODE_NAMES[mode]} primitive (mode {mode}) has no surface")
                    )
                    continue
                if mode not in (TRIANGLES, STRIP, FAN):
                    raise self.fail(f"{what} has unknown mode {mode!r}")
                has_skin_data = self.attribute(prim, "JOINTS_0") is not None and (
                    self.attribute(prim, "WEIGHTS_0") is not None
                )
                if has_skin_data and skin is not None:
                    if skin not in skin_matrices:
                        skin_matrices[skin] = self.skin_matrices(skin)
                    part = self._skinned_part(prim, mode, skin, skin_matrices[skin], what)
                elif owner >= 0:
                    part = self._rigid_part(prim, mode, node_index, owner, what)
                else:
                    orphans.append((k, has_skin_data))
                    continue
                label = f"{mesh_label}/{k}"
                if label in labels:
                    label, n = f"{node_label}:{mesh_label}/{k}", 2
                    while label in labels:
                        label, n = f"{node_label}:{mesh_label}/{k}#{n}", n + 1
                labels.add(label)
                part.label = label
                parts.append(part)
                kept_here += 1
                log.debug("kept %s (%s, %d vertices)", label, "skinned" if part.skinned else "rigid", len(part.positions))
            for k, has_skin_data in orphans:
                if has_skin_data:
                    reason = f"has JOINTS_0/WEIGHTS_0 but node {node_index} has no skin and no joint ancestor"
                else:
                    reason = "is neither skinned nor under a joint node of any skin"
                if kept_here == 0 and len(orphans) == len(primitives):
                    left_out.append(LeftOut(node_label, f"mesh '{mesh_label}' {reason}"))
                    log.debug("left out %s: mesh %s", node_label, reason)
                    break
                left_out.append(LeftOut(f"{mesh_label}/{k}", f"primitive {reason}"))

        for m, mesh in enumerate(self.meshes):
            if m not in used_meshes:
                label = mesh.name or f"mesh{m}"
                left_out.append(LeftOut(label, f"mesh is not used by any node of {scene_label}"))
        return parts, left_out

    def _skinned_part(self, prim: Any, mode: int, skin: int, matrices: np.ndarray, what: str) -> Part:
        positions, triangles, attrs = self.geometry(prim, mode, what)
        n = len(positions)
        self.check_weight_memory(n, self.n_links, what)
        n_sets = len(attrs) // 2
        joints = np.concatenate([attrs[f"JOINTS_{s}"] for s in range(n_sets)], axis=1)
        weights = self.checked_weights(np.concatenate([attrs[f"WEIGHTS_{s}"] for s in range(n_sets)], axis=1), what)
        n_joints = len(matrices)
        bad = (joints >= n_joints) & (weights > 0)
        if bad.any():
            raise self.fail(
                f"{what} uses joint index {int(joints[bad].max())}, but skin {skin} has {n_joints} joints"
            )
        joints = np.where(joints < n_joints, joints, 0)
        weights = self.normalised_weights(weights, what)

        # v' = sum_c w_c (G_j B_j) v   (eq. 1 with T_l = G_l B_l, the rest pose)
        homo = np.concatenate([positions, np.ones((n, 1))], axis=1)
        posed = np.zeros((n, 3))
        for c in range(joints.shape[1]):
            m = matrices[joints[:, c]]
            posed += weights[:, c, None] * np.einsum("nij,nj->ni", m[:, :3, :], homo)

        link_of_joint = np.array([self.link_of_node[j] for j in self.skin_joints[skin]], dtype=np.int64)
        link_weights = np.zeros((n, self.n_links))
        np.add.at(link_weights, (np.arange(n)[:, None], link_of_joint[joints]), weights)
        influences = int(np.count_nonzero(link_weights, axis=1).max()) if n else 0
        return Part("", posed, triangles, link_weights, True, influences)

    def _rigid_part(self, prim: Any, mode: int, node: int, link: int, what: str) -> Part:
        positions, triangles, _ = self.geometry(prim, mode, what)
        self.check_weight_memory(len(positions), self.n_links, what)
        return rigid_part("", positions, triangles, self.world[node], link, self.n_links)

