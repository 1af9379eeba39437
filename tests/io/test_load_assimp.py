"""FBX and COLLADA input through assimp: round trips of generated glTF characters.

Fixtures are skinned glTF files from :mod:`sdfjoint.synthetic` converted with
the ``assimp export`` command-line tool (Debian ``assimp-utils``); the tests
skip when the tool or pyassimp (``python3-pyassimp``) is missing.

assimp 5.2.5 (Debian 12) writes binary FBX that its own importer rejects
("FBX-Tokenize ... block offset is out of range"), so the round trips use ASCII
FBX (``-ffbxa``); the binary export is tried too and skipped when assimp
itself cannot read it back.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sdfjoint import synthetic
from sdfjoint.errors import InputError, MissingDependencyError
from sdfjoint.io.load import load_skinned
from sdfjoint.rig.segment import segment

from fixtures.badfiles import write_bad_gltf


def _need_assimp() -> str:
    tool = shutil.which("assimp")
    if tool is None:
        pytest.skip("the assimp command-line tool is not installed (apt-get install assimp-utils)")
    try:
        from sdfjoint.io.assimp import _library

        _library()
    except MissingDependencyError as exc:
        pytest.skip(f"pyassimp is not usable: {exc}")
    return tool


def _export(src: Path, dst: Path, fmt: str | None = None) -> Path:
    tool = _need_assimp()
    cmd = [tool, "export", str(src), str(dst)] + ([f"-f{fmt}"] if fmt else [])
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if done.returncode != 0 or not dst.is_file():
        pytest.fail(f"assimp export failed ({done.returncode}): {done.stdout[-500:]} {done.stderr[-500:]}")
    return dst


def _assimp_reads(path: Path) -> bool:
    done = subprocess.run([_need_assimp(), "info", str(path)], capture_output=True, text=True, timeout=120)
    return done.returncode == 0


@pytest.fixture(scope="module")
def cylinder_files(tmp_path_factory) -> dict[str, Path]:
    _need_assimp()
    folder = tmp_path_factory.mktemp("assimp")
    glb = synthetic.skinned_cylinder(folder / "cyl.glb")
    return {
        "glb": glb,
        "fbx": _export(glb, folder / "cyl.fbx", "fbxa"),
        "dae": _export(glb, folder / "cyl.dae"),
    }


def _check_frame(mesh, height: float) -> None:
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert lo[2] == 0.0
    assert hi[2] == pytest.approx(height, rel=1e-9)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9 * height)
    assert mesh.weights.dtype == np.float32 and mesh.weights.shape == (len(mesh.vertices), mesh.n_links)
    assert np.all(mesh.weights >= 0)
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-5)
    assert np.array_equal(np.unique(mesh.faces), np.arange(len(mesh.vertices)))


@pytest.mark.parametrize("fmt", ["fbx", "dae"])
def test_round_trip_matches_gltf(cylinder_files, fmt):
    ref = load_skinned(cylinder_files["glb"])
    mesh = load_skinned(cylinder_files[fmt], height=120.0)  # dispatched by suffix to load_assimp
    assert mesh.source == str(cylinder_files[fmt])
    assert mesh.link_names == ref.link_names
    assert np.array_equal(mesh.link_parent, ref.link_parent)
    assert len(mesh.vertices) == len(ref.vertices)
    assert len(mesh.faces) == len(ref.faces)
    assert mesh.left_out == []
    _check_frame(mesh, 120.0)
    # The cylinder runs along glTF +Y, so along print Z: its radius is the x/y half-extent.
    ext = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    ref_ext = ref.vertices.max(axis=0) - ref.vertices.min(axis=0)
    np.testing.assert_allclose(ext, ref_ext * 120.0 / 150.0, rtol=1e-5)

    seg, ref_seg = segment(mesh), segment(ref)
    assert len(seg.kept) == len(ref_seg.kept) == 2
    scale = 150.0 / 120.0
    got = sorted((t.parent, t.child, tuple(t.center * scale)) for t in seg.kept)
    want = sorted((t.parent, t.child, tuple(t.center)) for t in ref_seg.kept)
    for (gp, gc, g), (wp, wc, w) in zip(got, want):
        assert (gp, gc) == (wp, wc)
        np.testing.assert_allclose(g, w, atol=0.2)


def test_fbx_units_are_reported(cylinder_files):
    mesh = load_skinned(cylinder_files["fbx"])
    assert mesh.info["unit_scale_factor"] == pytest.approx(1.0)
    assert mesh.info["declared_mm_per_unit"] == pytest.approx(10.0)
    assert mesh.info["format"] == "fbx"
    assert mesh.info["skins"] == 1 and mesh.info["links"] == 3


def test_binary_fbx_round_trip(tmp_path, cylinder_files):
    fbx = _export(cylinder_files["glb"], tmp_path / "cyl.fbx")
    if not _assimp_reads(fbx):
        pytest.skip("this assimp cannot read back its own binary FBX export (known assimp 5.2 bug)")
    ref = load_skinned(cylinder_files["glb"])
    mesh = load_skinned(fbx)
    assert mesh.link_names == ref.link_names and len(mesh.vertices) == len(ref.vertices)


@pytest.mark.parametrize("fmt", ["fbxa", "collada"])
def test_rigid_piece_and_pedestal(tmp_path, fmt):
    glb = synthetic.skinned_cylinder(tmp_path / "rig.glb", rigid_under=1, outside_mesh=True)
    ref = load_skinned(glb)
    out = _export(glb, tmp_path / ("rig.fbx" if fmt == "fbxa" else "rig.dae"), fmt)
    mesh = load_skinned(out)
    assert mesh.link_names == ref.link_names
    assert len(mesh.vertices) == len(ref.vertices)
    assert mesh.info["rigid_primitives"] == 1 and mesh.info["skinned_primitives"] == 1
    assert len(mesh.left_out) == 1 and "Pedestal" in mesh.left_out[0].name
    _check_frame(mesh, 150.0)
    # The rigid box belongs wholly to link 1, as in the glTF loader.
    rigid = [i for i, p in enumerate(mesh.pieces) if "Rigid" in p]
    assert len(rigid) == 1
    w = mesh.weights[mesh.piece == rigid[0]]
    assert np.all(w[:, 1] == 1.0)
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0)[[0, -1]], np.sort(ref.vertices, axis=0)[[0, -1]],
                               atol=1e-6 * 150)


def test_no_skin_is_input_error(tmp_path):
    glb = write_bad_gltf(tmp_path / "noskin.glb", "no_skin")
    out = _export(glb, tmp_path / "noskin.dae")
    with pytest.raises(InputError, match="has no skin: sdfjoint needs a skinned mesh"):
        load_skinned(out)


def test_truncated_fbx_is_input_error(tmp_path, cylinder_files):
    whole = cylinder_files["fbx"].read_bytes()
    bad = tmp_path / "cut.fbx"
    bad.write_bytes(whole[: len(whole) // 3])
    with pytest.raises(InputError, match=r"^cut\.fbx cannot be read by assimp: .+") as info:
        load_skinned(bad)
    assert "\n" not in str(info.value)
    binary = _export(cylinder_files["glb"], tmp_path / "whole.fbx")
    cut = tmp_path / "cutbin.fbx"
    cut.write_bytes(binary.read_bytes()[:5000])
    with pytest.raises(InputError, match=r"^cutbin\.fbx cannot be read by assimp"):
        load_skinned(cut)


def test_text_file_named_fbx_is_input_error(tmp_path):
    _need_assimp()
    bad = tmp_path / "notes.fbx"
    bad.write_text("these are my notes, not a model\n")
    with pytest.raises(InputError) as info:
        load_skinned(bad)
    assert str(info.value).startswith("notes.fbx") and "\n" not in str(info.value)
    empty = tmp_path / "empty.dae"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match=r"^empty\.dae"):
        load_skinned(empty)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_skinned(tmp_path / "nothing.fbx")
    folder = tmp_path / "model.fbx"
    folder.mkdir()
    with pytest.raises(InputError, match="directory"):
        load_skinned(folder)


def test_missing_pyassimp_is_missing_dependency(tmp_path, monkeypatch, cylinder_files):
    import builtins

    import sdfjoint.io.assimp as la

    real_import = builtins.__import__

    def no_pyassimp(name, *args, **kwargs):
        if name == "pyassimp" or name.startswith("pyassimp."):
            raise ImportError("No module named 'pyassimp'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(la, "_LIB", None)
    monkeypatch.setattr(builtins, "__import__", no_pyassimp)
    with pytest.raises(MissingDependencyError, match="apt-get install python3-pyassimp"):
        la.load_assimp(cylinder_files["dae"])
