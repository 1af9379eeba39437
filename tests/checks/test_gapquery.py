"""The gap check between print parts (verify.min_gaps_labelled, _gap_kernels) against brute force."""

import numpy as np
import pytest
from skimage.measure import marching_cubes

from sdfjoint.checks import _gap_kernels as _gk
from sdfjoint.mesh.query import MeshQuery
from sdfjoint.mesh.extract import PrintMesh
from sdfjoint.checks.parts import min_gaps_labelled


def _seg_d2(p, a, b):
    """Squared distance from points p (n, 1, 3) to segments a-b (m, 3), (n, m)."""
    ab = b - a
    t = np.einsum("nmk,mk->nm", p - a, ab) / np.maximum(np.einsum("mk,mk->m", ab, ab), 1e-300)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * ab
    return ((p - q) ** 2).sum(axis=-1)


def brute_distance(P, T):
    """Exact distance from every point P (n, 3) to every triangle T (m, 3, 3): (n, m), plain numpy."""
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    p = P[:, None, :]
    nrm = np.cross(b - a, c - a)
    nn = np.einsum("mk,mk->m", nrm, nrm)
    inside = np.ones((len(P), len(T)), dtype=bool)
    for u, w in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("nmk,mk->nm", np.cross(w - u, p - u), nrm) >= 0.0
    inside &= nn > 0
    plane = np.einsum("nmk,mk->nm", p - a, nrm) ** 2 / np.maximum(nn, 1e-300)
    edges = np.minimum(np.minimum(_seg_d2(p, a, b), _seg_d2(p, b, c)), _seg_d2(p, c, a))
    return np.sqrt(np.where(inside, np.minimum(plane, edges), edges))


def _box_gap(lo, pts, hi=None):
    """Distance from points (or boxes lo..hi) to the bounding box of ``pts``."""
    hi = lo if hi is None else hi
    blo, bhi = pts.min(axis=0), pts.max(axis=0)
    return np.linalg.norm(np.maximum(np.maximum(blo - hi, lo - bhi), 0.0), axis=1)


def serial_vertex_part(F, face_part, nv):
    vp = np.full(nv, -1, dtype=np.int64)
    for q in range(len(F)):  # the last face of a vertex names its part
        vp[F[q]] = face_part[q]
    return vp


def reference_gaps(V, F, face_part, part_ids, within, exact=False):
    """Every pair's gap: vertices of the smaller part (fewer faces, then id) to the larger's triangles."""
    vp = serial_vertex_part(F, face_part, len(V))
    nf = np.bincount(face_part[face_part >= 0], minlength=max(part_ids) + 1)
    pairs = {}
    for a in part_ids:
        for b in part_ids:
            if not (nf[b], b) > (nf[a], a):
                continue
            P = V[vp == a]
            Fb = F[face_part == b]
            # only what lies within ``within`` of the other's box can be within ``within``
            P = P[_box_gap(P, V[Fb].reshape(-1, 3)) <= within] if len(Fb) else P[:0]
            Fb = Fb[_box_gap(V[Fb].min(axis=1), P, V[Fb].max(axis=1)) <= within] if len(P) else Fb[:0]
            if not len(P) or not len(Fb):
                continue
            if exact:  # the same exact point-triangle distance, no pruning
                d = MeshQuery(V, Fb).closest(P)[0]
            else:
                d = np.concatenate([brute_distance(P[i:i + 256], V[Fb]).min(axis=1)
                                    for i in range(0, len(P), 256)])
            m = float(d.min())
            if m <= within:
                pairs[(min(a, b), max(a, b))] = m
    return pairs


def check(V, F, face_part, part_ids, within, cell, exact=False, tol=1e-9):
    mesh = PrintMesh(V, F)
    got = {}
    best, pair = min_gaps_labelled(mesh, np.asarray(face_part), part_ids, within=within, cell=cell,
                                   pair_gaps=got)
    ref = reference_gaps(mesh.vertices, mesh.faces, np.asarray(face_part), part_ids, within, exact=exact)
    assert set(got) == set(ref)
    for k in ref:
        if exact:
            assert got[k] == ref[k], k
        else:
            assert got[k] == pytest.approx(ref[k], abs=tol), k
    if ref:
        k = min(ref, key=ref.get)
        assert pair == k and best == got[k]
    else:
        assert best == np.inf and pair is None
    return got


def sphere_mc(center, radius, voxel, lo, hi):
    """Marching cubes surface of a ball (vertices on lattice edges, as the print's)."""
    ax = [np.arange(lo[d], hi[d] + voxel / 2, voxel) for d in range(3)]
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    f = np.sqrt((X - center[0]) ** 2 + (Y - center[1]) ** 2 + (Z - center[2]) ** 2) - radius
    v, faces, _, _ = marching_cubes(f, 0.0, spacing=(voxel,) * 3)
    return v + np.asarray(lo), faces


def mc_parts(specs, voxel):
    """One mesh of several marching-cubes balls, a part each: (V, F, face_part)."""
    vs, fs, parts, off = [], [], [], 0
    for i, (c, r) in enumerate(specs):
        lo = np.asarray(c) - r - 2 * voxel
        hi = np.asarray(c) + r + 2 * voxel
        v, f = sphere_mc(c, r, voxel, lo, hi)
        vs.append(v)
        fs.append(f + off)
        parts.append(np.full(len(f), i))
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(parts)


def test_brute_distance_matches_the_exact_kernel():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(50, 3))
    T = rng.normal(size=(40, 3, 3))
    d = brute_distance(P, T)
    q = MeshQuery(T.reshape(-1, 3), np.arange(120).reshape(40, 3))
    assert np.allclose(d.min(axis=1), q.distance(P), atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_mc_balls_every_pair_gap_is_the_exact_vertex_triangle_minimum(seed):
    rng = np.random.default_rng(seed)
    voxel = 0.1
    r = 1.0
    gap = 0.3 + 0.1 * rng.random(3)
    # three balls in a row and a fourth beside them, with gaps of a few voxels
    specs = [((0.0, 0.0, 0.0), r), ((2 * r + gap[0], 0.0, 0.0), r),
             ((3.8 * r + gap[0] + gap[1], 0.1, 0.0), 0.8 * r), ((0.0, 1.9 * r + gap[2], 0.05), 0.9 * r)]
    V, F, fp = mc_parts(specs, voxel)
    V = V + rng.normal(scale=1e-3, size=V.shape)  # off the lattice a little: no ties
    within = 0.3 + 2 * voxel
    got = check(V, F, fp, [0, 1, 2, 3], within, cell=8 * voxel)
    assert {(0, 1), (1, 2), (0, 3)} <= set(got)
    check(V, F, fp, [0, 1, 2, 3], within, cell=8 * voxel, exact=True)


def test_mc_balls_with_a_coarse_cell_and_an_unmeasured_part():
    V, F, fp = mc_parts([((0, 0, 0), 1.0), ((2.35, 0, 0), 1.0), ((0, 2.4, 0), 1.0)], 0.1)
    check(V, F, fp, [0, 1, 2], 0.6, cell=0.6, exact=True)
    check(V, F, fp, [0, 2], 0.6, cell=1.5, exact=True)  # part 1 is not measured at all


def test_random_triangle_soups_with_many_parts():
    rng = np.random.default_rng(5)
    n = 600
    V = rng.random((3 * n, 3)) * 6.0
    V[1::3] = V[0::3] + rng.normal(scale=0.15, size=(n, 3))
    V[2::3] = V[0::3] + rng.normal(scale=0.15, size=(n, 3))
    F = np.arange(3 * n).reshape(n, 3)
    fp = rng.integers(0, 5, size=n)
    check(V, F, fp, [0, 1, 2, 3, 4], 0.25, cell=0.3)
    check(V, F, fp, [0, 1, 2, 3, 4], 0.25, cell=0.3, exact=True)
    check(V, F, fp, [1, 3], 0.5, cell=0.7, exact=True)


def test_more_than_63_parts_are_measured_in_groups():
    rng = np.random.default_rng(7)
    n = 140
    V = rng.random((3 * n, 3)) * 4.0
    V[1::3] = V[0::3] + rng.normal(scale=0.2, size=(n, 3))
    V[2::3] = V[0::3] + rng.normal(scale=0.2, size=(n, 3))
    F = np.arange(3 * n).reshape(n, 3)
    fp = np.arange(n) % 70
    check(V, F, fp, list(range(70)), 0.3, cell=0.4, exact=True)


def test_a_vertex_exactly_at_the_bound_counts_and_one_beyond_does_not():
    # part 0: a square of two faces at z = 0; part 1: one triangle whose corners are 0.5 above it
    sq = np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0]], dtype=float)
    for z, counted in ((0.5, True), (np.nextafter(0.5, 1.0), False)):
        tri = np.array([[1, 1, z], [2, 1, z], [1, 2, z]], dtype=float)
        V = np.vstack([sq, tri])
        F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
        fp = np.array([0, 0, 1])
        got = {}
        best, pair = min_gaps_labelled(PrintMesh(V, F), fp, [0, 1], within=0.5, cell=0.5, pair_gaps=got)
        if counted:
            assert best == 0.5 and pair == (0, 1) and got == {(0, 1): 0.5}
        else:
            assert best == np.inf and pair is None and got == {}


def test_nothing_to_measure():
    V, F, fp = mc_parts([((0, 0, 0), 1.0), ((5, 0, 0), 1.0)], 0.2)
    mesh = PrintMesh(V, F)
    got = {}
    assert min_gaps_labelled(mesh, fp, [0, 1], within=0.5, cell=1.6, pair_gaps=got) == (np.inf, None)
    assert got == {}
    assert min_gaps_labelled(mesh, fp, [0], within=0.5, cell=1.6) == (np.inf, None)
    assert min_gaps_labelled(mesh, fp, [0, 7], within=0.5, cell=1.6) == (np.inf, None)  # no part 7
    empty = PrintMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    assert min_gaps_labelled(empty, np.zeros(0, dtype=np.int64), [0, 1], within=0.5, cell=1.6) == (np.inf, None)


def test_parts_sharing_a_vertex_follow_the_serial_rule():
    # two fans meeting at one vertex: its part is its last face's
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0.3], [0, -1, 0.3], [0.5, 0.5, 0.2]], dtype=float)
    F = np.array([[0, 1, 2], [0, 3, 4], [1, 5, 2]])
    fp = np.array([0, 1, 0])
    check(V, F, fp, [0, 1], 0.6, cell=0.6, exact=True)
    vp = np.full(len(V), -1, dtype=np.int32)
    _gk.vertex_part_and_edge(V, F, fp, vp, 2)
    want = np.ones((2, 2, 2), dtype=np.int64)
    out = np.empty(len(F), dtype=np.bool_)
    bit_of = np.array([1, 2, 0], dtype=np.int64)
    assert _gk.faces_wanted(V, F, fp, vp, bit_of, np.zeros(3) - 1, 1.0, want, out) > 0


def test_kernels_match_numpy():
    rng = np.random.default_rng(3)
    V = rng.normal(size=(50000, 3)) * 10
    F = rng.integers(0, 50000, size=(200000, 3)).astype(np.int32)  # several chunks
    fp = rng.integers(-1, 4, size=200000)
    vp = np.full(len(V), -1, dtype=np.int32)
    emax, counts = _gk.vertex_part_and_edge(V, F, fp, vp, 3)
    e = np.linalg.norm(V[F] - V[np.roll(F, -1, axis=1)], axis=2).max()
    assert emax == pytest.approx(e, rel=1e-12)
    assert np.array_equal(_gk.bounds(V), np.stack([V.min(axis=0), V.max(axis=0)]))
    assert np.array_equal(counts, np.bincount(fp[(fp >= 0) & (fp < 3)], minlength=3))
    m = rng.integers(0, 2, size=(7, 5, 6)) << rng.integers(0, 5, size=(7, 5, 6))
    d = _gk.dilate_masks(m, 2)
    ref = np.zeros_like(m)
    for i in range(7):
        for j in range(5):
            for k in range(6):
                ref[i, j, k] = np.bitwise_or.reduce(m[max(i - 2, 0):i + 3, max(j - 2, 0):j + 3,
                                                      max(k - 2, 0):k + 3], axis=None)
    assert np.array_equal(d, ref)
    # the parallel masks, once no vertex misses its bit, are the serial ones
    bit_of = np.array([1, 2, 4, 8, 0], dtype=np.int64)
    bigger = np.array([14, 12, 8, 0, 0], dtype=np.int64)
    vps = serial_vertex_part(F, fp, len(V)).astype(np.int32)
    lo = V.min(axis=0) - 1
    m1 = np.zeros((30, 30, 30), dtype=np.int64)
    m2 = np.zeros_like(m1)
    _gk.part_cell_masks_racy(V, vps, bit_of, lo, 0.5, m1)
    _gk.part_cell_masks(V, vps, bit_of, lo, 0.5, m2)
    cand = np.empty(len(V), dtype=np.int64)
    if _gk.gap_candidates(V, vps, bit_of, bigger, lo, 0.5, m1, m1, cand):  # a lost concurrent update
        assert not np.array_equal(m1, m2)
        _gk.part_cell_masks(V, vps, bit_of, lo, 0.5, m1)
    assert np.array_equal(m1, m2)
    assert _gk.gap_candidates(V, vps, bit_of, bigger, lo, 0.5, m1, m1, cand) == 0


def _sheet(n, z, rng, h):
    """An n x n heightfield of triangles at height z (plus noise of size h), spacing 0.1 mm."""
    x, y = np.meshgrid(np.arange(n) * 0.1, np.arange(n) * 0.1, indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), z + h * rng.random(n * n)], axis=1)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    F = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    return V, F


def test_large_facing_sheets_sampled_bound_then_full_search():
    # > 4096 candidate vertices: a sample bounds each pair first, then every vertex is searched
    rng = np.random.default_rng(11)
    V0, F0 = _sheet(90, 0.0, rng, 0.05)
    V1, F1 = _sheet(80, 0.35, rng, 0.05)
    V2, F2 = _sheet(70, 0.75, rng, 0.05)
    V = np.vstack([V0, V1, V2])
    F = np.vstack([F0, F1 + len(V0), F2 + len(V0) + len(V1)])
    fp = np.repeat([0, 1, 2], [len(F0), len(F1), len(F2)])
    got = check(V, F, fp, [0, 1, 2], 0.5, cell=0.8, exact=True)
    assert set(got) == {(0, 1), (1, 2)}  # sheets 0 and 2 are 0.7 mm apart
    # a vertex exactly as far as the sampled bound but of lower index wins the pair
    V[:, 2] = np.round(V[:, 2], 2)  # many exact ties
    check(V, F, fp, [0, 1, 2], 0.5, cell=0.8, exact=True)


@pytest.mark.parametrize("within,cell", [(np.inf, 1.0), (-0.1, 1.0), (0.5, 0.0), (np.nan, 1.0)])
def test_bad_bounds_raise(within, cell):
    V, F, fp = mc_parts([((0, 0, 0), 1.0), ((2.3, 0, 0), 1.0)], 0.25)
    with pytest.raises(ValueError, match="within must be"):
        min_gaps_labelled(PrintMesh(V, F), fp, [0, 1], within=within, cell=cell)
