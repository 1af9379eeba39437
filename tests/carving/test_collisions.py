"""Joint-joint collision resolution (§5.4) on the paper's cases, built synthetically.

Grid cases use analytic fingers and tails (a cylinder, a tapering cone) at
0.15 mm voxels with joints placed by hand on their axis; the three-spheres case
of §5.4's inset uses analytic hulls. Every case checks that the final inflated
hulls overlap nowhere and compares what the resolution keeps with the paper's
naive strategy (remove joints until no collision is left).
"""

import functools
import math

import numpy as np
import pytest

from sdfjoint.carving.hulls import JointHull, joints_collide
from sdfjoint.carving.collisions import (hulls_collide, naive_on_grid, naive_resolution, resolve_collisions,
                                 resolve_on_grid)
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.joints import design_joint
from sdfjoint.joints.ball import optimize_ball_socket
from sdfjoint.rig.locate import JointLocation
from sdfjoint.joints.settings import JointSpec

VOX = 0.15
D = 0.3
A_MIN = 10.0
SPEC = JointSpec()


def cone_grid(r0, r1, length, pad=2.0):
    """A solid capped cone along z from radius r0 (z = 0) to r1 (z = length), mm."""
    R = max(r0, r1)
    x = np.arange(-R - pad, R + pad + 1e-9, VOX)
    z = np.arange(-pad, length + pad + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    k = (r0 - r1) / length
    dr = (np.hypot(X, Y) - (r0 - k * np.clip(Z, 0, length))) / math.sqrt(1 + k * k)
    dz = np.maximum(-Z, Z - length)
    sdf = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
    grid = SparseGrid.from_dense(sdf, (x[0], x[0], z[0]), VOX, 3 * VOX)
    grid.radius_at = lambda zz: r0 - k * zz  # the section's radius
    grid.inscribed_at = lambda zz: (r0 - k * zz) / math.sqrt(1 + k * k)
    return grid


@pytest.fixture(scope="module")
def finger():
    return cone_grid(4.0, 4.0, 36.0)


@pytest.fixture(scope="module")
def tail():
    return cone_grid(5.2, 3.3, 40.0)


def hull_at(grid, z, r_max=None, i=0):
    r = grid.inscribed_at(z) if r_max is None else r_max
    loc = JointLocation(i, np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0]), r_max=r,
                        section_radius=grid.radius_at(z) + 2 * VOX, loop_radius=grid.radius_at(z))
    return JointHull.build(grid, loc, design_joint(SPEC, r, D, a_min=A_MIN))


def assert_no_overlap(grid, hulls):
    """No two final hulls, inflated by d/2, overlap inside the body: the pipeline's test
    and an independent one (both volumes' SDFs below d/2 at any lattice point, voxel spacing)."""
    hulls = [h for h in hulls if h is not None]
    for i, a in enumerate(hulls):
        for b in hulls[i + 1:]:
            assert not joints_collide(grid, a, b, inflate=D / 2)
            lo = np.maximum(a.aabb(D)[0], b.aabb(D)[0])
            hi = np.minimum(a.aabb(D)[1], b.aabb(D)[1])
            if (lo > hi).any():
                continue
            axes = [np.arange(lo[t], hi[t] + 1e-9, VOX) for t in range(3)]
            pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            pts = pts[grid.sample(pts) < 0]
            both = (a.volume_sdf(pts) < D / 2) & (b.volume_sdf(pts) < D / 2)
            assert not both.any()


def place_chain(grid, z0, n, overlap):
    """n joint centres on the axis, each pair of neighbours' spheres overlapping by ``overlap``
    (centre distance r_a + r_b + d − overlap)."""
    zs = [z0]
    for _ in range(n - 1):
        z = zs[-1]
        zn = z + 2 * grid.inscribed_at(z)
        for _ in range(40):
            zn = z + grid.inscribed_at(z) + grid.inscribed_at(zn) + D - overlap
        zs.append(zn)
    return zs


def kinds(res):
    return [e[0] for e in res.events if e[0] != "shrink"]


def test_coarse_to_fine_collision_test_agrees_with_the_lattice_test(finger):
    """hulls_collide (pruned, early exit) decides like carve.joints_collide (full lattice),
    and like the spheres' analytic gap r_a + r_b + d away from the boundary."""
    a = hull_at(finger, 10.0, 4.0)
    for gap in (-1.0, -0.4, -0.15, 0.15, 0.4, 1.0, 3.0):
        b = hull_at(finger, 10.0 + 4.0 + 3.9 + D + gap, 3.9)
        full = joints_collide(finger, a, b, inflate=D / 2)
        assert hulls_collide(finger, a, b, inflate=D / 2) == full == (gap < 0)
    # joints on different axes (a bent finger): agreement both ways
    bent = JointHull.build(finger, JointLocation(1, np.array([0.0, 0.0, 17.0]), np.array([0.0, 0.28, 0.96]),
                                                 r_max=3.6, section_radius=4.6, loop_radius=4.2),
                           design_joint(SPEC, 3.6, D, a_min=A_MIN))
    for z, hit in ((10.0, True), (5.0, False)):
        h = hull_at(finger, z, 3.8)
        assert hulls_collide(finger, h, bent, inflate=D / 2) == joints_collide(finger, h, bent, inflate=D / 2) == hit


def _lattice_hit(grid, a, b, inflate):
    """hulls_collide's criterion by brute force: every lattice point lo + i·step in the boxes'
    intersection, both volumes below inflate + tol and the nearest voxel below tol."""
    from sdfjoint.carving.hulls import overlap_box

    box = overlap_box(a, b, inflate)
    if box is None:
        return False
    lo, hi = box
    step = 2 * grid.voxel
    tol = 0.5 * math.sqrt(3.0) * step
    axes = [lo[t] + step * np.arange(int(np.floor((hi[t] - lo[t]) / step + 1e-9)) + 1) for t in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    near = (a.volume_sdf(pts) < inflate + tol) & (b.volume_sdf(pts) < inflate + tol)
    ijk = np.round((pts[near] - grid.origin) / grid.voxel).astype(np.int64)
    if not len(ijk):
        return False
    k0 = ijk.min(axis=0)
    vals = grid.dense(tuple(k0), tuple(ijk.max(axis=0) - k0 + 1))
    return bool((vals[tuple((ijk - k0).T)] < tol).any())


def test_depth_first_walk_agrees_with_the_lattice_near_contact(finger):
    """Close to touching (the walk's pruning and early exit decide on few lattice points),
    tilted joints included: the walk decides as the brute-force lattice does, either way.

    (carve.joints_collide's lattice runs up to one step past the boxes' intersection, so
    it can see hits there that are only its tolerance: at gap 0.25 with the tilt it does.)"""
    a = hull_at(finger, 10.0, 4.0)
    seen = set()
    for gap in (-0.25, -0.1, -0.05, 0.0, 0.05, 0.1, 0.25):
        for tilt in (0.0, 0.2):
            n = np.array([0.0, tilt, 1.0])
            b = JointHull.build(finger, JointLocation(1, np.array([0.0, 0.0, 10.0 + 4.0 + 3.9 + D + gap]), n,
                                                      r_max=3.9, section_radius=4.3, loop_radius=4.0),
                                design_joint(SPEC, 3.9, D, a_min=A_MIN))
            ref = _lattice_hit(finger, a, b, D / 2)
            assert hulls_collide(finger, a, b, inflate=D / 2) == ref, (gap, tilt)
            assert hulls_collide(finger, b, a, inflate=D / 2) == ref, (gap, tilt)
            seen.add(ref)
    assert seen == {True, False}


def test_two_knuckles_one_shrink_resolves(finger):
    hulls = [hull_at(finger, 10.0, 4.0), hull_at(finger, 10.0 + 4.0 + 3.9 + D - 0.1, 3.9)]
    assert joints_collide(finger, *hulls, inflate=D / 2)
    res = resolve_on_grid(finger, hulls, [SPEC] * 2, d=D, a_min=A_MIN)
    assert res.groups == 1 and res.shrinks == 1 and kinds(res) == ["resolved", "complete"]
    assert res.excluded == [] and res.resets == 0
    a, b = res.joints
    # the stronger joint (larger minimal area) was shrunk by one step, the other kept as is
    assert a.r_max == pytest.approx(0.95 * 4.0) and a.min_area < a.min_area_initial
    assert b.r_max == b.r_max_initial == 3.9 and b.status == a.status == "resolved"
    assert res.hulls[0].location.r_max == a.r_max
    np.testing.assert_array_equal(res.hulls[0].location.center, hulls[0].location.center)
    assert_no_overlap(finger, res.hulls)
    assert len(naive_on_grid(finger, hulls, [SPEC] * 2, d=D)) == 1 < len(res.kept)


def test_group_splits_into_subgroups(finger):
    r = [3.7, 4.0, 4.0, 3.7]
    zs = [4.0]
    for a, b, ov in zip(r, r[1:], (0.5, 0.1, 0.5)):
        zs.append(zs[-1] + a + b + D - ov)
    hulls = [hull_at(finger, z, rr) for z, rr in zip(zs, r)]
    res = resolve_on_grid(finger, hulls, [SPEC] * 4, d=D, a_min=A_MIN)
    # the first shrink of the strongest (joint 1) resolves its weaker collision 1-2 and
    # leaves two subgroups with the original group's history
    assert res.events[0][:3] == ("shrink", (0,), 1)
    first = next(e for e in res.events if e[0] == "resolved")
    assert first[2] == 1 and first[3] == [2]
    split = next(e for e in res.events if e[0] == "split")
    assert split[1] == (0,) and split[3] == [(0, 1), (2, 3)]
    assert {e[1] for e in res.events if e[0] == "complete"} == {(0, 0), (0, 1)}
    assert res.excluded == [] and all(o.r_max <= o.r_max_initial for o in res.joints)
    assert_no_overlap(finger, res.hulls)
    assert len(naive_on_grid(finger, hulls, [SPEC] * 4, d=D)) == 2 < len(res.kept) == 4


def test_tail_joint_becomes_infeasible_one_is_excluded_and_the_group_reset(tail):
    zs = place_chain(tail, 5.5, 4, overlap=1.2)
    hulls = [hull_at(tail, z) for z in zs]
    res = resolve_on_grid(tail, hulls, [SPEC] * 4, d=D, a_min=A_MIN)
    k = kinds(res)
    assert "infeasible" in k and k.count("exclude") == 1 and res.resets == 1
    # the excluded joint is the one that was weakest after initialisation: the tip
    weakest = int(np.argmin([h.joint.min_area for h in hulls]))
    (e,) = res.excluded
    assert e == weakest == 3
    assert res.joints[e].group == (0,) and "infeasible" in res.joints[e].reason
    # the reset group starts again from the initial radii: its first shrink repeats the first one
    i_reset = next(i for i, ev in enumerate(res.events) if ev[0] == "reset")
    assert res.events[i_reset + 1] == res.events[0]
    assert_no_overlap(tail, res.hulls)
    # the exclusion was needed: even at its smallest feasible r_max the excluded joint
    # collides with a kept neighbour, and the neighbours cannot both be feasible at that gap
    r_min = 3.44
    while not optimize_ball_socket(r_min, D, a_min=A_MIN).feasible:
        r_min += 0.005
    small = hull_at(tail, zs[e], r_min)
    assert any(joints_collide(tail, small, h, inflate=D / 2) for h in res.hulls if h is not None)
    assert zs[3] - zs[2] < 2 * r_min + D
    naive = naive_on_grid(tail, hulls, [SPEC] * 4, d=D)
    assert len(naive) == 2 < len(res.kept) == 3


# --------------------------------------------------------------- analytic hulls
@functools.lru_cache(maxsize=None)
def ball_at(r_max):
    return optimize_ball_socket(r_max, D, a_min=A_MIN)


class BallHull:
    """An analytic ball-and-socket hull: the sphere S(c, r_max) ∪ the rim of its cut.

    The cut through the limb's section lies at the lip's height h (§5.2's optimum at
    r_max) and reaches ``rim`` mm from the axis: modelled as a ball of radius d/2 at
    c + h n + rim u. Shrinking r_max lowers h, so the rim moves toward c.
    """

    def __init__(self, c, r_max, rim, u=(1.0, 0.0, 0.0)):
        self.c = np.asarray(c, dtype=float)
        self.joint = ball_at(r_max)
        self.r_max, self.rim, self.u = r_max, rim, np.asarray(u, dtype=float)
        self.balls = [(self.c, r_max)]
        if rim:
            self.balls.append((self.c + self.joint.h * np.array([0, 0, 1.0]) + rim * self.u, D / 2))

    def remake(self, r_max):
        j = ball_at(r_max)
        return (BallHull(self.c, r_max, self.rim, self.u), "") if j.feasible else (None, j.reason)


def ball_collide(a, b):
    return any(np.linalg.norm(p - q) < ra + rb + D for p, ra in a.balls for q, rb in b.balls)


def ball_bound(h):
    return h.c, max(np.linalg.norm(p - h.c) + r for p, r in h.balls) + D / 2


def resolve_balls(hulls, **kw):
    return resolve_collisions(hulls, make=lambda i, r: hulls[i].remake(r), collide=ball_collide,
                              bound=ball_bound, strength=lambda h: h.joint.min_area,
                              radius=lambda h: h.r_max, **kw)


def three_spheres():
    """§5.4's inset: an upper colliding pair A-B; C sits just below A's cut rim."""
    a = BallHull((0, 0, 0), 4.0, rim=8.0)
    b = BallHull((0, 0, 4.0 + 3.8 + D - 0.6), 3.8, rim=0.0)
    rim_z = a.joint.h
    c = BallHull((8.0, 0, rim_z - D / 2 - D - 3.5 - 0.05), 3.5, rim=0.0)
    return [a, b, c]


def test_three_spheres_outside_collision_excludes_and_resets():
    hulls = three_spheres()
    assert ball_collide(hulls[0], hulls[1])
    assert not ball_collide(hulls[0], hulls[2]) and not ball_collide(hulls[1], hulls[2])
    res = resolve_balls(hulls)
    assert res.groups == 1
    # shrinking the strongest of the pair (A) lowers its rim onto C, outside the group
    assert res.events[0][:3] == ("shrink", (0,), 0)
    assert kinds(res)[0] == "outside"
    assert res.excluded == [1]  # B, the weakest of the group after initialisation
    assert "outside the group" in res.joints[1].reason
    # the group is reset: A back at its initial radius, C never touched
    assert res.joints[0].r_max == 4.0 and res.joints[2].status == "free"
    assert res.joints[2].r_max == res.joints[2].r_max_initial
    kept = [h for h in res.hulls if h is not None]
    assert not any(ball_collide(p, q) for i, p in enumerate(kept) for q in kept[i + 1:])
    naive = naive_resolution(hulls, collide=ball_collide, bound=ball_bound,
                             strength=lambda h: h.joint.min_area)
    assert len(res.kept) >= len(naive)


def test_exclude_priority_names_the_joint_to_drop():
    hulls = three_spheres()
    res = resolve_balls(hulls, priority=[1.0, 0.0, 0.0], names=["A", "B", "C"])
    assert res.excluded == [0] and "priority" in res.joints[0].reason
    assert res.joints[1].r_max == res.joints[1].r_max_initial


def test_analytic_tail_is_deterministic_and_beats_naive():
    rs = [5.0, 4.5, 4.0, 3.6, 3.5]
    xs = np.cumsum([0.0] + [a + b + D - 0.5 for a, b in zip(rs, rs[1:])])
    make = lambda: [BallHull((x, 0, 0), r, rim=0.0) for x, r in zip(xs, rs)]
    one, two = resolve_balls(make()), resolve_balls(make())
    assert one.events == two.events and one.kept == two.kept
    kept = [h for h in one.hulls if h is not None]
    assert not any(ball_collide(p, q) for i, p in enumerate(kept) for q in kept[i + 1:])
    naive = naive_resolution(make(), collide=ball_collide, bound=ball_bound,
                             strength=lambda h: h.joint.min_area)
    assert len(naive) < len(one.kept)
    assert all(o.min_area >= A_MIN for o in one.joints if o.status != "excluded")


def analytic_chain(rs, gap):
    xs = np.cumsum([0.0] + [gap] * (len(rs) - 1))
    return [BallHull((x, 0, 0), r, rim=0.0) for x, r in zip(xs, rs)]


def test_exclusions_in_a_chain_readmit_a_joint_that_fits_again():
    """7 mm apart no two neighbours fit (2 × 3.45 + d > 7 at A_min): the paper's heuristic
    drops the tip, then the middle; the tip, 14 mm from the base, is put back afterwards."""
    hulls = analytic_chain([4.0, 3.8, 3.6], 7.0)
    res = resolve_balls(hulls)
    assert [e[2] for e in res.events if e[0] == "exclude"] == [2, 1] and res.resets == 2
    assert res.excluded == [1] and res.joints[2].status == "readmitted"
    assert res.joints[2].r_max == res.joints[2].r_max_initial
    naive = naive_resolution(hulls, collide=ball_collide, bound=ball_bound,
                             strength=lambda h: h.joint.min_area)
    assert res.kept == naive == [0, 2]


def test_equally_weak_chain_excludes_the_middle_joint():
    hulls = analytic_chain([3.8, 3.8, 3.8], 7.0)
    res = resolve_balls(hulls)
    assert res.excluded == [1] and res.kept == [0, 2]
    assert [e[2] for e in res.events if e[0] == "exclude"] == [1]


@pytest.mark.parametrize("kw", [{"shrink": 0.0}, {"shrink": 1.0}, {"min_step": 0.0},
                                {"priority": [0.0]}])
def test_bad_arguments_raise(kw):
    with pytest.raises(ValueError):
        resolve_balls(three_spheres(), **kw)


def test_pipeline_report_keeps_a_chain_by_shrinking(tmp_path):
    """A 4-link cylinder whose joints are 7.5 mm apart at r_max ≈ 4 mm: every pair of
    neighbours collides at full size (the naive strategy keeps 2), shrinking keeps all 3."""
    from sdfjoint.pipeline import CarveSettings, PrinterSettings, run_carve
    from sdfjoint.synthetic import skinned_cylinder

    path = skinned_cylinder(tmp_path / "c4.glb", n_links=4, radius=4.0, length=30.0)
    rep = run_carve(path, CarveSettings(height=30.0, voxel=VOX, printer=PrinterSettings(clearance=D))).report
    joints = sorted(rep["joints"], key=lambda j: j["center"][2])
    assert len(joints) == 3 and all(j["accepted"] and j["status"] == "resolved" for j in joints)
    assert all(j["group"] == "C0" for j in joints)
    for a, b in zip(joints, joints[1:]):
        assert a["r_max_initial"] + b["r_max_initial"] + D > b["center"][2] - a["center"][2]
        assert a["r_max_final"] + b["r_max_final"] + D < b["center"][2] - a["center"][2]
    assert any(j["r_max_final"] < j["r_max_initial"] for j in joints)
    assert all(j["r_max"] == j["r_max_final"] and j["min_area_mm2"] >= A_MIN for j in joints)
    assert rep["collisions"]["groups"] == 1 and rep["collisions"]["excluded"] == 0
    assert rep["output"]["parts"] == 4 and rep["output"]["parts_match"]


def test_hinges_resolve_through_design_joint(finger):
    """A hinge pair (JointSpec type hinge) that no shrink can separate above A_min: one goes,
    the other keeps its full size, and the excluded one does not fit back."""
    spec = JointSpec(type="hinge")
    hulls = []
    for z in (10.0, 17.5):
        loc = JointLocation(0, np.array([0.0, 0.0, z]), np.array([0.0, 0.0, 1.0]), r_max=4.0,
                            section_radius=4.0 + 2 * VOX, loop_radius=4.0)
        hulls.append(JointHull.build(finger, loc, design_joint(spec, 4.0, D, a_min=A_MIN)))
    assert hulls[0].joint.type == "hinge" and joints_collide(finger, *hulls, inflate=D / 2)
    res = resolve_on_grid(finger, hulls, [spec, spec], d=D, a_min=A_MIN)
    assert len(res.excluded) == 1 and "infeasible" in kinds(res)
    (kept,) = res.kept
    assert res.joints[kept].r_max == 4.0 and res.hulls[kept].joint.type == "hinge"
    assert_no_overlap(finger, res.hulls)
