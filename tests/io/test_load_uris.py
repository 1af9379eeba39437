"""External URIs and declared sizes in glTF: what is read, what is refused.

Buffers (and images, which are never read) may be embedded ``data:`` URIs or
relative URIs inside the folder of the glTF file; everything else is refused
with a one-line :class:`InputError`, and sizes the file declares are checked
against the bytes present before anything is allocated.
"""

from __future__ import annotations

import base64
import json
import os
from pathlib import Path

import numpy as np
import pytest

from sdfjoint import synthetic
from sdfjoint.errors import InputError
from sdfjoint.io.load import load_skinned

from fixtures.badfiles import write_bad_gltf

SMALL = dict(n_links=2, segments=8, rings_per_link=2)


def _external(folder: Path) -> tuple[Path, dict]:
    """A .gltf with its buffer in a side-by-side .bin, and its JSON."""
    folder.mkdir(parents=True, exist_ok=True)
    path = synthetic.skinned_cylinder(folder / "model.gltf", buffer="external", **SMALL)
    return path, json.loads(path.read_text())


def _write(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc))
    return path


def _refused(path: Path, *words: str) -> str:
    with pytest.raises(InputError) as info:
        load_skinned(path)
    message = str(info.value)
    assert "\n" not in message
    for w in words:
        assert w in message, message
    return message


def test_side_by_side_and_subfolder_buffers_are_read(tmp_path):
    path, doc = _external(tmp_path / "m")
    ref = load_skinned(path)
    sub = tmp_path / "m" / "data dir"
    sub.mkdir()
    (tmp_path / "m" / "model.bin").rename(sub / "model.bin")
    doc["buffers"][0]["uri"] = "data%20dir/./model.bin"  # percent-encoded, with a harmless ./
    mesh = load_skinned(_write(path, doc))
    np.testing.assert_array_equal(mesh.vertices, ref.vertices)
    doc["buffers"][0]["uri"] = "data%20dir/../data%20dir/model.bin"  # leaves and re-enters the folder tree
    assert len(load_skinned(_write(path, doc)).vertices) == len(ref.vertices)


@pytest.mark.parametrize("uri", ["../model.bin", "%2E%2E/model.bin", "sub/../../model.bin", "./../model.bin"])
def test_uri_leaving_the_folder_is_refused(tmp_path, uri):
    path, doc = _external(tmp_path / "outer" / "inner")
    (tmp_path / "outer" / "inner" / "model.bin").rename(tmp_path / "outer" / "model.bin")  # exists outside
    (tmp_path / "outer" / "inner" / "sub").mkdir()
    doc["buffers"][0]["uri"] = uri
    _refused(_write(path, doc), "buffer 0", "outside the folder of model.gltf")


def test_absolute_path_is_refused(tmp_path):
    path, doc = _external(tmp_path / "m")
    doc["buffers"][0]["uri"] = str((tmp_path / "m" / "model.bin").resolve())
    _refused(_write(path, doc), "buffer 0", "absolute path")
    doc["buffers"][0]["uri"] = "%2F" + str((tmp_path / "m" / "model.bin").resolve()).lstrip("/")
    _refused(_write(path, doc), "absolute path")


@pytest.mark.parametrize(
    "uri, scheme",
    [
        ("file:///etc/passwd", "file:"),
        ("http://example.com/model.bin", "http:"),
        ("https://example.com/model.bin", "https:"),
        ("ftp://example.com/model.bin", "ftp:"),
        ("C:/models/model.bin", None),
        ("c:model.bin", None),
        ("//server/share/model.bin", None),
    ],
)
def test_other_schemes_are_refused(tmp_path, uri, scheme):
    path, doc = _external(tmp_path / "m")
    doc["buffers"][0]["uri"] = uri
    message = _refused(_write(path, doc), "buffer 0")
    if scheme:
        assert f"{scheme} scheme is not read" in message.lower()
    else:
        assert "absolute path" in message


def test_symlink_escaping_the_folder_is_refused(tmp_path):
    path, doc = _external(tmp_path / "m")
    outside = tmp_path / "elsewhere.bin"
    (tmp_path / "m" / "model.bin").rename(outside)
    try:
        (tmp_path / "m" / "model.bin").symlink_to(outside)
    except (OSError, NotImplementedError):
        pytest.skip("symbolic links are not available here")
    _refused(path, "buffer 0", "links to", "outside the folder")
    # A link that stays inside the folder is fine.
    (tmp_path / "m" / "model.bin").unlink()
    outside.rename(tmp_path / "m" / "real.bin")
    (tmp_path / "m" / "model.bin").symlink_to("real.bin")
    assert load_skinned(path).n_links == 2


@pytest.mark.parametrize(
    "uri, words",
    [
        ("../texture.png", "outside the folder"),
        ("/textures/texture.png", "absolute path"),
        ("https://example.com/texture.png", "https: scheme"),
    ],
)
def test_image_uris_obey_the_same_rules(tmp_path, uri, words):
    path, doc = _external(tmp_path / "m")
    doc["images"] = [{"uri": "texture.png"}, {"uri": "data:image/png;base64,AAAA"}]
    assert load_skinned(_write(path, doc)).n_links == 2  # images are never read, even when missing
    doc["images"].append({"uri": uri})
    _refused(_write(path, doc), "image 2", words)


def test_external_buffer_shorter_than_declared_is_refused_before_reading(tmp_path):
    path, doc = _external(tmp_path / "m")
    size = (tmp_path / "m" / "model.bin").stat().st_size
    doc["buffers"][0]["byteLength"] = 1 << 40  # a terabyte: must not be read or allocated
    _refused(_write(path, doc), "buffer 0 declares 1099511627776 bytes", f"has only {size}")


def test_data_uri_shorter_than_declared_is_refused_before_decoding(tmp_path):
    path = synthetic.skinned_cylinder(tmp_path / "model.gltf", **SMALL)
    doc = json.loads(path.read_text())
    assert doc["buffers"][0]["uri"].startswith("data:")
    doc["buffers"][0]["byteLength"] = 1 << 40
    _refused(_write(path, doc), "buffer 0 declares 1099511627776 bytes", "data URI holds at most")
    # One byte more than the payload decodes to is caught as well.
    payload = doc["buffers"][0]["uri"].partition(",")[2]
    doc["buffers"][0]["byteLength"] = len(base64.b64decode(payload)) + 1
    _refused(_write(path, doc), "buffer 0 declares")


def test_glb_chunk_shorter_than_declared_buffer_is_refused(tmp_path):
    path = write_bad_gltf(tmp_path / "bad.glb", "lying_buffer")
    _refused(path, "buffer 0 declares", "only")


def test_lying_accessor_count_is_refused_before_allocation(tmp_path):
    path, doc = _external(tmp_path / "m")
    pos = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    doc["accessors"][pos]["count"] = 2_000_000_000
    _refused(_write(path, doc), f"accessor {pos}", "declares 2000000000 elements")


def test_lying_buffer_view_is_refused(tmp_path):
    path, doc = _external(tmp_path / "m")
    doc["bufferViews"][0]["byteLength"] = 1 << 40
    _refused(_write(path, doc), "buffer view 0", "spans bytes")


def test_missing_external_buffer_names_the_uri(tmp_path):
    path, doc = _external(tmp_path / "m")
    os.remove(tmp_path / "m" / "model.bin")
    _refused(path, "buffer 0 refers to 'model.bin'", "cannot be read")
