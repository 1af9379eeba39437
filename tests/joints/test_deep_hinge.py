"""The deep hinge (cut-away clevis): areas measured on carved voxels, a swing of 135° and more, optimiser.

Each case carves one deep hinge out of an analytic cylinder of radius r_max
(the body its areas are modelled on) at voxel 0.1 mm, with a = +x, n = +z,
f = −y (``fixtures.carved``).
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.checks import motion
from sdfjoint.errors import SettingsError
from sdfjoint.grid.labels import components
from sdfjoint.joints import design_joint
from sdfjoint.joints.deep_hinge import (DeepHinge, child_interval, child_section,
                                        deep_hinge_areas, optimize_deep_hinge, parent_section)
from sdfjoint.joints.settings import JointSpec

from fixtures.carved import CarvedJoint, assert_area, zone_points

VOX = 0.1
#: section areas match their analytic values within this many voxels times the section's perimeter
AREA_TOL_VOX = 0.1
#: ... and on A3's and A4's own planes, which may be tangent to a round face (the pin's −p)
AREA_TOL_VOX_SINGULAR = 0.5

# (r_max, d, γf, γb, r_b)
CASES = {
    "r5-d0.3-140/5": (5.0, 0.3, 140.0, 5.0, 0.0),
    "r4-d0.2-150/0": (4.0, 0.2, 150.0, 0.0, 0.0),
    "r5-d0.3-140/5-bumps": (5.0, 0.3, 140.0, 5.0, 0.7),
}


def _carved(r_max, d, gf, gb, rb):
    j = optimize_deep_hinge(r_max, d, gamma_f=math.radians(gf), gamma_b=math.radians(gb), a_min=0.0)
    j.bump_radius, j.bump_count = (rb, 3) if rb > 0 else (0.0, 0)
    j.frame_rotation = -0.5 * math.pi
    return CarvedJoint(j, r_max, VOX)


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def carved(request):
    return _carved(*CASES[request.param])


def test_two_parts_with_gap_d(carved):
    assert carved.j.feasible
    assert carved.n_labels == 2 and carved.child_label != carved.parent_label
    gap = ndimage.distance_transform_edt(~carved.child)[carved.parent].min() * VOX
    assert gap >= carved.j.d - VOX


def test_critical_areas_match_the_carved_sections(carved):
    j, cv = carved.j, carved
    if j.bump_count:
        pytest.skip("the bumps' dimples change the knuckle's sections")
    a1, a2, a3, a4 = j.areas
    args = (j.R, j.r, j.b, j.r_max, j.d, j.gamma_f, j.gamma_b)
    # A1: the pin's disc in both gaps between the knuckle's faces and the prongs
    total, perim = 0.0, 0.0
    for side in (-1, 1):
        area, per = cv.section(cv.c + side * (0.5 * j.b - 0.5 * j.d) * cv.a, cv.f, cv.n, j.R, cv.parent_label,
                               keep=lambda S, T: np.hypot(S, T) < 0.5 * (j.p + j.R))
        total, perim = total + area, perim + per
    assert_area(total, a1, perim, AREA_TOL_VOX, VOX)
    # A2: the knuckle's ring at the axis' plane
    area, per = cv.section_z(0.0, cv.child_label)
    assert_area(area, a2, per, AREA_TOL_VOX, VOX)
    # the child's and the parent's sections on planes two voxels or more from the round faces'
    # tangents (there a section changes as the square root of the distance: sub-voxel rounding)
    for z0 in (0.5 * j.r, 0.5 * (j.r + j.L), j.R + 2 * VOX, 1.5 * j.R):
        area, per = cv.section_z(z0, cv.child_label)
        s = float(child_section(z0, *args))
        assert_area(area, s, per, AREA_TOL_VOX, VOX)
        assert s >= a4 - 1e-6
    for z0 in (0.0, -0.5 * j.p, -0.5 * (j.p + j.L), -j.R - 2 * VOX, -1.5 * j.R):
        area, per = cv.section_z(z0, cv.parent_label)
        s = float(parent_section(z0, *args))
        assert_area(area, s, per, AREA_TOL_VOX, VOX)
        assert s >= a3 - 1e-6
    # and A3, A4 on their own planes
    _, (z3, z4) = deep_hinge_areas(*args)
    for z0, label, a in ((float(z3), cv.parent_label, a3), (float(z4), cv.child_label, a4)):
        area, per = cv.section_z(z0, label)
        assert_area(area, a, per, AREA_TOL_VOX_SINGULAR, VOX)


def test_child_folds_through_135_degrees_and_no_further(carved):
    j, cv = carved.j, carved
    assert math.degrees(j.gamma_f) >= 135
    step = 2.5 * VOX / j.contact_radius
    inside, beyond = j.range_rotations(cv.a, cv.n, cv.f, step)
    ang = [math.atan2((R @ cv.n) @ cv.f, (R @ cv.n) @ cv.n) for R in inside]
    assert max(ang) == pytest.approx(j.gamma_f) and min(ang) == pytest.approx(-j.gamma_b, abs=1e-9)
    if j.bump_count:
        return  # the bumps rub the slot's wall by design: the motion check leaves them out
    assert max(cv.moved_overlap(rot=R) for R in inside) == 0
    assert min(cv.moved_overlap(rot=R) for R in beyond) > 0


def test_child_is_captured(carved):
    j, cv = carved.j, carved
    if j.bump_count:
        pytest.skip("the bumps hold the child by design")
    for v in (cv.a, -cv.a, cv.n, -cv.n, cv.f, -cv.f):
        assert cv.moved_overlap(shift=(j.d - VOX) * v) == 0
        assert cv.moved_overlap(shift=(j.d + VOX) * v) > 0


def test_motion_check_passes(carved):
    res = motion.check_joint_motion(carved.out, components(carved.out), carved.hull)
    assert res.ok, res
    assert res.n_inside * res.step_deg >= 135


def test_bumps_sit_on_the_knuckle_rim_under_the_parent():
    j = optimize_deep_hinge(5.0, 0.3, gamma_f=math.radians(140), gamma_b=math.radians(5), a_min=0.0)
    j.bump_radius, j.bump_count = 0.7, 3
    a, n, f = np.eye(3)
    b = j.bump_centres(np.zeros(3), a, n, f)
    assert len(b) == 3
    assert np.allclose(np.hypot(b @ n, b @ f), j.L)
    phi = np.degrees(np.arctan2(b @ f, b @ n)) % 360
    m = math.degrees(math.asin((0.7 + 0.3) / j.L))
    assert (phi >= 90 + 70 + 5 + m - 1e-6).all() and (phi <= 270 - 2.5 - m + 1e-6).all()


def test_the_notch_covers_the_body_at_the_zone_ends():
    j = optimize_deep_hinge(5.0, 0.3, gamma_f=math.radians(140), gamma_b=math.radians(5), a_min=0.0)
    radius = 6.5
    c1, c2 = child_interval(j.zone_z_top(radius) - j.d, j.d, j.gamma_f, j.gamma_b)
    assert c1 <= -radius and c2 >= radius
    c1, c2 = child_interval(-j.zone_z_lo(radius) - j.d, j.d, j.gamma_f, j.gamma_b)  # the parent's mirror
    assert c1 <= -radius and c2 >= radius


def _brute_force(r_max, d, gf, gb, n=36):
    """The best min(A1..A4) on a dense lattice of (R, r, b), b also on the inscribed sphere's bound."""
    R = np.linspace(2 * d, r_max, n)[:, None, None]
    r = np.linspace(d, r_max, n)[None, :, None]
    b = np.linspace(2 * d, 2 * r_max, n)[None, None, :]
    best = 0.0
    for bb in (b, 2 * np.sqrt(np.maximum(r_max ** 2 - R ** 2, 0)) * (1 - 1e-9) + 0 * b[..., :1]):
        areas, _ = deep_hinge_areas(R, r, bb, r_max, d, gf, gb)
        m = np.min(np.stack(areas), axis=0)
        best = max(best, float(np.nanmax(np.where(np.isfinite(m), m, 0.0))))
    return best


@pytest.mark.parametrize("r_max, d, gf, gb", [(5.0, 0.3, 140, 5), (3.0, 0.2, 150, 10), (8.0, 0.4, 135, 0)])
def test_optimum_matches_brute_force(r_max, d, gf, gb):
    gf, gb = math.radians(gf), math.radians(gb)
    j = optimize_deep_hinge(r_max, d, gamma_f=gf, gamma_b=gb, a_min=0.0)
    bf = _brute_force(r_max, d, gf, gb)
    assert j.feasible and j.min_area >= bf * (1 - 0.01)
    assert j.min_area <= bf * 1.05  # the lattice is close to the optimum: the optimiser finds no more


def test_design_and_bad_settings():
    j = design_joint(JointSpec(type="deep_hinge", gamma_f_deg=140, gamma_b_deg=5), 6.0, 0.3, a_min=10.0,
                     bump_radius=0.7)
    assert isinstance(j, DeepHinge) and j.feasible and j.bump_count == 3
    assert design_joint(JointSpec(type="deep_hinge", gamma_f_deg=140), 1.0, 0.3, a_min=10.0).feasible is False
    with pytest.raises(SettingsError, match="must be in"):
        optimize_deep_hinge(5.0, 0.3, gamma_f=math.radians(170), gamma_b=0.0)
    with pytest.raises(SettingsError, match="clearance"):
        optimize_deep_hinge(5.0, 0.0)


def test_compiled_hull_matches_the_numpy_model(carved):
    """Inside the zone the compiled hull is the numpy model's, and it splits the body into PK and CK."""
    j, cv = carved.j, carved
    pts = zone_points(cv)
    m = len(pts)
    far = np.ones(m, dtype=bool)
    if len(cv.hull.bump_centres()):
        far = np.linalg.norm(pts[:, None] - cv.hull.bump_centres()[None], axis=2).min(axis=1) > 1.5
    q = pts - cv.c
    model = j.hull_model(q @ cv.f, q @ cv.a, q @ cv.n)
    hull = cv.hull.sdf(pts)
    # the zone's own distance is below −0.3 mm here: within 0.3 mm of a part the two agree exactly
    near = far & (np.abs(model) < 0.3)
    assert near.sum() > 1000 and np.abs(hull - model)[near].max() < 1e-9
    assert ((hull < 0) == (model < 0))[far].all()
