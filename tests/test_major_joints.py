"""Hips, shoulders and neck of a humanoid whose torso is wider than its limbs (issue 11).

The flat cut through such a limb's transition runs on into the wider body; the
joint is then made further along the limb (rig.locate.slide_into_child), and
a limb whose border with the body is split over several links gets one merged
transition (rig.segment). End to end on the synthetic humanoid at 200 mm.
"""

import numpy as np
import pytest

from sdfjoint.pipeline import CarveSettings, run_carve
from sdfjoint.synthetic import skinned_humanoid

HEIGHT = 200.0
VOXEL = 0.25


@pytest.fixture(scope="module")
def apart(tmp_path_factory):
    path = skinned_humanoid(tmp_path_factory.mktemp("humanoid") / "apart.glb", naming="mixamo",
                            thighs_touch=False)
    # issue 11's default joints: the rig preset's deep-hinge knees move along the shin (tests/test_rig_presets_cli)
    return run_carve(path, CarveSettings(height=HEIGHT, voxel=VOXEL, max_error=0.0, rig="none"))


def _built(res) -> dict:
    return {j["child"].split(":")[-1]: j for j in res.report["joints"] if j["accepted"]}


def test_major_joints_are_built_and_pass_their_checks(apart):
    built = _built(apart)
    for side in ("Left", "Right"):
        assert f"{side}UpLeg" in built  # hip
        assert f"{side}Leg" in built  # knee
        assert f"{side}Arm" in built or f"{side}Shoulder" in built  # shoulder
    assert "Neck" in built or "Head" in built
    pc = apart.report["print_checks"]
    assert pc["ok"] and not apart.failed
    checked = {j["child"].split(":")[-1]: j for j in pc["joints"]}
    assert set(checked) == set(built)
    for name in ("LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg"):
        c = checked[name]
        assert c["separate"] and c["gap_ok"] and c["range_ok"] and c["capture_ok"], name
        assert c["gap_mm"] >= 0.3 - VOXEL
    out = apart.report["output"]
    assert out["parts_match"]


def test_joints_moved_off_their_transition_say_how_far(apart):
    built = _built(apart)
    hip = built["LeftUpLeg"]
    assert hip["offset_mm"] > 0  # the pelvis is wider than the thigh at the hip's transition
    assert built["LeftLeg"]["offset_mm"] == 0  # a knee's plane crosses only the leg
    # the moved hip sits below the pelvis, inside the thigh and off the body's midline
    assert hip["center"][0] > 5.0
    from sdfjoint.summary import summary
    from pathlib import Path

    text = summary(apart.report, Path("x.stl"), Path("x.report.json"))
    assert f"moved {hip['offset_mm']:.1f} mm along" in text


def test_mirrored_limbs_get_mirrored_joints(apart):
    built = _built(apart)
    for left in [k for k in built if k.startswith("Left")]:
        right = built.get("Right" + left[4:])
        assert right is not None, left
        assert np.allclose(np.array(built[left]["center"]) * [-1, 1, 1], right["center"], atol=2 * VOXEL), left
        assert built[left]["r"] == pytest.approx(right["r"], rel=0.05)
        assert built[left]["offset_mm"] == pytest.approx(right["offset_mm"], abs=VOXEL)


@pytest.fixture(scope="module")
def touching(tmp_path_factory):
    path = skinned_humanoid(tmp_path_factory.mktemp("humanoid") / "touching.glb", naming="unreal", pose="A",
                            thighs_touch=True)
    return run_carve(path, CarveSettings(height=HEIGHT, voxel=VOXEL, max_error=0.0))


def test_thighs_touching_at_the_crotch_are_cut_apart_not_jointed(touching):
    rep = touching.report
    cuts = rep["contact_cuts"]
    assert [sorted(c["links"]) for c in cuts] == [["thigh_l", "thigh_r"]]
    assert cuts[0]["voxels_removed"] > 0
    assert abs(cuts[0]["normal"][0]) > 0.9  # the cut runs between the thighs, in the body's mid-plane
    crotch = [t for t in rep["transitions"] if sorted((t["parent"], t["child"])) == ["thigh_l", "thigh_r"]]
    assert crotch and not crotch[0]["kept"] and "cut apart" in crotch[0]["reason"]
    assert not [j for j in rep["joints"] if sorted((j["parent"], j["child"])) == ["thigh_l", "thigh_r"]]
    built = {j["child"] for j in rep["joints"] if j["accepted"]}
    assert {"thigh_l", "thigh_r", "calf_l", "calf_r"} <= built  # both hips move: the thighs are apart
    assert rep["rig"]["preset"] == "unreal" and rep["rig"]["major_groups_built"] >= 6
    assert rep["print_checks"]["ok"] and rep["output"]["gap_ok"]
