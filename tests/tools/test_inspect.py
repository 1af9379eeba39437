"""``sdfjoint inspect``: summary of links and transitions, and the Fig. 4 style picture."""

import json

import numpy as np
import pytest

from sdfjoint.cli import main
from sdfjoint.tools.inspection import format_summary, inspect_character, inspect_mesh, render_segmentation
from sdfjoint.synthetic import skinned_cylinder, skinned_star

from fixtures.badfiles import write_bad_gltf

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory):
    return skinned_cylinder(tmp_path_factory.mktemp("cyl") / "cyl3.glb", n_links=3)


@pytest.fixture(scope="module")
def star(tmp_path_factory):
    return skinned_star(tmp_path_factory.mktemp("star") / "star.glb", arms=3, links_per_arm=2)


def _read_png(path):
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        return np.asarray(im.convert("RGB"))


def test_cylinder_summary(cylinder):
    s = inspect_character(cylinder)
    json.dumps(s)  # JSON-able
    links = s["links"]
    assert [l["name"] for l in links] == ["link0", "link1", "link2"]
    assert [l["parent"] for l in links] == [None, "link0", "link1"]
    assert s["roots"] == ["link0"] and s["branching"] == []
    assert s["found"]["skins"] == 1 and s["found"]["meshes"] == 1 and s["found"]["primitives"] == 1
    assert sum(l["vertices"] for l in links) == s["vertices"]
    assert all(l["vertices"] > 0 for l in links)
    assert s["mm_per_unit"] > 0
    assert s["left_out"] == []
    kept = [t for t in s["transitions"] if t["kept"]]
    assert len(kept) == 2 and s["counts"]["kept"] == 2
    assert {(t["parent"], t["child"]) for t in kept} == {("link0", "link1"), ("link1", "link2")}
    for t in kept:
        assert t["points"] >= 4 and t["source"] == "edges" and t["reason"] == ""
        assert abs(abs(t["normal"][2]) - 1.0) < 1e-3  # planes across the Z-up cylinder
        assert t["ratio"] is not None and t["ratio"] < 3.75
        assert t["rms_radius_mm"] > 0
    zs = sorted(t["center"][2] for t in kept)
    assert zs[0] < zs[1]
    text = format_summary(s)
    assert "link0 [" in text and "    link2 [" in text  # indented tree
    assert "2 kept" in text


def test_cylinder_png(cylinder, tmp_path):
    mesh, seg, _ = inspect_mesh(cylinder)
    out = render_segmentation(mesh, seg, tmp_path / "cyl.png", size=(800, 600))
    data = out.read_bytes()
    assert data[:8] == PNG_MAGIC
    img = _read_png(out)
    assert img.shape == (600, 800, 3)
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 20  # not blank
    # link colours cover a good part of the picture, not just a white page
    assert np.count_nonzero((img < 240).any(axis=2)) > 0.05 * img.shape[0] * img.shape[1]
    assert [p.name for p in tmp_path.iterdir()] == ["cyl.png"]  # no temporary file left


def test_star_summary_branches(star):
    s = inspect_character(star)
    by = {l["name"]: l for l in s["links"]}
    assert s["roots"] == ["hub"]
    assert s["branching"] == ["hub"]
    assert sorted(by["hub"]["children"]) == ["arm0_0", "arm1_0", "arm2_0"]
    for i in range(3):
        assert by[f"arm{i}_1"]["parent"] == f"arm{i}_0"
    kept = {(t["parent"], t["child"]) for t in s["transitions"] if t["kept"]}
    assert {("hub", f"arm{i}_0") for i in range(3)} <= kept
    text = format_summary(s)
    assert text.count("\n  hub [") == 1
    assert text.count("\n    arm") == 3 and text.count("\n      arm") == 3


def test_cli_inspect(cylinder, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main(["inspect", str(cylinder), "--json", "s.json"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "links      3" in out and "transitions 2 found, 2 kept" in out
    png = tmp_path / "cyl3.segmentation.png"
    assert png.read_bytes()[:8] == PNG_MAGIC
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["counts"]["kept"] == 2 and s["png"] == str(png)
    rc = main(["inspect", str(cylinder), "--png", str(tmp_path / "other.png"), "--height", "50",
               "--degeneracy-factor", "3.5", "--seed", "2"])
    assert rc == 0 and (tmp_path / "other.png").is_file()
    assert "50.0 mm" in capsys.readouterr().out


def test_cli_bad_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    bad = write_bad_gltf(tmp_path / "bad.glb", "no_skin")
    rc = main(["inspect", str(bad)])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("sdfjoint: error:") and len(err.strip().splitlines()) == 1
    assert list(tmp_path.glob("*.png")) == []
    rc = main(["inspect", str(tmp_path / "missing.glb"), "--png", str(tmp_path / "m.png")])
    assert rc == 2 and not (tmp_path / "m.png").exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_large_mesh_is_decimated(tmp_path):
    path = skinned_cylinder(tmp_path / "big.glb", n_links=3, segments=64, rings_per_link=20)
    mesh, seg, _ = inspect_mesh(path)
    out = render_segmentation(mesh, seg, tmp_path / "big.png", size=(600, 450), max_faces=1000)
    assert _read_png(out).shape == (450, 600, 3)


def test_fox(shared_models, tmp_path):
    mesh, seg, s = inspect_mesh(shared_models / "Fox.glb")
    assert len(s["links"]) == 23
    assert sorted(lo["name"] for lo in s["left_out"]) == sorted(
        ["Outer Base", "Wireframe", "Inner Edges", "Inner Base"])
    assert all(lo["reason"] for lo in s["left_out"])
    assert s["roots"] == ["b_Root"]
    assert s["counts"]["kept"] > 0
    text = format_summary(s)
    for name in ("Outer Base", "Wireframe", "Inner Edges", "Inner Base", "b_Head"):
        assert name in text
    out = render_segmentation(mesh, seg, tmp_path / "fox.png")
    assert _read_png(out).shape == (900, 1200, 3)


def test_robot_expressive(shared_models):
    s = inspect_character(shared_models / "RobotExpressive.glb")
    assert len(s["links"]) == 43
    assert s["found"]["skins"] == 4
    assert s["left_out"] == []


def test_joints_by_height_grow_with_the_figure(cylinder):
    """A 10 mm-wide chain is too thin for A_min at 20 mm and strong enough at 200 mm (issue 11, 5)."""
    from sdfjoint.tools.inspection import joints_by_height

    mesh, seg, _ = inspect_mesh(cylinder, height=60.0)
    rows = joints_by_height(mesh, seg, 60.0, heights=(20.0, 60.0, 200.0))
    counts = [r["joints"] for r in rows]
    assert [r["height_mm"] for r in rows] == [20.0, 60.0, 200.0]
    assert counts == sorted(counts) and counts[-1] == len(seg.kept) == 2
    assert counts[0] < counts[-1]


def test_inspect_prints_heights(cylinder, tmp_path, capsys):
    assert main(["inspect", str(cylinder), "--height", "60", "--png", str(tmp_path / "c.png"),
                 "--json", str(tmp_path / "c.json")]) == 0
    out = capsys.readouterr().out
    assert "heights    100 mm →" in out and "of 2 joints designed" in out
    info = json.loads((tmp_path / "c.json").read_text())
    assert [h["height_mm"] for h in info["joints_by_height"]] == [100.0, 150.0, 200.0, 250.0, 300.0]


def test_inspect_names_the_rig_preset_a_carve_would_use(cylinder, tmp_path, capsys):
    from sdfjoint.synthetic import skinned_humanoid

    humanoid = skinned_humanoid(tmp_path / "h.glb", naming="unreal", pose="A")
    assert main(["inspect", str(humanoid), "--height", "200", "--png", str(tmp_path / "h.png"),
                 "--json", str(tmp_path / "h.json")]) == 0
    out = capsys.readouterr().out
    assert "rig        rig preset unreal: knees and elbows deep hinges" in out
    assert json.loads((tmp_path / "h.json").read_text())["rig_preset"].startswith("rig preset unreal")
    assert main(["inspect", str(cylinder), "--height", "60", "--png", str(tmp_path / "c.png")]) == 0
    assert "rig        no rig preset (no humanoid naming recognised)" in capsys.readouterr().out
