"""Load a skinned character from glTF 2.0 into the print frame (§3.1).

The paper's input (§3.1) is a mesh ``(V, F)`` with linear-blend-skinning weights
``w_il`` over a tree of links ``L`` with parent function ``P``.  In glTF that is

* every primitive with ``JOINTS_n``/``WEIGHTS_n`` on a node with a ``skin``
  (all meshes, all skins), and
* every mesh whose node hangs (at any depth) under a joint node: such a rigid
  piece belongs wholly (weight 1) to its nearest joint ancestor.

Links are the joint nodes of all skins, identified by node index, so several
skins over one skeleton share their links.  Meshes outside the skeleton (a
pedestal, a ground plane) are left out and reported.

The mesh is posed as a viewer shows it in the rest pose, rotated from glTF's
Y-up to the print frame's Z-up, scaled to the requested height in millimetres,
stood on z = 0 and welded (the "repair" step of §3.1: duplicate vertices are
removed, degenerate faces dropped).

Everything the file says is checked before it is used: an accessor's declared
size against the bytes present, every index against what it indexes, values for
NaN.  Problems raise :class:`~sdfjoint.errors.InputError` with one line.
"""

from __future__ import annotations

import base64
import binascii
import json
import logging
import math
import os
import struct
import urllib.parse
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, MissingDependencyError, SettingsError
from .skinned import LeftOut, SkinnedMesh

__all__ = ["load_skinned"]

log = logging.getLogger(__name__)

#: glTF component types: dtype (little endian) and whether it is an integer type.
_COMPONENTS: dict[int, np.dtype] = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
_N_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

_TRIANGLES, _STRIP, _FAN = 4, 5, 6
_MODE_NAMES = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}

#: Extensions that may be required without changing how geometry is read.
_HARMLESS_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_")
_READABLE_EXTENSIONS = {"KHR_draco_mesh_compression", "KHR_mesh_quantization"}

#: Weld tolerance, relative to the bounding-box diagonal.
WELD_RELATIVE = 1e-6
#: Weights this far below zero are float noise and are clipped; lower is an error.
_NEGATIVE_WEIGHT_TOL = 1e-6
#: Largest dense per-primitive weight table (vertices x links, float64) sdfjoint builds.
MAX_WEIGHT_BYTES = 4 << 30
#: Largest accessor sdfjoint will allocate without a buffer view behind it (bytes).
_MAX_VIRTUAL_BYTES = 1 << 31


#: Suffixes read as glTF; :data:`ASSIMP_SUFFIXES` go to :func:`sdfjoint.io.assimp.load_assimp`.
GLTF_SUFFIXES = (".glb", ".gltf")
#: Suffixes read through assimp (pyassimp); any other suffix is read as glTF.
ASSIMP_SUFFIXES = (
    ".fbx", ".dae", ".obj", ".x", ".3ds", ".blend", ".ply", ".ms3d", ".b3d", ".smd", ".md5mesh", ".ase", ".lwo",
    ".lws", ".irr", ".ogex", ".iqm", ".3mf", ".ac", ".assbin",
)


def load_skinned(path: str | os.PathLike, *, height: float = 150.0) -> SkinnedMesh:
    """Read a skinned character from glTF 2.0, or FBX/COLLADA/... through assimp (§3.1).

    Parameters
    ----------
    path : str or path-like
        A ``.glb`` file, or a ``.gltf`` file whose buffers are embedded
        (``data:`` URIs) or lie in its folder (relative URIs only).  Files with
        a suffix in :data:`ASSIMP_SUFFIXES` (``.fbx``, ``.dae``, ``.obj``, ...)
        are read by :func:`sdfjoint.io.assimp.load_assimp`; a file with any
        other suffix is read as glTF.
    height : float, optional
        Height in mm of the character along Z after loading (default 150).

    Returns
    -------
    SkinnedMesh
        Rest-pose mesh in the print frame (mm, Z up, standing on z = 0, centred
        on x = y = 0), welded, with per-vertex weights over the links.

    Raises
    ------
    SettingsError
        If `height` is not a finite positive number.
    InputError
        If the file is not glTF 2.0, has no skin, or is malformed (sizes that
        do not match the bytes present, indices out of range, NaN positions,
        all-zero weights, node cycles, ...).
    MissingDependencyError
        If the file is Draco-compressed and DracoPy is not installed, or an
        assimp format is read and pyassimp/libassimp are not installed.

    Notes
    -----
    The rest pose is the one a viewer shows: a skinned vertex is placed at
    ``sum_j w_j G_j B_j v`` where ``G_j`` is the global transform of joint node
    ``j`` and ``B_j`` its inverse bind matrix (eq. 1 of the paper with
    ``T_l = G_l B_l``); a rigid piece at ``G_node v``.  glTF's ``(x, y, z)``
    (Y up) becomes ``(x, -z, y)`` (Z up), then the mesh is scaled uniformly.
    Vertices closer than ``1e-6`` of the bounding-box diagonal are welded.
    """
    height = _check_height(height)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in ASSIMP_SUFFIXES:
        from .assimp import load_assimp

        return load_assimp(path, height=height)
    # Any other suffix is read as glTF (a glTF file may be named anything); a file
    # that is not glTF then fails with "NAME is not a glTF 2.0 file", the
    # message tests/test_load.py::test_not_gltf_by_suffix pins.
    doc = _read_document(path)
    return _Loader(doc).load(height)


# ----------------------------------------------------------------------------
# settings and file container
# ----------------------------------------------------------------------------


def _check_height(height: Any) -> float:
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
class _Document:
    """A parsed glTF file: the pygltflib model plus where its bytes come from."""

    path: Path
    name: str
    gltf: Any  # pygltflib.GLTF2
    raw: dict
    glb_bin: bytes | None


def _read_document(path: Path) -> _Document:
    name = path.name or str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path} is a directory, not a glTF 2.0 file") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None

    glb_bin: bytes | None = None
    if data[:4] == _GLB_MAGIC:
        text, glb_bin = _split_glb(data, name)
    else:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InputError(f"{name} is not a glTF 2.0 file") from None
    try:
        raw = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise InputError(f"{name} is not a glTF 2.0 file") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("asset"), dict):
        raise InputError(f"{name} is not a glTF 2.0 file")
    version = str(raw["asset"].get("version", ""))
    if not version.startswith("2."):
        raise InputError(f"{name} is glTF version {version or '?'}; sdfjoint reads glTF 2.0")
    problem = _structure_problem(raw)
    if problem:
        raise InputError(f"{name} is not a valid glTF 2.0 file: {problem}")

    try:
        gltf = _model(raw)
    except Exception as exc:  # a pygltflib constructor refusing what it is given
        raise InputError(f"{name} is not a valid glTF 2.0 file ({type(exc).__name__}: {exc})") from None
    return _Document(path=path, name=name, gltf=gltf, raw=raw, glb_bin=glb_bin)


def _model(raw: dict) -> Any:
    """The pygltflib model (``GLTF2``) of the parts of `raw` the loader reads.

    That is the scenes, nodes, meshes, skins, accessors, buffer views and
    buffers: the rest pose of §3.1.  Materials, textures, images, cameras and
    animations are never read and stay out of the model (their JSON is still in
    ``_Document.raw``).  The objects are built with the pygltflib dataclasses'
    own constructors from the parsed JSON, the way ``GLTF2.from_json`` builds
    them (a property absent from the JSON takes the class's default, unknown
    properties are dropped, primitive attributes become
    ``pygltflib.Attributes``) but without dataclasses_json's per-field type
    introspection, which cost ~0.3 s for RobotExpressive's 520 accessors and 520
    buffer views.  The values are the JSON's own (integers in a list of numbers
    stay integers; the loader reads such lists as float64), and
    :func:`_structure_problem` has checked the type of every property read.
    """
    import pygltflib  # heavy import kept local

    def objects(cls: type, items: Any, build: Any = None) -> list:
        return [build(item) if build else _dataclass(cls, item) for item in items or []]

    def accessor(item: dict) -> Any:
        acc = _dataclass(pygltflib.Accessor, item)
        sparse = item.get("sparse")
        if sparse is not None:
            acc.sparse = _dataclass(pygltflib.Sparse, sparse)
            if sparse.get("indices") is not None:
                acc.sparse.indices = _dataclass(pygltflib.AccessorSparseIndices, sparse["indices"])
            if sparse.get("values") is not None:
                acc.sparse.values = _dataclass(pygltflib.AccessorSparseValues, sparse["values"])
        return acc

    def primitive(item: dict) -> Any:
        prim = _dataclass(pygltflib.Primitive, item)
        attributes = item.get("attributes")
        if attributes:  # as GLTF2.from_json: a non-empty attribute table becomes Attributes
            prim.attributes = pygltflib.Attributes(**attributes)
        return prim

    def mesh(item: dict) -> Any:
        m = _dataclass(pygltflib.Mesh, item)
        m.primitives = objects(pygltflib.Primitive, item.get("primitives"), primitive)
        return m

    return pygltflib.GLTF2(
        asset=_dataclass(pygltflib.Asset, raw["asset"]),
        extensionsUsed=raw.get("extensionsUsed") or [],
        extensionsRequired=raw.get("extensionsRequired") or [],
        scene=raw.get("scene"),
        scenes=objects(pygltflib.Scene, raw.get("scenes")),
        nodes=objects(pygltflib.Node, raw.get("nodes")),
        meshes=objects(pygltflib.Mesh, raw.get("meshes"), mesh),
        skins=objects(pygltflib.Skin, raw.get("skins")),
        accessors=objects(pygltflib.Accessor, raw.get("accessors"), accessor),
        bufferViews=objects(pygltflib.BufferView, raw.get("bufferViews")),
        buffers=objects(pygltflib.Buffer, raw.get("buffers")),
    )


_FIELDS: dict[type, frozenset[str]] = {}


def _dataclass(cls: type, item: dict) -> Any:
    """``cls(**item)`` with only the properties `cls` declares (a pygltflib dataclass)."""
    names = _FIELDS.get(cls)
    if names is None:
        names = _FIELDS[cls] = frozenset(f.name for f in fields(cls) if f.init)
    return cls(**{k: v for k, v in item.items() if k in names})


# Shape of the JSON properties sdfjoint reads: "int" (not bool), "num", "str",
# "bool", "dict", ("ints",) a list of ints, ("nums", n) n numbers, or a nested table.
_INDEX_FIELDS = {"bufferView": "int", "byteOffset": "int", "componentType": "int"}
_SCHEMA: dict[str, dict[str, Any]] = {
    "scenes": {"nodes": ("ints",)},
    "nodes": {
        "children": ("ints",), "mesh": "int", "skin": "int", "matrix": ("nums", 16),
        "translation": ("nums", 3), "rotation": ("nums", 4), "scale": ("nums", 3), "name": "str",
    },
    "meshes": {"primitives": [{"attributes": "dict", "indices": "int", "mode": "int", "extensions": "dict"}],
               "name": "str"},
    "skins": {"joints": ("ints",), "inverseBindMatrices": "int", "name": "str"},
    "accessors": {
        "bufferView": "int", "byteOffset": "int", "componentType": "int", "count": "int", "type": "str",
        "normalized": "bool",
        "sparse": {"count": "int", "indices": dict(_INDEX_FIELDS), "values": {"bufferView": "int", "byteOffset": "int"}},
    },
    "bufferViews": {"buffer": "int", "byteOffset": "int", "byteLength": "int", "byteStride": "int"},
    "buffers": {"uri": "str", "byteLength": "int"},
}


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _field_problem(value: Any, spec: Any, where: str) -> str | None:
    if isinstance(spec, dict):
        if not isinstance(value, dict):
            return f"{where} is not an object"
        for key, sub in spec.items():
            if key in value and value[key] is not None:
                found = _field_problem(value[key], sub, f"{where}.{key}")
                if found:
                    return found
        return None
    if isinstance(spec, list):
        if not isinstance(value, list):
            return f"{where} is not a list"
        for i, item in enumerate(value):
            found = _field_problem(item, spec[0], f"{where}[{i}]")
            if found:
                return found
        return None
    if isinstance(spec, tuple):
        if not isinstance(value, list):
            return f"{where} is not a list"
        if spec[0] == "ints" and not all(_is_int(v) for v in value):
            return f"{where} must hold integers"
        if spec[0] == "nums" and (len(value) != spec[1] or not all(_is_num(v) for v in value)):
            return f"{where} must hold {spec[1]} numbers"
        return None
    ok = {"int": _is_int, "num": _is_num, "str": lambda v: isinstance(v, str),
          "bool": lambda v: isinstance(v, bool), "dict": lambda v: isinstance(v, dict)}[spec]
    return None if ok(value) else f"{where} is {json.dumps(value)[:40]}, not {'an' if spec == 'int' else 'a'} {spec}"


def _structure_problem(raw: dict) -> str | None:
    """First JSON property of a type sdfjoint cannot use, as ``"nodes[3].mesh is ..."``."""
    if "scene" in raw and raw["scene"] is not None and not _is_int(raw["scene"]):
        return "scene is not an integer"
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in raw and not (isinstance(raw[key], list) and all(isinstance(v, str) for v in raw[key])):
            return f"{key} is not a list of names"
    for array, spec in _SCHEMA.items():
        if array not in raw or raw[array] is None:
            continue
        found = _field_problem(raw[array], [spec], array)
        if found:
            return found
    for m, mesh in enumerate(raw.get("meshes") or []):
        for k, prim in enumerate(mesh.get("primitives") or []):
            for sem, value in (prim.get("attributes") or {}).items():
                if not _is_int(value):
                    return f"meshes[{m}].primitives[{k}].attributes.{sem} is not an integer"
    return None


def _split_glb(data: bytes, name: str) -> tuple[str, bytes | None]:
    """Check a GLB container strictly and return its JSON text and BIN chunk."""
    if len(data) < 12:
        raise InputError(f"{name} is truncated: {len(data)} bytes, shorter than a GLB header")
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise InputError(f"{name} is binary glTF version {version}; sdfjoint reads glTF 2.0")
    if length > len(data):
        raise InputError(f"{name} is truncated: its header says {length} bytes but the file has {len(data)}")
    text: str | None = None
    bin_chunk: bytes | None = None
    offset, index = 12, 0
    while offset < length:
        if offset + 8 > length:
            raise InputError(f"{name} is truncated inside the header of chunk {index}")
        chunk_length, chunk_type = struct.unpack_from("<II", data, offset)
        start, stop = offset + 8, offset + 8 + chunk_length
        if stop > length:
            raise InputError(
                f"{name} is truncated: chunk {index} declares {chunk_length} bytes but only "
                f"{length - start} remain"
            )
        if index == 0 and chunk_type != _CHUNK_JSON:
            raise InputError(f"{name} is not a valid GLB file: its first chunk is not JSON")
        if chunk_type == _CHUNK_JSON and index == 0:
            try:
                text = data[start:stop].decode("utf-8")
            except UnicodeDecodeError:
                raise InputError(f"{name} is not a valid GLB file: its JSON chunk is not UTF-8") from None
        elif chunk_type == _CHUNK_BIN and bin_chunk is None:
            bin_chunk = data[start:stop]
        offset, index = stop, index + 1
    if text is None:
        raise InputError(f"{name} is not a valid GLB file: it has no JSON chunk")
    return text, bin_chunk


# ----------------------------------------------------------------------------
# the loader
# ----------------------------------------------------------------------------


@dataclass
class _Part:
    """One kept primitive, posed, in glTF world coordinates (Y up)."""

    label: str
    positions: np.ndarray  # (n, 3) float64
    triangles: np.ndarray  # (m, 3) int64
    weights: np.ndarray  # (n, L) float64, rows sum to 1
    skinned: bool
    influences: int


class _Loader:
    """Reads one document; every index and size is checked where it is used."""

    def __init__(self, doc: _Document) -> None:
        self.doc = doc
        self.g = doc.gltf
        self.name = doc.name
        self._buffers: dict[int, bytes] = {}
        self.nodes = list(self.g.nodes or [])
        self.meshes = list(self.g.meshes or [])
        self.skins = list(self.g.skins or [])
        self.accessors = list(self.g.accessors or [])
        self.views = list(self.g.bufferViews or [])
        self.buffer_defs = list(self.g.buffers or [])

    # -- errors and index checks -------------------------------------------

    def fail(self, message: str) -> InputError:
        return InputError(f"{self.name}: {message}")

    def index(self, value: Any, n: int, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < n:
            raise self.fail(f"{what} refers to index {value!r}, but the file has {n}")
        return int(value)

    def count(self, value: Any, what: str, *, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            raise self.fail(f"{what} is {value!r}, not an integer >= {minimum}")
        return int(value)

    # -- top level -----------------------------------------------------------

    def load(self, height: float) -> SkinnedMesh:
        self._check_extensions()
        self._check_image_uris()
        if not self.skins:
            raise InputError(
                f"{self.name} has no skin: sdfjoint needs a skinned mesh (JOINTS_0/WEIGHTS_0 over a skeleton)"
            )
        self.parent = self._node_parents()
        self.world = self._world_transforms()
        self.skin_joints = [self._skin_joints(i) for i in range(len(self.skins))]

        # Links: the joint nodes of all skins, by node index, in order of first appearance.
        self.link_of_node: dict[int, int] = {}
        for joints in self.skin_joints:
            for node in joints:
                self.link_of_node.setdefault(node, len(self.link_of_node))
        link_node = list(self.link_of_node)
        self.n_links = len(link_node)
        link_parent = np.array([self._nearest_link(self.parent[n]) for n in link_node], dtype=np.int64)
        link_names = [self._node_name(n) for n in link_node]

        parts, left_out = self._collect_parts()
        if not parts:
            raise self.fail(
                "no mesh is skinned or hangs under a joint node, so there is no character to load"
            )
        mesh = self._assemble(parts, height)
        vertices, faces, weights, piece, counts, mm_per_unit = mesh
        n_skinned = sum(p.skinned for p in parts)
        info = {
            "meshes": len(self.meshes),
            "primitives": len(parts),
            "skinned_primitives": n_skinned,
            "rigid_primitives": len(parts) - n_skinned,
            "skins": len(self.skins),
            "links": self.n_links,
            "influences": max(p.influences for p in parts),
            "left_out": len(left_out),
            **counts,
        }
        log.debug("loaded %s: %s", self.name, info)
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
            source=str(self.doc.path),
            info=info,
        )

    def _check_extensions(self) -> None:
        required = self.doc.raw.get("extensionsRequired") or []
        if not isinstance(required, list):
            raise self.fail("extensionsRequired is not a list")
        for ext in required:
            if ext in _READABLE_EXTENSIONS or str(ext).startswith(_HARMLESS_PREFIXES):
                continue
            raise self.fail(f"the file requires the glTF extension {ext}, which sdfjoint cannot read")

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
                raise self.fail(f"node cycle through node {i} ({self._node_name(i)})")
            for j in chain:
                state[j] = 2
        return parent

    def _node_name(self, i: int) -> str:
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

    def _nearest_link(self, node: int) -> int:
        """Link index of `node` or its nearest ancestor that is a link, -1 if none."""
        while node >= 0:
            if node in self.link_of_node:
                return self.link_of_node[node]
            node = self.parent[node]
        return -1

    def _scene_nodes(self) -> tuple[list[int], str]:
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

    def _skin_matrices(self, s: int) -> np.ndarray:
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

    # -- collecting the character ---------------------------------------------

    def _collect_parts(self) -> tuple[list[_Part], list[LeftOut]]:
        order, scene_label = self._scene_nodes()
        parts: list[_Part] = []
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
                if mode in _MODE_NAMES:
                    left_out.append(
                        LeftOut(f"{mesh_label}/{k}", f"{_MODE_NAMES[mode]} primitive (mode {mode}) has no surface")
                    )
                    continue
                if mode not in (_TRIANGLES, _STRIP, _FAN):
                    raise self.fail(f"{what} has unknown mode {mode!r}")
                has_skin_data = self._attribute(prim, "JOINTS_0") is not None and (
                    self._attribute(prim, "WEIGHTS_0") is not None
                )
                if has_skin_data and skin is not None:
                    if skin not in skin_matrices:
                        skin_matrices[skin] = self._skin_matrices(skin)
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

    @staticmethod
    def _attribute(prim: Any, semantic: str) -> Any:
        return getattr(prim.attributes, semantic, None) if prim.attributes is not None else None

    def _geometry(self, prim: Any, mode: int, what: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Positions (n, 3) float64, triangles (m, 3) int64 and skin attributes of a primitive."""
        semantics = self._skin_semantics(prim)
        draco = (prim.extensions or {}).get("KHR_draco_mesh_compression")
        if draco is not None and (self._draco_available() or not self._has_fallback(prim, semantics)):
            positions, indices, attrs = self._decode_draco(prim, draco, semantics, what)
        else:
            pos_index = self._attribute(prim, "POSITION")
            if pos_index is None:
                raise self.fail(f"{what} has no POSITION attribute")
            a = self.index(pos_index, len(self.accessors), f"POSITION of {what}")
            if self.accessors[a].type != "VEC3":
                raise self.fail(f"POSITION of {what} is {self.accessors[a].type}, not VEC3")
            positions = self.read_float(a, f"POSITION of {what}")
            if prim.indices is not None:
                ia = self.index(prim.indices, len(self.accessors), f"the indices of {what}")
                acc = self.accessors[ia]
                if acc.type != "SCALAR" or acc.componentType not in (5121, 5123, 5125):
                    raise self.fail(f"the indices of {what} are not unsigned integer scalars")
                indices = self.read_accessor(ia, f"the indices of {what}").reshape(-1).astype(np.int64)
            else:
                indices = np.arange(len(positions), dtype=np.int64)
            attrs = {}
            for sem in semantics:
                idx = self.index(self._attribute(prim, sem), len(self.accessors), f"{sem} of {what}")
                attrs[sem] = self._read_skin_attribute(idx, sem, f"{sem} of {what}")
        if not np.all(np.isfinite(positions)):
            bad = int(np.count_nonzero(~np.all(np.isfinite(positions), axis=1)))
            raise self.fail(f"{what} has {bad} vertices with NaN or infinite positions")
        n = len(positions)
        for sem, values in attrs.items():
            if len(values) != n:
                raise self.fail(f"{sem} of {what} has {len(values)} entries for {n} vertices")
        if len(indices) and (indices.min() < 0 or indices.max() >= n):
            raise self.fail(f"{what} has a vertex index {int(indices.max())} out of range for {n} vertices")
        return positions, self._triangulate(mode, indices, what), attrs

    def _skin_semantics(self, prim: Any) -> list[str]:
        """JOINTS_n/WEIGHTS_n pairs present on `prim`, in order."""
        out = []
        s = 0
        while self._attribute(prim, f"JOINTS_{s}") is not None and self._attribute(prim, f"WEIGHTS_{s}") is not None:
            out += [f"JOINTS_{s}", f"WEIGHTS_{s}"]
            s += 1
        return out

    def _read_skin_attribute(self, a: int, semantic: str, what: str) -> np.ndarray:
        acc = self.accessors[a]
        if acc.type != "VEC4":
            raise self.fail(f"{what} is {acc.type}, not VEC4")
        if semantic.startswith("JOINTS"):
            if acc.componentType not in (5121, 5123, 5125):
                raise self.fail(f"{what} must be unsigned bytes or shorts")
            return self.read_accessor(a, what).astype(np.int64)
        if acc.componentType != 5126 and not (acc.componentType in (5121, 5123) and acc.normalized):
            raise self.fail(f"{what} must be float or normalised unsigned byte/short")
        return self.read_float(a, what)

    def _triangulate(self, mode: int, idx: np.ndarray, what: str) -> np.ndarray:
        if mode == _TRIANGLES:
            if len(idx) % 3:
                raise self.fail(f"{what} has {len(idx)} indices, not a multiple of 3")
            return idx.reshape(-1, 3)
        n = len(idx) - 2
        if n <= 0:
            return np.zeros((0, 3), dtype=np.int64)
        i = np.arange(n)
        if mode == _STRIP:  # glTF: {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
            odd = i % 2
            return np.stack([idx[i], idx[i + 1 + odd], idx[i + 2 - odd]], axis=1)
        return np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0])], axis=1)  # fan

    def _skinned_part(self, prim: Any, mode: int, skin: int, matrices: np.ndarray, what: str) -> _Part:
        positions, triangles, attrs = self._geometry(prim, mode, what)
        n = len(positions)
        self._check_weight_memory(n, what)
        n_sets = len(attrs) // 2
        joints = np.concatenate([attrs[f"JOINTS_{s}"] for s in range(n_sets)], axis=1)
        weights = np.concatenate([attrs[f"WEIGHTS_{s}"] for s in range(n_sets)], axis=1)
        if not np.all(np.isfinite(weights)):
            raise self.fail(f"{what} has NaN or infinite skinning weights")
        if weights.size and weights.min() < -_NEGATIVE_WEIGHT_TOL:
            raise self.fail(f"{what} has negative skinning weights (down to {weights.min():.3g})")
        weights = np.clip(weights, 0.0, None)
        n_joints = len(matrices)
        bad = (joints >= n_joints) & (weights > 0)
        if bad.any():
            raise self.fail(
                f"{what} uses joint index {int(joints[bad].max())}, but skin {skin} has {n_joints} joints"
            )
        joints = np.where(joints < n_joints, joints, 0)
        total = weights.sum(axis=1)
        zero = total <= 0
        if zero.any():
            raise self.fail(f"{what} has {int(zero.sum())} of {n} vertices whose skinning weights are all zero")
        weights = weights / total[:, None]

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
        return _Part("", posed, triangles, link_weights, True, influences)

    def _rigid_part(self, prim: Any, mode: int, node: int, link: int, what: str) -> _Part:
        positions, triangles, _ = self._geometry(prim, mode, what)
        self._check_weight_memory(len(positions), what)
        g = self.world[node]
        posed = positions @ g[:3, :3].T + g[:3, 3]
        weights = np.zeros((len(positions), self.n_links))
        weights[:, link] = 1.0
        return _Part("", posed, triangles, weights, False, 1)

    def _check_weight_memory(self, n: int, what: str) -> None:
        """Refuse a dense (vertices x links) weight table larger than :data:`MAX_WEIGHT_BYTES`."""
        need = n * self.n_links * 8
        if need > MAX_WEIGHT_BYTES:
            raise self.fail(
                f"{what} has {n} vertices over {self.n_links} links: its weight table would need "
                f"{need / 2**30:.1f} GiB (limit {MAX_WEIGHT_BYTES / 2**30:.0f} GiB)"
            )

    # -- Draco ----------------------------------------------------------------

    @staticmethod
    def _draco_available() -> bool:
        try:
            import DracoPy  # noqa: F401
        except ImportError:
            return False
        return True

    def _has_fallback(self, prim: Any, semantics: list[str]) -> bool:
        for sem in ["POSITION", *semantics]:
            a = self._attribute(prim, sem)
            if a is None or not (0 <= a < len(self.accessors)) or self.accessors[a].bufferView is None:
                return False
        return True

    def _decode_draco(
        self, prim: Any, ext: Any, semantics: list[str], what: str
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        try:
            import DracoPy
        except ImportError:
            raise MissingDependencyError(
                f"{self.name} is Draco-compressed (KHR_draco_mesh_compression); install DracoPy to read it: "
                "pip install DracoPy"
            ) from None
        if not isinstance(ext, dict) or not isinstance(ext.get("attributes"), dict):
            raise self.fail(f"the KHR_draco_mesh_compression extension of {what} is malformed")
        data = self.view_bytes(self.index(ext.get("bufferView"), len(self.views), f"the Draco data of {what}"))
        try:
            decoded = DracoPy.decode(data)
        except Exception as exc:  # DracoPy raises its own exception types
            raise self.fail(f"the Draco data of {what} cannot be decoded ({exc})") from None
        faces = getattr(decoded, "faces", None)
        if faces is None:
            raise self.fail(f"the Draco data of {what} is a point cloud, not a mesh")
        ids = ext["attributes"]

        def attribute(sem: str) -> np.ndarray:
            if sem not in ids:
                raise self.fail(f"{sem} of {what} is not in its Draco data")
            found = decoded.get_attribute_by_unique_id(ids[sem])
            if found is None:
                raise self.fail(f"{sem} of {what} names Draco attribute {ids[sem]!r}, which is not there")
            values = np.asarray(found["data"])
            values = values.reshape(len(values), -1)
            a = self.index(self._attribute(prim, sem), len(self.accessors), f"{sem} of {what}")
            acc = self.accessors[a]
            if values.shape[1] != _N_COMPONENTS.get(acc.type, -1) or len(values) != acc.count:
                raise self.fail(f"{sem} of {what}: its Draco data does not match accessor {a}")
            if sem.startswith("JOINTS"):
                return values.astype(np.int64)
            return self._normalise(values, acc)

        positions = attribute("POSITION").astype(np.float64)
        attrs = {sem: attribute(sem) for sem in semantics}
        indices = np.asarray(faces, dtype=np.int64).reshape(-1)
        return positions, indices, attrs

    # -- buffers and accessors --------------------------------------------------

    def buffer(self, b: int) -> bytes:
        """Bytes of buffer `b`, at most its declared ``byteLength``."""
        if b in self._buffers:
            return self._buffers[b]
        buf = self.buffer_defs[b]
        declared = self.count(buf.byteLength, f"the byteLength of buffer {b}", minimum=1)
        uri = buf.uri
        if uri is None:
            if b != 0 or self.doc.glb_bin is None:
                raise self.fail(f"buffer {b} has no uri and there is no GLB binary chunk for it")
            data = self.doc.glb_bin
        elif uri.startswith("data:"):
            header, sep, payload = uri.partition(",")
            if not sep or not header.endswith(";base64"):
                raise self.fail(f"buffer {b} has a data URI that is not base64")
            if len(payload) // 4 * 3 < declared:  # largest decoded size, checked before decoding
                raise self.fail(
                    f"buffer {b} declares {declared} bytes but its data URI holds at most {len(payload) // 4 * 3}"
                )
            try:
                data = base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                raise self.fail(f"buffer {b} has a data URI with invalid base64") from None
        else:
            file = self.local_file(uri, f"buffer {b}")
            try:
                size = file.stat().st_size
                if size < declared:  # checked before reading anything
                    raise self.fail(
                        f"buffer {b} declares {declared} bytes but '{uri}' has only {size} (truncated file?)"
                    )
                with file.open("rb") as f:
                    data = f.read(declared)
            except OSError as exc:
                raise self.fail(f"buffer {b} refers to '{uri}', which cannot be read ({exc.strerror or exc})") from None
        if len(data) < declared:
            raise self.fail(f"buffer {b} declares {declared} bytes but only {len(data)} are present (truncated file?)")
        data = data[:declared]
        self._buffers[b] = data
        return data

    def local_file(self, uri: str, what: str) -> Path:
        """The file a relative `uri` names inside the input file's folder; anything else is refused.

        Refused: a scheme (``http:``, ``file:``, ...; ``data:`` is handled by
        the caller), an absolute path (``/x``, ``\\\\host``, ``C:/x``), and a
        path that leaves the folder, by ``..`` or through a symbolic link.
        """
        parsed = urllib.parse.urlsplit(uri)
        if len(uri) >= 2 and uri[1] == ":" and uri[0].isalpha():  # a Windows drive, C:/x or C:x
            raise self.fail(
                f"{what} refers to the absolute path {uri!r}; only relative URIs inside the file's folder are read"
            )
        if parsed.scheme:
            shown = parsed.scheme or uri[:2]
            raise self.fail(
                f"{what} refers to {uri!r}: the {shown}: scheme is not read; only embedded (data:) or "
                "relative URIs inside the file's folder are"
            )
        if parsed.netloc or uri.startswith(("/", "\\")):
            raise self.fail(
                f"{what} refers to the absolute path {uri!r}; only relative URIs inside the file's folder are read"
            )
        rel = urllib.parse.unquote(parsed.path)
        if "\0" in rel or not rel:
            raise self.fail(f"{what} has an invalid URI {uri!r}")
        if rel.startswith(("/", "\\")) or (len(rel) >= 2 and rel[1] == ":"):
            raise self.fail(
                f"{what} refers to the absolute path {rel!r}; only relative URIs inside the file's folder are read"
            )
        folder = self.doc.path.parent
        parts = rel.replace("\\", "/").split("/")
        depth = 0
        for part in parts:
            depth += -1 if part == ".." else (0 if part in ("", ".") else 1)
            if depth < 0:
                raise self.fail(f"{what} refers to {uri!r}, which is outside the folder of {self.name}")
        file = folder / rel
        try:
            real, real_folder = file.resolve(), folder.resolve()
        except (OSError, RuntimeError) as exc:
            raise self.fail(f"{what} refers to '{uri}', which cannot be resolved ({exc})") from None
        if not real.is_relative_to(real_folder):
            raise self.fail(
                f"{what} refers to {uri!r}, which links to {real}, outside the folder of {self.name}"
            )
        return file

    def _check_image_uris(self) -> None:
        """Images are never read, but their URIs must obey the same rules as buffers'."""
        images = self.doc.raw.get("images")
        if not isinstance(images, list):
            return
        for i, image in enumerate(images):
            uri = image.get("uri") if isinstance(image, dict) else None
            if uri is None:
                continue
            if not isinstance(uri, str):
                raise self.fail(f"image {i} has a uri that is not a string")
            if not uri.startswith("data:"):
                self.local_file(uri, f"image {i}")

    def _view(self, v: int, what: str) -> tuple[bytes, int, int, int | None]:
        """Buffer bytes, offset, length and stride of buffer view `v`, checked against the buffer."""
        view = self.views[v]
        b = self.index(view.buffer, len(self.buffer_defs), f"buffer view {v} (for {what})")
        offset = self.count(view.byteOffset or 0, f"the byteOffset of buffer view {v}")
        length = self.count(view.byteLength, f"the byteLength of buffer view {v}", minimum=1)
        data = self.buffer(b)
        if offset + length > len(data):
            raise self.fail(
                f"buffer view {v} (for {what}) spans bytes {offset}..{offset + length} but buffer {b} "
                f"holds {len(data)} bytes"
            )
        stride = view.byteStride
        if stride is not None:
            stride = self.count(stride, f"the byteStride of buffer view {v}", minimum=1)
        return data, offset, length, stride

    def view_bytes(self, v: int) -> bytes:
        data, offset, length, _ = self._view(v, f"buffer view {v}")
        return data[offset : offset + length]

    def _strided(
        self, v: int, byte_offset: Any, count: int, dtype: np.dtype, ncomp: int, what: str, *, packed: bool
    ) -> np.ndarray:
        """Read `count` elements of `ncomp` x `dtype` from buffer view `v`, sizes checked first."""
        v = self.index(v, len(self.views), what)
        data, view_offset, view_length, stride = self._view(v, what)
        offset = self.count(byte_offset or 0, f"the byteOffset of {what}")
        element = dtype.itemsize * ncomp
        if packed or stride is None:
            stride = element
        if stride < element:
            raise self.fail(f"buffer view {v} has byteStride {stride}, smaller than an element of {what} ({element})")
        need = offset + stride * (count - 1) + element
        if need > view_length:
            raise self.fail(
                f"{what} declares {count} elements needing {need} bytes, but buffer view {v} holds {view_length}"
            )
        arr = np.ndarray(
            (count, ncomp), dtype=dtype, buffer=data, offset=view_offset + offset, strides=(stride, dtype.itemsize)
        )
        return np.array(arr)  # copy: aligned, writeable, detached from the file bytes

    def read_accessor(self, a: int, what: str) -> np.ndarray:
        """Accessor `a` as a (count, components) array of its stored type, sparse applied."""
        acc = self.accessors[a]
        what = f"accessor {a} ({what})"
        dtype = _COMPONENTS.get(acc.componentType)
        if dtype is None:
            raise self.fail(f"{what} has unknown componentType {acc.componentType!r}")
        ncomp = _N_COMPONENTS.get(acc.type)
        if ncomp is None:
            raise self.fail(f"{what} has unknown type {acc.type!r}")
        if (acc.type == "MAT2" and dtype.itemsize == 1) or (acc.type == "MAT3" and dtype.itemsize < 4):
            raise self.fail(f"{what} is a padded {acc.type} of small integers, which sdfjoint does not read")
        count = self.count(acc.count, f"the count of {what}", minimum=1)
        if acc.bufferView is None:
            if count * ncomp * 8 > _MAX_VIRTUAL_BYTES:
                raise self.fail(f"{what} declares {count} elements with no data behind them")
            values = np.zeros((count, ncomp), dtype=dtype)
        else:
            values = self._strided(acc.bufferView, acc.byteOffset, count, dtype, ncomp, what, packed=False)
        sparse = acc.sparse
        if sparse is not None:
            n = self.count(sparse.count, f"the sparse count of {what}", minimum=1)
            if n > count:
                raise self.fail(f"{what} has {n} sparse entries for {count} elements")
            if sparse.indices is None or sparse.values is None:
                raise self.fail(f"the sparse data of {what} lacks indices or values")
            idx_dtype = _COMPONENTS.get(sparse.indices.componentType)
            if sparse.indices.componentType not in (5121, 5123, 5125):
                raise self.fail(f"the sparse indices of {what} are not unsigned integers")
            idx = self._strided(
                sparse.indices.bufferView, sparse.indices.byteOffset, n, idx_dtype, 1, f"the sparse indices of {what}",
                packed=True,
            ).reshape(-1)
            if idx.max() >= count:
                raise self.fail(f"the sparse indices of {what} reach {int(idx.max())}, beyond its {count} elements")
            vals = self._strided(
                sparse.values.bufferView, sparse.values.byteOffset, n, dtype, ncomp, f"the sparse values of {what}",
                packed=True,
            )
            values[idx.astype(np.int64)] = vals
        return values

    def read_float(self, a: int, what: str) -> np.ndarray:
        """Accessor `a` as float64, normalised integers mapped to [0, 1] or [-1, 1]."""
        return self._normalise(self.read_accessor(a, what), self.accessors[a])

    @staticmethod
    def _normalise(values: np.ndarray, acc: Any) -> np.ndarray:
        dtype = _COMPONENTS.get(acc.componentType, np.dtype("<f4"))
        if dtype.kind == "f" or not acc.normalized:
            return values.astype(np.float64)
        top = float(np.iinfo(dtype).max)
        return np.maximum(values.astype(np.float64) / top, -1.0)

    # -- assembling, frame, weld ------------------------------------------------

    def _assemble(
        self, parts: list[_Part], height: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict, float]:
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
        positions, faces, weights, piece, dropped = _weld(positions, faces, weights, piece, WELD_RELATIVE * diagonal)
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


def _weld(
    positions: np.ndarray, faces: np.ndarray, weights: np.ndarray, piece: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Merge vertices that quantise to the same cell of size `tol`.

    Merged weights are averaged and renormalised; position and piece are the
    first vertex's.  Faces with a repeated index are dropped, then vertices no
    face uses.  The first-occurrence order of the vertices is kept.
    """
    keys = np.round((positions - positions.min(axis=0)) / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    group = rank[inverse]  # new index of every old vertex, in first-occurrence order
    n = len(order)

    merged = np.zeros((n, weights.shape[1]))
    np.add.at(merged, group, weights)
    sums = merged.sum(axis=1, keepdims=True)
    merged /= np.where(sums > 0, sums, 1.0)

    faces = group[faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    dropped = int(np.count_nonzero(~keep))
    faces = faces[keep]

    firsts = first[order]
    used = np.zeros(n, dtype=bool)
    used[faces.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    return (
        positions[firsts][used],
        remap[faces].astype(np.int64),
        merged[used],
        piece[firsts][used].astype(np.int32),
        dropped,
    )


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
