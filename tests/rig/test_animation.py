"""Joint types, ranges and hinge axes from keyframed animations with known answers (sdfjoint.rig.animation)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sdfjoint.io.animation import read_motion
from sdfjoint.io.load import load_skinned
from sdfjoint.joints.frame import joint_frame
from sdfjoint.joints.registry import joint_type
from sdfjoint.joints.settings import JointSpec
from sdfjoint.rig.animation import HINGE_SPREAD, animation_range, fit_range, joint_motion
from sdfjoint.synthetic import cylinder_character, write_character
from sdfjoint.synthetic.animation import Animation, RotationKeys, cone, swing

CHAIN = cylinder_character(n_links=3, segments=8, rings_per_link=2)
#: the chain runs along glTF +Y, the print frame's +Z: every joint's n
N = np.array([0.0, 0.0, 1.0])


def _print(v):
    """glTF (x, y, z) -> print frame (x, -z, y)."""
    x, y, z = v
    return np.array([x, -z, y], dtype=float) / np.linalg.norm(v)


def _angle(a, b):
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b))))))


def _motions(tmp_path, animations, seed=0):
    path = write_character(tmp_path / "anim.glb", CHAIN, seed=seed, animations=animations)
    mesh = load_skinned(path)
    return read_motion(path, mesh.link_node, mesh.link_names)


@pytest.mark.parametrize("interpolation", ["LINEAR", "STEP", "CUBICSPLINE"])
@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 1.0)])
def test_a_swing_about_one_axis_is_a_hinge_with_that_axis_and_range(tmp_path, axis, interpolation):
    motion = _motions(tmp_path, [Animation("bend", [swing(1, axis, [0, -12, 25, 70, 40, 0],
                                                          interpolation=interpolation)])], seed=5)
    jm = joint_motion(motion, 0, 1)
    assert jm.kind == "hinge" and jm.spread < 0.01 and jm.child == "link1" and jm.parent == "link0"
    rng = animation_range(jm, N)
    assert rng.type == "hinge" and rng.clamped == [] and rng.notes == []
    # the larger swing is forward: a is the axis itself (positive turns reach 70°)
    assert _angle(rng.axis, _print(axis)) < 1.0 and float(rng.axis @ _print(axis)) > 0
    assert rng.gamma_f_deg == pytest.approx(70.0, abs=0.5)
    assert rng.gamma_b_deg == pytest.approx(12.0, abs=0.5)
    assert rng.axis_tilt_deg < 1.0
    # the joint frame the hinge is built in turns about that axis: a of [a, n, f] at frame_rotation_deg
    a, n, f = joint_frame(N, math.radians(rng.frame_rotation_deg))
    assert _angle(a, rng.axis) < 0.5 and float(a @ rng.axis) > 0.99


def test_the_hinge_range_is_the_swing_of_n_about_the_projected_axis(tmp_path):
    """An axis 45° out of the plane ⊥ n: the hinge turns about its projection, and the report says so."""
    motion = _motions(tmp_path, [Animation("bend", [swing(1, (1.0, 1.0, 0.0), [0, 60])])])
    rng = animation_range(joint_motion(motion, 0, 1), N)
    assert rng.type == "hinge" and rng.axis_tilt_deg == pytest.approx(45.0, abs=0.5)
    assert _angle(rng.axis, [1.0, 0.0, 0.0]) < 0.5
    assert any("45° out of the plane ⊥ n" in x for x in rng.notes)
    # n turned 60° about (x + z)/√2 in the print frame tilts by atan2(sin 60°/√2, ...) about x
    r = joint_motion(motion, 0, 1).rotations[-1]
    moved = r.apply(N)
    assert rng.gamma_f_deg == pytest.approx(math.degrees(math.atan2(-moved[1], moved[2])), abs=0.1)
    assert 35.0 < rng.gamma_f_deg < 60.0


def test_a_twist_about_the_bone_is_a_ball_not_a_hinge(tmp_path):
    motion = _motions(tmp_path, [Animation("twist", [swing(1, (0.0, 1.0, 0.0), [0, 40, -40])])])
    jm = joint_motion(motion, 0, 1)
    assert jm.kind == "hinge"  # one axis ...
    rng = animation_range(jm, N)
    assert rng.type == "ball" and "turns mostly about n itself" in rng.why  # ... but it is n
    assert rng.beta_deg < 0.1 and rng.axis_tilt_deg > 89.0


def test_rotations_about_two_axes_make_a_ball_with_the_opening_seen(tmp_path):
    motion = _motions(tmp_path, [Animation("wave", [cone(2, (0.0, 1.0, 0.0), 25.0, keys=12)])])
    jm = joint_motion(motion, 1, 2)
    assert jm.kind == "ball" and jm.spread > 0.9
    rng = animation_range(jm, N)
    assert rng.type == "ball" and rng.beta_deg == pytest.approx(25.0, abs=0.1)
    assert rng.opening_seen_deg == rng.beta_deg


def test_the_threshold_between_hinge_and_ball(tmp_path):
    """A swing of 60° with an off-axis wobble: below HINGE_SPREAD a hinge, above it a ball."""
    def animated(wobble):
        keys = swing(1, (1.0, 0.0, 0.0), [0, 20, 40, 60, 40, 20, 0])
        side = swing(1, (0.0, 0.0, 1.0), [0, wobble, -wobble, wobble, -wobble, wobble, 0])
        keys.rotations = np.einsum("kij,kjl->kil", side.rotations, keys.rotations)
        return joint_motion(_motions(tmp_path, [Animation("walk", [keys])]), 0, 1)

    small, large = animated(4.0), animated(20.0)
    assert small.spread < HINGE_SPREAD < large.spread
    assert small.kind == "hinge" and large.kind == "ball"
    assert animation_range(large, N).beta_deg == pytest.approx(
        max(math.degrees(math.acos(np.clip(r.apply(N) @ N, -1, 1))) for r in large.rotations), abs=1e-6)


def test_several_animations_are_pooled(tmp_path):
    motion = _motions(tmp_path, [Animation("walk", [swing(1, (1.0, 0.0, 0.0), [0, 30])]),
                                 Animation("run", [swing(1, (1.0, 0.0, 0.0), [0, -15, 55])]),
                                 Animation("tail", [swing(2, (0.0, 0.0, 1.0), [0, 10])])])
    jm = joint_motion(motion, 0, 1)
    assert jm.animations == ("animation 0 ('walk')", "animation 1 ('run')")
    rng = animation_range(jm, N)
    assert (rng.gamma_f_deg, rng.gamma_b_deg) == pytest.approx((55.0, 15.0), abs=0.1)


def test_bones_without_keys_keep_their_settings_and_still_bones_are_still(tmp_path):
    motion = _motions(tmp_path, [Animation("a", [RotationKeys(1, [0.0, 1.0], [np.eye(3)] * 2)])])
    assert joint_motion(motion, 1, 2) is None  # no channel between link1 and link2
    jm = joint_motion(motion, 0, 1)
    assert jm.kind == "still" and jm.largest_deg < 1e-3
    assert animation_range(jm, N).type == "ball" and animation_range(jm, N).beta_deg < 1e-3


def test_ranges_beyond_the_design_are_clamped_and_reported(tmp_path):
    motion = _motions(tmp_path, [Animation("fold", [swing(1, (1.0, 0.0, 0.0), [0, 170])]),
                                 Animation("wave", [cone(2, (0.0, 1.0, 0.0), 85.0)])])
    hinge = animation_range(joint_motion(motion, 0, 1), N)
    top = joint_type("deep_hinge").max_range_deg
    assert hinge.type == "deep_hinge"  # beyond the plain hinge's swing
    assert hinge.gamma_f_seen_deg == pytest.approx(170.0, abs=0.1) and hinge.gamma_f_deg == top
    assert hinge.clamped == [f"γf 170.0° -> {top:g}°: the deep_hinge design is built up to {top:g}°"]
    ball = animation_range(joint_motion(motion, 1, 2), N)
    assert ball.opening_seen_deg == pytest.approx(85.0, abs=0.1)
    assert ball.beta_deg == joint_type("ball").max_range_deg and len(ball.clamped) == 1


def test_fit_range_finds_the_largest_range_that_can_be_made_and_the_file_overrides(tmp_path):
    motion = _motions(tmp_path, [Animation("wave", [cone(2, (0.0, 1.0, 0.0), 50.0)])])
    jm = joint_motion(motion, 1, 2)
    tried = []

    def build(spec):  # a location that takes balls up to β = 30°
        tried.append(spec.beta_deg)
        ok = spec.type == "ball" and spec.beta_deg <= 30.0
        return SimpleNamespace(feasible=ok), ("hull" if ok else None), ("" if ok else "too wide here")

    rng = animation_range(jm, N)
    spec, (joint, built, why) = fit_range(rng, JointSpec(), {}, build)
    assert built == "hull" and 30.0 - 50.0 / 64 <= spec.beta_deg <= 30.0 and rng.beta_deg == spec.beta_deg
    assert rng.clamped == [f"β 50.0° -> {spec.beta_deg:.1f}°: the ball of the range seen cannot be made "
                           "here (too wide here)"]
    # the settings file's keys win, and a range it sets is not refitted
    rng = animation_range(jm, N)
    spec, (joint, built, why) = fit_range(rng, JointSpec(), {"beta_deg": 40.0}, build)
    assert spec.beta_deg == 40.0 and built is None and why == "too wide here" and rng.overridden == ("beta_deg",)
    rng = animation_range(jm, N)
    spec, _ = fit_range(rng, JointSpec(), {"type": "hinge", "gamma_b_deg": 7.0}, build)
    assert spec.type == "hinge" and spec.gamma_b_deg == 7.0 and spec.gamma_f_deg == rng.gamma_f_deg
    assert rng.overridden == ("type", "gamma_b_deg")
    # an elliptical opening of [defaults] gives way to the opening seen; the bone's own one does not
    ellipse = JointSpec(phi_a_deg=10.0, phi_b_deg=5.0)
    spec, _ = fit_range(animation_range(jm, N), ellipse, {}, build)
    assert not spec.elliptical and spec.beta_deg <= 30.0
    spec, _ = fit_range(animation_range(jm, N), ellipse, {"phi_a_deg": 12.0}, build)
    assert spec.elliptical and (spec.phi_a_deg, spec.phi_b_deg) == (12.0, 5.0)


def test_transition_motions_warn_where_there_is_nothing_to_read(tmp_path):
    from sdfjoint.rig.animation import transition_motions
    from sdfjoint.rig.segment import segment

    warnings = []
    assert transition_motions(tmp_path / "robot.fbx", None, None, warnings) == (None, {})
    assert warnings == ["ranges from the animations are read from glTF files; robot.fbx is read through assimp, "
                        "so every joint keeps its settings"]
    for animations, moving in (([], set()), ([Animation("bend", [swing(2, (1.0, 0.0, 0.0), [0, 30])])], {"link2"})):
        path = write_character(tmp_path / "chain.glb", CHAIN, animations=animations)
        mesh = load_skinned(path)
        seg = segment(mesh)
        warnings = []
        motion, motions = transition_motions(path, mesh, seg, warnings)
        assert {m.child for m in motions.values()} == moving
        assert all(seg.transitions[i].kept and mesh.link_names[seg.transitions[i].child] == m.child
                   for i, m in motions.items())
        assert warnings == ([] if animations else
                            ["chain.glb has no animation with rotation keys on its skeleton (0 animations): every "
                             "joint keeps its settings"])


def test_a_swing_beyond_the_hinge_asks_for_the_deep_hinge_and_one_within_it_for_the_hinge(tmp_path):
    motion = _motions(tmp_path, [Animation("knee", [swing(1, (1.0, 0.0, 0.0), [0, 120])]),
                                 Animation("nod", [swing(2, (1.0, 0.0, 0.0), [0, 60])])])
    deep = animation_range(joint_motion(motion, 0, 1), N)
    assert deep.type == "deep_hinge" and deep.gamma_f_deg == pytest.approx(120.0, abs=0.1) and not deep.clamped
    assert joint_type("hinge").max_range_deg < 120.0 <= joint_type("deep_hinge").max_range_deg
    assert "deep hinge" in deep.why
    plain = animation_range(joint_motion(motion, 1, 2), N)
    assert plain.type == "hinge" and plain.gamma_f_deg == pytest.approx(60.0, abs=0.1)
