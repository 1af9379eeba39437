"""Simplification of the print mesh with a bounded, measured error (after marching cubes).

Marching cubes cuts every flat facet of the carved solid into voxel-sized
triangles, so a print's triangle count follows the grid's resolution, not
its shape. Each part is simplified on its own (parts never share a vertex,
so they cannot merge), large prints in a pool of processes over the cores.

* **Edge collapses** (:func:`sdfjoint.mesh._simplify_kernels.collapse_within`):
  vertices stay where marching cubes put them and are removed one at a time
  into a neighbour, while the mesh stays closed and manifold (the link
  condition), no face flips, and the surface moves by less than the bound,
  as each face's summed estimate says. Most of a print is flat facets whose
  marching-cubes vertices lie in one plane; their removal moves nothing.
* **Fallback**: a part whose collapses fail the checks below is simplified
  by Manifold's own collapses (manifold3d, ``Manifold.simplify``) within the
  bound, half and a quarter of it, and kept raw when those fail too.
* **Checks**: the result is closed and manifold, has as many surfaces as
  before and no more handles (handles narrower than the bound may close, and
  are counted), and its measured deviation is within the bound:
  :func:`surface_deviation` samples both surfaces densely and measures each
  sample's exact distance to the other (a two-sided Hausdorff estimate).

The edge collapses rather than a library's because they take about half
Manifold's time on marching cubes' output at the same bound, and keep every
bound and part that Manifold keeps; Manifold rather than
meshoptimizer as the fallback, since meshoptimizer can overshoot its error
bound and leave parts open (``benchmarks/bench_simplify.py`` compares the
three on time, error and topology).
"""


from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import SettingsError

log = logging.getLogger(__name__)


@dataclass
class Simplification:
    """What :func:`simplify_print` did, measured on its output.

    The report's ``simplification`` entry (:meth:`to_json`) and the summary's
    triangle and error lines are read from it; the pipeline lowers the raw
    print's gaps by twice ``deviation_to_raw_mm``.

    Attributes
    ----------
    max_error_mm : float
        The error bound asked for (0: not simplified).
    triangles_before, triangles_after : int
    deviation_max_mm, deviation_mean_mm : float
        Largest and mean distance between the simplified and the raw surface,
        over dense samples of both (:func:`surface_deviation`).
    deviation_to_raw_mm : float
        The largest distance from the simplified surface to the raw one: no
        two parts came closer by more than twice this (the gap bound).
    parts_kept_raw : int
        Parts whose simplification failed the topology check and that are
        written as marching cubes made them.
    handles_closed : int
        Handles (tunnels) narrower than the bound that the simplification
        closed (the parts keep their surfaces, closed and manifold).
    seconds : float
        Simplification time, the deviation measure included.
    library : str
        Who simplified: ``sdfjoint`` (the edge collapses), ``manifold3d`` (the
        fallback), both joined by ``+`` when parts needed each, ``none``.
    """

    max_error_mm: float
    triangles_before: int
    triangles_after: int
    deviation_max_mm: float = 0.0
    deviation_mean_mm: float = 0.0
    deviation_to_raw_mm: float = 0.0
    parts_kept_raw: int = 0
    handles_closed: int = 0
    seconds: float = 0.0
    library: str = "sdfjoint"

    def to_json(self) -> dict:
        d = asdict(self)
        for k in ("max_error_mm", "deviation_max_mm", "deviation_mean_mm", "deviation_to_raw_mm"):
            d[k] = round(float(d[k]), 5)
        d["seconds"] = round(self.seconds, 3)
        return d


def default_max_error(voxel: float, d: float) -> float:
    """The default error bound (mm): a quarter voxel, and at most a quarter of the gap's margin ``d - voxel``.

    Marching cubes places each vertex on a lattice edge by linear
    interpolation, so the raw print already deviates from the grid's level
    set by a fraction of a voxel; a quarter voxel keeps the simplified print
    within that. Two parts facing each other across a gap each move by at
    most the bound, so a quarter of the margin ``d - voxel`` above the checked
    gap leaves that check half its margin.
    """
    return float(min(voxel, d - voxel) / 4.0) if d > voxel else float(voxel / 4.0)


def _import_manifold():
    """manifold3d, or None when it is not installed (the fallback is then skipped)."""
    try:
        import manifold3d
    except ImportError:  # pragma: no cover - depends on the install
        return None
    return manifold3d


#: The deviation of a surface from itself (:func:`surface_deviation`'s keys).
_NO_DEVIATION = {"max_mm": 0.0, "mean_mm": 0.0, "to_raw_max_mm": 0.0, "from_raw_max_mm": 0.0, "beyond_window": 0}

#: What each part is simplified with, in turn, until a result passes: (method, fraction of the bound);
#: ``sdfjoint`` is the edge collapses. The report's ``library`` names the methods the parts needed.
_ATTEMPTS = (("sdfjoint", 1.0), ("manifold3d", 1.0), ("manifold3d", 0.5), ("manifold3d", 0.25))

#: The edge collapses' bound is raised in these steps (fractions of it): the smallest moves first.
COLLAPSE_STEPS = (0.1, 0.3, 0.6, 1.0)
#: A star is flat when its faces' normals lie within this angle of its mean normal (degrees).
FLAT_DEG = 1.0
#: A collapse may turn no face's normal by more than this (degrees).
NORMAL_TURN_DEG = 20.0
#: The most faces a collapse may leave around a vertex.
VALENCE_MAX = 24
#: The longest edge a collapse may make, in the raw part's median edges: the print's gap search
#: (:func:`sdfjoint.checks.parts.part_gaps`) reaches as far as the longest triangle.
EDGE_MAX = 40.0


def _collapse_part(v: np.ndarray, f: np.ndarray, err: float) -> tuple[np.ndarray, np.ndarray]:
    """One closed part simplified by edge collapses within ``err`` mm (kept vertices do not move).

    A new face must keep twice its area above a thousandth of the raw part's
    median squared edge, so no collapse leaves a sliver that rounding to
    the file's float32 could flatten, and its edges within :data:`EDGE_MAX`
    median edges.
    """
    from . import _simplify_kernels as _sk

    V = np.ascontiguousarray(v, dtype=np.float64)
    F = np.ascontiguousarray(f, dtype=np.int64)
    e = V[F[:, 1]] - V[F[:, 0]]
    edge2 = float(np.median((e * e).sum(axis=1))) if len(F) else 0.0
    faces, alive = _sk.collapse_within(V, F, float(err) * np.asarray(COLLAPSE_STEPS, dtype=np.float64),
                                       math.cos(math.radians(FLAT_DEG)), math.cos(math.radians(NORMAL_TURN_DEG)),
                                       1e-3 * edge2, EDGE_MAX ** 2 * edge2, VALENCE_MAX)
    kept = faces[alive]
    used = np.unique(kept)
    return V[used], np.searchsorted(used, kept)


def _simplify_checked(args) -> tuple:
    """A part simplified within ``err`` and measured (a pool's task).

    Returns ``(vertices, faces, method, handles closed, deviation, samples)``:
    the first of :data:`_ATTEMPTS` whose result passes the topology check
    (:func:`_handles_closed`) and whose measured deviation from the raw part
    (:func:`surface_deviation`, ``samples`` each way) is within ``err``; the
    raw part (method None, deviation 0) when none does.
    """
    from .extract import PrintMesh

    v, f, err, samples = args
    raw = PrintMesh(v, f)
    surfaces = raw.face_components()[1]
    m3 = None
    for method, frac in _ATTEMPTS:
        if method == "sdfjoint":
            sv, sf = _collapse_part(v, f, err * frac)
        else:
            m3 = m3 or _import_manifold()
            if m3 is None:
                break
            sv, sf = _simplify_part(m3, v, f, err * frac)
        closed = _handles_closed(v, f, surfaces, sv, sf)
        if closed is None:
            continue
        dev = surface_deviation(PrintMesh(sv, sf), raw, window=2.0 * err, samples=samples)
        if dev["max_mm"] <= err:
            return sv, sf, method, closed, dev, samples
    return v, f, None, 0, dict(_NO_DEVIATION), samples


#: Prints with more triangles than this are simplified by a pool of processes, one part per task.
POOL_TRIANGLES = 400_000


def _simplify_parts(parts, err: float, samples: int, progress=None) -> list:
    """``_simplify_checked`` of every part: in a pool of processes (spawned, so no thread state of
    the parent is inherited) over the cores when the print is large, largest parts first.
    ``samples`` are shared by the parts in proportion to their triangles (at least 20,000 each)."""
    import os

    n = sum(len(f) for _, f in parts)
    tasks = [(v, f, err, max(20_000, int(samples * len(f) / max(n, 1)))) for v, f in parts]
    workers = min(len(parts), os.cpu_count() or 1)
    if n <= POOL_TRIANGLES or workers < 2:
        out = []
        for k, t in enumerate(tasks):
            out.append(_simplify_checked(t))
            if progress:
                progress("simplify", (k + 1) / len(parts))
        return out
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    order = sorted(range(len(parts)), key=lambda k: -len(parts[k][1]))
    out: list = [None] * len(parts)
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {k: pool.submit(_simplify_checked, tasks[k]) for k in order}
        for done, k in enumerate(order, start=1):
            out[k] = futures[k].result()
            if progress:
                progress("simplify", done / len(parts))
    return out


def _simplify_part(m3, v: np.ndarray, f: np.ndarray, err: float) -> tuple[np.ndarray, np.ndarray]:
    """One closed part simplified by Manifold within ``err`` mm (its collapses may also move kept vertices,
    within it)."""
    mesh = m3.Mesh(vert_properties=np.ascontiguousarray(v, dtype=np.float32),
                   tri_verts=np.ascontiguousarray(f, dtype=np.uint32))
    out = m3.Manifold(mesh).simplify(float(err)).to_mesh()
    return np.asarray(out.vert_properties[:, :3], dtype=np.float64), np.asarray(out.tri_verts, dtype=np.int64)


def _handles_closed(v: np.ndarray, f: np.ndarray, surfaces: int, sv: np.ndarray, sf: np.ndarray) -> int | None:
    """How many handles the simplified part (sv, sf) closed, or None when it is not a sound print of (v, f),
    which has ``surfaces`` connected surfaces.

    Sound: closed, oriented and manifold (:func:`sdfjoint.mesh.topology.mesh_defects`),
    no zero-area triangle, as many surfaces as before, and no handle opened
    (Euler characteristic V - E + F not lower). Closing a handle narrower than
    the error bound (Manifold removes such features) raises the characteristic
    by 2 per handle; its surface stays within the bound, measured after.
    """
    from .extract import PrintMesh
    from .topology import mesh_defects

    if len(sf) < 4:
        return None
    simp = PrintMesh(sv, sf)
    open_f, pinched = mesh_defects(simp)
    if open_f.any() or pinched.any():
        return None
    # no degenerate (zero-area) triangles: a collapse must not fold a face onto a line
    e1 = sv[sf[:, 1]] - sv[sf[:, 0]]
    e2 = sv[sf[:, 2]] - sv[sf[:, 0]]
    if not (np.linalg.norm(np.cross(e1, e2), axis=1) > 0).all():
        return None
    if simp.face_components()[1] != surfaces:
        return None
    rise = (len(sv) - len(sf) // 2) - (len(v) - len(f) // 2)
    if rise < 0 or rise % 2:
        return None
    return rise // 2


def _split(mesh, face_part: np.ndarray):
    """Each part's own vertices (in the mesh's order) and faces (parts share no vertex)."""
    for p in range(int(face_part.max()) + 1):
        sub = mesh.submesh(face_part == p)
        yield sub.vertices, sub.faces


def simplify_print(mesh, face_part: np.ndarray, *, max_error: float, max_triangles: int | None = None,
                   error_cap: float | None = None, samples: int = 300_000,
                   progress=None) -> tuple[object, np.ndarray, Simplification]:
    """Simplify every part of ``mesh`` (labels ``face_part``) within ``max_error`` mm.

    Parameters
    ----------
    mesh : PrintMesh
        The raw print (marching cubes), millimetres.
    face_part : (F,) int ndarray
        Part of every face (parts share no vertex).
    max_error : float
        Largest geometric error of a collapse, mm; 0 leaves the mesh as it is.
    max_triangles : int, optional
        A budget for the whole print: while the print has more triangles,
        the error bound is doubled, up to ``error_cap``; the bound used is
        reported (``max_error_mm``).
    error_cap : float, optional
        The largest bound a budget may ask for (default ``4 * max_error``).
    samples : int
        Samples of the deviation measure each way, over all parts, at most
        half the raw print's triangles (at least 20,000): a raw triangle is
        a fraction of a voxel, so that is still several samples per voxel of
        surface, and a small print is not sampled more densely than a large one.

    Returns
    -------
    (mesh, face_part, Simplification)
        The simplified print and its face labels (the same parts), with the
        measured deviation from ``mesh``.
    """
    from .extract import PrintMesh

    if not (math.isfinite(max_error) and max_error >= 0):
        raise SettingsError(f"max_error must be >= 0 mm, got {max_error}")
    if max_triangles is not None and not (max_triangles >= 1):
        raise SettingsError(f"max_triangles must be >= 1, got {max_triangles}")
    n_before = int(len(mesh.faces))
    if max_error == 0 or n_before == 0:
        return mesh, face_part, Simplification(float(max_error), n_before, n_before, library="none")
    cap = 4.0 * max_error if error_cap is None else float(error_cap)
    t0 = time.perf_counter()
    samples = min(int(samples), max(20_000, n_before // 2))
    parts = list(_split(mesh, face_part))
    err = float(max_error)
    while True:
        verts, faces, labels = [], [], []
        base, raw_kept, handles = 0, 0, 0
        methods: set[str] = set()
        dev_max = dev_to_raw = dev_sum = 0.0
        n_samples = 0
        for p, (sv, sf, method, closed, dev, ns) in enumerate(_simplify_parts(parts, err, samples, progress)):
            handles += closed
            if method:
                methods.add(method)
            else:
                raw_kept += 1
                log.warning("part %d: no simplification within %.4g mm passed the checks; kept raw", p, err)
            dev_max = max(dev_max, dev["max_mm"])
            dev_to_raw = max(dev_to_raw, dev["to_raw_max_mm"])
            dev_sum += dev["mean_mm"] * ns
            n_samples += ns
            verts.append(sv)
            faces.append(sf + base)
            labels.append(np.full(len(sf), p, dtype=np.int64))
            base += len(sv)
        n_after = sum(len(f) for f in faces)
        if max_triangles is None or n_after <= max_triangles or 2 * err > cap * (1 + 1e-9):
            break
        err *= 2
    if max_triangles is not None and n_after > max_triangles:
        log.warning("%d triangles after simplifying within %.4g mm, over the budget of %d", n_after, err,
                    max_triangles)
    res = PrintMesh(np.concatenate(verts), np.concatenate(faces))
    part = np.concatenate(labels)
    library = "+".join(m for m, _ in dict(_ATTEMPTS).items() if m in methods) or _ATTEMPTS[0][0]
    return res, part, Simplification(err, n_before, int(len(res.faces)), dev_max, dev_sum / max(n_samples, 1),
                                     dev_to_raw, raw_kept, handles, time.perf_counter() - t0, library)



def _sample_surface(mesh, n: int, rng: np.random.Generator, chunk: int = 1 << 20) -> np.ndarray:
    """``n`` points on ``mesh`` uniform by area, plus up to ``n`` of its vertices (corners, creases).

    The areas are computed a chunk of faces at a time and only the sampled
    faces' corners are gathered, so a raw print of tens of millions of
    triangles costs one float per face.
    """
    v, f = mesh.vertices, mesh.faces
    area = np.empty(len(f))
    for s in range(0, len(f), chunk):
        fc = f[s:s + chunk]
        a = v[fc[:, 0]]
        e1 = v[fc[:, 1]] - a
        e2 = v[fc[:, 2]] - a
        cx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
        cy = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
        cz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        area[s:s + chunk] = np.sqrt(cx * cx + cy * cy + cz * cz)
    total = float(area.sum())
    corners = v if len(v) <= n else v[rng.integers(0, len(v), n)]
    if total <= 0 or n <= 0:
        return corners.copy()
    cdf = np.cumsum(area)
    del area
    cdf /= total
    q = np.minimum(np.searchsorted(cdf, rng.random(n)), len(f) - 1)
    del cdf
    a, b, c = v[f[q, 0]], v[f[q, 1]], v[f[q, 2]]
    r1 = np.sqrt(rng.random(n))[:, None]
    r2 = rng.random(n)[:, None]
    pts = a + (b - a) * (r1 * (1 - r2)) + (c - a) * (r1 * r2)
    return np.concatenate([pts, corners])


class _Buckets:
    """A mesh's triangles bucketed on a hashed lattice for distance queries up to a window (mm).

    Meant for meshes of small, even triangles (marching cubes'): the cell is
    the window plus the longest edge.
    """

    def __init__(self, mesh, window: float):
        from . import _simplify_kernels as _sk

        V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        lo = V.min(axis=0) - 1.0
        span = V.max(axis=0) - lo + 1.0
        e = V[F[:, 1]] - V[F[:, 0]]
        # a centroid lies within the longest edge of its triangle's corners: with cells of the window
        # plus that edge, every triangle within the window of a point lies in the 27 cells around it
        h = max(float(window) + float(np.sqrt((e * e).sum(axis=1).max())), 1e-6)
        while np.prod(np.ceil(span / h) + 1) >= 2**62:
            h *= 2
        dims = (np.ceil(span / h) + 1).astype(np.int64)
        keys = np.empty(len(F), dtype=np.int64)
        cen, rad = np.empty((len(F), 3)), np.empty(len(F))
        extent = _sk.centroid_keys(V, F, lo, 1.0 / h, dims, keys, cen, rad)
        order = np.argsort(keys, kind="stable")
        sk = keys[order]
        starts = np.flatnonzero(np.r_[True, sk[1:] != sk[:-1]])
        self.V, self.F, self.lo, self.h, self.dims = V, F, lo, h, dims
        self.cen, self.rad = cen, rad
        self.order, self.ukeys = order, sk[starts]
        self.ustart = np.append(starts, len(sk)).astype(np.int64)
        self.window = float(window)
        self.ring = int(np.ceil((self.window + extent) / h))

    def cell_order(self, points: np.ndarray) -> np.ndarray:
        """The points' indices ordered by the lattice cell each lies in (row-major, ties in input order).

        A query over points in this order reads the triangles (and the BVH
        nodes) its predecessor read, from cache; every point's distance is
        its own, whatever the order.
        """
        c = ((np.asarray(points, dtype=np.float64) - self.lo) * (1.0 / self.h)).astype(np.int64)
        np.clip(c, 0, self.dims - 1, out=c)
        return np.argsort((c[:, 0] * self.dims[1] + c[:, 1]) * self.dims[2] + c[:, 2], kind="stable")

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (mm) from each point to the mesh, clamped at the window."""
        from . import _simplify_kernels as _sk

        order = self.cell_order(points)
        near = np.empty(len(points))
        _sk.window_distance(np.ascontiguousarray(np.asarray(points, dtype=np.float64)[order]), self.V, self.F,
                            self.order, self.ukeys, self.ustart, self.cen, self.rad, self.lo, 1.0 / self.h,
                            self.dims, self.ring, self.window ** 2, near)
        out = np.empty(len(points))
        out[order] = near
        return out


def surface_deviation(simplified, raw, *, window: float, samples: int = 150_000, seed: int = 0) -> dict:
    """Distances between a simplified surface and its raw one over dense samples of both (Hausdorff estimate).

    ``samples`` points uniform by area on each surface plus as many of its
    vertices (all of them when it has fewer). The simplified surface's
    samples get their exact distance to the raw triangles, bucketed on a
    hashed lattice and searched up to ``window`` mm (marching cubes'
    triangles are voxel-sized, so a bucket holds a few; a distance at the
    window means "at least the window", counted in ``beyond_window``); the
    raw samples get theirs to the simplified triangles on a BVH
    (:class:`sdfjoint.mesh.query.MeshQuery`). Returns the largest and mean
    distance over both sets (mm) and each direction's largest.
    """
    from .query import MeshQuery

    if not len(simplified.faces) or not len(raw.faces):
        return dict(_NO_DEVIATION)
    rng = np.random.default_rng(seed)
    ps = _sample_surface(simplified, samples, rng)
    pr = _sample_surface(raw, samples, rng)
    buckets = _Buckets(raw, window)
    d_to_raw = buckets.distance(ps)
    order = buckets.cell_order(pr)  # the raw samples near each other queried one after another
    d_from_raw = np.empty(len(pr))
    d_from_raw[order] = MeshQuery(simplified.vertices, simplified.faces).distance(pr[order])
    both = np.concatenate([d_to_raw, d_from_raw])
    return {"max_mm": float(both.max()), "mean_mm": float(both.mean()),
            "to_raw_max_mm": float(d_to_raw.max()), "from_raw_max_mm": float(d_from_raw.max()),
            "beyond_window": int((d_to_raw >= window * (1 - 1e-12)).sum())}
