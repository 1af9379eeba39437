"""The loader's pygltflib model of a glTF file (§3.1).

:func:`sdfjoint.io.load._read_document` builds the pygltflib dataclasses of the
parts it reads (scenes, nodes, meshes, skins, accessors, buffer views, buffers)
straight from the parsed JSON instead of through ``GLTF2.from_json``.  These
tests check that the model is the one ``from_json`` gives, and that properties
the loader never reads (materials, extras, accessor bounds, ...) neither change
nor block the loaded character.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pygltflib
import pytest

from sdfjoint import synthetic
from sdfjoint.errors import InputError
from sdfjoint.io.gltf import read_document as _read_document
from sdfjoint.io.load import load_skinned

SMALL = dict(n_links=3, segments=8, rings_per_link=2)
#: The GLTF2 properties the loader reads.
READ = ("scene", "scenes", "nodes", "meshes", "skins", "accessors", "bufferViews", "buffers",
        "extensionsUsed", "extensionsRequired")


def _plain(obj):
    """Dataclasses, pygltflib.Attributes and lists as plain dicts and lists."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, pygltflib.Attributes):
        return {k: _plain(v) for k, v in vars(obj).items()}
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    return obj


def _same_as_from_json(path):
    doc = _read_document(path)
    text = json.dumps({k: v for k, v in doc.raw.items() if k != "animations"})
    reference = pygltflib.GLTF2.from_json(text)
    for name in READ:
        assert _plain(getattr(doc.gltf, name)) == _plain(getattr(reference, name)), name
    primitives = [p for m in doc.gltf.meshes for p in m.primitives]
    assert primitives and all(isinstance(p.attributes, pygltflib.Attributes) for p in primitives)
    return doc


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(sparse=True, weight_sets=2, weights="uint8", rigid_under=1),
        dict(skins=2, outside_mesh=True, weights="uint16", buffer="external"),
        dict(draco=True),
    ],
    ids=["plain", "sparse-two-sets-rigid", "two-skins-external", "draco"],
)
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_model_is_what_from_json_gives(tmp_path, options, suffix):
    if options.get("draco"):
        pytest.importorskip("DracoPy")
    path = synthetic.skinned_cylinder(tmp_path / f"c{suffix}", **SMALL, **options)
    doc = _same_as_from_json(path)
    accessors = doc.gltf.accessors
    if options.get("sparse"):
        sparse = [a.sparse for a in accessors if a.sparse is not None]
        assert sparse and all(isinstance(s.indices, pygltflib.AccessorSparseIndices) for s in sparse)
        assert all(isinstance(s.values, pygltflib.AccessorSparseValues) for s in sparse)
    if options.get("weight_sets") == 2:
        assert any(getattr(p.attributes, "WEIGHTS_1", None) is not None for m in doc.gltf.meshes for p in m.primitives)
    if options.get("draco"):
        assert any("KHR_draco_mesh_compression" in (p.extensions or {}) for m in doc.gltf.meshes for p in m.primitives)


@pytest.mark.parametrize("model", ["Fox.glb", "RobotExpressive.glb"])
def test_model_of_real_characters_is_what_from_json_gives(shared_models, model):
    doc = _same_as_from_json(shared_models / model)
    assert len(doc.gltf.accessors) == len(doc.raw["accessors"])


def _edited(tmp_path, edit, name="edited.gltf"):
    """A small .gltf cylinder (embedded buffer) with its JSON changed by `edit`."""
    path = synthetic.skinned_cylinder(tmp_path / "clean.gltf", **SMALL, rigid_under=1)
    doc = json.loads(path.read_text())
    edit(doc)
    out = tmp_path / name
    out.write_text(json.dumps(doc))
    return path, out


def _unread_junk(doc):
    doc["materials"] = [{"pbrMetallicRoughness": 5, "name": True}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    doc["meshes"][0]["primitives"][0]["targets"] = 2
    doc["nodes"][0]["extras"] = "not an object"
    doc["nodes"][1]["camera"] = "VEC4"
    doc["accessors"][0]["min"] = {"x": 1}
    doc["accessors"][0]["max"] = 7
    doc["bufferViews"][0]["target"] = {"POSITION": 0}
    doc["skins"][0]["skeleton"] = {}
    doc["asset"]["extras"] = 10**400


def test_unread_properties_neither_change_nor_block_the_character(tmp_path):
    clean, junk = _edited(tmp_path, _unread_junk)
    a, b = load_skinned(clean), load_skinned(junk)
    for field in ("vertices", "faces", "weights", "piece", "link_parent", "link_node"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert getattr(a, field).dtype == getattr(b, field).dtype
    assert (a.pieces, a.link_names, a.mm_per_unit, a.left_out, a.info) == (
        b.pieces, b.link_names, b.mm_per_unit, b.left_out, b.info
    )


@pytest.mark.parametrize(
    "node, key, index", [(0, "translation", 1), (0, "scale", 2), (0, "rotation", 0), (1, "matrix", 5)]
)
def test_integer_beyond_the_float_range_in_a_node_transform(tmp_path, node, key, index):
    def edit(doc):
        assert key in doc["nodes"][node]
        doc["nodes"][node][key][index] = 10**400

    _, path = _edited(tmp_path, edit)
    message = rf"^edited\.gltf: the {key} of node {node} holds a number too large for a float$"
    with pytest.raises(InputError, match=message):
        load_skinned(path)
