"""Fabrication grid (§3.1): sign by six-ray winding number, distance in the band,
memory that grows with the surface; exact mesh distance queries (MeshQuery)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sdfjoint.mesh.query import MeshQuery
from sdfjoint.errors import SettingsError
from sdfjoint.mesh.winding import clean_triangles, winding_numbers
from sdfjoint.solid.fabrication import build_fabrication_grid

VOX = 0.25


# --------------------------------------------------------------------------- #
# analytic shapes
# --------------------------------------------------------------------------- #
def sdf_sphere(p, r, c=(0.0, 0.0, 0.0)):
    return np.linalg.norm(p - np.asarray(c), axis=1) - r


def sdf_capsule(p, half, r):
    q = p.copy()
    q[:, 2] -= np.clip(q[:, 2], -half, half)
    return np.linalg.norm(q, axis=1) - r


def sdf_torus(p, big, small):
    q = np.stack([np.hypot(p[:, 0], p[:, 1]) - big, p[:, 2]], axis=1)
    return np.linalg.norm(q, axis=1) - small


SHAPES = {
    "sphere": (lambda: trimesh.creation.icosphere(subdivisions=4, radius=7.0),
               lambda p: sdf_sphere(p, 7.0)),
    "capsule": (lambda: trimesh.creation.capsule(height=10.0, radius=3.0, count=[48, 48]),
                lambda p: sdf_capsule(p, 5.0, 3.0)),
    "torus": (lambda: trimesh.creation.torus(8.0, 3.0, major_sections=96, minor_sections=48),
              lambda p: sdf_torus(p, 8.0, 3.0)),
}
HOLE_RADIUS = 1.0
SHIFT = np.array([3.1, 1.7, 2.3])  # second, overlapping copy for the union cases


def _mesh_deviation(v, f, sdf):
    """How far the polygon mesh strays from the analytic surface (vertices,
    edge midpoints, centroids)."""
    t = v[f]
    pts = np.concatenate([v, t.mean(axis=1), (t[:, 0] + t[:, 1]) / 2,
                          (t[:, 1] + t[:, 2]) / 2, (t[:, 2] + t[:, 0]) / 2])
    return float(np.abs(sdf(pts)).max())


def _case(shape, variant):
    make, sdf = SHAPES[shape]
    m = make()
    v = np.asarray(m.vertices, dtype=np.float64)
    f = np.asarray(m.faces, dtype=np.int64)
    holes = np.zeros((0, 3))
    truth = sdf
    if variant == "holes":
        # two holes, of a few faces each, at generic places of the surface
        t = v[f]
        cen = t.mean(axis=1)
        area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        rng = np.random.default_rng(3)
        big = np.nonzero(area >= np.median(area))[0]       # not at a pole of the mesh
        picks = cen[rng.choice(big, 2, replace=False)]
        d = np.linalg.norm(cen[:, None, :] - picks[None], axis=2).min(axis=1)
        drop = d < HOLE_RADIUS
        assert 4 <= drop.sum() < 0.05 * len(f)
        holes = picks
        f = f[~drop]
    elif variant == "union":
        v = np.concatenate([v, v + SHIFT])
        f = np.concatenate([f, f + len(m.vertices)])
        truth = lambda p: np.minimum(sdf(p), sdf(p - SHIFT))  # noqa: E731
    dev = _mesh_deviation(np.asarray(m.vertices), np.asarray(m.faces), sdf)
    return v, f, truth, dev, holes


def _exposed_distance(shape, pts):
    """Distance to the boundary of the union of the two copies (sampled)."""
    from scipy.spatial import cKDTree

    make, sdf = SHAPES[shape]
    s, _ = trimesh.sample.sample_surface(make(), 400_000, seed=1)
    s = np.concatenate([s[sdf(s - SHIFT) > 0], (s + SHIFT)[sdf(s + SHIFT) > 0]])
    return cKDTree(s).query(pts)[0]


_BUILT: dict = {}


def _built(shape, variant):
    key = (shape, variant)
    if key not in _BUILT:
        v, f, truth, dev, holes = _case(shape, variant)
        fg = build_fabrication_grid(v, f, voxel=VOX)
        _BUILT[key] = (fg, truth, dev, holes, v, f)
    return _BUILT[key]


def _all_voxels(g):
    vals = g.dense((0, 0, 0), g.shape).reshape(-1).astype(np.float64)
    ijk = np.indices(g.shape).reshape(3, -1).T
    return g.origin + g.voxel * ijk, vals


# --------------------------------------------------------------------------- #
# sign and distance against the analytic truth
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("variant", ["closed", "holes", "union"])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_sign_and_distance(shape, variant):
    fg, truth, dev, holes, _, _ = _built(shape, variant)
    g = fg.grid
    assert g.voxel == VOX and g.band == pytest.approx(3 * VOX)
    pts, vals = _all_voxels(g)
    an = truth(pts)
    # sign everywhere (bricks and tiles) away from the polygonisation error;
    # right at a hole (closer than its radius) the winding number itself is
    # about 1/2 (half the directions escape through it), so the sign there is
    # a matter of chance rather than of truth
    sure = np.abs(an) > dev + 1e-6
    far = np.ones(len(pts), dtype=bool)
    if len(holes):
        dh = np.linalg.norm(pts[:, None, :] - holes[None], axis=2).min(axis=1)
        sure &= dh > HOLE_RADIUS + VOX
        far = dh > HOLE_RADIUS + g.band + 2 * VOX
    wrong = np.sign(vals[sure]) != np.sign(an[sure])
    assert not wrong.any(), f"{wrong.sum()} voxels of {sure.sum()} with the wrong sign"
    # tiles: every unallocated brick has the analytic sign of its voxels
    tiles = np.argwhere(g.index < 0)
    centre = g.origin + g.voxel * (tiles * 8 + 3.5)
    assert (np.sign(truth(centre)) == g.tile[tuple(tiles.T)]).all()
    # distance within one voxel in the narrow band (away from the holes)
    band = (np.abs(an) < g.band - VOX) & far
    ref = an[band]
    if variant == "union":
        # min(sdf_a, sdf_b) only bounds the distance inside, near the crease:
        # compare with the distance to the exposed surface, densely sampled
        ref = np.sign(ref) * np.minimum(_exposed_distance(shape, pts[band]), g.band)
    err = np.abs(vals[band] - ref)
    assert band.sum() > 1000
    assert err.max() <= VOX, f"max distance error {err.max():.3f} mm"
    # values are clamped to the band
    assert np.abs(vals).max() <= g.band * (1 + 1e-6)


def test_union_drops_buried_faces_only():
    fg, *_ = _built("sphere", "union")
    assert fg.n_faces_clean == 2 * 5120
    assert 0.5 * fg.n_faces_clean < fg.n_faces_used < 0.95 * fg.n_faces_clean
    fg1, *_ = _built("sphere", "closed")
    assert fg1.n_faces_used == fg1.n_faces_clean == 5120


def test_soup_and_duplicates_give_the_same_grid():
    fg, _, _, _, v, f = _built("sphere", "closed")
    soup_v = v[f].reshape(-1, 3)                     # unwelded triangle soup
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    soup_f = np.concatenate([soup_f, soup_f[::7]])   # plus duplicated faces
    fg2 = build_fabrication_grid(soup_v, soup_f, voxel=VOX)
    assert fg2.n_faces_input == len(soup_f) and fg2.n_faces_clean == len(f)
    assert np.array_equal(fg2.grid.index, fg.grid.index)
    assert np.array_equal(fg2.grid.tile, fg.grid.tile)
    assert np.array_equal(fg2.grid.bricks, fg.grid.bricks)


def test_clean_triangles_drops_degenerate_and_nonfinite():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [np.nan, 0, 0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4], [1, 2, 0], [0, 2, 1], [0, 0, 2]])
    v2, f2 = clean_triangles(v, f)
    # kept: (0,1,2) once (its rotation is a duplicate) and the reversed copy
    assert len(f2) == 2


# --------------------------------------------------------------------------- #
# memory
# --------------------------------------------------------------------------- #
def test_bricks_grow_with_area_not_volume():
    counts = []
    for r in (6.0, 12.0):
        m = trimesh.creation.icosphere(subdivisions=4, radius=r)
        fg = build_fabrication_grid(m.vertices, m.faces, voxel=VOX)
        counts.append(fg.n_bricks)
        assert fg.nbytes == fg.grid.nbytes
        assert fg.estimated_bytes >= fg.nbytes
    ratio = counts[1] / counts[0]
    assert 3.3 < ratio < 4.7, ratio


def test_max_bytes_guard():
    m = trimesh.creation.icosphere(subdivisions=3, radius=6.0)
    with pytest.raises(SettingsError, match=r"would need .* GB at voxel 0\.25 mm.*coarser --voxel"):
        build_fabrication_grid(m.vertices, m.faces, voxel=VOX, max_bytes=200_000)
    with pytest.raises(SettingsError):
        build_fabrication_grid(m.vertices, m.faces, voxel=0.0)
    with pytest.raises(SettingsError):
        build_fabrication_grid(m.vertices, m.faces, voxel=VOX, band_voxels=0.5)


def test_progress_is_reported():
    m = trimesh.creation.icosphere(subdivisions=2, radius=3.0)
    seen = []
    build_fabrication_grid(m.vertices, m.faces, voxel=VOX, progress=lambda s, x: seen.append((s, x)))
    stages = [s for s, _ in seen]
    for s in ("mark", "distance", "sign"):
        assert s in stages
    assert all(0.0 <= x <= 1.0 for _, x in seen)


# --------------------------------------------------------------------------- #
# winding numbers at arbitrary points
# --------------------------------------------------------------------------- #
def test_winding_numbers():
    m = trimesh.creation.icosphere(subdivisions=3, radius=5.0)
    rng = np.random.default_rng(0)
    p = rng.uniform(-8, 8, (4000, 3))
    an = sdf_sphere(p, 5.0)
    p, an = p[np.abs(an) > 0.05], an[np.abs(an) > 0.05]
    w = winding_numbers(m.vertices, m.faces, p)
    assert np.array_equal(w, np.where(an < 0, 1.0, 0.0))
    # two overlapping copies: 2 in the overlap, 1 in one only
    v2 = np.concatenate([m.vertices, m.vertices + [4.0, 0, 0]])
    f2 = np.concatenate([m.faces, m.faces + len(m.vertices)])
    w2 = winding_numbers(v2, f2, np.array([[2.0, 0, 0], [-3.0, 0, 0], [7.0, 0, 0], [12.0, 0, 0]]))
    assert np.array_equal(w2, [2.0, 1.0, 1.0, 0.0])
    # with a hole: still inside (> 0.5) inside, outside (< 0.5) outside
    cen = m.vertices[m.faces].mean(axis=1)
    keep = np.linalg.norm(cen - cen[0], axis=1) > 1.0
    w3 = winding_numbers(m.vertices, m.faces[keep], p)
    assert np.array_equal(w3 > 0.5, an < 0)


# --------------------------------------------------------------------------- #
# MeshQuery
# --------------------------------------------------------------------------- #
def _brute_distance(p, tri):
    """Exact point-triangle distances by plane projection + edge segments (numpy)."""
    a, b, c = tri[:, 0][None], tri[:, 1][None], tri[:, 2][None]
    x = p[:, None, :]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=2, keepdims=True)
    nu = n / np.where(nn > 0, nn, 1)
    h = np.einsum("pfk,pfk->pf", x - a, nu)
    q = x - h[..., None] * nu
    inside = np.ones(h.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("pfk,pfk->pf", np.cross(v - u, q - u), nu) >= 0
    best = np.where(inside & (nn[..., 0] > 0), np.abs(h), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        d = v - u
        dd = np.maximum(np.einsum("pfk,pfk->pf", d, d), 1e-300)
        t = np.clip(np.einsum("pfk,pfk->pf", x - u, d) / dd, 0, 1)
        best = np.minimum(best, np.linalg.norm(x - (u + t[..., None] * d), axis=2))
    return best


def test_meshquery_matches_brute_force():
    rng = np.random.default_rng(7)
    m = trimesh.creation.icosphere(subdivisions=2, radius=4.0)
    v = m.vertices + rng.normal(scale=0.3, size=m.vertices.shape)
    soup = rng.uniform(-6, 6, (60, 3, 3))                  # plus random stray triangles
    verts = np.concatenate([v, soup.reshape(-1, 3)])
    faces = np.concatenate([m.faces, len(v) + np.arange(180).reshape(-1, 3)])
    q = MeshQuery(verts, faces)
    p = rng.uniform(-9, 9, (1500, 3))
    p[:200] = verts[rng.choice(len(verts), 200)]           # on vertices too
    tri = verts[faces]
    alld = _brute_distance(p, tri)
    ref = alld.min(axis=1)
    d, cp, fi = q.closest(p)
    assert np.allclose(d, ref, atol=1e-9)
    assert np.allclose(q.distance(p), ref, atol=1e-9)
    assert np.allclose(np.linalg.norm(cp - p, axis=1), d, atol=1e-9)
    assert np.allclose(alld[np.arange(len(p)), fi], d, atol=1e-9)
    # bounded search
    d2, _, f2 = q.closest(p, max_distance=0.5)
    near = ref < 0.5 - 1e-9
    assert np.allclose(d2[near], ref[near]) and (f2[ref > 0.5 + 1e-9] == -1).all()


def test_meshquery_distance_to_a_large_sphere():
    """Distances of 100k points to an 82k-triangle sphere (its time: benchmarks/bench_meshquery.py)."""
    m = trimesh.creation.icosphere(subdivisions=6, radius=75.0)  # 82k triangles
    q = MeshQuery(m.vertices, m.faces)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(100_000, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    p = dirs * (75.0 + rng.uniform(-10, 10, len(dirs)))[:, None]
    d = q.distance(p)
    assert np.abs(d - np.abs(np.linalg.norm(p, axis=1) - 75.0)).max() < 0.02


def _disc(centre, normal, radius, n=24):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [0.3, 0.5, 0.8])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.asarray(centre) + radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
    v = np.concatenate([[centre], rim])
    f = np.stack([np.zeros(n, int), 1 + np.arange(n), 1 + (np.arange(n) + 1) % n], axis=1)
    return v, f


def test_open_sheets_inside_and_outside_do_not_change_the_solid():
    """An open disc buried in a sphere (w = 1/2 in front of it) and a card
    outside it (w = 1/2 behind it) leave the sphere as it is."""
    m = trimesh.creation.icosphere(subdivisions=4, radius=7.0)
    parts = [(m.vertices, m.faces), _disc([0.3, -0.2, 0.4], [0.5, 0.6, 0.62], 4.0),
             _disc([9.5, 1.0, -0.5], [0.7, -0.5, 0.5], 2.0)]
    v = np.concatenate([p[0] for p in parts])
    offs = np.cumsum([0] + [len(p[0]) for p in parts])
    f = np.concatenate([p[1] + o for p, o in zip(parts, offs)])
    fg = build_fabrication_grid(v, f, voxel=VOX)
    assert fg.n_faces_used == len(m.faces)   # neither disc bounds the solid
    ref, *_ = _built("sphere", "closed")
    pts, vals = _all_voxels(fg.grid)
    an = sdf_sphere(pts, 7.0)
    sure = np.abs(an) > 0.01
    assert (np.sign(vals[sure]) == np.sign(an[sure])).all()
    band = np.abs(an) < fg.grid.band - VOX
    assert np.abs(vals[band] - an[band]).max() <= VOX


def test_bad_input_raises():
    from sdfjoint.errors import InputError

    with pytest.raises(InputError, match="faces must be"):
        build_fabrication_grid(np.zeros((3, 3)), np.zeros((2, 4), int), voxel=VOX)
    with pytest.raises(InputError, match="out of range"):
        build_fabrication_grid(np.eye(3), [[0, 1, 3]], voxel=VOX)
    with pytest.raises(InputError, match="no usable"):
        build_fabrication_grid([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], voxel=VOX)


def test_lone_open_triangle_is_no_solid():
    fg = build_fabrication_grid([[0, 0, 0], [5, 0, 0], [0, 5, 1]], [[0, 1, 2]], voxel=VOX)
    assert fg.n_faces_used == 0 and fg.n_bricks == 0
    assert (fg.grid.tile == 1).all()


# --------------------------------------------------------------------------- #
# binned rays: the bins and the pieces' candidate lists miss no covering triangle
# --------------------------------------------------------------------------- #
def _overlapping_soup():
    """Three overlapping, randomly turned boxes and a sphere (voxel units)."""
    rng = np.random.default_rng(3)
    parts = [trimesh.creation.icosphere(subdivisions=2, radius=9.0)]
    for _ in range(3):
        b = trimesh.creation.box(extents=rng.uniform(6.0, 20.0, 3))
        b.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
        b.apply_translation(rng.uniform(-6.0, 6.0, 3))
        parts.append(b)
    m = trimesh.util.concatenate(parts)
    tv = np.ascontiguousarray(m.vertices[m.faces] + 40.0)
    return tv, np.array([81, 81, 81])


def test_binned_totals_match_one_bin_holding_every_triangle():
    from sdfjoint.mesh import _winding_kernels as fk
    from sdfjoint.mesh.winding import _Bins, _bin_size

    tv, nvox = _overlapping_soup()
    rng = np.random.default_rng(4)
    # points on the triangles (where the classification probes) and anywhere
    f = rng.integers(0, len(tv), 4000)
    a, b = rng.random((2, len(f)))
    s = np.sqrt(a)
    on = tv[f, 0] * (1 - s)[:, None] + tv[f, 1] * (s * (1 - b))[:, None] + tv[f, 2] * (s * b)[:, None]
    pts = np.ascontiguousarray(np.concatenate([on, rng.uniform(20.0, 60.0, (4000, 3))]))
    ref = np.empty(len(pts), dtype=np.int64)
    fk.point_totals(pts, tv, *_Bins(tv, nvox, 1e4).args(), ref)  # one bin per axis plane
    for h in (_bin_size(tv, nvox), 1.0, 0.37):
        got = np.empty(len(pts), dtype=np.int64)
        bins = _Bins(tv, nvox, h)
        fk.point_totals(pts, tv, *bins.args(), got)
        assert np.array_equal(got, ref)
        # the bins list a triangle only where its projection can reach: far fewer
        # entries than its bounding box's bins
        if h < 1.5:
            assert sum(len(t) for t in bins.tri) < 0.8 * sum(
                ((np.floor(tv[:, :, [(x + 1) % 3, (x + 2) % 3]].max(1) / h)
                  - np.floor(tv[:, :, [(x + 1) % 3, (x + 2) % 3]].min(1) / h) + 1).prod(1).sum())
                for x in range(3))


def test_piece_candidate_lists_give_the_binned_answer():
    from sdfjoint.mesh.winding import _Bins, _bin_size
    from sdfjoint.solid import _classify_kernels as fk
    from sdfjoint.solid.fabrication import _split4

    tv, nvox = _overlapping_soup()
    bins = _Bins(tv, nvox, _bin_size(tv, nvox))
    pieces = tv
    for _ in range(3):
        pieces = _split4(pieces)
    pieces = np.ascontiguousarray(pieces)
    cls = np.empty(len(pieces), dtype=np.int8)
    fk.classify(pieces, tv, 1e-5, *bins.args(), cls)
    assert (cls == 1).sum() > 50  # the pieces along the creases are mixed
    bound = np.empty(len(pieces), dtype=np.int64)
    fk.candidate_bounds(pieces, cls, bins.h, bins.nbs, bins.off[0], bins.off[1], bins.off[2], bound)
    start = np.concatenate([[0], np.cumsum(bound)[:-1]])
    lst = np.empty(int(bound.sum()), dtype=np.int32)
    aoff = np.empty((len(pieces), 4), dtype=np.int64)
    fk.candidate_lists(pieces, cls, tv, *bins.args(), start, lst, aoff)
    rng = np.random.default_rng(5)
    n_sep = [0, 0]
    for f in np.flatnonzero(cls == 1)[:300]:
        assert np.all(np.diff(aoff[f]) >= 0) and aoff[f, 3] - aoff[f, 0] <= bound[f]
        nrm = np.cross(pieces[f, 1] - pieces[f, 0], pieces[f, 2] - pieces[f, 0])
        nrm *= 1e-5 / np.linalg.norm(nrm)
        for _ in range(10):
            a, b = rng.random(2)
            s = np.sqrt(a)
            p = pieces[f, 0] * (1 - s) + pieces[f, 1] * s * (1 - b) + pieces[f, 2] * s * b
            want = fk._separates(*p, *nrm, tv, *bins.args())
            got = fk._separates_listed(*p, *nrm, tv, bins.h, bins.nbs, lst, aoff[f])
            assert got == want
            n_sep[int(want)] += 1
    assert min(n_sep) > 100  # both answers occur on mixed pieces
