"""Joint settings files (§5.2 "User-Intervention"): write, edit, carve with them; bad files."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from sdfjoint.cli import main
from sdfjoint.errors import SettingsError
from sdfjoint.joints import design_joint
from sdfjoint.joints.frame import joint_frame
from sdfjoint.io.load import load_skinned
from sdfjoint.pipeline import CarveSettings, run_carve
from sdfjoint.rig.segment import segment
from sdfjoint.joints.settings import KEYS, JointSpec, format_joint_settings, load_joint_settings
from sdfjoint.synthetic import cylinder_character, skinned_cylinder, write_character

VOXEL = 0.15
H = 45.0


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """A 3-link skinned cylinder (radius 4 mm, 45 mm) and the settings file inspect writes for it."""
    folder = tmp_path_factory.mktemp("settings")
    glb = skinned_cylinder(folder / "chain3.glb", n_links=3, radius=4.0, length=H)
    toml = folder / "joints.toml"
    rc = main(["inspect", str(glb), "--height", str(H), "--png", str(folder / "seg.png"),
               "--write-joints", str(toml)])
    assert rc == 0
    return glb, toml


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A 2-link skinned cylinder (radius 4 mm, 24 mm): one joint, for the slower checks."""
    return skinned_cylinder(tmp_path_factory.mktemp("pair") / "pair.glb", n_links=2, radius=4.0, length=24.0)


def _carve(tmp_path, glb, toml=None, name="out"):
    out = tmp_path / f"{name}.stl"
    args = ["carve", str(glb), "-o", str(out), "--height", str(H), "--voxel", str(VOXEL), "-q"]
    if toml is not None:
        args += ["--joints", str(toml)]
    rc = main(args)
    return rc, out, tmp_path / f"{name}.report.json"


def test_inspect_writes_every_kept_joint_with_its_defaults(chain):
    glb, toml = chain
    doc = tomllib.loads(toml.read_text())
    assert set(doc["joints"]) == {"link1", "link2"}  # child links of the two kept transitions
    assert all(t == {} for t in doc["joints"].values())  # keys commented out: they follow [defaults]
    assert doc["defaults"]["type"] == "ball" and doc["defaults"]["beta_deg"] == 5.0
    text = toml.read_text()
    for key in set(KEYS) - {"parent"}:  # every key is there to uncomment (parent: ambiguous only)
        assert f"{key} = " in text
    assert "degrees" in text
    s = load_joint_settings(toml)
    default, joints = s.resolve(JointSpec(beta_deg=7.0))
    assert default == JointSpec() and set(joints) == {"link1", "link2"}
    assert all(j == default for j in joints.values())


def test_file_as_written_carves_like_no_file(tmp_path, chain):
    glb, toml = chain
    rc0, out0, rep0 = _carve(tmp_path, glb, None, "plain")
    rc1, out1, rep1 = _carve(tmp_path, glb, toml, "withfile")
    assert rc0 == rc1 == 0
    a, b = json.loads(rep0.read_text()), json.loads(rep1.read_text())
    assert a["output"]["parts"] == b["output"]["parts"] == 3
    assert [j["min_area_mm2"] for j in a["joints"]] == [j["min_area_mm2"] for j in b["joints"]]
    assert b["settings"]["joint_settings"]["file"] == str(toml)


def test_none_fuses_the_two_links(tmp_path, chain, capsys):
    glb, toml = chain
    edited = tmp_path / "fuse.toml"
    edited.write_text(toml.read_text().replace('[joints."link1"]\n', '[joints."link1"]\ntype = "none"\n'))
    rc, out, rep_path = _carve(tmp_path, glb, edited, "fused")
    assert rc == 0
    rep = json.loads(rep_path.read_text())
    import trimesh

    assert len(trimesh.load(out).split(only_watertight=False)) == 2  # one joint fewer: 2 parts, not 3
    assert rep["output"]["parts"] == 2 and rep["output"]["parts_match"]
    j1 = next(j for j in rep["joints"] if j["child"] == "link1")
    assert not j1["accepted"] and j1["type"] == "none" and j1["reason"] == "fused by the joint settings"
    j2 = next(j for j in rep["joints"] if j["child"] == "link2")
    assert j2["accepted"] and j2["type"] == "ball"


def test_per_joint_range_overrides_defaults(tmp_path, chain):
    """A wider β in link2's table weakens only that joint (eq. 6: the range cuts into A2)."""
    glb, toml = chain
    edited = tmp_path / "range.toml"
    edited.write_text(toml.read_text().replace('[joints."link2"]\n', '[joints."link2"]\nbeta_deg = 15.0\n'))
    mesh = load_skinned(glb, height=H)
    s = load_joint_settings(edited)
    default, joints = s.resolve(JointSpec())
    settings = CarveSettings(height=H, voxel=VOXEL, joints=joints, default_joint=default,
                             joints_file=str(edited))
    rep = run_carve(glb, settings).report
    by = {j["child"]: j for j in rep["joints"]}
    assert by["link1"]["accepted"] and by["link2"]["accepted"]
    assert rep["settings"]["joint_settings"]["joints"]["link2"]["beta_deg"] == 15.0
    r_max = by["link2"]["r_max"]
    narrow = design_joint(JointSpec(beta_deg=5.0), r_max, 0.3, a_min=0)
    wide = design_joint(JointSpec(beta_deg=15.0), r_max, 0.3, a_min=0)
    assert wide.min_area < narrow.min_area
    assert by["link2"]["min_area_mm2"] == pytest.approx(wide.min_area, abs=1e-2)
    assert len(mesh.link_names) == 3


def test_frame_rotation_turns_the_hull_frame():
    """JointSpec.frame_rotation_deg -> joint.frame_rotation -> the hull's frame [a, n, f] (§5.2)."""
    from sdfjoint.carving.hulls import JointHull, Zone
    from sdfjoint.rig.locate import JointLocation

    n = np.array([0.3, -0.2, 0.93])
    n /= np.linalg.norm(n)
    loc = JointLocation(transition=0, center=np.zeros(3), normal=n, r_max=4.0)
    zone = Zone(u=np.array([1.0, 0, 0]), v=np.array([0, 1.0, 0]), a0=0, b0=0, z0=0, step=0.1, dz=0.1,
                sdf=np.zeros((1, 1, 1)), radius=4.0, z_lo=-4.0, z_top=4.0)
    from sdfjoint.carving import _kernels as k

    rows = {}
    for deg in (0.0, 30.0):
        j = design_joint(JointSpec(frame_rotation_deg=deg), 4.0, 0.3, a_min=0)
        assert j.frame_rotation == pytest.approx(math.radians(deg))
        rows[deg] = JointHull(loc, j, zone).params()
    a0, a1 = rows[0.0][k.AX:k.AZ + 1], rows[30.0][k.AX:k.AZ + 1]
    assert np.dot(a0, n) == pytest.approx(0, abs=1e-12) and np.dot(a1, n) == pytest.approx(0, abs=1e-12)
    assert math.degrees(math.atan2(np.dot(np.cross(a0, a1), n), np.dot(a0, a1))) == pytest.approx(30.0)
    a, nn, f = joint_frame(n, math.radians(30.0))
    assert np.allclose(rows[30.0][k.FX:k.FZ + 1], f) and np.allclose(np.cross(a, nn), f)


def _carved_with(glb, tmp_path, name, table):
    """The print mesh (vertices) of the pair with ``table`` added to link1's joint settings."""
    toml = tmp_path / f"{name}.toml"
    toml.write_text('[joints."link1"]\n' + table)
    default, joints = load_joint_settings(toml).resolve(JointSpec())
    res = run_carve(glb, CarveSettings(height=24.0, voxel=VOXEL, joints=joints, default_joint=default,
                                       joints_file=str(toml)))
    j = next(j for j in res.report["joints"] if j["child"] == "link1")
    assert j["accepted"], j["reason"]
    return res.mesh.vertices


def _moved(a, b) -> float:
    from scipy.spatial import cKDTree

    return float(max(cKDTree(a).query(b)[0].max(), cKDTree(b).query(a)[0].max()))


@pytest.mark.parametrize("kind, table", [
    ("elliptical ball", 'type = "ball"\nphi_a_deg = 25.0\nphi_b_deg = 5.0\n'),
    ("hinge", 'type = "hinge"\n'),
])
def test_frame_rotation_changes_the_hull(tmp_path, pair, kind, table):
    """Turning the frame about n moves a hull that is not round about n (a hinge, an elliptical range)."""
    glb = pair
    v0 = _carved_with(glb, tmp_path, "r0", table + "frame_rotation_deg = 0.0\n")
    v90 = _carved_with(glb, tmp_path, "r90", table + "frame_rotation_deg = 90.0\n")
    assert _moved(v0, v90) > 2 * VOXEL  # the cut is elsewhere


@pytest.fixture(scope="module")
def two_roots(tmp_path_factory):
    """Two links, both roots of the bone tree: their transition's order is ambiguous (§5.1)."""
    c = cylinder_character(n_links=2, radius=4.0, length=24.0)
    c.joint_parent[:] = -1
    return write_character(tmp_path_factory.mktemp("amb") / "amb.glb", c)


def test_parent_key_sets_the_order_of_an_ambiguous_transition(tmp_path, two_roots):
    mesh = load_skinned(two_roots, height=24.0)
    drawn = {seed: segment(mesh, seed=seed).transitions[0] for seed in range(6)}
    assert all(t.ambiguous_order for t in drawn.values())
    assert len({t.parent for t in drawn.values()}) == 2  # the seed decides without the user
    for parent in ("link0", "link1"):
        p = mesh.link_names.index(parent)
        for seed in range(3):
            t = segment(mesh, seed=seed, parents={(0, 1): p}).transitions[0]
            assert t.parent == p and t.child == 1 - p
            # n points from the parent to the child (link1 lies above link0)
            assert np.sign(t.normal[2]) == (1 if p == 0 else -1)
    child = "link0"
    toml = tmp_path / "order.toml"
    toml.write_text(f'[joints."{child}"]\nparent = "link1"\n')
    default, joints = load_joint_settings(toml).resolve(JointSpec())
    for seed in (0, 2):  # seeds that draw both orders
        rep = run_carve(two_roots, CarveSettings(height=24.0, voxel=VOXEL, seed=seed, joints=joints,
                                                 joints_file=str(toml))).report
        assert [(j["parent"], j["child"]) for j in rep["joints"]] == [("link1", "link0")]
        assert rep["joints"][0]["normal"][2] < 0


def test_format_escapes_bone_names():
    names = ['mixamorig:LeftArm', 'a.b', 'quote"d', "back\\slash", "tab\there", "Ünïcode 腕"]
    text = format_joint_settings([{"child": n, "parent": "root"} for n in names])
    assert list(tomllib.loads(text)["joints"]) == names


def test_unused_settings_are_warned(tmp_path, pair):
    toml = tmp_path / "unused.toml"
    toml.write_text('[joints."link0"]\ntype = "none"\n')  # the root: child of no transition
    default, joints = load_joint_settings(toml).resolve(JointSpec())
    rep = run_carve(pair, CarveSettings(height=24.0, voxel=VOXEL, joints=joints, joints_file=str(toml))).report
    assert any("link0" in w and "unused" in w for w in rep["warnings"])
    assert rep["output"]["parts"] == 2


BAD = [
    ("bogus = 1\n", "unknown key 'bogus'"),
    ("[defaults]\nbeta_deg = 95\n", "beta_deg = 95° is out of range"),
    ("[defaults]\nbeta_deg = \"5\"\n", "beta_deg must be a number"),
    ("[defaults]\nbeta_dg = 5\n", "did you mean 'beta_deg'"),
    ("[defaults]\nparent = \"link0\"\n", "[defaults] parent"),
    ('[joints."lnk1"]\ntype = "none"\n', "no bone named 'lnk1' (did you mean 'link1'"),
    ('[joints."link1"]\ntype = "hing"\n', "type must be one of"),
    ('[joints."link1"]\ngamma_f_deg = -10\n', "gamma_f_deg = -10° is out of range"),
    ('[joints."link1"]\nphi_a_deg = 10\n', "phi_a_deg and phi_b_deg go together"),
    ('[joints."link1"]\nbumps = 2.5\n', "bumps must be a whole number"),
    ('[joints."link1"]\nparent = "link2"\n', "is not ambiguous"),
    ('[joints."link1"]\nparent = "link7"\n', "no bone named 'link7'"),
    ("[joints]\nlink1 = 3\n", "must be a table"),
    ("[defaults\n", "not valid TOML"),
]


@pytest.mark.parametrize("body, message", BAD, ids=[m for _, m in BAD])
def test_bad_file_is_one_line_no_output(tmp_path, capsys, chain, body, message):
    glb, _ = chain
    toml = tmp_path / "bad.toml"
    toml.write_text(body)
    capsys.readouterr()
    rc, out, rep = _carve(tmp_path, glb, toml, "bad")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("sdfjoint: error: ") and str(toml) in err[0]
    assert message in err[0]
    assert not out.exists() and not rep.exists()


def test_an_unregistered_joint_type_is_a_clear_error(tmp_path, chain, capsys):
    glb, _ = chain
    toml = tmp_path / "pin.toml"
    toml.write_text('[joints."link2"]\ntype = "pin"\n')
    rc, out, _ = _carve(tmp_path, glb, toml, "pin")
    assert rc == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "type must be one of 'ball', 'hinge', 'deep_hinge', 'none', got 'pin'" in err


def test_missing_file_and_library_errors(tmp_path):
    with pytest.raises(SettingsError, match="does not exist"):
        load_joint_settings(tmp_path / "nope.toml")
    (tmp_path / "latin1.toml").write_bytes(b"[defaults]\ntype = \"b\xe4ll\"\n")
    with pytest.raises(SettingsError, match="not valid TOML"):
        load_joint_settings(tmp_path / "latin1.toml")
    with pytest.raises(SettingsError, match="beta_deg"):
        CarveSettings(default_joint=JointSpec(beta_deg=120.0)).validate()
    with pytest.raises(SettingsError, match="--write-joints must end in .toml"):
        from sdfjoint.cli import _build_parser, _cmd_inspect

        _cmd_inspect(_build_parser().parse_args(["inspect", "x.glb", "--write-joints", "x.txt"]))


def test_a_link_child_of_two_transitions_gets_one_table():
    text = format_joint_settings([{"child": "foot", "parent": "leg"}, {"child": "foot", "parent": "toe",
                                                                      "ambiguous": True}])
    doc = tomllib.loads(text)  # no duplicate table
    assert list(doc["joints"]) == ["foot"] and doc["joints"]["foot"] == {}
    assert "leg -> foot" in text and "toe -> foot" in text and "apply to each" in text
