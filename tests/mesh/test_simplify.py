"""Simplification of the print mesh: bounded error, measured, topology kept (shapes with known answers)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

pytest.importorskip("manifold3d")

from sdfjoint.cli import main  # noqa: E402
from sdfjoint.mesh.extract import extract_mesh  # noqa: E402
from sdfjoint.grid.sparse import SparseGrid  # noqa: E402
from sdfjoint.mesh.simplify import _Buckets, default_max_error, simplify_print, surface_deviation  # noqa: E402
from sdfjoint.checks.parts import mesh_defects  # noqa: E402

VOXEL = 0.25


def _mesh_of(sdf, lo, hi):
    n = np.round((hi - lo) / VOXEL).astype(int) + 1
    p = np.stack(np.meshgrid(*[lo[i] + VOXEL * np.arange(n[i]) for i in range(3)], indexing="ij"), -1)
    return extract_mesh(SparseGrid.from_dense(sdf(p), lo, VOXEL, 3 * VOXEL))


def _box(p, half=np.array([4.1, 3.1, 2.6])):
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)


def _closed(m) -> bool:
    bad, pinched = mesh_defects(m)
    return not bad.any() and not pinched.any()


def test_a_box_from_the_grid_simplifies_to_few_triangles_with_no_error():
    raw = _mesh_of(_box, np.full(3, -6.0), np.full(3, 6.0))
    out, part, res = simplify_print(raw, np.zeros(len(raw.faces), dtype=np.int64), max_error=0.02)
    assert res.triangles_before == len(raw.faces) > 2000
    assert res.triangles_after == len(out.faces) < 0.05 * len(raw.faces)
    assert res.deviation_max_mm < 1e-4  # flat faces and chamfers: planes stay planes
    assert res.library == "sdfjoint"  # the edge collapses passed; Manifold was not needed
    assert _closed(out) and (part == 0).all()
    # no edge longer than EDGE_MAX of the raw part's median edges (the gap search reaches that far)
    from sdfjoint.mesh.simplify import EDGE_MAX

    longest = np.linalg.norm(out.vertices[out.faces[:, [1, 2, 0]]] - out.vertices[out.faces], axis=2).max()
    median = np.sqrt(np.median(((raw.vertices[raw.faces[:, 1]] - raw.vertices[raw.faces[:, 0]]) ** 2).sum(axis=1)))
    assert 0.5 * EDGE_MAX * median < longest <= EDGE_MAX * median * (1 + 1e-9)
    assert trimesh.Trimesh(out.vertices, out.faces).volume == pytest.approx(
        trimesh.Trimesh(raw.vertices, raw.faces).volume, rel=1e-6)


@pytest.mark.parametrize("err", [0.02, 0.06])
def test_a_sphere_keeps_its_radius_within_the_error(err):
    raw = _mesh_of(lambda p: np.linalg.norm(p, axis=-1) - 5.0, np.full(3, -7.0), np.full(3, 7.0))
    r_raw = np.linalg.norm(raw.vertices, axis=1)
    mc = float(np.abs(r_raw - 5.0).max())  # marching cubes' own error
    out, _, res = simplify_print(raw, np.zeros(len(raw.faces), dtype=np.int64), max_error=err)
    assert res.library == "sdfjoint"
    assert res.triangles_after < 0.5 * res.triangles_before
    assert res.deviation_max_mm <= err
    rng = np.random.default_rng(3)
    f = out.faces[rng.integers(0, len(out.faces), 20000)]
    w = rng.dirichlet(np.ones(3), len(f))
    pts = np.einsum("nk,nkd->nd", w, out.vertices[f])
    r = np.linalg.norm(pts, axis=1)
    assert (np.abs(r - 5.0) <= mc + err + 1e-9).all()
    assert _closed(out)
    assert len(out.vertices) - len(out.faces) // 2 == 2  # genus 0 still


def test_parts_stay_apart_and_closed():
    two = _mesh_of(lambda p: np.minimum(np.linalg.norm(p - [-3.0, 0, 0], axis=-1) - 2.5,
                                        np.linalg.norm(p - [3.0, 0, 0], axis=-1) - 2.5),
                   np.array([-6.5, -3.5, -3.5]), np.array([6.5, 3.5, 3.5]))
    labels, n = two.face_components()
    assert n == 2
    out, part, res = simplify_print(two, labels, max_error=0.05)
    assert sorted(np.unique(part).tolist()) == [0, 1]
    xs = []
    for k in (0, 1):
        sub = out.submesh(part == k)
        assert _closed(sub) and sub.face_components()[1] == 1
        xs.append((sub.vertices[:, 0].min(), sub.vertices[:, 0].max()))
    (a0, a1), (b0, b1) = sorted(xs)
    assert a1 < b0  # still two balls apart, one per part
    assert res.deviation_max_mm <= 0.05


def _torus(p, big=4.0, small=1.5):
    q = np.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2) - big
    return np.sqrt(q ** 2 + p[..., 2] ** 2) - small


@pytest.mark.parametrize("err, most", [(0.0, 1.0), (0.01, 0.8), (0.05, 0.5)])
def test_collapses_keep_vertices_in_place_the_handle_and_the_bound(err, most):
    from sdfjoint.mesh.simplify import VALENCE_MAX, _collapse_part

    raw = _mesh_of(_torus, np.array([-6.5, -6.5, -2.5]), np.array([6.5, 6.5, 2.5]))
    v, f = _collapse_part(raw.vertices, raw.faces, err)
    out = type(raw)(v, f)
    assert _closed(out) and out.face_components()[1] == 1
    assert len(v) - len(f) // 2 == 0  # still one handle (genus 1)
    # kept vertices are raw vertices, exactly where marching cubes put them
    raw_set = {tuple(x) for x in raw.vertices}
    assert all(tuple(x) in raw_set for x in v)
    if err == 0.0:  # a torus has no flat star: nothing moves, nothing goes
        assert len(f) == len(raw.faces)
        return
    assert len(f) < most * len(raw.faces)
    assert np.bincount(f.ravel()).max() <= max(VALENCE_MAX, np.bincount(raw.faces.ravel()).max())
    dev = surface_deviation(out, raw, window=2 * err, samples=50_000)
    assert dev["max_mm"] <= err


def test_collapses_leave_a_part_too_small_to_simplify_as_it_is():
    from sdfjoint.mesh.simplify import _collapse_part

    box = trimesh.creation.box()  # 12 faces, 8 vertices, every star folded
    v, f = _collapse_part(box.vertices, box.faces, 0.5)
    assert len(f) == 12 and len(v) == 8


def test_a_budget_raises_the_bound_until_the_print_fits():
    raw = _mesh_of(lambda p: np.linalg.norm(p, axis=-1) - 5.0, np.full(3, -7.0), np.full(3, 7.0))
    free = simplify_print(raw, np.zeros(len(raw.faces), dtype=np.int64), max_error=0.01)[2]
    budget = free.triangles_after // 3
    out, _, res = simplify_print(raw, np.zeros(len(raw.faces), dtype=np.int64), max_error=0.01,
                                 max_triangles=budget, error_cap=0.16)
    assert res.triangles_after <= budget and res.max_error_mm > 0.01
    assert res.deviation_max_mm <= res.max_error_mm


def test_zero_error_writes_the_raw_mesh():
    raw = _mesh_of(_box, np.full(3, -6.0), np.full(3, 6.0))
    out, _, res = simplify_print(raw, np.zeros(len(raw.faces), dtype=np.int64), max_error=0.0)
    assert out is raw and res.triangles_after == res.triangles_before and res.library == "none"


def test_bucketed_distances_equal_the_bvh_within_the_window():
    from sdfjoint.mesh.query import MeshQuery

    raw = _mesh_of(lambda p: np.linalg.norm(p, axis=-1) - 5.0, np.full(3, -7.0), np.full(3, 7.0))
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(5000, 3))
    pts = pts / np.linalg.norm(pts, axis=1)[:, None] * rng.uniform(4.7, 5.3, (5000, 1))
    exact = MeshQuery(raw.vertices, raw.faces).distance(pts)
    got = _Buckets(raw, 0.2).distance(pts)
    np.testing.assert_allclose(got, np.minimum(exact, 0.2), rtol=0, atol=1e-12)
    dev = surface_deviation(raw, raw, window=0.1)
    assert dev["max_mm"] < 1e-9


def test_default_error_is_tied_to_voxel_and_clearance():
    assert default_max_error(0.15, 0.3) == pytest.approx(0.0375)
    assert default_max_error(0.1, 0.3) == pytest.approx(0.025)
    assert default_max_error(0.25, 0.3) == pytest.approx(0.0125)  # a quarter of d - voxel


def test_carve_writes_simplified_stl_ply_and_part_files(tmp_path):
    from sdfjoint.synthetic import skinned_cylinder
    from sdfjoint.checks.files import read_print_mesh

    glb = skinned_cylinder(tmp_path / "chain.glb", n_links=3, radius=4.0, length=45.0)
    parts_dir = tmp_path / "parts"
    parts_dir.mkdir()
    out = tmp_path / "chain.ply"
    assert main(["carve", str(glb), "-o", str(out), "--height", "45", "--split-parts", str(parts_dir), "-q"]) == 0
    rep = json.loads((tmp_path / "chain.report.json").read_text())
    sp = rep["simplify"]
    assert sp["library"] == "sdfjoint" and sp["max_error_mm"] == pytest.approx(0.0375)
    assert sp["triangles_after"] < 0.2 * sp["triangles_before"]
    assert sp["deviation_max_mm"] <= sp["max_error_mm"]
    assert rep["output"]["triangles"] == sp["triangles_after"] and rep["output"]["file_bytes"] == out.stat().st_size
    assert rep["print_checks"]["ok"] and rep["output"]["gap_ok"]
    ply = trimesh.load(out, process=False)
    assert len(ply.faces) == sp["triangles_after"]
    files = sorted(parts_dir.iterdir())
    assert [f.name for f in files] == [f"chain.part{k:02d}.ply" for k in range(rep["output"]["parts"])]
    assert sum(len(trimesh.load(f, process=False).faces) for f in files) == sp["triangles_after"]
    raw = tmp_path / "raw.stl"
    assert main(["carve", str(glb), "-o", str(raw), "--height", "45", "--max-error", "0", "-q"]) == 0
    rep0 = json.loads((tmp_path / "raw.report.json").read_text())
    assert rep0["simplify"]["library"] == "none"
    assert len(read_print_mesh(raw).faces) == rep0["output"]["triangles"] == sp["triangles_before"]
