"""sdfjoint.checks.motion: generic range/capture/gap checks of one joint on a carved grid."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from sdfjoint.carving.hulls import JointHull, carve
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.joints.ball import optimize_ball_socket
from sdfjoint.joints.registry import Joint
from sdfjoint.rig.locate import JointLocation
from sdfjoint.checks.motion import JointMotion, check_joint_motion
from sdfjoint.grid.labels import components

VOX = 0.15
R = 3.5
LEN = 10.0


@pytest.fixture(scope="module")
def setup():
    x = np.arange(-R - 1, R + 1 + 1e-9, VOX)
    z = np.arange(-1, LEN + 1 + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    dr = np.hypot(X, Y) - R
    dz = np.maximum(-Z, Z - LEN)
    sdf = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
    grid = SparseGrid.from_dense(sdf, (x[0], x[0], z[0]), VOX, 3 * VOX)
    loc = JointLocation(0, np.array([0, 0, LEN / 2]), np.array([0, 0, 1.0]), r_max=R,
                        section_radius=R + 2 * VOX, loop_radius=R)
    h = JointHull.build(grid, loc, optimize_ball_socket(R, 0.3, beta=math.radians(10), a_min=0))
    out = carve(grid, [h])
    return grid, h, out, components(out)


@dataclass(kw_only=True)
class Minimal(Joint):
    """A joint type that gives only its range: the protocol's defaults for its play (d) and contact (r_max)."""

    inner: object

    def range_rotations(self, a, n, f, step):
        return self.inner.range_rotations(a, n, f, step)

    def child_point(self, center, n):
        return self.inner.child_point(center, n)

    def parent_point(self, center, n, r_max):
        return self.inner.parent_point(center, n, r_max)


def test_a_ball_joint_passes(setup):
    _, h, out, comps = setup
    m = check_joint_motion(out, comps, h)
    assert isinstance(m, JointMotion) and m.ok and m.reason == ""
    d = m.as_dict()
    assert d["ok"] is True and d["n_inside"] == m.n_inside >= 9
    assert m.worst_inside_overlap <= 1.0 < m.least_beyond_overlap


def test_generic_joint_without_play_uses_d(setup):
    """Without capture_play every pull goes d + margin: short of the lip's rim nothing is hit."""
    _, h, out, comps = setup
    from dataclasses import replace

    from sdfjoint.checks.motion import _fibonacci

    a, n, f = h.frame()
    play = h.joint.capture_play(_fibonacci(26), a, n, f)
    far = float(play.max())  # the pull nearest n, towards the lip's rim
    assert far > h.joint.d + 0.5 * VOX
    short = (far - h.joint.d) / VOX - 0.5  # margin (voxels) that stops half a voxel short of it
    m = check_joint_motion(out, comps, replace(h, joint=Minimal(r_max=h.joint.r_max, d=h.joint.d, inner=h.joint)), capture_margin=short)
    assert m.range_ok and m.beyond_ok and m.gap_ok
    assert not m.capture_ok and m.least_capture_overlap == 0 and "capture" in m.reason
    m2 = check_joint_motion(out, comps, replace(h, joint=Minimal(r_max=h.joint.r_max, d=h.joint.d, inner=h.joint)), capture_margin=short + 2.0)
    assert m2.capture_ok
    # at the default margin the pull nearest n reaches less far past the rim than with the real play
    m_real = check_joint_motion(out, comps, h)
    m_min = check_joint_motion(out, comps, replace(h, joint=Minimal(r_max=h.joint.r_max, d=h.joint.d, inner=h.joint)))
    assert m_min.least_capture_overlap < m_real.least_capture_overlap


def test_pulls_meet_the_socket_one_voxel_past_their_play(setup):
    """Each of the 26 pulls: free up to its play, in the socket a voxel past it (the rim's edge too)."""
    _, h, out, comps = setup
    from sdfjoint.checks.motion import JointParts, _fibonacci

    parts = JointParts(out, comps, h)
    a, n, f = h.frame()
    dirs = _fibonacci(26)
    play = h.joint.capture_play(dirs, a, n, f)
    assert (parts.overlap_moved((play - VOX)[:, None] * dirs) == 0).all()
    past = parts.overlap_moved((play + VOX)[:, None] * dirs)
    wall = np.isclose(play, h.joint.d)
    assert (past[wall] >= 0.75).all(), past  # a face contact: about the voxel moved
    assert (past[~wall] >= 0.25).all(), past  # an edge contact at the lip's rim grows slower


def test_overlap_kernel_matches_scipy_trilinear(setup):
    """The numba pose kernel against scipy's map_coordinates on the parent's own field."""
    from scipy import ndimage

    from sdfjoint.checks.motion import JointParts

    _, h, out, comps = setup
    parts = JointParts(out, comps, h)
    rng = np.random.default_rng(1)
    from sdfjoint.joints.frame import rotation_about as _rot_axis

    for k in range(4):
        R = _rot_axis(rng.normal(size=3), 0.2 * rng.random())
        t = 0.5 * rng.normal(size=3)
        moved = parts.c + (parts.pts_all - parts.c) @ R.T + t
        v = ndimage.map_coordinates(parts.pf, parts.blk.coords(moved), order=1, mode="constant",
                                    cval=parts.far)
        ref = max(0.0, float((parts.depth_all - v).max())) / VOX
        got = parts._depths(R[None], t[None], True)[0]
        assert got == pytest.approx(ref, abs=1e-4)


def test_parent_field_is_the_parents_own_distance(setup):
    """Outside the parent (in the gap and inside the child) its field is the distance to it, not the band."""
    _, h, out, comps = setup
    from scipy import ndimage

    from sdfjoint.checks.motion import JointParts

    parts = JointParts(out, comps, h)
    edt = ndimage.distance_transform_edt(~parts.P, sampling=VOX)
    near = ~parts.P & (edt <= 3 * VOX)
    err = parts.pf[near] - edt[near]
    # an upper bound of the surface distance: at most the centre distance, within a voxel below it
    assert (err <= 1e-5).all() and (err >= -VOX - 1e-5).all()
    assert (parts.pf[parts.P] < 0).all() and (parts.pf[parts.C & near] < parts.band).all()


def test_an_uncarved_body_is_not_separated(setup):
    grid, h, _, _ = setup
    m = check_joint_motion(grid, components(grid), h)
    assert not m.separated and not m.ok and "separate" in m.reason


def test_star_joints_are_captured(tmp_path):
    """Regression: the 3-arm star at 70 mm, 0.15 mm. Its arm2 ball grazed the lip's rim one voxel deep
    when pulled past its play, and the parent's field read as the band there hid the contact."""
    from sdfjoint.pipeline import CarveSettings, run_carve
    from sdfjoint.synthetic import skinned_star

    glb = skinned_star(tmp_path / "star.glb", arms=3)
    res = run_carve(glb, CarveSettings(height=70.0, voxel=VOX))
    pc = res.report["print_checks"]
    # the hub's three joints (moved a little along their arms, the hub being wider) and, since
    # they moved, the arms' own three
    assert {j["child"] for j in pc["joints"] if j["parent"] == "hub"} == {"arm0_0", "arm1_0", "arm2_0"}
    assert len(pc["joints"]) == 6
    for j in pc["joints"]:
        assert j["capture_ok"] and j["motion"]["least_capture_overlap"] >= 0.25, j["motion"]
        assert j["range_ok"] and j["motion"]["beyond_ok"]
    assert pc["ok"], pc["failed"]
