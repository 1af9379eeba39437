"""Loading skinned glTF characters into the print frame (§3.1)."""

from __future__ import annotations

import base64
import json
import random
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from sdfjoint import synthetic
from sdfjoint.errors import InputError, MissingDependencyError, SdfjointError, SettingsError
from sdfjoint.io.load import load_skinned
from sdfjoint.io.skinned import SkinnedMesh

from fixtures.badfiles import BAD_KINDS, write_bad_gltf

# Cylinder defaults of skinned_cylinder: 3 links, r = 5, length = 30, 48 segments, 8 rings per link.
N_LINKS, RADIUS, LENGTH, SEGMENTS, RINGS = 3, 5.0, 30.0, 48, 8
CYL_VERTICES = (N_LINKS * RINGS + 1) * SEGMENTS + 2
CYL_TRIANGLES = 2 * SEGMENTS * (N_LINKS * RINGS + 1)


def to_print_frame(points: np.ndarray) -> np.ndarray:
    """glTF Y up -> print frame Z up, without scaling."""
    return np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1)


def check_invariants(mesh: SkinnedMesh, height: float = 150.0) -> None:
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.int64 and mesh.faces.shape[1] == 3
    assert mesh.weights.dtype == np.float32
    assert mesh.weights.shape == (len(mesh.vertices), mesh.n_links)
    assert mesh.piece.dtype == np.int32 and mesh.piece.shape == (len(mesh.vertices),)
    assert mesh.piece.min() >= 0 and mesh.piece.max() < len(mesh.pieces)
    assert mesh.link_parent.shape == mesh.link_node.shape == (mesh.n_links,)
    assert len(mesh.link_names) == mesh.n_links
    assert np.all(mesh.weights >= 0)
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-5)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert lo[2] == 0.0
    assert hi[2] == pytest.approx(height, rel=1e-9)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9 * height)
    f = mesh.faces
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    assert np.array_equal(np.unique(f), np.arange(len(mesh.vertices)))  # no unused vertices
    assert np.all(mesh.link_depth() >= 0)
    assert mesh.info["vertices_after_weld"] == len(mesh.vertices)
    assert mesh.info["triangles"] == len(mesh.faces)


def match_character(mesh: SkinnedMesh, character: synthetic.Character, *, tol: float) -> np.ndarray:
    """Index of the loaded vertex at each character vertex (asserting one exists within `tol` mm)."""
    expected = to_print_frame(character.vertices) * mesh.mm_per_unit
    lo, hi = expected.min(axis=0), expected.max(axis=0)
    expected -= [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
    dist, index = cKDTree(mesh.vertices).query(expected)
    assert dist.max() < tol
    return index


# ----------------------------------------------------------------------------
# synthetic cylinder
# ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cylinder_glb(tmp_path_factory):
    return synthetic.skinned_cylinder(tmp_path_factory.mktemp("cyl") / "cylinder.glb")


def test_cylinder_geometry_and_links(cylinder_glb):
    mesh = load_skinned(cylinder_glb)
    check_invariants(mesh)
    assert len(mesh.vertices) == CYL_VERTICES
    assert len(mesh.faces) == CYL_TRIANGLES
    assert mesh.link_names == ["link0", "link1", "link2"]
    assert mesh.link_parent.tolist() == [-1, 0, 1]
    assert mesh.pieces == ["body/0"]
    assert mesh.mm_per_unit == pytest.approx(150.0 / LENGTH)
    assert mesh.left_out == []
    assert mesh.source == str(cylinder_glb)
    assert mesh.info["skins"] == 1 and mesh.info["links"] == 3 and mesh.info["meshes"] == 1

    # glTF +Y became +Z: the axis is vertical, every side vertex at the scaled radius.
    radial = np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1])
    side = radial > 1e-6
    assert np.count_nonzero(~side) == 2  # the two cap centres
    np.testing.assert_allclose(radial[side], RADIUS * mesh.mm_per_unit, rtol=1e-5)

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0  # still outward: the frame change is a rotation
    n = SEGMENTS
    exact = 0.5 * n * np.sin(2 * np.pi / n) * (RADIUS * 5) ** 2 * 150.0
    assert tm.volume == pytest.approx(exact, rel=1e-5)


def test_cylinder_weights_match_analytic_segmentation(cylinder_glb):
    mesh = load_skinned(cylinder_glb)
    character = synthetic.cylinder_character()
    index = match_character(mesh, character, tol=1e-3)
    np.testing.assert_allclose(mesh.weights[index], character.weights, atol=1e-6)
    # The max-weight segmentation switches exactly at the link boundaries z = 50, 100 mm.
    z = mesh.vertices[:, 2]
    link = mesh.weights.argmax(axis=1)
    off = np.abs(((z + 25) % 50) - 25) > 1e-3  # vertices not on a boundary (float32 storage)
    assert np.array_equal(link[off], np.minimum(z[off] // 50, 2).astype(int))


@pytest.mark.parametrize("height", [1.0, 80.0, 333.3])
def test_height_is_requested_height(cylinder_glb, height):
    mesh = load_skinned(cylinder_glb, height=height)
    check_invariants(mesh, height)
    assert mesh.mm_per_unit == pytest.approx(height / LENGTH)


@pytest.mark.parametrize("height", [0, -5.0, float("nan"), float("inf"), "tall", None, True])
def test_bad_height_is_settings_error(cylinder_glb, height):
    with pytest.raises(SettingsError, match="height"):
        load_skinned(cylinder_glb, height=height)


def test_storage_order_and_joint_frames_do_not_matter(tmp_path):
    plain = load_skinned(synthetic.skinned_cylinder(tmp_path / "plain.glb", seed=None))
    for seed in (1, 2):
        shuffled = load_skinned(synthetic.skinned_cylinder(tmp_path / f"s{seed}.glb", seed=seed, armature_scale=0.01))
        assert len(shuffled.vertices) == len(plain.vertices)
        dist, index = cKDTree(shuffled.vertices).query(plain.vertices)
        assert dist.max() < 1e-3
        np.testing.assert_allclose(shuffled.weights[index], plain.weights, atol=1e-6)


@pytest.mark.parametrize(
    "suffix, buffer",
    [(".gltf", "embedded"), (".gltf", "external"), (".glb", "external")],
)
def test_gltf_embedded_and_side_by_side_buffers(tmp_path, suffix, buffer):
    path = synthetic.skinned_cylinder(tmp_path / f"cyl{suffix}", buffer=buffer)
    if buffer == "external":
        assert path.with_suffix(".bin").is_file()
    else:
        assert "data:application/octet-stream;base64," in path.read_text()
    mesh = load_skinned(path)
    check_invariants(mesh)
    assert (len(mesh.vertices), len(mesh.faces)) == (CYL_VERTICES, CYL_TRIANGLES)


@pytest.mark.parametrize("weights, atol", [("uint8", 1 / 255), ("uint16", 1 / 65535)])
def test_normalised_integer_weights(tmp_path, weights, atol):
    mesh = load_skinned(synthetic.skinned_cylinder(tmp_path / "cyl.glb", weights=weights))
    check_invariants(mesh)
    index = match_character(mesh, synthetic.cylinder_character(), tol=1e-3)
    np.testing.assert_allclose(mesh.weights[index], synthetic.cylinder_character().weights, atol=atol)


def test_sparse_accessors_and_second_weight_set(tmp_path):
    path = synthetic.skinned_cylinder(tmp_path / "cyl.glb", sparse=True, weight_sets=2, weights="uint16")
    doc = _glb_json(path)
    accessors = doc["accessors"]
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    assert "sparse" in accessors[attrs["POSITION"]] and "bufferView" in accessors[attrs["POSITION"]]
    assert "sparse" in accessors[attrs["WEIGHTS_1"]] and "bufferView" not in accessors[attrs["WEIGHTS_1"]]
    mesh = load_skinned(path)
    check_invariants(mesh)
    assert len(mesh.vertices) == CYL_VERTICES
    character = synthetic.cylinder_character()
    index = match_character(mesh, character, tol=1e-3)
    # Boundary vertices get their second influence only through WEIGHTS_1.
    np.testing.assert_allclose(mesh.weights[index], character.weights, atol=2e-5)
    assert mesh.info["influences"] == 2


def test_several_skins_on_one_skeleton_share_links(tmp_path):
    mesh = load_skinned(synthetic.skinned_cylinder(tmp_path / "cyl.glb", skins=3))
    check_invariants(mesh)
    assert mesh.info["skins"] == 3
    assert mesh.n_links == 3 and mesh.link_parent.tolist() == [-1, 0, 1]
    assert len(set(mesh.link_node.tolist())) == 3
    assert mesh.pieces == ["body0/0", "body1/0", "body2/0"]
    # The pieces meet along shared rings, welded back into one closed surface.
    assert mesh.info["vertices_before_weld"] > CYL_VERTICES
    assert len(mesh.vertices) == CYL_VERTICES
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight
    index = match_character(mesh, synthetic.cylinder_character(), tol=1e-3)
    np.testing.assert_allclose(mesh.weights[index], synthetic.cylinder_character().weights, atol=1e-6)


def test_rigid_piece_under_a_joint_belongs_wholly_to_it(tmp_path):
    mesh = load_skinned(synthetic.skinned_cylinder(tmp_path / "cyl.glb", rigid_under=1))
    check_invariants(mesh)
    assert mesh.info["rigid_primitives"] == 1 and mesh.info["skinned_primitives"] == 1
    box = mesh.piece == mesh.pieces.index("rigid_box/0")
    assert np.count_nonzero(box) == 8
    assert np.all(mesh.weights[box, 1] == 1.0)
    # Hung through a mount turned 90 degrees about glTF Y: half-extents (2h, h, h) in glTF x, y, z,
    # i.e. (2h, h, h) along print x, y, z (glTF z -> -y, glTF y -> z); h = 0.08 * 30 units.
    h = 0.08 * LENGTH * mesh.mm_per_unit
    extent = np.ptp(mesh.vertices[box], axis=0)
    np.testing.assert_allclose(extent, [4 * h, 2 * h, 2 * h], rtol=1e-5)
    # Its centre sits one h above joint 1 (glTF y = 10).
    centre_z = (mesh.vertices[box, 2].min() + mesh.vertices[box, 2].max()) / 2
    assert centre_z == pytest.approx(10 * mesh.mm_per_unit + h, rel=1e-5)
    assert mesh.mm_per_unit == pytest.approx(150.0 / LENGTH)


def test_mesh_outside_the_skeleton_is_left_out(tmp_path):
    mesh = load_skinned(synthetic.skinned_cylinder(tmp_path / "cyl.glb", outside_mesh=True))
    check_invariants(mesh)
    assert [lo.name for lo in mesh.left_out] == ["Pedestal"]
    assert "neither skinned nor under a joint" in mesh.left_out[0].reason
    assert len(mesh.vertices) == CYL_VERTICES
    assert mesh.mm_per_unit == pytest.approx(150.0 / LENGTH)  # the pedestal does not count


def test_draco_compressed(tmp_path):
    pytest.importorskip("DracoPy")
    mesh = load_skinned(synthetic.skinned_cylinder(tmp_path / "cyl.glb", draco=True))
    check_invariants(mesh)
    assert (len(mesh.vertices), len(mesh.faces)) == (CYL_VERTICES, CYL_TRIANGLES)
    index = match_character(mesh, synthetic.cylinder_character(), tol=1e-2)
    np.testing.assert_allclose(mesh.weights[index], synthetic.cylinder_character().weights, atol=1e-6)


def test_draco_without_dracopy_says_how_to_install(tmp_path, monkeypatch):
    pytest.importorskip("DracoPy")
    path = synthetic.skinned_cylinder(tmp_path / "cyl.glb", draco=True)
    monkeypatch.setitem(sys.modules, "DracoPy", None)  # import DracoPy now raises ImportError
    with pytest.raises(MissingDependencyError, match="pip install DracoPy"):
        load_skinned(path)


# ----------------------------------------------------------------------------
# synthetic star: branching links
# ----------------------------------------------------------------------------


def test_star_has_branching_links(tmp_path):
    arms, per_arm = 3, 2
    mesh = load_skinned(synthetic.skinned_star(tmp_path / "star.glb", arms=arms, links_per_arm=per_arm))
    check_invariants(mesh)
    assert mesh.n_links == 1 + arms * per_arm
    assert mesh.link_names[0] == "hub" and mesh.link_parent[0] == -1
    children_of_hub = [l for l in range(mesh.n_links) if mesh.link_parent[l] == 0]
    assert [mesh.link_names[l] for l in children_of_hub] == ["arm0_0", "arm1_0", "arm2_0"]
    assert mesh.link_parent.tolist() == [-1, 0, 1, 0, 3, 0, 5]
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    # Every link owns part of the surface, and the hub is in the middle.
    link = mesh.weights.argmax(axis=1)
    assert set(link.tolist()) == set(range(mesh.n_links))
    character = synthetic.star_character(arms=arms, links_per_arm=per_arm)
    index = match_character(mesh, character, tol=1e-3)
    np.testing.assert_allclose(mesh.weights[index], character.weights, atol=1e-6)


@pytest.mark.parametrize(
    "make, kwargs",
    [
        (synthetic.cylinder_character, {"n_links": 0}),
        (synthetic.cylinder_character, {"radius": -1.0}),
        (synthetic.cylinder_character, {"blend": 1.0}),
        (synthetic.star_character, {"arms": 1}),
        (synthetic.star_character, {"arm_radius": 7.0}),
    ],
)
def test_synthetic_rejects_bad_parameters(make, kwargs):
    with pytest.raises(SettingsError):
        make(**kwargs)


def test_write_bad_gltf_rejects_unknown_kind(tmp_path):
    with pytest.raises(SettingsError, match="unknown bad-file kind"):
        write_bad_gltf(tmp_path / "x.glb", "nonsense")


# ----------------------------------------------------------------------------
# primitive modes, non-indexed primitives, unused meshes (hand-written files)
# ----------------------------------------------------------------------------


def _tiny_gltf(path, primitives, *, unused_mesh=False):
    """A joint node ``root`` (the only joint of one skin) with one rigid mesh per primitive under it.

    `primitives` are ``(mode, positions (n, 3), indices or None)``.
    """
    blob, views, accessors, meshes = bytearray(), [], [], []

    def add(array, component, kind):
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes})
        blob.extend(array.tobytes())
        accessors.append({"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind})
        return len(accessors) - 1

    for mode, positions, indices in primitives:
        prim = {"attributes": {"POSITION": add(np.asarray(positions, "<f4"), 5126, "VEC3")}, "mode": mode}
        if indices is not None:
            prim["indices"] = add(np.asarray(indices, "<u2"), 5123, "SCALAR")
        meshes.append({"name": f"m{len(meshes)}", "primitives": [prim]})
    nodes = [{"name": "root", "children": list(range(1, len(meshes) + 1))}]
    nodes += [{"name": f"n{i}", "mesh": i} for i in range(len(meshes))]
    if unused_mesh:
        meshes.append({"name": "unused", "primitives": meshes[0]["primitives"]})
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "meshes": meshes,
        "skins": [{"joints": [0]}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}],
    }
    path.write_text(json.dumps(doc))
    return path


QUAD = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]  # in the glTF XY plane: upright after loading


def _normals(mesh):
    tri = mesh.vertices[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_triangle_strip_and_fan_are_converted(tmp_path):
    fan = [[2.5, 0.5, 0], [2, 0, 0], [3, 0, 0], [3, 1, 0], [2, 1, 0], [2, 0, 0]]  # beside the strip
    path = _tiny_gltf(tmp_path / "modes.gltf", [(5, QUAD, [0, 1, 2, 3]), (6, fan, None)])
    mesh = load_skinned(path)
    check_invariants(mesh)
    assert mesh.pieces == ["m0/0", "m1/0"]
    assert mesh.n_links == 1 and np.all(mesh.weights == 1.0)
    strip_faces = mesh.piece[mesh.faces[:, 0]] == 0
    assert np.count_nonzero(strip_faces) == 2 and np.count_nonzero(~strip_faces) == 4
    # Strip and fan triangles all face the same way: glTF +Z, which is print -Y.
    np.testing.assert_allclose(_normals(mesh), np.tile([0.0, -1.0, 0.0], (6, 1)), atol=1e-9)


def test_points_and_lines_are_left_out_and_non_indexed_triangles_kept(tmp_path):
    tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    path = _tiny_gltf(
        tmp_path / "mixed.gltf", [(4, tri, None), (0, QUAD, None), (1, QUAD, [0, 1, 2, 3])], unused_mesh=True
    )
    mesh = load_skinned(path)
    assert len(mesh.faces) == 1 and len(mesh.vertices) == 3
    reasons = {lo.name: lo.reason for lo in mesh.left_out}
    assert "points" in reasons["m1/0"] and "lines" in reasons["m2/0"]
    assert "not used by any node" in reasons["unused"]


def test_skin_without_character_is_input_error(tmp_path):
    path = _tiny_gltf(tmp_path / "points.gltf", [(0, QUAD, None)])
    with pytest.raises(InputError, match="no character"):
        load_skinned(path)


# ----------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("kind", BAD_KINDS)
def test_bad_input_is_input_error(tmp_path, kind, suffix):
    path = write_bad_gltf(tmp_path / f"bad{suffix}", kind)
    with pytest.raises(InputError) as caught:
        load_skinned(path)
    message = str(caught.value)
    assert message and "\n" not in message
    assert path.name in message


@pytest.mark.parametrize(
    "kind, words",
    [
        ("not_gltf", "is not a glTF 2.0 file"),
        ("no_skin", "has no skin: sdfjoint needs a skinned mesh"),
        ("nan_positions", "mesh 'body'"),
        ("zero_weights", "5 of"),
        ("joint_out_of_range", "joint index"),
        ("truncated", "truncated"),
        ("lying_size", "declares 1000000000 elements"),
        ("lying_buffer", "declares"),
        ("node_cycle", "node cycle"),
    ],
)
def test_bad_input_messages_say_what_is_wrong(tmp_path, kind, words):
    path = write_bad_gltf(tmp_path / "bad.glb", kind)
    with pytest.raises(InputError, match=words):
        load_skinned(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_skinned(tmp_path / "nothing.glb")
    with pytest.raises(InputError, match="directory"):
        load_skinned(tmp_path)


def test_not_gltf_by_suffix(tmp_path):
    path = tmp_path / "x.stl"
    path.write_text("solid x\nendsolid x\n")
    with pytest.raises(InputError, match=r"^x\.stl is not a glTF 2\.0 file$"):
        load_skinned(path)


def test_corrupted_bytes_never_raise_anything_but_sdfjoint_errors(tmp_path):
    base = synthetic.skinned_cylinder(
        tmp_path / "base.glb", n_links=2, segments=6, rings_per_link=1, rigid_under=1, weight_sets=2, sparse=True,
        weights="uint8",
    ).read_bytes()
    rng = random.Random(1234)
    target = tmp_path / "corrupt.glb"
    for _ in range(300):
        data = bytearray(base)
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        if rng.random() < 0.1:
            data = data[: rng.randrange(len(data))]
        target.write_bytes(bytes(data))
        try:
            load_skinned(target)
        except SdfjointError as exc:
            assert str(exc) and "\n" not in str(exc)


def _glb_json(path):
    data = path.read_bytes()
    length = int.from_bytes(data[12:16], "little")
    return json.loads(data[20 : 20 + length])


# ----------------------------------------------------------------------------
# real models (skipped when /work/shared/models is absent)
# ----------------------------------------------------------------------------


def test_fox(shared_models):
    mesh = load_skinned(shared_models / "Fox.glb")
    check_invariants(mesh)
    assert mesh.n_links == 23
    assert np.count_nonzero(mesh.link_parent < 0) == 1
    assert mesh.link_names[int(np.flatnonzero(mesh.link_parent < 0)[0])] == "b_Root"
    assert sorted(lo.name for lo in mesh.left_out) == sorted(["Outer Base", "Wireframe", "Inner Edges", "Inner Base"])
    assert mesh.info["vertices_before_weld"] == 1728
    assert len(mesh.vertices) < 1728
    assert len(mesh.faces) == 576
    assert mesh.pieces == ["Mesh/0"]
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    # A fox stands on four legs and is longer than it is tall or wide.
    extent = np.ptp(mesh.vertices, axis=0)
    assert extent[2] == pytest.approx(150.0)
    assert extent[1] > extent[2] > extent[0]


def test_robot_expressive(shared_models):
    mesh = load_skinned(shared_models / "RobotExpressive.glb")
    check_invariants(mesh)
    assert mesh.n_links == 43
    assert mesh.info["skins"] == 4
    assert mesh.info["skinned_primitives"] == 4 and mesh.info["rigid_primitives"] == 15
    assert mesh.left_out == []
    assert np.count_nonzero(mesh.link_parent < 0) == 1
    names = mesh.link_names

    def owner(piece):
        w = mesh.weights[mesh.piece == mesh.pieces.index(piece)]
        assert np.all(w.max(axis=1) == 1.0)  # rigid: wholly one link
        return {names[l] for l in w.argmax(axis=1)}

    assert owner("Head_2/0") == {"Head"}  # Head_2 -> Head_1 (not a joint) -> Head
    assert owner("Torso_2/0") == {"Body"}  # Torso (not a joint) -> Body
    assert owner("ArmL/0") == {"UpperArmL"}
    # The skinned hands blend over several links and sit at the ends of the arms.
    for hand, arm in (("HandL_1/0", "ArmL/0"), ("HandR_1/0", "ArmR/0")):
        sel = mesh.piece == mesh.pieces.index(hand)
        assert np.count_nonzero(mesh.weights[sel] > 0, axis=1).max() > 1
        hx = mesh.vertices[sel, 0].mean()
        ax = mesh.vertices[mesh.piece == mesh.pieces.index(arm), 0].mean()
        assert np.sign(hx) == np.sign(ax) and abs(hx) > abs(ax)
