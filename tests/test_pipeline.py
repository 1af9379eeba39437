"""The whole carve, end to end (issue: a skinned glTF in, a printable jointed mesh out)."""

import json

import numpy as np
import pytest

from sdfjoint.cli import main
from sdfjoint.solid.fabrication import build_fabrication_grid
from sdfjoint.io.load import load_skinned
from sdfjoint.pipeline import CarveSettings, PrinterSettings, run_carve
from sdfjoint.synthetic import skinned_cylinder
from sdfjoint.checks.parts import min_gaps

VOXEL = 0.15
D = 0.3


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """A skinned cylinder with 3 links in a chain: radius 4 mm, 45 mm long."""
    path = skinned_cylinder(tmp_path_factory.mktemp("chain") / "chain3.glb", n_links=3,
                            radius=4.0, length=45.0)
    settings = CarveSettings(height=45.0, voxel=VOXEL, printer=PrinterSettings(clearance=D))
    return path, run_carve(path, settings)


def test_chain_gives_two_joints_and_three_watertight_parts(chain):
    path, res = chain
    rep = res.report
    accepted = [j for j in rep["joints"] if j["accepted"]]
    assert len(accepted) == 2
    assert len(res.parts) == 3
    assert all(p.is_watertight() for p in res.parts)
    assert rep["output"]["parts_match"] and rep["output"]["fabrication_bodies"] == 1
    # joint centres on the axis, at the link boundaries (15 and 30 mm, within a ring of the mesh)
    zs = sorted(j["center"][2] for j in accepted)
    assert zs[0] == pytest.approx(15.0, abs=45 / 3 / 8 + VOXEL)
    assert zs[1] == pytest.approx(30.0, abs=45 / 3 / 8 + VOXEL)
    for j in accepted:
        assert np.hypot(*j["center"][:2]) < 2 * VOXEL
        assert j["min_area_mm2"] >= 10.0


def test_parts_keep_clearance_and_stay_inside_the_input(chain):
    path, res = chain
    gap, _ = min_gaps(res.parts, within=D + 2 * VOXEL, cell=8 * VOXEL)
    assert gap >= D - VOXEL
    mesh = load_skinned(path, height=45.0)
    fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=VOXEL)
    for p in res.parts:
        assert fab.grid.sample(p.vertices).max() <= VOXEL + 1e-6


def test_print_frame_is_z_up_on_the_bed(chain):
    _, res = chain
    v = res.mesh.vertices
    assert v[:, 2].min() == pytest.approx(0.0, abs=VOXEL)
    assert v[:, 2].max() == pytest.approx(45.0, abs=VOXEL)


def test_cli_writes_stl_and_report(tmp_path, chain, capsys):
    path, _ = chain
    out = tmp_path / "chain.stl"
    rc = main(["carve", str(path), "-o", str(out), "--height", "45", "--voxel", str(VOXEL)])
    assert rc == 0
    import trimesh

    m = trimesh.load(out)
    assert len(m.split(only_watertight=False)) == 3
    rep = json.loads((tmp_path / "chain.report.json").read_text())
    assert rep["output"]["parts"] == 3 and rep["checks_failed"] == []
    text = capsys.readouterr().out
    assert "joints    2 built" in text and "3 parts" in text


def test_cli_writes_3mf(tmp_path, chain):
    path, _ = chain
    out = tmp_path / "chain.3mf"
    assert main(["carve", str(path), "-o", str(out), "--height", "45", "--voxel", str(VOXEL), "-q"]) == 0
    import trimesh

    m = trimesh.load(out, force="mesh")
    assert len(m.split(only_watertight=False)) == 3


@pytest.mark.parametrize("args,needle", [
    (["--height", "0"], "--height"),
    (["--height", "-3"], "--height"),
    (["--voxel", "0.3"], "cannot resolve the clearance"),
    (["--voxel", "0.5", "--clearance", "0.3"], "cannot resolve the clearance"),
    (["--clearance", "0"], "--clearance"),
    (["-o", "x.obj"], "--output"),
])
def test_bad_settings_one_line_error_no_output(tmp_path, chain, capsys, args, needle):
    path, _ = chain
    out = tmp_path / "o.stl"
    argv = ["carve", str(path), "-o", str(out)] + args
    if "-o" in args:
        argv = ["carve", str(path)] + args
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1 and err[0].startswith("sdfjoint: error:") and needle in err[0]
    assert list(tmp_path.iterdir()) == []


def test_voxel_above_half_clearance_warns(tmp_path, chain, capsys):
    path, _ = chain
    main(["carve", str(path), "-o", str(tmp_path / "o.stl"), "--height", "45", "--voxel", "0.2", "-q"])
    err = capsys.readouterr().err
    assert "warning" in err and "d/2" in err


@pytest.mark.parametrize("kind", ["not_gltf", "no_skin", "truncated", "nan_positions"])
def test_bad_files_one_line_error_no_output(tmp_path, capsys, kind):
    from fixtures.badfiles import write_bad_gltf

    bad = write_bad_gltf(tmp_path / f"bad_{kind}.glb", kind)
    out = tmp_path / "out.stl"
    rc = main(["carve", str(bad), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("sdfjoint: error:")
    assert not out.exists() and not (tmp_path / "out.report.json").exists()


@pytest.mark.parametrize("name", ["Fox.glb", "RobotExpressive.glb"])
def test_shared_models_carve(shared_models, tmp_path, name):
    """Real characters: every part watertight; parts = accepted joints + fabrication bodies."""
    out = tmp_path / (name + ".stl")
    rc = main(["carve", str(shared_models / name), "-o", str(out), "--voxel", "0.25",
               "--clearance", "0.6", "-q"])
    assert rc == 0
    rep = json.loads((tmp_path / (name + ".report.json")).read_text())
    o = rep["output"]
    assert o["all_watertight"] and o["parts_match"]
    assert o["parts"] == o["accepted_joints"] + o["fabrication_bodies"]
    assert o["gap_ok"] and o["inside_input_ok"]
    assert out.stat().st_size == o["file_bytes"] > 0
    sp = rep["simplify"]  # simplified within its bound, measured, with every part still sound
    assert sp["triangles_after"] < 0.2 * sp["triangles_before"] and sp["parts_kept_raw"] == 0
    assert sp["deviation_max_mm"] <= sp["max_error_mm"]
    assert rep["print_checks"]["ok"]


def test_save_grid_writes_a_vdb_level_set(tmp_path, chain):
    vdb = pytest.importorskip("pyopenvdb")
    path, _ = chain
    out, grid_file = tmp_path / "c.stl", tmp_path / "c.vdb"
    assert main(["carve", str(path), "-o", str(out), "--height", "45", "--voxel", str(VOXEL),
                 "-q", "--save-grid", str(grid_file)]) == 0
    g = vdb.read(str(grid_file), "carved")
    acc = g.getConstAccessor()
    # deep inside the bottom link (on the axis, 5 mm up) is inside; far away is outside
    ijk = tuple(int(round(x / VOXEL)) for x in (0.0, 0.0, 5.0))
    assert acc.getValue(ijk) < 0
    assert acc.getValue((10000, 0, 0)) > 0


def test_vdb_features_say_what_is_missing(tmp_path, chain, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "openvdb", None)
    monkeypatch.setitem(sys.modules, "pyopenvdb", None)
    path, _ = chain
    rc = main(["carve", str(path), "-o", str(tmp_path / "c.stl"), "--save-grid", str(tmp_path / "c.vdb")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "python3-openvdb" in err[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("mode,bodies", [("keep", 3), ("drop", 1), ("attach", 1)])
def test_robot_floating_pieces(shared_models, tmp_path, mode, bodies):
    """RobotExpressive's solid has pieces floating free of its body: kept, dropped or attached."""
    out = tmp_path / "robot.stl"
    rc = main(["carve", str(shared_models / "RobotExpressive.glb"), "-o", str(out), "--voxel", "0.25",
               "--clearance", "0.6", "--floating", mode, "--max-error", "0", "-q"])  # the raw print
    rep = json.loads((tmp_path / "robot.report.json").read_text())
    assert rc == 0
    assert len(rep["floating_pieces"]) == 2
    assert {f["action"] for f in rep["floating_pieces"]} == {"kept" if mode == "keep" else
                                                             "dropped" if mode == "drop" else "attached"}
    assert rep["output"]["fabrication_bodies"] == bodies
    assert rep["output"]["parts_match"]


def test_printer_profiles_set_d_and_a_min_and_flags_override(tmp_path, chain):
    from sdfjoint.printers import PROFILES

    path, _ = chain
    out = tmp_path / "p.stl"
    assert main(["carve", str(path), "-o", str(out), "--height", "45", "--printer", "objet-abs-like",
                 "-q"]) == 0
    rep = json.loads((tmp_path / "p.report.json").read_text())
    assert rep["settings"]["printer"] == "objet-abs-like"
    assert rep["settings"]["min_area_mm2"] == PROFILES["objet-abs-like"].min_area == 3.0
    assert rep["settings"]["clearance_mm"] == 0.3
    assert main(["carve", str(path), "-o", str(out), "--height", "45", "--printer", "sls",
                 "--min-area", "12", "-q"]) == 0
    rep = json.loads((tmp_path / "p.report.json").read_text())
    assert rep["settings"]["clearance_mm"] == 0.6 and rep["settings"]["min_area_mm2"] == 12.0
    for p in PROFILES.values():
        assert p.clearance > 0 and p.min_area > 0 and p.bump_radius > p.clearance and p.source
