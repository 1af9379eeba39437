"""Hinge joints (§5.2 eq. 5, §5.3): areas measured on carved voxels, range, capture, optimiser.

Each case carves one hinge out of an analytic cylinder of radius r_max (the
body the areas are modelled on) at voxel 0.1 mm, with the joint frame turned so
that the hinge axis a is the grid's x axis (n = z, f = −y).
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.errors import SettingsError
from sdfjoint.joints.hinge import Hinge, hinge_areas, hinge_geometry, optimize_hinge, parent_section
from sdfjoint.joints.frame import joint_frame

from fixtures.carved import CarvedJoint, assert_area, zone_points

VOX = 0.1
#: section areas match their analytic values within this many voxels times the section's perimeter
#: (trilinear SDF, fractional coverage of SAMPLE squares: a small fraction of a voxel) ...
AREA_TOL_VOX = 0.1
#: ... and within this many on a plane tangent to a curved face or through a crease (A3 on the
#: pin's tangent plane, A4 where the neck meets the knuckle's rim): there the section changes
#: as the square root of the distance to the plane, so sub-voxel rounding of the surface
#: shows more
AREA_TOL_VOX_SINGULAR = 0.5

# (r_max, d, gamma_f, gamma_b) optimised, and one hand-set hinge whose forward swing cuts
# its fork below the axis (α + γf > 90°, reduction A' on A3, weakest plane between axis and pin)
CASES = {
    "r4-d0.2-30/0": (4.0, 0.2, 30.0, 0.0, None),
    "r5-d0.3-45/45": (5.0, 0.3, 45.0, 45.0, None),
    "r5-d0.3-65/20": (5.0, 0.3, 65.0, 20.0, None),
    "r5-d0.3-70/10-hand": (5.0, 0.3, 70.0, 10.0, (3.0, 1.5, 3.0)),
}


class Carved(CarvedJoint):
    """One hinge carved out of a cylinder: grid, labels, parts and helpers."""

    def __init__(self, r_max, d, gf, gb, hand, bumps=(0.0, 0)):
        gf, gb = math.radians(gf), math.radians(gb)
        if hand is None:
            j = optimize_hinge(r_max, d, gamma_f=gf, gamma_b=gb, a_min=0.0)
        else:
            j = Hinge(r_max=r_max, d=d, gamma_f=gf, gamma_b=gb, R=hand[0], r=hand[1], b=hand[2])
            j.areas = tuple(float(a) for a in hinge_areas(*hand, r_max, d, gf, gb))
            j.feasible = True
        j.bump_radius, j.bump_count = bumps
        j.frame_rotation = -0.5 * math.pi  # a = +x, n = +z, f = −y
        super().__init__(j, r_max, VOX)


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def carved(request):
    return Carved(*CASES[request.param])


def _close(measured, analytic, perim, tol_vox=AREA_TOL_VOX):
    assert_area(measured, analytic, perim, tol_vox, VOX)


def test_two_separate_parts_with_gap_d(carved):
    assert carved.j.feasible
    assert carved.n_labels == 2
    assert carved.child_label != carved.parent_label and carved.child_label and carved.parent_label
    gap = ndimage.distance_transform_edt(~carved.child)[carved.parent].min() * VOX
    assert gap >= carved.j.d - VOX
    inside_before = carved.grid.dense((0, 0, 0), carved.grid.shape) < 0
    assert not ((carved.lab > 0) & ~inside_before).any()


def test_critical_areas_match_the_carved_sections(carved):
    j, cv = carved.j, carved
    g = {k: float(v) for k, v in hinge_geometry(j.R, j.r, j.b, j.d, j.gamma_f, j.gamma_b).items()}
    a1, a2, a3 = j.areas
    # A1: the pin's disc in both gaps between the knuckle's faces and the prongs (double shear)
    total, perim = 0.0, 0.0
    for side in (-1, 1):
        x0 = side * (0.5 * j.b - 0.5 * j.d)
        area, per = cv.section(cv.c + x0 * cv.a, cv.f, cv.n, j.R, cv.parent_label,
                               keep=lambda S, T: np.hypot(S, T) < 0.5 * (g["p"] + j.R))
        total += area
        perim += per
    _close(total, a1, perim)
    # A2: the knuckle's ring at the axis plane
    area, per = cv.section_z(0.0, cv.child_label)
    _close(area, a2, per)
    # A4 = A2: the neck where the eroded wedge meets the knuckle's rim (below T)
    t_low = (j.h + j.d) / math.cos(max(j.gamma_f, j.gamma_b))
    if g["zw"] < t_low - 2 * VOX:
        area, per = cv.section_z(g["zw"], cv.child_label)
        _close(area, j.a4, per, AREA_TOL_VOX_SINGULAR)
        assert j.a4 == pytest.approx(a2)
    # A3: the fork at its weakest plane, and S(z0) on other planes between the pin and the axis
    z3 = j.a3_plane
    tangent = abs(z3 + g["p"]) < 1e-6
    for z0 in (-g["p"] - VOX, -0.9 * g["p"], -0.5 * g["p"], 0.0):
        area, per = cv.section_z(z0, cv.parent_label)
        s = float(parent_section(z0, j.R, j.r, j.b, j.r_max, j.d, j.gamma_f, j.gamma_b)[0])
        _close(area, s, per)
        assert s >= a3 - 1e-9
    area, per = cv.section_z(z3, cv.parent_label)
    _close(area, a3, per, AREA_TOL_VOX_SINGULAR if tangent else AREA_TOL_VOX)


def test_child_turns_through_its_range_and_no_further(carved):
    """Turned about a through [−γb, γf] the child never lands in the parent; one step past
    the clearance angle d / r_max beyond either end (2.5 voxels at the body's edge) it does."""
    j, cv = carved.j, carved
    step = 2.5 * VOX / j.contact_radius
    inside, beyond = j.range_rotations(cv.a, cv.n, cv.f, step)
    assert len(inside) >= (j.gamma_f + j.gamma_b) / step
    # the turns are about a and span exactly [−γb, γf]
    ang = [math.atan2((R @ cv.n) @ cv.f, (R @ cv.n) @ cv.n) for R in inside]
    assert min(ang) == pytest.approx(-j.gamma_b) and max(ang) == pytest.approx(j.gamma_f)
    assert all(np.allclose(R @ cv.a, cv.a) for R in inside)
    assert max(cv.moved_overlap(rot=R) for R in inside) == 0
    assert min(cv.moved_overlap(rot=R) for R in beyond) > 0


def test_pin_is_captured(carved):
    """Pushed d + one voxel along ±a, ±n, ±f the child hits the parent; d − one voxel it does not.

    The pin has play d radially and the knuckle's faces d axially, so the free
    travel along a unit direction u is d / max(|u·a|, |u − (u·a)a|) (up to √2 d
    at 45° between a and the n-f plane): checked on other directions too.
    """
    j, cv = carved.j, carved
    for v in (cv.a, -cv.a, cv.n, -cv.n, cv.f, -cv.f):
        assert cv.moved_overlap(shift=(j.d - VOX) * v) == 0
        assert cv.moved_overlap(shift=(j.d + VOX) * v) > 0
    rng = np.random.default_rng(4)
    dirs = rng.normal(size=(6, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for u, free in zip(dirs, j.capture_play(dirs, cv.a, cv.n, cv.f)):
        ua = abs(u @ cv.a)
        assert free == pytest.approx(j.d / max(ua, math.sqrt(1 - ua * ua)))
        assert cv.moved_overlap(shift=(free - VOX) * u) == 0
        assert cv.moved_overlap(shift=(free + VOX) * u) > 0


def test_motion_check_passes(carved):
    from sdfjoint.checks import motion
    from sdfjoint.grid.labels import components

    res = motion.check_joint_motion(carved.out, components(carved.out), carved.hull)
    assert res.ok, res


# -- optimiser (eq. 5) ------------------------------------------------------------------------

def _brute_force(r_max, d, gf, gb, n=24):
    """Dense search over (R, r, b) in their natural ranges, then again around the best point.

    Each round searches the window of ±6 lattice cells of the last round's best
    point on a lattice of the same size (the cell shrinks to about half each round).

    Besides the lattice's b values every (R, r) also tries b on the inscribed
    sphere's bound (just inside r_max² = (b/2)² + R²), where a box lattice is sparse.
    """
    lo = np.array([2 * d, d, 2 * d])
    hi = np.array([r_max, r_max, 2 * r_max])
    best, arg = -1.0, None
    for _ in range(10):
        axes = [np.linspace(lo[i], hi[i], n) for i in range(3)]
        R, r, b = np.meshgrid(*axes, indexing="ij")
        b_edge = 2 * np.sqrt(np.maximum(r_max ** 2 - R[..., :1] ** 2, 0.0)) * (1 - 1e-9)
        R, r, b = (np.concatenate([v, e], axis=2) for v, e in ((R, R[..., :1]), (r, r[..., :1]), (b, b_edge)))
        a = hinge_areas(R, r, b, r_max, d, gf, gb)
        m = np.fmin(np.fmin(a[0], a[1]), a[2])
        k = np.unravel_index(int(np.nanargmax(m)), m.shape)
        if m[k] > best:
            best, arg = float(m[k]), np.array([R[k], r[k], b[k]])
        cell = (hi - lo) / (n - 1)
        lo, hi = arg - 6 * cell, arg + 6 * cell
    return best, arg


@pytest.mark.parametrize("r_max,d,gf_deg,gb_deg", [(5.0, 0.3, 45.0, 45.0), (4.0, 0.2, 30.0, 10.0),
                                                   (8.0, 0.3, 30.0, 70.0), (3.0, 0.3, 85.0, 85.0)])
def test_optimum_matches_brute_force(r_max, d, gf_deg, gb_deg):
    gf, gb = math.radians(gf_deg), math.radians(gb_deg)
    j = optimize_hinge(r_max, d, gamma_f=gf, gamma_b=gb, a_min=0.0)
    assert j.feasible and j.reason == ""
    bf, _ = _brute_force(r_max, d, gf, gb)
    # never worse than the dense search, and not better than the true max (the search is fine)
    assert j.min_area >= bf * (1 - 1e-6)
    assert j.min_area <= bf * 1.001
    # constraints of eq. 5
    assert j.r > d and j.R > d + j.r and r_max ** 2 > (j.b / 2) ** 2 + j.R ** 2 and j.b > 2 * d
    # the max-min point: A1 = A2 balanced, A3 not below them (the inscribed sphere bounds R and b)
    a1, a2, a3 = j.areas
    assert abs(a1 - a2) < 1e-3 * min(a1, a2)
    assert a3 >= min(a1, a2) - 1e-9
    assert r_max ** 2 - (j.b / 2) ** 2 - j.R ** 2 < 1e-3 * r_max ** 2


def test_swing_reduction_lowers_a3_and_moves_its_plane():
    R, r, b, r_max, d = 3.0, 1.5, 3.0, 5.0, 0.3
    a3_small = hinge_areas(R, r, b, r_max, d, math.radians(20), math.radians(20))[2]
    p = r - d
    # no cut below the axis: the weakest plane is the pin's tangent plane, closed form
    assert a3_small == pytest.approx(math.pi * r_max ** 2 - 2 * b * math.sqrt(R * R - p * p))
    j = Hinge(r_max=r_max, d=d, gamma_f=math.radians(70), gamma_b=math.radians(10), R=R, r=r, b=b)
    assert j.alpha + j.gamma_f > math.pi / 2
    a3_big = hinge_areas(R, r, b, r_max, d, j.gamma_f, j.gamma_b)[2]
    assert a3_big < a3_small
    assert -p < j.a3_plane < 0  # between the pin and the axis
    # it is the minimum of S over the planes (dense check)
    zs = np.linspace(-p, 0, 4001)
    s = parent_section(zs, R, r, b, r_max, d, j.gamma_f, j.gamma_b)[0]
    assert s.min() - 1e-3 <= a3_big <= s.min() + 1e-9


def test_infeasible_and_weak_hinges_are_rejected():
    j = optimize_hinge(0.6, 0.3, gamma_f=0.5, gamma_b=0.5)
    assert not j.feasible and j.reason.startswith("infeasible")
    j = optimize_hinge(2.0, 0.3, gamma_f=0.5, gamma_b=0.5, a_min=10.0)
    assert not j.feasible and "A_min" in j.reason
    assert 0 < j.min_area < 10.0


def test_bad_settings_raise():
    with pytest.raises(SettingsError):
        optimize_hinge(5.0, 0.0, gamma_f=0.5, gamma_b=0.5)
    with pytest.raises(SettingsError):
        optimize_hinge(5.0, 0.3, gamma_f=math.radians(90), gamma_b=0.5)
    with pytest.raises(SettingsError):
        optimize_hinge(5.0, 0.3, gamma_f=0.5, gamma_b=-0.1)


def test_design_joint_builds_a_hinge():
    from sdfjoint.joints import design_joint
    from sdfjoint.joints.settings import JointSpec

    j = design_joint(JointSpec(type="hinge", gamma_f_deg=40, gamma_b_deg=20, frame_rotation_deg=30),
                     5.0, 0.3, a_min=3.0)
    assert j.type == "hinge" and j.feasible
    assert j.gamma_f == pytest.approx(math.radians(40))
    assert j.frame_rotation == pytest.approx(math.radians(30))


def test_friction_bumps_on_the_knuckle():
    """Bumps (§5.3) sit on the knuckle's rim outside the swept opening; the parts stay apart by d."""
    j = optimize_hinge(5.0, 0.3, gamma_f=math.radians(40), gamma_b=math.radians(30), a_min=0.0)
    j.bump_radius, j.bump_count = 0.7, 3
    a, n, f = joint_frame(np.array([0, 0, 1.0]), -0.5 * math.pi)
    b = j.bump_centres(np.zeros(3), a, n, f)
    assert b.shape == (3, 3)
    assert np.allclose(np.hypot(b @ n, b @ f), j.R - j.d) and np.allclose(b @ a, 0.0)
    phi = np.mod(np.arctan2(b @ f, b @ n), 2 * math.pi)
    m = math.asin((j.bump_radius + j.d) / (j.R - j.d))
    assert (phi >= j.alpha + j.gamma_f + j.gamma_b + m - 1e-9).all()
    assert (phi <= 2 * math.pi - (j.alpha + j.gamma_f + j.gamma_b + m) + 1e-9).all()
    # a range that leaves no wall under the rim: no bumps, and the reason
    wide = Hinge(r_max=5.0, d=0.3, gamma_f=math.radians(85), gamma_b=math.radians(85), R=j.R, r=j.r, b=j.b,
                 bump_radius=0.7, bump_count=2)
    assert len(wide.bump_centres(np.zeros(3), a, n, f)) == 0 and "bumps_dropped" in wide.extra


def test_carved_hinge_with_bumps_moves_and_holds():
    from sdfjoint.checks import motion
    from sdfjoint.grid.labels import components

    cv = Carved(5.0, 0.3, 40.0, 30.0, None, bumps=(0.7, 3))
    b = cv.hull.bump_centres()
    assert len(b) == 3 and cv.hull.bumps_dropped == ""
    assert cv.n_labels == 2
    gap = ndimage.distance_transform_edt(~cv.child)[cv.parent].min() * VOX
    assert gap >= cv.j.d - VOX
    # each bump's outer half is on the knuckle (the child), sticking into the slot's wall
    for bc in b:
        radial = bc - (bc @ cv.a) * cv.a
        out = bc + 0.5 * cv.j.bump_radius * radial / np.linalg.norm(radial)
        assert cv.lab[tuple(np.round(cv.out.world_to_voxel(out)).astype(int))] == cv.child_label
    res = motion.check_joint_motion(cv.out, components(cv.out), cv.hull)
    assert res.ok, res


def _keeps_reference(j, x, y, z):
    """The parent's and child's kept sets of the hinge (hinge.py docstring) in plain numpy."""
    g = {k: float(v) for k, v in hinge_geometry(j.R, j.r, j.b, j.d, j.gamma_f, j.gamma_b).items()}
    rho = np.hypot(y, z)
    phi = np.arctan2(y, z)
    strip = np.abs(x) < 0.5 * j.b
    slot = strip & (rho < j.R)
    opening = strip & (rho <= g["ro"]) & (phi >= -(g["alpha"] + j.gamma_b)) & (phi <= g["alpha"] + j.gamma_f)
    parent = ((z <= g["h"]) & ~(slot | opening)) | (rho <= g["p"])
    # the neck: the wedge |φ| <= α eroded by d (distance to both edges >= d), clipped at ρ_n
    edge = lambda t: np.where(y * np.sin(t) + z * np.cos(t) >= 0, np.abs(y * np.cos(t) - z * np.sin(t)), rho)
    neck = ((np.abs(phi) <= g["alpha"]) & (np.minimum(edge(g["alpha"]), edge(-g["alpha"])) >= j.d)
            & (rho <= g["rn"]))
    hd = g["h"] + j.d
    gf, gb = j.gamma_f, j.gamma_b
    T = (z * np.cos(gf) - y * np.sin(gf) >= hd) & (z * np.cos(gb) + y * np.sin(gb) >= hd)
    child = ((np.abs(x) <= 0.5 * j.b - j.d) & (rho >= j.r) & ((rho <= g["L"]) | neck)) | T
    return parent, child


def test_hull_kernel_matches_a_numpy_reference(carved):
    """Inside the zone the kernel's hull is exactly what neither part keeps."""
    j, cv = carved.j, carved
    pts = zone_points(cv)
    s = cv.hull.sdf(pts)
    q = pts - cv.c
    parent, child = _keeps_reference(j, q @ cv.a, q @ cv.f, q @ cv.n)
    assert not (parent & child).any()
    clear = np.abs(s) > 1e-9
    assert ((s < 0) == ~(parent | child))[clear].all()


# ------------------------------------------------------------------ optimiser kernels
SWINGS = [(30.0, 0.0), (60.0, 60.0), (80.0, 10.0), (85.0, 85.0)]


@pytest.mark.parametrize("gf,gb", SWINGS)
def test_objective_kernel_matches_the_vectorised_objective(gf, gb):
    """_hinge_opt_kernels.min_area_u is hinge._min_area_u (A3's plane search, its floor) at one point."""
    from sdfjoint.joints import _hinge_kernels as ho
    from sdfjoint.joints.hinge import _min_area_u

    r_max, d = 6.0, 0.3
    g = (math.radians(gf), math.radians(gb))
    u = np.random.default_rng(1).random((3, 4000))
    u[:, :8] = [[0, 1, 0, 1, 0, 1, 0, 1], [0, 0, 1, 1, 0, 0, 1, 1], [0, 0, 0, 0, 1, 1, 1, 1]]  # corners
    ref = _min_area_u(u, r_max, d, *g)
    got = np.array([ho.min_area_u(a, b, c, r_max, d, *g) for a, b, c in u.T])
    assert (ref > 0).sum() > 1000 and (ref == 0).sum() > 100
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gf,gb", SWINGS[1:3])
def test_hinge_nelder_mead_finds_scipys_optimum(gf, gb):
    from scipy.optimize import minimize

    from sdfjoint.joints import _hinge_kernels as ho

    fix = (5.0, 0.3, math.radians(gf), math.radians(gb))
    x0 = np.array([0.4, 0.5, 0.6])
    sim = x0 + np.vstack([np.zeros(3), np.eye(3) * 0.01])
    ref = minimize(lambda x: ho._neg(np.asarray(x, dtype=np.float64), *fix), x0=x0, method="Nelder-Mead",
                   options={"xatol": 1e-9, "fatol": 1e-10, "maxiter": 800, "initial_simplex": sim})
    x, fun, nfev = ho.nelder_mead(sim, *fix, 1e-9, 1e-10, 800)
    # the same optimum as scipy's Nelder–Mead from the same simplex, to its tolerances
    assert fun == pytest.approx(ref.fun, rel=1e-9) and np.allclose(x, ref.x, atol=1e-7)
    assert 0 < nfev <= 800
    assert fun < ho._neg(x0, *fix)


def test_grid_kernel_is_the_first_maximum_of_the_grid():
    from sdfjoint.joints import _hinge_kernels as ho
    from sdfjoint.joints.hinge import _min_area_u

    fix = (5.0, 0.3, math.radians(70), math.radians(20))
    axes = [np.linspace(0.1, 0.9, 9), np.linspace(0.0, 1.0, 11), np.linspace(0.3, 1.0, 7)]
    M = _min_area_u(np.meshgrid(*axes, indexing="ij"), *fix)
    idx = np.unravel_index(int(np.argmax(M)), M.shape)
    best, *got = ho.grid_best(*axes, *fix)
    assert tuple(got) == tuple(int(i) for i in idx)
    assert best == pytest.approx(M[idx], rel=1e-12)
