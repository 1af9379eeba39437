"""Carved ball-and-sockets against their model (§5.2, §5.3): areas, range, capture, bumps.

Each case carves one joint into a cylinder of radius r_max (so that A1's outer
circle is the body's) at 0.15 mm voxels and measures the carved voxel geometry:

* critical sections A1 (plane z = 0), A2 (cylinder ρ = r') and A3 (narrowest
  child section ⊥ n) by sampling the carved grid (trilinear, parts labelled) on
  a lattice of a quarter voxel; the measured area is within ``AREA_VOXELS``
  voxel × the section's boundary length of the analytic one (the boundary moved
  by at most that much; measured: ≤ 0.06 voxel for A1/A2, ≤ 0.51 voxel for A3,
  whose crease between ball and neck the trilinear reading rounds);
* range, beyond-range, capture and gap with :func:`sdfjoint.checks.motion.check_joint_motion`.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from sdfjoint.carving.hulls import JointHull, carve
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.joints.ball import Opening, optimize_ball_socket
from sdfjoint.rig.locate import JointLocation
from sdfjoint.checks.motion import JointParts, check_joint_motion
from sdfjoint.grid.labels import components

VOX = 0.15
LENGTH = 14.0
AREA_VOXELS = 0.75
RB = 0.7

CASES = {
    "default-5deg-bumps": (5.0, 0.3, dict(beta=math.radians(5)), RB),
    "elliptic-10x25-bumps": (5.0, 0.3, dict(phi_a=math.radians(10), phi_b=math.radians(25)), RB),
    # α + φb > 90°: the opening cuts two sectors out of the equator's section (A1 reduced)
    "elliptic-8x70": (5.0, 0.3, dict(phi_a=math.radians(8), phi_b=math.radians(70)), 0.0),
    "r4-d045-15deg": (4.0, 0.45, dict(beta=math.radians(15)), 0.0),
}


def cylinder(radius):
    x = np.arange(-radius - 1, radius + 1 + 1e-9, VOX)
    z = np.arange(-1, LENGTH + 1 + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    dr = np.hypot(X, Y) - radius
    dz = np.maximum(-Z, Z - LENGTH)
    sdf = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
    return SparseGrid.from_dense(sdf, (x[0], x[0], z[0]), VOX, 3 * VOX)


def place(grid, r_max, joint, normal=(0.0, 0.0, 1.0)):
    loc = JointLocation(0, np.array([0, 0, LENGTH / 2]), np.array(normal), r_max=r_max,
                        section_radius=r_max + 2 * VOX, loop_radius=r_max)
    return JointHull.build(grid, loc, joint)


_cache = {}


def carved(name):
    if name not in _cache:
        r_max, d, rng, rb = CASES[name]
        grid = cylinder(r_max)
        j = optimize_ball_socket(r_max, d, a_min=0, bump_radius=rb, **rng)
        assert j.feasible
        if "phi_a" in rng:  # the user's frame rotation turns the ellipse (θ = 0 along f)
            j.frame_rotation = math.radians(40)
        h = place(grid, r_max, j)
        out = carve(grid, [h])
        comps = components(out)
        _cache[name] = (grid, h, out, comps, JointParts(out, comps, h))
    return _cache[name]


def section_areas(h, parts):
    """(A1, A2, A3) measured on the carved grid, and each section's boundary length."""
    j, c = h.joint, h.location.center
    a, n, f = h.frame()
    s = VOX / 4
    R = h.location.r_max
    g = np.arange(-R - 2 * VOX, R + 2 * VOX + 1e-9, s)
    GX, GY = np.meshgrid(g, g, indexing="ij")
    disc = c + GX.ravel()[:, None] * f + GY.ravel()[:, None] * a

    def area(pts, part, cell):
        v, b = parts.parts_at(pts)
        return float(((v < 0) & (b == part)).sum()) * cell

    a1 = area(disc, parts.parent, s * s)
    rp = j.r_ball
    nt = int(2 * math.pi * rp / s)
    th = (np.arange(nt) + 0.5) * 2 * math.pi / nt
    TH, ZZ = np.meshgrid(th, np.arange(0, j.h + 2 * VOX, s), indexing="ij")
    cyl = (c + (rp * np.cos(TH)).ravel()[:, None] * f + (rp * np.sin(TH)).ravel()[:, None] * a
           + ZZ.ravel()[:, None] * n)
    a2 = area(cyl, parts.parent, 2 * math.pi * rp / nt * s)
    a3 = min(area(disc + z * n, parts.child, s * s) for z in np.arange(0, j.h + 1.5, s))
    # boundary lengths of the analytic sections
    r = j.r
    keep = 2 * j.areas[0] / (R * R - r * r)  # 2π − W
    wedges = 0 if keep > 2 * math.pi - 1e-9 else 2 * (R - r) * 2
    lengths = (keep * (R + r) + wedges, 2 * 2 * math.pi * rp, 2 * math.sqrt(math.pi * j.areas[2]))
    return (a1, a2, a3), lengths


@pytest.mark.parametrize("name", list(CASES))
def test_critical_sections_of_the_carved_joint_match_the_model(name):
    grid, h, out, comps, parts = carved(name)
    assert parts.separated
    measured, lengths = section_areas(h, parts)
    for k, (m, a, L) in enumerate(zip(measured, h.joint.areas, lengths)):
        assert abs(m - a) <= AREA_VOXELS * VOX * L, (f"A{k + 1}: measured {m:.3f} mm², model {a:.3f} mm², "
                                                     f"{(m - a) / (VOX * L):+.3f} voxel × boundary")


def test_elliptic_range_reduces_a1_when_the_opening_passes_90_degrees():
    _, h, _, _, _ = carved("elliptic-8x70")
    j = h.joint
    assert j.alpha + j.opening.phi_max > math.pi / 2
    full = math.pi * (j.r_max ** 2 - j.r ** 2)
    assert j.areas[0] < 0.9 * full


@pytest.mark.parametrize("name", list(CASES))
def test_the_joint_moves_through_exactly_its_range_and_holds_its_ball(name):
    grid, h, out, comps, parts = carved(name)
    m = check_joint_motion(out, comps, h)
    assert m.separated
    assert m.n_inside >= 9 and m.n_beyond >= 8
    # through the range: never deeper than one voxel into the parent (bumps excluded)
    assert m.range_ok, m
    # one step past the clearance the child runs into the parent
    assert m.beyond_ok, m
    # pulled by its play + 1.5 voxels in any of 26 directions it hits the socket (the
    # play is d towards the wall, more towards the lip's rim; see the next test)
    assert m.capture_ok, m
    # two separate parts with the clearance d at rest (minus a voxel), bumps included
    assert m.gap_ok and m.min_gap_mm >= h.joint.d - VOX, m


def test_lateral_and_downward_play_is_d():
    """Towards the cavity wall the ball's play is d: d + one voxel overlaps the socket."""
    _, h, out, comps, parts = carved("default-5deg-bumps")
    a, n, f = h.frame()
    dirs = np.array([f, -f, a, -a, -n, (f - n) / math.sqrt(2)])
    play = h.joint.capture_play(dirs, a, n, f)
    assert np.allclose(play, h.joint.d)
    ov = parts.overlap_moved((h.joint.d + VOX) * dirs)
    assert (ov >= 0.75).all(), ov  # about the voxel moved past the play
    assert (parts.overlap_moved((h.joint.d - VOX) * dirs) == 0).all()
    # along n the ball slides until it meets the lip's rim (more than d: the rim is above the ball)
    up = h.joint.capture_play(n[None], a, n, f)[0]
    assert h.joint.d < up < h.joint.r_ball
    assert parts.overlap_moved([(up + 1.5 * VOX) * n])[0] >= 0.25  # an edge contact
    assert parts.overlap_moved([(up - VOX) * n])[0] == 0


def test_the_check_sees_a_range_that_is_not_the_one_carved():
    """The motion check is not blind: a hull cut wider or narrower than claimed fails."""
    _, h15, out15, comps15, _ = carved("r4-d045-15deg")
    narrow = replace(h15.joint, beta=math.radians(5), opening=Opening.constant(math.radians(5)))
    m = check_joint_motion(out15, comps15, replace(h15, joint=narrow))
    assert m.range_ok and not m.beyond_ok
    wide = replace(h15.joint, beta=math.radians(25), opening=Opening.constant(math.radians(25)))
    m = check_joint_motion(out15, comps15, replace(h15, joint=wide))
    assert not m.range_ok
    # the elliptical range turned by 90° about n (its long axis where the short one was cut)
    _, he, oute, compse, _ = carved("elliptic-10x25-bumps")
    turned = replace(he.joint, frame_rotation=he.joint.frame_rotation + math.pi / 2)
    m = check_joint_motion(oute, compse, replace(he, joint=turned))
    assert not m.range_ok


def test_friction_bumps_sit_in_their_dimples_and_grip_when_turned():
    _, h, out, comps, parts = carved("default-5deg-bumps")
    j = h.joint
    b = h.bump_centres()
    assert len(b) == 6 and not h.bumps_dropped
    c = h.location.center
    a, n, f = h.frame()
    # below the equator, on the ball's surface
    assert np.allclose(np.linalg.norm(b - c, axis=1), j.r_ball)
    assert ((b - c) @ n < -(RB + j.d)).all()
    radial = (b - c) / np.linalg.norm(b - c, axis=1)[:, None]
    v, part = parts.parts_at(b + (RB - 1.5 * VOX) * radial)  # the bump's tip: child material
    assert (v < 0).all() and (part == parts.child).all()
    v, part = parts.parts_at(b + (RB + 0.5 * j.d) * radial)  # in the dimple: empty
    assert (v > 0).all()
    v, part = parts.parts_at(b + (RB + j.d + 2 * VOX) * radial)  # past the dimple: the socket wall
    assert (v < 0).all() and (part == parts.parent).all()
    # turning the ball half a bump spacing about n pushes the bumps into the wall by r_b − d
    from sdfjoint.joints.frame import rotation_about as _rot_axis

    M = np.stack([f, a, n], axis=1)
    twist = M @ _rot_axis(np.array([0, 0, 1.0]), math.pi / 6) @ M.T
    with_b = parts.overlap([twist], include_bumps=True)[0]
    assert with_b >= 0.7 * (RB - j.d) / VOX
    assert parts.overlap([twist])[0] <= 1.0


def test_bumps_that_would_break_through_the_body_are_dropped():
    grid = cylinder(4.6)  # thinner than the r_max the location claims
    j = optimize_ball_socket(5.0, 0.3, a_min=0, bump_radius=RB)
    h = place(grid, 5.0, j)
    assert j.r + RB + VOX > 4.6  # the ring's dimples reach past the surface
    assert len(h.bump_centres()) == 0 and "break through" in h.bumps_dropped
    out = carve(grid, [h])
    # no hole in the outer wall: the carved solid's surface stays on the cylinder there
    c = h.location.center
    a, n, f = h.frame()
    ring = c + 4.6 * np.array([math.cos(t) * f + math.sin(t) * a for t in np.linspace(0, 2 * math.pi, 64)]) \
        - 1.5 * (RB + 0.3) * n
    assert (np.abs(out.sample(ring)) < VOX).all()
