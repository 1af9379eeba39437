"""The joint's zone (§5.3, carve.build_zone) and its numba kernels against scipy references.

``reference_build_zone`` is the zone as it was built before the kernels of
``sdfjoint.carving._zone_kernels``: the fabrication grid sampled on the whole lattice,
the piece found by ``scipy.ndimage.label``, grown by ``binary_dilation`` and
turned into a signed distance by two ``distance_transform_edt``. The kernels
must give the same zone: the same lattice, the same piece (so the same
signs), distances equal to rounding.
"""

import inspect
import math
import os
from collections import OrderedDict

import numpy as np
import pytest
from scipy import ndimage

import sdfjoint.carving._zone_kernels as zk
import sdfjoint.carving.hulls as hulls
from sdfjoint.carving.hulls import ZONE_LOOP_FACTOR, JointHull, Zone, ZoneError, build_zone
from sdfjoint.grid.sparse import BRICK, SparseGrid
from sdfjoint.joints import design_joint
from sdfjoint.rig.locate import JointLocation, plane_basis
from sdfjoint.joints.settings import JointSpec

VOX = 0.15
D = 0.3


def reference_build_zone(grid, loc, joint, *, samples=128):
    """build_zone with scipy.ndimage on the whole lattice (the implementation the kernels replace)."""
    n = loc.normal / np.linalg.norm(loc.normal)
    u, v = plane_basis(n)
    d = joint.d
    pad = grid.band + 0.5 * math.sqrt(3.0) * BRICK * grid.voxel + 2 * grid.voxel
    r_in = joint.zone_radius()
    reach = max(ZONE_LOOP_FACTOR * loc.loop_radius, r_in + d) + 2 * grid.voxel
    radius = min(reach, max(loc.section_radius, r_in + d))
    half = reach + pad
    step = max(grid.voxel, 2 * half / samples)
    m = int(math.ceil(half / step))
    ax = np.arange(-m, m + 1) * step
    for _ in range(3):
        z_lo = joint.zone_z_lo(radius + 2 * step) - grid.voxel
        z_top = joint.zone_z_top(radius + 2 * step) + grid.voxel
        K = max(2, int(math.ceil((z_top - z_lo) / step)) + 1)
        dz = (z_top - z_lo) / (K - 1)
        zs = z_lo + dz * np.arange(K)
        Z, A, Bb = np.meshgrid(zs, ax, ax, indexing="ij")
        pts = (loc.center + Z[..., None] * n + A[..., None] * u + Bb[..., None] * v).reshape(-1, 3)
        inside = (grid.sample(pts) < 0).reshape(Z.shape)
        rho = np.hypot(A, Bb)
        inside &= rho <= reach
        lab, _ = ndimage.label(inside)
        k0 = int(np.argmin(np.abs(zs)))
        lc = int(lab[k0, m, m])
        if lc == 0:
            raise ZoneError("the joint centre is not inside the solid")
        comp = lab == lc
        if (comp & (rho > reach - 1.5 * step)).any():
            raise ZoneError(f"the body reaches beyond {reach:.1f} mm of the joint centre within the "
                            "joint's slab, so a local cut cannot separate the links")
        rho_max = float(rho[comp].max()) + step
        if rho_max <= radius + 2 * step:
            break
        radius = rho_max
    cross = np.zeros((3, 3, 3), dtype=bool)
    cross[1] = [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    mask = ndimage.binary_dilation(comp, structure=cross, iterations=2)
    samp = (dz, step, step)
    sd = (ndimage.distance_transform_edt(~mask, sampling=samp)
          - ndimage.distance_transform_edt(mask, sampling=samp))
    return Zone(u, v, float(ax[0]), float(ax[0]), float(z_lo), float(step), float(dz),
                np.ascontiguousarray(sd, dtype=np.float64), float(rho_max), float(z_lo), float(z_top))


def assert_same_zone(got: Zone, ref: Zone):
    for f in ("a0", "b0", "z0", "step", "dz", "radius", "z_lo", "z_top"):
        assert getattr(got, f) == getattr(ref, f), f
    assert np.array_equal(got.u, ref.u) and np.array_equal(got.v, ref.v)
    assert got.sdf.shape == ref.sdf.shape
    assert np.array_equal(got.sdf < 0, ref.sdf < 0) and np.array_equal(got.sdf > 0, ref.sdf > 0)
    assert np.abs(got.sdf - ref.sdf).max() < 1e-9


def outcome(f, *args):
    try:
        return f(*args)
    except ZoneError as exc:
        return str(exc)


# ------------------------------------------------------------------ analytic bodies
def _from_sdf(f, lo, hi):
    axes = [np.arange(lo[t], hi[t] + 1e-9, VOX) for t in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return SparseGrid.from_dense(f(X, Y, Z), (axes[0][0], axes[1][0], axes[2][0]), VOX, 3 * VOX)


def _capsule_z(X, Y, Z, r, z0, z1, cx=0.0, cy=0.0):
    return np.hypot(np.hypot(X - cx, Y - cy), Z - np.clip(Z, z0, z1)) - r


@pytest.fixture(scope="module")
def bodies():
    """A capsule limb (radius 4), the same limb beside a wide plate in its slab, and an elbow."""
    limb = _from_sdf(lambda X, Y, Z: _capsule_z(X, Y, Z, 4.0, 0.0, 30.0), (-6, -6, -6), (6, 6, 36))
    plate = _from_sdf(lambda X, Y, Z: np.minimum(
        _capsule_z(X, Y, Z, 3.0, 0.0, 30.0),
        np.maximum.reduce([np.abs(X - 9.0) - 6.0, np.abs(Y) - 6.0, np.abs(Z - 15.0) - 1.0])),
        (-5, -8, -5), (17, 8, 35))
    # two capsules meeting at (0, 0, 15): up along z, then off along x
    elbow = _from_sdf(lambda X, Y, Z: np.minimum(
        _capsule_z(X, Y, Z, 3.5, 0.0, 15.0),
        np.hypot(np.hypot(Y, Z - 15.0), X - np.clip(X, 0.0, 15.0)) - 3.0), (-5, -5, -5), (20, 5, 20))
    return {"limb": limb, "plate": plate, "elbow": elbow}


def _loc(c, n, r_max, section, loop):
    return JointLocation(0, np.asarray(c, dtype=np.float64), np.asarray(n, dtype=np.float64), r_max=r_max,
                         section_radius=section, loop_radius=loop)


CASES = {
    # body, centre, normal, r_max, section radius, loop radius, joint type
    "straight": ("limb", (0, 0, 15), (0, 0, 1), 3.9, 4.3, 4.0, "ball"),
    "tilted": ("limb", (0.2, -0.1, 12), (0.25, -0.15, 1), 3.6, 4.6, 4.3, "ball"),
    # a joint smaller than the limb and a cross-section said too small: the zone grows
    "grows": ("limb", (0, 0, 15), (0, 0, 1), 2.2, 1.0, 4.0, "ball"),
    "hinge": ("limb", (0, 0, 15), (0, 0, 1), 3.9, 4.3, 4.0, "hinge"),
    "elbow": ("elbow", (8.5, 0, 15), (1, 0.15, 0.1), 2.9, 3.4, 3.1, "ball"),
    # errors: the plate reaches out of the slab's reach; a centre outside the body
    "too wide": ("plate", (0, 0, 15), (0, 0, 1), 2.9, 3.3, 3.0, "ball"),
    "outside": ("limb", (5.5, 0, 15), (0, 0, 1), 2.0, 3.0, 3.0, "ball"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_zone_matches_the_labelling_reference(bodies, case, monkeypatch):
    body, c, n, r_max, section, loop, kind = CASES[case]
    grid = bodies[body]
    j = design_joint(JointSpec(type=kind), r_max, D, a_min=0.0)
    assert j.feasible
    loc = _loc(c, n, r_max, section, loop)
    calls = []
    piece = zk.zone_piece
    monkeypatch.setattr(zk, "zone_piece", lambda *a: calls.append(1) or piece(*a))
    got, ref = outcome(build_zone, grid, loc, j), outcome(reference_build_zone, grid, loc, j)
    if case == "too wide":
        assert isinstance(ref, str) and "reaches beyond" in ref
    elif case == "outside":
        assert isinstance(ref, str) and "not inside" in ref
    else:
        assert isinstance(ref, Zone)
    if isinstance(ref, str):
        assert got == ref
        return
    assert_same_zone(got, ref)
    if case == "grows":  # the case exercises the zone's second pass
        assert len(calls) >= 2
    # the zone is a real cut: the centre is inside it, the far corners of the stack outside
    K, M, _ = got.sdf.shape
    assert got.sdf[int(np.argmin(np.abs(got.z0 + got.dz * np.arange(K)))), M // 2, M // 2] < 0
    assert (got.sdf[:, 0, 0] > 0).all()


def test_hull_from_the_new_zone_carves_like_the_reference(bodies):
    """The hull's signed distance (what carve and the collision test read) is unchanged."""
    grid = bodies["limb"]
    j = design_joint(JointSpec(), 3.6, D, a_min=0.0)
    loc = _loc((0.2, -0.1, 12), (0.25, -0.15, 1), 3.6, 4.6, 4.3)
    new = JointHull(loc, j, build_zone(grid, loc, j))
    old = JointHull(loc, j, reference_build_zone(grid, loc, j))
    rng = np.random.default_rng(3)
    pts = loc.center + rng.uniform(-7, 7, (20000, 3))
    assert np.abs(new.sdf(pts) - old.sdf(pts)).max() < 1e-9
    assert np.abs(new.volume_sdf(pts) - old.volume_sdf(pts)).max() < 1e-9


# ------------------------------------------------------------------ kernels
def _blobs(shape, seed, level):
    rng = np.random.default_rng(seed)
    return ndimage.gaussian_filter(rng.standard_normal(shape), 2.0) > level


@pytest.mark.parametrize("shape,sampling,seed,level", [
    ((7, 30, 25), (0.7, 0.5, 0.5), 0, 0.15),
    ((20, 41, 41), (1.0, 1.0, 1.0), 1, 0.2),
    ((33, 17, 29), (0.3, 0.9, 0.6), 2, -0.1),  # mostly inside, touching every face
    ((2, 12, 12), (0.5, 0.5, 0.5), 3, 0.0),
])
def test_signed_edt_matches_scipy(shape, sampling, seed, level):
    mask = _blobs(shape, seed, level)
    assert mask.any() and not mask.all()
    ref = (ndimage.distance_transform_edt(~mask, sampling=sampling)
           - ndimage.distance_transform_edt(mask, sampling=sampling))
    got = zk.signed_edt(mask, sampling)
    assert np.array_equal(got < 0, mask)
    assert np.abs(got - ref).max() < 1e-9


def test_signed_edt_of_one_point_is_the_distance_to_it():
    mask = np.zeros((9, 11, 13), dtype=bool)
    mask[4, 3, 8] = True
    s = (0.7, 0.4, 0.3)
    k, i, j = np.meshgrid(*(np.arange(n) for n in mask.shape), indexing="ij")
    ref = np.sqrt(((k - 4) * s[0]) ** 2 + ((i - 3) * s[1]) ** 2 + ((j - 8) * s[2]) ** 2)
    ref[4, 3, 8] = -min(s)
    assert np.abs(zk.signed_edt(mask, s) - ref).max() < 1e-12


def test_signed_edt_needs_both_kinds_of_points():
    with pytest.raises(ValueError, match="non-empty"):
        zk.signed_edt(np.zeros((3, 4, 5), dtype=bool), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="outside"):
        zk.signed_edt(np.ones((3, 4, 5), dtype=bool), (1.0, 1.0, 1.0))


def test_dilate_in_plane_is_two_cross_dilations():
    mask = _blobs((6, 40, 35), 4, 0.6)
    cross = np.zeros((3, 3, 3), dtype=bool)
    cross[1] = [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    assert np.array_equal(zk.dilate_in_plane(mask), ndimage.binary_dilation(mask, cross, iterations=2))


@pytest.mark.parametrize("case", ["straight", "elbow", "grows", "too wide"])
def test_zone_piece_is_the_labelled_component_on_any_number_of_threads(bodies, case, monkeypatch):
    """The fill's piece, status and rho_max do not depend on how many threads share it (the
    stacks split and rebalance; a point reached by two threads at once is sampled twice):
    with 1 to 4 threads it is the 6-connected component of {F < 0, rho <= reach} that
    ``ndimage.label`` finds, and its largest rho."""
    body, c, n, r_max, section, loop, kind = CASES[case]
    grid = bodies[body]
    j = design_joint(JointSpec(type=kind), r_max, D, a_min=0.0)
    calls = []
    piece = zk.zone_piece
    monkeypatch.setattr(zk, "zone_piece", lambda *a: calls.append(a) or piece(*a))
    monkeypatch.setattr(hulls, "_PIECES", OrderedDict())  # found afresh, not remembered
    outcome(build_zone, grid, _loc(c, n, r_max, section, loop), j)
    assert calls
    for a in calls:
        kw = inspect.signature(piece).bind(*a).arguments  # the arguments by name
        zs, ax, rho, reach, far, k0, m = (kw[k] for k in ("zs", "ax", "rho", "reach", "far", "k0", "m"))
        pts = (kw["c"] + zs[:, None, None, None] * kw["n"] + ax[None, :, None, None] * kw["u"]
               + ax[None, None, :, None] * kw["v"]).reshape(-1, 3)
        inside = (grid.sample(pts) < 0).reshape(len(zs), len(ax), len(ax)) & (rho <= reach)
        lab, _ = ndimage.label(inside)
        ref = lab == lab[k0, m, m]
        wide = bool((ref & (rho > far)).any())
        for threads in (1, 2, 3, 4):
            got, status, rho_max = zk._zone_piece(*a, threads)
            if wide:
                assert status == zk.PIECE_TOO_WIDE
                assert not (got & ~ref).any()  # the part found before the stop
            else:
                assert status == zk.PIECE_OK
                assert np.array_equal(got, ref)
                assert rho_max == rho[np.nonzero(ref)[1:]].max()
    if case == "too wide":
        assert wide


def test_inside_test_is_the_sign_of_the_trilinear_sample(bodies):
    """zone_piece's sampling: exactly grid.sample(p) < 0, near bricks, in tiles and off the grid."""
    grid = bodies["elbow"]
    rng = np.random.default_rng(5)
    lo, hi = grid.origin - 1.0, grid.origin + np.array(grid.shape) * grid.voxel + 1.0
    pts = rng.uniform(lo, hi, (3000, 3))
    # points on the lattice's brick boundaries, where the stencil spans two bricks or tiles
    edge = grid.origin + grid.voxel * (BRICK * rng.integers(0, 3, (1000, 3)) + BRICK - 1 + rng.random((1000, 3)))
    # ... all over the grid: between inside tiles, outside tiles, bricks and tiles
    nb = np.array(grid.index.shape)
    across = grid.origin + grid.voxel * (BRICK * rng.integers(0, nb, (4000, 3)) + BRICK - 1
                                         + rng.random((4000, 3)))
    pts = np.concatenate([pts, edge, across])
    ref = grid.sample(pts) < 0
    got = np.array([zk._inside(grid.index, grid.tile, grid.bricks, np.float32(grid.band), grid.origin,
                               grid.voxel, *p) for p in pts])
    assert ref.any() and not ref.all()
    assert np.array_equal(got, ref)
    # the samples did cross inside tiles and brick/tile boundaries
    cells = np.floor((across - grid.origin) / grid.voxel).astype(np.int64) // BRICK
    inside_tile = (grid.index[tuple(cells.T)] < 0) & (grid.tile[tuple(cells.T)] < 0)
    assert inside_tile.sum() > 50 and (grid.index[tuple(cells.T)] >= 0).sum() > 50


# ------------------------------------------------------------------ a real model
def test_fox_zones_match_the_reference(shared_models):
    """Every located joint of the Fox (coarse voxels): the same zones and the same ZoneErrors."""
    path = os.path.join(shared_models, "Fox.glb")
    if not os.path.exists(path):
        pytest.skip("Fox.glb not available")
    from sdfjoint.solid.fabrication import build_fabrication_grid
    from sdfjoint.io.load import load_skinned
    from sdfjoint.rig.locate import locate_joints
    from sdfjoint.mesh.query import MeshQuery
    from sdfjoint.rig.locate import exposed_faces
    from sdfjoint.rig.segment import segment

    mesh = load_skinned(path, height=150.0)
    seg = segment(mesh)
    grid = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=0.5, band_voxels=3.0).grid
    locs = locate_joints(seg, grid, MeshQuery(mesh.vertices, exposed_faces(mesh.vertices, mesh.faces, grid)))
    zones = errors = 0
    for loc in locs:
        if not loc.ok:
            continue
        j = design_joint(JointSpec(), loc.r_max, 1.2, a_min=0.0)
        if not j.feasible:
            continue
        got, ref = outcome(build_zone, grid, loc, j), outcome(reference_build_zone, grid, loc, j)
        if isinstance(ref, str):
            assert got == ref
            errors += 1
        else:
            assert_same_zone(got, ref)
            zones += 1
    assert zones >= 3 and errors >= 1


def test_a_remembered_zone_piece_is_used_only_for_the_same_grid_values(bodies, monkeypatch):
    """build_zone remembers pieces by the lattice and the bricks they read: the same request gives
    the same zone without a fill; a changed brick inside the zone's box makes it fill again."""
    body, c, n, r_max, section, loop, kind = CASES["straight"]
    grid = bodies[body].copy()
    j = design_joint(JointSpec(type=kind), r_max, D, a_min=0.0)
    loc = _loc(c, n, r_max, section, loop)
    calls = []
    piece = zk.zone_piece
    monkeypatch.setattr(zk, "zone_piece", lambda *a: calls.append(a) or piece(*a))
    monkeypatch.setattr(hulls, "_PIECES", OrderedDict())
    first = build_zone(grid, loc, j)
    n_first = len(calls)
    again = build_zone(grid, loc, j)
    assert len(calls) == n_first and again.sdf is first.sdf
    centres = grid.origin + grid.voxel * BRICK * (grid.coords[:len(grid.bricks)] + 0.5)
    slot = int(np.argmin(np.linalg.norm(centres - np.asarray(c), axis=1)))  # the surface brick nearest c
    grid.bricks[slot] -= np.float32(0.5 * grid.voxel)
    changed = build_zone(grid, loc, j)
    assert len(calls) > n_first
    monkeypatch.setattr(hulls, "_PIECES", OrderedDict())
    fresh = build_zone(grid, loc, j)
    assert np.array_equal(changed.sdf, fresh.sdf) and changed.radius == fresh.radius
