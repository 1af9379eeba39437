"""Scale axis (Miklos et al. 2010) of the fabrication solid and joint centres on it (§5.1)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sdfjoint.mesh.query import MeshQuery
from sdfjoint.errors import SettingsError
from sdfjoint.solid.fabrication import build_fabrication_grid
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.io.load import load_skinned
from sdfjoint.rig.locate import NO_AXIS_POINT, locate_joints
from sdfjoint.solid.scale_axis import ScaleAxis, axis_point_on_plane, scale_axis
from sdfjoint.rig.segment import segment
from sdfjoint.synthetic import skinned_cylinder

VOX = 0.25
BAND = 3 * VOX
R = 5.0


SHIFT = np.array([0.13, 0.31, 0.07])  # off the lattice


def frame(direction):
    """Rotation taking +z to ``direction`` (unit)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    return trimesh.geometry.align_vectors([0, 0, 1], d)[:3, :3]


def lattice_around(rot, half_len, pad, voxel=VOX):
    """Lattice points covering the shape, and their coordinates in the shape's frame."""
    corners = np.array([[x, y, z] for x in (-R, R) for y in (-R, R) for z in (-half_len, half_len)])
    w = corners @ rot.T + SHIFT
    lo = np.floor((w.min(axis=0) - pad) / voxel) * voxel
    n = np.ceil((w.max(axis=0) + pad - lo) / voxel).astype(int) + 1
    axes = [lo[i] + voxel * np.arange(n[i]) for i in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    L = (P - SHIFT) @ rot  # local coordinates
    return lo, L[..., 0], L[..., 1], L[..., 2]


def place(mesh, rot):
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = SHIFT
    mesh.apply_transform(m)
    return mesh


def capsule_case(half=10.0, direction=(0.3, 0.2, 1.0)):
    rot = frame(direction)
    lo, X, Y, Z = lattice_around(rot, half + R, 1.0)
    sdf = np.sqrt(X ** 2 + Y ** 2 + (np.abs(Z) - np.minimum(np.abs(Z), half)) ** 2) - R
    grid = SparseGrid.from_dense(sdf, lo, VOX, BAND)
    mesh = place(trimesh.creation.capsule(height=2 * half, radius=R, count=[48, 48]), rot)
    return grid, MeshQuery(mesh.vertices, mesh.faces), rot


def cylinder_case(half=15.0, direction=(0.0, 0.25, 1.0)):
    rot = frame(direction)
    lo, X, Y, Z = lattice_around(rot, half, 1.0)
    dr = np.sqrt(X ** 2 + Y ** 2) - R
    dz = np.abs(Z) - half
    sdf = np.minimum(np.maximum(dr, dz), 0) + np.hypot(np.maximum(dr, 0), np.maximum(dz, 0))
    grid = SparseGrid.from_dense(sdf, lo, VOX, BAND)
    mesh = place(trimesh.creation.cylinder(radius=R, height=2 * half, sections=48), rot)
    return grid, MeshQuery(mesh.vertices, mesh.faces), rot


def local(ax: ScaleAxis, rot) -> np.ndarray:
    return (ax.points - SHIFT) @ rot


def check_on_segment(ax: ScaleAxis, rot, z0: float, z1: float, *, cover: float = 0.9):
    """All points within one lattice step of the segment x = y = 0, z0 <= z <= z1
    (in the shape's frame), covering it."""
    h = ax.step
    assert len(ax) > 0
    pts = local(ax, rot)
    zc = np.clip(pts[:, 2], z0, z1)
    off = np.sqrt(pts[:, 0] ** 2 + pts[:, 1] ** 2 + (pts[:, 2] - zc) ** 2)
    assert off.max() <= h, f"axis point {off.max():.3f} mm off the segment (step {h})"
    bins = np.arange(z0, z1 + h, h)
    hit = np.unique(np.clip(np.searchsorted(bins, pts[:, 2]) - 1, 0, len(bins) - 2))
    assert len(hit) >= cover * (len(bins) - 1)
    # radii are the (exact) distance to the faceted surface: about R along the segment
    assert np.all(ax.radii > 0) and np.all(ax.radii <= R + 1e-9)
    assert np.median(ax.radii) == pytest.approx(R, abs=h)


@pytest.fixture(scope="module")
def capsule():
    return capsule_case()


@pytest.fixture(scope="module")
def cylinder():
    return cylinder_case()


@pytest.mark.parametrize("step_voxels", [1, 2, 3])  # 1: within one voxel
def test_capsule_axis_is_its_segment(capsule, step_voxels):
    grid, query, rot = capsule
    ax = scale_axis(grid, query, scale=1.1, step_voxels=step_voxels)
    assert ax.scale == 1.1 and ax.step == pytest.approx(step_voxels * VOX)
    assert ax.points.shape == (len(ax), 3) and ax.radii.shape == (len(ax),)
    check_on_segment(ax, rot, -10.0, 10.0)
    # inside the body
    assert np.all(grid.sample(ax.points) < 0)
    assert ax.stats["n_axis"] <= ax.stats["n_medial"] <= ax.stats["n_samples"]


def test_capped_cylinder_axis_is_its_segment(cylinder):
    """The 90° rims keep a branch for s < sqrt(2) (as the continuous scale axis); s = 1.5 drops it."""
    grid, query, rot = cylinder
    ax = scale_axis(grid, query, scale=1.5, step_voxels=2)
    check_on_segment(ax, rot, -10.0, 10.0)
    # at s = 1.1 the rim branches stay, but the deep balls still lie on the segment
    ax11 = scale_axis(grid, query, scale=1.1, step_voxels=2)
    assert len(ax11) > len(ax)
    deep = ax11.radii >= R - ax11.step
    h = ax11.step
    pts = local(ax11, rot)[deep]
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) <= h + 1e-9)
    assert np.all(np.abs(pts[:, 2]) <= 10.0 + 2 * h)


def test_scale_removes_small_bumps():
    """A small ball on a big one: its medial branch goes at a large scale, stays at s = 1."""
    lo = np.array([-9.0, -9.0, -9.0])
    axes = [lo[i] + VOX * np.arange(n) for i, n in enumerate((73, 73, 97))]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    big = np.sqrt(X ** 2 + Y ** 2 + Z ** 2) - 8.0
    small = np.sqrt(X ** 2 + Y ** 2 + (Z - 9.5) ** 2) - 3.0
    grid = SparseGrid.from_dense(np.minimum(big, small), lo, VOX, BAND)
    a = trimesh.creation.icosphere(subdivisions=4, radius=8.0)
    b = trimesh.creation.icosphere(subdivisions=4, radius=3.0)
    b.apply_translation([0, 0, 9.5])
    # the union's surface: the faces of each sphere outside the other
    keep_a = np.linalg.norm(a.triangles_center - [0, 0, 9.5], axis=1) > 3.0
    keep_b = np.linalg.norm(b.triangles_center, axis=1) > 8.0
    v = np.vstack([a.vertices, b.vertices])
    f = np.vstack([a.faces[keep_a], b.faces[keep_b] + len(a.vertices)])
    keep = np.ones(len(f), bool)
    query = MeshQuery(v, f[keep])
    ax1 = scale_axis(grid, query, scale=1.0, step_voxels=2)
    ax2 = scale_axis(grid, query, scale=2.0, step_voxels=2)
    near_small = lambda ax: np.linalg.norm(ax.points - [0, 0, 9.5], axis=1) < 1.5  # noqa: E731
    assert near_small(ax1).any()
    assert not near_small(ax2).any()
    # the big ball's centre survives
    assert np.linalg.norm(ax2.points, axis=1).min() <= ax2.step


def test_axis_point_on_plane():
    pts = np.array([[0, 0, z] for z in np.arange(-5, 5.5, 0.5)], float)
    ax = ScaleAxis(pts, np.full(len(pts), 2.0), 1.1, 0.5)
    k = axis_point_on_plane(ax, [0.3, 0.0, 1.1], [0, 0, 1], tol=0.25)
    assert np.allclose(ax.points[k], [0, 0, 1.0])
    # tilted normal (not unit): within tol of the plane, closest to p
    k = axis_point_on_plane(ax, [0.0, 0.0, 2.0], [0, 0, 3.0], tol=0.01)
    assert np.allclose(ax.points[k], [0, 0, 2.0])
    assert axis_point_on_plane(ax, [0, 0, 9.0], [0, 0, 1], tol=0.25) is None
    assert axis_point_on_plane(ax, [0, 0, 9.0], [1, 0, 0], tol=0.25) is not None
    assert axis_point_on_plane(ax, [0, 0, 9.0], [1, 0, 0], tol=0.25, max_distance=2.0) is None
    empty = ScaleAxis(np.zeros((0, 3)), np.zeros(0), 1.1, 0.5)
    assert axis_point_on_plane(empty, [0, 0, 0], [0, 0, 1], tol=1.0) is None


def test_bad_settings(capsule):
    grid, query, _ = capsule
    with pytest.raises(SettingsError):
        scale_axis(grid, query, scale=0.9)
    with pytest.raises(SettingsError):
        scale_axis(grid, query, step_voxels=0)
    with pytest.raises(SettingsError):
        scale_axis(grid, query, angle=200.0)


@pytest.fixture(scope="module")
def skinned(tmp_path_factory):
    path = skinned_cylinder(tmp_path_factory.mktemp("sa") / "cyl.glb", n_links=3)
    mesh = load_skinned(path, height=30.0)
    seg = segment(mesh)
    grid = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=VOX).grid
    query = MeshQuery(mesh.vertices, mesh.faces)
    return mesh, seg, grid, query


def test_joint_centres_on_the_scale_axis(skinned):
    mesh, seg, grid, query = skinned
    ax = scale_axis(grid, query, step_voxels=2)
    h = ax.step
    locs = locate_joints(seg, grid, query, axis=ax)
    assert len(locs) == len(seg.kept) >= 2
    for loc in locs:
        assert loc.ok and loc.on_scale_axis
        c = loc.center
        assert abs(c[0]) <= h and abs(c[1]) <= h
        t = seg.transitions[loc.transition]
        n = t.normal / np.linalg.norm(t.normal)
        assert abs((c - t.center) @ n) < 1e-9  # on the transition plane
        assert loc.r_max == pytest.approx(query.distance(c[None])[0])
        assert loc.r_max == pytest.approx(5.0, abs=h)
        assert loc.section_radius >= loc.r_max and loc.section_area > 0
    # without the axis nothing changes (the largest inscribed sphere placement)
    plain = locate_joints(seg, grid, query)
    again = locate_joints(seg, grid, query, axis=None)
    for a, b in zip(plain, again):
        assert not a.on_scale_axis
        assert np.array_equal(a.center, b.center) and a.r_max == b.r_max


def test_plane_without_axis_point(skinned):
    mesh, seg, grid, query = skinned
    ax = scale_axis(grid, query, step_voxels=2)
    far = ScaleAxis(ax.points[ax.points[:, 2] > 28.0], ax.radii[ax.points[:, 2] > 28.0], ax.scale, ax.step)
    locs = locate_joints(seg, grid, query, axis=far)
    assert locs and all(not loc.ok and loc.reason == NO_AXIS_POINT for loc in locs)


def test_thin_regions_are_found_where_the_solid_narrows():
    """A dumbbell: two balls joined by a thin rod; only the rod is below A_min."""
    import math

    from sdfjoint.solid.scale_axis import ScaleAxis, thin_regions

    # a synthetic axis: balls of radius 6 at both ends, a rod of radius 1 between
    xs = np.arange(-20, 20.01, 0.5)
    radii = np.where(np.abs(xs) > 12, 6.0, 1.0)
    axis = ScaleAxis(np.stack([xs, 0 * xs, 0 * xs], axis=1), radii, 1.1, step=0.5)
    regions = thin_regions(axis, a_min=10.0)
    assert len(regions) == 1
    r = regions[0]
    assert r.area == pytest.approx(math.pi * 1.0 ** 2) and r.kind == "neck"
    assert abs(r.point[0]) <= 12 and r.points == int(np.count_nonzero(np.abs(xs) <= 12))
    assert thin_regions(axis, a_min=1.0) == []


def test_thin_tips_are_told_from_necks():
    """A cone-like spike: thin only at its end, which joins nothing else."""
    from sdfjoint.solid.scale_axis import ScaleAxis, thin_regions

    xs = np.arange(0, 20.01, 0.5)
    radii = 6.0 - 0.28 * xs  # 6 mm at the base, 0.4 mm at the tip
    axis = ScaleAxis(np.stack([xs, 0 * xs, 0 * xs], axis=1), radii, 1.1, step=0.5)
    regions = thin_regions(axis, a_min=10.0)
    assert len(regions) == 1 and regions[0].kind == "tip"
    assert regions[0].point[0] == pytest.approx(20.0)
