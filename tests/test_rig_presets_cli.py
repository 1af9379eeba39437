"""``sdfjoint carve --rig``: a forced naming the rig lacks is one line and exit 2; auto and none end to end."""

import json

import numpy as np
import pytest

from sdfjoint.cli import main
from sdfjoint.pipeline import CarveSettings, run_carve
from sdfjoint.synthetic import skinned_humanoid

#: the synthetic humanoid faces glTF's +Z, the print frame's -Y
FORWARD = np.array([0.0, -1.0, 0.0])


@pytest.fixture(scope="module")
def mixamo(tmp_path_factory):
    return skinned_humanoid(tmp_path_factory.mktemp("rig") / "mixamo.glb", naming="mixamo", pose="T")


def test_a_forced_naming_the_rig_does_not_have_is_one_line_and_exit_2(mixamo, tmp_path, capsys):
    out = tmp_path / "x.stl"
    rc = main(["carve", str(mixamo), "-o", str(out), "--rig", "unreal", "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists() and not (tmp_path / "x.report.json").exists()
    assert len(err) == 1
    assert err[0].startswith("sdfjoint: error: --rig unreal: the rig's bone names are not the unreal naming "
                             "(it reads as mixamo); presets: auto, none, mixamo, unreal, rigify, cc, plain")
    rc = main(["carve", str(mixamo), "-o", str(out), "--rig", "maya", "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--rig must be one of auto, none" in err[0]


def test_the_default_preset_builds_knees_as_deep_hinges_folding_backwards(mixamo, tmp_path):
    """End to end at 200 mm (issue 12): the knees fold backwards, elbows built as deep hinges forwards."""
    from pathlib import Path

    from sdfjoint.joints.frame import joint_frame
    from sdfjoint.summary import summary

    toml = tmp_path / "j.toml"
    toml.write_text('[joints."mixamorig:LeftLeg"]\nframe_rotation_deg = 10.0\n')
    res = run_carve(mixamo, CarveSettings(height=200.0, voxel=0.25, max_error=0.0, joints_file=str(toml),
                                          **_file(toml)))
    rep = res.report
    assert not res.failed and rep["print_checks"]["ok"]
    built = {j["child"].split(":")[-1]: j for j in rep["joints"] if j["accepted"]}
    rp = rep["rig_preset"]
    assert rp["mode"] == "auto" and rp["preset"] == "mixamo" and rep["settings"]["rig"] == "auto"
    by_bone = {j["bone"].split(":")[-1]: j for j in rp["joints"]}
    for name in ("RightLeg", "LeftForeArm", "RightForeArm"):
        j = built[name]
        # knees and elbows swing at least 135° forward (an elbow narrowed in §5.4 to 135°)
        assert j["type"] == "deep_hinge" and j["parameters"]["gamma_f_deg"] >= 135.0
        _, _, f = joint_frame(np.array(j["normal"]), np.radians(j["frame_rotation_deg"]))
        assert np.dot(f, FORWARD) * (1 if "Arm" in name else -1) > 0.9, name
        assert by_bone[name]["built"]["type"] == "deep_hinge"
    # a bone's own frame_rotation_deg overrides the preset's fold
    assert built["LeftLeg"]["type"] == "deep_hinge" and built["LeftLeg"]["frame_rotation_deg"] == pytest.approx(10.0)
    for name in ("LeftUpLeg", "RightUpLeg"):
        assert built[name]["type"] == "ball" and built[name]["parameters"]["beta_deg"] > 5.0
    assert by_bone["LeftLeg"]["asked"]["type"] == "deep_hinge" and by_bone["LeftLeg"]["axis_source"] == "forward"
    assert by_bone["LeftForeArm"]["axis_source"] == "rest-pose bend"
    for bone, j in by_bone.items():  # a withdrawn request is built as the default ball
        if j["withdrawn"] and j["built"]:
            assert j["built"]["type"] == "ball" and j["built"]["beta_deg"] == 5.0
    assert rep["rig"]["major_groups_built"] == 7
    text = summary(rep, Path("x.stl"), Path("x.report.json"))
    assert "rig preset mixamo: knees and elbows deep hinges γf 140° γb 5°" in text and "(--rig auto)" in text
    json.dumps(rep)


def _file(toml):
    from sdfjoint.joints.settings import JointSpec, load_joint_settings

    f = load_joint_settings(toml)
    default, joints = f.resolve(JointSpec())
    return {"default_joint": default, "joints": joints, "joint_keys": f.joints}


def test_rig_none_carves_the_default_joints(mixamo, tmp_path):
    """``--rig none``: every joint is today's default ball (a small, quick carve)."""
    out = tmp_path / "none.stl"
    rc = main(["carve", str(mixamo), "-o", str(out), "--height", "120", "--voxel", "0.25", "--max-error", "0",
               "--rig", "none", "-q", "--allow-failed-checks"])
    assert rc == 0
    rep = json.loads((tmp_path / "none.report.json").read_text())
    assert rep["settings"]["rig"] == "none"
    assert rep["rig_preset"]["mode"] == "none" and rep["rig_preset"]["preset"] is None
    assert rep["rig_preset"]["recognised"] == "mixamo" and rep["rig_preset"]["joints"] == []
    built = [j for j in rep["joints"] if j["accepted"]]
    assert built and all(j["type"] == "ball" and j["parameters"]["beta_deg"] == 5.0 for j in built)
    assert all(j["frame_rotation_deg"] == 0.0 for j in built)
