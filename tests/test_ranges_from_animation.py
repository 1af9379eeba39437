"""``sdfjoint carve --ranges-from-animation`` end to end: joint types, ranges and hinge axes from the animations."""

import json
import math

import numpy as np
import pytest

from sdfjoint.cli import main
from sdfjoint.joints.frame import joint_frame
from sdfjoint.synthetic import cylinder_character, write_character
from sdfjoint.synthetic.animation import Animation, cone, swing
from sdfjoint.synthetic.writer import gltf_document, save_gltf

#: coarse enough to carve in seconds: 100 mm tall, voxel 0.4 mm, d 0.9 mm
COARSE = ["--height", "100", "--voxel", "0.4", "-d", "0.9"]
CHAIN = cylinder_character(n_links=4, radius=4.0, length=64.0)
#: link1 swings about glTF x (the print frame's x) from -10° to 60°, link2 tilts 25° every way, link3 is not animated
ANIMATIONS = [Animation("bend", [swing(1, [1.0, 0.0, 0.0], [0, -10, 20, 60, 30, 0])]),
              Animation("wave", [cone(2, [0.0, 1.0, 0.0], 25.0)])]


@pytest.fixture(scope="module")
def animated(tmp_path_factory):
    return write_character(tmp_path_factory.mktemp("anim") / "chain4.glb", CHAIN, animations=ANIMATIONS)


@pytest.fixture(scope="module")
def carved(animated, tmp_path_factory):
    out = tmp_path_factory.mktemp("carved") / "chain4.stl"
    import io
    from contextlib import redirect_stdout

    text = io.StringIO()
    with redirect_stdout(text):
        rc = main(["carve", str(animated), "-o", str(out), *COARSE, "--ranges-from-animation"])
    return rc, json.loads(out.with_name("chain4.report.json").read_text()), text.getvalue()


def _joints(rep):
    return {j["child"]: j for j in rep["joints"]}


def test_the_animated_chain_gets_a_hinge_a_ball_and_a_default(carved):
    rc, rep, text = carved
    assert rc == 0 and rep["checks_failed"] == []
    js = _joints(rep)
    assert all(j["accepted"] for j in js.values())
    hinge, ball, still = js["link1"], js["link2"], js["link3"]
    # the hinge: the swing seen, about the animated axis (print x), forward the larger way
    assert hinge["type"] == "hinge" and hinge["animation"]["type"] == "hinge"
    assert hinge["parameters"]["gamma_f_deg"] == pytest.approx(60.0, abs=2.0)
    assert hinge["parameters"]["gamma_b_deg"] == pytest.approx(10.0, abs=2.0)
    a, n, f = joint_frame(np.array(hinge["normal"]), math.radians(hinge["frame_rotation_deg"]))
    assert float(a @ [1.0, 0.0, 0.0]) > math.cos(math.radians(3.0))
    # the ball: the opening seen, or the largest the location allows, said so
    assert ball["type"] == "ball" and ball["animation"]["type"] == "ball"
    beta = ball["parameters"]["beta_deg"]
    assert beta == pytest.approx(ball["animation"]["beta_deg"], abs=0.01)
    assert ball["animation"]["opening_seen_deg"] == pytest.approx(25.0, abs=1.0)
    assert beta == pytest.approx(25.0, abs=1.0) or (15.0 < beta < 25.0 and ball["animation"]["clamped"])
    # not animated: the default joint (a 5° ball), no animation entry
    assert still["type"] == "ball" and still["parameters"]["beta_deg"] == 5.0 and "animation" not in still
    # every built joint moves through its range on the carved grid
    assert all(j["range_ok"] and j["capture_ok"] for j in rep["print_checks"]["joints"])
    an = rep["animation"]
    assert [c["name"] for c in an["clips"]] == ["animation 0 ('bend')", "animation 1 ('wave')"]
    assert [(j["child"], j["kind"]) for j in an["joints"]] == [("link1", "hinge"), ("link2", "ball")]
    assert rep["settings"]["ranges_from_animation"] is True


def test_the_summary_says_what_the_animations_gave(carved):
    _, rep, text = carved
    assert "animation 2 of 2 animations read" in text
    lines = text.splitlines()
    hinge = next(l for l in lines if l.startswith("  link1 ") and "γf" in l)
    assert "hinge γf 60.0° γb 10.0°" in hinge and "axis a (1.00, 0.00" in hinge and "σ2/σ1" in hinge
    ball = next(l for l in lines if l.startswith("  link2 ") and "β" in l)
    assert "ball  β" in ball and "(seen 25.0°)" in ball and "several axes" in ball


def test_a_settings_file_overrides_the_animations_key_by_key(animated, tmp_path):
    toml = tmp_path / "joints.toml"
    toml.write_text('[defaults]\ntype = "ball"\nbeta_deg = 5.0\n\n[joints."link1"]\ngamma_b_deg = 20.0\n\n'
                    '[joints."link2"]\ntype = "none"\n')
    out = tmp_path / "o.stl"
    assert main(["carve", str(animated), "-o", str(out), *COARSE, "--ranges-from-animation", "--joints", str(toml),
                 "--max-error", "0", "-q"]) == 0
    js = _joints(json.loads((tmp_path / "o.report.json").read_text()))
    hinge = js["link1"]
    assert hinge["type"] == "hinge" and hinge["parameters"]["gamma_b_deg"] == 20.0
    assert hinge["parameters"]["gamma_f_deg"] == pytest.approx(60.0, abs=2.0)
    assert hinge["animation"]["overridden"] == ["gamma_b_deg"]
    assert js["link2"]["type"] == "none" and not js["link2"]["accepted"]


def test_a_broken_animation_accessor_is_one_line_and_nothing_is_written(tmp_path, capsys):
    doc, blob = gltf_document(CHAIN, seed=0, weights="float", sparse=False, skins=1, weight_sets=1,
                              armature_scale=1.0, rigid_under=None, outside_mesh=False, draco=False,
                              animations=ANIMATIONS)
    doc["bufferViews"], doc["accessors"] = blob.views, blob.accessors
    doc["animations"][1]["samplers"][0]["output"] = len(blob.accessors) + 7
    bad = save_gltf(tmp_path / "bad.glb", doc, bytes(blob.data), through_pygltflib=False)
    out = tmp_path / "bad.stl"
    rc = main(["carve", str(bad), "-o", str(out), *COARSE, "--ranges-from-animation"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and not out.exists() and not (tmp_path / "bad.report.json").exists()
    assert err[-1].startswith("sdfjoint: error: bad.glb: the output of sampler 0 of animation 1 ('wave') refers to")
    assert "Traceback" not in "\n".join(err)


def test_the_fox_reports_a_type_and_a_range_from_its_animations(shared_models, tmp_path):
    out = tmp_path / "fox.stl"
    rc = main(["carve", str(shared_models / "Fox.glb"), "-o", str(out), "--height", "150", "--voxel", "0.25",
               "--ranges-from-animation", "--max-error", "0", "-q"])
    rep = json.loads((tmp_path / "fox.report.json").read_text())
    assert rc == 0 and rep["checks_failed"] == []
    assert rep["animation"]["clips"] and rep["animation"]["clips"][0]["samples"] > 100
    built = [j for j in rep["joints"] if j["accepted"]]
    assert len(built) >= 4
    for j in built:
        a = j["animation"]
        assert a["type"] == j["type"] in ("ball", "hinge", "deep_hinge") and a["why"]
        if j["type"] != "ball":
            assert (j["parameters"]["gamma_f_deg"], j["parameters"]["gamma_b_deg"]) == pytest.approx(
                (a["gamma_f_deg"], a["gamma_b_deg"]), abs=0.01)
        else:
            assert j["parameters"]["beta_deg"] == pytest.approx(a["beta_deg"], abs=0.01)
        if j["type"] == "deep_hinge":  # asked for where the swing seen is beyond the hinge's
            assert max(a["gamma_f_seen_deg"], a["gamma_b_seen_deg"]) > 80.0
    types = {j["type"] for j in built}
    assert "ball" in types and types & {"hinge", "deep_hinge"}
