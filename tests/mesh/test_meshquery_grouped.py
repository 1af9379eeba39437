"""MeshQuery.closest_grouped: the per-block exact distance query of the scale-axis lattice (§5.1).

It must give the very distances, closest points (and, with ``faces=True``,
faces) of MeshQuery.closest, ties between triangles included.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sdfjoint.mesh.query import MeshQuery


def lattice_blocks(lo, hi, step, block=8):
    """Lattice points k * step inside [lo, hi] in 8**3 blocks, block after block, and the block offsets."""
    lo = np.asarray(lo, float)
    n = np.floor((np.asarray(hi, float) - lo) / step).astype(int) + 1
    ijk = np.stack(np.meshgrid(*[np.arange(m) for m in n], indexing="ij"), axis=-1).reshape(-1, 3)
    blk = ijk // block
    key = (blk[:, 0] * (n[1] + 1) + blk[:, 1]) * (n[2] + 1) + blk[:, 2]
    order = np.argsort(key, kind="stable")
    pts = lo + step * ijk[order].astype(float)
    k = key[order]
    offsets = np.r_[0, np.flatnonzero(np.diff(k)) + 1, len(k)]
    return pts, offsets


def assert_same(a, b, faces=True):
    assert np.array_equal(a[0], b[0])
    assert np.array_equal(a[1], b[1])
    if faces:
        assert np.array_equal(a[2], b[2])


@pytest.fixture(scope="module")
def capsule():
    m = trimesh.creation.capsule(height=12.0, radius=4.0, count=[24, 24])
    m.apply_translation([0.11, -0.07, 0.05])
    return m


def test_lattice_blocks_match_closest(capsule):
    """Inside and outside lattice points, the scale axis's grouping: bit-equal to closest()."""
    q = MeshQuery(capsule.vertices, capsule.faces)
    pts, off = lattice_blocks(capsule.bounds[0] - 2.0, capsule.bounds[1] + 2.0, 0.45)
    ref = q.closest(pts)
    assert np.isfinite(ref[0]).all()
    assert_same(q.closest_grouped(pts, off, faces=True), ref)
    # without faces: distances and closest points still bit-equal, the face holds the closest point
    d, cp, f = q.closest_grouped(pts, off)
    assert_same((d, cp, f), ref, faces=False)
    tri = capsule.vertices[capsule.faces[f]]
    back = MeshQuery(tri.reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)).closest(cp)[0]
    assert back.max() < 1e-9


def test_ties_on_a_box(capsule):
    """A box has exact ties everywhere (shared edges and vertices, symmetric points)."""
    box = trimesh.creation.box(extents=[6.0, 4.0, 4.0])
    q = MeshQuery(box.vertices, box.faces)
    # step dividing the extents: many points equidistant from two or three faces
    pts, off = lattice_blocks([-4.0, -3.0, -3.0], [4.0, 3.0, 3.0], 0.25)
    ref = q.closest(pts)
    d = ref[0]
    # the lattice does hit ties: points on the diagonal planes of the box
    assert np.count_nonzero(np.isclose(np.abs(pts[:, 1]), np.abs(pts[:, 2])) & (d > 0)) > 100
    assert_same(q.closest_grouped(pts, off, faces=True), ref)
    assert_same(q.closest_grouped(pts, off), ref, faces=False)


@pytest.mark.parametrize("grouping", ["one", "singletons", "random", "scattered"])
def test_any_grouping_is_exact(capsule, grouping):
    """Groups need not be compact for exactness, only for speed."""
    q = MeshQuery(capsule.vertices, capsule.faces)
    rng = np.random.default_rng(7)
    pts = rng.uniform(capsule.bounds[0] - 3.0, capsule.bounds[1] + 3.0, size=(3000, 3))
    pts[:50] = capsule.vertices[:50]  # on the surface: distance 0
    n = len(pts)
    if grouping == "one":
        off = [0, n]
    elif grouping == "singletons":
        off = np.arange(n + 1)
    elif grouping == "random":
        off = np.unique(np.r_[0, rng.integers(0, n, 40), n])
    else:  # far-apart points in each group, and empty groups
        off = np.r_[0, 0, 10, 10, 1500, n, n]
    ref = q.closest(pts)
    assert (ref[0][:50] == 0).all()
    assert_same(q.closest_grouped(pts, off, faces=True), ref)
    assert_same(q.closest_grouped(pts, off), ref, faces=False)


def test_degenerate_triangles():
    """Slivers and collinear triangles (no usable plane) still give closest()'s answers."""
    v = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [2, 2, 1e-9], [8, 0, 0], [1, 1, 0], [3, 3, 0]], float)
    f = np.array([[0, 1, 2], [1, 2, 3], [0, 1, 4], [0, 5, 6], [2, 3, 6]])
    q = MeshQuery(v, f)
    pts, off = lattice_blocks([-1, -1, -1], [9, 5, 1], 0.3)
    ref = q.closest(pts)
    assert_same(q.closest_grouped(pts, off, faces=True), ref)
    assert_same(q.closest_grouped(pts, off), ref, faces=False)


def test_bad_offsets(capsule):
    q = MeshQuery(capsule.vertices, capsule.faces)
    pts = np.zeros((5, 3))
    for off in ([], [0, 4], [1, 5], [0, 3, 2, 5]):
        with pytest.raises(ValueError, match="offsets"):
            q.closest_grouped(pts, off)
    d, cp, f = q.closest_grouped(np.zeros((0, 3)), [0])
    assert d.shape == (0,) and cp.shape == (0, 3) and f.shape == (0,)
