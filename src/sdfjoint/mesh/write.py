"""Print mesh files: binary STL, 3MF (one object per printed part) and binary PLY, in mm.

:func:`write_mesh` picks the format by suffix and writes through a temporary
file moved into place, so an interrupted write never leaves a half-written
output. The mesh is a :class:`sdfjoint.mesh.extract.PrintMesh` (its vertices,
faces and, for 3MF, its :meth:`~sdfjoint.mesh.extract.PrintMesh.solids`); this
module does not import it, since extract imports the writers for its callers.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from ..io.atomic import atomic_path

__all__ = ["write_mesh", "MESH_SUFFIXES"]

#: Output formats understood by :func:`write_mesh`, by file suffix.
MESH_SUFFIXES = (".stl", ".3mf", ".ply")


def _write_stl(mesh, fh, name: str, block: int = 1 << 20) -> None:
    """Binary STL, written in blocks of faces so that memory stays small."""
    # must not start with "solid" (readers would take it for ASCII STL)
    header = f"binary STL, {name}, units mm".encode("ascii", "replace")[:80].ljust(80, b" ")
    fh.write(header + np.uint32(len(mesh.faces)).tobytes())
    rec_t = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    for s in range(0, len(mesh.faces), block):
        t = mesh.vertices[mesh.faces[s:s + block]]
        nrm = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        ln = np.linalg.norm(nrm, axis=1)
        nrm = np.divide(nrm, ln[:, None], out=np.zeros_like(nrm), where=ln[:, None] > 0)
        rec = np.zeros(len(t), dtype=rec_t)
        rec["n"] = nrm
        rec["v"] = t
        fh.write(rec.tobytes())


_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    "</Types>\n"
)
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
    "</Relationships>\n"
)


def _rows(fmt: str, arr: np.ndarray, block: int = 65536):
    """Yield ``fmt`` applied to every row of ``arr``, in encoded blocks."""
    for s in range(0, len(arr), block):
        a = arr[s:s + block]
        yield ((fmt * len(a)) % tuple(a.ravel().tolist())).encode("ascii")


def _write_3mf(mesh, fh, name: str) -> None:
    """3MF core package: one mesh object per printed part (:meth:`PrintMesh.solids`)."""
    import zipfile  # only 3MF needs these (xml.sax.saxutils imports urllib, http and email)
    from xml.sax.saxutils import escape, quoteattr

    parts = mesh.solids() if len(mesh.faces) else [mesh]
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        z.writestr("[Content_Types].xml", _CONTENT_TYPES)
        z.writestr("_rels/.rels", _RELS)
        with z.open("3D/3dmodel.model", "w", force_zip64=True) as m:
            m.write(
                (
                    '<?xml version="1.0" encoding="UTF-8"?>\n'
                    '<model unit="millimeter" xml:lang="en-US" '
                    'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
                    f'<metadata name="Title">{escape(name)}</metadata>\n'
                    '<metadata name="Application">sdfjoint</metadata>\n'
                    "<resources>\n"
                ).encode("utf-8")
            )
            for k, part in enumerate(parts, start=1):
                label = name if len(parts) == 1 else f"{name} part {k}"
                m.write(f'<object id="{k}" type="model" name={quoteattr(label)}>\n'
                        "<mesh>\n<vertices>\n".encode("utf-8"))
                for b in _rows('<vertex x="%.6f" y="%.6f" z="%.6f"/>\n', part.vertices):
                    m.write(b)
                m.write(b"</vertices>\n<triangles>\n")
                for b in _rows('<triangle v1="%d" v2="%d" v3="%d"/>\n', part.faces):
                    m.write(b)
                m.write(b"</triangles>\n</mesh>\n</object>\n")
            m.write(b"</resources>\n<build>\n")
            for k in range(1, len(parts) + 1):
                m.write(f'<item objectid="{k}"/>\n'.encode("ascii"))
            m.write(b"</build>\n</model>\n")


def _write_ply(mesh, fh, name: str) -> None:
    """Binary little-endian PLY: float32 vertices (mm), int32 triangles."""
    head = ("ply\nformat binary_little_endian 1.0\n"
            f"comment {name.replace(chr(10), ' ')}, units mm\n"
            f"element vertex {len(mesh.vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    fh.write(head.encode("ascii", "replace"))
    fh.write(np.ascontiguousarray(mesh.vertices, dtype="<f4").tobytes())
    rec_t = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
    for s in range(0, len(mesh.faces), 1 << 20):
        f = mesh.faces[s:s + (1 << 20)]
        rec = np.empty(len(f), dtype=rec_t)
        rec["n"] = 3
        rec["v"] = f
        fh.write(rec.tobytes())


def write_mesh(mesh, path, *, name: str = "sdfjoint", fmt: str | None = None) -> None:
    """Write a print mesh as binary STL (``.stl``), 3MF (``.3mf``) or binary PLY (``.ply``), millimetres.

    3MF gets one object per printed part (outer shell with its cavities, see
    :meth:`PrintMesh.solids`), deflate-compressed; STL and PLY have no objects
    and hold all triangles.

    The file is written to a temporary file in the same folder and moved into
    place with :func:`os.replace`, so an interrupted write never leaves a
    half-written output.

    Parameters
    ----------
    mesh : PrintMesh
    path : str or os.PathLike
        Output file; the suffix (case-insensitive) picks the format unless ``fmt`` does.
    name : str, optional
        Object name stored in the file.
    fmt : {"stl", "3mf", "ply"}, optional
        The format, whatever the suffix.

    Raises
    ------
    SettingsError
        Unknown suffix, or the folder does not exist.
    """
    p = Path(path)
    suffix = ("." + fmt.lower()) if fmt else p.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise SettingsError(
            f"cannot write '{p.name}': unknown mesh format '{p.suffix}' "
            f"(use {' or '.join(MESH_SUFFIXES)})"
        )
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise SettingsError(f"cannot write '{p}': folder '{folder}' does not exist")
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        if suffix == ".stl":
            _write_stl(mesh, fh, name)
        elif suffix == ".ply":
            _write_ply(mesh, fh, name)
        else:
            _write_3mf(mesh, fh, name)
        fh.flush()
        os.fsync(fh.fileno())
