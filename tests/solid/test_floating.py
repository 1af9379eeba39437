"""Floating pieces (§3.1): list, drop, attach (analytic balls on a small sparse grid)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdfjoint.errors import SettingsError
from sdfjoint.solid.floating import FloatingPiece, handle_floating
from sdfjoint.grid.sparse import SparseGrid
from sdfjoint.grid.labels import components

VOXEL = 0.25
BAND = 1.0
LO = np.array([-7.5, -7.5, -7.5])
HI = np.array([13.0, 11.5, 7.5])
BIG = (np.array([0.0, 0.0, 0.0]), 6.0)
SMALL = (np.array([10.0, 0.0, 0.0]), 2.0)  # gap 2 mm along +x
TINY = (np.array([0.0, 9.5, 0.0]), 1.0)  # gap 2.5 mm along +y


def _lattice():
    n = np.round((HI - LO) / VOXEL).astype(int) + 1
    ax = [LO[i] + VOXEL * np.arange(n[i]) for i in range(3)]
    return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)


def _ball(p, ball):
    c, r = ball
    return np.linalg.norm(p - c, axis=-1) - r


def _grid(*balls):
    p = _lattice()
    d = np.min([_ball(p, b) for b in balls], axis=0)
    return SparseGrid.from_dense(d, LO, VOXEL, BAND), p


def _dense(g: SparseGrid, p):
    return g.dense((0, 0, 0), p.shape[:3])


@pytest.fixture(scope="module")
def three():
    return _grid(BIG, SMALL, TINY)


def test_keep_lists_pieces(three):
    g, p = three
    out, pieces = handle_floating(g, mode="keep", strut_radius=1.0)
    assert out is g
    comps = components(g)
    assert comps.count == 3
    assert [q.body for q in pieces] == [1, 2]
    assert all(isinstance(q, FloatingPiece) and q.action == "kept" for q in pieces)
    assert [q.voxels for q in pieces] == [int(comps.voxels[1]), int(comps.voxels[2])]
    assert pieces[0].voxels > pieces[1].voxels
    for q, ball, gap in zip(pieces, (SMALL, TINY), (2.0, 2.5)):
        c, r = ball
        assert q.volume_mm3 == pytest.approx(4 / 3 * math.pi * r ** 3, rel=0.15)
        assert np.linalg.norm(q.centre - c) < r
        assert q.distance_mm == pytest.approx(gap, abs=0.3)


def test_single_body_has_no_pieces():
    g, _ = _grid(BIG)
    for mode in ("keep", "drop", "attach"):
        out, pieces = handle_floating(g, mode=mode, strut_radius=1.0)
        assert pieces == []
        assert out is g  # nothing to change: no copy of the pool
        assert components(out).count == 1


def test_drop_leaves_one_body_and_big_ball_unchanged(three):
    g, p = three
    before = _dense(g, p)
    out, pieces = handle_floating(g, mode="drop", strut_radius=1.0)
    assert [q.action for q in pieces] == ["dropped", "dropped"]
    comps = components(out)
    assert comps.count == 1
    assert comps.voxels[0] == components(g).voxels[0]
    after = _dense(out, p)
    in_pieces = (before < 0) & (_ball(p, BIG) > 0)
    np.testing.assert_array_equal(after[~in_pieces], before[~in_pieces])
    assert (after[in_pieces] >= 0).all()
    # the input grid is untouched
    np.testing.assert_array_equal(_dense(g, p), before)


def _check_far_unchanged(g, p, out, pieces, radius):
    """Voxels farther than radius + band (+ a voxel) from every strut are unchanged."""
    before, after = _dense(g, p), _dense(out, p)
    far = np.ones(before.shape, dtype=bool)
    for q in pieces:
        if q.strut is None:
            continue
        a, b = q.strut
        ab = b - a
        t = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
        dseg = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)
        far &= dseg > radius + BAND + VOXEL
    assert far.mean() > 0.9
    np.testing.assert_array_equal(after[far], before[far])
    assert (after <= before + 1e-6).all()  # a union only adds material


def test_attach_joins_everything(three):
    g, p = three
    r = 1.0
    out, pieces = handle_floating(g, mode="attach", strut_radius=r)
    assert [q.action for q in pieces] == ["attached", "attached"]
    assert [q.attached_to for q in pieces] == [0, 0]
    assert components(out).count == 1
    small = pieces[0]
    # the strut to the small ball runs along +x between x = 6 and x = 8
    a, b = small.strut
    assert abs(a[0] - 8.0) < 0.6 and abs(b[0] - 6.0) < 0.6
    assert np.linalg.norm(a[1:]) < 0.6 and np.linalg.norm(b[1:]) < 0.6
    after = _dense(out, p)
    i = int(round((7.0 - LO[0]) / VOXEL))
    area = (after[i] < 0).sum() * VOXEL ** 2
    assert area == pytest.approx(math.pi * r ** 2, rel=0.25)
    assert (_dense(g, p)[i] >= 0).all()  # the slice was empty before
    _check_far_unchanged(g, p, out, pieces, r)
    # the bodies' own inside is still inside
    assert (after[_dense(g, p) < 0] < 0).all()


def test_attach_max_gap_drops_far_pieces(three):
    g, p = three
    out, pieces = handle_floating(g, mode="attach", strut_radius=1.0, max_gap=2.25)
    assert [q.action for q in pieces] == ["attached", "dropped"]
    assert pieces[1].attached_to is None and pieces[1].strut is None
    comps = components(out)
    assert comps.count == 1
    after = _dense(out, p)
    assert (after[_ball(p, TINY) < 0] >= 0).all()  # the tiny ball is gone
    assert (after[_ball(p, SMALL) < 0] < 0).all()  # the small ball is kept
    out0, pieces0 = handle_floating(g, mode="attach", strut_radius=1.0, max_gap=0.5)
    assert [q.action for q in pieces0] == ["dropped", "dropped"]
    assert components(out0).count == 1


def test_thin_strut_still_connects(three):
    g, p = three
    out, pieces = handle_floating(g, mode="attach", strut_radius=0.05)
    assert components(out).count == 1


@pytest.mark.parametrize("kw", [dict(mode="glue"), dict(mode="attach", strut_radius=0.0),
                                dict(mode="attach", max_gap=-1.0)])
def test_bad_settings_raise(three, kw):
    g, _ = three
    kw = {"strut_radius": 1.0, **kw}
    with pytest.raises(SettingsError):
        handle_floating(g, **kw)


def test_drop_and_attach_piece_with_inside_tiles():
    big2 = (np.array([9.375, 3.375, 1.375]), 3.2)  # centred on a brick: holds an inside tile
    g, p = _grid(BIG, big2)
    comps = components(g)
    assert comps.count == 2
    tiles = np.argwhere((g.index < 0) & (g.tile < 0))
    centres = g.voxel_to_world(tiles * 8 + 3.5)
    assert (np.linalg.norm(centres - big2[0], axis=1) < big2[1]).any()
    out, pieces = handle_floating(g, mode="drop", strut_radius=1.0)
    assert components(out).count == 1
    assert (_dense(out, p)[_ball(p, big2) < 0] >= 0).all()
    out, pieces = handle_floating(g, mode="attach", strut_radius=0.5)
    assert components(out).count == 1
    assert pieces[0].distance_mm == pytest.approx(np.linalg.norm(big2[0]) - 6.0 - 3.2, abs=0.3)


def test_floating_kernels_match_numpy():
    """The gap search's grouping (a counting sort by body is the stable argsort) and boxes."""
    from sdfjoint.solid import _floating_kernels as fk

    rng = np.random.default_rng(7)
    body = rng.choice(5, 20000, p=[0.7, 0.1, 0.1, 0.1, 0.0]).astype(np.int64)
    pts = rng.normal(size=(len(body), 3)) * 10
    vals = rng.random(len(body))
    from sdfjoint.mesh._winding_kernels import csr_from_keys

    cuts, order = csr_from_keys(body, np.arange(len(body), dtype=np.int64), 5)
    assert np.array_equal(order, np.argsort(body, kind="stable"))
    assert np.array_equal(cuts, np.searchsorted(body[order], np.arange(6)))
    gp, gv = np.empty_like(pts), np.empty_like(vals)
    lo, hi = np.empty((5, 3)), np.empty((5, 3))
    fk.gather_boxes(pts, vals, order, cuts, gp, gv, lo, hi)
    assert np.array_equal(gp, pts[order]) and np.array_equal(gv, vals[order])
    for i in range(4):
        assert np.array_equal(lo[i], gp[cuts[i]:cuts[i + 1]].min(axis=0))
        assert np.array_equal(hi[i], gp[cuts[i]:cuts[i + 1]].max(axis=0))
    assert np.all(np.isinf(lo[4])) and cuts[4] == cuts[5]  # an empty body


def test_auto_fuses_near_drops_specks_keeps_loose_parts():
    near = (np.array([0.0, -7.0, 0.0]), 0.8)  # gap 0.2 mm below the big ball: fused
    # SMALL: gap 2 mm, 33.5 mm³ (kept); TINY: gap 2.5 mm, 4.2 mm³ (dropped)
    g, p = _grid(BIG, SMALL, TINY, near)
    assert components(g).count == 4
    v_min = 10.0  # mm³: between TINY's and SMALL's volume
    out, pieces = handle_floating(g, mode="auto", strut_radius=1.5, fuse_gap=0.3, min_volume=v_min)
    by_ball = {}
    for q in pieces:
        for name, ball in (("small", SMALL), ("tiny", TINY), ("near", near)):
            if np.linalg.norm(q.centre - ball[0]) < ball[1]:
                by_ball[name] = q
    assert by_ball["near"].action == "fused" and by_ball["near"].attached_to == 0
    assert by_ball["tiny"].action == "dropped" and "too small" in by_ball["tiny"].reason
    assert by_ball["small"].action == "kept" and by_ball["small"].reason
    comps = components(out)
    assert comps.count == 2  # the main body with its fused eye, and the loose SMALL part
    d = _dense(out, p)
    assert (d[_ball(p, TINY) < 0] >= 0).all()  # the speck is gone
    assert (d[_ball(p, near) < -VOXEL] < 0).all()  # the eye stays
    assert comps.body_of_points(np.array([near[0]]))[0] == comps.body_of_points(np.array([BIG[0]]))[0]
    # the fusing strut is no wider than a ball of the piece's own volume
    strut_mid = by_ball["near"].strut.mean(axis=0)
    off = strut_mid + np.array([1.5, 0.0, 0.0])  # inside a 1.5 mm strut, outside a 0.8 mm one
    assert out.sample(off[None])[0] > 0


def test_auto_needs_a_fuse_gap(three):
    g, _ = three
    with pytest.raises(SettingsError):
        handle_floating(g, mode="auto", strut_radius=1.0)


def test_min_printable_volume_is_a_ball_of_cross_section_a_min():
    from sdfjoint.solid.floating import min_printable_volume

    r = math.sqrt(10.0 / math.pi)
    assert min_printable_volume(10.0, 0.3) == pytest.approx(4 / 3 * math.pi * r ** 3)
    assert min_printable_volume(0.0, 0.3) == pytest.approx(4 / 3 * math.pi * 0.3 ** 3)


def test_gap_is_the_least_surface_distance_either_way_round():
    """The gap search looks the smaller body up in the larger's tree: the same gap whichever is the piece."""
    from sdfjoint.solid.floating import _Body, _gap, _surface_voxels

    g, _ = _grid(BIG, SMALL)
    comps = components(g)
    P, V, Bd = _surface_voxels(g, comps)
    bodies = [_Body(P[Bd == b], V[Bd == b], P[Bd == b].min(axis=0), P[Bd == b].max(axis=0)) for b in (0, 1)]
    g01, a01, b01 = _gap(bodies[1], bodies[0])
    g10, a10, b10 = _gap(bodies[0], bodies[1])
    assert g01 == pytest.approx(2.0, abs=VOXEL) and g01 == pytest.approx(g10, abs=1e-12)
    assert np.linalg.norm(a01 - SMALL[0]) < SMALL[1] + VOXEL  # the first point lies on the piece asked about
    assert np.linalg.norm(b01 - BIG[0]) < BIG[1] + VOXEL
    assert np.linalg.norm(a10 - BIG[0]) < BIG[1] + VOXEL
