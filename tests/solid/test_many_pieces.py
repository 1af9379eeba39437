"""A robot of many overlapping rigid pieces (sdfjoint.synthetic.skinned_robot).

Its fabrication mesh is the union of its pieces (§3.1): one body whose surface
is the outer boundary of the union only, so the carved print's area and
triangle count grow with that outer area, not with the area of every piece.
"""

from __future__ import annotations

import numpy as np
import pytest

from sdfjoint.mesh.extract import extract_mesh
from sdfjoint.solid.fabrication import build_fabrication_grid
from sdfjoint.io.load import load_skinned
from sdfjoint.pipeline import CarveSettings, PrinterSettings, run_carve
from sdfjoint.rig.segment import mesh_pieces, segment
from sdfjoint.synthetic import ROBOT_BONES, outer_area, robot_character, robot_pieces, skinned_robot
from sdfjoint.grid.labels import components

HEIGHT = 70.0
VOXEL = 0.3


def _area(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


@pytest.fixture(scope="module", params=["plain", "draco"])
def robot(request, tmp_path_factory):
    draco = request.param == "draco"
    if draco:
        pytest.importorskip("DracoPy")
    path = skinned_robot(tmp_path_factory.mktemp("robot") / f"robot_{request.param}.glb", draco=draco)
    mesh = load_skinned(path, height=HEIGHT)
    return path, mesh


@pytest.fixture(scope="module")
def robot_outer_area(robot):
    _, mesh = robot
    return outer_area(mesh.vertices, mesh.faces, samples=2)


def test_robot_pieces_are_closed_overlapping_and_rigid():
    pieces = robot_pieces()
    assert len(pieces) >= 20
    for name, bone, v, f in pieces:
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        key = e[:, 0] * len(v) + e[:, 1]
        assert len(np.unique(key)) == len(key), name  # no edge used twice the same way
        assert np.isin(e[:, 1] * len(v) + e[:, 0], key).all(), name  # every edge paired: closed
        t = v[f]
        assert np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() > 0, name  # outward
    c = robot_character()
    assert c.n_joints == len(ROBOT_BONES)
    assert np.array_equal(c.weights.max(axis=1), np.ones(len(c.vertices)))  # weight 1 on one bone
    assert set(np.argmax(c.weights, axis=1)) == set(range(c.n_joints))
    # the pieces overlap: the union's outer area is well below the pieces' total area
    total = _area(c.vertices, c.faces)
    outer = outer_area(c.vertices, c.faces, samples=2)
    assert 0.55 * total < outer < 0.8 * total


def test_robot_loads_and_segments_into_one_link_per_bone(robot):
    _, mesh = robot
    assert mesh.n_links == len(ROBOT_BONES)
    assert sorted(mesh.link_names) == sorted(b[0] for b in ROBOT_BONES)
    assert int(mesh_pieces(mesh.faces, len(mesh.vertices)).max()) + 1 == len(robot_pieces())
    seg = segment(mesh)
    assert np.all(seg.link_vertex_counts > 0)
    # one kept transition per bone of the tree, between the bone and its parent
    tree = {(int(mesh.link_parent[l]), l) for l in range(mesh.n_links) if mesh.link_parent[l] >= 0}
    kept = {(t.parent, t.child) for t in seg.kept}
    assert kept == tree


def test_robot_fabrication_solid_is_one_body_bounded_by_the_outer_surface(robot, robot_outer_area):
    _, mesh = robot
    fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=VOXEL)
    assert components(fab.grid).count == 1
    # buried faces are left out of the distance field: far fewer than all are used
    assert fab.n_faces_used < 0.85 * fab.n_faces_clean
    surf = extract_mesh(fab.grid)
    a = _area(surf.vertices, surf.faces)
    assert abs(a - robot_outer_area) < 0.06 * robot_outer_area
    assert len(surf.faces) < 2.6 * robot_outer_area / VOXEL**2


def test_robot_carve_triangles_grow_with_the_outer_area(robot, robot_outer_area):
    path, _ = robot
    d = round(2.4 * VOXEL, 3)
    res = run_carve(path, CarveSettings(height=HEIGHT, voxel=VOXEL, printer=PrinterSettings(clearance=d)))
    out = res.report["output"]
    assert out["all_watertight"]
    assert out["shells"] == out["parts"]  # no inner shell: no internal surface, no void
    mesh_area = _area(np.asarray(res.mesh.vertices, dtype=np.float64), np.asarray(res.mesh.faces))
    # the print's surface is the union's outer boundary plus the joints' own
    # surfaces; the pieces' total area is ~1.5x the outer one, so kept internal
    # surfaces would give well above 1.3
    assert 0.9 * robot_outer_area < mesh_area < 1.3 * robot_outer_area, mesh_area / robot_outer_area
    # at most the ~2-2.5 triangles per voxel² of area of a marching-cubes surface
    assert len(res.mesh.faces) < 3.0 * robot_outer_area / VOXEL**2
