"""The glTF scene graph: node tree, local and world transforms, the default scene and skins (§3.1).

The node graph must be a tree (one parent per node, no cycle); a node's world
transform ``G`` composes its ancestors' local transforms (``matrix`` or TRS)
from the root.  A skin's joint matrices ``G_j B_j`` (``B_j`` its inverse bind
matrices) are the ``T_l`` of eq. 1 in the rest pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .accessors import Accessors

__all__ = ["SceneGraph"]


class SceneGraph(Accessors):
    """Nodes, transforms and skins of a document, on top of its accessors."""

    def read_scene(self) -> None:
        """Set ``parent`` (of every node, -1 for a root), ``world`` (every node's global transform)
        and ``skin_joints`` (the joint nodes of every skin), each checked."""
        self.parent = self._node_parents()
        self.world = self._world_transforms()
        self.skin_joints = [self._skin_joints(i) for i in range(len(self.skins))]

    # -- nodes ---------------------------------------------------------------

    def _node_parents(self) -> list[int]:
        """Parent of every node (-1 for roots); a node with two parents or a cycle is an error."""
        n = len(self.nodes)
        parent = [-1] * n
        for i, node in enumerate(self.nodes):
            for child in node.children or []:
                c = self.index(child, n, f"a child of node {i}")
                if c == i:
                    raise self.fail(f"node cycle: node {i} is its own child")
                if parent[c] >= 0:
                    raise self.fail(f"node {c} has two parents ({parent[c]} and {i}); the node graph must be a tree")
                parent[c] = i
        # With one parent each, a cycle is a parent chain that never reaches a root.
        state = [0] * n  # 0 unseen, 1 on the current chain, 2 reaches a root
        for start in range(n):
            chain = []
            i = start
            while i >= 0 and state[i] == 0:
                state[i] = 1
                chain.append(i)
                i = parent[i]
            if i >= 0 and state[i] == 1:
                raise self.fail(f"node cycle through node {i} ({self.node_name(i)})")
            for j in chain:
                state[j] = 2
        return parent

    def node_name(self, i: int) -> str:
        name = self.nodes[i].name
        return str(name) if name else f"node{i}"

    def _local_matrix(self, i: int) -> np.ndarray:
        node = self.nodes[i]
        if node.matrix is not None:
            m = self._floats(node.matrix, 16, f"the matrix of node {i}")
            return m.reshape(4, 4).T  # glTF stores column-major
        t = self._floats(node.translation, 3, f"the translation of node {i}") if node.translation else np.zeros(3)
        r = self._floats(node.rotation, 4, f"the rotation of node {i}") if node.rotation else np.array([0, 0, 0, 1.0])
        s = self._floats(node.scale, 3, f"the scale of node {i}") if node.scale else np.ones(3)
        norm = np.linalg.norm(r)
        if norm == 0:
            raise self.fail(f"the rotation of node {i} is a zero quaternion")
        m = np.eye(4)
        m[:3, :3] = _quaternion_matrix(r / norm) * s[None, :]
        m[:3, 3] = t
        return m

    def _floats(self, values: Any, n: int, what: str) -> np.ndarray:
        try:
            a = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(f"{what} is not a list of numbers") from None
        except OverflowError:  # a JSON integer beyond the float range
            raise self.fail(f"{what} holds a number too large for a float") from None
        if a.shape != (n,):
            raise self.fail(f"{what} has {a.size} numbers, expected {n}")
        if not np.all(np.isfinite(a)):
            raise self.fail(f"{what} holds NaN or infinite values")
        return a

    def _world_transforms(self) -> list[np.ndarray]:
        """Global transform of every node, composed from its root (parents are acyclic)."""
        world: list[np.ndarray | None] = [None] * len(self.nodes)
        for start in range(len(self.nodes)):
            chain = []
            i = start
            while i >= 0 and world[i] is None:
                chain.append(i)
                i = self.parent[i]
            base = np.eye(4) if i < 0 else world[i]
            for j in reversed(chain):
                base = base @ self._local_matrix(j)
                world[j] = base
        return world  # type: ignore[return-value]

    def scene_nodes(self) -> tuple[list[int], str]:
        """Nodes of the default scene (``scene``, else scene 0) in depth-first order."""
        scenes = list(self.g.scenes or [])
        if scenes:
            s = self.g.scene if self.g.scene is not None else 0
            s = self.index(s, len(scenes), "the default scene")
            roots = [self.index(r, len(self.nodes), f"scene {s}") for r in scenes[s].nodes or []]
            label = f"scene {s}"
        else:
            roots = [i for i, p in enumerate(self.parent) if p < 0]
            label = "the node tree"
        order: list[int] = []
        seen: set[int] = set()
        stack = list(reversed(roots))
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            order.append(i)
            stack.extend(reversed([int(c) for c in self.nodes[i].children or []]))
        return order, label

    # -- skins ---------------------------------------------------------------

    def _skin_joints(self, s: int) -> list[int]:
        joints = self.skins[s].joints or []
        if not joints:
            raise self.fail(f"skin {s} has no joints")
        return [self.index(j, len(self.nodes), f"joint {k} of skin {s}") for k, j in enumerate(joints)]

    def skin_matrices(self, s: int) -> np.ndarray:
        """Joint matrices ``G_j @ IBM_j`` of skin `s`, shape (J, 4, 4)."""
        joints = self.skin_joints[s]
        ibm_index = self.skins[s].inverseBindMatrices
        if ibm_index is None:
            ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4))
        else:
            what = f"the inverse bind matrices of skin {s}"
            a = self.index(ibm_index, len(self.accessors), what)
            acc = self.accessors[a]
            if acc.type != "MAT4" or acc.componentType != 5126:
                raise self.fail(f"{what} (accessor {a}) are not float MAT4")
            data = self.read_accessor(a, what)
            if len(data) < len(joints):
                raise self.fail(f"{what} has {len(data)} matrices for {len(joints)} joints")
            if not np.all(np.isfinite(data)):
                raise self.fail(f"{what} holds NaN or infinite values")
            ibm = data[: len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)
        return np.stack([self.world[j] for j in joints]) @ ibm


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)`` (glTF order)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
