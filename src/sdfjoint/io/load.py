"""Load a skinned character into the print frame (§3.1): the entry point, by file type.

:func:`load_skinned` reads glTF 2.0 (``.glb``/``.gltf``, and any suffix not
read by assimp) itself and FBX, COLLADA, ... through assimp
(:func:`sdfjoint.io.assimp.load_assimp`).  The glTF reader is split by what it
reads: the container, buffers and URIs (:mod:`.gltf`), the JSON types
(:mod:`.schema`), accessors and Draco (:mod:`.accessors`), the node tree and
skins (:mod:`.scene`), which primitives make the character (:mod:`.character`);
both readers end in :mod:`.assemble` (frame, weld of :mod:`.weld`, scale).

Everything the file says is checked before it is used: an accessor's declared
size against the bytes present, every index against what it indexes, values for
NaN.  Problems raise :class:`~sdfjoint.errors.InputError` with one line.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..tolerances import defaults
from .assemble import check_height
from .assimp import load_assimp
from .character import GltfCharacter
from .gltf import read_document
from .skinned import SkinnedMesh

__all__ = ["ASSIMP_SUFFIXES", "load_skinned"]

#: Suffixes read through assimp (:func:`sdfjoint.io.assimp.load_assimp`); any other suffix is read as glTF.
ASSIMP_SUFFIXES = (
    ".fbx", ".dae", ".obj", ".x", ".3ds", ".blend", ".ply", ".ms3d", ".b3d", ".smd", ".md5mesh", ".ase", ".lwo",
    ".lws", ".irr", ".ogex", ".iqm", ".3mf", ".ac", ".assbin",
)


def load_skinned(path: str | os.PathLike, *, height: float = defaults.height) -> SkinnedMesh:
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
    height = check_height(height)
    path = Path(path)
    if path.suffix.lower() in ASSIMP_SUFFIXES:
        return load_assimp(path, height=height)
    # Any other suffix is read as glTF (a glTF file may be named anything); a file
    # that is not glTF then fails with "NAME is not a glTF 2.0 file".
    return GltfCharacter(read_document(path)).load(height)
