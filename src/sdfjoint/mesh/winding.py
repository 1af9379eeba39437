"""Generalised winding numbers of triangle soups, at arbitrary points (§3.1).

The solid of a character mesh is the set of points with generalised winding
number > 1/2 (Jacobson, Kavan & Sorkine-Hornung 2013), robust to holes, open
seams, duplicated faces and overlapping pieces. :func:`winding_numbers`
estimates it with six axis rays per point against triangles binned by their
projection on each axis plane (:class:`_Bins`, kernels in
:mod:`sdfjoint.mesh._winding_kernels`); :func:`clean_triangles` prepares the
soup. The fabrication grid (:mod:`sdfjoint.solid.fabrication`) uses the same
bins and rays for its sign and triangle classification.
"""

from __future__ import annotations

import numpy as np

from . import _winding_kernels as _wk
from ..errors import InputError

__all__ = ["clean_triangles", "winding_numbers"]


def clean_triangles(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weld identical vertices; drop non-finite, zero-area and duplicate triangles.

    Duplicates are triangles with the same three (welded) vertices in the same
    cyclic order; a duplicate with the opposite orientation is kept (it cancels
    in the winding number, as it should).

    Parameters
    ----------
    vertices : (V, 3) array_like of float
    faces : (F, 3) array_like of int

    Returns
    -------
    vertices : (V', 3) float64 ndarray
    faces : (F', 3) int64 ndarray
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"vertices must be an (N, 3) array, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"faces must be an (M, 3) array of triangles, got shape {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        raise InputError("faces must hold integer vertex indices")
    f = f.astype(np.int64)
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise InputError("face indices out of range of the vertices")
    finite = np.isfinite(v).all(axis=1)
    f = f[finite[f].all(axis=1)]
    if len(f) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    used = np.unique(f)
    vu, inv = np.unique(v[used], axis=0, return_inverse=True)
    remap = np.empty(len(v), dtype=np.int64)
    remap[used] = inv.reshape(-1)
    f = remap[f]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    tri = vu[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    f = f[(n != 0).any(axis=1)]
    # canonical rotation (smallest index first, orientation kept), then unique
    r = np.argmin(f, axis=1)
    idx = (r[:, None] + np.arange(3)[None, :]) % 3
    fc = np.take_along_axis(f, idx, axis=1)
    _, first = np.unique(fc, axis=0, return_index=True)
    f = f[np.sort(first)]
    return vu, f


class _Bins:
    """Triangles binned by their projection on each axis plane (voxel units)."""

    def __init__(self, tv: np.ndarray, nvox: np.ndarray, h: float) -> None:
        self.h = float(h)
        self.nbs = np.maximum(np.ceil((np.asarray(nvox, dtype=np.float64) + 1.0) / h), 1).astype(np.int64)
        self.off = []
        self.tri = []
        self.nbytes = 0
        nf = len(tv)
        for axis in range(3):
            u, w = (axis + 1) % 3, (axis + 2) % 3
            counts = np.empty(nf, dtype=np.int64)
            _wk.count_bins(tv, axis, self.h, self.nbs[u], self.nbs[w], counts)
            toff = np.zeros(nf + 1, dtype=np.int64)
            np.cumsum(counts, out=toff[1:])
            key = np.empty(toff[-1], dtype=np.int64)
            val = np.empty(toff[-1], dtype=np.int32)
            _wk.fill_bins(tv, axis, self.h, self.nbs[u], self.nbs[w], toff, key, val)
            off, tri = _wk.csr_from_keys(key, val, int(self.nbs[u] * self.nbs[w]))
            self.off.append(off)
            self.tri.append(tri)
            self.nbytes += off.nbytes + tri.nbytes

    def args(self) -> tuple:
        return (self.h, self.nbs, self.off[0], self.tri[0], self.off[1], self.tri[1],
                self.off[2], self.tri[2])


def _bin_size(tv: np.ndarray, nvox: np.ndarray) -> float:
    """Bin edge (voxel units): a quarter of the median triangle size, at least
    one voxel, at most 2048^2 bins per axis plane."""
    ext = tv.max(axis=1) - tv.min(axis=1)
    size = float(np.median(ext.max(axis=1))) if len(tv) else 1.0
    h = max(size / 4.0, 1.0)
    return max(h, float(np.max(nvox)) / 2048.0)


def _watertight(f: np.ndarray) -> bool:
    """Is every directed edge ``a -> b`` matched by as many ``b -> a``?

    Then the triangles form closed, consistently oriented surfaces (a 2-cycle,
    any number of pieces, self-intersecting or not) and the signed crossing
    count of every ray is the winding number itself.
    """
    if len(f) == 0:
        return False
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    n = int(max(a.max(), b.max())) + 1
    return bool(np.array_equal(np.sort(a * n + b), np.sort(b * n + a)))


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Six-ray estimate of the generalised winding number at arbitrary points.

    The same quadrature as the grid's sign in
    :func:`sdfjoint.solid.fabrication.build_fabrication_grid` (§3.1): the
    average over the rays ±x, ±y, ±z from each point of the signed number of
    crossings (+1 where the ray leaves through a face whose normal points
    along it, -1 where it enters), so values are multiples of 1/6;
    ``w > 0.5`` is inside. 1 inside and 0 outside a closed outward mesh, ≥ 1
    inside overlapping closed pieces.

    Implementation: brute-force ray casting (numba, parallel over points)
    against triangles binned by their projection on each axis plane (bins of
    a quarter of the median triangle size); each ray is shifted by ~2e-7 of
    1/1024 of the mesh's extent to miss edges and vertices, and a ray through
    a shared edge is counted by exactly one of its triangles. Cost is
    O(N x triangles per bin), fine for up to ~10^6 points on typical meshes.
    On a watertight, consistently oriented mesh (closed pieces) every ray
    counts the winding number exactly, so each point uses the two rays of
    the axis whose bin at it lists the fewest triangles: the same values,
    except that a point a hair's breadth from the surface may get the side
    its two rays see where the six rays' rounding gave a fraction.
    Ties (w = 1/2 exactly) are returned as such. Non-finite points give NaN.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
    faces : (F, 3) array_like of int
    points : (N, 3) array_like of float

    Returns
    -------
    (N,) float64 ndarray
    """
    v, f = clean_triangles(vertices, faces)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(f) == 0 or len(pts) == 0:
        return np.where(np.isfinite(pts).all(axis=1), 0.0, np.nan)
    lo = v.min(axis=0)
    hi = v.max(axis=0)
    scale = max(float(np.max(hi - lo)), 1e-12) / 1024.0  # work in 1/1024 of the extent
    tv = np.ascontiguousarray((v[f] - lo) / scale)
    nvox = np.ceil((hi - lo) / scale).astype(np.int64) + 1
    bins = _Bins(tv, nvox, _bin_size(tv, nvox))
    finite = np.isfinite(pts).all(axis=1)
    q = np.ascontiguousarray((pts[finite] - lo) / scale)
    sub = np.zeros(len(q), dtype=np.int64)
    (_wk.point_totals_closed if _watertight(f) else _wk.point_totals)(q, tv, *bins.args(), sub)
    w = np.full(len(pts), np.nan)
    w[finite] = sub / 6.0
    return w
