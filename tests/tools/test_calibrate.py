"""Calibration plate (§6): single-transition cylinders over clearances and radii, with a legend."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from sdfjoint.tools.calibrate import (AREA_FACTORS, build_plate, default_clearances, default_radii, label_mesh, plan,
                                write_plate)
from sdfjoint.cli import main
from sdfjoint.errors import SettingsError
from sdfjoint.joints.ball import optimize_ball_socket
from sdfjoint.printers import get_printer

D = (0.3, 0.4)
R = 3.0


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    """Two ball-and-socket specimens (d 0.3 and 0.4 mm, R 3 mm) at 0.15 mm, labelled, written as STL."""
    folder = tmp_path_factory.mktemp("calibrate")
    pl = build_plate(get_printer("objet-veroclear"), clearances=D, radii=[R], types=("ball",), voxel=0.15)
    paths = write_plate(pl, folder / "plate.stl")
    return pl, paths


def test_plate_parts_match_the_specimens_joints(plate):
    pl, (stl, lj, lc) = plate
    import trimesh

    built = [s for s in pl.specimens if s.built]
    assert len(built) == 2
    # each specimen: one joint = two parts; each label tile one more
    assert all(s.parts == 2 for s in built)
    assert pl.n_parts == sum(s.parts for s in built) + len(built)
    m = trimesh.load(stl)
    bodies = m.split(only_watertight=False)
    assert len(bodies) == pl.n_parts
    assert all(b.is_watertight for b in bodies)
    assert m.bounds[0][2] == pytest.approx(0.0, abs=0.2)  # on the bed


def test_legend_lists_every_specimen_where_it_stands(plate):
    pl, (stl, lj, lc) = plate
    import trimesh

    legend = json.loads(lj.read_text())
    assert legend["parts"] == pl.n_parts and len(legend["specimens"]) == 2
    rows = list(csv.DictReader(lc.open()))
    assert [r["label"] for r in rows] == [s["label"] for s in legend["specimens"]]
    bodies = trimesh.load(stl).split(only_watertight=False)
    for s in legend["specimens"]:
        assert s["type"] == "ball" and s["radius"] == R and s["clearance"] in D
        # the specimen's cylinder stands at (x, y): bodies whose footprint is the cylinder's
        here = [b for b in bodies if np.hypot(*(b.bounds.mean(axis=0)[:2] - [s["x"], s["y"]])) < 0.5]
        assert len(here) == 2
        lo = np.min([b.bounds[0] for b in here], axis=0)
        hi = np.max([b.bounds[1] for b in here], axis=0)
        assert hi[0] - lo[0] == pytest.approx(2 * R, abs=0.4)
        assert hi[2] - lo[2] == pytest.approx(s["length"], abs=0.4)
        # its minimal critical area is eq. 4's optimum for its r_max and d
        ref = optimize_ball_socket(s["r_max"], s["clearance"], a_min=0).min_area
        assert s["min_area"] == pytest.approx(ref, abs=0.01)
    by_d = {s["clearance"]: s["min_area"] for s in legend["specimens"]}
    assert by_d[0.3] > by_d[0.4]  # a wider gap leaves less material: a weaker joint


def test_default_radii_bracket_a_min():
    p = get_printer("objet-veroclear")
    ds = default_clearances(p.clearance)
    assert ds == [0.2, 0.3, 0.4]
    radii = default_radii(p.clearance, p.min_area)
    areas = [optimize_ball_socket(r, p.clearance, a_min=0).min_area for r in radii]
    for a, f in zip(areas, AREA_FACTORS):
        assert a == pytest.approx(f * p.min_area, rel=0.1)
    specs, voxel = plan(clearance=p.clearance, min_area=p.min_area, types=("ball",))
    assert len(specs) == len(ds) * len(radii) and voxel == pytest.approx(0.1)
    assert len({s.label for s in specs}) == len(specs)


def test_label_tile_is_one_watertight_body_with_raised_text():
    m = label_mesh("B12")
    assert m.is_watertight() and len(m.split()) == 1 and m.volume() > 0
    top = m.vertices[:, 2].max()
    assert top == pytest.approx(1.4, abs=0.05)
    # more text, more raised material
    assert label_mesh("B88").volume() > label_mesh("B11").volume()
    with pytest.raises(SettingsError, match="font lacks"):
        label_mesh("X1")


@pytest.mark.parametrize("args, message", [
    (["--clearances", "0.3,abc"], "--clearances must be numbers"),
    (["--clearances", "0.3", "--radii", "-2"], "--radii must be positive"),
    (["--clearances", "0.3", "--voxel", "0.5"], "--voxel must be > 0 and below"),
    (["--types", "ball,socket"], "--types must list joint types of ball, hinge, deep_hinge, got 'socket'"),
    (["--clearances", "0.1,0.2,0.3,0.4", "--radii", "2,3,4,5,6,7,8,9"], "give fewer"),
])
def test_bad_options_are_one_line_no_output(tmp_path, capsys, args, message):
    out = tmp_path / "plate.stl"
    rc = main(["calibrate", "-o", str(out), "-q"] + args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0]
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_plate_and_legend(tmp_path, capsys):
    out = tmp_path / "plate.3mf"
    rc = main(["calibrate", "-o", str(out), "--clearances", "0.4", "--radii", "3", "--types", "ball",
               "--voxel", "0.2", "--no-labels"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "B1" in text and "2 parts" in text
    legend = json.loads((tmp_path / "plate.legend.json").read_text())
    assert legend["parts"] == 2 and legend["settings"]["labels"] is False
    import zipfile

    with zipfile.ZipFile(out) as z:
        model = z.read("3D/3dmodel.model").decode()
    assert model.count("<object ") == 2  # 3MF: one object per part


def test_types_are_the_registered_joint_types():
    with pytest.raises(SettingsError, match="types must list joint types of ball, hinge, deep_hinge, got 'pin'"):
        plan(clearance=0.3, min_area=10.0, types=("ball", "pin"))
    specs, _ = plan(clearance=0.3, min_area=10.0, types=("ball",))
    assert {s.type for s in specs} == {"ball"}
