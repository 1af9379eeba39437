"""sdfjoint.checks.motion's fast pose sweep: the same overlaps as reading every point, and the bounds it skips by.

The sweep (``JointParts._depths``) skips shell points that a lower bound of the
parent's field per bin of (ρ, z) about the joint centre shows cannot reach a
pose's maximum; these tests hold it to the reference sweep that reads every
point (``reference=True``), hold the bound to the trilinear field it bounds,
and the field's scatter and the shell's extraction to plain numpy.
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.checks import _motion_kernels as mk
from sdfjoint.carving.hulls import JointHull, carve
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.joints.hinge import optimize_hinge
from sdfjoint.joints.ball import optimize_ball_socket
from sdfjoint.joints.frame import rotation_about as _rot_axis
from sdfjoint.rig.locate import JointLocation
from sdfjoint.checks.motion import _BIN, _DIAG, SHELL_VOXELS, JointParts, _fibonacci, check_joint_motion
from sdfjoint.grid.labels import components

VOX = 0.15


def _cylinder(r, z_lo, z_hi):
    x = np.arange(-r - 1, r + 1 + 1e-9, VOX)
    z = np.arange(z_lo - 1, z_hi + 1 + 1e-9, VOX)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    dr = np.hypot(X, Y) - r
    dz = np.maximum(z_lo - Z, Z - z_hi)
    sdf = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
    return SparseGrid.from_dense(sdf, (x[0], x[0], z[0]), VOX, 3 * VOX)


@pytest.fixture(scope="module")
def ball():
    """A ball-and-socket joint (r_max 3.5 mm) with friction bumps, carved at the middle of a 4.5 mm cylinder."""
    grid = _cylinder(4.5, 0.0, 10.0)
    loc = JointLocation(0, np.array([0, 0, 5.0]), np.array([0, 0, 1.0]), r_max=3.5,
                        section_radius=3.5 + 2 * VOX, loop_radius=3.5)
    j = optimize_ball_socket(3.5, 0.3, beta=math.radians(25), a_min=0, bump_radius=0.4)
    h = JointHull.build(grid, loc, j)
    out = carve(grid, [h])
    comps = components(out)
    return h, out, comps, JointParts(out, comps, h)


@pytest.fixture(scope="module")
def hinge():
    """A hinge (a = x) carved out of a 4 mm cylinder."""
    j = optimize_hinge(4.0, 0.3, gamma_f=math.radians(45), gamma_b=math.radians(30), a_min=0.0)
    j.frame_rotation = -0.5 * math.pi
    grid = _cylinder(4.0, j.zone_z_lo(4.5) - 2, j.zone_z_top(4.5) + 2)
    loc = JointLocation(0, np.zeros(3), np.array([0, 0, 1.0]), r_max=4.0, section_radius=4.0 + 2 * VOX,
                        loop_radius=4.0)
    h = JointHull.build(grid, loc, j)
    out = carve(grid, [h])
    comps = components(out)
    return h, out, comps, JointParts(out, comps, h)


def _poses(h, parts, rng):
    """The check's own poses, and random turns, shifts and turns with shifts about c."""
    a, n, f = h.frame()
    step = 2.5 * VOX / float(getattr(h.joint, "contact_radius", h.location.r_max))
    inside, beyond = h.joint.range_rotations(a, n, f, step)
    dirs = _fibonacci(26)
    play = np.asarray(h.joint.capture_play(dirs, a, n, f), dtype=np.float64)
    fin = np.isfinite(play)
    shifts = (play[fin] + 1.5 * VOX)[:, None] * dirs[fin]
    turns = np.array([_rot_axis(rng.normal(size=3), 0.6 * rng.random()) for _ in range(24)])
    moves = 0.6 * rng.normal(size=(24, 3))
    eye = np.broadcast_to(np.eye(3), (len(shifts), 3, 3))
    zero = lambda m: np.zeros((len(m), 3))  # noqa: E731
    return {"inside": (inside, zero(inside)), "beyond": (beyond, zero(beyond)), "capture": (eye, shifts),
            "turns": (turns, zero(turns)), "turns+shifts": (turns, moves),
            "small shifts": (np.broadcast_to(np.eye(3), (24, 3, 3)), 0.3 * moves)}


@pytest.mark.parametrize("which", ["ball", "hinge"])
def test_fast_sweep_gives_the_reference_overlaps(which, request):
    """Every pose set, with and without the bump points: the same overlaps, to the last bit."""
    h, _, _, parts = request.getfixturevalue(which)
    rng = np.random.default_rng(3)
    for name, (R, t) in _poses(h, parts, rng).items():
        for bumps in (False, True):
            ref = parts._depths(R, t, bumps, reference=True)
            got = parts._depths(R, t, bumps)
            assert np.array_equal(got, ref), (which, name, bumps, got, ref)
            if name in ("beyond", "capture"):
                assert (ref > 0).any()  # poses that meet the parent: the bound skips, not the max


def test_hinge_rotations_share_its_axis(hinge):
    """The hinge's turns keep its axis a: the bound's z runs along a (ρ and z fixed per point)."""
    h, _, _, parts = hinge
    a, n, f = h.frame()
    inside, _ = h.joint.range_rotations(a, n, f, 0.05)
    u = parts._axis(inside)
    assert abs(abs(float(u @ a)) - 1) < 1e-9
    ball_like = np.array([_rot_axis(np.array([1.0, 0, 0]), 0.3), _rot_axis(np.array([0, 1.0, 0]), 0.3)])
    assert np.allclose(parts._axis(ball_like), n)  # no common axis: the joint's normal


@pytest.mark.parametrize("which", ["ball", "hinge"])
def test_floor_table_bounds_the_trilinear_field(which, request):
    """F(x') >= table[b, bz, 0] − ρ' vox and >= table[b, bz, 1] at points near the parent and at random."""
    h, _, _, parts = request.getfixturevalue(which)
    n = h.frame()[1]
    table, _, zoff = parts._floor_table(n)
    rng = np.random.default_rng(5)
    # points of the block where the parent's field is small (where the bound has to hold tightly)
    near = np.argwhere(parts.pf < 2 * VOX)
    x = parts.blk.world(near[rng.integers(0, len(near), 20000)]) + rng.uniform(-VOX, VOX, (20000, 3))
    x = np.concatenate([x, parts.c + rng.uniform(-parts.half, parts.half, (20000, 3))])
    f = ndimage.map_coordinates(parts.pf, parts.blk.coords(x), order=1, mode="constant", cval=parts.far)
    d = (x - parts.c) / VOX
    rho = np.linalg.norm(d, axis=1)
    b, bz = (rho / _BIN).astype(int), ((d @ n + zoff) / _BIN).astype(int)
    ok = (b < table.shape[0]) & (bz >= 0) & (bz < table.shape[1])
    assert ok.mean() > 0.9
    lower = np.array([mk._floor(*table[i, k], VOX, parts._cap, _DIAG, r) for i, k, r in zip(b[ok], bz[ok], rho[ok])])
    assert (f[ok] >= lower - 1e-9).all(), float((lower - f[ok]).max())


def test_the_ball_in_its_cavity_is_skipped_for_every_turn(ball):
    """The ball's shell inside the cavity (ρ < r − d) keeps d from the socket whatever the turn: the
    per-point bound over all z rules it out (the points that are read are about the neck and the rim)."""
    h, _, _, parts = ball
    n = h.frame()[1]
    _, table1, _ = parts._floor_table(n)
    pts, dep = parts._pts(False)
    rho, ub = mk.point_bounds(table1, _BIN, VOX, parts._cap, _DIAG, pts, dep, parts.c)
    in_cavity = rho * VOX < h.joint.r - h.joint.d
    print(in_cavity.mean(), (ub[in_cavity] <= 0).mean(), (ub[~in_cavity] <= 0).mean())
    assert in_cavity.mean() > 0.5 and (ub[in_cavity] <= 0).mean() > 0.9


def test_check_reports_the_reference_numbers(ball, monkeypatch):
    """The whole check with the fast sweep and with every point read: the same JointMotion."""
    h, out, comps, _ = ball
    fast = check_joint_motion(out, comps, h).as_dict()
    orig = JointParts._depths
    monkeypatch.setattr(JointParts, "_depths", lambda self, R, t, b: orig(self, R, t, b, reference=True))
    assert check_joint_motion(out, comps, h).as_dict() == fast
    assert fast["ok"]


def _part_field_reference(vals, part, which, far, vox, radius, other, other_above):
    """part_field by brute force: every boundary voxel of the part to every voxel within radius."""
    r = int(math.ceil(radius))
    P = part == which
    pad = np.pad(P, 1, constant_values=False)
    inner = np.ones_like(P)
    for ax in range(3):
        for s in (-1, 1):
            inner &= np.roll(pad, s, axis=ax)[1:-1, 1:-1, 1:-1]
    # a voxel on the block's face counts as boundary (the kernel's rule)
    face = np.zeros_like(P)
    face[[0, -1]] = face[:, [0, -1]] = face[:, :, [0, -1]] = True
    src = np.argwhere(P & (~inner | face))
    pf = np.full(vals.shape, np.float32(far), dtype=np.float32)
    pf[P] = vals[P]
    gap = np.inf
    shell_other = (part == other) & (vals > np.float32(other_above))
    o = np.arange(-r, r + 1)
    for off in np.stack(np.meshgrid(o, o, o, indexing="ij"), axis=-1).reshape(-1, 3):
        q2 = int((off ** 2).sum())
        if q2 == 0 or q2 > (radius + 0.5) ** 2:
            continue
        dq = np.float32(np.sqrt(q2) * vox)
        tgt = src + off
        inb = ((tgt >= 0) & (tgt < np.array(vals.shape))).all(axis=1)
        s, t = src[inb], tgt[inb]
        keep = ~P[tuple(t.T)]
        s, t = s[keep], t[keep]
        u = (dq + vals[tuple(s.T)]).astype(np.float32)
        np.minimum.at(pf, tuple(t.T), u)
        hit = shell_other[tuple(t.T)]
        if hit.any():
            gap = min(gap, float(dq))
    return pf, gap


def test_part_field_matches_brute_force():
    """The tiled scatter (flat offsets inside, bounds tests at the faces, face voxels skipped where
    nothing is in reach) against every boundary voxel scattered by numpy, on blobs that cross the faces."""
    rng = np.random.default_rng(7)
    shape = (41, 37, 45)
    noise = ndimage.gaussian_filter(rng.normal(size=shape), 3.0)
    vals = (noise / noise.std() * 0.3).astype(np.float32)  # mm, negative inside
    inside, _ = ndimage.label(vals < 0)
    part = np.where(vals < 0, np.minimum(inside, 2), -1).astype(np.int16)  # bodies 1, 2 (and more as 2)
    for radius in (2.0, 3.4):
        pf, gap = mk.part_field(vals, part, np.int32(1), np.float32(radius * 0.1), np.float32(0.1), radius,
                                other=2, other_above=-0.05)
        ref, ref_gap = _part_field_reference(vals, part, 1, radius * 0.1, np.float32(0.1), radius, 2, -0.05)
        assert np.array_equal(pf, ref)
        assert gap == ref_gap


def test_part_field_core_then_rest_matches_brute_force():
    """Scattering from the boundary voxels within r_src of a centre first (the rest for the gap only),
    then the rest: exact within r_src − radius − 1 at once, the gap at once, the whole field after."""
    rng = np.random.default_rng(8)
    shape = (45, 41, 39)
    noise = ndimage.gaussian_filter(rng.normal(size=shape), 3.0)
    vals = (noise / noise.std() * 0.3).astype(np.float32)
    inside, _ = ndimage.label(vals < 0)
    part = np.where(vals < 0, np.minimum(inside, 2), -1).astype(np.int16)
    radius, cvox, r_src = 3.4, np.array([20.3, 18.0, 21.6]), 19.0
    ref, ref_gap = _part_field_reference(vals, part, 1, radius * 0.1, np.float32(0.1), radius, 2, -0.05)
    pf, gap = mk.part_field(vals, part, np.int32(1), np.float32(radius * 0.1), np.float32(0.1), radius,
                            other=2, other_above=-0.05, core=(cvox, r_src))
    assert gap == ref_gap < np.inf
    ijk = np.indices(shape).reshape(3, -1).T
    near_c = (np.linalg.norm(ijk - cvox, axis=1) <= r_src - radius - 1).reshape(shape)
    assert near_c.mean() > 0.15 and np.array_equal(pf[near_c], ref[near_c])
    assert not np.array_equal(pf, ref)  # (the corners are not filled in yet)
    mk.part_field_rest(vals, part, np.int32(1), np.float32(radius * 0.1), np.float32(0.1), radius, pf, (cvox, r_src))
    assert np.array_equal(pf, ref)
    # the same from the voxel classes the check keeps (JointParts): classify once, scatter twice
    pf2 = np.empty(shape, dtype=np.float32)
    cls, cells, near, _ = mk.classify(part, vals, np.int32(1), np.int32(2), np.float32(-0.05), pf2,
                                      np.float32(radius * 0.1), True)
    gap2 = mk.part_field_classified(vals, cls, cells, near, pf2, np.float32(0.1), radius, (cvox, r_src))
    assert gap2 == ref_gap and np.array_equal(pf2[near_c], ref[near_c])
    mk.part_field_rest(vals, part, np.int32(1), np.float32(radius * 0.1), np.float32(0.1), radius, pf2, (cvox, r_src),
                       cls=cls, cells=cells)
    assert np.array_equal(pf2, ref)


def test_the_sweep_reads_only_the_core(ball):
    """The check's own poses stay within the field's core: the box's corners are never filled in."""
    h, out, comps, _ = ball
    parts = JointParts(out, comps, h)
    for name, (R, t) in _poses(h, parts, np.random.default_rng(3)).items():
        if name in ("inside", "beyond", "capture"):
            parts._depths(R, t, False)
    assert not parts._pf_whole
    parts._depths(np.eye(3)[None], np.array([[0.0, 0.0, parts.half]]), False)  # far out: the whole field
    assert parts._pf_whole


def test_voxel_classes_and_shell_voxels_are_numpys():
    """classify: the part's voxels (their values in the field, ``far`` elsewhere), the other part's shell
    (its voxels above the threshold, listed as np.argwhere lists them), the cells that hold either."""
    rng = np.random.default_rng(2)
    part = rng.integers(-1, 3, (17, 23, 19)).astype(np.int16)
    part[:8, :8, :8] = 2  # (a cell of the part alone)
    vals = rng.normal(size=part.shape).astype(np.float32)
    pf = np.empty(part.shape, dtype=np.float32)
    cls, cells, near, n_shell = mk.classify(part, vals, np.int32(2), np.int32(1), np.float32(-0.3), pf,
                                            np.float32(0.5), True)
    shell = (part == 1) & (vals > np.float32(-0.3))
    assert np.array_equal(cls == mk.C_SHELL, shell) and np.array_equal(cls == mk.C_INNER, part == 2)
    assert np.array_equal(pf, np.where(part == 2, vals, np.float32(0.5)))
    assert np.array_equal(mk.class_voxels(cls, np.int8(mk.C_SHELL), n_shell), np.argwhere(shell))
    pad = lambda m: np.pad(m, [(0, (-n) % 8) for n in m.shape])  # noqa: E731
    per_cell = lambda m: pad(m).reshape(3, 8, 3, 8, 3, 8).any(axis=(1, 3, 5))  # noqa: E731
    assert np.array_equal(cells, per_cell(part != 2)) and np.array_equal(near, per_cell(part == 1))
    assert not cells[0, 0, 0]


def test_shell_points_and_depths(ball):
    """The moved points: the child's voxels within SHELL_VOXELS of its surface, inside the kept sphere."""
    h, _, _, parts = ball
    blk = parts.blk
    mask = (blk.body == parts.child) & (blk.vals > -SHELL_VOXELS * VOX)
    pts = blk.world(np.argwhere(mask))
    keep = np.linalg.norm(pts - parts.c, axis=1) <= parts.half - 2 * VOX
    assert np.array_equal(parts.pts_all, pts[keep])
    assert np.array_equal(parts.depth_all, -blk.vals[mask][keep].astype(np.float64))
    assert parts.on_bump.any() and not parts.on_bump.all()


def test_within_is_numpys_distance_test():
    rng = np.random.default_rng(4)
    c = rng.normal(size=(5, 3))
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    # points at random distances, and points within rounding of the radius from a centre
    pts = np.concatenate([c[0] + rng.uniform(0, 2, (3000, 1)) * d, c[1] + 0.7 * d])
    from sdfjoint.checks.motion import _within

    ref = np.linalg.norm(pts[:, None, :] - c[None], axis=2).min(axis=1) <= 0.7
    assert np.array_equal(_within(pts, c, 0.7), ref)
    assert 0 < ref.mean() < 1
