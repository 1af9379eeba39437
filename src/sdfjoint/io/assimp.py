"""Load a skinned character from FBX, COLLADA and other formats through assimp (§3.1).

The same character as :func:`sdfjoint.io.load.load_skinned` reads from glTF, from
whatever the Open Asset Import Library reads (``.fbx``, ``.dae``, ``.x``, ...):

* every mesh with bones contributes its vertices with the bones' weights;
* links are the bone nodes, identified by node name (assimp names a bone after
  its node), in depth-first order of the node tree; the parent of a link is
  the nearest ancestor node that is a bone;
* a mesh without bones whose node hangs (at any depth) under a bone node is a
  rigid piece that belongs wholly to that bone, as in the glTF loader;
* other meshes (a pedestal, a ground plane) are left out with a reason.

Rest pose
    The bind pose: vertices as stored in the mesh, transformed by the global
    transform of the node that holds the mesh (assimp's ``offsetMatrix`` is
    not applied; for files whose nodes are in the bind pose both agree).

Frame
    assimp converts COLLADA (``<up_axis>``) to Y up itself; OBJ, PLY, 3DS, ...
    have no axis and are taken as Y up like glTF.  For FBX, assimp leaves the
    data in the file's axis system and reports it as ``UpAxis``/``FrontAxis``/
    ``CoordAxis`` (+ signs) metadata: when those three name a consistent axis
    system it is rotated to glTF's (right +X, up +Y, front +Z); inconsistent
    metadata (assimp's own FBX exporter writes ``FrontAxis == UpAxis``) is
    ignored and the data taken as Y up.  Then, as for glTF, ``(x, y, z)``
    becomes ``(x, -z, y)`` (Z up).

Units
    FBX's ``UnitScaleFactor`` (centimetres per file unit) is reported in
    ``info["unit_scale_factor"]`` and ``info["declared_mm_per_unit"]``; COLLADA
    ``<unit>`` is applied by assimp.  Either way the result is rescaled to
    `height`, so ``mm_per_unit`` is the scale actually used.

pyassimp is imported lazily.  Its ``load()`` cannot read skinned meshes with
assimp 5.x (its ``aiBone`` struct lacks ``mArmature``/``mNode``, so reading the
weights hits a NULL pointer), so this module calls the library pyassimp found
directly and reads the scene with its own struct definitions where they
differ.
"""

from __future__ import annotations

import ctypes
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, MissingDependencyError
from ..tolerances import defaults
from .assemble import Part, PartsReader, check_height, nearest_link, placed, rigid_part
from .skinned import LeftOut, SkinnedMesh

__all__ = ["load_assimp"]

log = logging.getLogger(__name__)

_INSTALL_HINT = "apt-get install python3-pyassimp (Debian/Ubuntu)"

# aiPostProcessSteps
_TRIANGULATE = 0x8
_VALIDATE = 0x400
# aiMetadataType
_AI_BOOL, _AI_INT32, _AI_UINT64, _AI_FLOAT, _AI_DOUBLE = 0, 1, 2, 3, 4


@dataclass
class _Lib:
    dll: Any
    structs: Any
    bone_new: Any  # aiBone of assimp >= 5.0 (mArmature, mNode before mWeights)
    bone_old: Any  # aiBone as pyassimp declares it


_LIB: _Lib | None = None


def _library() -> _Lib:
    """The assimp library pyassimp loads, with the function signatures set (lazy import)."""
    global _LIB
    if _LIB is not None:
        return _LIB
    try:
        from pyassimp import structs
        from pyassimp.core import _assimp_lib
    except ImportError as exc:
        raise MissingDependencyError(
            f"reading FBX/COLLADA files needs pyassimp and libassimp ({exc}); install them: {_INSTALL_HINT}"
        ) from None
    except Exception as exc:  # pyassimp raises AssimpError when libassimp is not found
        raise MissingDependencyError(
            f"pyassimp cannot load libassimp ({exc}); install it: {_INSTALL_HINT}"
        ) from None

    class BoneNew(ctypes.Structure):
        _fields_ = [
            ("mName", structs.String),
            ("mNumWeights", ctypes.c_uint),
            ("mArmature", ctypes.c_void_p),
            ("mNode", ctypes.c_void_p),
            ("mWeights", ctypes.POINTER(structs.VertexWeight)),
            ("mOffsetMatrix", structs.Matrix4x4),
        ]

    dll = _assimp_lib.dll
    dll.aiImportFileExWithProperties.restype = ctypes.POINTER(structs.Scene)
    dll.aiImportFileExWithProperties.argtypes = [ctypes.c_char_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
    dll.aiCreatePropertyStore.restype = ctypes.c_void_p
    dll.aiCreatePropertyStore.argtypes = []
    dll.aiSetImportPropertyInteger.restype = None
    dll.aiSetImportPropertyInteger.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    dll.aiReleasePropertyStore.restype = None
    dll.aiReleasePropertyStore.argtypes = [ctypes.c_void_p]
    dll.aiReleaseImport.restype = None
    dll.aiReleaseImport.argtypes = [ctypes.POINTER(structs.Scene)]
    dll.aiGetErrorString.restype = ctypes.c_char_p
    dll.aiGetErrorString.argtypes = []
    _LIB = _Lib(dll=dll, structs=structs, bone_new=BoneNew, bone_old=structs.Bone)
    return _LIB


def load_assimp(path: str | os.PathLike, *, height: float = defaults.height) -> SkinnedMesh:
    """Read a skinned character from any file assimp reads (FBX, COLLADA, ...) (§3.1).

    Parameters
    ----------
    path : str or path-like
        The input file; assimp picks the importer from its suffix and contents.
    height : float, optional
        As for :func:`sdfjoint.io.load.load_skinned`: mm along Z (default 150).

    Returns
    -------
    SkinnedMesh
        As :func:`~sdfjoint.io.load.load_skinned` returns it; the links are the
        bone nodes, and ``link_node`` holds their depth-first indices.

    Raises
    ------
    SettingsError
        If `height` is not a finite positive number.
    InputError
        If assimp cannot read the file, it has no bones, a bone has no node,
        positions are NaN, a skinned vertex has no weight, ...
    MissingDependencyError
        If pyassimp or libassimp is not installed.
    """
    height = check_height(height)
    path = Path(path)
    name = path.name or str(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path} is a directory, not a model file")
    try:
        with path.open("rb"):
            pass
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    lib = _library()
    store = lib.dll.aiCreatePropertyStore()
    try:
        # Keep bones without weights (they are links of the tree) and do not
        # insert FBX pivot helper nodes between bones.
        lib.dll.aiSetImportPropertyInteger(store, b"AI_CONFIG_IMPORT_REMOVE_EMPTY_BONES", 0)
        lib.dll.aiSetImportPropertyInteger(store, b"IMPORT_FBX_PRESERVE_PIVOTS", 0)
        scene_ptr = lib.dll.aiImportFileExWithProperties(os.fsencode(path), _TRIANGULATE | _VALIDATE, None, store)
    finally:
        lib.dll.aiReleasePropertyStore(store)
    if not scene_ptr:
        message = (lib.dll.aiGetErrorString() or b"").decode("utf-8", "replace").strip().splitlines()
        detail = message[0] if message else "unknown error"
        raise InputError(f"{name} cannot be read by assimp: {detail}")
    try:
        return _SceneReader(lib, scene_ptr.contents, name, str(path)).load(height)
    finally:
        lib.dll.aiReleaseImport(scene_ptr)


def _matrix(m: Any) -> np.ndarray:
    """An aiMatrix4x4 (row-major, column vectors) as a (4, 4) float64 array."""
    return np.array([getattr(m, f) for f in (
        "a1", "a2", "a3", "a4", "b1", "b2", "b3", "b4", "c1", "c2", "c3", "c4", "d1", "d2", "d3", "d4"
    )], dtype=np.float64).reshape(4, 4)


def _string(s: Any) -> str:
    return bytes(s.data[: s.length]).decode("utf-8", "replace")


class _SceneReader(PartsReader):
    """Reads one imported aiScene into a SkinnedMesh."""

    def __init__(self, lib: _Lib, scene: Any, name: str, source: str) -> None:
        self.lib = lib
        self.scene = scene
        self.name = name
        self.source = source

    # -- scene pieces ------------------------------------------------------------

    def _metadata(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if not self.scene.mMetadata:
            return out
        md = self.scene.mMetadata.contents
        kinds = {_AI_BOOL: ctypes.c_bool, _AI_INT32: ctypes.c_int32, _AI_UINT64: ctypes.c_uint64,
                 _AI_FLOAT: ctypes.c_float, _AI_DOUBLE: ctypes.c_double}
        for i in range(md.mNumProperties):
            entry = md.mValues[i]
            kind = kinds.get(entry.mType)
            if kind is None or not entry.mData:
                continue
            out[_string(md.mKeys[i])] = ctypes.cast(entry.mData, ctypes.POINTER(kind)).contents.value
        return out

    def _nodes(self) -> None:
        """Depth-first node list with names, parents and global transforms."""
        if not self.scene.mRootNode:
            raise self.fail("the file has no node tree")
        self.node_names: list[str] = []
        self.node_parent: list[int] = []
        self.node_world: list[np.ndarray] = []
        self.node_meshes: list[list[int]] = []
        stack = [(self.scene.mRootNode.contents, -1)]
        while stack:
            node, parent = stack.pop()
            i = len(self.node_names)
            if i > 1_000_000:
                raise self.fail("the node tree is too large (a cycle?)")
            local = _matrix(node.mTransformation)
            if not np.all(np.isfinite(local)):
                raise self.fail(f"the transform of node '{_string(node.mName)}' holds NaN or infinite values")
            self.node_names.append(_string(node.mName) or f"node{i}")
            self.node_parent.append(parent)
            self.node_world.append(local if parent < 0 else self.node_world[parent] @ local)
            self.node_meshes.append([int(node.mMeshes[k]) for k in range(node.mNumMeshes)])
            for c in reversed(range(node.mNumChildren)):
                stack.append((node.mChildren[c].contents, i))

    def _bones(self, mesh: Any) -> list[Any]:
        """The aiBone structs of `mesh`, read with the layout this libassimp uses."""
        out = []
        for b in range(mesh.mNumBones):
            raw = ctypes.cast(mesh.mBones[b], ctypes.c_void_p)
            bone = ctypes.cast(raw, ctypes.POINTER(self.lib.bone_new)).contents
            if bone.mNumWeights and not bone.mWeights:
                bone = ctypes.cast(raw, ctypes.POINTER(self.lib.bone_old)).contents
            if bone.mNumWeights and not bone.mWeights:
                raise self.fail(f"bone '{_string(bone.mName)}' declares {bone.mNumWeights} weights but has none")
            out.append(bone)
        return out

    def _axis_matrix(self, meta: dict[str, Any]) -> tuple[np.ndarray, str]:
        """Rotation from the file's axis system (FBX metadata) to glTF's Y up."""
        keys = ("CoordAxis", "UpAxis", "FrontAxis")
        if not all(k in meta for k in keys):
            return np.eye(3), "Y up (as imported)"
        axes = [int(meta[k]) for k in keys]
        signs = [1 if int(meta.get(k + "Sign", 1)) >= 0 else -1 for k in keys]
        if sorted(axes) != [0, 1, 2]:
            return np.eye(3), "Y up (inconsistent axis metadata ignored)"
        m = np.zeros((3, 3))
        for row, (axis, sign) in enumerate(zip(axes, signs)):
            m[row, axis] = sign
        note = f"{'XYZ'[axes[1]]}{'+' if signs[1] > 0 else '-'} up (FBX axis metadata)"
        if np.linalg.det(m) < 0:  # a left-handed axis system: keep a proper rotation, mirror X
            m[0] *= -1
            note += ", left-handed, mirrored in X"
        return m, note

    @staticmethod
    def _vec3(ptr: Any, n: int) -> np.ndarray:
        flat = ctypes.cast(ptr, ctypes.POINTER(ctypes.c_float))
        return np.ctypeslib.as_array(flat, shape=(n * 3,)).reshape(n, 3).astype(np.float64)

    def _triangles(self, mesh: Any) -> np.ndarray:
        """The triangles of `mesh` (points and lines, which triangulation leaves, are skipped)."""
        tris = []
        for f in range(mesh.mNumFaces):
            face = mesh.mFaces[f]
            if face.mNumIndices == 3:
                ix = face.mIndices
                tris.append((ix[0], ix[1], ix[2]))
        return np.array(tris, dtype=np.int64).reshape(-1, 3)

    # -- top level -----------------------------------------------------------------

    def load(self, height: float) -> SkinnedMesh:
        scene = self.scene
        meta = self._metadata()
        self._nodes()
        meshes = [scene.mMeshes[m].contents for m in range(scene.mNumMeshes)]
        bones = [self._bones(mesh) for mesh in meshes]
        if not any(bones):
            raise InputError(
                f"{self.name} has no skin: sdfjoint needs a skinned mesh (a mesh with bones and vertex weights "
                "over a skeleton)"
            )

        # Links: the nodes named by bones, in depth-first order of the tree.
        by_name: dict[str, int] = {}
        for i, n in enumerate(self.node_names):
            by_name.setdefault(n, i)
        bone_nodes: set[int] = set()
        for m, mesh_bones in enumerate(bones):
            for bone in mesh_bones:
                bname = _string(bone.mName)
                if bname not in by_name:
                    raise self.fail(f"bone '{bname}' of mesh {m} has no node of that name in the node tree")
                bone_nodes.add(by_name[bname])
        link_node = sorted(bone_nodes)
        link_of_node = {n: l for l, n in enumerate(link_node)}
        n_links = len(link_node)

        link_parent = np.array(
            [nearest_link(self.node_parent[n], self.node_parent, link_of_node) for n in link_node], dtype=np.int64
        )
        link_names = [self.node_names[n] for n in link_node]
        axis, axis_note = self._axis_matrix(meta)

        parts: list[Part] = []
        left_out: list[LeftOut] = []
        labels: set[str] = set()
        used: set[int] = set()
        for node, mesh_list in enumerate(self.node_meshes):
            node_name = self.node_names[node]
            owner = nearest_link(node, self.node_parent, link_of_node)
            world = self.node_world[node]
            for m in mesh_list:
                if not 0 <= m < len(meshes):
                    raise self.fail(f"node '{node_name}' refers to mesh {m}, but the file has {len(meshes)}")
                used.add(m)
                mesh = meshes[m]
                mesh_name = _string(mesh.mName) or f"mesh{m}"
                label = f"{node_name}:{mesh_name}" if mesh_name != node_name else mesh_name
                base, k = label, 2
                while label in labels:
                    label, k = f"{base}#{k}", k + 1
                if not bones[m] and owner < 0:
                    left_out.append(LeftOut(label, "mesh has no bones and is not under a bone node"))
                    continue
                part = self._part(mesh, bones[m], world, owner, link_of_node, by_name, n_links, label)
                if part is None:
                    left_out.append(LeftOut(label, "mesh has no triangles (points or lines only)"))
                    continue
                part.positions = part.positions @ axis.T
                labels.add(label)
                parts.append(part)
        for m, mesh in enumerate(meshes):
            if m not in used:
                left_out.append(LeftOut(_string(mesh.mName) or f"mesh{m}", "mesh is not used by any node"))
        if not parts:
            raise self.fail("no mesh has bones or hangs under a bone node, so there is no character to load")

        mesh = self.skinned_mesh(
            parts, left_out, height, link_names=link_names, link_parent=link_parent, link_node=link_node,
            source=self.source, meshes=len(meshes), skins=sum(1 for b in bones if b),
            found_first={"format": meta.get("SourceAsset_Format", Path(self.source).suffix.lstrip(".").lower())},
            found_last={"up_axis": axis_note},
        )
        if "UnitScaleFactor" in meta:
            factor = float(meta["UnitScaleFactor"])
            mesh.info["unit_scale_factor"] = factor
            mesh.info["declared_mm_per_unit"] = 10.0 * factor
        log.debug("loaded %s: %s", self.name, mesh.info)
        return mesh

    def _part(
        self, mesh: Any, mesh_bones: list[Any], world: np.ndarray, owner: int, link_of_node: dict[int, int],
        by_name: dict[str, int], n_links: int, label: str,
    ) -> Part | None:
        n = int(mesh.mNumVertices)
        if n == 0 or not mesh.mVertices:
            return None
        triangles = self._triangles(mesh)
        if len(triangles) == 0:
            return None
        if triangles.max() >= n:
            raise self.fail(f"mesh '{label}' has a vertex index {int(triangles.max())} out of range for {n} vertices")
        subject = f"mesh '{label}'"
        positions = self._vec3(mesh.mVertices, n)
        self.check_positions(positions, subject)
        self.check_weight_memory(n, n_links, subject)
        if not mesh_bones:
            return rigid_part(label, positions, triangles, world, owner, n_links)
        weights = np.zeros((n, n_links))
        vw = np.dtype([("v", "<u4"), ("w", "<f4")])
        for bone in mesh_bones:
            k = int(bone.mNumWeights)
            if k == 0:
                continue
            link = link_of_node[by_name[_string(bone.mName)]]
            buf = ctypes.cast(bone.mWeights, ctypes.POINTER(ctypes.c_uint8 * (k * vw.itemsize))).contents
            pairs = np.frombuffer(bytes(buf), dtype=vw)
            if pairs["v"].max() >= n:
                raise self.fail(f"bone '{_string(bone.mName)}' weights vertex {int(pairs['v'].max())} of mesh "
                                f"'{label}', which has {n}")
            w = self.checked_weights(pairs["w"].astype(np.float64), subject)
            np.add.at(weights[:, link], pairs["v"].astype(np.int64), w)
        if owner >= 0:  # unweighted vertices of a mesh under a bone follow that bone
            weights[weights.sum(axis=1) <= 0, owner] = 1.0
        weights = self.normalised_weights(weights, subject)
        influences = int(np.count_nonzero(weights, axis=1).max())
        return Part(label, placed(positions, world), triangles, weights, True, influences)
