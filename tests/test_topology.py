"""Connected bodies of sparse grids against scipy's dense labelling."""

import numpy as np
import pytest
from scipy import ndimage

from sdfjoint.grid import SparseGrid
from sdfjoint.topology import components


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
