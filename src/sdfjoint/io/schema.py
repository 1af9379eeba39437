"""Check the types of the glTF JSON properties the loader reads, before anything uses them (§3.1).

A hand-written subset of the glTF 2.0 schema: only the properties that the
rest pose is built from (scenes, nodes, meshes, skins, accessors, buffer views,
buffers).  :func:`structure_problem` names the first property of a type
sdfjoint cannot use; values (indices in range, sizes against bytes present)
are checked later, where they are used.
"""

from __future__ import annotations

import json
from typing import Any, Iterator

__all__ = ["is_int", "structure_problem"]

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


def is_int(v: Any) -> bool:
    """Whether `v` is a JSON integer (``True``/``False`` are not)."""
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _first_problem(checks: Iterator[tuple[Any, Any, str]]) -> str | None:
    """The first problem :func:`_field_problem` finds among ``(value, spec, where)`` triples."""
    for value, spec, where in checks:
        found = _field_problem(value, spec, where)
        if found:
            return found
    return None


def _field_problem(value: Any, spec: Any, where: str) -> str | None:
    if isinstance(spec, dict):
        if not isinstance(value, dict):
            return f"{where} is not an object"
        return _first_problem(
            (value[key], sub, f"{where}.{key}") for key, sub in spec.items() if key in value and value[key] is not None
        )
    if isinstance(spec, list):
        if not isinstance(value, list):
            return f"{where} is not a list"
        return _first_problem((item, spec[0], f"{where}[{i}]") for i, item in enumerate(value))
    if isinstance(spec, tuple):
        if not isinstance(value, list):
            return f"{where} is not a list"
        if spec[0] == "ints" and not all(is_int(v) for v in value):
            return f"{where} must hold integers"
        if spec[0] == "nums" and (len(value) != spec[1] or not all(_is_num(v) for v in value)):
            return f"{where} must hold {spec[1]} numbers"
        return None
    ok = {"int": is_int, "num": _is_num, "str": lambda v: isinstance(v, str),
          "bool": lambda v: isinstance(v, bool), "dict": lambda v: isinstance(v, dict)}[spec]
    return None if ok(value) else f"{where} is {json.dumps(value)[:40]}, not {'an' if spec == 'int' else 'a'} {spec}"


def structure_problem(raw: dict) -> str | None:
    """First JSON property of a type sdfjoint cannot use, as ``"nodes[3].mesh is ..."``."""
    if "scene" in raw and raw["scene"] is not None and not is_int(raw["scene"]):
        return "scene is not an integer"
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in raw and not (isinstance(raw[key], list) and all(isinstance(v, str) for v in raw[key])):
            return f"{key} is not a list of names"
    found = _first_problem(
        (raw[array], [spec], array) for array, spec in _SCHEMA.items() if array in raw and raw[array] is not None
    )
    if found:
        return found
    for m, mesh in enumerate(raw.get("meshes") or []):
        for k, prim in enumerate(mesh.get("primitives") or []):
            for sem, value in (prim.get("attributes") or {}).items():
                if not is_int(value):
                    return f"meshes[{m}].primitives[{k}].attributes.{sem} is not an integer"
    return None
