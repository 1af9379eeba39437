"""Marching cubes print mesh (watertight, oriented, bodies) and STL / 3MF output."""

from __future__ import annotations

import os
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

from sdfjoint.errors import SettingsError
from sdfjoint.mesh.extract import PrintMesh, extract_mesh
from sdfjoint.mesh.write import write_mesh
from sdfjoint.solid.fabrication import build_fabrication_grid
from sdfjoint.grid.sparse import BRICK, SparseGrid

VOX = 0.25
R = 6.0


def analytic_grid(sdf, lo, hi, voxel=VOX, band_voxels=3.0):
    """A SparseGrid of an analytic SDF: bricks where the band passes, tiles elsewhere."""
    band = band_voxels * voxel
    g = SparseGrid.empty(np.asarray(lo, float), np.asarray(hi, float), voxel, band)
    nbr = np.array(g.index.shape)
    abc = np.indices(nbr).reshape(3, -1).T
    centre = g.origin + voxel * (abc * BRICK + (BRICK - 1) / 2)
    dc = sdf(centre)
    near = np.abs(dc) < band + voxel * BRICK
    g.tile[tuple(abc.T)] = np.where(dc < 0, -1, 1)
    slots = g.activate(abc[near])
    loc = np.indices((BRICK,) * 3).reshape(3, -1).T
    for s, c in zip(slots, abc[near]):
        p = g.origin + voxel * (c * BRICK + loc)
        g.bricks[s] = np.clip(sdf(p), -band, band).reshape((BRICK,) * 3)
    return g


def sphere(c=(0.0, 0.0, 0.0), r=R):
    c = np.asarray(c, float)
    return lambda p: np.linalg.norm(p - c, axis=1) - r


@pytest.fixture(scope="module")
def sphere_grid():
    return analytic_grid(sphere(), [-R - 2] * 3, [R + 2] * 3)


@pytest.fixture(scope="module")
def sphere_mesh(sphere_grid):
    return extract_mesh(sphere_grid)


def test_sphere_is_one_watertight_body(sphere_mesh):
    m = sphere_mesh
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int32
    assert m.is_watertight()
    bodies = m.split()
    assert len(bodies) == 1 and bodies[0].n_faces == m.n_faces
    assert m.volume() == pytest.approx(4 / 3 * np.pi * R**3, rel=0.02)
    assert np.abs(np.linalg.norm(m.vertices, axis=1) - R).max() < VOX
    t = m.to_trimesh()
    assert t.is_watertight and t.is_winding_consistent and t.volume > 0
    # outward: normals point away from the centre
    tri = m.vertices[m.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", n, tri.mean(axis=1)) > 0).all()


@pytest.mark.parametrize("chunk", [1, 3])
def test_chunking_does_not_change_the_mesh(sphere_grid, sphere_mesh, chunk):
    m = extract_mesh(sphere_grid, chunk_bricks=chunk)
    assert m.is_watertight()
    assert m.n_faces == sphere_mesh.n_faces
    assert m.volume() == pytest.approx(sphere_mesh.volume(), rel=1e-6)


def test_level_offsets_the_surface(sphere_grid):
    seen = []
    m = extract_mesh(sphere_grid, level=-0.5, progress=lambda s, x: seen.append((s, x)))
    assert seen[-1] == ("extract", 1.0)
    assert m.is_watertight()
    assert np.abs(np.linalg.norm(m.vertices, axis=1) - (R - 0.5)).max() < VOX


def test_two_disjoint_spheres_are_two_bodies():
    f = lambda p: np.minimum(sphere((-4, 0, 0), 3)(p), sphere((4, 0, 0), 3)(p))  # noqa: E731
    g = analytic_grid(f, [-8, -4, -4], [8, 4, 4])
    m = extract_mesh(g, chunk_bricks=2)
    assert m.is_watertight()
    bodies = m.split()
    assert len(bodies) == 2
    for b in bodies:
        assert b.is_watertight()
        assert b.volume() == pytest.approx(4 / 3 * np.pi * 27, rel=0.02)
    assert sum(b.n_faces for b in bodies) == m.n_faces


def test_hollow_shell_keeps_its_cavity():
    # a thick shell: outer wall outward, cavity wall facing into the cavity
    f = lambda p: np.maximum(sphere(r=5)(p), -sphere(r=3)(p))  # noqa: E731
    g = analytic_grid(f, [-7] * 3, [7] * 3)
    m = extract_mesh(g)
    assert m.is_watertight()
    assert len(m.split()) == 2
    assert m.volume() == pytest.approx(4 / 3 * np.pi * (125 - 27), rel=0.02)


def test_solid_touching_the_lattice_boundary_is_capped():
    g = SparseGrid.empty(np.zeros(3), np.full(3, 3.75), VOX, 3 * VOX)  # 16^3 voxels
    g.tile[:] = -1  # everything inside
    m = extract_mesh(g)
    assert m.is_watertight() and len(m.split()) == 1
    assert m.volume() > 0


def test_fabrication_grid_union_extracts_to_one_body():
    a = trimesh.creation.icosphere(subdivisions=4, radius=4.0)
    v = np.concatenate([a.vertices, a.vertices + [3.0, 0, 0]])
    f = np.concatenate([a.faces, a.faces + len(a.vertices)])
    g = build_fabrication_grid(v, f, voxel=VOX).grid
    m = extract_mesh(g)
    assert m.is_watertight()
    assert len(m.split()) == 1
    r, d = 4.0, 3.0
    lens = np.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    assert m.volume() == pytest.approx(2 * 4 / 3 * np.pi * r**3 - lens, rel=0.02)


def test_empty_grid_gives_empty_mesh():
    g = SparseGrid.empty(np.zeros(3), np.full(3, 2.0), VOX, 3 * VOX)
    m = extract_mesh(g)
    assert m.n_faces == 0 and not m.is_watertight() and m.split() == []


def test_open_mesh_is_not_watertight(sphere_mesh):
    m = PrintMesh(sphere_mesh.vertices, sphere_mesh.faces[1:])
    assert not m.is_watertight()
    flipped = sphere_mesh.faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert not PrintMesh(sphere_mesh.vertices, flipped).is_watertight()


# --------------------------------------------------------------------------- #
# output
# --------------------------------------------------------------------------- #
def test_stl_round_trip(sphere_mesh, tmp_path):
    p = tmp_path / "part.stl"
    write_mesh(sphere_mesh, p, name="ball")
    assert p.read_bytes()[:5] != b"solid"
    t = trimesh.load(p, file_type="stl")
    assert len(t.faces) == sphere_mesh.n_faces
    assert t.is_watertight
    assert t.volume == pytest.approx(sphere_mesh.volume(), rel=1e-5)
    assert [x.name for x in tmp_path.iterdir()] == ["part.stl"]


def _read_3mf(path):
    """(names in the package, unit, [(vertices, faces) per object], build item ids)."""
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    objects = []
    for obj in root.iterfind(".//m:object", ns):
        v = np.array([[float(e.get(k)) for k in "xyz"] for e in obj.iterfind(".//m:vertex", ns)])
        f = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")]
                      for e in obj.iterfind(".//m:triangle", ns)])
        objects.append((v, f))
    items = [e.get("objectid") for e in root.iterfind(".//m:item", ns)]
    return names, root.get("unit"), objects, items


def test_3mf_round_trip(sphere_mesh, tmp_path):
    p = tmp_path / "part.3mf"
    write_mesh(sphere_mesh, p, name="ball & <socket>")
    names, unit, objects, items = _read_3mf(p)
    assert {"[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"} <= names
    assert unit == "millimeter"
    assert len(objects) == 1 and items == ["1"]
    v, f = objects[0]
    back = PrintMesh(v, f)
    assert back.is_watertight()
    assert len(f) == sphere_mesh.n_faces
    assert back.volume() == pytest.approx(sphere_mesh.volume(), rel=1e-6)
    assert [x.name for x in tmp_path.iterdir()] == ["part.3mf"]


def test_3mf_has_one_object_per_part(tmp_path):
    # a ball loose inside a hollow shell: 3 surfaces, 2 printed parts
    f = lambda p: np.minimum(np.maximum(sphere(r=5)(p), -sphere(r=3.5)(p)), sphere(r=2)(p))  # noqa: E731
    m = extract_mesh(analytic_grid(f, [-7] * 3, [7] * 3))
    assert len(m.split()) == 3
    parts = m.solids()
    assert len(parts) == 2
    assert parts[0].volume() == pytest.approx(4 / 3 * np.pi * (125 - 3.5**3), rel=0.02)
    assert parts[1].volume() == pytest.approx(4 / 3 * np.pi * 8, rel=0.03)
    write_mesh(m, tmp_path / "joint.3mf")
    _, unit, objects, items = _read_3mf(tmp_path / "joint.3mf")
    assert unit == "millimeter" and items == ["1", "2"]
    vols = sorted(PrintMesh(v, f).volume() for v, f in objects)
    assert vols == pytest.approx(sorted(p.volume() for p in parts), rel=1e-6)
    assert all(PrintMesh(v, f).is_watertight() for v, f in objects)


def test_3mf_loads_in_trimesh(sphere_mesh, tmp_path):
    pytest.importorskip("lxml")  # trimesh's 3MF reader needs it
    p = tmp_path / "part.3mf"
    write_mesh(sphere_mesh, p)
    t = trimesh.load(p, force="mesh")
    assert t.units in ("millimeter", "millimeters", "mm")
    assert len(t.faces) == sphere_mesh.n_faces
    assert t.volume == pytest.approx(sphere_mesh.volume(), rel=1e-5)


def test_unknown_suffix_raises_and_leaves_nothing(sphere_mesh, tmp_path):
    with pytest.raises(SettingsError, match="unknown mesh format"):
        write_mesh(sphere_mesh, tmp_path / "part.obj")
    with pytest.raises(SettingsError):
        write_mesh(sphere_mesh, tmp_path / "missing" / "part.stl")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(sphere_mesh, tmp_path, monkeypatch):
    import sdfjoint.mesh.write as ex

    def boom(mesh, fh, name, **k):
        fh.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(ex, "_write_stl", boom)
    (tmp_path / "old.stl").write_bytes(b"previous")
    with pytest.raises(OSError):
        write_mesh(sphere_mesh, tmp_path / "old.stl")
    assert [x.name for x in tmp_path.iterdir()] == ["old.stl"]
    assert (tmp_path / "old.stl").read_bytes() == b"previous"
    os.chmod(tmp_path, 0o755)


@pytest.mark.parametrize("quantised", [False, True])
def test_noise_field_is_closed_and_manifold(quantised):
    """Every ambiguous cube face and case occurs in white noise: the mesh must still be
    closed, each edge shared by two faces traversing it oppositely, with no degenerate face."""
    rng = np.random.default_rng(3)
    v = rng.standard_normal((30, 30, 30)).astype(np.float32)
    if quantised:  # many samples exactly on the level (nudged off it)
        v = np.round(v * 2) / 2
    m = extract_mesh(SparseGrid.from_dense(v, [0.0, 0.0, 0.0], 1.0, 3.0))
    assert m.n_faces > 10000 and m.is_watertight()
    assert m.volume() > 0
    t = m.vertices[m.faces]
    area2 = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    assert area2.min() > 0
    assert len(np.unique(m.vertices, axis=0)) == len(m.vertices)  # welded: one vertex per edge


def test_degenerate_or_doubled_faces_are_not_watertight(sphere_mesh):
    f = sphere_mesh.faces.copy()
    f[0, 1] = f[0, 0]  # a face with a repeated corner
    assert not PrintMesh(sphere_mesh.vertices, f).is_watertight()
    doubled = np.concatenate([sphere_mesh.faces, sphere_mesh.faces[:1]])
    assert not PrintMesh(sphere_mesh.vertices, doubled).is_watertight()


# --------------------------------------------------------------------------- #
# the kernels against a plain numpy marching cubes
# --------------------------------------------------------------------------- #
def _reference_triangles(g, level):
    """Outward triangles (T, 3, 3) of the classic table on the dense, padded, nudged lattice."""
    from sdfjoint.mesh._mc_kernels import _CORNERS, _EDGES, case_table

    band, lev = np.float32(g.band), np.float32(level)
    eps = np.float32(1e-3 * g.voxel)
    lo, hi = lev - eps, lev + eps
    v = np.pad(g.dense((0, 0, 0), g.shape), 1, constant_values=band)  # samples -1 .. n
    v = np.where((v >= lo) & (v < hi), hi, v)
    n = np.array(v.shape) - 1
    case = np.zeros(tuple(n), dtype=np.int64)
    for k, (dx, dy, dz) in enumerate(_CORNERS):
        case |= (v[dx:dx + n[0], dy:dy + n[1], dz:dz + n[2]] < lev).astype(np.int64) << k
    tab, _ = case_table()
    cells = np.argwhere((case != 0) & (case != 255))
    rows = tab[case[tuple(cells.T)]]
    tris = []
    for m in range(0, 15, 3):
        on = rows[:, m] >= 0
        corners = []
        for k in (0, 2, 1):  # the table winds inward for bit = inside
            e = rows[on, m + k]
            p = cells[on] + _EDGES[e, :3]
            a = _EDGES[e, 3]
            q = p + np.eye(3, dtype=np.int64)[a]
            v0 = v[tuple(p.T)].astype(np.float64)
            t = (np.float64(lev) - v0) / (v[tuple(q.T)].astype(np.float64) - v0)
            pos = (p - 1).astype(np.float64)
            pos[np.arange(len(a)), a] += t
            corners.append(g.origin + g.voxel * pos)
        tris.append(np.stack(corners, axis=1))
    return np.concatenate(tris)


def _canonical(tris):
    """Each triangle rotated to start at its smallest corner (orientation kept), rows sorted."""
    key = tris.reshape(len(tris), 3, 3)
    first = np.array([min(range(3), key=lambda i: tuple(t[i])) for t in key])
    idx = (first[:, None] + np.arange(3)) % 3
    rot = key[np.arange(len(key))[:, None], idx].reshape(len(key), 9)
    return rot[np.lexsort(rot.T[::-1])]


@pytest.mark.parametrize("case", ["noise", "quantised", "sphere"])
def test_kernels_match_a_numpy_marching_cubes(case):
    """Same triangles, bit for bit, as marching cubes written out in numpy over the dense
    lattice: narrow bands (tiles beside bricks), samples on the level, an inset level."""
    rng = np.random.default_rng(5)
    if case == "sphere":
        g, level = analytic_grid(sphere(r=3.0), [-4.5] * 3, [4.5] * 3), -0.3
    else:
        v = (rng.standard_normal((21, 19, 40)) + np.linspace(-10, 10, 40)).astype(np.float32)
        if case == "quantised":
            v = np.round(v * 2) / 2
        g, level = SparseGrid.from_dense(v, [1.0, -2.0, 0.5], 0.5, 1.0), (0.0 if case == "quantised" else 0.25)
        assert 0 < g.n_bricks < g.index.size  # some tiles
    m = extract_mesh(g, level=level)
    ref = _reference_triangles(g, level)
    assert m.n_faces == len(ref) > 100
    assert np.array_equal(_canonical(m.vertices[m.faces]), _canonical(ref))
    assert len(np.unique(m.vertices, axis=0)) == len(m.vertices) == len(np.unique(ref.reshape(-1, 3), axis=0))
