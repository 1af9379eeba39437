"""The rotation keys of a glTF file's animations, sampled into the links' world rotations (§5.2, beyond it).

The paper leaves joint types, ranges and hinge axes to the user (§5.2
"User-Intervention"); a rigged character's animations show them.
:func:`read_motion` reads every animation's ``rotation`` channels (LINEAR,
STEP and CUBICSPLINE samplers; translations, scales and morph weights are
not read) and samples each animation at the union of its key times (a
CUBICSPLINE channel also between its keys, where the spline can overshoot
them).  At each sample the local rotation of every node is the channel's
value or, for a node without a channel in that animation, its rest rotation;
world rotations compose them from the root, scales ignored.  The result,
:class:`SkeletonMotion`, holds each link's world rotation in the print frame
(Z up) at every sample and at rest; :mod:`sdfjoint.rig.animation` turns them
into joint ranges.

A broken file (an accessor index out of range, an accessor of the wrong type
or with fewer bytes than it declares, an output count that does not fit its
sampler) raises :class:`~sdfjoint.errors.InputError` with one line.  Keys that
cannot be used (times not increasing, NaN or zero quaternions, an unknown
interpolation, a channel on a node with a ``matrix``) skip that channel with
a warning in :attr:`SkeletonMotion.warnings`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .gltf import read_document
from .scene import SceneGraph
from .schema import is_int

__all__ = ["Clip", "SkeletonMotion", "Y_UP_TO_Z_UP", "read_motion"]

log = logging.getLogger(__name__)

#: glTF's Y up to the print frame's Z up, (x, y, z) -> (x, -z, y) (as :mod:`.assemble` turns the mesh).
Y_UP_TO_Z_UP = Rotation.from_matrix([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
#: samples of a CUBICSPLINE segment between two keys (besides the keys)
SPLINE_STEPS = 3
#: the most (samples x nodes) rotations one animation is sampled into
MAX_SAMPLES = 20_000_000


@dataclass
class Clip:
    """One animation: its sample times (s) and each link's world rotation at them (print frame)."""

    name: str
    #: (S,) sample times, increasing
    times: np.ndarray
    #: (S, L, 4) unit quaternions (x, y, z, w): link l's world rotation at sample s, print frame
    link_rotations: np.ndarray
    #: nodes that have a usable rotation channel in this animation
    animated_nodes: frozenset[int]
    #: rotation channels read, and their samplers' interpolations
    channels: int = 0
    interpolations: tuple[str, ...] = ()


@dataclass
class SkeletonMotion:
    """The links' world rotations over every animation of a file, and at rest (print frame, Z up).

    ``node_parent`` is the glTF node tree (-1 at a root) and ``link_node`` each
    link's node, so that :meth:`moving` can tell which joints any channel moves.
    """

    source: str
    link_names: list[str]
    link_node: list[int]
    node_parent: list[int]
    #: (L, 4) rest world rotation of every link, print frame
    rest: np.ndarray
    clips: list[Clip] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: animations in the file (including those with no usable rotation channel)
    animations_in_file: int = 0

    def path_nodes(self, a: int, b: int) -> set[int]:
        """Nodes whose local rotation changes link `b`'s rotation relative to link `a`'s.

        Those on the tree path between their nodes, below their common ancestor.
        """
        def up(n: int) -> list[int]:
            out = []
            while n >= 0:
                out.append(n)
                n = self.node_parent[n]
            return out

        pa, pb = up(self.link_node[a]), up(self.link_node[b])
        common = set(pa) & set(pb)
        return {n for n in pa + pb if n not in common}

    def moving(self, a: int, b: int) -> list[Clip]:
        """The clips with a rotation channel on a node between links `a` and `b` (:meth:`path_nodes`)."""
        nodes = self.path_nodes(a, b)
        return [c for c in self.clips if c.animated_nodes & nodes]


def read_motion(path: str | Path, link_node: list[int] | np.ndarray, link_names: list[str]) -> SkeletonMotion:
    """Read the animations of the glTF file at `path` as the world rotations of its links.

    Parameters
    ----------
    path : str or Path
        The glTF file the character was loaded from.
    link_node, link_names : sequences
        The glTF node and name of each link (``SkinnedMesh.link_node``, ``.link_names``).

    Returns
    -------
    SkeletonMotion
        One :class:`Clip` per animation with at least one usable rotation
        channel; the skipped channels and animations in ``warnings``.

    Raises
    ------
    InputError
        The file, or an accessor or sampler its animations use, is broken.
    """
    reader = _MotionReader(read_document(Path(path)))
    return reader.motion([int(n) for n in link_node], list(link_names))


@dataclass
class _Channel:
    node: int
    times: np.ndarray
    values: np.ndarray  # (K, 4), or (3 K, 4) for CUBICSPLINE: in-tangent, value, out-tangent per key
    interpolation: str

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Unit quaternions (len(t), 4) of the channel at times `t` (clamped to its keys)."""
        keys = self.times
        k = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 1)
        if self.interpolation == "CUBICSPLINE":
            v = self.values.reshape(-1, 3, 4)
            if len(keys) == 1:
                return _unit(v[np.zeros(len(t), dtype=np.int64), 1])
            k = np.minimum(k, len(keys) - 2)
            td = keys[k + 1] - keys[k]
            s = np.clip((t - keys[k]) / td, 0.0, 1.0)[:, None]
            s2, s3 = s * s, s * s * s
            q = ((2 * s3 - 3 * s2 + 1) * v[k, 1] + td[:, None] * (s3 - 2 * s2 + s) * v[k, 2]
                 + (-2 * s3 + 3 * s2) * v[k + 1, 1] + td[:, None] * (s3 - s2) * v[k + 1, 0])
            return _unit(q)
        v = self.values
        if self.interpolation == "STEP" or len(keys) == 1:
            return v[k]
        k = np.minimum(k, len(keys) - 2)
        s = np.clip((t - keys[k]) / (keys[k + 1] - keys[k]), 0.0, 1.0)
        return _slerp(v[k], v[k + 1], s)


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions, the shorter way round (glTF's LINEAR rotation)."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    near = theta < 1e-6
    sin = np.where(near, 1.0, np.sin(theta))
    w0 = np.where(near, 1.0 - s, np.sin((1.0 - s) * theta) / sin)
    w1 = np.where(near, s, np.sin(s * theta) / sin)
    return _unit(w0[:, None] * q0 + w1[:, None] * q1)


class _MotionReader(SceneGraph):
    """The animations of one document, read through its checked accessors."""

    def motion(self, link_node: list[int], link_names: list[str]) -> SkeletonMotion:
        self.read_scene()
        n = len(self.nodes)
        rest_local = Rotation.from_matrix(np.stack([_rotation_part(self._local_matrix(i)) for i in range(n)]))
        order = self._top_down()
        rest_world = self._compose([rest_local[i] for i in range(n)], order)
        raw = self.doc.raw.get("animations")
        out = SkeletonMotion(
            source=str(self.doc.path), link_names=link_names, link_node=link_node, node_parent=list(self.parent),
            rest=(Y_UP_TO_Z_UP * Rotation.concatenate([rest_world[i] for i in link_node])).as_quat(),
        )
        if raw is None:
            return out
        if not isinstance(raw, list):
            raise self.fail("animations is not a list")
        out.animations_in_file = len(raw)
        for i, anim in enumerate(raw):
            label = self._label(anim, i)
            channels = self._channels(anim, i, label, out.warnings)
            if not channels:
                out.warnings.append(f"{label} has no usable rotation channel on the skeleton's nodes; skipped")
                continue
            times = self._sample_times(channels)
            if len(times) * n > MAX_SAMPLES:
                out.warnings.append(f"{label} has {len(times)} samples over {n} nodes, more than "
                                    f"{MAX_SAMPLES} rotations; skipped")
                continue
            local = [rest_local[i] for i in range(n)]
            for ch in channels:
                local[ch.node] = Rotation.from_quat(ch.sample(times))
            world = self._compose(local, order, len(times))
            quats = np.stack([(Y_UP_TO_Z_UP * world[node]).as_quat() for node in link_node], axis=1)
            out.clips.append(Clip(name=label, times=times, link_rotations=quats,
                                  animated_nodes=frozenset(ch.node for ch in channels), channels=len(channels),
                                  interpolations=tuple(sorted({ch.interpolation for ch in channels}))))
            log.debug("%s: %d rotation channels, %d samples", label, len(channels), len(times))
        return out

    # -- the node tree ---------------------------------------------------------

    def _top_down(self) -> list[int]:
        """Every node after its parent."""
        depth = {}
        for i in range(len(self.nodes)):
            d, p = 0, self.parent[i]
            while p >= 0:
                d, p = d + 1, self.parent[p]
            depth[i] = d
        return sorted(range(len(self.nodes)), key=lambda i: depth[i])

    def _compose(self, local: list[Rotation], order: list[int], samples: int | None = None) -> list[Rotation]:
        """World rotations from local ones (each node's parent's world times its local)."""
        world: list[Rotation | None] = [None] * len(self.nodes)
        for i in order:
            mine = local[i]
            if samples is not None and mine.single:
                mine = Rotation.from_quat(np.tile(mine.as_quat(), (samples, 1)))
            p = self.parent[i]
            world[i] = mine if p < 0 else world[p] * mine
        return world  # type: ignore[return-value]

    # -- animations ------------------------------------------------------------

    @staticmethod
    def _label(anim, i: int) -> str:
        name = anim.get("name") if isinstance(anim, dict) else None
        return f"animation {i} ({name!r})" if isinstance(name, str) and name else f"animation {i}"

    def _channels(self, anim, i: int, label: str, warnings: list[str]) -> list[_Channel]:
        """The usable rotation channels of animation `i`; broken accessors raise, unusable keys warn."""
        where = f"animations[{i}]"
        if not isinstance(anim, dict):
            raise self.fail(f"{where} is not an object")
        samplers = anim.get("samplers") or []
        channels = anim.get("channels") or []
        for key, value in (("samplers", samplers), ("channels", channels)):
            if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
                raise self.fail(f"{where}.{key} is not a list of objects")
        out: list[_Channel] = []
        seen: set[int] = set()
        for c, ch in enumerate(channels):
            target = ch.get("target")
            if not isinstance(target, dict):
                raise self.fail(f"{where}.channels[{c}].target is not an object")
            if target.get("path") != "rotation" or target.get("node") is None:
                continue  # translation, scale, weights, or an extension's target: not read
            what = f"channel {c} of {label}"
            node = self.index(target["node"], len(self.nodes), f"the target node of {what}")
            s = self.index(ch.get("sampler"), len(samplers), f"the sampler of {what}")
            sampler = samplers[s]
            interpolation = sampler.get("interpolation", "LINEAR")
            if interpolation not in INTERPOLATIONS:
                warnings.append(f"{what}: unknown interpolation {interpolation!r}; channel skipped")
                continue
            if self.nodes[node].matrix is not None:
                warnings.append(f"{what} animates node {node} ({self.node_name(node)}), which has a matrix; "
                                "channel skipped")
                continue
            times, values = self._keys(sampler, s, label, interpolation)
            cubic = interpolation == "CUBICSPLINE"
            problem = _key_problem(times, values, values[1::3] if cubic else values)
            if problem:
                warnings.append(f"{what} ({self.node_name(node)}): {problem}; channel skipped")
                continue
            if node in seen:
                warnings.append(f"{what}: node {node} ({self.node_name(node)}) has a second rotation channel; "
                                "the first is used")
                continue
            seen.add(node)
            if cubic:  # the values are unit quaternions, the tangents are not
                values = values.copy()
                values[1::3] = _unit(values[1::3])
            else:
                values = _unit(values)
            out.append(_Channel(node, times, values, interpolation))
        return out

    def _keys(self, sampler: dict, s: int, label: str, interpolation: str) -> tuple[np.ndarray, np.ndarray]:
        """Key times (K,) and rotation outputs (K or 3 K, 4) of sampler `s`, types and counts checked."""
        what = f"sampler {s} of {label}"
        for key in ("input", "output"):
            if not is_int(sampler.get(key)):
                raise self.fail(f"the {key} of {what} is {sampler.get(key)!r}, not an accessor index")
        a_in = self.index(sampler["input"], len(self.accessors), f"the input of {what}")
        a_out = self.index(sampler["output"], len(self.accessors), f"the output of {what}")
        acc_in, acc_out = self.accessors[a_in], self.accessors[a_out]
        if acc_in.type != "SCALAR" or acc_in.componentType != 5126:
            raise self.fail(f"the input of {what} (accessor {a_in}) is not float SCALAR key times")
        if acc_out.type != "VEC4" or not (acc_out.componentType == 5126 or (
                acc_out.componentType in (5120, 5121, 5122, 5123) and acc_out.normalized)):
            raise self.fail(f"the output of {what} (accessor {a_out}) is not float or normalised VEC4 rotations")
        times = self.read_accessor(a_in, f"the key times of {what}").reshape(-1).astype(np.float64)
        values = self.read_float(a_out, f"the rotations of {what}")
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        if len(values) != per_key * len(times):
            raise self.fail(f"{what} has {len(times)} key times but {len(values)} rotations"
                            + (" (CUBICSPLINE stores three per key)" if per_key == 3 else ""))
        return times, values

    @staticmethod
    def _sample_times(channels: list[_Channel]) -> np.ndarray:
        """The union of the channels' key times, with a CUBICSPLINE channel's in-between samples."""
        parts = []
        for ch in channels:
            parts.append(ch.times)
            if ch.interpolation == "CUBICSPLINE" and len(ch.times) > 1:
                f = np.arange(1, SPLINE_STEPS + 1) / (SPLINE_STEPS + 1)
                parts.append((ch.times[:-1, None] + np.diff(ch.times)[:, None] * f[None, :]).ravel())
        return np.unique(np.concatenate(parts))


def _key_problem(times: np.ndarray, values: np.ndarray, rotations: np.ndarray) -> str | None:
    """Why keys cannot be sampled (NaN, times not increasing, a zero quaternion among `rotations`), or None."""
    if not np.all(np.isfinite(times)):
        return "its key times hold NaN or infinite values"
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        return "its key times are not increasing"
    if not np.all(np.isfinite(values)):
        return "its rotations hold NaN or infinite values"
    if np.any(np.linalg.norm(rotations, axis=1) < 1e-8):
        return "a rotation is a zero quaternion"
    return None


def _rotation_part(m: np.ndarray) -> np.ndarray:
    """The rotation of a local transform's 3x3 part (polar decomposition; a mirror's sign dropped)."""
    u, _, vt = np.linalg.svd(m[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return r
