"""Floating pieces of the fabrication solid (§3.1): list, drop or attach them.

A *floating piece* is any connected body of the solid (values < 0,
6-connected voxels, see :mod:`sdfjoint.grid.labels`) other than the largest one,
the *main body*. :func:`handle_floating` lists them and, by option,

* ``"keep"``   leaves the grid as it is;
* ``"drop"``   sets each piece's inside voxels outside (their absolute value,
  so the field stays a plausible distance with no zero crossing there; inside
  tiles of the piece become outside tiles), leaving one body;
* ``"auto"``   (the default) fuses each piece within ``fuse_gap`` (the
  clearance d) of the solid with a strut, as ``"attach"`` does, drops the
  remaining pieces smaller than ``min_volume`` (too small to print, see
  :func:`min_printable_volume`) and keeps the rest as parts of their own;
* ``"attach"`` joins each piece to the rest of the solid with a capsule strut
  of radius ``strut_radius`` between the closest pair of inside voxels (SDF
  union = min, on the bricks the capsule's band touches). Pieces are joined
  in order of their gap to the solid built so far (Prim's order: main body
  first, then whatever has been attached), so a piece may hang from another
  piece that is itself attached; a piece whose gap to that solid exceeds
  ``max_gap`` is dropped instead.

Gaps are estimated on the grid from the *surface voxels* (inside voxels with
``|value| < voxel``): for a pair of such voxels ``a, b`` the gap is
``|a - b| - |v_a| - |v_b|`` (each voxel lies ``|v|`` inside its surface),
clipped at 0; accurate to a fraction of a voxel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import _floating_kernels as _fk
from ..errors import SettingsError
from ..grid.sparse import BRICK, SparseGrid
from ..grid.labels import Components, components, set_bodies_outside
from ..mesh._winding_kernels import csr_from_keys

MODES = ("auto", "keep", "drop", "attach")
_CHUNK = 4096  # bricks per chunk when expanding labels (bounded temporaries)


@dataclass
class FloatingPiece:
    """One body of the solid that does not touch the main body.

    Attributes
    ----------
    body : int
        Body index in :func:`sdfjoint.grid.labels.components` of the input grid
        (0 is the main body, so pieces are 1, 2, ... largest first).
    voxels : int
        Inside voxels of the piece.
    volume_mm3 : float
        ``voxels * voxel**3``.
    centre : (3,) float ndarray
        A point inside the piece (mm; a voxel centre).
    distance_mm : float
        Approximate gap (mm) between the piece and the main body.
    action : str
        ``"kept"``, ``"dropped"``, ``"attached"`` or ``"fused"`` (``"auto"``'s strut).
    reason : str
        Why (``"auto"``): within the fuse gap, smaller than the least printable
        volume, or a part of its own.
    attached_to : int or None
        For ``"attached"``: the body the strut goes to (0 = main body).
    strut : (2, 3) float ndarray or None
        For ``"attached"``: the strut's end points (mm), on the piece then on the other body.
    """

    body: int
    voxels: int
    volume_mm3: float
    centre: np.ndarray
    distance_mm: float
    action: str
    attached_to: int | None = None
    strut: np.ndarray | None = None
    reason: str = ""


def min_printable_volume(min_area: float, d: float) -> float:
    """Least volume (mm³) of a loose piece worth printing: a ball of cross-section A_min.

    A piece smaller than a ball of radius ``max(sqrt(A_min / pi), d)`` holds no
    cross-section as strong as the printer profile asks of a joint (A_min,
    §4, §6) and is about the size of the clearance gaps it would have to be
    cleaned out of; such specks (eyes, lashes, hair tips modelled apart) are
    dropped rather than printed as parts nobody can keep.
    """
    r = max(math.sqrt(max(float(min_area), 0.0) / math.pi), float(d))
    return 4.0 / 3.0 * math.pi * r ** 3


# ----------------------------------------------------------------- helpers
def _surface_voxels(grid: SparseGrid, comps: Components):
    """Surface voxels of every body: world points (N, 3), |values| (N,), bodies (N,).

    Surface voxels are inside voxels with ``|value| < voxel``; a body that has
    none (cannot happen on a proper SDF) is represented by all its brick voxels.
    """
    from ..grid import _label_kernels as _lk

    B = BRICK
    K = grid.n_bricks
    lo = grid.brick_lo_world()
    ijk = np.indices((B, B, B)).reshape(3, -1).T.astype(np.float64) * grid.voxel
    near = np.float32(grid.voxel)
    cnt = np.zeros(K, dtype=np.int64)
    if K:
        _lk.surface_voxel_counts(grid.bricks, comps.local, near, cnt)
    start = np.zeros(K + 1, dtype=np.int64)
    np.cumsum(cnt, out=start[1:])
    n = int(start[-1])
    P, V, Bd = np.empty((n, 3)), np.empty(n), np.empty(n, dtype=np.int64)
    if n:
        _lk.surface_voxel_fill(grid.bricks, comps.local, near, start, np.ascontiguousarray(lo),
                               float(grid.voxel), comps.offset, comps.node_body.astype(np.int64), P, V, Bd)
    present = np.zeros(comps.count, dtype=bool)
    present[Bd] = True
    missing = np.flatnonzero(~present)  # ascending, as np.setdiff1d (no sort of Bd)
    if len(missing):  # fall back to all inside brick voxels, then to a representative point
        extra_p, extra_v, extra_b = [], [], []
        for s0 in range(0, K, _CHUNK):
            lab = comps.local[s0:s0 + _CHUNK].reshape(-1, B ** 3)
            s, q = np.nonzero(lab >= 0)
            body = comps.node_body[comps.offset[s0 + s] + lab[s, q]]
            ok = np.isin(body, missing)
            extra_p.append(lo[s0 + s[ok]] + ijk[q[ok]])
            extra_v.append(np.zeros(int(ok.sum())))
            extra_b.append(body[ok])
        rep = comps.representative_points()
        extra_p.append(rep[missing])
        extra_v.append(np.zeros(len(missing)))
        extra_b.append(missing)
        P = np.concatenate([P] + extra_p)
        V = np.concatenate([V] + extra_v)
        Bd = np.concatenate([Bd] + extra_b)
    return P, V, Bd


class _Body:
    """Surface voxels of one body, with a lazily built KD-tree."""

    def __init__(self, pts: np.ndarray, vals: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        self.pts = pts
        self.vals = vals
        self.lo = lo  # the box of pts
        self.hi = hi
        self._tree: cKDTree | None = None

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.pts)
        return self._tree

    def box_gap(self, other: "_Body") -> float:
        d = np.maximum(0.0, np.maximum(self.lo - other.hi, other.lo - self.hi))
        return float(np.linalg.norm(d))


def _gap(piece: _Body, other: _Body, k: int = 8):
    """Approximate gap (mm) between two bodies and the closest pair of inside voxel centres.

    The smaller body's surface voxels are looked up in the larger body's
    KD-tree (built once per body and kept, so many specks beside one big
    body cost one tree), ``k`` nearest each, with a margin as upper bound;
    the margin doubles until some pair lies within it. Returns
    ``(gap, point on piece, point on other)``.
    """
    swap = len(piece.pts) > len(other.pts)
    small, big = (other, piece) if swap else (piece, other)
    margin = max(1.0, 2.0 * piece.box_gap(other) + 1.0)
    span = float(np.linalg.norm(np.maximum(other.hi, piece.hi) - np.minimum(other.lo, piece.lo))) + 1.0
    kk = min(k, len(big.pts))
    while True:
        d, j = big.tree.query(small.pts, k=kk, distance_upper_bound=margin)
        d = d.reshape(len(small.pts), kk)
        j = j.reshape(len(small.pts), kk)
        ok = np.isfinite(d)
        if ok.any():
            g = np.where(ok, d - small.vals[:, None] - big.vals[np.where(ok, j, 0)], np.inf)
            a, b = np.unravel_index(int(np.argmin(g)), g.shape)
            ps, pb = small.pts[a], big.pts[j[a, b]]
            return (max(0.0, float(g[a, b])),) + ((pb, ps) if swap else (ps, pb))
        if margin > span:
            return float("inf"), piece.pts[0], other.pts[0]
        margin *= 2.0


def _capsule_bricks(grid: SparseGrid, a: np.ndarray, b: np.ndarray, reach: float) -> np.ndarray:
    """Coordinates of the bricks (not inside tiles) within ``reach`` mm of segment ab."""
    B = BRICK
    nbr = np.array(grid.index.shape)
    lo = np.floor((np.minimum(a, b) - reach - grid.origin) / (grid.voxel * B)).astype(np.int64)
    hi = np.floor((np.maximum(a, b) + reach - grid.origin) / (grid.voxel * B)).astype(np.int64)
    lo = np.clip(lo, 0, nbr - 1)
    hi = np.clip(hi, 0, nbr - 1)
    axes = [np.arange(lo[i], hi[i] + 1) for i in range(3)]
    bc = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # distance from the segment to each brick's centre, less its half-diagonal
    half = 0.5 * (B - 1) * grid.voxel
    centre = grid.origin + grid.voxel * B * bc + half
    d = _segment_distance(centre, a, b)
    bc = bc[d <= reach + half * math.sqrt(3.0) + 1e-9]
    inside_tile = (grid.index[bc[:, 0], bc[:, 1], bc[:, 2]] < 0) & (grid.tile[bc[:, 0], bc[:, 1], bc[:, 2]] < 0)
    return bc[~inside_tile]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = float(ab @ ab)
    t = np.zeros(p.shape[:-1]) if L2 == 0 else np.clip(((p - a) @ ab) / L2, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def union_capsules(grid: SparseGrid, segments, radius) -> SparseGrid:
    """A copy of ``grid`` united with capsules of ``radius`` mm around segments ``[(a, b), ...]``.

    ``radius`` is one radius for every segment or a sequence of one per segment.

    Evaluated on the bricks within ``radius + band`` of each segment (tiles
    there are allocated, one copy of the pool for all segments); voxels farther
    away are unchanged.
    """
    segs = [(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)) for a, b in segments]
    radii = [float(radius)] * len(segs) if np.ndim(radius) == 0 else [float(r) for r in radius]
    per = [_capsule_bricks(grid, a, b, r + grid.band) for (a, b), r in zip(segs, radii)]
    allbc = np.concatenate(per) if per else np.zeros((0, 3), dtype=np.int64)
    out = grid.copy_with(allbc)
    B = BRICK
    ijk = np.indices((B, B, B)).transpose(1, 2, 3, 0).astype(np.float64) * out.voxel
    band = np.float32(out.band)
    lo_world = out.brick_lo_world()
    for (a, b), bc, radius in zip(segs, per, radii):
        slots = out.index[bc[:, 0], bc[:, 1], bc[:, 2]].astype(np.int64)
        for q0 in range(0, len(slots), 256):
            sl = slots[q0:q0 + 256]
            pts = lo_world[sl][:, None, None, None, :] + ijk[None]
            cap = np.clip(_segment_distance(pts, a, b) - radius, -band, band).astype(np.float32)
            out.bricks[sl] = np.minimum(out.bricks[sl], cap)
    out.compact()
    return out


# -------------------------------------------------------------------- main
def handle_floating(grid: SparseGrid, *, mode: str = "auto", strut_radius: float,
                    max_gap: float | None = None, comps: Components | None = None,
                    fuse_gap: float | None = None, min_volume: float = 0.0,
                    ) -> tuple[SparseGrid, list[FloatingPiece]]:
    """List the solid's floating pieces and fuse, keep, drop or attach them (see the module doc).

    Parameters
    ----------
    grid : SparseGrid
        The fabrication solid (not modified).
    mode : {"auto", "keep", "drop", "attach"}
    strut_radius : float
        Radius (mm) of the struts ``"attach"`` adds, and the most ``"auto"``
        gives one (there a strut is no wider than a ball of the piece's own
        volume); below ``voxel * sqrt(3) / 2`` a strut could miss the
        lattice, so that is the least radius used.
    max_gap : float, optional
        With ``"attach"``: pieces whose gap to the solid exceeds it are dropped.
    comps : Components, optional
        ``components(grid)`` when the caller has it already.
    fuse_gap : float, optional
        With ``"auto"``: pieces at most this far (mm) from the solid are fused
        to it; the clearance d is the natural value (a narrower gap would not
        print open anyway). Required with ``"auto"``.
    min_volume : float
        With ``"auto"``: pieces not fused and smaller than this (mm³) are
        dropped (:func:`min_printable_volume`).

    Returns
    -------
    (grid, pieces)
        The resulting grid (``grid`` itself when nothing changes, otherwise a
        new grid) and one :class:`FloatingPiece` per piece, by body index.
    """
    if mode not in MODES:
        raise SettingsError(f"floating pieces: mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not (strut_radius > 0):
        raise SettingsError(f"floating pieces: strut radius must be > 0 mm, got {strut_radius}")
    if max_gap is not None and not (max_gap >= 0):
        raise SettingsError(f"floating pieces: max gap must be >= 0 mm, got {max_gap}")
    if mode == "auto" and not (fuse_gap is not None and fuse_gap >= 0):
        raise SettingsError(f"floating pieces: the fuse gap must be >= 0 mm, got {fuse_gap}")
    if not (min_volume >= 0):
        raise SettingsError(f"floating pieces: the least volume must be >= 0 mm³, got {min_volume}")
    if comps is None:
        comps = components(grid)
    if comps.count <= 1:  # nothing floats: no copy of the pool, no relabelling by the caller
        return grid, []

    P, V, Bd = _surface_voxels(grid, comps)
    # a stable sort by body (counting sort): np.argsort(Bd, kind="stable")
    cuts, order = csr_from_keys(Bd, np.arange(len(Bd), dtype=np.int64), comps.count)
    Pg, Vg = np.empty_like(P), np.empty_like(V)
    lo, hi = np.empty((comps.count, 3)), np.empty((comps.count, 3))
    _fk.gather_boxes(P, V, order, cuts, Pg, Vg, lo, hi)
    del P, V, Bd, order
    bodies = [_Body(Pg[cuts[i]:cuts[i + 1]], Vg[cuts[i]:cuts[i + 1]], lo[i], hi[i])
              for i in range(comps.count)]
    centres = comps.representative_points()

    # gap to the main body, with the closest pair (the first partner in Prim's order)
    best = {}
    for i in range(1, comps.count):
        gp, pa, pb = _gap(bodies[i], bodies[0])
        best[i] = (gp, 0, pa, pb)
    pieces = {
        i: FloatingPiece(body=i, voxels=int(comps.voxels[i]),
                         volume_mm3=float(comps.voxels[i]) * grid.voxel ** 3,
                         centre=centres[i].copy(), distance_mm=best[i][0], action="kept")
        for i in range(1, comps.count)
    }

    if mode == "keep":
        return grid, [pieces[i] for i in sorted(pieces)]

    if mode == "drop":
        out = grid.copy()
        set_bodies_outside(out, comps, np.arange(1, comps.count))
        for p in pieces.values():
            p.action = "dropped"
        return out, [pieces[i] for i in sorted(pieces)]

    # attach, and auto's fusing: Prim's order over the pieces, from the main body
    least = grid.voxel * math.sqrt(3.0) / 2.0 + 1e-6
    limit = fuse_gap if mode == "auto" else max_gap
    remaining = set(pieces)
    struts, radii = [], []
    while remaining:
        i = min(remaining, key=lambda n: (best[n][0], n))
        gp, partner, pa, pb = best[i]
        if limit is not None and gp > limit:
            break  # every remaining piece is farther than the limit from the solid
        remaining.discard(i)
        p = pieces[i]
        p.attached_to = int(partner)
        p.strut = np.stack([pa, pb])
        if mode == "auto":
            p.action, p.reason = "fused", f"within {limit:g} mm of the solid"
            own = (3.0 * p.volume_mm3 / (4.0 * math.pi)) ** (1.0 / 3.0)
            radii.append(max(min(float(strut_radius), own), least))
        else:
            p.action = "attached"
            radii.append(max(float(strut_radius), least))
        struts.append((pa, pb))
        for n in remaining:  # the solid grew by piece i: update the others' gaps
            if bodies[n].box_gap(bodies[i]) >= best[n][0]:
                continue
            g2, qa, qb = _gap(bodies[n], bodies[i])
            if g2 < best[n][0]:
                best[n] = (g2, i, qa, qb)
    if mode == "auto":
        drop = []
        for n in sorted(remaining):
            p = pieces[n]
            if p.volume_mm3 < min_volume:
                p.action, p.reason = "dropped", f"smaller than {min_volume:.3g} mm³, too small to print"
                drop.append(n)
            else:
                p.reason = "a part of its own"
        drop = np.array(drop, dtype=np.int64)
    else:
        drop = np.array(sorted(remaining), dtype=np.int64)
        for n in drop:
            pieces[int(n)].action = "dropped"
    if not len(drop) and not struts:
        return grid, [pieces[i] for i in sorted(pieces)]
    out = grid.copy()
    set_bodies_outside(out, comps, drop)
    if struts:
        out = union_capsules(out, struts, radii)
    return out, [pieces[i] for i in sorted(pieces)]
