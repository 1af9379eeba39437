"""The glTF 2.0 container: GLB chunks or JSON text, the pygltflib model, buffers and URIs (§3.1).

:func:`read_document` reads a ``.glb`` (its chunks checked strictly) or a
``.gltf`` file, checks the JSON's types (:mod:`.schema`) and builds the
pygltflib model of the parts the loader reads.  :class:`Container` gives the
loader the bytes behind the model: buffers (GLB binary chunk, base64 ``data:``
URIs, or files beside the input; a relative URI must stay inside the input's
folder) and buffer views, each checked against the bytes present before it is
read.  Problems raise :class:`~sdfjoint.errors.InputError` with one line.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
import urllib.parse
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .assemble import PartsReader
from .schema import structure_problem

__all__ = ["Container", "Document", "read_document"]

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

#: Extensions that may be required without changing how geometry is read.
_HARMLESS_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_")
_READABLE_EXTENSIONS = {"KHR_draco_mesh_compression", "KHR_mesh_quantization"}


@dataclass
class Document:
    """A parsed glTF file: the pygltflib model plus where its bytes come from."""

    path: Path
    name: str
    gltf: Any  # pygltflib.GLTF2
    raw: dict
    glb_bin: bytes | None


def read_document(path: Path) -> Document:
    """Read and check the glTF file at `path`: container, JSON, version and property types."""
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
    problem = structure_problem(raw)
    if problem:
        raise InputError(f"{name} is not a valid glTF 2.0 file: {problem}")

    try:
        gltf = _model(raw)
    except Exception as exc:  # a pygltflib constructor refusing what it is given
        raise InputError(f"{name} is not a valid glTF 2.0 file ({type(exc).__name__}: {exc})") from None
    return Document(path=path, name=name, gltf=gltf, raw=raw, glb_bin=glb_bin)


def _model(raw: dict) -> Any:
    """The pygltflib model (``GLTF2``) of the parts of `raw` the loader reads.

    That is the scenes, nodes, meshes, skins, accessors, buffer views and
    buffers: the rest pose of §3.1.  Materials, textures, images, cameras and
    animations are never read and stay out of the model (their JSON is still in
    ``Document.raw``).  The objects are built with the pygltflib dataclasses'
    own constructors from the parsed JSON, the way ``GLTF2.from_json`` builds
    them (a property absent from the JSON takes the class's default, unknown
    properties are dropped, primitive attributes become
    ``pygltflib.Attributes``) but without dataclasses_json's per-field type
    introspection, which is paid again for every accessor and buffer view of
    the file.  The values are the JSON's own (integers in a list of numbers
    stay integers; the loader reads such lists as float64), and
    :func:`.schema.structure_problem` has checked the type of every property read.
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


class Container(PartsReader):
    """The arrays of one document and the bytes behind them; every index and size is checked where it is used."""

    def __init__(self, doc: Document) -> None:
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

    # -- index checks ----------------------------------------------------------

    def index(self, value: Any, n: int, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < n:
            raise self.fail(f"{what} refers to index {value!r}, but the file has {n}")
        return int(value)

    def count(self, value: Any, what: str, *, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            raise self.fail(f"{what} is {value!r}, not an integer >= {minimum}")
        return int(value)

    # -- what the file requires and refers to ------------------------------------

    def check_extensions(self) -> None:
        """Refuse a required extension that changes how geometry is stored and is not read."""
        required = self.doc.raw.get("extensionsRequired") or []
        if not isinstance(required, list):
            raise self.fail("extensionsRequired is not a list")
        for ext in required:
            if ext in _READABLE_EXTENSIONS or str(ext).startswith(_HARMLESS_PREFIXES):
                continue
            raise self.fail(f"the file requires the glTF extension {ext}, which sdfjoint cannot read")

    def check_image_uris(self) -> None:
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

    # -- buffers and buffer views ----------------------------------------------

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
            raise self.fail(
                f"{what} refers to {uri!r}: the {parsed.scheme}: scheme is not read; only embedded (data:) or "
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

    def view(self, v: int, what: str) -> tuple[bytes, int, int, int | None]:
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
        """The bytes of buffer view `v`."""
        data, offset, length, _ = self.view(v, f"buffer view {v}")
        return data[offset : offset + length]
