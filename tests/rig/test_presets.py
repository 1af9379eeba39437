"""Rig presets (``--rig``): each naming's knees, elbows, hips, shoulders and neck, and which way the hinges fold."""

import math

import numpy as np
import pytest

from sdfjoint.errors import SettingsError
from sdfjoint.joints.frame import joint_frame
from sdfjoint.joints.settings import JointSpec
from sdfjoint.rig.presets import (FOLD_GAMMA_B_DEG, FOLD_GAMMA_F_DEG, FOLD_NARROW_GAMMA_F_DEG, FOLD_TYPE,
                                  HIP_BETA_DEG, NECK_PHI_A_DEG, NECK_PHI_B_DEG, SHOULDER_BETA_DEG, PresetRequest,
                                  fit_request, request_spec, rig_preset)
from sdfjoint.synthetic import HUMANOID_NAMINGS, humanoid_bone_names, humanoid_character

#: the synthetic humanoid faces glTF's +Z, which is the print frame's -Y (glTF (x, y, z) -> (x, -z, y))
FORWARD = np.array([0.0, -1.0, 0.0])


def _print_frame(p):
    p = np.asarray(p, dtype=np.float64)
    return np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1)


def _humanoid(naming, pose="T"):
    """The rig of the synthetic humanoid (coarsely meshed: only its bones are used) and its bone names by key."""
    c = humanoid_character(naming=naming, pose=pose, voxel=6.0)
    return c, humanoid_bone_names(naming)


def _preset(naming, pose="T", mode="auto"):
    c, names = _humanoid(naming, pose)
    return rig_preset(mode, c.joint_names, c.joint_parent, _print_frame(c.joint_origins)), names, c


@pytest.mark.parametrize("pose", ["T", "A"])
@pytest.mark.parametrize("naming", HUMANOID_NAMINGS)
def test_every_naming_gets_the_preset_joint_types(naming, pose):
    preset, names, _ = _preset(naming, pose)
    assert preset.naming == naming and preset.recognised == naming
    for side in "LR":
        for key in ("shin", "forearm"):
            r = preset.request(names[f"{key}_{side}"])
            assert r.keys == {"type": FOLD_TYPE, "gamma_f_deg": FOLD_GAMMA_F_DEG, "gamma_b_deg": FOLD_GAMMA_B_DEG}
            assert r.fold is not None and r.axis_source in ("rest-pose bend", "forward")
        for key, beta in (("thigh", HIP_BETA_DEG), ("upper_arm", SHOULDER_BETA_DEG)):
            assert preset.request(names[f"{key}_{side}"]).keys == {"type": "ball", "beta_deg": beta}
            assert beta > 5.0  # wider than the default ball
        for key in ("foot", "hand", "clavicle"):
            assert preset.request(names[f"{key}_{side}"]) is None  # the defaults
    neck = preset.request(names["neck"])
    assert neck.keys == {"type": "ball", "phi_a_deg": NECK_PHI_A_DEG, "phi_b_deg": NECK_PHI_B_DEG}
    assert np.dot(neck.fold, FORWARD) > 0.99  # φb (nodding) lies along the figure's front
    assert preset.request(names["spine0"]) is None and preset.request(names["hips"]) is None
    text = preset.text()
    assert text.startswith(f"rig preset {naming}: knees and elbows deep hinges γf 140° γb 5°")
    assert "hips balls β 30° and shoulders balls β 10°, neck elliptical 20°×30°" in text


@pytest.mark.parametrize("pose", ["T", "A"])
@pytest.mark.parametrize("naming", ["mixamo", "rigify"])
def test_knees_fold_backwards_and_elbows_forwards(naming, pose):
    preset, names, c = _preset(naming, pose)
    assert np.allclose(preset.forward, FORWARD, atol=1e-6)
    origins = _print_frame(c.joint_origins)
    index = {n: i for i, n in enumerate(c.joint_names)}
    for side in "LR":
        knee, elbow = preset.request(names[f"shin_{side}"]), preset.request(names[f"forearm_{side}"])
        assert np.dot(knee.fold, FORWARD) < -0.9
        assert np.dot(elbow.fold, FORWARD) > 0.9
        # at the joint, with n along the child bone: the frame's f (the forward swing's side) follows the fold
        for key, r in (("shin", knee), ("forearm", elbow)):
            end = {"shin": "foot", "forearm": "hand"}[key]
            n = origins[index[names[f"{end}_{side}"]]] - origins[index[names[f"{key}_{side}"]]]
            spec = JointSpec(f_direction=r.fold).at_normal(n)
            a, _, f = joint_frame(n, math.radians(spec.frame_rotation_deg))
            assert np.dot(f, FORWARD) * (1 if key == "forearm" else -1) > 0.9
            if pose == "T" and key == "forearm":
                assert abs(a[2]) > 0.99  # a T pose's elbow turns about the vertical
    # the synthetic rest pose bends the elbows 3.6° backwards (clear) and the knees 2.3° forwards (not clear)
    assert preset.request(names["forearm_L"]).axis_source == "rest-pose bend"
    assert preset.request(names["shin_L"]).axis_source == "forward"


def test_a_clear_rest_pose_bend_sets_the_fold_and_one_against_the_front_is_noted():
    names = ["hips", "spine", "neck", "upper_arm.L", "forearm.L", "hand.L", "upper_arm.R", "forearm.R", "hand.R",
             "thigh.L", "shin.L", "foot.L", "thigh.R", "shin.R", "foot.R"]
    parents = [-1, 0, 1, 1, 3, 4, 1, 6, 7, 0, 9, 10, 0, 12, 13]
    y = -1.0  # the figure's front (print frame)
    o = np.zeros((len(names), 3))
    o[0], o[1], o[2] = (0, 0, 90), (0, 0, 110), (0, 0, 140)
    for s, x in (("L", 1.0), ("R", -1.0)):
        i = names.index(f"upper_arm.{s}")
        o[i], o[i + 1], o[i + 2] = (15 * x, 0, 130), (40 * x, 0, 130), (64 * x, 0, 130)
        i = names.index(f"thigh.{s}")
        # the left knee bent 10° clearly forwards (folds back); the right bent 10° backwards, against the front
        z = 5.0 * (1 if s == "L" else -1)
        o[i], o[i + 1], o[i + 2] = (10 * x, 0, 88), (10 * x, y * z, 48), (10 * x, 0, 9)
    preset = rig_preset("auto", names, parents, o)
    left, right = preset.request("shin.L"), preset.request("shin.R")
    assert left.axis_source == right.axis_source == "rest-pose bend" and left.bend_deg > 10
    assert np.dot(left.fold, [0, y, 0]) < -0.99 and not left.notes
    assert np.dot(right.fold, [0, y, 0]) > 0.99 and "towards the figure's front" in right.notes[0]


def test_rig_none_asks_nothing_and_a_forced_naming_must_match():
    c, names = _humanoid("mixamo")
    none = rig_preset("none", c.joint_names, c.joint_parent)
    assert none.naming is None and none.recognised == "mixamo" and not none.requests
    assert none.text() == "no rig preset (--rig none): default joints"
    forced = rig_preset("mixamo", c.joint_names, c.joint_parent)
    assert forced.naming == "mixamo" and forced.requests
    with pytest.raises(SettingsError, match=r"^rig unreal: the rig's bone names are not the unreal naming "
                                            r"\(it reads as mixamo\); presets: auto, none, mixamo, unreal"):
        rig_preset("unreal", c.joint_names, c.joint_parent)
    with pytest.raises(SettingsError, match="rig must be one of"):
        rig_preset("maya", c.joint_names, c.joint_parent)
    # a rig that is no humanoid: auto asks nothing
    other = rig_preset("auto", ["root", "tail1", "tail2"], [-1, 0, 1])
    assert other.naming is None and not other.requests and "no humanoid naming" in other.text()


KNEE = PresetRequest("LeftLeg", "shin", "L", "knee", {"type": FOLD_TYPE, "gamma_f_deg": 140.0, "gamma_b_deg": 5.0},
                     fold=(0.0, 1.0, 0.0), axis_source="forward")
HIP = PresetRequest("LeftUpLeg", "thigh", "L", "hip", {"type": "ball", "beta_deg": 30.0})


def test_the_bone_s_own_settings_override_the_preset_key_by_key():
    default = JointSpec(beta_deg=5.0)
    spec = request_spec(KNEE, default, {})
    assert spec.type == FOLD_TYPE and spec.gamma_f_deg == 140.0 and spec.f_direction == (0.0, 1.0, 0.0)
    spec = request_spec(KNEE, default, {"frame_rotation_deg": 30.0, "gamma_f_deg": 120.0})
    assert spec.f_direction is None and spec.frame_rotation_deg == 30.0 and spec.gamma_f_deg == 120.0
    assert spec.at_normal(np.array([0.0, 0.0, -1.0])).frame_rotation_deg == 30.0  # the file's rotation stays
    assert request_spec(HIP, default, {"type": "hinge"}).type == "hinge"


def test_a_request_too_wide_for_its_location_is_narrowed_and_else_the_default_is_built():
    tried = []

    def build(spec):  # a location that makes balls up to β = 12°, and no hinge
        tried.append(spec)
        ok = spec.type == "ball" and spec.beta_deg <= 12.0
        return None, (object() if ok else None), ("" if ok else "too weak")

    spec, made, fit = fit_request(HIP, JointSpec(beta_deg=5.0), {}, build)
    assert made[1] is not None and spec.beta_deg <= 12.0 and spec.beta_deg >= 30.0 * 3 / 8
    assert fit.asked["beta_deg"] == 30.0 and fit.built["beta_deg"] == spec.beta_deg
    assert fit.note.startswith("beta 30° -> ") and "too weak" in fit.note
    spec, made, fit = fit_request(KNEE, JointSpec(beta_deg=5.0), {}, build)
    assert spec.type == "ball" and spec.beta_deg == 5.0 and made[1] is not None
    assert "deep hinge cannot be made here" in fit.note and fit.built["type"] == "ball"
    # a range the bone's table sets is not narrowed
    spec, made, fit = fit_request(HIP, JointSpec(beta_deg=5.0), {"beta_deg": 20.0}, build)
    assert made[1] is None and spec.beta_deg == 20.0 and fit.built is None


def test_requests_give_way_where_collisions_exclude_a_joint_of_their_group():
    from sdfjoint.carving.collisions import JointOutcome

    preset, names, _ = _preset("unreal", "A")
    shoulder, elbow, hand = names["upper_arm_L"], names["forearm_L"], names["hand_L"]
    outcomes = [JointOutcome(0, 5.0, 4.0, 20.0, 12.0, "resolved", (4,)),
                JointOutcome(1, 5.0, 3.0, 20.0, 9.0, "excluded", (4,), "too weak"),
                JointOutcome(2, 4.0, 4.0, 12.0, 12.0, "free")]
    fewer = preset.give_way(outcomes, [shoulder, elbow, hand])
    assert set(fewer.withdrawn) == {shoulder}  # the wider ball gives way first, the fold stays
    assert fewer.request(shoulder) is None and fewer.request(elbow) is not None
    assert fewer.requests[shoulder] == preset.requests[shoulder]  # still listed as asked
    narrower = fewer.give_way(outcomes, [shoulder, elbow, hand])  # then the fold swings less
    assert set(narrower.withdrawn) == {shoulder} and set(narrower.narrowed) == {elbow}
    assert narrower.request(elbow).keys["gamma_f_deg"] == FOLD_NARROW_GAMMA_F_DEG < FOLD_GAMMA_F_DEG
    assert narrower.requests[elbow].keys["gamma_f_deg"] == FOLD_GAMMA_F_DEG  # as asked
    again = narrower.give_way(outcomes, [shoulder, elbow, hand])
    assert set(again.withdrawn) == {shoulder, elbow} and "excluded " + elbow in again.withdrawn[elbow]
    assert again.request(elbow) is None
    assert again.give_way(outcomes, [shoulder, elbow, hand]) is None
    assert preset.give_way([o for o in outcomes if o.status != "excluded"], [shoulder, hand]) is None


def test_the_animations_range_lies_over_the_preset_and_under_the_bone_s_own_keys(tmp_path):
    """Precedence: a bone's table > --ranges-from-animation > the preset > the defaults."""
    from sdfjoint.io.animation import read_motion
    from sdfjoint.io.load import load_skinned
    from sdfjoint.rig.animation import animation_range, fit_range, joint_motion
    from sdfjoint.synthetic import cylinder_character, write_character
    from sdfjoint.synthetic.animation import Animation, swing

    path = write_character(tmp_path / "anim.glb", cylinder_character(n_links=3, segments=8, rings_per_link=2),
                           animations=[Animation("bend", [swing(1, (1.0, 0.0, 0.0), [0, 50])])])
    mesh = load_skinned(path)
    rng = animation_range(joint_motion(read_motion(path, mesh.link_node, mesh.link_names), 0, 1),
                          np.array([0.0, 0.0, 1.0]))

    def build(spec):
        return None, object(), ""

    base = KNEE.over(JointSpec(beta_deg=5.0, bumps=2))
    spec, _ = fit_range(rng, base, {}, build)
    assert spec.type == "hinge" and spec.gamma_f_deg == pytest.approx(50.0, abs=0.5)  # the animations' hinge
    assert spec.f_direction is None and spec.frame_rotation_deg == rng.frame_rotation_deg  # ... and its axis
    assert spec.bumps == 2  # keys neither sets stay the defaults'
    spec, _ = fit_range(rng, base, {"type": FOLD_TYPE, "gamma_f_deg": 120.0}, build)
    assert spec.type == FOLD_TYPE and spec.gamma_f_deg == 120.0  # the bone's own table over both
