"""The print's edge and vertex defects (verify.mesh_defects) against the per-face kernels and numpy."""

import numpy as np
import pytest
from skimage.measure import marching_cubes

from sdfjoint.checks import _audit_kernels as _ak
from sdfjoint.mesh import _topology_kernels as _fk
from sdfjoint.mesh.extract import PrintMesh
from sdfjoint.checks.parts import mesh_defects


def ball(voxel=0.25, r=1.0):
    ax = np.arange(-r - 2 * voxel, r + 2 * voxel + voxel / 2, voxel)
    X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
    v, f, _, _ = marching_cubes(np.sqrt(X**2 + Y**2 + Z**2) - r, 0.0)
    return v, f[:, ::-1].copy()  # outward


def per_face_reference(v, faces):
    """The per-face kernels (one face at a time over the serial vertex-face table)."""
    off, vf = _fk.vertex_faces_csr(faces, len(v))
    bf = np.zeros(len(faces), bool)
    bv = np.zeros(len(v), bool)
    _ak.face_edge_defects(faces, off, vf, bf)
    _ak.nonmanifold_vertices(faces, off, vf, bv)
    return bf, bv[faces].any(axis=1)


def numpy_bad_edges(faces):
    """Faces with a directed edge a -> b not matched by exactly one b -> a and no other a -> b."""
    e = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2).astype(np.int64)
    key = e[:, 0] * (faces.max() + 1) + e[:, 1]
    rkey = e[:, 1] * (faces.max() + 1) + e[:, 0]
    uk, cnt = np.unique(key, return_counts=True)
    count = dict(zip(uk.tolist(), cnt.tolist()))
    bad = np.array([count.get(r, 0) != 1 or count[k] != 1 for k, r in zip(key.tolist(), rkey.tolist())])
    return bad.reshape(-1, 3).any(axis=1)


def variants():
    rng = np.random.default_rng(0)
    v, f = ball()
    yield "closed", v, f
    yield "holes", v, np.delete(f, rng.choice(len(f), 10, replace=False), axis=0)
    g = f.copy()
    g[rng.choice(len(f), 7, replace=False)] = g[rng.choice(len(f), 7, replace=False)][:, ::-1]
    yield "flipped", v, g
    yield "duplicated", v, np.vstack([f, f[:5]])
    g = f.copy()
    g[3, 1] = g[3, 0]  # a face with a repeated corner
    g[40] = [g[40, 0], g[40, 0], g[40, 0]]
    yield "degenerate", v, g
    # two balls touching at one vertex: a pinch
    w = v - v[f[0, 0]]
    w2 = -w
    vv = np.vstack([w, w2])
    ff = np.vstack([f, f + len(w)])
    ff[ff == len(w) + f[0, 0]] = f[0, 0]
    yield "pinched", vv, ff
    yield "soup", rng.random((60, 3)), rng.integers(0, 60, size=(200, 3))


@pytest.mark.parametrize("name,v,f", list(variants()), ids=[x[0] for x in variants()])
def test_star_pass_equals_the_per_face_kernels(name, v, f):
    faces = np.ascontiguousarray(f, dtype=np.int32)
    bad, pinched = mesh_defects(PrintMesh(v, faces))
    rb, rp = per_face_reference(v, faces)
    assert np.array_equal(bad, rb) and np.array_equal(pinched, rp)
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    if ok.all():
        assert np.array_equal(bad, numpy_bad_edges(faces))
    if name == "closed":
        assert not bad.any() and not pinched.any()
    if name in ("holes", "flipped", "duplicated", "degenerate"):
        assert bad.any()
    if name == "pinched":
        assert not bad.any() and pinched.sum() > 0
        v0 = int(f[0, 0])
        assert np.array_equal(pinched, (faces == v0).any(axis=1))


def test_parallel_vertex_face_table_equals_the_serial_one():
    rng = np.random.default_rng(1)
    faces = rng.integers(0, 50000, size=(300000, 3)).astype(np.int32)
    off, vf = _ak.vertex_faces_csr(faces, 50007)
    o2, v2 = _fk.vertex_faces_csr(faces, 50007)
    assert np.array_equal(off, o2) and np.array_equal(vf, v2) and vf.dtype == v2.dtype
    # and the star pass over it, in many chunks, against the per-face kernels
    v = rng.random((50007, 3))
    bad, pinched = mesh_defects(PrintMesh(v, faces))
    rb, rp = per_face_reference(v, faces)
    assert np.array_equal(bad, rb) and np.array_equal(pinched, rp)


def test_per_part_counts_and_samples_match_numpy():
    rng = np.random.default_rng(2)
    m = 400000
    fp = rng.choice(7, size=m, p=[0.5, 0.3, 0.15, 0.0499, 0.0001, 0.0, 0.0])
    fp[rng.choice(m, 3)] = 6  # a part of three faces; part 5 has none
    bad = rng.random(m) < 0.01
    pin = rng.random(m) < 0.02
    nch = _ak.face_chunks(m)
    assert nch > 1
    st = _ak.part_face_stats(fp, bad, pin, 7, nch).sum(axis=0)
    assert np.array_equal(st[0], np.bincount(fp, minlength=7))
    assert np.array_equal(st[1], np.bincount(fp, weights=bad, minlength=7).astype(np.int64))
    assert np.array_equal(st[2], np.bincount(fp, weights=pin, minlength=7).astype(np.int64))
    counts = _ak.part_face_counts_chunked(fp, 7, nch)
    assert np.array_equal(counts.sum(axis=0), st[0])
    # evenly spaced faces of each part, as the stable argsort of the labels gives them
    order = np.argsort(fp, kind="stable")
    bounds = np.searchsorted(fp[order], np.arange(8))
    ranks = [np.linspace(0, n - 1, min(64, n)).astype(np.int64) for n in st[0].tolist()]
    off = np.zeros(8, dtype=np.int64)
    off[1:] = np.cumsum([len(r) for r in ranks])
    got = np.empty(off[-1], dtype=np.int64)
    _ak.pick_part_faces(fp, counts, off, np.concatenate(ranks), got)
    for k in range(7):
        faces = order[bounds[k]:bounds[k + 1]]
        ref = faces[ranks[k]] if len(faces) else faces
        assert np.array_equal(got[off[k]:off[k + 1]], ref), k


@pytest.mark.parametrize("nch", [1, 2, 3, 5])
def test_shells_over_face_ranges_equal_the_serial_count(nch):
    """vertex_shells: components of every face range joined at shared vertices = one union-find."""
    rng = np.random.default_rng(nch)
    v, f = ball()
    # balls shuffled into one mesh (faces interleaved so that every range holds pieces of each),
    # plus random triangles over a small vertex set (many shells, shared vertices, unused ones)
    parts, off = [], 0
    for _ in range(4):
        parts.append(f + off)
        off += len(v)
    faces = np.concatenate(parts)[rng.permutation(4 * len(f))].astype(np.int32)
    assert _ak.vertex_shells(faces, off, nch) == _fk.vertex_connected_shells(faces, off) == 4
    assert _ak.vertex_shells(faces, off + 10, nch) == 4  # unused vertices are no shell
    for _ in range(50):
        n = int(rng.integers(1, 80))
        tri = rng.integers(0, n, size=(int(rng.integers(0, 60)), 3)).astype(np.int32)
        assert _ak.vertex_shells(tri, n, nch) == _fk.vertex_connected_shells(tri, n)
    assert _ak.shells(faces, off) == 4
