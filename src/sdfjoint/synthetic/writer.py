"""Write a :class:`~sdfjoint.synthetic.Character` as a real glTF 2.0 file, in many encodings.

The rest pose equals the mesh as stored: inverse bind matrices are the
inverses of the joint nodes' global transforms, which are deliberately not the
identity (random joint frames, an ``Armature`` node above the skeleton) so
that a loader has to compose them.  :func:`write_character` varies the
encoding (normalised integer weights, sparse accessors, several skins,
side-by-side buffers, Draco, a rigid piece under a joint, a mesh outside the
skeleton) and can add keyframed joint rotations (:mod:`.animation`);
:func:`gltf_document` and :func:`save_gltf` are its two halves, for
writers that edit the document in between (the bad-file fixtures of the tests).
"""

from __future__ import annotations

import base64
import inspect
import json
import math
import os
import struct
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..errors import SettingsError
from ._base import Character, at_least, positive
from ._geometry import box, rotation

if TYPE_CHECKING:
    from .animation import Animation

__all__ = ["gltf_document", "quaternion", "save_gltf", "write_character", "write_generated"]

# glTF component types and their dtypes; buffer view targets.
_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_DTYPE = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


def quaternion(r: np.ndarray) -> list[float]:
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
        "rotation": quaternion(lin / scale),
        "scale": [scale] * 3,
    }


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
        dtype = _DTYPE[component]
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
        dtype = _DTYPE[component]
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


def gltf_document(character: Character, *, seed: int | None, weights: str, sparse: bool, skins: int,
                  weight_sets: int, armature_scale: float, rigid_under: int | None, outside_mesh: bool,
                  draco: bool, animations: "list[Animation] | None" = None) -> tuple[dict, _Blob]:
    """The glTF JSON (as a dict) and binary buffer for `character`."""
    if weights not in ("float", "uint8", "uint16"):
        raise SettingsError(f"weights must be 'float', 'uint8' or 'uint16', got {weights!r}")
    skins = at_least(skins, 1, "skins")
    weight_sets = at_least(weight_sets, 1, "weight_sets")
    if weight_sets > 2:
        raise SettingsError(f"weight_sets must be 1 or 2, got {weight_sets}")
    armature_scale = positive(armature_scale, "armature_scale")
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
            g[:3, :3] = rotation(rng.normal(size=3), float(rng.uniform(-np.pi, np.pi)))
        g[:3, 3] = character.joint_origins[j]
        world.append(g)
    armature = np.eye(4)
    armature[:3, :3] = armature_scale * rotation(np.array([0.0, 1.0, 0.0]), 0.5 if seed is not None else 0.0)
    armature[:3, 3] = [0.0, 0.25 * float(np.ptp(vertices[:, 1])), 0.0]

    nodes: list[dict] = [{"name": "Armature", "children": []}]
    nodes[0].update(_trs(armature))
    joint_node = []
    for j in range(n_joints):
        p = int(character.joint_parent[j])
        local = np.linalg.inv(armature if p < 0 else world[p]) @ world[j]
        node: dict[str, Any] = {"name": character.joint_names[j]}
        if j == 0 and not animations:  # an animated node must be TRS (glTF)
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
        mount_world[:3, :3] = rotation(np.array([0.0, 1.0, 0.0]), np.pi / 2)
        mount_world[:3, 3] = centre
        box_v, box_f = box(np.zeros(3), np.array([half, half, 2 * half]))
        meshes.append({"name": "rigid_box", "primitives": [_plain_primitive(blob, box_v, box_f)]})
        nodes.append({"name": "RigidBox", "mesh": len(meshes) - 1})
        mount: dict[str, Any] = {"name": "RigidMount", "children": [len(nodes) - 1]}
        mount.update(_trs(np.linalg.inv(world[rigid_under]) @ mount_world))
        nodes.append(mount)
        nodes[joint_node[rigid_under]].setdefault("children", []).append(len(nodes) - 1)
    if outside_mesh:
        half = 0.4 * size
        box_v, box_f = box(np.array([0.0, -1.5 * half, 0.0]), half)
        meshes.append({"name": "pedestal", "primitives": [_plain_primitive(blob, box_v, box_f)]})
        nodes.append({"name": "Pedestal", "mesh": len(meshes) - 1})
        scene_roots.append(len(nodes) - 1)

    rest = [armature[:3, :3] / armature_scale] + [w[:3, :3] for w in world]  # rest rotations; 0: the Armature
    written = [_animation(blob, a, [rest[int(p) + 1] for p in character.joint_parent], rest[1:], joint_node)
               for a in animations or []]
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "sdfjoint.synthetic"},
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": scene_roots}],
        "nodes": nodes,
        "meshes": meshes,
        "skins": skin_list,
    }
    if written:
        doc["animations"] = written
    if draco:
        doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
        doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    return doc, blob


def _animation(blob: _Blob, animation: "Animation", parent_rest: list[np.ndarray], joint_rest: list[np.ndarray],
               joint_node: list[int]) -> dict:
    """One glTF animation: a rotation channel per :class:`RotationKeys`, local ``R_p0ᵀ D R_j0``."""
    samplers, channels = [], []
    for keys in animation.channels:
        if not 0 <= keys.joint < len(joint_node):
            raise SettingsError(f"animation {animation.name!r} animates joint {keys.joint}, but the character has "
                                f"{len(joint_node)}")
        quats = np.array([quaternion(parent_rest[keys.joint].T @ d @ joint_rest[keys.joint]) for d in keys.rotations])
        for k in range(1, len(quats)):  # one hemisphere along the keys, for LINEAR and CUBICSPLINE alike
            if quats[k] @ quats[k - 1] < 0:
                quats[k] = -quats[k]
        if keys.interpolation == "CUBICSPLINE":
            tangents = keys.tangents if keys.tangents is not None else np.zeros((len(quats), 2, 4))
            quats = np.stack([tangents[:, 0], quats, tangents[:, 1]], axis=1).reshape(-1, 4)
        times = blob.accessor(keys.times, _FLOAT, "SCALAR", minmax=True)
        samplers.append({"input": times, "output": blob.accessor(quats, _FLOAT, "VEC4"),
                         "interpolation": keys.interpolation})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": joint_node[keys.joint], "path": "rotation"}})
    return {"name": animation.name, "samplers": samplers, "channels": channels}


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


def save_gltf(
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
    animations: "list[Animation] | None" = None,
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
    animations : list of Animation, optional
        Keyframed rotations of the joints (:mod:`.animation`), written as glTF
        animations; the root joint is then written as TRS, not a matrix.

    Returns
    -------
    Path
        `path`.
    """
    path = Path(path)
    doc, blob = gltf_document(
        character, seed=seed, weights=weights, sparse=sparse, skins=skins, weight_sets=weight_sets,
        armature_scale=armature_scale, rigid_under=rigid_under, outside_mesh=outside_mesh, draco=draco,
        animations=animations,
    )
    doc["bufferViews"] = blob.views
    doc["accessors"] = blob.accessors
    return save_gltf(path, doc, bytes(blob.data), buffer=buffer)


def write_generated(path: str | os.PathLike, generator: Callable[..., Character], *, seed: int | None,
                    options: dict[str, Any]) -> Path:
    """Make a character with `generator` and write it with :func:`write_character`.

    `generator` gets the `options` named in its signature; :func:`write_character`
    gets the others and `seed`.  The ``skinned_*`` writers are this for their
    character's generator.
    """
    own = inspect.signature(generator).parameters
    character = generator(**{k: v for k, v in options.items() if k in own})
    return write_character(path, character, seed=seed, **{k: v for k, v in options.items() if k not in own})
