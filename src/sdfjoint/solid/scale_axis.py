"""Approximate scale axis of the fabrication solid (Miklos, Giesen, Pauly 2010).

§5.1 of Bächer et al. 2012 places each joint centre at the closest
intersection of the transition plane with the scale axis transform of the
fabrication mesh: the medial axis of the union of the medial balls grown by a
factor ``s``, shrunk back by ``1/s``. It has no small spurious branches, and
its points lie inside the solid.

Algorithm (lattice approximation)
---------------------------------
1. **Lattice.** Lattice points are the voxel centres ``k * (I, J, K)`` of the
   grid (step ``h = k * voxel``). They are kept in blocks of ``8**3`` lattice
   points; only blocks that overlap a surface brick or an inside tile of the
   grid are allocated, so memory grows with the solid's interior samples
   (about 20 bytes a point kept, some 50 bytes a point at the peak while the
   lattice is built, plus 4 bytes a block slot), not with the bounding box. A point is inside where the grid's value at it is negative.
2. **Exact distance.** ``d(x)`` and the closest surface point ``q(x)`` come
   from ``query.closest_grouped`` (exact distance to the mesh, the same as
   ``query.closest`` bit for bit; the grid is clamped at its band), one
   lattice block per group (it gathers the triangles near each block once), in
   chunks of whole blocks; the unit feature vector ``f(x) = (x - q) / d``.
3. **Medial points (ridges).** ``x`` is medial when some face neighbour
   ``y = x ± h e`` inside the solid has ``d(y) <= d(x)`` and a feature vector
   turned by at least ``phi`` (``f(x)·f(y) <= cos phi``): the closest points
   jump across the segment ``xy``, so a medial sheet crosses it, and the deeper
   of the two endpoints is kept. Points within half a voxel of the surface
   take no part (there the grid's sign and the mesh may disagree by a
   sliver; such balls are below the grid's resolution anyway). ``phi = max(angle, 2 acos(1/s))``: a medial
   sheet whose two closest points subtend ``2 alpha`` rises along itself at
   slope ``cos alpha``, so where ``2 alpha < 2 acos(1/s)`` the grown ball of
   each point lies in the grown ball of its uphill neighbour and the sheet is
   no part of the scale axis anyway. This removes, for instance, the spokes a
   faceted tube has towards its edges.
4. **Scale step.** Grow each medial ball to ``s d``, and keep the medial points
   whose grown ball lies in no other grown ball
   (``|x - y| + s d(x) <= s d(y)`` for no other medial ``y``): their centres
   approximate the medial axis of the union of the grown balls. Radii are
   reported unscaled (``d``, i.e. the grown radii divided by ``s``). The
   search visits blocks of medial points sorted by radius and prunes with the
   largest radius of each block.

Error bound (in lattice steps ``h = k * voxel``)
------------------------------------------------
* Where a medial *sheet* crosses a face edge of the lattice, the kept endpoint
  lies within ``1 h`` of the sheet.
* Around a medial *curve* (the axis of a round tube) the kept points lie
  within ``h / (2 sin(phi / 2))`` of it: 0.82 h for the default
  ``phi = 75°`` (``<= 1 h`` for ``phi >= 60°``). On a faceted tube whose
  faces turn by ``delta`` the closest-point directions are quantised and the
  bound is ``h / (2 sin((phi - delta) / 2))`` (0.90 h for 48 facets). In every
  lattice layer across a tube at least one point is kept (the four edges of
  the lattice cell around the curve subtend 360° together, so one of them at
  least 90° > phi + delta).
* Radii are exact distances at the kept lattice points; since ``d`` is
  1-Lipschitz they differ from the radius of the nearest true medial ball by
  at most the same ``1 h``.
* The containment test is exact for the sampled balls; a ball whose
  containment margin is below about ``(1 + s) h`` may be kept or dropped
  differently from the continuous scale axis. Sheets whose separation angle
  lies between ``2 acos(1/s)`` and ``angle`` are dropped (they are kept with
  ``angle=0``; then the curve bound is ``h / (2 sin(acos(1/s)))``, 1.2 h at
  s = 1.1): shallow ridges that rise along themselves at a slope between
  ``cos(angle / 2)`` and ``1/s``. Covering is tested among the medial points only.
* Convex edges of opening angle ``beta`` keep a branch towards the edge for
  ``s < 1 / sin(beta / 2)`` (1.41 for the 90° rim of a capped cylinder), as in
  the continuous scale axis.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ..grid._kernels import B as _GB
from ..grid._kernels import voxel_value
from ..errors import SettingsError

log = logging.getLogger(__name__)

_LB = 8  # lattice block edge (lattice points)
_LB3 = _LB ** 3
_CHUNK = 1 << 18  # points per exact-distance query


@dataclass
class ScaleAxis:
    """Points of the scale axis and their medial ball radii.

    Attributes
    ----------
    points : (N, 3) float64 ndarray
        Scale-axis points (mm), inside the solid.
    radii : (N,) float64 ndarray
        Radius of the medial ball at each point (mm, unscaled: the exact
        distance to the surface).
    scale : float
        Scale factor ``s`` of the transform.
    step : float
        Lattice step ``h`` (mm) the axis was computed on (its accuracy).
    stats : dict
        Counts and timings of the computation (for reports).
    """

    points: np.ndarray
    radii: np.ndarray
    scale: float
    step: float = 0.0
    stats: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(len(self.radii))


# --------------------------------------------------------------------------- #
# kernels
# --------------------------------------------------------------------------- #
@nb.njit(cache=True)
def _mark_blocks(index, tile, k, act):
    """Mark lattice blocks (8k voxels a side) overlapping a brick or an inside tile."""
    n0, n1, n2 = index.shape
    w = _LB * k  # voxels per lattice block
    for a in range(n0):
        for b in range(n1):
            for c in range(n2):
                if index[a, b, c] < 0 and tile[a, b, c] > 0:
                    continue
                # voxels a*B .. a*B+B-1 -> lattice blocks
                for ba in range((a * _GB) // w, (a * _GB + _GB - 1) // w + 1):
                    for bb in range((b * _GB) // w, (b * _GB + _GB - 1) // w + 1):
                        for bc in range((c * _GB) // w, (c * _GB + _GB - 1) // w + 1):
                            if ba < act.shape[0] and bb < act.shape[1] and bc < act.shape[2]:
                                act[ba, bb, bc] = 1


@nb.njit(cache=True, parallel=True)
def _inside_mask(index, tile, bricks, band, k, nl, bcoords, out, cnt):
    """out[slot, u, v, w] = 1 where the lattice point is inside (grid value < 0); cnt[slot]: how many."""
    for s in nb.prange(bcoords.shape[0]):
        c = 0
        for u in range(_LB):
            I = bcoords[s, 0] * _LB + u
            for v in range(_LB):
                J = bcoords[s, 1] * _LB + v
                for w in range(_LB):
                    K = bcoords[s, 2] * _LB + w
                    inside = 0
                    if I < nl[0] and J < nl[1] and K < nl[2]:
                        if voxel_value(index, tile, bricks, band, k * I, k * J, k * K) < 0:
                            inside = 1
                    out[s, u, v, w] = inside
                    c += inside
        cnt[s] = c


@nb.njit(cache=True, parallel=True)
def _number_samples(pid, bcoords, poff, lat):
    """Number the inside lattice points in block order, (u, v, w) within a block.

    pid (from :func:`_inside_mask`) becomes each point's number (-1 outside),
    lat[number] its lattice coordinates; block ``s`` numbers ``poff[s]`` on.
    """
    for s in nb.prange(bcoords.shape[0]):
        i = poff[s]
        for u in range(_LB):
            for v in range(_LB):
                for w in range(_LB):
                    if pid[s, u, v, w]:
                        pid[s, u, v, w] = i
                        lat[i, 0] = bcoords[s, 0] * _LB + u
                        lat[i, 1] = bcoords[s, 1] * _LB + v
                        lat[i, 2] = bcoords[s, 2] * _LB + w
                        i += 1
                    else:
                        pid[s, u, v, w] = -1


@nb.njit(cache=True, parallel=True)
def _count_negative(bricks):
    """Number of values below zero in ``bricks`` (NaN not counted)."""
    n = 0
    for b in nb.prange(bricks.shape[0]):
        c = 0
        for u in range(bricks.shape[1]):
            for v in range(bricks.shape[2]):
                for w in range(bricks.shape[3]):
                    if bricks[b, u, v, w] < 0:
                        c += 1
        n += c
    return n


@nb.njit(cache=True)
def _lattice_points(lat, origin, h, out):
    """out = origin + h * lat (world positions of lattice points, as numpy would round them)."""
    for i in range(lat.shape[0]):
        for a in range(3):
            out[i, a] = origin[a] + h * np.float64(lat[i, a])


@nb.njit(cache=True)
def _features(x, q, dist, d, f):
    """d = dist (0 where not finite), f = (x - q) / max(d, 1e-300) as float32."""
    for i in range(x.shape[0]):
        di = dist[i]
        if not np.isfinite(di):
            di = 0.0
        d[i] = di
        den = max(di, 1e-300)
        for a in range(3):
            f[i, a] = np.float32((x[i, a] - q[i, a]) / den)


@nb.njit(cache=True, inline="always")
def _lookup(bidx, pid, I, J, K):
    if I < 0 or J < 0 or K < 0:
        return -1
    a = I // _LB
    b = J // _LB
    c = K // _LB
    if a >= bidx.shape[0] or b >= bidx.shape[1] or c >= bidx.shape[2]:
        return -1
    s = bidx[a, b, c]
    if s < 0:
        return -1
    return pid[s, I - a * _LB, J - b * _LB, K - c * _LB]


@nb.njit(cache=True, parallel=True)
def _medial(bidx, pid, bcoords, d, f, cosphi, dmin, out):
    """Ridge test: a face neighbour no deeper, with closest points turned by >= phi.

    Points (and neighbours) within ``dmin`` of the surface take no part: there
    the grid's sign and the mesh may disagree by a sliver. Runs block by block
    (neighbours inside the block read directly, others through ``bidx``).
    """
    for s in nb.prange(bcoords.shape[0]):
        for u in range(_LB):
            for v in range(_LB):
                for w in range(_LB):
                    i = pid[s, u, v, w]
                    if i < 0:
                        continue
                    out[i] = False
                    if not d[i] > dmin:
                        continue
                    for e in range(6):
                        ax = e >> 1
                        sg = 1 if (e & 1) == 0 else -1
                        uu = u + (sg if ax == 0 else 0)
                        vv = v + (sg if ax == 1 else 0)
                        ww = w + (sg if ax == 2 else 0)
                        if 0 <= uu < _LB and 0 <= vv < _LB and 0 <= ww < _LB:
                            j = pid[s, uu, vv, ww]
                        else:
                            j = _lookup(bidx, pid, bcoords[s, 0] * _LB + uu, bcoords[s, 1] * _LB + vv,
                                        bcoords[s, 2] * _LB + ww)
                        if j < 0 or not d[j] > dmin:
                            continue
                        if d[j] > d[i] or (d[j] == d[i] and j < i):
                            continue
                        dot = f[i, 0] * f[j, 0] + f[i, 1] * f[j, 1] + f[i, 2] * f[j, 2]
                        if dot <= cosphi:
                            out[i] = True
                            break


@nb.njit(cache=True, parallel=True)
def _cover_blocks(mslot, rmin, bmax, bcoords, bidx, block_w, s, rmax, fill, off, out):
    """Blocks whose medial balls may contain a grown ball of medial block ``m``, largest first.

    For the ``m``-th block holding medial points (slot ``mslot[m]``, least
    radius ``rmin[m]``): the blocks ``j`` with ``bmax[j] > rmin[m]`` and a gap
    to it of at most ``s (bmax[j] - rmin[m])`` (any ball of ``j`` containing
    the grown ball of a point of ``m`` passes). With ``fill`` false only the
    counts go to ``off[m + 1]``; with it the slots go to ``out[off[m]:off[m + 1]]``,
    by decreasing ``bmax``.
    """
    n0, n1, n2 = bidx.shape
    for m in nb.prange(mslot.shape[0]):
        si = mslot[m]
        a0 = bcoords[si, 0]
        b0 = bcoords[si, 1]
        c0 = bcoords[si, 2]
        rm = rmin[m]
        nr = int(math.ceil(s * (rmax - rm) / block_w)) + 1
        far = s * (rmax - rm) * (1.0 + 1e-9) + 1e-9  # no block reaches farther
        k = off[m] if fill else 0
        k0 = k
        for a in range(max(a0 - nr, 0), min(a0 + nr + 1, n0)):
            gx = max(abs(a - a0) - 1, 0) * block_w
            if gx > far:
                continue
            for b in range(max(b0 - nr, 0), min(b0 + nr + 1, n1)):
                gy = max(abs(b - b0) - 1, 0) * block_w
                if gx * gx + gy * gy > far * far:
                    continue
                for c in range(max(c0 - nr, 0), min(c0 + nr + 1, n2)):
                    sl = bidx[a, b, c]
                    if sl < 0 or not bmax[sl] > rm:
                        continue
                    gz = max(abs(c - c0) - 1, 0) * block_w
                    reach = s * (bmax[sl] - rm) * (1.0 + 1e-9) + 1e-9
                    if gx * gx + gy * gy + gz * gz > reach * reach:
                        continue
                    if fill:
                        out[k] = sl
                    k += 1
        if fill:
            o = np.argsort(-bmax[out[k0:k]], kind="mergesort")
            out[k0:k] = out[k0:k][o]
        else:
            off[m + 1] = k


@nb.njit(cache=True, parallel=True)
def _uncovered(cen, rad, pm, boff, bmax, bcoords, coff, cslots, block_w, origin, s, out):
    """out[i] = no other grown ball B(c_j, s r_j) contains B(c_i, s r_i).

    Medial points come grouped by lattice block (block ``b`` holds points
    ``boff[b] .. boff[b + 1]``, by decreasing radius); ``bmax`` is each block's largest
    radius; ``cslots[coff[m]:coff[m + 1]]`` the blocks that may cover a point
    of medial block ``pm[i]`` (:func:`_cover_blocks`, by decreasing ``bmax``).
    B_i lies in B_j iff |c_i - c_j| <= s (r_j - r_i).
    """
    for i in nb.prange(cen.shape[0]):
        ri = rad[i]
        m = pm[i]
        covered = False
        for t in range(coff[m], coff[m + 1]):
            sl = cslots[t]
            gain = s * (bmax[sl] - ri)
            if gain <= 0.0:
                break
            lo0 = origin[0] + bcoords[sl, 0] * block_w
            dx = max(lo0 - cen[i, 0], 0.0, cen[i, 0] - (lo0 + block_w))
            lo1 = origin[1] + bcoords[sl, 1] * block_w
            dy = max(lo1 - cen[i, 1], 0.0, cen[i, 1] - (lo1 + block_w))
            lo2 = origin[2] + bcoords[sl, 2] * block_w
            dz = max(lo2 - cen[i, 2], 0.0, cen[i, 2] - (lo2 + block_w))
            lb2 = dx * dx + dy * dy + dz * dz
            if lb2 > gain * gain:
                continue
            for j in range(boff[sl], boff[sl + 1]):
                g = s * (rad[j] - ri)
                if g <= 0.0 or g * g < lb2:
                    break
                ex = cen[j, 0] - cen[i, 0]
                ey = cen[j, 1] - cen[i, 1]
                ez = cen[j, 2] - cen[i, 2]
                if ex * ex + ey * ey + ez * ez <= g * g:
                    covered = True
                    break
            if covered:
                break
        out[i] = not covered


# --------------------------------------------------------------------------- #
# driver
# --------------------------------------------------------------------------- #
def _default_step(grid, max_points: int) -> int:
    """Smallest lattice step ``k >= 2`` (voxels) with inside voxels / k**3 <= ``max_points``.

    The inside voxels are the inside tiles' and the negative brick voxels; they
    lie between the tiles' count and that plus every brick voxel, so the bricks
    are counted only when those two bounds give different steps.
    """
    def step(n_vox):
        k = 2
        while n_vox / k ** 3 > max_points:
            k += 1
        return k

    n_tiles = int(np.count_nonzero((grid.index < 0) & (grid.tile < 0))) * _GB ** 3
    k = step(n_tiles)
    if grid.n_bricks and step(n_tiles + int(grid.bricks.size)) != k:
        k = step(n_tiles + int(_count_negative(grid.bricks)))
    return k


def scale_axis(grid, query, *, scale: float = 1.1, step_voxels: int | None = None,
               angle: float = 75.0, max_points: int = 1_000_000) -> ScaleAxis:
    """Approximate scale axis of the solid of ``grid`` (see the module docstring).

    Parameters
    ----------
    grid : SparseGrid
        Fabrication grid (negative inside); decides which lattice points are inside.
    query : MeshQuery
        Exact distance to the fabrication surface (``query.closest_grouped``).
    scale : float, keyword-only
        Scale factor ``s >= 1`` of the transform (1 gives the medial axis).
    step_voxels : int, keyword-only
        Lattice step in voxels; by default the smallest step of at least 2
        voxels that keeps the interior samples at most ``max_points``.
    angle : float, keyword-only
        Smallest angle (degrees) between the closest-point directions of two
        neighbouring lattice points for a medial point (``phi`` above is the
        larger of this and ``2 acos(1/s)``).
    max_points : int, keyword-only
        Bound on the interior samples when choosing the default step. The
        default 1 M gives a step of 1 mm for a 150 mm fox at 0.25 mm voxels
        (0.8 mm at 0.1 mm voxels): joint centres are then refined on their
        plane to a quarter step with exact distances (:mod:`sdfjoint.rig.locate`),
        and the thin regions' radii are exact at the samples.

    Returns
    -------
    ScaleAxis
    """
    t_start = time.perf_counter()
    scale = float(scale)
    if not (np.isfinite(scale) and scale >= 1.0):
        raise SettingsError(f"the scale of the scale axis must be >= 1, got {scale}")
    angle = float(angle)
    if not (np.isfinite(angle) and 0.0 <= angle < 180.0):
        raise SettingsError(f"the medial angle must lie in [0, 180) degrees, got {angle}")
    if step_voxels is None:
        k = _default_step(grid, max_points)
    else:
        k = int(step_voxels)
        if k < 1:
            raise SettingsError(f"the scale-axis lattice step must be >= 1 voxel, got {step_voxels}")
    h = k * grid.voxel
    phi = max(math.radians(angle), 2.0 * math.acos(1.0 / scale))
    stats: dict = {"step_voxels": k, "step": h, "phi_deg": math.degrees(phi)}

    # ---------------------------------------------------------------- lattice
    t0 = time.perf_counter()
    shape = np.array(grid.shape, dtype=np.int64)
    nl = (shape + k - 1) // k
    nbl = tuple(int(x) for x in (nl + _LB - 1) // _LB)
    act = np.zeros(nbl, dtype=np.uint8)
    _mark_blocks(grid.index, grid.tile, k, act)
    bcoords = np.argwhere(act).astype(np.int64)
    del act
    bidx = np.full(nbl, -1, dtype=np.int32)
    bidx[bcoords[:, 0], bcoords[:, 1], bcoords[:, 2]] = np.arange(len(bcoords), dtype=np.int32)
    pid = np.empty((len(bcoords), _LB, _LB, _LB), dtype=np.int32)
    # the samples are in block order: block b holds samples poff[b] .. poff[b + 1]
    poff = np.zeros(len(bcoords) + 1, dtype=np.int64)
    if len(bcoords):
        _inside_mask(grid.index, grid.tile, grid.bricks, np.float32(grid.band), k, nl, bcoords, pid,
                     poff[1:])
    np.cumsum(poff, out=poff)
    n = int(poff[-1])
    lat = np.empty((n, 3), dtype=np.int32)
    if len(bcoords):
        _number_samples(pid, bcoords, poff, lat)
    stats.update(n_blocks=int(len(bcoords)), n_samples=int(n))
    stats["t_lattice"] = time.perf_counter() - t0
    if n == 0:
        return ScaleAxis(np.zeros((0, 3)), np.zeros(0), scale, h, stats)

    # --------------------------------------------------------- exact distance
    t0 = time.perf_counter()
    d = np.empty(n, dtype=np.float64)
    f = np.empty((n, 3), dtype=np.float32)
    origin = np.asarray(grid.origin, dtype=np.float64)
    b0 = 0
    while b0 < len(bcoords):
        # whole blocks, about _CHUNK samples: each block is one group of the query
        b1 = max(b0 + 1, int(np.searchsorted(poff, poff[b0] + _CHUNK, side="right")) - 1)
        s0, s1 = int(poff[b0]), int(poff[b1])
        x = np.empty((s1 - s0, 3))
        _lattice_points(lat[s0:s1], origin, h, x)
        dist, q, _ = query.closest_grouped(x, poff[b0:b1 + 1] - s0)
        _features(x, q, dist, d[s0:s1], f[s0:s1])
        b0 = b1
    stats["t_distance"] = time.perf_counter() - t0

    # ----------------------------------------------------------------- medial
    t0 = time.perf_counter()
    med = np.empty(n, dtype=np.bool_)
    _medial(bidx, pid, bcoords, d, f, math.cos(phi), 0.5 * grid.voxel, med)
    del f, pid
    mi = np.flatnonzero(med)
    del med
    cen = grid.origin + h * lat[mi].astype(np.float64)
    rad = d[mi]
    mlat = lat[mi]
    del d, lat
    stats["n_medial"] = int(len(mi))
    stats["t_medial"] = time.perf_counter() - t0

    # ------------------------------------------------------------- scale step
    t0 = time.perf_counter()
    cblk = (mlat // _LB).astype(np.int64)
    mslot = bidx[cblk[:, 0], cblk[:, 1], cblk[:, 2]].astype(np.int64)
    order = np.lexsort((-rad, mslot)).astype(np.int64)
    boff = np.zeros(len(bcoords) + 1, dtype=np.int64)
    np.add.at(boff, mslot + 1, 1)
    np.cumsum(boff, out=boff)
    bmax = np.full(len(bcoords), -np.inf)
    np.maximum.at(bmax, mslot, rad)
    keep = np.empty(len(mi), dtype=np.bool_)
    if len(mi):
        # blocks' corner: the lattice block (a, b, c) spans world
        # origin + h (8a - 1/2) .. origin + h (8a + 8 - 1/2)
        borigin = grid.origin - 0.5 * h
        mslot_u = np.flatnonzero(boff[1:] > boff[:-1])  # blocks holding medial points
        rmin = rad[order[boff[mslot_u + 1] - 1]]  # each block's points by decreasing radius
        pm = np.empty(len(bcoords), dtype=np.int64)
        pm[mslot_u] = np.arange(len(mslot_u))
        coff = np.zeros(len(mslot_u) + 1, dtype=np.int64)
        rmax = float(rad.max())
        _cover_blocks(mslot_u, rmin, bmax, bcoords, bidx, _LB * h, scale, rmax, False, coff, coff)
        np.cumsum(coff, out=coff)
        cslots = np.empty(int(coff[-1]), dtype=np.int64)
        _cover_blocks(mslot_u, rmin, bmax, bcoords, bidx, _LB * h, scale, rmax, True, coff, cslots)
        keep_o = np.empty(len(mi), dtype=np.bool_)
        _uncovered(np.ascontiguousarray(cen[order]), np.ascontiguousarray(rad[order]), pm[mslot[order]],
                   boff, bmax, bcoords, coff, cslots, _LB * h, borigin, scale, keep_o)
        keep[order] = keep_o
    stats["t_scale"] = time.perf_counter() - t0
    stats["n_axis"] = int(keep.sum())
    stats["seconds"] = time.perf_counter() - t_start
    log.info("scale axis (s %.2f, step %.3g mm): %d samples, %d medial, %d on the axis; %.2f s",
             scale, h, n, len(mi), stats["n_axis"], stats["seconds"])
    return ScaleAxis(np.ascontiguousarray(cen[keep]), np.ascontiguousarray(rad[keep]), scale, h, stats)


def axis_point_on_plane(axis: ScaleAxis, p, n, *, tol: float,
                        max_distance: float | None = None) -> int | None:
    """Index of the scale-axis point closest to ``p`` within ``tol`` of the plane (p, n).

    Points with ``|(x - p)·n| <= tol`` (``n`` need not be unit) are candidates;
    with ``max_distance`` only those within that distance of ``p`` count.
    Returns None when no axis point qualifies (the plane meets no axis point
    inside the body).
    """
    pts = np.asarray(axis.points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return None
    p = np.asarray(p, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    rel = pts - p
    ok = np.abs(rel @ n) <= tol
    d2 = np.einsum("ij,ij->i", rel, rel)
    if max_distance is not None:
        ok &= d2 <= float(max_distance) ** 2
    if not ok.any():
        return None
    cand = np.flatnonzero(ok)
    return int(cand[int(np.argmin(d2[cand]))])


@dataclass
class ThinRegion:
    """A stretch of the solid whose cross-section is below A_min (§4), located by the scale axis.

    ``area`` is π r² of the thinnest medial ball found there: the cross-section
    of a tube of that radius (an upper bound for flat pieces, whose medial balls
    are as thin as the piece). ``kind`` is "neck" when the stretch joins two or
    more thicker parts of the axis (a slim neck that carries load, the paper's
    example) and "tip" when it only ends one (an ear's tip, a flat fin's edge).
    """

    point: np.ndarray
    radius: float
    area: float
    points: int
    kind: str = "neck"


def thin_regions(axis: ScaleAxis, a_min: float) -> list[ThinRegion]:
    """Stretches of the scale axis whose medial balls have π r² < a_min (§4): necks first, thinnest first.

    Axis points below the threshold are grouped when they lie within two
    lattice steps of each other (scipy's sparse connected components); each
    group is reported at its thinnest ball, as a "neck" when thicker axis
    points of two or more separate groups lie next to it, else as a "tip".
    sdfjoint does not thicken them: the paper leaves the input's own strength alone.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(axis.points) == 0 or a_min <= 0:
        return []
    is_thin = math.pi * axis.radii ** 2 < a_min
    if not is_thin.any():
        return []
    reach = 2.0 * (axis.step if axis.step > 0 else float(np.median(axis.radii)))

    def groups(idx):
        n = len(idx)
        pairs = cKDTree(axis.points[idx]).query_pairs(reach, output_type="ndarray")
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) \
            else coo_matrix((n, n))
        return connected_components(g, directed=False)[1]

    thin = np.flatnonzero(is_thin)
    thick = np.flatnonzero(~is_thin)
    lab = groups(thin)
    thick_lab = groups(thick) if len(thick) else np.zeros(0, dtype=np.int64)
    thick_tree = cKDTree(axis.points[thick]) if len(thick) else None
    out = []
    for c in range(int(lab.max()) + 1):
        members = thin[lab == c]
        k = members[int(np.argmin(axis.radii[members]))]
        r = float(axis.radii[k])
        sides = 0
        if thick_tree is not None:
            near = thick_tree.query_ball_point(axis.points[members], reach)
            touched = {int(thick_lab[j]) for lst in near for j in lst}
            sides = len(touched)
        out.append(ThinRegion(axis.points[k].copy(), r, math.pi * r * r, int(len(members)),
                              "neck" if sides >= 2 else "tip"))
    out.sort(key=lambda t: (t.kind != "neck", t.area))
    return out
