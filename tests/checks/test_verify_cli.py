"""The print, verified (issue 5): the carve checks its own output, `sdfjoint verify` the files."""

import json
import math

import numpy as np
import pytest

from sdfjoint.checks import _audit_kernels as _ak
from sdfjoint.mesh import _topology_kernels as _fk
from sdfjoint.cli import main
from sdfjoint.mesh.extract import PrintMesh, write_mesh
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.checks.motion import check_joint_motion
from sdfjoint.joints.registry import Joint
from sdfjoint.synthetic import skinned_cylinder
from sdfjoint.grid.labels import components
from sdfjoint.checks.files import read_print_mesh

VOXEL = 0.15
D = 0.3


@pytest.fixture(scope="module")
def carved(tmp_path_factory):
    """A 3-link chain (radius 4 mm, 30 mm) carved through the CLI: mesh, report, the report's dict."""
    folder = tmp_path_factory.mktemp("verify")
    glb = skinned_cylinder(folder / "chain3.glb", n_links=3, radius=4.0, length=30.0)
    out = folder / "chain.stl"
    assert main(["carve", str(glb), "-o", str(out), "--height", "30", "--voxel", str(VOXEL), "-q"]) == 0
    rep = json.loads((folder / "chain.report.json").read_text())
    return glb, out, folder / "chain.report.json", rep


def test_carve_reports_every_check_per_joint_and_overall(carved):
    _, _, _, rep = carved
    pc = rep["print_checks"]
    assert pc["ok"] and pc["failed"] == [] and rep["checks_failed"] == []
    o = pc["overall"]
    assert o["parts"] == o["expected_parts"] == 3 and o["parts_separate"]
    assert o["watertight"] and o["manifold"] and o["range_ok"] and o["capture_ok"]
    assert o["min_gap_mm"] >= D - VOXEL
    assert len(pc["joints"]) == 2
    for j in pc["joints"]:
        assert j["separate"] and j["parts"]["child"] != j["parts"]["parent"]
        assert j["gap_mm"] >= D - VOXEL
        # the ball tilts through its 5° range without touching its socket, and cannot leave it
        assert j["range_ok"] and j["capture_ok"] and j["motion"]["sweep_ok"]
        assert j["type"] == "ball" and j["params"]["beta"] == pytest.approx(5.0)
        assert j["params"]["r"] < j["r_max"]
        assert np.dot(j["frame"]["a"], j["frame"]["n"]) == pytest.approx(0.0, abs=1e-6)
    assert all(p["watertight"] and p["manifold"] for p in pc["parts"])


def test_verify_passes_on_the_files_alone(carved, capsys):
    _, out, report, rep = carved
    js = out.with_name("verify.json")
    assert main(["verify", str(out), "--json", str(js)]) == 0
    text = capsys.readouterr().out
    assert "2/2 joints" in text and "all checks passed" in text
    res = json.loads(js.read_text())
    assert res["overall"]["parts"] == 3 and res["ok"]
    # the re-voxelised print gives the gaps the carve measured, within a voxel
    for a, b in zip(res["joints"], rep["print_checks"]["joints"]):
        assert a["child"] == b["child"]
        assert a["gap_mm"] == pytest.approx(b["gap_mm"], abs=VOXEL)
        assert a["motion"]["capture_ok"] and a["motion"]["range_ok"]
        # the joint rebuilt from the report gets the same check as in the carve
        assert a["motion"]["checker"] == b["motion"]["checker"]


def _parts(path):
    m = read_print_mesh(path)
    lab, n = m.face_components()
    return m, lab, n


def _write(mesh, faces_mask, path, shift=None, shift_mask=None):
    v = mesh.vertices.copy()
    if shift is not None:
        used = np.unique(mesh.faces[shift_mask])
        v[used] += shift
    write_mesh(PrintMesh(v, mesh.faces[faces_mask]), path)


def test_verify_fails_on_a_missing_part(carved, tmp_path, capsys):
    _, out, report, _ = carved
    m, lab, n = _parts(out)
    top = int(np.argmax([m.vertices[m.faces[lab == k]].mean(axis=(0, 1))[2] for k in range(n)]))
    bad = tmp_path / "bad.stl"
    _write(m, lab != top, bad)
    assert main(["verify", str(bad), "--report", str(report), "-q"]) == 1
    err = capsys.readouterr().err
    assert "check failed: parts: 2 parts, expected 3" in err and "2 bodies in the grid" in err
    assert "link1 -> link2: parts not separate" in err


def test_verify_fails_when_a_part_moves_into_the_gap(carved, tmp_path, capsys):
    _, out, report, _ = carved
    m, lab, n = _parts(out)
    top = int(np.argmax([m.vertices[m.faces[lab == k]].mean(axis=(0, 1))[2] for k in range(n)]))
    bad = tmp_path / "shifted.stl"
    # the top link pushed 0.15 mm down into its socket: the gap closes to about 0.15 mm,
    # below d - voxel at the 0.1 mm voxel the files are re-checked at
    _write(m, np.ones(len(lab), bool), bad, shift=np.array([0.0, 0.0, -0.15]), shift_mask=lab == top)
    assert main(["verify", str(bad), "--report", str(report), "-q", "--voxel", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "link1 -> link2: gap" in err and "< d - voxel" in err


def test_verify_fails_on_an_open_part(carved, tmp_path, capsys):
    _, out, report, _ = carved
    m, lab, n = _parts(out)
    keep = np.ones(len(lab), bool)
    keep[np.flatnonzero(lab == 0)[:3]] = False  # a hole of three triangles
    bad = tmp_path / "open.stl"
    _write(m, keep, bad)
    main(["verify", str(bad), "--report", str(report), "-q"])
    assert "not watertight" in capsys.readouterr().err


def test_carve_drops_a_joint_that_cannot_move_through_its_range(carved, tmp_path, capsys, monkeypatch):
    """Sweeping each joint through 3x its range collides: the joints are dropped (their links fused)."""
    glb = carved[0]
    from dataclasses import replace

    import sdfjoint.checks.audit as audit
    from sdfjoint.joints.ball import Opening

    def overshoot(grid, comps, hull, *, voxel):
        wide = 3 * hull.joint.beta
        joint = replace(hull.joint, beta=wide, opening=Opening.constant(wide))
        return check_joint_motion(grid, comps, replace(hull, joint=joint), voxel=voxel)

    monkeypatch.setattr(audit, "motion_checker", lambda: overshoot)
    out = tmp_path / "c.stl"
    rc = main(["carve", str(glb), "-o", str(out), "--height", "30", "--voxel", str(VOXEL)])
    cap = capsys.readouterr()
    assert rc == 0 and out.exists()
    assert "rejected link1: within its range its child reaches" in cap.out and "left fused" in cap.out
    rep = json.loads(out.with_name("c.report.json").read_text())
    dropped = [j for j in rep["joints"] if not j["accepted"]]
    assert dropped and all("range sweep" in j["reason"] for j in dropped)
    assert not [j for j in rep["joints"] if j["accepted"]]
    assert rep["print_checks"]["ok"] and rep["output"]["parts"] == rep["output"]["fabrication_bodies"]


def _slab_grid(gap_mm, socket: bool):
    """Two solids on a dense grid: a ball in a spherical socket with a top opening, or two slabs."""
    v = 0.1
    ax = np.arange(-4.6, 4.6 + v / 2, v)
    X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    rho = np.sqrt(X ** 2 + Y ** 2 + Z ** 2)
    if socket:
        ball = np.maximum(rho - 2.0, -(Z + 6))  # the ball with a stem going up
        stem = np.maximum(np.hypot(X, Y) - 1.0, -Z)
        child = np.minimum(ball, stem)
        cavity = np.minimum(rho - (2.0 + gap_mm), np.maximum(np.hypot(X, Y) - (1.0 + gap_mm), -Z))
        parent = np.maximum(np.maximum(rho - 4.0, Z - 1.5), -cavity)  # the socket, open at the top
    else:
        child = np.maximum(np.maximum(-(Z - gap_mm / 2), Z - 4), np.abs(X) - 3)
        child = np.maximum(child, np.abs(Y) - 3)
        parent = np.maximum(np.maximum(Z + gap_mm / 2, np.abs(X) - 3), np.abs(Y) - 3)
        parent = np.maximum(parent, -(Z + 4))
    sdf = np.minimum(child, parent)
    g = SparseGrid.from_dense(sdf, origin=(ax[0],) * 3, voxel=v, band=0.3)
    return g, components(g)


class _Tilt(Joint):
    """A test joint: the child tilts about a by up to 5°, stops 10° further; play d (the default)."""

    @property
    def contact_radius(self):
        return 2.0

    def range_rotations(self, a, n, f, step):
        from sdfjoint.joints.frame import rotation_about as _rot_axis

        inside = [_rot_axis(a, t) for t in np.linspace(-math.radians(5), math.radians(5), 5)]
        return np.array(inside), np.array([_rot_axis(a, s * math.radians(15)) for s in (-1, 1)])


@pytest.mark.parametrize("socket", [True, False])
def test_capture_tells_a_held_ball_from_a_flat_cut(socket):
    from types import SimpleNamespace

    g, comps = _slab_grid(D, socket)
    assert comps.count == 2
    a, n, f = np.array([1.0, 0, 0]), np.array([0.0, 0.0, 1.0]), np.array([0, 1.0, 0])
    hull = SimpleNamespace(location=SimpleNamespace(center=np.zeros(3), normal=n, r_max=3.0),
                           joint=_Tilt(r_max=3.0, d=D), bump_radius=0.0, bump_centres=lambda: np.zeros((0, 3)),
                           frame=lambda: (a, n, f), child_point=lambda: np.array([0, 0, 2.5 if not socket else 0.0]),
                           parent_point=lambda: np.array([0, 0, -3.0]))
    m = check_joint_motion(g, comps, hull)
    assert m.separated
    assert D - 0.1 <= m.min_gap_mm <= D + 0.1 + 1e-6 and m.gap_ok  # voxel centres, 0.1 mm voxels
    # pulled d + 1.5 voxels in any of 26 directions the ball meets its socket; a flat cut's
    # child lifts off and slides sideways freely
    assert m.capture_ok is socket
    if not socket:
        assert m.least_capture_overlap == 0


def test_manifold_kernels_find_pinched_vertices_and_open_edges():
    tet = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1],
                  [0, 0, 2], [1, 0, 2], [0, 1, 2]], float)
    # a second tetrahedron touching the first only at vertex 3
    tet2 = np.array([[3, 5, 6], [3, 4, 5], [3, 6, 4], [4, 6, 5]])
    for faces, pinched, open_faces in ((tet, 0, 0), (np.vstack([tet, tet2]), 1, 0), (tet[:3], 0, 3)):
        faces = faces.astype(np.int64)
        off, vf = _fk.vertex_faces_csr(faces, len(v))
        bv = np.zeros(len(v), bool)
        bf = np.zeros(len(faces), bool)
        _ak.nonmanifold_vertices(faces, off, vf, bv)
        _ak.face_edge_defects(faces, off, vf, bf)
        assert int(bf.sum()) == open_faces
        if open_faces == 0:
            assert int(bv.sum()) == pinched and (pinched == 0 or bv[3])


@pytest.mark.parametrize("args,needle", [
    (["verify", "missing.stl"], "does not exist"),
    (["verify", "x.obj"], "must end in .stl or .3mf"),
])
def test_verify_bad_input_one_line_error(tmp_path, capsys, args, needle):
    args = [a if not a.endswith((".stl", ".obj")) else str(tmp_path / a) for a in args]
    (tmp_path / "x.obj").write_text("")
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_verify_without_a_report_checks_the_mesh_alone(carved, tmp_path, capsys):
    _, out, _, _ = carved
    alone = tmp_path / "alone.stl"
    alone.write_bytes(out.read_bytes())
    assert main(["verify", str(alone)]) == 0
    said = capsys.readouterr().out
    assert "no report beside it" in said and "3 surfaces, watertight, manifold, 0 sealed voids" in said
    # a report asked for by name must exist
    assert main(["verify", str(alone), "--report", str(tmp_path / "missing.report.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.report.json does not exist" in err[0]


def test_verify_reads_3mf_and_binary_stl_alike(carved, tmp_path):
    from sdfjoint.checks.files import verify_files

    _, out, report, _ = carved
    stl = read_print_mesh(out)
    assert stl.is_watertight() and len(stl.vertices) < len(stl.faces)  # welded corners
    three = tmp_path / "chain.3mf"
    write_mesh(stl, three)
    res = verify_files(three, report)
    assert res["ok"] and res["overall"]["parts"] == 3


def test_verify_refuses_a_report_that_does_not_describe_its_joints(carved, tmp_path, capsys):
    _, out, report, rep = carved
    old = json.loads(json.dumps(rep))
    for j in old["print_checks"]["joints"]:
        del j["params"]
    bad = tmp_path / "old.report.json"
    bad.write_text(json.dumps(old))
    assert main(["verify", str(out), "--report", str(bad)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not describe its joints" in err[0]


def test_verify_rebuilds_joints_by_their_registered_type(carved, tmp_path, capsys):
    """A report's joints are rebuilt by type name, so a report written before the classes moved
    (another module path in ``class``) still verifies; an unknown type is one clear line."""
    _, out, report, rep = carved
    moved = json.loads(json.dumps(rep))
    for j in moved["print_checks"]["joints"]:
        j["class"] = "sdfjoint.joints.BallSocket"
    path = tmp_path / "moved.report.json"
    path.write_text(json.dumps(moved))
    assert main(["verify", str(out), "--report", str(path), "-q"]) == 0
    for j in moved["print_checks"]["joints"]:
        j["type"] = "pin"
    path.write_text(json.dumps(moved))
    assert main(["verify", str(out), "--report", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot rebuild its type 'pin'" in err[0]


def test_verify_rechecks_a_hinge_with_its_own_range(carved, tmp_path, capsys):
    """A hinge is rebuilt from its class in the report and gets the same motion check as a ball;
    the same files with the report's swing widened fail the range sweep."""
    glb = carved[0]
    toml = tmp_path / "hinge.toml"
    toml.write_text('[defaults]\ntype = "hinge"\n')
    out = tmp_path / "h.stl"
    assert main(["carve", str(glb), "-o", str(out), "--height", "30", "--voxel", str(VOXEL), "-q",
                 "--joints", str(toml)]) == 0
    js = tmp_path / "h.json"
    assert main(["verify", str(out), "--json", str(js), "-q"]) == 0
    res = json.loads(js.read_text())
    hinges = [j for j in res["joints"] if j["type"] == "hinge"]
    assert hinges and res["ok"]
    for j in hinges:
        assert j["class"].endswith(".Hinge") and j["motion"]["checker"] == "sdfjoint.checks.motion"
        assert j["motion"]["n_inside"] > 0 and j["range_ok"] and j["capture_ok"]
    rep = json.loads(out.with_name("h.report.json").read_text())
    for j in rep["print_checks"]["joints"]:
        if j["type"] == "hinge":
            j["params"]["gamma_f"] = 3 * j["params"]["gamma_f"]
    wide = tmp_path / "wide.report.json"
    wide.write_text(json.dumps(rep))
    capsys.readouterr()
    assert main(["verify", str(out), "--report", str(wide), "-q"]) == 1
    assert "range sweep failed" in capsys.readouterr().err


def test_closed_clean_keeps_the_same_triangles_as_the_general_clean():
    """The hash-table clean of the closed path: same soup v[f] as clean_triangles
    (welds, -0.0 == 0.0, non-finite, degenerate and same-cycle duplicates dropped)."""
    from sdfjoint.solid.fabrication import _clean_closed, clean_triangles

    rng = np.random.default_rng(7)
    for trial in range(20):
        nv = int(rng.integers(4, 50))
        v = rng.integers(-2, 3, (nv, 3)).astype(np.float64)
        v[0], v[1] = [-0.0, 0.0, -0.0], [0.0, 0.0, 0.0]
        if trial % 4 == 0:
            v[2, 1] = np.nan
        f = rng.integers(0, nv, (int(rng.integers(5, 150)), 3))
        f = np.concatenate([f, f[:8], f[:4, [1, 2, 0]], f[:4, [2, 1, 0]]])
        va, fa = clean_triangles(v, f)
        vb, fb = _clean_closed(v, f)
        assert len(va) == len(vb) and len(fa) == len(fb)
        assert np.array_equal(va[fa], vb[fb])


def test_closed_grid_full_band_only_in_boxes_keeps_signs_and_box_values():
    """closed=True with full_band_boxes: the same bricks and signs everywhere, the
    same values in bricks meeting a box, and the same values below 1.5 voxels elsewhere."""
    import trimesh

    from sdfjoint.solid.fabrication import build_fabrication_grid

    outer = trimesh.creation.icosphere(subdivisions=3, radius=3.0)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=1.5)  # a cavity: inward faces
    v = np.concatenate([outer.vertices, inner.vertices + [0.2, 0, 0]])
    f = np.concatenate([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)])
    box = np.array([[[0.5, -4, -4], [4, 4, 4]]])
    a = build_fabrication_grid(v, f, voxel=VOXEL, closed=True).grid
    b = build_fabrication_grid(v, f, voxel=VOXEL, closed=True, full_band_boxes=box).grid
    assert np.array_equal(np.sort(a.coords.view("i4,i4,i4"), axis=0), np.sort(b.coords.view("i4,i4,i4"), axis=0))
    slot = b.index[tuple(a.coords.T)]
    va, vb = a.bricks, b.bricks[slot]
    assert np.array_equal(va < 0, vb < 0)
    blo = a.origin + a.coords * 8 * VOXEL
    meets = ((blo + 7 * VOXEL >= box[0, 0]) & (blo <= box[0, 1])).all(axis=1)
    assert meets.any() and (~meets).any()
    assert np.array_equal(va[meets], vb[meets])
    near = np.abs(va[~meets]) < 1.5 * VOXEL
    assert np.array_equal(va[~meets][near], vb[~meets][near])
    assert (np.abs(vb[~meets]) <= 1.5 * VOXEL + 1e-6).all() and (np.abs(va[~meets]) > 1.6 * VOXEL).any()
