"""Sealed voids (§3.1): analytic hollow balls on a sparse grid are found, measured and filled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.grid.labels import components
from sdfjoint.solid.voids import fill_voids

VOXEL = 0.25
BAND = 0.75


def _lattice(lo, hi):
    n = np.round((hi - lo) / VOXEL).astype(int) + 1
    ax = [lo[i] + VOXEL * np.arange(n[i]) for i in range(3)]
    return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)


def _hollow(p, centre, r_out, r_in):
    d = np.linalg.norm(p - centre, axis=-1)
    return np.maximum(d - r_out, r_in - d)  # a shell: solid between r_in and r_out


LO, HI = np.array([-8.0, -8.0, -8.0]), np.array([20.0, 8.0, 8.0])


@pytest.fixture()
def two_hollow():
    """A ball with one cavity of radius 3 and a ball with a cavity of radius 1.5 (two voids)."""
    p = _lattice(LO, HI)
    a = _hollow(p, np.zeros(3), 6.0, 3.0)
    b = _hollow(p, np.array([14.0, 0.0, 0.0]), 4.0, 1.5)
    return SparseGrid.from_dense(np.minimum(a, b), LO, VOXEL, BAND), p


def test_counts_and_measures_voids_without_filling(two_hollow):
    g, p = two_hollow
    before = g.bricks.copy()
    res = fill_voids(g, fill=False)
    assert res.count == 2 and not res.filled
    expect = 4 / 3 * math.pi * (3.0 ** 3 + 1.5 ** 3)
    assert res.volume_mm3 == pytest.approx(expect, rel=0.08)
    assert res.largest_mm3 == pytest.approx(4 / 3 * math.pi * 27.0, rel=0.08)
    np.testing.assert_array_equal(g.bricks, before)  # counting leaves the grid as it was


def test_fill_makes_cavities_solid_and_keeps_the_outside(two_hollow):
    g, p = two_hollow
    n_before = components(g).count
    res = fill_voids(g)
    assert res.count == 2 and res.filled
    d = g.dense((0, 0, 0), p.shape[:3])
    r0 = np.linalg.norm(p, axis=-1)
    r1 = np.linalg.norm(p - np.array([14.0, 0.0, 0.0]), axis=-1)
    assert (d[r0 < 5.8] < 0).all() and (d[r1 < 3.8] < 0).all()  # solid throughout
    assert (d[(r0 > 6.3) & (r1 > 4.3)] > 0).all()  # the outside is untouched
    assert components(g).count == n_before
    again = fill_voids(g, fill=False)
    assert again.count == 0 and again.volume_mm3 == 0.0


def test_no_void_in_a_solid_ball_nor_in_an_open_cup():
    p = _lattice(LO, HI)
    ball = np.linalg.norm(p, axis=-1) - 6.0
    assert fill_voids(SparseGrid.from_dense(ball, LO, VOXEL, BAND)).count == 0
    cup = np.maximum(_hollow(p, np.zeros(3), 6.0, 3.0), p[..., 2] - 2.0)  # the top cut off
    g = SparseGrid.from_dense(cup, LO, VOXEL, BAND)
    assert fill_voids(g).count == 0
