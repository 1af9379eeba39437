"""Every character carves with the plain command: specks, eyes, loose parts and sealed voids.

The character (:func:`sdfjoint.synthetic.speckled_character`) is a three-link
cylinder that carries a sealed cavity, two eyes floating just off its side, a
couple of hundred specks (some beside the joints' planes) and one loose ball
big enough to print; carved at 45 mm its units are millimetres.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from sdfjoint.checks.audit import sealed_voids
from sdfjoint.cli import fixes_for, main
from sdfjoint.mesh.extract import PrintMesh
from sdfjoint.checks.files import read_print_mesh
from sdfjoint.synthetic import skinned_speckled

VOID_MM3 = 4.0 / 3.0 * math.pi * 2.0 ** 3
LOOSE_MM3 = 4.0 / 3.0 * math.pi * 2.5 ** 3
ARGS = ["--height", "45", "--voxel", "0.15", "-q"]


@pytest.fixture(scope="module")
def speckled(tmp_path_factory):
    return skinned_speckled(tmp_path_factory.mktemp("speckled") / "speckled.glb")


def _carve(path, out, *extra):
    rc = main(["carve", str(path), "-o", str(out), *ARGS, *extra])
    rep = json.loads(out.with_name(out.stem + ".report.json").read_text())
    return rc, rep


@pytest.fixture(scope="module")
def default_carve(speckled, tmp_path_factory):
    out = tmp_path_factory.mktemp("default") / "speckled.stl"
    rc, rep = _carve(speckled, out)
    return rc, rep, out


def test_plain_command_writes_the_print(default_carve):
    rc, rep, out = default_carve
    assert rc == 0 and out.exists()
    assert rep["print_checks"]["ok"] and not rep["checks_failed"]


def test_default_policy_fuses_eyes_drops_specks_keeps_the_loose_ball(default_carve):
    _, rep, _ = default_carve
    fl = rep["floating_pieces"]
    fs = rep["floating"]
    assert fs["mode"] == "auto" and fs["fuse_gap_mm"] == 0.3
    # A_min = 10 mm²: a ball of radius sqrt(10 / pi)
    assert fs["min_volume_mm3"] == pytest.approx(4 / 3 * math.pi * (10 / math.pi) ** 1.5, rel=1e-3)
    fused = [f for f in fl if f["action"] == "fused"]
    kept = [f for f in fl if f["action"] == "kept"]
    dropped = [f for f in fl if f["action"] == "dropped"]
    assert len(fused) == 2 and all(f["gap_mm"] <= 0.3 for f in fused)  # the eyes
    assert all(f["volume_mm3"] == pytest.approx(4 / 3 * math.pi, rel=0.2) for f in fused)
    assert len(kept) == 1 and kept[0]["volume_mm3"] == pytest.approx(LOOSE_MM3, rel=0.1)
    assert len(dropped) > 150  # specks the 0.15 mm grid resolves
    assert all(f["volume_mm3"] < fs["min_volume_mm3"] and f["gap_mm"] > 0.3 for f in dropped)
    assert fs["dropped"] == len(dropped) and fs["fused"] == 2 and fs["kept"] == 1


def test_parts_are_joints_plus_printed_bodies(default_carve):
    _, rep, out = default_carve
    o = rep["output"]
    joints = sum(j["accepted"] for j in rep["joints"])
    assert joints == 2
    assert o["printed_bodies"] == 2  # the figure and the loose ball
    assert o["parts"] == o["expected_parts"] == joints + 2 == o["parts_in_grid"]
    mesh = read_print_mesh(out)
    parts = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).split(only_watertight=False)
    assert len(parts) == o["parts"]  # one closed surface per part: nothing loose, nothing hollow
    assert all(p.is_watertight and p.volume > 0 for p in parts)
    # Euler characteristic 2 (genus 0) for every part: no handles, no inner shells
    assert all(p.euler_number == 2 for p in parts)


def test_sealed_cavity_is_filled_and_measured(default_carve):
    _, rep, out = default_carve
    vo = rep["voids"]
    assert vo["count"] == 1 and vo["filled"]
    assert vo["volume_mm3"] == pytest.approx(VOID_MM3, rel=0.15)
    mesh = read_print_mesh(out)
    assert sealed_voids(mesh) == (0, 0.0)
    assert rep["print_checks"]["overall"]["voids"] == 0


def test_keep_voids_keeps_the_cavity_and_verify_sees_it(speckled, tmp_path):
    out = tmp_path / "hollow.stl"
    rc, rep = _carve(speckled, out, "--keep-voids")
    assert rc == 0 and rep["voids"]["count"] == 1 and not rep["voids"]["filled"]
    n, vol = sealed_voids(read_print_mesh(out))
    assert n == 1 and vol == pytest.approx(VOID_MM3, rel=0.15)
    assert rep["print_checks"]["overall"]["voids"] == 1
    report = out.with_name(out.stem + ".report.json")
    assert main(["verify", str(out), "--report", str(report), "-q"]) == 0  # the carve asked for it
    rep["settings"]["keep_voids"] = False  # a report that did not ask for voids: verify fails on them
    strict = tmp_path / "strict.report.json"
    strict.write_text(json.dumps(rep))
    assert main(["verify", str(out), "--report", str(strict), "-q"]) == 1


def test_floating_keep_counts_what_is_printed(speckled, tmp_path):
    """Hundreds of specks kept by choice are removed as crumbs after the carve; the count agrees."""
    out = tmp_path / "keep.stl"
    rc, rep = _carve(speckled, out, "--floating", "keep")
    o = rep["output"]
    assert rc == 0
    assert all(f["action"] == "kept" for f in rep["floating_pieces"])
    assert o["fabrication_bodies"] > 150 and o["crumbs_removed"] > 150
    assert o["parts"] == o["expected_parts"] == 2 + o["printed_bodies"]
    assert o["printed_bodies"] == o["fabrication_bodies"] - o["crumbs_removed"]


def test_sealed_voids_of_analytic_meshes():
    outer = trimesh.creation.icosphere(subdivisions=3, radius=5.0)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    assert sealed_voids(PrintMesh(outer.vertices, outer.faces)) == (0, 0.0)
    v = np.concatenate([outer.vertices, inner.vertices + 0.5])
    f = np.concatenate([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)])
    n, vol = sealed_voids(PrintMesh(v, f))
    assert n == 1 and vol == pytest.approx(inner.volume, rel=1e-9)
    # the same inner ball facing outwards is a part inside a part, not a void
    f2 = np.concatenate([outer.faces, inner.faces + len(outer.vertices)])
    assert sealed_voids(PrintMesh(v, f2))[0] == 0


def test_failed_checks_name_the_joint_and_the_option(default_carve):
    _, rep, _ = default_carve
    bad = json.loads(json.dumps(rep))
    j = bad["print_checks"]["joints"][0]
    j["ok"] = j["capture_ok"] = False
    bad["output"]["gap_ok"] = False
    fixes = fixes_for(bad)
    assert any(j["child"] in f and "--joints" in f and "capture" in f for f in fixes)
    assert any(f.startswith("gap: parts") and "--voxel" in f for f in fixes)


def test_verify_reports_voids_in_any_stl(tmp_path, capsys):
    """A mesh with no report beside it gets the checks the mesh alone allows, sealed voids among them."""
    outer = trimesh.creation.icosphere(subdivisions=3, radius=5.0)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    solid = tmp_path / "solid.stl"
    outer.export(solid)
    assert main(["verify", str(solid)]) == 0
    assert "0 sealed voids" in capsys.readouterr().out
    hollow = tmp_path / "hollow.stl"
    trimesh.Trimesh(np.concatenate([outer.vertices, inner.vertices]),
                    np.concatenate([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)])).export(hollow)
    assert main(["verify", str(hollow)]) == 1
    err = capsys.readouterr().err
    assert "voids: 1 sealed cavities" in err
    opened = tmp_path / "open.stl"
    trimesh.Trimesh(outer.vertices, outer.faces[1:]).export(opened)
    assert main(["verify", str(opened)]) == 1
    assert "not watertight" in capsys.readouterr().err


def test_crumbs_chips_below_the_printable_volume_whole_bodies_below_a_cubic_mm():
    """A chip the cuts broke off a body goes below min_volume; a whole input body only below 1 mm³."""
    from sdfjoint.grid.sparse import SparseGrid
    from sdfjoint.pipeline import _find_crumbs
    from sdfjoint.grid.labels import components

    voxel = 0.2
    lo, hi = np.array([-8.0, -8.0, -4.0]), np.array([14.0, 8.0, 4.0])
    n = np.round((hi - lo) / voxel).astype(int) + 1
    p = np.stack(np.meshgrid(*[lo[i] + voxel * np.arange(n[i]) for i in range(3)], indexing="ij"), -1)
    balls = [(np.zeros(3), 5.0), (np.array([8.0, 0.0, 0.0]), 1.2), (np.array([12.0, 0.0, 0.0]), 0.5)]
    d = np.min([np.linalg.norm(p - c, axis=-1) - r for c, r in balls], axis=0)
    comps = components(SparseGrid.from_dense(d, lo, voxel, 0.6))
    assert comps.count == 3
    vol = comps.voxels * voxel ** 3
    assert vol[1] == pytest.approx(4 / 3 * math.pi * 1.2 ** 3, rel=0.2) and vol[2] < 1.0
    # body 1 cut off the main body's input body: a chip below 23.8 mm³; body 2 dust
    assert _find_crumbs(comps, [], voxel, 23.8, np.array([0, 0, 1])).tolist() == [1, 2]
    # body 1 an input body of its own (the floating policy kept it): only the dust goes
    assert _find_crumbs(comps, [], voxel, 23.8, np.array([0, 1, 2])).tolist() == [2]
