"""Synthetic skinned characters written as real glTF 2.0 files (tests, examples).

Each character has an analytic segmentation: a vertex's largest skinning
weight switches link exactly at planes through the link boundaries, with a
linear blend over a fraction ``blend`` of a link length around each boundary
(the smooth LBS weights of §3.1, eq. 1).  The rest pose equals the mesh as
stored: inverse bind matrices are the inverses of the joint nodes' global
transforms, which are deliberately not the identity (random joint frames, an
``Armature`` node above the skeleton) so that a loader has to compose them.

Public generators
-----------------
:func:`skinned_cylinder`
    A capped cylinder along glTF +Y with a chain of links.
:func:`skinned_star`
    A hub with ``arms`` limbs, each a chain of links: a branching link tree.
:func:`write_character`
    Write any :class:`Character` with variations of the glTF encoding
    (normalised integer weights, sparse accessors, several skins, side-by-side
    buffers, Draco, a rigid piece under a joint, a mesh outside the skeleton).
:func:`write_bad_gltf`
    Deliberately broken files for the bad-input corpus (:data:`BAD_KINDS`).
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SettingsError

__all__ = [
    "BAD_KINDS",
    "Character",
    "ROBOT_BONES",
    "cylinder_character",
    "outer_area",
    "robot_character",
    "robot_pieces",
    "skinned_cylinder",
    "skinned_robot",
    "skinned_speckled",
    "skinned_star",
    "speckled_character",
    "star_arm_directions",
    "star_character",
    "write_bad_gltf",
    "write_character",
]

_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass
class Character:
    """A skinned character in glTF units and frame (Y up), rest pose as stored.

    Attributes
    ----------
    vertices : (V, 3) float64 ndarray
        Welded positions.
    faces : (F, 3) int64 ndarray
        Outward-oriented triangles of a closed surface.
    weights : (V, J) float64 ndarray
        Skinning weights, rows summing to 1.
    joint_names : list of str
        Name of each joint node.
    joint_parent : (J,) int64 ndarray
        Parent joint, -1 for the root.
    joint_origins : (J, 3) float64 ndarray
        Rest position of each joint (the start of its link).
    """

    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    joint_names: list[str]
    joint_parent: np.ndarray
    joint_origins: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)


# ----------------------------------------------------------------------------
# characters
# ----------------------------------------------------------------------------


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise SettingsError(f"{name} must be a positive number, got {value!r}")
    return value


def _at_least(value: int, minimum: int, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise SettingsError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_blend(blend: float) -> float:
    blend = float(blend)
    if not 0 <= blend < 1:
        raise SettingsError(f"blend must lie in [0, 1), got {blend!r}")
    return blend


def _chain_weights(c: np.ndarray, boundaries: np.ndarray, blend: float) -> np.ndarray:
    """Weights over a chain of ``len(boundaries) + 1`` links for chain coordinate `c`.

    Link ``k`` owns ``boundaries[k-1] <= c < boundaries[k]`` (in link lengths);
    across each boundary the weight ramps linearly over a width ``blend``,
    reaching 1/2 exactly on the boundary.
    """
    if blend > 0:
        t = np.clip((c[:, None] - boundaries[None, :]) / blend + 0.5, 0.0, 1.0)
    else:
        t = (c[:, None] >= boundaries[None, :]).astype(np.float64)
    ones = np.ones((len(c), 1))
    zeros = np.zeros((len(c), 1))
    return np.concatenate([ones, t], axis=1) - np.concatenate([t, zeros], axis=1)


def cylinder_character(
    *,
    n_links: int = 3,
    radius: float = 5.0,
    length: float = 30.0,
    segments: int = 48,
    rings_per_link: int = 8,
    blend: float = 0.15,
) -> Character:
    """A closed, capped cylinder along +Y (y = 0 .. `length`) with a chain of links.

    Link ``k`` spans ``k h <= y <= (k + 1) h`` with ``h = length / n_links``;
    joint ``k`` sits on the axis at ``y = k h`` (the root at the bottom).

    Parameters
    ----------
    n_links : int
        Number of links (joints) in the chain, at least 1.
    radius, length : float
        Cylinder size (any unit; the loader rescales).
    segments : int
        Vertices around each ring, at least 3.
    rings_per_link : int
        Rings of vertices per link along the axis (ring spacing ``h / rings_per_link``).
    blend : float
        Width of the linear weight blend around each boundary, as a fraction of `h`.

    Returns
    -------
    Character
        ``(n_links * rings_per_link + 1) * segments + 2`` vertices and
        ``2 * segments * (n_links * rings_per_link + 1)`` triangles.
    """
    n_links = _at_least(n_links, 1, "n_links")
    segments = _at_least(segments, 3, "segments")
    rings_per_link = _at_least(rings_per_link, 1, "rings_per_link")
    radius, length = _positive(radius, "radius"), _positive(length, "length")
    blend = _check_blend(blend)

    rows = n_links * rings_per_link + 1
    theta = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(theta), np.zeros(segments), -np.sin(theta)], axis=1)
    vertices, faces = _revolve(np.full(rows, radius), np.linspace(0.0, length, rows), ring, np.zeros(3),
                               np.eye(3), length)

    h = length / n_links
    weights = _chain_weights(vertices[:, 1] / h, np.arange(1, n_links, dtype=np.float64), blend)
    origins = np.zeros((n_links, 3))
    origins[:, 1] = h * np.arange(n_links)
    return Character(
        vertices=vertices,
        faces=faces,
        weights=weights,
        joint_names=[f"link{k}" for k in range(n_links)],
        joint_parent=np.arange(n_links, dtype=np.int64) - 1,
        joint_origins=origins,
    )


def star_arm_directions(arms: int) -> np.ndarray:
    """Unit directions of the arms of :func:`star_character` in the glTF XY plane.

    Arm 0 points down (-Y); the others follow at equal angles.
    """
    angle = -np.pi / 2 + 2 * np.pi * np.arange(arms) / arms
    return np.stack([np.cos(angle), np.sin(angle), np.zeros(arms)], axis=1)


def star_character(
    *,
    arms: int = 3,
    links_per_arm: int = 2,
    hub_radius: float = 6.0,
    arm_radius: float = 3.0,
    arm_length: float = 20.0,
    blend: float = 0.15,
    voxel: float | None = None,
) -> Character:
    """A hub (sphere) with `arms` capsule limbs in the glTF XY plane: a branching link tree.

    The root link is the hub, centred at the origin.  Arm ``i`` points along
    :func:`star_arm_directions` ``[i]``; it starts at distance `hub_radius` from
    the centre and is split into `links_per_arm` links of length
    ``arm_length / links_per_arm``.  A vertex belongs to the arm it lies
    furthest along; the hub/arm boundary is the plane at distance `hub_radius`
    along the arm, the others are planes at every link length after it.

    The surface is the zero level set of ``min(sphere, capsules)``, meshed by
    marching cubes at `voxel` (default ``arm_radius / 4``): closed, welded and
    oriented outward.

    Returns
    -------
    Character
        Joint 0 is the hub; joint ``1 + i * links_per_arm + k`` is link ``k`` of arm ``i``.
    """
    from skimage.measure import marching_cubes  # heavy import kept local

    arms = _at_least(arms, 2, "arms")
    if arms > 8:
        raise SettingsError(f"arms must be at most 8, got {arms}")
    links_per_arm = _at_least(links_per_arm, 1, "links_per_arm")
    hub_radius, arm_radius = _positive(hub_radius, "hub_radius"), _positive(arm_radius, "arm_radius")
    arm_length = _positive(arm_length, "arm_length")
    if arm_radius >= hub_radius:
        raise SettingsError(f"arm_radius ({arm_radius}) must be smaller than hub_radius ({hub_radius})")
    blend = _check_blend(blend)
    voxel = _positive(voxel if voxel is not None else arm_radius / 4, "voxel")

    dirs = star_arm_directions(arms)
    reach = hub_radius + arm_length
    half = reach + arm_radius + 3 * voxel
    n = int(math.ceil(2 * half / voxel)) + 1
    if n**3 > 64_000_000:
        raise SettingsError(f"voxel {voxel} is too small for this star ({n}^3 samples)")
    axis = -half + voxel * np.arange(n)
    gx, gy, gz = np.meshgrid(axis, axis, axis, indexing="ij")
    p = np.stack([gx, gy, gz], axis=-1)
    field = np.linalg.norm(p, axis=-1) - hub_radius
    for d in dirs:
        t = np.clip(p @ d, 0.0, reach)
        field = np.minimum(field, np.linalg.norm(p - t[..., None] * d, axis=-1) - arm_radius)
    verts, faces, _, _ = marching_cubes(field, 0.0, spacing=(voxel, voxel, voxel))
    vertices = verts.astype(np.float64) - half
    faces = _orient_outward(vertices, faces.astype(np.int64))

    seg = arm_length / links_per_arm
    along = vertices @ dirs.T  # (V, arms)
    arm = np.argmax(along, axis=1)
    c = (along[np.arange(len(vertices)), arm] - hub_radius) / seg
    chain = _chain_weights(c, np.arange(links_per_arm, dtype=np.float64), blend)  # hub + arm links
    n_joints = 1 + arms * links_per_arm
    weights = np.zeros((len(vertices), n_joints))
    weights[:, 0] = chain[:, 0]
    for k in range(links_per_arm):
        weights[np.arange(len(vertices)), 1 + arm * links_per_arm + k] = chain[:, 1 + k]

    names, parent, origins = ["hub"], [-1], [np.zeros(3)]
    for i in range(arms):
        for k in range(links_per_arm):
            names.append(f"arm{i}_{k}")
            parent.append(0 if k == 0 else len(names) - 2)
            origins.append(dirs[i] * (hub_radius + k * seg))
    return Character(
        vertices=vertices,
        faces=faces,
        weights=weights,
        joint_names=names,
        joint_parent=np.array(parent, dtype=np.int64),
        joint_origins=np.array(origins),
    )


def _orient_outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Flip all faces if the closed surface encloses negative signed volume."""
    tri = vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    return faces if volume > 0 else faces[:, ::-1].copy()


# ----------------------------------------------------------------------------
# writing glTF
# ----------------------------------------------------------------------------


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _quaternion(r: np.ndarray) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` of rotation matrix `r`."""
    tr = np.trace(r)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q) / np.linalg.norm(q)
    return [float(v) for v in q]


def _trs(m: np.ndarray) -> dict[str, list[float]]:
    """glTF TRS of a similarity transform (uniform positive scale)."""
    lin = m[:3, :3]
    scale = float(np.cbrt(np.linalg.det(lin)))
    return {
        "translation": [float(v) for v in m[:3, 3]],
        "rotation": _quaternion(lin / scale),
        "scale": [scale] * 3,
    }


def _box(centre: np.ndarray, half: Any) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned closed box with half-extents `half` (scalar or (3,)), outward oriented."""
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads], dtype=np.int64)
    vertices = centre + half * corners
    return vertices, _orient_outward(vertices - centre, faces)


class _Blob:
    """Binary buffer under construction plus the buffer views and accessors that index it."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, payload: bytes, target: int | None = None) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        entry: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(payload)}
        if target is not None:
            entry["target"] = target
        self.data += payload
        self.views.append(entry)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, component: int, kind: str, *, target: int | None = None,
                 normalized: bool = False, minmax: bool = False, data: bool = True) -> int:
        dtype = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}[component]
        array = np.ascontiguousarray(array, dtype=dtype)
        entry: dict[str, Any] = {"componentType": component, "count": int(len(array)), "type": kind}
        if data:
            entry["bufferView"] = self.view(array.tobytes(), target)
        if normalized:
            entry["normalized"] = True
        if minmax:
            flat = array.reshape(len(array), -1)
            entry["min"] = [float(v) for v in flat.min(axis=0)]
            entry["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(entry)
        return len(self.accessors) - 1

    def sparse(self, accessor: int, rows: np.ndarray, values: np.ndarray, component: int) -> None:
        """Add a sparse substitution of `rows` by `values` to `accessor`."""
        dtype = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}[component]
        index_type = _USHORT if rows.max() < 65536 else _UINT
        rows = np.ascontiguousarray(rows, dtype="<u2" if index_type == _USHORT else "<u4")
        self.accessors[accessor]["sparse"] = {
            "count": int(len(rows)),
            "indices": {"bufferView": self.view(rows.tobytes()), "componentType": index_type},
            "values": {"bufferView": self.view(np.ascontiguousarray(values, dtype=dtype).tobytes())},
        }


def _quantise_rows(weights: np.ndarray, top: int) -> np.ndarray:
    """Integer weights whose rows sum exactly to `top` (largest entry absorbs rounding)."""
    q = np.rint(weights * top).astype(np.int64)
    rows = np.arange(len(q))
    biggest = np.argmax(weights, axis=1)
    q[rows, biggest] += top - q.sum(axis=1)
    return q


def _influences(weights: np.ndarray, slots: int) -> tuple[np.ndarray, np.ndarray]:
    """Largest `slots` influences per vertex (joint index, weight), renormalised."""
    if weights.shape[1] < slots:  # fewer joints than slots: pad with zero influences
        weights = np.concatenate([weights, np.zeros((len(weights), slots - weights.shape[1]))], axis=1)
    order = np.argsort(-weights, axis=1, kind="stable")[:, :slots]
    w = np.take_along_axis(weights, order, axis=1)
    w = w / w.sum(axis=1, keepdims=True)
    order = np.where(w > 0, order, 0)
    return order, w


def _document(character: Character, *, seed: int | None, weights: str, sparse: bool, skins: int,
              weight_sets: int, armature_scale: float, rigid_under: int | None, outside_mesh: bool,
              draco: bool) -> tuple[dict, _Blob]:
    """The glTF JSON (as a dict) and binary buffer for `character`."""
    if weights not in ("float", "uint8", "uint16"):
        raise SettingsError(f"weights must be 'float', 'uint8' or 'uint16', got {weights!r}")
    skins = _at_least(skins, 1, "skins")
    weight_sets = _at_least(weight_sets, 1, "weight_sets")
    if weight_sets > 2:
        raise SettingsError(f"weight_sets must be 1 or 2, got {weight_sets}")
    armature_scale = _positive(armature_scale, "armature_scale")
    if draco and (sparse or weight_sets > 1 or weights != "float"):
        raise SettingsError("draco=True writes float weights in one set and no sparse accessors")
    n_joints = character.n_joints
    if rigid_under is not None and not 0 <= rigid_under < n_joints:
        raise SettingsError(f"rigid_under must index a joint (0..{n_joints - 1}), got {rigid_under}")

    rng = np.random.default_rng(seed)
    vertices = np.asarray(character.vertices, dtype=np.float64)
    faces = np.asarray(character.faces, dtype=np.int64)
    w_all = np.asarray(character.weights, dtype=np.float64)
    if seed is not None:  # storage order must not matter to a reader
        perm = rng.permutation(len(vertices))
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(len(perm))
        vertices, w_all = vertices[perm], w_all[perm]
        faces = inverse[faces][rng.permutation(len(faces))]
        faces = np.roll(faces, int(rng.integers(3)), axis=1)  # same orientation, other first corner

    # Joint frames: rest transform G_j = T(origin) R_j, random R_j unless seed is None.
    world = []
    for j in range(n_joints):
        g = np.eye(4)
        if seed is not None:
            g[:3, :3] = _rotation(rng.normal(size=3), float(rng.uniform(-np.pi, np.pi)))
        g[:3, 3] = character.joint_origins[j]
        world.append(g)
    armature = np.eye(4)
    armature[:3, :3] = armature_scale * _rotation(np.array([0.0, 1.0, 0.0]), 0.5 if seed is not None else 0.0)
    armature[:3, 3] = [0.0, 0.25 * float(np.ptp(vertices[:, 1])), 0.0]

    nodes: list[dict] = [{"name": "Armature", "children": []}]
    nodes[0].update(_trs(armature))
    joint_node = []
    for j in range(n_joints):
        p = int(character.joint_parent[j])
        local = np.linalg.inv(armature if p < 0 else world[p]) @ world[j]
        node: dict[str, Any] = {"name": character.joint_names[j]}
        if j == 0:
            node["matrix"] = [float(v) for v in local.T.reshape(-1)]  # column-major
        else:
            node.update(_trs(local))
        joint_node.append(len(nodes))
        nodes.append(node)
    for j in range(n_joints):
        p = int(character.joint_parent[j])
        parent = nodes[0] if p < 0 else nodes[joint_node[p]]
        parent.setdefault("children", []).append(joint_node[j])

    blob = _Blob()
    meshes: list[dict] = []
    skin_list: list[dict] = []
    scene_roots = [0]
    slots = 4 * weight_sets
    chunks = np.array_split(np.arange(len(faces)), skins)
    for s, chunk in enumerate(chunks):
        # The skin lists the same joints in its own order (rotated by s).
        order = np.roll(np.arange(n_joints), -s)
        slot_of_joint = np.empty(n_joints, dtype=np.int64)
        slot_of_joint[order] = np.arange(n_joints)
        ibm = np.stack([np.linalg.inv(world[j]).T for j in order]).reshape(n_joints, 16)
        skin_list.append({
            "joints": [joint_node[j] for j in order],
            "inverseBindMatrices": blob.accessor(ibm, _FLOAT, "MAT4"),
            "skeleton": joint_node[0],
        })
        used = np.unique(faces[chunk])
        remap = np.full(len(vertices), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        pos, tri, w = vertices[used], remap[faces[chunk]], w_all[used]
        joints, infl = _influences(w, slots)
        joints = slot_of_joint[joints]
        if weight_sets == 2:  # interleave so that the second set holds real influences
            joints = np.concatenate([joints[:, 0::2], joints[:, 1::2]], axis=1)
            infl = np.concatenate([infl[:, 0::2], infl[:, 1::2]], axis=1)
        primitive = _primitive(blob, pos, tri, joints, infl, weights=weights, sparse=sparse, draco=draco)
        meshes.append({"name": f"body{s}" if skins > 1 else "body", "primitives": [primitive]})
        nodes.append({"name": f"Body{s}" if skins > 1 else "Body", "mesh": len(meshes) - 1, "skin": s})
        scene_roots.append(len(nodes) - 1)

    size = float(np.ptp(vertices, axis=0).max())
    if rigid_under is not None:
        # A box beside joint `rigid_under`, hung under a plain mount node below the joint.
        # Locally (h, h, 2h); the mount turns it 90 degrees about Y, so in the rest
        # pose its half-extents are (2h, h, h) along glTF x, y, z.
        half = 0.08 * size
        centre = np.asarray(character.joint_origins[rigid_under], dtype=np.float64) + [
            float(vertices[:, 0].max()) + 3 * half, half, 0.0]
        mount_world = np.eye(4)
        mount_world[:3, :3] = _rotation(np.array([0.0, 1.0, 0.0]), np.pi / 2)
        mount_world[:3, 3] = centre
        box_v, box_f = _box(np.zeros(3), np.array([half, half, 2 * half]))
        meshes.append({"name": "rigid_box", "primitives": [_plain_primitive(blob, box_v, box_f)]})
        nodes.append({"name": "RigidBox", "mesh": len(meshes) - 1})
        mount: dict[str, Any] = {"name": "RigidMount", "children": [len(nodes) - 1]}
        mount.update(_trs(np.linalg.inv(world[rigid_under]) @ mount_world))
        nodes.append(mount)
        nodes[joint_node[rigid_under]].setdefault("children", []).append(len(nodes) - 1)
    if outside_mesh:
        half = 0.4 * size
        box_v, box_f = _box(np.array([0.0, -1.5 * half, 0.0]), half)
        meshes.append({"name": "pedestal", "primitives": [_plain_primitive(blob, box_v, box_f)]})
        nodes.append({"name": "Pedestal", "mesh": len(meshes) - 1})
        scene_roots.append(len(nodes) - 1)

    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "sdfjoint.synthetic"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": scene_roots}],
        "nodes": nodes,
        "meshes": meshes,
        "skins": skin_list,
    }
    if draco:
        doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
        doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    return doc, blob


def _primitive(blob: _Blob, pos: np.ndarray, tri: np.ndarray, joints: np.ndarray, infl: np.ndarray, *,
               weights: str, sparse: bool, draco: bool) -> dict:
    """A skinned triangle primitive; JOINTS_n/WEIGHTS_n from the (V, 4 n) influence arrays."""
    if draco:
        return _draco_primitive(blob, pos, tri, joints, infl)
    attributes: dict[str, int] = {}
    if sparse:
        # The buffer view holds wrong positions for every 5th vertex; the sparse part corrects them.
        rows = np.arange(0, len(pos), 5)
        stored = pos.copy()
        stored[rows] = 0.0
        a = blob.accessor(stored, _FLOAT, "VEC3", target=_ARRAY_BUFFER)
        blob.sparse(a, rows, pos[rows], _FLOAT)
        blob.accessors[a]["min"] = [float(v) for v in pos.min(axis=0)]
        blob.accessors[a]["max"] = [float(v) for v in pos.max(axis=0)]
        attributes["POSITION"] = a
    else:
        attributes["POSITION"] = blob.accessor(pos, _FLOAT, "VEC3", target=_ARRAY_BUFFER, minmax=True)
    if weights == "uint8":
        all_data, w_type = _quantise_rows(infl, 255), _UBYTE
    elif weights == "uint16":
        all_data, w_type = _quantise_rows(infl, 65535), _USHORT
    else:
        all_data, w_type = infl, _FLOAT
    j_type = _UBYTE if joints.max() < 256 else _USHORT
    for s in range(joints.shape[1] // 4):
        j, w, w_data = joints[:, 4 * s: 4 * s + 4], infl[:, 4 * s: 4 * s + 4], all_data[:, 4 * s: 4 * s + 4]
        if sparse and s > 0:
            # Mostly zero: no buffer view, only sparse rows.
            rows = np.flatnonzero(w.sum(axis=1) > 0)
            if len(rows) == 0:
                rows = np.array([0])
            ja = blob.accessor(j, j_type, "VEC4", data=False)
            blob.sparse(ja, rows, j[rows], j_type)
            wa = blob.accessor(w_data, w_type, "VEC4", normalized=w_type != _FLOAT, data=False)
            blob.sparse(wa, rows, w_data[rows], w_type)
        else:
            ja = blob.accessor(j, j_type, "VEC4", target=_ARRAY_BUFFER)
            wa = blob.accessor(w_data, w_type, "VEC4", target=_ARRAY_BUFFER, normalized=w_type != _FLOAT)
        attributes[f"JOINTS_{s}"], attributes[f"WEIGHTS_{s}"] = ja, wa
    index_type = _USHORT if len(pos) < 65536 else _UINT
    indices = blob.accessor(tri.reshape(-1), index_type, "SCALAR", target=_ELEMENT_ARRAY_BUFFER)
    return {"attributes": attributes, "indices": indices, "mode": 4}


def _draco_primitive(blob: _Blob, pos: np.ndarray, tri: np.ndarray, joints: np.ndarray, infl: np.ndarray) -> dict:
    import DracoPy  # optional dependency, only for this variant

    encoded = DracoPy.encode(
        pos.astype(np.float32), tri.astype(np.uint32), quantization_bits=20, preserve_order=True,
        generic_attributes={0: joints.astype(np.uint16), 1: infl.astype(np.float32)},
    )
    decoded = DracoPy.decode(encoded)
    position_id = next(a["unique_id"] for a in decoded.attributes if a["attribute_type"] == 0)
    attributes = {
        "POSITION": blob.accessor(pos, _FLOAT, "VEC3", minmax=True, data=False),
        "JOINTS_0": blob.accessor(joints, _USHORT, "VEC4", data=False),
        "WEIGHTS_0": blob.accessor(infl, _FLOAT, "VEC4", data=False),
    }
    indices = blob.accessor(tri.reshape(-1), _UINT, "SCALAR", data=False)
    ext = {"bufferView": blob.view(encoded),
           "attributes": {"POSITION": position_id, "JOINTS_0": 0, "WEIGHTS_0": 1}}
    return {"attributes": attributes, "indices": indices, "mode": 4,
            "extensions": {"KHR_draco_mesh_compression": ext}}


def _plain_primitive(blob: _Blob, pos: np.ndarray, tri: np.ndarray) -> dict:
    return {
        "attributes": {"POSITION": blob.accessor(pos, _FLOAT, "VEC3", target=_ARRAY_BUFFER, minmax=True)},
        "indices": blob.accessor(tri.reshape(-1), _USHORT, "SCALAR", target=_ELEMENT_ARRAY_BUFFER),
        "mode": 4,
    }


def _save(
    path: Path, doc: dict, data: bytes, *, buffer: str = "embedded", byte_length: int | None = None,
    through_pygltflib: bool = True,
) -> Path:
    """Write `doc` with binary `data` as .glb (by suffix) or .gltf.

    With `through_pygltflib` the document is parsed and serialised by pygltflib
    (so the file is one pygltflib accepts); broken documents skip that.
    """
    import pygltflib

    if buffer not in ("embedded", "external"):
        raise SettingsError(f"buffer must be 'embedded' or 'external', got {buffer!r}")
    path = Path(path)
    doc = dict(doc)
    glb = path.suffix.lower() == ".glb"
    if data:
        entry: dict[str, Any] = {"byteLength": len(data) if byte_length is None else byte_length}
        if buffer == "external":
            bin_path = path.with_suffix(".bin")
            bin_path.write_bytes(data)
            entry["uri"] = bin_path.name
        elif not glb:
            entry["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
        doc["buffers"] = [entry]
        doc["bufferViews"] = doc.get("bufferViews", [])
    # Round-trip through pygltflib: the file is what pygltflib writes for this document.
    if through_pygltflib:
        text = pygltflib.GLTF2.from_dict(doc).to_json(separators=(",", ":"))
        text = json.dumps(_strip(json.loads(text), doc), separators=(",", ":"))
    else:
        text = json.dumps(doc, separators=(",", ":"))
    if glb:
        _write_glb(path, text.encode("utf-8"), data if (data and buffer == "embedded") else None)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _strip(written: Any, original: Any) -> Any:
    """Keep only keys of `written` that the original document had (pygltflib adds defaults)."""
    if isinstance(written, dict) and isinstance(original, dict):
        return {k: _strip(v, original[k]) for k, v in written.items() if k in original}
    if isinstance(written, list) and isinstance(original, list) and len(written) == len(original):
        return [_strip(w, o) for w, o in zip(written, original)]
    return written


def _write_glb(path: Path, json_bytes: bytes, bin_bytes: bytes | None) -> None:
    json_bytes += b" " * (-len(json_bytes) % 4)
    chunks = struct.pack("<II", len(json_bytes), 0x4E4F534A) + json_bytes
    if bin_bytes is not None:
        bin_bytes = bytes(bin_bytes) + b"\0" * (-len(bin_bytes) % 4)
        chunks += struct.pack("<II", len(bin_bytes), 0x004E4942) + bin_bytes
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks)


def write_character(
    path: str | os.PathLike,
    character: Character,
    *,
    seed: int | None = 0,
    weights: str = "float",
    buffer: str = "embedded",
    sparse: bool = False,
    skins: int = 1,
    weight_sets: int = 1,
    armature_scale: float = 1.0,
    rigid_under: int | None = None,
    outside_mesh: bool = False,
    draco: bool = False,
) -> Path:
    """Write `character` as glTF 2.0: ``.glb`` if the suffix is ``.glb``, else ``.gltf``.

    Parameters
    ----------
    path : str or path-like
        Output file.
    character : Character
        What to write.
    seed : int or None
        Seeds random joint frames, an Armature rotation and a shuffle of the
        vertex and triangle order; ``None`` writes identity frames in the
        natural order.
    weights : {'float', 'uint8', 'uint16'}
        Component type of WEIGHTS_n (integers are normalised).
    buffer : {'embedded', 'external'}
        Embedded (GLB chunk or base64 ``data:`` URI) or a side-by-side ``.bin``.
    sparse : bool
        Store POSITION with a sparse correction, and JOINTS_1/WEIGHTS_1 (if
        `weight_sets` is 2) as sparse accessors without a buffer view.
    skins : int
        Split the surface into this many meshes, each with its own skin over
        the same joints (listed in a different order).
    weight_sets : {1, 2}
        Write influences in JOINTS_0/WEIGHTS_0 only, or interleaved over
        JOINTS_0/WEIGHTS_0 and JOINTS_1/WEIGHTS_1.
    armature_scale : float
        Uniform scale of the Armature node above the skeleton.
    rigid_under : int or None
        Add a rigid box (no skin) hung under joint `rigid_under` through a plain
        mount node; the box is axis aligned in the rest pose.
    outside_mesh : bool
        Add a "Pedestal" box at the scene root, outside the skeleton.
    draco : bool
        Compress the skinned primitives with KHR_draco_mesh_compression (needs DracoPy).

    Returns
    -------
    Path
        `path`.
    """
    path = Path(path)
    doc, blob = _document(
        character, seed=seed, weights=weights, sparse=sparse, skins=skins, weight_sets=weight_sets,
        armature_scale=armature_scale, rigid_under=rigid_under, outside_mesh=outside_mesh, draco=draco,
    )
    doc["bufferViews"] = blob.views
    doc["accessors"] = blob.accessors
    return _save(path, doc, bytes(blob.data), buffer=buffer)


def skinned_cylinder(
    path: str | os.PathLike,
    *,
    n_links: int = 3,
    radius: float = 5.0,
    length: float = 30.0,
    segments: int = 48,
    rings_per_link: int = 8,
    blend: float = 0.15,
    seed: int | None = 0,
    **write_options: Any,
) -> Path:
    """Write :func:`cylinder_character` as a glTF file (see :func:`write_character`).

    The cylinder runs along glTF +Y from ``y = 0`` to ``y = length`` with
    `n_links` joints in a chain, the root at the bottom; `write_options` are
    passed to :func:`write_character`.
    """
    character = cylinder_character(
        n_links=n_links, radius=radius, length=length, segments=segments, rings_per_link=rings_per_link, blend=blend
    )
    return write_character(path, character, seed=seed, **write_options)


def skinned_star(
    path: str | os.PathLike,
    *,
    arms: int = 3,
    links_per_arm: int = 2,
    hub_radius: float = 6.0,
    arm_radius: float = 3.0,
    arm_length: float = 20.0,
    blend: float = 0.15,
    voxel: float | None = None,
    seed: int | None = 0,
    **write_options: Any,
) -> Path:
    """Write :func:`star_character` (a hub with `arms` limbs, branching links) as glTF."""
    character = star_character(
        arms=arms, links_per_arm=links_per_arm, hub_radius=hub_radius, arm_radius=arm_radius,
        arm_length=arm_length, blend=blend, voxel=voxel,
    )
    return write_character(path, character, seed=seed, **write_options)


def _icosphere(centre, radius: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented icosphere (trimesh's) at ``centre``."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=float(radius))
    return np.asarray(ico.vertices) + np.asarray(centre, dtype=np.float64), np.asarray(ico.faces, dtype=np.int64)


def speckled_character(
    *,
    n_links: int = 3,
    radius: float = 5.0,
    length: float = 45.0,
    specks: int = 200,
    speck_radius: float = 0.35,
    eye_gap: float = 0.25,
    void_radius: float = 2.0,
    loose_radius: float = 2.5,
    seed: int = 0,
) -> Character:
    """A capped cylinder chain (:func:`cylinder_character`) with the extra pieces real characters carry.

    * a sealed cavity: an inward-facing sphere of `void_radius` inside the root
      link, at ``y = h / 2``;
    * two "eyes", spheres of radius 1 that float `eye_gap` off the top link's
      side (a gap below the clearance d: they belong to the figure);
    * `specks` tiny spheres of `speck_radius` (hair tips, lashes) scattered
      1 to 3 units off the side, some beside the joints' planes;
    * one loose sphere of `loose_radius`, 3 units off the middle link (big
      enough to print as a part of its own).

    Every extra piece is bound rigidly (weight 1) to the link it sits beside.
    The units are the loader's: written as is and carved at ``--height`` equal
    to `length`, they are millimetres.
    """
    specks = _at_least(specks, 0, "specks")
    for name, v in (("speck_radius", speck_radius), ("eye_gap", eye_gap), ("void_radius", void_radius),
                    ("loose_radius", loose_radius)):
        _positive(v, name)
    base = cylinder_character(n_links=n_links, radius=radius, length=length)
    h = length / n_links
    if not void_radius < min(radius, h / 2) - 0.5:
        raise SettingsError(f"void_radius must be below {min(radius, h / 2) - 0.5:g}, got {void_radius!r}")
    rng = np.random.default_rng(seed)
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    v, f = _icosphere([0.0, h / 2, 0.0], void_radius, 3)
    pieces.append((v, f[:, ::-1].copy()))  # inward-facing: the wall of a cavity
    y_eye = length - h / 2
    for side in (-1.0, 1.0):
        ang = side * 0.35
        r = radius + eye_gap + 1.0
        pieces.append(_icosphere([r * math.sin(ang), y_eye, r * math.cos(ang)], 1.0, 2))
    for k in range(specks):
        if k % 4 == 0 and n_links > 1:  # beside a joint's plane
            y = h * rng.integers(1, n_links) + rng.uniform(-1.0, 1.0)
        else:
            y = rng.uniform(1.0, length - 1.0)
        ang = rng.uniform(0.0, 2 * math.pi)
        r = radius + speck_radius + rng.uniform(1.0, 3.0)
        pieces.append(_icosphere([r * math.cos(ang), y, r * math.sin(ang)], speck_radius, 0))
    mid = h * (n_links // 2) + h / 2
    pieces.append(_icosphere([-(radius + 3.0 + loose_radius), mid, 0.0], loose_radius, 2))

    verts, faces, weights = [base.vertices], [base.faces], [base.weights]
    n = len(base.vertices)
    for pv, pf in pieces:
        link = int(np.clip(np.floor(pv[:, 1].mean() / h), 0, n_links - 1))
        w = np.zeros((len(pv), n_links))
        w[:, link] = 1.0
        verts.append(pv)
        faces.append(pf + n)
        weights.append(w)
        n += len(pv)
    return Character(vertices=np.concatenate(verts), faces=np.concatenate(faces),
                     weights=np.concatenate(weights), joint_names=base.joint_names,
                     joint_parent=base.joint_parent, joint_origins=base.joint_origins)


def skinned_speckled(path: str | os.PathLike, *, seed: int | None = 0, character_seed: int = 0,
                     **options: Any) -> Path:
    """Write :func:`speckled_character` (`options` are its keywords) as glTF (:func:`write_character`)."""
    return write_character(path, speckled_character(seed=character_seed, **options), seed=seed)


# ----------------------------------------------------------------------------
# broken files
# ----------------------------------------------------------------------------

#: Kinds of :func:`write_bad_gltf`; each must make the loader raise InputError.
BAD_KINDS = (
    "not_gltf",
    "empty",
    "bad_json",
    "gltf_1",
    "glb_version",
    "no_skin",
    "nan_positions",
    "zero_weights",
    "negative_weights",
    "joint_out_of_range",
    "index_out_of_range",
    "truncated",
    "lying_size",
    "lying_buffer",
    "lying_view",
    "bad_accessor_index",
    "node_cycle",
    "two_parents",
    "missing_bin",
    "bad_base64",
    "wrong_types",
    "required_extension",
    "skins_no_mesh",
)


def write_bad_gltf(path: str | os.PathLike, kind: str) -> Path:
    """Write a deliberately broken glTF file of the given `kind` (see :data:`BAD_KINDS`).

    The base is a small skinned cylinder; each kind breaks one thing (a size
    that lies, a NaN, a cycle, ...).  ``.glb`` or ``.gltf`` follows the suffix
    where the kind allows either ("bad_base64" always writes ``.gltf``,
    "glb_version" ``.glb``); the path written is returned.
    """
    if kind not in BAD_KINDS:
        raise SettingsError(f"unknown bad-file kind {kind!r}; choose from {', '.join(BAD_KINDS)}")
    path = Path(path)
    if kind == "not_gltf":
        path.write_text("solid cube\n  facet normal 0 0 1\n  endfacet\nendsolid cube\n")
        return path
    if kind == "empty":
        path.write_bytes(b"")
        return path
    if kind == "bad_json":
        path.write_text('{"asset": {"version": "2.0"}, "nodes": [{"name": "a"')
        return path

    character = cylinder_character(n_links=2, segments=8, rings_per_link=2)
    doc, blob = _document(
        character, seed=1, weights="float", sparse=False, skins=1, weight_sets=1, armature_scale=1.0,
        rigid_under=None, outside_mesh=False, draco=False,
    )
    doc["bufferViews"], doc["accessors"] = blob.views, blob.accessors
    data = bytearray(blob.data)
    prim = doc["meshes"][0]["primitives"][0]
    attrs = prim["attributes"]

    def rows_of(accessor: int, dtype: str, ncomp: int) -> np.ndarray:
        acc = doc["accessors"][accessor]
        view = doc["bufferViews"][acc["bufferView"]]
        return np.ndarray((acc["count"], ncomp), dtype=dtype, buffer=data, offset=view["byteOffset"])

    buffer_mode = "embedded"
    if kind == "gltf_1":
        doc["asset"]["version"] = "1.0"
    elif kind == "no_skin":
        del doc["skins"]
        for node in doc["nodes"]:
            node.pop("skin", None)
        del attrs["JOINTS_0"], attrs["WEIGHTS_0"]
    elif kind == "nan_positions":
        rows_of(attrs["POSITION"], "<f4", 3)[3, 1] = np.nan
    elif kind == "zero_weights":
        rows_of(attrs["WEIGHTS_0"], "<f4", 4)[:5] = 0.0
    elif kind == "negative_weights":
        rows_of(attrs["WEIGHTS_0"], "<f4", 4)[2] = [1.5, -0.5, 0.0, 0.0]
    elif kind == "joint_out_of_range":
        joints = rows_of(attrs["JOINTS_0"], "u1", 4)
        weights = rows_of(attrs["WEIGHTS_0"], "<f4", 4)
        joints[4, 0] = character.n_joints + 3
        weights[4] = [1.0, 0.0, 0.0, 0.0]
    elif kind == "index_out_of_range":
        rows_of(prim["indices"], "<u2", 1)[7, 0] = 60000
    elif kind == "lying_size":
        doc["accessors"][attrs["POSITION"]]["count"] = 1_000_000_000
    elif kind == "lying_buffer":
        pass  # byteLength raised below
    elif kind == "lying_view":
        doc["bufferViews"][doc["accessors"][attrs["POSITION"]]["bufferView"]]["byteLength"] = len(data) * 4
    elif kind == "bad_accessor_index":
        attrs["POSITION"] = 999
    elif kind == "node_cycle":
        # Armature -> root joint becomes root joint -> ... -> leaf joint -> root joint.
        root = doc["skins"][0]["joints"][0]
        leaf = doc["skins"][0]["joints"][-1]
        doc["nodes"][0]["children"].remove(root)
        doc["nodes"][leaf].setdefault("children", []).append(root)
    elif kind == "two_parents":
        leaf = doc["skins"][0]["joints"][-1]
        doc["nodes"][0]["children"].append(leaf)
    elif kind == "missing_bin":
        buffer_mode = "external"
    elif kind == "wrong_types":
        doc["nodes"][1]["children"] = ["two"]
    elif kind == "required_extension":
        doc["extensionsUsed"] = doc["extensionsRequired"] = ["EXT_meshopt_compression"]
    elif kind == "skins_no_mesh":
        doc["meshes"] = []
        doc["nodes"] = [n for n in doc["nodes"] if "mesh" not in n]
        doc["scenes"][0]["nodes"] = [0]

    if kind == "bad_base64":
        path = path.with_suffix(".gltf")
        doc["buffers"] = [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,@@not base64@@"}]
        path.write_text(json.dumps(doc), encoding="utf-8")
        return path
    if kind == "glb_version":
        path = path.with_suffix(".glb")
    byte_length = len(data) * 10 if kind == "lying_buffer" else None
    out = _save(path, doc, bytes(data), buffer=buffer_mode, byte_length=byte_length, through_pygltflib=False)
    if kind == "missing_bin":
        out.with_suffix(".bin").unlink()
    elif kind == "truncated":
        whole = out.read_bytes()
        out.write_bytes(whole[: int(len(whole) * 0.6)])
    elif kind == "glb_version":
        whole = bytearray(out.read_bytes())
        whole[4:8] = struct.pack("<I", 1)
        out.write_bytes(bytes(whole))
    return out


# ----------------------------------------------------------------------------
# a robot of many overlapping rigid pieces
# ----------------------------------------------------------------------------

#: Bones of :func:`robot_character`: ``(name, parent, origin)`` in glTF units,
#: Y up, the figure in a T pose facing +Z, 162.5 units tall.
ROBOT_BONES: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("hips", None, (0.0, 74.0, 0.0)),
    ("torso", "hips", (0.0, 80.0, 0.0)),
    ("neck", "torso", (0.0, 120.0, 0.0)),
    ("head", "neck", (0.0, 126.0, 0.0)),
    ("antenna.L", "head", (8.0, 148.0, 0.0)),
    ("antenna.R", "head", (-8.0, 148.0, 0.0)),
    ("upper_arm.L", "torso", (23.0, 114.0, 0.0)),
    ("lower_arm.L", "upper_arm.L", (48.0, 114.0, 0.0)),
    ("hand.L", "lower_arm.L", (72.0, 114.0, 0.0)),
    ("upper_arm.R", "torso", (-23.0, 114.0, 0.0)),
    ("lower_arm.R", "upper_arm.R", (-48.0, 114.0, 0.0)),
    ("hand.R", "lower_arm.R", (-72.0, 114.0, 0.0)),
    ("upper_leg.L", "hips", (14.0, 72.0, 0.0)),
    ("lower_leg.L", "upper_leg.L", (14.0, 42.0, 0.0)),
    ("foot.L", "lower_leg.L", (14.0, 8.0, 0.0)),
    ("upper_leg.R", "hips", (-14.0, 72.0, 0.0)),
    ("lower_leg.R", "upper_leg.R", (-14.0, 42.0, 0.0)),
    ("foot.R", "lower_leg.R", (-14.0, 8.0, 0.0)),
)


def _weld(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than 1e-9 of the piece's size (a closed, welded piece)."""
    size = float(np.ptp(vertices, axis=0).max())
    key = np.round(vertices / (1e-9 * size)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    return vertices[first], faces[keep]


def _grid_box(centre: Any, half: Any, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box tessellated into squares of about `edge` per face."""
    centre = np.asarray(centre, dtype=np.float64)
    half = np.asarray(half, dtype=np.float64) * np.ones(3)
    verts, faces = [], []
    n_v = 0
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        nu = max(1, int(math.ceil(2 * half[u] / edge)))
        nw = max(1, int(math.ceil(2 * half[w] / edge)))
        gu, gw = np.meshgrid(np.linspace(-1, 1, nu + 1), np.linspace(-1, 1, nw + 1), indexing="ij")
        for side in (-1.0, 1.0):
            p = np.zeros(((nu + 1) * (nw + 1), 3))
            p[:, axis] = side
            p[:, u], p[:, w] = gu.reshape(-1), gw.reshape(-1)
            i, k = np.meshgrid(np.arange(nu), np.arange(nw), indexing="ij")
            a = (i * (nw + 1) + k).reshape(-1)
            b, c, d = a + (nw + 1), a + (nw + 2), a + 1
            quad = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
            if side < 0:
                quad = quad[:, ::-1]
            verts.append(centre + half * p)
            faces.append(quad + n_v)
            n_v += len(p)
    v, f = _weld(np.concatenate(verts), np.concatenate(faces))
    return v, _orient_outward(v - centre, f)


def _frame_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +Y to the unit vector `direction`."""
    y = np.array([0.0, 1.0, 0.0])
    d = direction / np.linalg.norm(direction)
    axis = np.cross(y, d)
    s, c = float(np.linalg.norm(axis)), float(y @ d)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return _rotation(axis, math.atan2(s, c))


def _capped_cylinder(p0: Any, p1: Any, radius: float, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder from `p0` to `p1`, flat caps, facets of about `edge`."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    segments = max(8, int(math.ceil(2 * math.pi * radius / edge)))
    rings = max(1, int(math.ceil(length / edge)))
    caps = max(1, int(math.ceil(radius / edge)))
    theta = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(theta), np.zeros(segments), -np.sin(theta)], axis=1)
    # profile (radius, height) from the bottom centre round to the top centre
    prof_r = np.concatenate([np.linspace(0, radius, caps + 1)[1:], np.full(rings - 1, radius),
                             np.linspace(radius, 0, caps + 1)[:-1]])
    prof_y = np.concatenate([np.zeros(caps), np.linspace(0, length, rings + 1)[1:-1], np.full(caps, length)])
    return _revolve(prof_r, prof_y, ring, p0, _frame_to(p1 - p0), length)


def _uv_sphere(centre: Any, radius: float, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere, facets of about `edge`."""
    centre = np.asarray(centre, dtype=np.float64)
    segments = max(8, int(math.ceil(2 * math.pi * radius / edge)))
    stacks = max(4, segments // 2)
    phi = np.pi * np.arange(1, stacks) / stacks
    theta = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(theta), np.zeros(segments), -np.sin(theta)], axis=1)
    return _revolve(radius * np.sin(phi), radius * (1 - np.cos(phi)), ring, centre - [0, radius, 0],
                    np.eye(3), 2 * radius)


def _revolve(prof_r: np.ndarray, prof_y: np.ndarray, ring: np.ndarray, base: np.ndarray, rot: np.ndarray,
             top: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution of a profile about local +Y, closed by the two poles (0, 0) and (0, top)."""
    segments = len(ring)
    rows = len(prof_r)
    side = prof_r[:, None, None] * ring[None]
    side[:, :, 1] = prof_y[:, None]
    local = np.concatenate([side.reshape(-1, 3), [[0.0, 0.0, 0.0], [0.0, top, 0.0]]])
    bottom, tip = rows * segments, rows * segments + 1
    r, s = np.meshgrid(np.arange(rows - 1), np.arange(segments), indexing="ij")
    a = r * segments + s
    b = r * segments + (s + 1) % segments
    c, d = b + segments, a + segments
    quads = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2).reshape(-1, 3)
    s1 = np.arange(segments)
    s2 = (s1 + 1) % segments
    last = (rows - 1) * segments
    faces = np.concatenate([quads, np.stack([np.full(segments, bottom), s2, s1], axis=1),
                            np.stack([np.full(segments, tip), last + s1, last + s2], axis=1)]).astype(np.int64)
    faces = _orient_outward(local - [0.0, top / 2, 0.0], faces)
    return base + local @ rot.T, faces


def robot_pieces(edge: float = 1.5) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """The closed pieces of :func:`robot_character`: ``(piece, bone, vertices, faces)``.

    33 boxes, cylinders and spheres over the 18 bones of :data:`ROBOT_BONES`.
    Pieces of neighbouring bones interpenetrate (a shoulder ball sunk into the
    torso, a thigh into the pelvis, a neck into torso and head, ...); some are
    wholly inside another (a core ball in the torso, a battery in the pelvis);
    a chest plate sits flush on the torso's front face, and the eyes are half
    sunk into the head. `edge` is the target facet size (glTF units).
    """
    e = _positive(edge, "edge")
    box = lambda c, h: _grid_box(c, h, e)  # noqa: E731
    cyl = lambda a, b, r: _capped_cylinder(a, b, r, e)  # noqa: E731
    ball = lambda c, r: _uv_sphere(c, r, e)  # noqa: E731
    out = [
        ("pelvis", "hips", *box((0, 74, 0), (22, 8, 12))),
        ("battery", "hips", *box((0, 74, 0), (10, 4, 6))),
        ("torso", "torso", *box((0, 100, 0), (20, 20, 11))),
        ("chest_plate", "torso", *box((0, 104, 13), (12, 10, 2))),
        ("core", "torso", *ball((0, 100, 0), 8)),
        ("neck", "neck", *cyl((0, 116, 0), (0, 128, 0), 5)),
        ("head", "head", *box((0, 137, 0), (13, 11, 11))),
    ]
    for sx, side in ((1.0, "L"), (-1.0, "R")):
        out += [
            (f"eye.{side}", "head", *ball((5 * sx, 139, 11), 3.5)),
            (f"antenna_rod.{side}", f"antenna.{side}", *cyl((8 * sx, 144, 0), (10 * sx, 160, 0), 1.2)),
            (f"antenna_tip.{side}", f"antenna.{side}", *ball((10 * sx, 160, 0), 2.5)),
            (f"shoulder.{side}", f"upper_arm.{side}", *ball((23 * sx, 114, 0), 7)),
            (f"upper_arm.{side}", f"upper_arm.{side}", *cyl((23 * sx, 114, 0), (48 * sx, 114, 0), 5)),
            (f"elbow.{side}", f"lower_arm.{side}", *ball((48 * sx, 114, 0), 6)),
            (f"forearm.{side}", f"lower_arm.{side}", *cyl((49 * sx, 114, 0), (75 * sx, 114, 0), 4.5)),
            (f"hand.{side}", f"hand.{side}", *box((78 * sx, 114, 0), (6, 5, 3))),
            (f"thumb.{side}", f"hand.{side}", *box((76 * sx, 114, 4.5), (2, 2, 2.5))),
            (f"thigh.{side}", f"upper_leg.{side}", *cyl((14 * sx, 40, 0), (14 * sx, 76, 0), 7)),
            (f"knee.{side}", f"lower_leg.{side}", *ball((14 * sx, 42, 0), 7)),
            (f"shin.{side}", f"lower_leg.{side}", *cyl((14 * sx, 6, 0), (14 * sx, 39, 0), 5.5)),
            (f"foot.{side}", f"foot.{side}", *box((14 * sx, 4, 4), (7, 4, 12))),
        ]
    return out


def robot_character(*, edge: float = 1.5) -> Character:
    """A robot of 33 overlapping closed rigid pieces over 18 bones (:func:`robot_pieces`).

    Every vertex has weight 1 on its piece's bone (a rigid binding), as in
    robot models made of separate parts; the pieces are separate connected
    components of one mesh and overlap instead of sharing edges, so the
    fabrication mesh is their union (§3.1) and the links meet where pieces of
    different bones interpenetrate.
    """
    names = [b[0] for b in ROBOT_BONES]
    index = {n: i for i, n in enumerate(names)}
    verts, faces, bone = [], [], []
    n_v = 0
    for _, b, v, f in robot_pieces(edge):
        verts.append(v)
        faces.append(f + n_v)
        bone.append(np.full(len(v), index[b], dtype=np.int64))
        n_v += len(v)
    vertices = np.concatenate(verts)
    bone_of = np.concatenate(bone)
    weights = np.zeros((len(vertices), len(names)))
    weights[np.arange(len(vertices)), bone_of] = 1.0
    return Character(
        vertices=vertices,
        faces=np.concatenate(faces).astype(np.int64),
        weights=weights,
        joint_names=names,
        joint_parent=np.array([-1 if p is None else index[p] for _, p, _ in ROBOT_BONES], dtype=np.int64),
        joint_origins=np.array([o for _, _, o in ROBOT_BONES], dtype=np.float64),
    )


def outer_area(vertices: np.ndarray, faces: np.ndarray, pieces: np.ndarray | None = None, *,
               samples: int = 4) -> float:
    """Area of the surface of a union of closed pieces (its outer boundary).

    Each triangle's area counts in the fraction of its `samples` x `samples`
    sub-triangle centres that lie outside every other piece (winding number
    of the other pieces <= 1/2). `pieces` gives the piece of each triangle;
    by default the connected components of the mesh.
    """
    from .solid.fabrication import winding_numbers
    from .rig.segment import mesh_pieces

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if pieces is None:
        pieces = mesh_pieces(f, len(v))[f[:, 0]]
    n = samples
    bary = np.array([((i + 1 / 3) / n, (j + 1 / 3) / n) for i in range(n) for j in range(n - i)]
                    + [((i + 2 / 3) / n, (j + 2 / 3) / n) for i in range(n) for j in range(n - i - 1)])
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = 0.0
    for p in np.unique(pieces):
        mine = pieces == p
        t = tri[mine]
        pts = (t[:, None, 0] + bary[None, :, 0, None] * (t[:, None, 1] - t[:, None, 0])
               + bary[None, :, 1, None] * (t[:, None, 2] - t[:, None, 0])).reshape(-1, 3)
        others = f[~mine]
        if len(others) == 0:
            total += float(area[mine].sum())
            continue
        free = (winding_numbers(v, others, pts) <= 0.5).reshape(len(t), -1).mean(axis=1)
        total += float((area[mine] * free).sum())
    return total


def skinned_robot(
    path: str | os.PathLike,
    *,
    edge: float = 1.5,
    seed: int | None = 0,
    draco: bool = False,
    **write_options: Any,
) -> Path:
    """Write :func:`robot_character` (33 rigid overlapping pieces, 18 bones) as glTF.

    `draco` compresses the mesh with KHR_draco_mesh_compression (needs
    DracoPy); `write_options` are passed to :func:`write_character` (e.g.
    ``rigid_under=`` adds an unskinned box parented to a bone).
    """
    return write_character(path, robot_character(edge=edge), seed=seed, draco=draco, **write_options)
