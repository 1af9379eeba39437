"""Joint hulls carved out of an analytic cylinder grid (§5.3)."""

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.carving.hulls import JointHull, carve, carve_in_place, joints_collide, outside_input, uncarve
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.grid.labels import components
from sdfjoint.joints.ball import optimize_ball_socket
from sdfjoint.rig.locate import JointLocation

from fixtures.grids import capped_cylinder

VOX = 0.1
RADIUS = 5.0
LENGTH = 24.0
D = 0.3


@pytest.fixture(scope="module")
def cylinder():
    return capped_cylinder(VOX, RADIUS, LENGTH)


def hull_at(grid, zc, axis=(0, 0, 1.0), r_max=RADIUS):
    loc = JointLocation(0, np.array([0, 0, zc]), np.array(axis), r_max=r_max,
                        section_radius=RADIUS + 2 * VOX, loop_radius=RADIUS)
    return JointHull.build(grid, loc, optimize_ball_socket(r_max, D))


def solid_labels(grid):
    vals = grid.dense((0, 0, 0), grid.shape)
    return ndimage.label(vals < 0)


def test_one_joint_splits_the_cylinder_with_gap_d(cylinder):
    grid, sdf = cylinder
    h = hull_at(grid, LENGTH / 2)
    out = carve(grid, [h])
    lab, n = solid_labels(out)
    assert n == 2
    a = lab == 1
    b = lab == 2
    gap = ndimage.distance_transform_edt(~a)[b].min() * VOX
    assert gap >= D - VOX
    # the ball (child) and the socket wall (parent) are on different parts
    ijk = lambda p: tuple(np.round(out.world_to_voxel(p)).astype(int))
    assert lab[ijk(h.child_point())] != lab[ijk(h.parent_point())] != 0
    # carving only removes material
    inside_before = grid.dense((0, 0, 0), grid.shape) < 0
    assert not ((lab > 0) & ~inside_before).any()
    # the original grid is untouched
    assert solid_labels(grid)[1] == 1


def test_two_joints_make_three_parts(cylinder):
    grid, _ = cylinder
    out = carve(grid, [hull_at(grid, 6.0), hull_at(grid, 18.0)])
    assert solid_labels(out)[1] == 3


def test_carve_in_place_matches_the_copy_and_undoes_exactly(cylinder):
    grid, _ = cylinder
    hulls = [hull_at(grid, 6.0), hull_at(grid, 18.0)]
    before = grid.dense((0, 0, 0), grid.shape)
    ref = carve(grid, hulls)
    work = grid.copy()
    k0 = work.n_bricks
    undo = carve_in_place(work, hulls)
    assert len(undo.coords) and not undo.existed.all()  # the hulls reach into inside tiles too
    assert np.array_equal(work.dense((0, 0, 0), work.shape), ref.dense((0, 0, 0), ref.shape))
    # the carved bodies, labelled again only in the touched bricks, are the full labelling's
    fresh = components(work)
    reused = components(work, reuse=(components(grid).detached(), undo.touched()))
    assert fresh.count == reused.count == 3 and np.array_equal(fresh.voxels, reused.voxels)
    probe = work.voxel_to_world(np.argwhere(work.dense((0, 0, 0), work.shape) < 0)[::97])
    assert np.array_equal(fresh.body_of_points(probe), reused.body_of_points(probe))
    # how far the print sticks out of the input: the full comparison against the
    # input grid and the one rebuilt from the undo record agree
    full = work.max_of_at_surface(grid)
    assert outside_input(work, undo) == pytest.approx(max(full, 0.0), abs=1e-6)
    assert full < VOX
    uncarve(work, undo)
    assert np.array_equal(work.dense((0, 0, 0), work.shape), before)
    assert work.n_bricks <= k0  # the carve's new bricks became tiles again
    assert np.array_equal(work.tile[work.index < 0], grid.tile[work.index < 0])


def test_new_bricks_take_spare_slots_without_moving_the_pool():
    g = SparseGrid.empty(np.zeros(3), np.full(3, 10.0), 0.5, 1.0)
    g.activate(np.array([[0, 0, 0]]))
    g.reserve(10)
    ptr = g.bricks.ctypes.data
    g.bricks[0] = -0.25
    slots = g.activate(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 0]]))
    assert g.bricks.ctypes.data == ptr and g.n_bricks == 3
    assert slots.tolist()[2] == 0 and (g.bricks[0] == np.float32(-0.25)).all()
    assert (g.bricks[slots[:2]] == np.float32(1.0)).all()  # filled from their (outside) tiles
    g.activate(np.argwhere(g.index < 0)[:20])  # beyond the spare slots: the pool grows
    assert g.n_bricks == 23 and (g.bricks[0] == np.float32(-0.25)).all()


def test_collisions_between_close_joints(cylinder):
    grid, _ = cylinder
    assert joints_collide(grid, hull_at(grid, 10.0), hull_at(grid, 12.0), inflate=D / 2)
    assert not joints_collide(grid, hull_at(grid, 6.0), hull_at(grid, 18.0), inflate=D / 2)


def _parts(grid, h):
    vals = grid.dense((0, 0, 0), grid.shape)
    lab, _ = ndimage.label(vals < 0)
    ijk = lambda p: tuple(np.round(grid.world_to_voxel(p)).astype(int))
    child = lab == lab[ijk(h.child_point())]
    parent = lab == lab[ijk(h.parent_point())]
    return child, parent


def _moved_overlap(grid, child, parent, c, rot=None, shift=(0.0, 0.0, 0.0)):
    """Child voxels moved rigidly about c: how many land inside the parent (nearest voxel)."""
    pts = grid.voxel_to_world(np.argwhere(child))
    q = pts - c
    if rot is not None:
        q = q @ rot.T
    q = q + c + np.asarray(shift)
    ijk = np.round(grid.world_to_voxel(q)).astype(int)
    ok = ((ijk >= 0) & (ijk < np.array(parent.shape))).all(axis=1)
    return int(parent[tuple(ijk[ok].T)].sum())


def _rot_x(deg):
    t = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])


def test_ball_is_captured_and_moves_through_its_range(cylinder):
    grid, _ = cylinder
    h = hull_at(grid, LENGTH / 2)
    out = carve(grid, [h])
    child, parent = _parts(out, h)
    c = h.location.center
    beta = np.degrees(h.joint.beta)
    # through the whole opening range the child stays clear of the parent
    # (a voxel's worth of contact from the discretisation at most)
    for deg in np.linspace(-beta, beta, 5):
        assert _moved_overlap(out, child, parent, c, rot=_rot_x(deg)) <= 50
    # well beyond the range it runs into the parent: the range is not far larger than asked
    assert _moved_overlap(out, child, parent, c, rot=_rot_x(beta + 15)) > 1000
    # captured: pulled out along the axis the ball hits the socket's lip, at the play
    # the geometry predicts (the lip's rim sits where the opening cone meets the cavity)
    j = h.joint
    ab = j.alpha + j.beta
    play = j.r * np.cos(ab) - np.sqrt(j.r_ball ** 2 - (j.r * np.sin(ab)) ** 2)
    assert play < j.r_ball  # the ball cannot pass the rim
    assert _moved_overlap(out, child, parent, c, shift=(0.0, 0.0, play - 1.5 * VOX)) <= 50
    assert _moved_overlap(out, child, parent, c, shift=(0.0, 0.0, play + 2 * VOX)) > 100
    # and pushed sideways it hits the socket wall
    assert _moved_overlap(out, child, parent, c, shift=(D + 1.5 * VOX, 0.0, 0.0)) > 1000


# -- kernels against plain numpy references ---------------------------------------------
import math  # noqa: E402

from sdfjoint.carving import _kernels as K  # noqa: E402
from sdfjoint.joints import _row as R  # noqa: E402


def _rand_points(n, radius, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-radius, radius, size=(n, 3))


def test_elliptic_opening_kernel_matches_the_union_of_cones():
    """Ω ⊕ α's signed distance in the kernel = R sin(angle to Ω − α) (joints docstring)."""
    j = optimize_ball_socket(5.0, D, phi_a=math.radians(12), phi_b=math.radians(40), a_min=0)
    p = np.zeros(R.NPARAM)
    j.fill_params(p)
    assert p[R.BX_ELLIPTIC] == 1.0
    q = _rand_points(3000, 6.0)
    rr = np.linalg.norm(q, axis=1)
    got = np.array([K.elliptic_opening_sdf(p, x, y, z, r) for (x, y, z), r in zip(q, rr)])
    x = j.opening.angle_to(q / rr[:, None]) - j.alpha
    ref = np.where(x >= math.pi / 2, rr, np.where(x <= -math.pi / 2, -rr, rr * np.sin(x)))
    near = np.abs(ref) < R.EXACT_WITHIN
    assert near.sum() > 1000
    assert np.abs(got[near] - ref[near]).max() < 2e-3
    # beyond EXACT_WITHIN the kernel may return a bound, never on the wrong side of it
    far = ~near
    assert (np.sign(got[far]) == np.sign(ref[far])).all()
    assert (np.abs(got[far]) >= R.EXACT_WITHIN - 2e-3).all()


def test_bump_kernel_matches_its_csg(cylinder):
    """hull' = max(min(H, dimples \\ S(c, |b − c|)), −bumps) against numpy on the same hull."""
    grid, _ = cylinder
    from dataclasses import replace

    j = optimize_ball_socket(RADIUS, D, a_min=0, bump_radius=0.7)
    loc = JointLocation(0, np.array([0, 0, LENGTH / 2]), np.array([0, 0, 1.0]), r_max=RADIUS,
                        section_radius=RADIUS + 2 * VOX, loop_radius=RADIUS)
    h = JointHull.build(grid, loc, j)
    b = h.bump_centres()
    assert len(b) == 6
    bare = replace(h, bumps=np.zeros((0, 3)))
    c = loc.center
    pts = np.concatenate([c + _rand_points(4000, RADIUS, 1),
                          (b[:, None, :] + _rand_points(600, 1.2, 2)[None]).reshape(-1, 3)])
    hs = bare.sdf(pts)
    dist = np.linalg.norm(pts[:, None, :] - b[None], axis=2)
    rc = np.linalg.norm(b - c, axis=1)[None]
    rx = np.linalg.norm(pts - c, axis=1)[:, None]
    dim = np.maximum(dist - (0.7 + D), rc - rx).min(axis=1)
    bump = (dist - 0.7).min(axis=1)
    ref = np.maximum(np.minimum(hs, dim), -bump)
    assert np.allclose(h.sdf(pts), ref, atol=1e-9)
    assert (ref != hs).sum() > 500  # the bumps do change the hull


def test_max_of_at_surface_equals_the_dense_edge_scan():
    # G: a sphere, F: a slightly offset, smaller sphere; both sparse with tiles
    x = np.arange(0, 40) * 0.25
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    g_d = np.sqrt((X - 5) ** 2 + (Y - 5) ** 2 + (Z - 5) ** 2) - 3.1
    f_d = np.sqrt((X - 5.3) ** 2 + (Y - 4.9) ** 2 + (Z - 5) ** 2) - 2.9
    g = SparseGrid.from_dense(g_d, (0, 0, 0), 0.25, 0.75)
    f = SparseGrid.from_dense(f_d, (0, 0, 0), 0.25, 0.75)
    G = g.dense((0, 0, 0), g.shape)
    F = f.dense((0, 0, 0), f.shape)
    best = -np.inf
    for ax in range(3):
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax] = slice(0, -1)
        b[ax] = slice(1, None)
        v0, v1 = G[tuple(a)], G[tuple(b)]
        m = (v0 < 0) != (v1 < 0)
        t = v0[m] / (v0[m] - v1[m])
        fv = F[tuple(a)][m] + t * (F[tuple(b)][m] - F[tuple(a)][m])
        best = max(best, float(fv.max()))
    assert g.max_of_at_surface(f) == pytest.approx(best, abs=1e-5)
    assert best > 0.1  # the offset sphere pokes out: a real maximum, not the trivial 0


@pytest.mark.parametrize("bumps", [False, True])
def test_carve_equals_max_of_grid_and_minus_hull_voxel_by_voxel(cylinder, bumps):
    """The carve kernel's shortcuts (voxels at +band, the ball's zone read only
    where it can matter, bumps only near dimples) give exactly
    clamp(max(F, -H), band) at every voxel."""
    grid, _ = cylinder
    loc = JointLocation(0, np.array([0, 0, 9.0]), np.array([0.3, 0.1, 1.0]) / np.linalg.norm([0.3, 0.1, 1.0]),
                        r_max=RADIUS, section_radius=RADIUS + 2 * VOX, loop_radius=RADIUS)
    j = optimize_ball_socket(RADIUS, D, a_min=0, bump_radius=0.7 if bumps else 0.0)
    hulls = [JointHull.build(grid, loc, j), hull_at(grid, 17.0)]
    out = carve(grid, hulls)
    vals = grid.dense((0, 0, 0), grid.shape).astype(np.float64)
    ijk = np.indices(grid.shape).reshape(3, -1).T
    pts = grid.origin + grid.voxel * ijk
    ref = vals.reshape(-1).copy()
    for h in hulls:
        ref = np.maximum(ref, np.minimum(-h.sdf(pts), grid.band)).astype(np.float32).astype(np.float64)
    got = out.dense((0, 0, 0), out.shape).reshape(-1)
    assert np.array_equal(got.astype(np.float32), ref.astype(np.float32))
    assert (got != vals.reshape(-1)).sum() > 10000  # the carve changed the grid
