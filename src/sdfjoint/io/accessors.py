"""Accessors: the typed arrays of a glTF file, and a primitive's geometry read from them or from Draco (§3.1).

:meth:`Accessors.read_accessor` reads an accessor (strided, sparse, or zeros
with no buffer view) after checking its declared size against the bytes of
its buffer view; :meth:`Accessors.geometry` reads a primitive's positions,
triangles and JOINTS_n/WEIGHTS_n, decoding KHR_draco_mesh_compression with
DracoPy when the primitive is compressed (or falling back to the
uncompressed accessors when DracoPy is missing and the file has them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import MissingDependencyError
from .gltf import Container

__all__ = ["Accessors", "FAN", "MODE_NAMES", "STRIP", "TRIANGLES"]

#: glTF component types and their (little-endian) dtypes; elements per accessor type.
_COMPONENTS: dict[int, np.dtype] = {
    5120: np.dtype("<i1"),
    5121: np.dtype("<u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
_N_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

#: Largest accessor sdfjoint will allocate without a buffer view behind it (bytes).
_MAX_VIRTUAL_BYTES = 1 << 31

#: Primitive modes with a surface, and the names of those without one.
TRIANGLES, STRIP, FAN = 4, 5, 6
MODE_NAMES = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}


class Accessors(Container):
    """Typed reads of a document's accessors and primitives, sizes checked before reading."""

    # -- accessors -------------------------------------------------------------

    def _strided(
        self, v: int, byte_offset: Any, count: int, dtype: np.dtype, ncomp: int, what: str, *, packed: bool
    ) -> np.ndarray:
        """Read `count` elements of `ncomp` x `dtype` from buffer view `v`, sizes checked first."""
        v = self.index(v, len(self.views), what)
        data, view_offset, view_length, stride = self.view(v, what)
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

    # -- primitives ------------------------------------------------------------

    @staticmethod
    def attribute(prim: Any, semantic: str) -> Any:
        return getattr(prim.attributes, semantic, None) if prim.attributes is not None else None

    def geometry(self, prim: Any, mode: int, what: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Positions (n, 3) float64, triangles (m, 3) int64 and skin attributes of a primitive."""
        semantics = self._skin_semantics(prim)
        draco = (prim.extensions or {}).get("KHR_draco_mesh_compression")
        if draco is not None and (self._draco_available() or not self._has_fallback(prim, semantics)):
            positions, indices, attrs = self._decode_draco(prim, draco, semantics, what)
        else:
            pos_index = self.attribute(prim, "POSITION")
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
                idx = self.index(self.attribute(prim, sem), len(self.accessors), f"{sem} of {what}")
                attrs[sem] = self._read_skin_attribute(idx, sem, f"{sem} of {what}")
        self.check_positions(positions, what)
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
        while self.attribute(prim, f"JOINTS_{s}") is not None and self.attribute(prim, f"WEIGHTS_{s}") is not None:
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
        if mode == TRIANGLES:
            if len(idx) % 3:
                raise self.fail(f"{what} has {len(idx)} indices, not a multiple of 3")
            return idx.reshape(-1, 3)
        n = len(idx) - 2
        if n <= 0:
            return np.zeros((0, 3), dtype=np.int64)
        i = np.arange(n)
        if mode == STRIP:  # glTF: {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
            odd = i % 2
            return np.stack([idx[i], idx[i + 1 + odd], idx[i + 2 - odd]], axis=1)
        return np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0])], axis=1)  # fan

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
            a = self.attribute(prim, sem)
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
            a = self.index(self.attribute(prim, sem), len(self.accessors), f"{sem} of {what}")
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

