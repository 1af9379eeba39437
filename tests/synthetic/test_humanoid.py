"""The procedural rigged humanoid: a closed, mirror-symmetric figure with a wide torso and blended weights."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import sdfjoint
from sdfjoint.errors import SettingsError
from sdfjoint.rig.segment import segment
from sdfjoint.synthetic import HUMANOID_NAMINGS, humanoid_bone_names, humanoid_character, skinned_humanoid

VOXEL = 1.5  # mm: coarse, quick, and still finer than the forearm's radius


@pytest.fixture(scope="module", params=["T", "A"])
def figure(request):
    return request.param, humanoid_character(pose=request.param, voxel=VOXEL)


def _index(character, naming="mixamo", **options):
    names = humanoid_bone_names(naming, **options)
    return {key: character.joint_names.index(name) for key, name in names.items()}


def _mirror_permutation(character, index):
    swap = np.arange(character.n_joints)
    for key, j in index.items():
        if key.endswith("_L"):
            swap[j], swap[index[key[:-2] + "_R"]] = index[key[:-2] + "_R"], j
    return swap


def test_the_surface_is_closed_outward_and_one_piece(figure):
    _, c = figure
    mesh = trimesh.Trimesh(c.vertices, c.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert len(trimesh.graph.connected_components(mesh.edges)) == 1
    assert np.isclose(c.vertices[:, 1].max(), 170.0, atol=VOXEL) and 0 <= c.vertices[:, 1].min() < VOXEL


def test_vertices_weights_and_bones_are_mirror_images(figure):
    _, c = figure
    index = _index(c)
    swap = _mirror_permutation(c, index)
    mirrored = c.vertices * [-1.0, 1.0, 1.0]
    dist, partner = cKDTree(c.vertices).query(mirrored)
    assert dist.max() < 1e-9
    assert np.abs(c.weights[partner] - c.weights[:, swap]).max() < 1e-9
    assert np.abs(c.joint_origins[swap] - c.joint_origins * [-1.0, 1.0, 1.0]).max() < 1e-9
    parent_of_mirror = np.where(c.joint_parent >= 0, swap[np.maximum(c.joint_parent, 0)], -1)
    assert np.array_equal(c.joint_parent[swap], parent_of_mirror)
    # the triangles map onto triangles (reversed, as a mirror turns orientation)
    faces = {tuple(sorted(f)) for f in c.faces.tolist()}
    assert {tuple(sorted(f)) for f in partner[c.faces].tolist()} == faces


def test_weights_are_a_partition_of_unity_blended_across_each_joint(figure):
    _, c = figure
    assert c.weights.min() >= 0
    assert np.abs(c.weights.sum(axis=1) - 1).max() < 1e-12
    for j in range(1, c.n_joints):
        p = c.joint_parent[j]
        both = (c.weights[:, j] > 0.2) & (c.weights[:, p] > 0.2)
        assert both.sum() >= 8, (c.joint_names[j], int(both.sum()))


def _limb_width(c, index, key):
    """Diameter of the limb's surface (its bone's vertices) in a 2 mm slab across the middle of the bone."""
    j = index[key]
    child = int(np.flatnonzero(c.joint_parent == j)[0])
    a, b = c.joint_origins[j], c.joint_origins[child]
    axis = (b - a) / np.linalg.norm(b - a)
    q = c.vertices - (a + b) / 2
    along = q @ axis
    radial = np.linalg.norm(q - np.outer(along, axis), axis=1)
    near = (np.abs(along) < 1.0) & (np.argmax(c.weights, axis=1) == j)
    assert near.sum() > 10
    return 2 * radial[near].max()


def test_the_torso_is_more_than_twice_as_wide_as_any_limb(figure):
    _, c = figure
    index = _index(c)
    labels = np.argmax(c.weights, axis=1)
    torso = np.isin(labels, [index[k] for k in ("hips", "spine0", "spine1", "spine2")])
    torso_width = float(np.ptp(c.vertices[torso, 0]))
    hips_width = float(np.ptp(c.vertices[labels == index["hips"], 0]))
    widths = {k: _limb_width(c, index, f"{k}_L") for k in ("upper_arm", "forearm", "thigh", "shin")}
    assert torso_width > 2 * max(widths.values()), (torso_width, widths)
    assert hips_width > 2 * widths["thigh"], (hips_width, widths)


def test_arms_enter_at_the_sides_of_the_chest_and_legs_at_the_pelvis(figure):
    _, c = figure
    index = _index(c)
    labels = np.argmax(c.weights, axis=1)
    edges = np.concatenate([c.faces[:, [0, 1]], c.faces[:, [1, 2]], c.faces[:, [2, 0]]])
    touching = {frozenset(p) for p in labels[edges].tolist() if p[0] != p[1]}
    for side in "LR":
        assert frozenset((index["hips"], index[f"thigh_{side}"])) in touching
        assert frozenset((index["spine2"], index[f"clavicle_{side}"])) in touching
        assert frozenset((index[f"clavicle_{side}"], index[f"upper_arm_{side}"])) in touching
    chest = c.vertices[labels == index["spine2"]]
    shoulder = c.joint_origins[index["upper_arm_L"]]
    assert 0.7 * chest[:, 0].max() < shoulder[0] < chest[:, 0].max()  # at the side, inside the chest's width
    assert chest[:, 1].min() < shoulder[1] < chest[:, 1].max()
    hip = c.joint_origins[index["thigh_L"]]
    pelvis = c.vertices[labels == index["hips"]]
    assert 0 < hip[0] < pelvis[:, 0].max() and pelvis[:, 1].min() < hip[1] < pelvis[:, 1].max()


def test_a_pose_turns_the_arms_45_degrees_down():
    for pose, angle in (("T", 0.0), ("A", 45.0)):
        c = humanoid_character(pose=pose, voxel=3.0)
        index = _index(c)
        d = c.joint_origins[index["hand_L"]] - c.joint_origins[index["upper_arm_L"]]
        assert np.degrees(np.arctan2(-d[1], d[0])) == pytest.approx(angle, abs=1e-9)


def test_the_rest_pose_bends_elbows_backwards_and_knees_forwards(figure):
    _, c = figure
    index = _index(c)
    for side in "LR":
        o = {k: c.joint_origins[index[f"{k}_{side}"]] for k in ("upper_arm", "forearm", "hand", "thigh", "shin",
                                                                 "foot")}
        elbow_off_line = o["forearm"] - (o["upper_arm"] + o["hand"]) / 2
        knee_off_line = o["shin"] - (o["thigh"] + o["foot"]) / 2
        assert elbow_off_line[2] < -0.5 and knee_off_line[2] > 0.5  # the figure faces +z


@pytest.mark.parametrize("touch", [True, False])
def test_thighs_overlap_at_the_crotch_only_when_asked(touch, tmp_path):
    c = humanoid_character(thighs_touch=touch, voxel=VOXEL)
    index = _index(c)
    # the surface crosses the mid-plane between the thighs just below the pelvis only where they overlap
    crotch = (np.abs(c.vertices[:, 0]) < 1.0) & (c.vertices[:, 1] > 72) & (c.vertices[:, 1] < 79)
    assert crotch.any() == touch
    labels = np.argmax(c.weights, axis=1)
    pairs = {frozenset(p) for p in labels[c.faces[:, [0, 1]]].tolist()} | \
        {frozenset(p) for p in labels[c.faces[:, [1, 2]]].tolist()}
    assert (frozenset((index["thigh_L"], index["thigh_R"])) in pairs) == touch
    # the loaded figure's segmentation has a thigh-to-thigh transition exactly when they touch (§5.1)
    mesh = sdfjoint.load(skinned_humanoid(tmp_path / "h.glb", thighs_touch=touch, voxel=3.0), height=170)
    names = humanoid_bone_names("mixamo")
    thighs = {mesh.link_names.index(names["thigh_L"]), mesh.link_names.index(names["thigh_R"])}
    assert any({t.parent, t.child} == thighs for t in segment(mesh).transitions) == touch


@pytest.mark.parametrize("naming", HUMANOID_NAMINGS)
def test_the_glb_loads_with_the_naming_s_bones(naming, tmp_path):
    path = skinned_humanoid(tmp_path / f"{naming}.glb", naming=naming, voxel=3.0)
    mesh = sdfjoint.load(path, height=200)
    names = humanoid_bone_names(naming)
    assert set(mesh.link_names) == set(names.values()) and mesh.n_links == 20
    by_name = dict(zip(mesh.link_names, mesh.link_parent))
    assert mesh.link_names[by_name[names["shin_R"]]] == names["thigh_R"]
    assert mesh.link_names[by_name[names["clavicle_L"]]] == names["spine2"]
    assert by_name[names["hips"]] == -1
    assert np.abs(mesh.weights.sum(axis=1) - 1).max() < 1e-5
    assert np.ptp(mesh.vertices[:, 2]) == pytest.approx(200, abs=1e-3)
    # print frame: glTF's +X (the figure's left) stays +X
    left = mesh.link_names.index(names["hand_L"])
    assert mesh.vertices[np.argmax(mesh.weights, axis=1) == left, 0].min() > 0


def test_names_of_each_naming():
    mixamo = humanoid_bone_names("mixamo")
    assert mixamo["hips"] == "mixamorig:Hips" and mixamo["thigh_L"] == "mixamorig:LeftUpLeg"
    assert mixamo["shin_R"] == "mixamorig:RightLeg" and mixamo["spine2"] == "mixamorig:Spine2"
    unreal = humanoid_bone_names("unreal")
    assert (unreal["hips"], unreal["shin_L"], unreal["forearm_R"]) == ("pelvis", "calf_l", "lowerarm_r")
    rigify = humanoid_bone_names("rigify")
    assert (rigify["hips"], rigify["neck"], rigify["head"], rigify["clavicle_L"]) == \
        ("spine", "spine.004", "spine.005", "shoulder.L")
    cc = humanoid_bone_names("cc")
    assert (cc["hips"], cc["neck"], cc["upper_arm_L"]) == ("CC_Base_Hip", "CC_Base_NeckTwist01", "CC_Base_L_Upperarm")
    plain = humanoid_bone_names("plain")
    assert (plain["thigh_L"], plain["shin_L"], plain["foot_L"], plain["hand_R"]) == \
        ("left_hip", "left_knee", "left_ankle", "right_wrist")
    two = humanoid_bone_names("unreal", spine_links=2, clavicles=False)
    assert "clavicle_L" not in two and two["spine1"] == "spine_02" and "spine2" not in two


def test_two_spine_links_and_no_clavicles():
    c = humanoid_character(spine_links=2, clavicles=False, voxel=3.0)
    index = _index(c, spine_links=2, clavicles=False)
    assert c.n_joints == 17  # hips, 2 spine links, neck, head and 6 bones a side
    assert c.joint_parent[index["upper_arm_L"]] == index["spine1"]
    assert c.joint_parent[index["neck"]] == index["spine1"]


def test_height_and_unit():
    mm = humanoid_character(height=180.0, voxel=3.0)
    m = humanoid_character(height=180.0, voxel=3.0, unit="m")
    assert mm.vertices[:, 1].max() == pytest.approx(180.0, abs=3.0)
    assert np.allclose(m.vertices * 1e3, mm.vertices) and np.allclose(m.joint_origins * 1e3, mm.joint_origins)
    assert np.array_equal(m.faces, mm.faces) and np.allclose(m.weights, mm.weights)


@pytest.mark.parametrize("options", [{"naming": "maya"}, {"pose": "X"}, {"unit": "cm"}, {"spine_links": 4},
                                     {"height": -1.0}, {"blend": 1.0}, {"voxel": 0.0},
                                     {"voxel": 9.0}])
def test_bad_options_raise(options):
    with pytest.raises(SettingsError):
        humanoid_character(**options)
