"""Connected bodies of sparse grids against scipy's dense labelling."""

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.grid.labels import components


def balls(centres, radii, n=72, vox=0.5):
    x = np.arange(n) * vox
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    sdf = np.full(X.shape, np.inf)
    for c, r in zip(centres, radii):
        sdf = np.minimum(sdf, np.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2) - r)
    return sdf, vox


@pytest.mark.parametrize("centres,radii", [
    ([(18, 18, 18)], [12]),                                   # big ball: inside tiles + bricks
    ([(10, 10, 10), (26, 26, 26)], [6, 6]),                   # two bodies
    ([(10, 18, 18), (20, 18, 18)], [6, 6]),                   # overlapping: one body
    ([(8, 8, 8), (8, 28, 8), (28, 8, 28), (20, 20, 20)], [3, 4, 2.5, 5]),
])
def test_count_matches_dense_labelling(centres, radii):
    sdf, vox = balls(centres, radii)
    g = SparseGrid.from_dense(sdf, (0, 0, 0), vox, 3 * vox)
    comp = components(g)
    dense = g.dense((0, 0, 0), g.shape) < 0
    lab, n = ndimage.label(dense)
    assert comp.count == n
    assert sorted(comp.voxels.tolist(), reverse=True) == sorted(np.bincount(lab.ravel())[1:].tolist(), reverse=True)
    # points map to the same partition as the dense labels
    pts = np.array(centres, dtype=float)
    bodies = comp.body_of_points(pts)
    ijk = np.round(pts / vox).astype(int)
    dl = lab[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
    for a in range(len(pts)):
        for b in range(len(pts)):
            assert (bodies[a] == bodies[b]) == (dl[a] == dl[b])
    assert (components(g).body_of_points(np.array([[-5.0, -5, -5]])) == -1).all()


def test_representative_points_lie_in_their_bodies():
    sdf, vox = balls([(10, 10, 10), (26, 26, 26), (26, 8, 8)], [6, 7, 3])
    g = SparseGrid.from_dense(sdf, (0, 0, 0), vox, 3 * vox)
    comp = components(g)
    pts = comp.representative_points()
    assert len(pts) == comp.count == 3
    assert (g.sample(pts) < 0).all()
    assert sorted(comp.body_of_points(pts).tolist()) == [0, 1, 2]


def test_many_small_bodies_across_brick_faces_match_dense_labelling():
    """Smoothed noise: hundreds of bodies crossing brick faces in every direction."""
    rng = np.random.default_rng(7)
    v = ndimage.gaussian_filter(rng.standard_normal((56, 48, 40)), 1.5)
    sdf = (0.12 - v) * 4  # inside where the noise is high
    g = SparseGrid.from_dense(sdf, (0, 0, 0), 0.25, 0.75)
    comp = components(g)
    lab, n = ndimage.label(g.dense((0, 0, 0), g.shape) < 0)
    assert n > 50 and comp.count == n
    assert sorted(comp.voxels.tolist()) == sorted(np.bincount(lab.ravel())[1:].tolist())


def _dense_bodies(comp):
    """Body of every voxel of the grid's lattice from the components' labels (-1 outside)."""
    g = comp.grid
    B = g.bricks.shape[1]
    out = np.full(tuple(np.array(g.index.shape) * B), -1, dtype=np.int64)
    for a, b, c in np.argwhere(comp.tile_node >= 0):
        out[a * B:(a + 1) * B, b * B:(b + 1) * B, c * B:(c + 1) * B] = comp.node_body[comp.tile_node[a, b, c]]
    for s, (a, b, c) in enumerate(g.coords):
        lab = comp.local[s].astype(np.int64)
        out[a * B:(a + 1) * B, b * B:(b + 1) * B, c * B:(c + 1) * B] = np.where(
            lab >= 0, comp.node_body[comp.offset[s] + lab], -1)
    return out


def _same_partition(bodies, lab):
    inside = lab > 0
    assert ((bodies >= 0) == inside).all()
    pairs = np.unique(np.stack([bodies[inside], lab[inside]]), axis=1)
    assert len(np.unique(pairs[0])) == len(np.unique(pairs[1])) == pairs.shape[1]  # one to one


def test_rough_noise_many_components_per_brick_voxel_by_voxel():
    """Barely smoothed noise: bricks holding more than a handful of components (runs joined in
    every direction), every voxel in the body of its dense label, sizes included."""
    rng = np.random.default_rng(3)
    v = ndimage.gaussian_filter(rng.standard_normal((40, 33, 27)), 0.7)
    g = SparseGrid.from_dense((0.05 - v) * 4, (0, 0, 0), 0.25, 0.75)
    comp = components(g)
    n_local = len(comp.node_body) - int((comp.tile_node >= 0).sum())
    per_brick = np.diff(np.append(comp.offset, n_local))
    assert per_brick.max() > 4  # the path that counts sizes from the labels
    dense = g.dense((0, 0, 0), g.shape) < 0
    lab, n = ndimage.label(dense)
    assert comp.count == n
    bodies = _dense_bodies(comp)[:dense.shape[0], :dense.shape[1], :dense.shape[2]]
    _same_partition(bodies, lab)
    assert (comp.voxels == np.bincount(bodies[bodies >= 0])).all()


def test_reused_labels_equal_a_fresh_labelling():
    """``reuse``: bricks outside the changed mask keep their labels; the result is the fresh one."""
    sdf, vox = balls([(10, 10, 10), (26, 26, 26), (20, 20, 8)], [6, 7, 4])
    g = SparseGrid.from_dense(sdf, (0, 0, 0), vox, 3 * vox)
    before = components(g).detached()
    cut = (0.6 - np.abs(np.arange(sdf.shape[0]) * vox - 11.0))[:, None, None]  # splits the first ball
    g2 = SparseGrid.from_dense(np.maximum(sdf, cut), (0, 0, 0), vox, 3 * vox)
    changed = np.zeros(g2.index.shape, dtype=bool)
    for s, (a, b, c) in enumerate(g2.coords):
        t = before.grid.index[a, b, c]
        if t < 0 or not np.array_equal(g.bricks[t], g2.bricks[s]):
            changed[a, b, c] = True
    assert 0 < changed.sum() < len(g2.coords)
    again = components(g2, reuse=(before, changed))
    fresh = components(g2)
    assert fresh.count == again.count > components(g).count
    for name in ("local", "offset", "tile_node", "node_body", "voxels", "local_size"):
        assert np.array_equal(getattr(fresh, name), getattr(again, name)), name


def test_dropping_bodies_relabels_as_a_fresh_labelling():
    """drop_bodies (labels moved in place as the pool compacts, only the crumbs' bricks labelled
    again) gives the labels of :func:`components` of the grid with those bodies removed."""
    from sdfjoint.grid.labels import set_bodies_outside as _drop_bodies
    from sdfjoint.grid.labels import drop_bodies

    rng = np.random.default_rng(5)
    small = [(2.0 + 4 * a, 2.0 + 4 * b, 26.0 + 4 * c) for a in range(0, 8, 2) for b in range(0, 8, 3)
             for c in range(2)]
    sdf, vox = balls([(12, 12, 10)] + small, [8] + list(rng.uniform(0.6, 1.4, len(small))))
    g = SparseGrid.from_dense(sdf * 100, (0, 0, 0), vox, 3 * vox)  # ±band but at the surfaces
    g.compact()
    comp = components(g)
    assert comp.count > 20 and (comp.tile_node >= 0).any()
    drop = np.arange(3, comp.count, 2)  # every other small body
    ref_grid = g.copy()
    _drop_bodies(ref_grid, components(ref_grid), drop)
    fresh = components(ref_grid)
    n_before = g.n_bricks
    again = drop_bodies(g, comp, drop)
    assert np.shares_memory(again.local, comp.local)  # written over the earlier labels
    assert g.n_bricks < n_before  # some bricks held only dropped bodies: compacted away
    assert np.array_equal(g.bricks, ref_grid.bricks) and np.array_equal(g.index, ref_grid.index)
    assert again.count == fresh.count == comp.count - len(drop)
    for name in ("local", "offset", "tile_node", "node_body", "voxels", "local_size"):
        assert np.array_equal(getattr(fresh, name), getattr(again, name)), name


def test_marching_cubes_vertices_take_the_body_of_their_edges_inside_end():
    """body_of_vertices: every vertex of the grid's marching cubes surface in the body (by dense
    labels) of the inside sample of the lattice edge it lies on."""
    from sdfjoint.grid import _label_kernels as _lk
    from sdfjoint.mesh.extract import extract_mesh

    sdf, vox = balls([(10, 10, 10), (22, 10, 10), (16, 24, 20)], [5.5, 5.5, 4])
    g = SparseGrid.from_dense(sdf, (0, 0, 0), vox, 3 * vox)
    comp = components(g)
    mesh = extract_mesh(g)
    vb = np.empty(len(mesh.vertices), dtype=np.int64)
    _lk.body_of_vertices(mesh.vertices, g.origin.astype(np.float64), float(g.voxel), g.index, comp.local,
                         comp.offset, comp.tile_node, comp.node_body, vb)
    dense = g.dense((0, 0, 0), g.shape)
    lab, n = ndimage.label(dense < 0)
    assert comp.count == n == 3 and (vb >= 0).all()
    f = g.world_to_voxel(mesh.vertices)
    axis = np.argmax(np.abs(f - np.round(f)), axis=1)
    lo = np.round(f).astype(np.int64)
    lo[np.arange(len(f)), axis] = np.floor(f[np.arange(len(f)), axis]).astype(np.int64)
    hi = lo.copy()
    hi[np.arange(len(f)), axis] += 1
    inside_lo = dense[lo[:, 0], lo[:, 1], lo[:, 2]] < 0
    end = np.where(inside_lo[:, None], lo, hi)
    dl = lab[end[:, 0], end[:, 1], end[:, 2]]
    assert (dl > 0).all()
    pairs = np.unique(np.stack([vb, dl]), axis=1)
    assert pairs.shape[1] == 3 == len(np.unique(pairs[0])) == len(np.unique(pairs[1]))
