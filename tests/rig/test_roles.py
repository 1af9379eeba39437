"""Anatomical roles from a rig's names and tree: each common naming, both sides, and rigs that are not humanoids."""

import numpy as np
import pytest

from sdfjoint.rig.roles import PRESETS, ROLES, SIDED_ROLES, BoneRole, RigRoles, bone_words, rig_roles
from sdfjoint.synthetic import HUMANOID_NAMINGS, humanoid_bone_names, humanoid_character, robot_character


def _tree(pairs):
    """Names and parent indices from ``(name, parent name or None)`` pairs."""
    names = [n for n, _ in pairs]
    return names, [-1 if p is None else names.index(p) for _, p in pairs]


def _humanoid_tree(naming, spine_links=3, clavicles=True):
    """The bone names (by key) and tree of the synthetic humanoid (coarsely meshed: only its rig is used)."""
    c = humanoid_character(naming=naming, spine_links=spine_links, clavicles=clavicles, voxel=6.0)
    pairs = [(n, None if p < 0 else c.joint_names[p]) for n, p in zip(c.joint_names, c.joint_parent)]
    return humanoid_bone_names(naming, spine_links=spine_links, clavicles=clavicles), pairs


def _expected_role(key, spine_links):
    if key.startswith("spine"):
        return BoneRole("chest" if key == f"spine{spine_links - 1}" else "spine")
    if key[-2:] in ("_L", "_R"):
        return BoneRole(key[:-2], key[-1])
    return BoneRole(key)


@pytest.mark.parametrize("clavicles", [True, False])
@pytest.mark.parametrize("spine_links", [2, 3])
@pytest.mark.parametrize("naming", HUMANOID_NAMINGS)
def test_every_naming_of_the_synthetic_humanoid_is_recognised(naming, spine_links, clavicles):
    names, pairs = _humanoid_tree(naming, spine_links, clavicles)
    result = rig_roles(*_tree(pairs))
    assert result.preset == naming and not result.failed
    assert result.roles == {name: _expected_role(key, spine_links) for key, name in names.items()}
    for side in "LR":
        for role in ("upper_arm", "forearm", "hand", "thigh", "shin", "foot"):
            assert len(result.bones(role, side)) == 1


MIXAMO = [
    ("Hips", None), ("Spine", "Hips"), ("Spine1", "Spine"), ("Spine2", "Spine1"), ("Neck", "Spine2"),
    ("Head", "Neck"), ("HeadTop_End", "Head"),
    *[(f"{s}{b}", p.format(s=s)) for s in ("Left", "Right") for b, p in (
        ("Shoulder", "Spine2"), ("Arm", "{s}Shoulder"), ("ForeArm", "{s}Arm"), ("Hand", "{s}ForeArm"),
        ("HandThumb1", "{s}Hand"), ("HandThumb2", "{s}HandThumb1"), ("HandIndex1", "{s}Hand"),
        ("HandIndex4", "{s}HandIndex1"), ("UpLeg", "Hips"), ("Leg", "{s}UpLeg"), ("Foot", "{s}Leg"),
        ("ToeBase", "{s}Foot"), ("Toe_End", "{s}ToeBase"))],
]
UNREAL = [
    ("root", None), ("pelvis", "root"), ("spine_01", "pelvis"), ("spine_02", "spine_01"), ("spine_03", "spine_02"),
    ("neck_01", "spine_03"), ("head", "neck_01"), ("ik_foot_root", "root"), ("ik_hand_root", "root"),
    *[(n.format(s=s), p.format(s=s)) for s in "lr" for n, p in (
        ("clavicle_{s}", "spine_03"), ("upperarm_{s}", "clavicle_{s}"), ("upperarm_twist_01_{s}", "upperarm_{s}"),
        ("lowerarm_{s}", "upperarm_{s}"), ("lowerarm_twist_01_{s}", "lowerarm_{s}"), ("hand_{s}", "lowerarm_{s}"),
        ("index_01_{s}", "hand_{s}"), ("thumb_01_{s}", "hand_{s}"), ("thigh_{s}", "pelvis"),
        ("thigh_twist_01_{s}", "thigh_{s}"), ("calf_{s}", "thigh_{s}"), ("calf_twist_01_{s}", "calf_{s}"),
        ("foot_{s}", "calf_{s}"), ("ball_{s}", "foot_{s}"), ("ik_foot_{s}", "ik_foot_root"))],
]
RIGIFY = [
    ("spine", None), *[(f"spine.{k:03d}", "spine" if k == 1 else f"spine.{k - 1:03d}") for k in range(1, 7)],
    *[(n.format(s=s), p.format(s=s)) for s in "LR" for n, p in (
        ("shoulder.{s}", "spine.003"), ("upper_arm.{s}", "shoulder.{s}"), ("forearm.{s}", "upper_arm.{s}"),
        ("hand.{s}", "forearm.{s}"), ("palm.01.{s}", "hand.{s}"), ("f_index.01.{s}", "palm.01.{s}"),
        ("thumb.01.{s}", "palm.01.{s}"), ("breast.{s}", "spine.003"), ("pelvis.{s}", "spine"),
        ("thigh.{s}", "spine"), ("shin.{s}", "thigh.{s}"), ("foot.{s}", "shin.{s}"), ("toe.{s}", "foot.{s}"),
        ("heel.02.{s}", "foot.{s}"))],
]
CC = [
    ("CC_Base_BoneRoot", None), ("CC_Base_Hip", "CC_Base_BoneRoot"), ("CC_Base_Pelvis", "CC_Base_Hip"),
    ("CC_Base_Waist", "CC_Base_Hip"), ("CC_Base_Spine01", "CC_Base_Waist"), ("CC_Base_Spine02", "CC_Base_Spine01"),
    ("CC_Base_NeckTwist01", "CC_Base_Spine02"), ("CC_Base_NeckTwist02", "CC_Base_NeckTwist01"),
    ("CC_Base_Head", "CC_Base_NeckTwist02"), ("CC_Base_FacialBone", "CC_Base_Head"),
    ("CC_Base_JawRoot", "CC_Base_FacialBone"),
    *[(f"CC_Base_{s}_{n}", p if p.startswith("CC") else f"CC_Base_{s}_{p}") for s in "LR" for n, p in (
        ("Eye", "CC_Base_FacialBone"), ("Clavicle", "CC_Base_Spine02"), ("Upperarm", "Clavicle"),
        ("UpperarmTwist01", "Upperarm"), ("Forearm", "Upperarm"), ("ForearmTwist01", "Forearm"),
        ("Hand", "Forearm"), ("Index1", "Hand"), ("Mid1", "Hand"), ("Thumb1", "Hand"), ("Pinky1", "Hand"),
        ("Thigh", "CC_Base_Pelvis"), ("ThighTwist01", "Thigh"), ("Calf", "Thigh"), ("Foot", "Calf"),
        ("ToeBase", "Foot"))],
]
SMPL = [
    ("pelvis", None), ("spine1", "pelvis"), ("spine2", "spine1"), ("spine3", "spine2"), ("neck", "spine3"),
    ("head", "neck"),
    *[(f"{s}_{n}", p if p in ("pelvis", "spine3") else f"{s}_{p}") for s in ("left", "right") for n, p in (
        ("hip", "pelvis"), ("knee", "hip"), ("ankle", "knee"), ("foot", "ankle"), ("collar", "spine3"),
        ("shoulder", "collar"), ("elbow", "shoulder"), ("wrist", "elbow"), ("hand", "wrist"))],
]
BIPED = [
    ("Bip01", None), ("Bip01 Pelvis", "Bip01"), ("Bip01 Spine", "Bip01 Pelvis"), ("Bip01 Spine1", "Bip01 Spine"),
    ("Bip01 Neck", "Bip01 Spine1"), ("Bip01 Head", "Bip01 Neck"),
    *[(f"Bip01 {s} {n}", p if p.startswith("Bip01") else f"Bip01 {s} {p}") for s in "LR" for n, p in (
        ("Clavicle", "Bip01 Neck"), ("UpperArm", "Clavicle"), ("Forearm", "UpperArm"), ("Hand", "Forearm"),
        ("Finger0", "Hand"), ("Thigh", "Bip01 Pelvis"), ("Calf", "Thigh"), ("Foot", "Calf"), ("Toe0", "Foot"))],
]
MAKEHUMAN = [
    ("Root", None), ("Spine1", "Root"), ("Spine2", "Spine1"), ("Spine3", "Spine2"), ("Neck", "Spine3"),
    ("Head", "Neck"),
    *[(f"{n}_{s}", p if p in ("Root", "Spine3") else f"{p}_{s}") for s in "LR" for n, p in (
        ("Clavicle", "Spine3"), ("UpArm", "Clavicle"), ("LoArm", "UpArm"), ("Hand", "LoArm"), ("UpLeg", "Root"),
        ("LoLeg", "UpLeg"), ("Foot", "LoLeg"), ("Toe", "Foot"))],
]


def _sided(name):
    return bone_words(name)[1]


@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1:", ""])
def test_a_full_mixamo_rig(prefix):
    result = rig_roles(*_tree([(prefix + n, None if p is None else prefix + p) for n, p in MIXAMO]))
    assert result.preset == "mixamo"
    r = {n[len(prefix):]: v for n, v in result.roles.items()}
    assert r["Hips"] == BoneRole("hips") and r["Spine1"] == BoneRole("spine") and r["Spine2"] == BoneRole("chest")
    for s, side in (("Left", "L"), ("Right", "R")):
        assert [r[s + b] for b in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase")] == [
            BoneRole(role, side) for role in ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot",
                                              "toe")]
        assert r[s + "HandIndex4"] == r[s + "HandThumb1"] == BoneRole("finger", side)
        assert s + "Toe_End" not in r
    assert "HeadTop_End" not in r


def test_a_full_unreal_mannequin():
    result = rig_roles(*_tree(UNREAL))
    assert result.preset == "unreal"
    r = result.roles
    assert r["pelvis"] == BoneRole("hips") and r["spine_03"] == BoneRole("chest") and r["neck_01"] == BoneRole("neck")
    for s in "lr":
        side = s.upper()
        assert r[f"calf_{s}"] == r[f"calf_twist_01_{s}"] == BoneRole("shin", side)
        assert r[f"upperarm_twist_01_{s}"] == BoneRole("upper_arm", side)
        assert r[f"lowerarm_{s}"] == BoneRole("forearm", side) and r[f"ball_{s}"] == BoneRole("toe", side)
        assert r[f"index_01_{s}"] == BoneRole("finger", side) and f"ik_foot_{s}" not in r
    assert "root" not in r and "ik_hand_root" not in r


@pytest.mark.parametrize("deform", ["", "DEF-"])
def test_a_rigify_metarig_reads_its_generic_spine_from_the_tree(deform):
    result = rig_roles(*_tree([(deform + n, None if p is None else deform + p) for n, p in RIGIFY]))
    assert result.preset == "rigify"
    r = {n[len(deform):]: v for n, v in result.roles.items()}
    spine = [r[f"spine.{k:03d}"].role if k else r["spine"].role for k in range(7)]
    assert spine == ["hips", "spine", "spine", "chest", "neck", "neck", "head"]
    for s in "LR":
        assert r[f"shoulder.{s}"] == BoneRole("clavicle", s) and r[f"shin.{s}"] == BoneRole("shin", s)
        assert r[f"f_index.01.{s}"] == r[f"thumb.01.{s}"] == r[f"palm.01.{s}"] == BoneRole("finger", s)
        assert not {f"breast.{s}", f"pelvis.{s}", f"heel.02.{s}"} & set(r)


def test_a_character_creator_rig():
    result = rig_roles(*_tree(CC))
    assert result.preset == "cc"
    r = result.roles
    assert r["CC_Base_Hip"] == r["CC_Base_Pelvis"] == BoneRole("hips")
    assert r["CC_Base_Waist"] == BoneRole("spine") and r["CC_Base_Spine02"] == BoneRole("chest")
    assert r["CC_Base_NeckTwist01"] == r["CC_Base_NeckTwist02"] == BoneRole("neck")
    for s in "LR":
        assert r[f"CC_Base_{s}_Calf"] == BoneRole("shin", s) and r[f"CC_Base_{s}_Clavicle"] == BoneRole("clavicle", s)
        assert r[f"CC_Base_{s}_ForearmTwist01"] == BoneRole("forearm", s)
        assert r[f"CC_Base_{s}_Mid1"] == BoneRole("finger", s) and f"CC_Base_{s}_Eye" not in r
    assert not {"CC_Base_BoneRoot", "CC_Base_FacialBone", "CC_Base_JawRoot"} & set(r)


def test_a_joint_named_rig_names_bones_by_the_joint_at_their_start():
    result = rig_roles(*_tree(SMPL))
    assert result.preset == "plain"
    r = result.roles
    assert r["pelvis"] == BoneRole("hips") and r["spine3"] == BoneRole("chest")
    for s, side in (("left", "L"), ("right", "R")):
        got = [r[f"{s}_{j}"].role for j in ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist",
                                             "hand")]
        assert got == ["thigh", "shin", "foot", "toe", "clavicle", "upper_arm", "forearm", "hand", "finger"]
        assert {r[f"{s}_{j}"].side for j in ("hip", "shoulder", "wrist")} == {side}


@pytest.mark.parametrize("rig", [BIPED, MAKEHUMAN], ids=["biped", "makehuman"])
def test_descriptive_rigs_are_plain(rig):
    result = rig_roles(*_tree(rig))
    assert result.preset == "plain"
    by_role = {(v.role, v.side): n for n, v in result.roles.items()}
    for side in "LR":
        for role in ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe"):
            assert (role, side) in by_role, (role, side)
            assert _sided(by_role[(role, side)]) == side


def test_the_synthetic_robot_is_plain_without_its_antennae():
    robot = robot_character(edge=6.0)
    result = rig_roles(robot.joint_names, robot.joint_parent)
    assert result.preset == "plain"
    assert result.roles["upper_leg.L"] == BoneRole("thigh", "L") and result.roles["lower_arm.R"] == BoneRole(
        "forearm", "R")
    assert result.roles["torso"] == BoneRole("chest") and "antenna.L" not in result.roles


def test_case_and_separators_do_not_matter():
    lower = rig_roles(*_tree([("mixamorig:" + n.lower(), None if p is None else "mixamorig:" + p.lower())
                              for n, p in MIXAMO]))
    assert lower.preset == "mixamo"
    assert lower.roles["mixamorig:leftupleg"] == BoneRole("thigh", "L")
    assert lower.roles["mixamorig:rightshoulder"] == BoneRole("clavicle", "R")
    upper = rig_roles(*_tree([(n.upper(), None if p is None else p.upper()) for n, p in UNREAL]))
    assert upper.preset == "unreal" and upper.roles["CALF_R"] == BoneRole("shin", "R")


@pytest.mark.parametrize("name, words, side", [
    ("mixamorig:LeftUpLeg", ["up", "leg"], "L"),
    ("mixamorig1:RightForeArm", ["fore", "arm"], "R"),
    ("thigh_l", ["thigh"], "L"),
    ("upper_arm.R", ["upper", "arm"], "R"),
    ("DEF-shin.R.001", ["shin"], "R"),
    ("CC_Base_L_Calf", ["cc", "base", "calf"], "L"),
    ("L_Thigh", ["thigh"], "L"),
    ("Thigh L", ["thigh"], "L"),
    ("UpperArmL", ["upper", "arm"], "L"),
    ("leftupleg", ["upleg"], "L"),
    ("RIGHT_FOOT", ["foot"], "R"),
    ("Bip01 R UpperArm", ["bip", "upper", "arm"], "R"),
    ("spine.003", ["spine"], None),
    ("Hips", ["hips"], None),
])
def test_words_and_side_of_a_name(name, words, side):
    assert bone_words(name) == (words, side)


FOX = [
    ("b_Root", None), ("b_Hip", "b_Root"), ("b_Spine01", "b_Hip"), ("b_Spine02", "b_Spine01"),
    ("b_Neck", "b_Spine02"), ("b_Head", "b_Neck"),
    *[(f"b_{s}{n}", p if p.startswith("b_S") or p == "b_Hip" else f"b_{s}{p}") for s in ("Left", "Right")
      for n, p in (("UpperArm", "b_Spine02"), ("ForeArm", "UpperArm"), ("Hand", "ForeArm"), ("Leg01", "b_Hip"),
                   ("Leg02", "Leg01"), ("Foot01", "Leg02"), ("Foot02", "Foot01"))],
    ("b_Tail01", "b_Hip"), ("b_Tail02", "b_Tail01"), ("b_Tail03", "b_Tail02"),
]


def _without(rig, word):
    kept = [(n, p) for n, p in rig if word not in n]
    names = {n for n, _ in kept}
    return [(n, p if p in names else None) for n, p in kept]


@pytest.mark.parametrize("pairs", [
    FOX,
    [(f"link{k}", None if k == 0 else f"link{k - 1}") for k in range(5)],
    [("hub", None)] + [(f"arm{i}_{k}", "hub" if k == 0 else f"arm{i}_{k - 1}") for i in range(4) for k in range(2)],
    _without(MIXAMO, "Right"),  # one-sided
    [(n, "Hips" if n.endswith("Leg") and not n.endswith("UpLeg") else p) for n, p in MIXAMO],  # shins off the thighs
    [(n, p) for n, p in RIGIFY if n not in ("spine.004", "spine.005", "spine.006")],  # no neck nor head
    [],
], ids=["fox", "chain", "star", "one-sided", "shins-off-thighs", "headless", "empty"])
def test_rigs_that_are_not_humanoids_get_no_preset_and_no_roles(pairs):
    result = rig_roles(*_tree(pairs))
    assert result == RigRoles(None, {}) and result.failed
    assert result.to_json() == {"preset": None, "roles": {}}


def test_the_shared_fox_gets_none_and_the_robot_expressive_plain(shared_models):
    import sdfjoint

    fox = sdfjoint.load(shared_models / "Fox.glb")
    assert rig_roles(fox.link_names, fox.link_parent).preset is None
    robot = sdfjoint.load(shared_models / "RobotExpressive.glb")
    result = rig_roles(robot.link_names, robot.link_parent)
    assert result.preset == "plain"
    assert result.roles["UpperLegL"] == BoneRole("thigh", "L") and result.roles["ShoulderR"] == BoneRole(
        "clavicle", "R")


def test_the_result_is_small_and_serialisable():
    result = rig_roles(*_tree(UNREAL))
    doc = result.to_json()
    assert doc["preset"] == "unreal" and doc["roles"]["thigh_l"] == {"role": "thigh", "side": "L"}
    assert set(PRESETS) == set(HUMANOID_NAMINGS)
    assert {v.role for v in result.roles.values()} <= set(ROLES)
    assert all((v.side is not None) == (v.role in SIDED_ROLES) for v in result.roles.values())
    assert result.role("nope") is None and result.role("head") == BoneRole("head")


def test_bad_trees_raise():
    with pytest.raises(ValueError, match="length"):
        rig_roles(["a", "b"], [-1])
    with pytest.raises(ValueError, match="index"):
        rig_roles(["a", "b"], np.array([-1, 5]))
