"""The fabrication mesh as a sparse signed distance grid (§3.1).

Bächer et al. (2012, §3.1) repair and unify the input's "set of individual,
overlapping mesh components" into one manifold, closed *fabrication mesh*
before anything else. We never build that mesh explicitly: its solid is the
set of points with generalised winding number > 1/2 (Jacobson, Kavan &
Sorkine-Hornung, "Robust inside-outside segmentation using generalized
winding numbers", SIGGRAPH 2013), which is robust to the holes, open seams,
duplicated faces and overlapping pieces of real character meshes, and
overlapping closed pieces give their union (w >= 1 inside). It is stored as a
:class:`~sdfjoint.grid.sparse.SparseGrid`: signed distance (mm, negative inside) in
bricks near the surface, inside/outside tiles elsewhere, so memory grows with
the surface area, not the bounding volume.

The build, :func:`build_fabrication_grid`:

1. *clean*: weld identical vertices, drop non-finite, zero-area and exactly
   duplicated triangles;
2. *classify*: a triangle belongs to the fabrication surface if the winding
   number is > 1/2 on one side of it and < 1/2 on the other (probed at seven
   points). Buried faces of overlapping pieces, open sheets inside a piece and
   cards outside everything are left out of the distance field (they still
   count for the sign); triangles that cross another piece are split
   adaptively down to ~2 voxels and only their unburied pieces kept. On a
   watertight mesh (closed, consistently oriented pieces: every ray's signed
   crossing count is the winding number) each probe uses the two rays along
   the triangle's dominant normal axis instead of six: rays in the plane of an
   axis-aligned face (boxes and cylinders of robot models) would walk every
   triangle of that face's column;
3. *pass 1 (mark)*: bricks whose voxel centres may lie within the band of a
   kept triangle (separating-axis test against the brick dilated by the
   band); the memory is estimated here and
   :class:`~sdfjoint.errors.SettingsError` raised before anything large is
   allocated;
4. *pass 2 (distance)*: per brick, exact unsigned point-triangle distance for
   the voxels in the slab within the band of each triangle's plane (slab
   along the dominant normal axis, rows clipped to the triangle dilated by the
   band: cost ~ area x band), clamped at the band;
5. *sign*: per axis, CSR arrays of the signed ray crossings of every lattice
   column; each voxel (and each tile, at its brick centre) gets the six-ray
   (±x, ±y, ±z) quadrature of the winding number from one binary search per
   column and brick followed by a walk. Exact ties (w = 1/2) take the sign of
   their neighbours, and one- and two-voxel specks of the opposite sign are
   removed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import _classify_kernels as _clk
from . import _closed_kernels as _ck
from . import _sdf_kernels as _sk
from . import _sign_kernels as _sgk
from ..errors import InputError, SettingsError
from ..grid.sparse import BRICK, SparseGrid
from ..mesh._winding_kernels import csr_from_keys
from ..mesh.winding import _Bins, _bin_size, _watertight, clean_triangles

__all__ = ["FabricationGrid", "build_fabrication_grid"]

Progress = Optional[Callable[[str, float], None]]

log = logging.getLogger(__name__)

#: Displacement (voxels) of the probe points in front of / behind a triangle
#: when classifying it as boundary or buried (rays are shifted by ~2e-7).
_CLASSIFY_EPS = 1e-5
#: Triangles crossing another piece are split until their pieces are this
#: small (longest edge, voxels).
_PIECE_VOXELS = 2.0
#: Voxels nearer than this (voxels) to the surface whose sign differs from 5
#: or 6 of their face neighbours are flipped (one- and two-voxel specks).
_SPECK_VOXELS = 1.0
#: Sweeps of tie resolution (each resolves one layer of w = 1/2 voxels).
_TIE_SWEEPS = 32
#: Smallest magnitude (voxels) of an inside value: an inside voxel never
#: stores a zero, which marching cubes would read as outside.
_INSIDE_FLOOR = 4e-3


@dataclass
class FabricationGrid:
    """Result of :func:`build_fabrication_grid`.

    Attributes
    ----------
    grid : SparseGrid
        Signed distance (mm, negative inside, clamped to ``±grid.band``).
    n_bricks : int
        Allocated bricks (``BRICK**3`` voxels each).
    nbytes : int
        Bytes held by the grid's arrays.
    seconds : float
        Wall time of the whole build.
    n_faces_used : int
        Triangles that contributed to the distance field (separate inside from
        outside); the sign uses all ``n_faces_clean`` triangles.
    n_faces_input : int
        Triangles given.
    n_faces_clean : int
        Triangles left after dropping non-finite, zero-area and duplicated ones.
    estimated_bytes : int
        Peak memory estimated before allocation (grid plus work arrays).
    n_pairs : int
        (brick, triangle) pairs rasterised in pass 2.
    n_crossings : int
        Ray crossings stored for the sign, all three axes together.
    n_specks : int
        Voxels whose sign was flipped because it disagreed with five or six of
        their face neighbours (see Notes of :func:`build_fabrication_grid`).
    n_ties : int
        Voxels and tiles with winding number exactly 1/2 (three of six rays
        say inside), resolved from their neighbours.
    timings : dict
        Seconds per stage: ``clean``, ``classify``, ``mark``, ``distance``,
        ``sign``.
    """

    grid: SparseGrid
    n_bricks: int
    nbytes: int
    seconds: float
    n_faces_used: int
    n_faces_input: int = 0
    n_faces_clean: int = 0
    timings: dict = field(default_factory=dict)
    estimated_bytes: int = 0
    n_pairs: int = 0
    n_crossings: int = 0
    n_specks: int = 0
    n_ties: int = 0

# --------------------------------------------------------------------------- #
# input cleaning
# --------------------------------------------------------------------------- #
def _clean_closed(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`clean_triangles` with hash tables instead of ``np.unique(axis=0)``.

    The same welded vertices (in order of first use instead of sorted) and the
    same kept triangles in the same order, so the same triangle soup ``v[f]``,
    without sorting the rows of millions of triangles.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 \
            or not np.issubdtype(f.dtype, np.integer):
        return clean_triangles(vertices, faces)  # its errors
    f = f.astype(np.int64)
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise InputError("face indices out of range of the vertices")
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        f = f[finite[f].all(axis=1)]
    if len(f) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    used = np.nonzero(used)[0]
    inv = np.empty(len(used), dtype=np.int64)
    first = _ck.weld_values(np.ascontiguousarray(v[used]), inv)
    vu = v[used[first]]
    remap = np.empty(len(v), dtype=np.int64)
    remap[used] = inv
    f = remap[f]
    del remap, inv, used, first
    keep = np.empty(len(f), dtype=np.bool_)
    _ck.nondegenerate(vu, f, keep)
    f = f[keep]
    return vu, f[_ck.first_of_cycles(f)]


# --------------------------------------------------------------------------- #
# helpers
# --------------------------------------------------------------------------- #
def _report(progress: Progress, stage: str, fraction: float) -> None:
    if progress is not None:
        progress(stage, float(fraction))

def _split4(t: np.ndarray) -> np.ndarray:
    """Midpoint subdivision of triangles (M, 3, 3) into 4 each, orientation kept."""
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    out = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                    np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)], axis=1)
    return np.ascontiguousarray(out.reshape(-1, 3, 3))


def _fmt_gb(n: float) -> str:
    return f"{n / 1e9:.2f} GB"


# --------------------------------------------------------------------------- #
# public API
# --------------------------------------------------------------------------- #
def build_fabrication_grid(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    voxel: float,
    band_voxels: float = 3.0,
    pad_voxels: int = 8,
    max_bytes: int = 8 * 2**30,
    progress: Progress = None,
    closed: bool = False,
    full_band_boxes=None,
) -> FabricationGrid:
    """Signed distance grid of the fabrication mesh (§3.1) from a triangle soup.

    The solid is where the six-ray estimate of the generalised winding number
    exceeds 1/2, so holes, open seams, duplicated faces and overlapping pieces
    (their union) are handled without repairing the mesh; distances are exact
    point-triangle distances to the triangles that bound that solid.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
        Vertex positions in mm.
    faces : (F, 3) array_like of int
        Triangles; need not be watertight, manifold or consistently connected
        (each closed piece should be oriented outward, as any rendering mesh).
    voxel : float
        Voxel edge in mm.
    band_voxels : float, optional
        Narrow band half-width in voxels (>= 1); values are clamped to
        ``±band_voxels * voxel``.
    pad_voxels : int, optional
        Empty margin around the mesh's bounding box, in voxels.
    max_bytes : int, optional
        Refuse (:class:`SettingsError`) if the estimated peak memory exceeds it.
    progress : callable, optional
        ``progress(stage, fraction)``, called at the start and end of stages.
    closed : bool, optional
        The caller knows the mesh is watertight and free of buried faces (a
        print mesh read back by ``sdfjoint verify``): every triangle bounds the
        solid, and step 2 (classify) is skipped.
    full_band_boxes : (M, 2, 3) array_like of float, optional
        Only with ``closed``: boxes (lo, hi corners, mm) where the values must be
        exact out to the full band (the neighbourhoods a caller reads
        distances in). Bricks meeting none of them get exact values only out to
        ``_SPECK_VOXELS + 0.5`` voxels (clamped there); their signs, and so
        components, specks and ties, are the same as with the full band.

    Returns
    -------
    FabricationGrid
        The grid (origin on a multiple of ``voxel``) and build statistics.

    Raises
    ------
    SettingsError
        Bad voxel/band, or the grid would need more than ``max_bytes``.
    InputError
        Malformed arrays or no usable triangle.

    Notes
    -----
    Sign (winding number, Jacobson et al. 2013, estimated with six rays): for
    each axis and each lattice column (shifted by ~2e-7 voxel to miss edges
    and vertices; edge functions are evaluated so that a point on a shared
    edge is counted by exactly one of its triangles) the sorted crossings with
    the mesh, signed by the normal's component along the axis, are stored in
    CSR form with running sums. For a point, the ``+axis`` ray count is the
    sum of the crossings beyond it and the ``-axis`` count minus the sum of
    those before it; ``w`` is the mean of the six counts and the point is
    inside iff ``w > 1/2``. On a closed mesh all six agree (0 or 1); at an
    open seam only rays through the hole disagree, so a point stays inside as
    long as at most two of its six rays escape through holes; overlapping
    closed pieces give ``w >= 1`` (union).

    ``w = 1/2`` exactly happens right below a hole (three rays escape), in
    front of an open sheet buried in a closed piece and behind a card outside
    everything; such voxels and tiles take the majority sign of their resolved
    face neighbours, sweep after sweep. Voxels within a voxel of the surface
    whose sign still differs from five or six face neighbours are flipped
    (``n_specks``; this also removes solid or empty features thinner than a
    voxel). Inside values are at most ``-0.004 * voxel`` so that no inside
    voxel reads as zero.

    Distances are exact to the kept triangles; within about a voxel of the
    crease where overlapping pieces meet they may over-estimate the distance
    inside by up to about a voxel (the sign is exact there).
    """
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    voxel = float(voxel)
    if not (np.isfinite(voxel) and voxel > 0):
        raise SettingsError(f"voxel must be a positive size in mm, got {voxel}")
    band_voxels = float(band_voxels)
    if not (np.isfinite(band_voxels) and band_voxels >= 1.0):
        raise SettingsError(f"band must be at least 1 voxel, got {band_voxels}")
    pad_voxels = int(pad_voxels)
    if pad_voxels < 0:
        raise SettingsError(f"pad_voxels must be >= 0, got {pad_voxels}")

    # ---------------------------------------------------------------- clean
    _report(progress, "clean", 0.0)
    t0 = time.perf_counter()
    faces = np.asarray(faces)
    if faces.size == 0:
        raise InputError("the mesh has no triangles")
    v, f = _clean_closed(vertices, faces) if closed else clean_triangles(vertices, faces)
    n_in = int(faces.shape[0])
    if len(f) == 0:
        raise InputError("the mesh has no usable (finite, non-degenerate) triangle")
    vf = np.zeros(len(v), dtype=bool)
    vf[f.ravel()] = True  # the used vertices (a mask: np.unique sorts 3 F indices)
    vf = v[vf]
    vmin = vf.min(axis=0)
    vmax = vf.max(axis=0)
    del vf
    lo = (np.floor(vmin / voxel) - pad_voxels) * voxel
    hi = (np.ceil(vmax / voxel) + pad_voxels) * voxel
    nvox = np.ceil((hi - lo) / voxel).astype(np.int64) + 1
    nbr = (nvox + BRICK - 1) // BRICK
    n_coarse = int(np.prod(nbr))
    shape = (nbr * BRICK).astype(np.int64)
    if n_coarse > 2**31 - 1 or int(shape.max()) > 2**31 // 2:
        raise SettingsError(
            f"the lattice ({' x '.join(str(int(s)) for s in shape)} voxels) is too large "
            f"at voxel {voxel:g} mm; use a coarser --voxel"
        )
    band = band_voxels * voxel
    tv = v[f]  # (F, 3, 3), in place: no second and third copy of it
    tv -= lo
    tv /= voxel
    n_clean = int(len(f))
    # a watertight mesh (each piece closed and consistently oriented, as the
    # rigid pieces of robot models are) has exact winding numbers along every
    # single ray, which step 2 uses
    watertight = (not closed) and _watertight(f)
    del v, f  # the soup tv is all that follows needs
    timings["clean"] = time.perf_counter() - t0
    _report(progress, "clean", 1.0)

    # ------------------------------------------------------------- classify
    # Rough size of what follows, before allocating the bins: refuse early.
    if closed:
        area_vox, proj_sum = _ck.projected_areas(tv)
    else:
        proj = np.abs(np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])) * 0.5  # (F, 3) voxel^2
        area_vox, proj_sum = float(np.linalg.norm(proj, axis=1).sum()), float(proj.sum())
        del proj
    est_bricks_lo = area_vox / (BRICK * BRICK)
    crossings_est = float(proj_sum) + 3.0 * n_clean
    ncols_total = int(shape[1] * shape[2] + shape[2] * shape[0] + shape[0] * shape[1])
    fixed_bytes = n_coarse * (4 + 1 + 1) + (ncols_total + 3) * 8 + crossings_est * 33
    if fixed_bytes + est_bricks_lo * BRICK**3 * 4 > max_bytes:
        raise SettingsError(
            f"the fabrication grid would need at least {_fmt_gb(fixed_bytes + est_bricks_lo * 2048)} "
            f"at voxel {voxel:g} mm (limit {_fmt_gb(max_bytes)}); use a coarser --voxel"
        )

    _report(progress, "classify", 0.0)
    t0 = time.perf_counter()
    classify = _clk.classify_closed if watertight else _clk.classify
    if closed:
        # every triangle bounds the solid: no bins (one bin per axis plane, empty,
        # for the kernels' signature) and no classification, nor a copy of tv
        bins = _Bins(tv[:0], nvox, float(np.max(nvox)) + 1.0)
        cls = np.full(n_clean, 2, dtype=np.int8)
    else:
        bins = _Bins(tv, nvox, _bin_size(tv, nvox))
        cls = np.empty(n_clean, dtype=np.int8)
        classify(tv, tv, _CLASSIFY_EPS, *bins.args(), cls)
    # Triangles that cross another piece: split adaptively (4 pieces at a time,
    # only where still mixed) down to ~2 voxels, keeping the pieces that are
    # not buried; on the last mixed pieces the check is per voxel (pass 2).
    if closed:
        parts, parts_cls, used = [tv], [cls], [None]
        cur = cur_src = tv[:0]
    else:
        parts = [tv[cls == 2]]
        parts_cls = [np.full(len(parts[0]), 2, dtype=np.int8)]
        used = [np.nonzero(cls == 2)[0]]
        cur = tv[cls == 1]
        cur_src = np.nonzero(cls == 1)[0]
    while len(cur):
        edge = np.linalg.norm(cur - cur[:, [1, 2, 0]], axis=2).max(axis=1)
        small = edge <= _PIECE_VOXELS
        parts.append(cur[small])
        parts_cls.append(np.ones(int(small.sum()), dtype=np.int8))
        used.append(cur_src[small])
        cur, cur_src = _split4(cur[~small]), np.repeat(cur_src[~small], 4)
        c = np.empty(len(cur), dtype=np.int8)
        if len(cur):
            classify(cur, tv, _CLASSIFY_EPS, *bins.args(), c)
        parts.append(cur[c == 2])
        parts_cls.append(np.full(int((c == 2).sum()), 2, dtype=np.int8))
        used.append(cur_src[c == 2])
        cur, cur_src = cur[c == 1], cur_src[c == 1]
    tvd = np.ascontiguousarray(np.concatenate(parts)) if len(parts) > 1 else parts[0]
    clsd = np.concatenate(parts_cls) if len(parts_cls) > 1 else parts_cls[0]
    if np.any(clsd == 1):
        # boundary pieces before mixed ones: pass 2 takes the min over a brick's
        # triangles in their order, so the boundary distances are in place when
        # the mixed pieces come and fewer of their voxels need the buried check
        o = np.concatenate([np.flatnonzero(clsd != 1), np.flatnonzero(clsd == 1)])
        tvd = np.ascontiguousarray(tvd[o])
        clsd = clsd[o]
        del o
    n_used = int(len(np.unique(np.concatenate(used)))) if len(used) > 1 \
        else (n_clean if used[0] is None else len(used[0]))
    del parts, parts_cls, used, cur, cur_src
    kept = np.arange(len(tvd), dtype=np.int64)
    bins_bytes = bins.nbytes + tvd.nbytes
    timings["classify"] = time.perf_counter() - t0
    _report(progress, "classify", 1.0)

    # --------------------------------------------------------------- pass 1
    _report(progress, "mark", 0.0)
    t0 = time.perf_counter()
    mark = np.zeros(tuple(int(x) for x in nbr), dtype=np.uint8)
    counts = np.empty(len(kept), dtype=np.int64)
    if len(kept):
        _sk.mark_bricks(tvd, kept, band_voxels, mark, counts)
    n_pairs = int(counts.sum())
    k_bricks = int(np.count_nonzero(mark))
    estimated = int(
        k_bricks * (BRICK**3 * (4 + 2) + 12)      # bricks, coords, tie and speck masks
        + n_coarse * (4 + 1 + 1)                  # index, tile, mark
        + n_pairs * (8 + 4 + 4 + 4 + 8)           # pairs and their CSR
        + (ncols_total + 3) * 8                   # column offsets
        + crossings_est * 33                      # crossings: col, t, sign, sorted t, cum
        + bins_bytes
    )
    if estimated > max_bytes:
        raise SettingsError(
            f"the fabrication grid would need {_fmt_gb(estimated)} at voxel {voxel:g} mm "
            f"({k_bricks} bricks; limit {_fmt_gb(max_bytes)}); use a coarser --voxel"
        )

    grid = SparseGrid.empty(lo, hi, voxel, band)
    assert grid.index.shape == tuple(int(x) for x in nbr)
    coords = np.argwhere(mark).astype(np.int32)
    del mark
    n_full = len(coords)
    if closed and full_band_boxes is not None:
        # bricks meeting a full-band box first, so that each set is a slice
        boxes = np.asarray(full_band_boxes, dtype=np.float64).reshape(-1, 2, 3)
        blo = coords.astype(np.float64) * BRICK * voxel + lo
        bhi = blo + (BRICK - 1) * voxel
        full = np.zeros(len(coords), dtype=bool)
        for b in boxes:
            full |= ((bhi >= b[0]) & (blo <= b[1])).all(axis=1)
        coords = np.concatenate([coords[full], coords[~full]])
        n_full = int(full.sum())
        del blo, bhi, full
    grid.coords = np.ascontiguousarray(coords)
    grid.index[coords[:, 0], coords[:, 1], coords[:, 2]] = np.arange(len(coords), dtype=np.int32)
    toff = np.zeros(len(kept) + 1, dtype=np.int64)
    np.cumsum(counts, out=toff[1:])
    pair_slot = np.empty(n_pairs, dtype=np.int32)
    pair_tri = np.empty(n_pairs, dtype=np.int32)
    if len(kept):
        _sk.fill_pairs(tvd, kept, band_voxels, grid.index, toff, pair_slot, pair_tri)
    boff, btri = csr_from_keys(pair_slot, pair_tri, len(coords))
    del pair_slot, pair_tri, toff, counts
    timings["mark"] = time.perf_counter() - t0
    _report(progress, "mark", 1.0)

    # --------------------------------------------------------------- pass 2
    _report(progress, "distance", 0.0)
    t0 = time.perf_counter()
    grid.new_bricks(len(coords))  # spare slots for the carve's new bricks (untouched: free)
    # the mixed pieces' ray candidates, once per piece (a piece meets several bricks)
    cbound = np.empty(len(tvd), dtype=np.int64)
    _clk.candidate_bounds(tvd, clsd, bins.h, bins.nbs, bins.off[0], bins.off[1], bins.off[2], cbound)
    cstart = np.zeros(len(tvd), dtype=np.int64)
    if len(tvd) > 1:
        np.cumsum(cbound[:-1], out=cstart[1:])
    clst = np.empty(int(cbound.sum()), dtype=np.int32)
    caoff = np.empty((len(tvd), 4), dtype=np.int64)
    _clk.candidate_lists(tvd, clsd, tv, *bins.args(), cstart, clst, caoff)
    del cbound, cstart
    vcache = np.zeros((len(tvd), 3), dtype=np.int8)
    if n_full:
        _sk.rasterise(grid.bricks[:n_full], grid.coords[:n_full], boff[:n_full + 1], btri, tvd,
                      band_voxels, voxel, clsd, _CLASSIFY_EPS, tv, bins.h, bins.nbs, clst, caoff, vcache)
    if n_full < len(coords):
        near = min(band_voxels, _SPECK_VOXELS + 0.5)
        _sk.rasterise(grid.bricks[n_full:], grid.coords[n_full:], boff[n_full:], btri, tvd,
                      near, voxel, clsd, _CLASSIFY_EPS, tv, bins.h, bins.nbs, clst, caoff, vcache)
    del boff, btri, bins, tvd, clsd, clst, caoff, vcache
    timings["distance"] = time.perf_counter() - t0
    if n_full < len(coords):
        log.info("fabrication grid: full band in %d of %d bricks", n_full, len(coords))
    _report(progress, "distance", 1.0)

    # ----------------------------------------------------------------- sign
    _report(progress, "sign", 0.0)
    t0 = time.perf_counter()
    csr = []
    n_cross = 0
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        nu, nw = int(shape[u]), int(shape[w])
        cnt = np.empty(len(tv), dtype=np.int64)
        _sgk.count_crossings(tv, axis, nu, nw, cnt)
        coff = np.zeros(len(tv) + 1, dtype=np.int64)
        np.cumsum(cnt, out=coff[1:])
        m = int(coff[-1])
        col = np.empty(m, dtype=np.int64)
        tt = np.empty(m, dtype=np.float64)
        sg = np.empty(m, dtype=np.int8)
        _sgk.fill_crossings(tv, axis, nu, nw, coff, col, tt, sg)
        csr.extend(_sgk.sort_crossings(col, tt, sg, nu * nw))
        del col, tt, sg, cnt, coff
        n_cross += m
        _report(progress, "sign", 0.2 * (axis + 1))
    tie = np.zeros(grid.bricks.shape, dtype=np.bool_)
    if len(coords):
        _sgk.sign_bricks(grid.bricks, grid.coords, shape, *csr, _INSIDE_FLOOR * voxel, tie)
    tile_tie = np.zeros(grid.index.shape, dtype=np.bool_)
    _sgk.sign_tiles(grid.index, grid.tile, grid.bricks, shape, *csr, tie, tile_tie)
    del csr
    n_ties = int(np.count_nonzero(tie))
    cells = np.argwhere(tile_tie).astype(np.int64, order="C")  # C order: one compiled kernel
    n_tile_ties = int(np.count_nonzero(grid.index[tuple(cells.T)] < 0)) if len(cells) else 0
    if len(cells):
        # tiles first (coarse, 8 voxels a sweep), then voxels
        nxt = tile_tie.copy()
        for _ in range(4 * _TIE_SWEEPS):
            if _sgk.resolve_tile_ties(grid.index, grid.tile, cells, tile_tie, nxt) == 0:
                break
            tile_tie[...] = nxt
        del nxt
    del tile_tie, cells
    if n_ties:
        # w = 1/2 exactly: next to holes, open sheets inside a closed piece or
        # cards outside everything; take the sign of the resolved neighbours,
        # layer by layer inward
        nxt = np.empty_like(tie)
        for _ in range(_TIE_SWEEPS):
            if _sgk.resolve_ties(grid.index, grid.tile, grid.bricks, grid.coords, np.float32(band),
                                tie, nxt, _INSIDE_FLOOR * voxel) == 0:
                break
            tie, nxt = nxt, tie
        del nxt
    del tie
    n_specks = 0
    if len(coords):
        flip = np.empty(grid.bricks.shape, dtype=np.bool_)
        _sgk.find_specks(grid.index, grid.tile, grid.bricks, grid.coords, np.float32(band),
                        np.float32(_SPECK_VOXELS * voxel), flip)
        n_specks = int(np.count_nonzero(flip))
        if n_specks:
            _sgk.apply_flips(grid.bricks, flip, _INSIDE_FLOOR * voxel)
        del flip
    timings["sign"] = time.perf_counter() - t0
    _report(progress, "sign", 1.0)

    log.info(
        "fabrication grid: %d bricks, %.1f MB, %d/%d faces used, %d ties, %d specks; %s",
        grid.n_bricks, grid.nbytes / 1e6, n_used, n_clean, n_ties + n_tile_ties, n_specks,
        ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()),
    )
    return FabricationGrid(
        grid=grid,
        n_bricks=grid.n_bricks,
        nbytes=grid.nbytes,
        seconds=time.perf_counter() - t_start,
        n_faces_used=n_used,
        n_faces_input=n_in,
        n_faces_clean=int(n_clean),
        estimated_bytes=estimated,
        n_pairs=n_pairs,
        n_crossings=n_cross,
        n_specks=n_specks,
        n_ties=n_ties + n_tile_ties,
        timings=timings,
    )
