"""Does a carved joint move through its range, and only its range, and hold its part? (§5.2, §5.3)

Checks one joint on the carved grid (negative inside, mm), generic over joint
types: the joint class supplies its range and play, this module moves voxels.

* The grid is read as a dense box around the joint centre c, of half-size
  ``joint.motion_radius`` (where its parts meet over the range; default and
  at most 1.25 r_max) plus 4 voxels; each voxel of the box gets the print's
  body from the labelling of :func:`sdfjoint.grid.labels.components`. The child
  and parent are the bodies of ``hull.child_point()`` / ``hull.parent_point()``.
* The child's surface shell (voxel centres x inside the child within 2.5 voxels
  of its surface, away from the friction bumps: their interference with the
  socket wall is the design) is moved rigidly. Each x carries the ball
  B(x, δ) ⊂ child, δ = −F(x) its stored depth; the *overlap* of a pose is
  ``max(δ − F_parent(x'))`` over the moved points x' (trilinear), in voxels:
  how far the moved child reaches into the parent (a lower bound of it). At
  rest it is <= −d. F_parent is the parent's own signed distance on the
  block: its stored values inside it; outside it (in the gap, inside the
  child) ``min |x − p| + F(p)`` over the parent's boundary voxels p, an upper
  bound of the distance within a fraction of a voxel (the ball B(p, −F(p))
  lies in the parent), out to a voxel past the shell's depth and past d + 1
  voxel (a value there that no shell point's depth exceeds). (A constant
  band value there would hide a contact less than a voxel deep at an edge:
  trilinear reads between the lip's rim and its outside would stay positive.)
  The poses run in a numba kernel (:mod:`sdfjoint.checks._motion_kernels`), poses
  in parallel. A pose reads only the points that can count: the parent's
  field is bounded below per bin of (ρ, z) about c (ρ = |x' − c|, z along
  a common axis of the rotations or n; ``JointParts._floor_table``), so a
  point whose bound δ − F_lower(x') is at most the pose's maximum so far (or
  0) is skipped; turns about c keep ρ, so most of a ball's shell is never
  read, and a shift skips the points it leaves within their safe radius.
  The overlaps are those of reading every point (``_depths(...,
  reference=True)``); the field is made first out to 12 voxels past the
  kept sphere (what the check's poses read), the box's corners on demand.
* **range**: every rotation of ``joint.range_rotations(a, n, f, step)``'s
  ``inside`` set (about c) overlaps by at most ``tolerance`` voxels;
  **beyond**: every rotation of its ``beyond`` set overlaps by more;
* **capture**: moved along each of 26 directions w by the play the joint
  allows (``joint.capture_play(w, a, n, f)``; d where the class has none) plus
  1.5 voxels, the child overlaps the parent by at least ``CAPTURE_VOXELS``:
  it cannot slide out (a contact on the lip's rim, an edge, grows slower
  than one on the cavity wall: about 0.5 voxel per voxel moved);
* **gap**: at rest the two parts are at least d − 1 voxel apart (voxel-centre
  distance to the nearest parent voxel, from the same scatter as F_parent).

``step`` defaults to 2.5 voxels at the joint's contact radius
(``joint.contact_radius``, else r_max): the angle at which the range's limit
surfaces move by 2.5 voxels, so that one step beyond the clearance d the
overlap is measurable.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numba as nb
import numpy as np
from scipy import ndimage

from . import _motion_kernels as _mk
from ..tolerances import tol

#: moved child points deeper than this (voxels) inside the parent count as overlap
TOLERANCE_VOXELS = tol.motion_voxels
#: a capture translation must reach at least this deep (voxels) into the parent
CAPTURE_VOXELS = tol.capture_voxels
#: the moved child points: inside the child within this many voxels of its surface
SHELL_VOXELS = 2.5
#: width (voxels) of the radial bins of the parent field's lower bound (JointParts._floor_table)
_BIN = 0.5
#: the distance (voxels) from a point of a cell to the cell's corners, at most (with a margin)
_DIAG = math.sqrt(3.0) + 1e-6
#: the parent's field is first made exact out to this many voxels past the kept sphere's radius
_CORE = 12.0


@dataclass
class JointMotion:
    """Result of :func:`check_joint_motion` (overlaps in voxels, gap in mm)."""

    separated: bool
    range_ok: bool
    beyond_ok: bool
    capture_ok: bool
    gap_ok: bool
    worst_inside_overlap: float
    least_beyond_overlap: float
    least_capture_overlap: float
    min_gap_mm: float
    n_inside: int
    n_beyond: int
    n_capture: int
    step_deg: float
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.separated and self.range_ok and self.beyond_ok and self.capture_ok and self.gap_ok

    def as_dict(self) -> dict:
        out = asdict(self)
        out["ok"] = self.ok
        return out


def _fibonacci(m: int) -> np.ndarray:
    k = np.arange(m) + 0.5
    z = 1 - 2 * k / m
    ph = math.pi * (1 + math.sqrt(5)) * k
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(ph), s * np.sin(ph), z], axis=1)


def _within(pts: np.ndarray, centres: np.ndarray, r: float) -> np.ndarray:
    """``np.linalg.norm(pts[:, None] - centres[None], axis=2).min(axis=1) <= r``, numpy's own
    arithmetic where a point is within rounding of r, a numba pass elsewhere (no (N, k, 3) array)."""
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    centres = np.ascontiguousarray(centres, dtype=np.float64)
    code = _mk.within(pts, centres, float(r), 1e-9 * max(1.0, abs(float(r))))
    out = code == 1
    tie = np.flatnonzero(code == 2)
    if len(tie):
        out[tie] = np.linalg.norm(pts[tie][:, None, :] - centres[None], axis=2).min(axis=1) <= r
    return out


class _Block:
    """A dense box of the carved grid around c, labelled by part."""

    def __init__(self, grid, comps, center, half):
        self.grid = grid
        vox = grid.voxel
        lo = np.floor(grid.world_to_voxel(center - half)).astype(np.int64) - 2
        hi = np.ceil(grid.world_to_voxel(center + half)).astype(np.int64) + 3
        self.lo = lo
        self.vals = grid.dense(tuple(lo), tuple(hi - lo))
        g = comps.grid
        # int16 labels where the print has fewer than 32767 bodies: the box is the largest
        # thing the checks hold (a 150 mm character's head joint at 0.1 mm: ~57 M voxels)
        small = len(comps.node_body) == 0 or int(comps.node_body.max()) < np.iinfo(np.int16).max
        self.body = np.empty(tuple(int(x) for x in hi - lo), dtype=np.int16 if small else np.int32)
        _mk.block_bodies(g.index, g.tile, comps.local, comps.offset, comps.tile_node,
                         comps.node_body, lo, self.body)
        self.vox = vox
        self._grown = None

    def parts_at(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Trilinear signed distance and part (body, -1 outside) at world points (N, 3).

        The part is the nearest voxel's, with labels grown by one voxel into the
        outside so that points just inside a surface between voxel centres get
        their part (parts are more than one voxel apart where the gap d holds).
        """
        if self._grown is None:
            idx = ndimage.distance_transform_edt(self.body < 0, return_distances=False,
                                                 return_indices=True)
            grown = self.body[tuple(idx)]
            near = ndimage.binary_dilation(self.body >= 0, iterations=1)
            self._grown = np.where(near, grown, -1)
        co = self.coords(pts)
        v = ndimage.map_coordinates(self.vals, co, order=1, mode="nearest")
        ijk = np.clip(np.round(co).astype(np.int64).T, 0, np.array(self.body.shape) - 1)
        return v, self._grown[tuple(ijk.T)]

    def world(self, ijk):
        return self.grid.voxel_to_world(ijk + self.lo)

    def coords(self, pts):
        return (self.grid.world_to_voxel(pts) - self.lo).T


class JointParts:
    """The child and parent of one joint around its centre, ready to be moved (module docstring).

    ``parts_at`` reads the grid's distance and part at points; ``overlap``
    moves the child's surface shell rigidly about c and says how deep (voxels)
    it lands inside the parent; ``gap`` is the at-rest distance between them.
    """

    def __init__(self, carved, comps, hull):
        self.hull = hull
        self.vox = float(carved.voxel)
        loc = hull.location
        self.c = np.asarray(loc.center, dtype=np.float64)
        reach = float(hull.joint.motion_radius)
        self.half = min(reach, 1.25 * loc.r_max) + 4 * self.vox
        self.child = int(comps.body_of_points(hull.child_point())[0])
        self.parent = int(comps.body_of_points(hull.parent_point())[0])
        self.separated = self.child >= 0 and self.parent >= 0 and self.child != self.parent
        self._tables = {}
        self._sorted = {}
        self._pts_cache = {}
        self._reach = {}
        self._last_axis = None
        if not self.separated:
            return
        vox = self.vox
        # the parent's own signed distance (negative inside it) and the voxel-centre distance to
        # it, out to ``far``: a voxel past the shell's depth (no point farther can reach the parent)
        # and past d + 1 voxel (the rest gap's voxel-centre distance); ``far`` beyond
        self.far = max(SHELL_VOXELS + 1, float(hull.joint.d) / vox + 1) * vox
        # the child's surface shell: (body == child) & (vals > −SHELL vox)
        above = np.float32(-SHELL_VOXELS * vox)  # (numpy compares the float32 values in float32)
        self.blk = blk = _Block(carved, comps, self.c, self.half)
        self.band = float(carved.band)
        # (and the rest gap: the smallest of those distances to the child's surface shell). The
        # field is made exact within _CORE voxels past the kept sphere first (what the sweep reads);
        # the box's corners are filled in when something reads past that (``pf``)
        self._r_exact = self.half / vox + _CORE
        self._core = (np.ascontiguousarray(blk.coords(self.c[None]).ravel()),
                      self._r_exact + self.far / vox + 1.5)
        self._pf = np.empty(blk.vals.shape, dtype=np.float32)
        # voxel classes (the parent's voxels, the child's shell: its voxels above
        # −SHELL vox), the parent's values in the field, and the shell's voxels (as np.argwhere)
        cls, self._cells, near_child, n_shell = _mk.classify(
            blk.body, blk.vals, np.int32(self.parent), np.int32(self.child), above, self._pf, np.float32(self.far),
            True)
        self._cls = cls
        self._gap = _mk.part_field_classified(blk.vals, cls, self._cells, near_child, self._pf, np.float32(vox),
                                              self.far / vox, self._core)
        self._pf_whole = False
        self._lo = blk.world(np.zeros(3))
        ijk = _mk.class_voxels(cls, np.int8(_mk.C_SHELL), n_shell)
        if not len(ijk):
            self._gap = float("nan")
        elif not math.isfinite(self._gap):  # farther than the field reaches
            dist = ndimage.distance_transform_edt(~self.P, sampling=self.vox)
            self._gap = float(dist[tuple(ijk.T)].min())
        pts = _mk.voxel_world(ijk, blk.lo, np.asarray(carved.origin, dtype=np.float64), float(carved.voxel))
        keep = _within(pts, self.c[None], self.half - 2 * vox)
        self.pts_all = pts[keep]
        self.depth_all = -blk.vals[tuple(ijk[keep].T)].astype(np.float64)
        bumps = hull.bump_centres()
        self.on_bump = np.zeros(len(self.pts_all), dtype=bool)
        if len(bumps):
            self.on_bump = _within(self.pts_all, np.asarray(bumps, dtype=np.float64).reshape(-1, 3),
                                   hull.bump_radius + 1.5 * vox)

    @property
    def pf(self) -> np.ndarray:
        """The parent's field on the whole box (its corners filled in on first use)."""
        if not self._pf_whole:
            _mk.part_field_rest(self.blk.vals, self.blk.body, np.int32(self.parent), np.float32(self.far),
                                np.float32(self.vox), self.far / self.vox, self._pf, self._core,
                                cls=self._cls, cells=self._cells)
            self._pf_whole = True
        return self._pf

    def _field_for(self, reach: float) -> np.ndarray:
        """The field, whole where points moved up to ``reach`` voxels from c (plus a cell) read past the core."""
        return self._pf if reach + 2.0 < self._r_exact else self.pf

    def parts_at(self, pts):
        """Trilinear signed distance (mm) and part (body index, -1 outside) at world points."""
        return self.blk.parts_at(np.asarray(pts, dtype=np.float64).reshape(-1, 3))

    def _rho(self, include_bumps) -> np.ndarray:
        """|x − c| (voxels) of the moved points."""
        key = ("rho", bool(include_bumps))
        if key not in self._pts_cache:
            p, _ = self._pts(include_bumps)
            self._pts_cache[key] = np.sqrt((((p - self.c) / self.vox) ** 2).sum(axis=1))
        return self._pts_cache[key]

    def _pts(self, include_bumps):
        """The moved points and their depths (C-contiguous), with or without those on the bumps."""
        key = bool(include_bumps)
        if key not in self._pts_cache:
            sel = slice(None) if key else ~self.on_bump
            self._pts_cache[key] = (np.ascontiguousarray(self.pts_all[sel], dtype=np.float64),
                                    np.ascontiguousarray(self.depth_all[sel], dtype=np.float64))
        return self._pts_cache[key]

    def _floor_table(self, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Lower bounds of the parent's field per bin of (ρ, z) about c: (table, its minimum over z, r_scan).

        For x' in a cell with corners v (weights w_v), u the unit vector along
        x' − c and a slope s in [0, 1]: F(x') + s |x' − c| = Σ w_v (F(v) + s u·(v − c))
        >= min_v (F(v) + s φ(|v − c|)) (``_mk.floor_table``, ``_mk._bound``), where
        every corner's ρ and z = (v − c)·axis are within the cell's diagonal of
        x''s: the per-bin minima over the voxels, taken over the bins within a
        diagonal (plus the bin) of x''s bin, bound F(x') below. Bins of ``_BIN``
        voxels; -inf where the scanned sphere does not cover the window.
        """
        key = tuple(np.round(axis, 12))
        if key not in self._tables:
            vox = self.vox
            r_scan = self.half / vox + 8.0  # (the points' sphere, moved a few voxels)
            n_rho = int(r_scan / _BIN) + 1
            n_z = int(2 * r_scan / _BIN) + 1
            cvox = np.ascontiguousarray(self.blk.coords(self.c[None]).ravel())
            t = _mk.floor_table(self._field_for(r_scan), cvox, np.ascontiguousarray(axis, dtype=np.float64), vox,
                                _DIAG, _BIN,
                                n_rho, n_z, r_scan, np.float32(self.far), nb.get_num_threads())
            # bin b's window: bins floor((b bw − diag) / bw) .. floor(((b + 1) bw + diag) / bw)
            k_lo, k_hi = math.ceil(_DIAG / _BIN), math.floor(1 + _DIAG / _BIN)
            size = k_lo + k_hi + 1
            for ax in (0, 1):
                t = ndimage.minimum_filter1d(t, size, axis=ax, mode="constant", cval=np.inf,
                                             origin=size // 2 - k_lo)
            b = np.arange(n_rho)
            t[(b + 1) * _BIN + _DIAG > r_scan] = -np.inf
            self._tables[key] = (np.ascontiguousarray(t), np.ascontiguousarray(t.min(axis=1)), r_scan)
        return self._tables[key]

    @property
    def _cap(self) -> float:
        """The field's cap as the kernels see it: no value of ``pf``, and not the value past the block, is below it."""
        return min(float(np.float32(self.far)), self.far)

    def _axis(self, R: np.ndarray) -> np.ndarray:
        """A unit axis that every rotation of R keeps (a hinge's), else the joint's normal n."""
        n = np.asarray(self.hull.frame()[1], dtype=np.float64)
        n = n / np.linalg.norm(n)
        w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
        big = np.linalg.norm(w, axis=1)
        if not len(big) or big.max() < 1e-6:
            return n
        u = w[np.argmax(big)] / big.max()
        if np.allclose(R @ u, u, rtol=0, atol=1e-9):
            return u
        return n

    def _depths(self, rotations, shifts, include_bumps, *, reference: bool = False):
        """Overlap (voxels) per pose: ``max(δ − F_parent(x'))`` over the moved shell, at least 0.

        Points that a bound of the parent's field shows cannot reach the pose's
        maximum (or 0) are not read (``_floor_table``; the same result as
        ``reference=True``, which reads every point).
        """
        p, dc = self._pts(include_bumps)
        R = np.ascontiguousarray(np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3))
        t = np.ascontiguousarray(np.asarray(shifts, dtype=np.float64).reshape(-1, 3))
        if not len(R):
            return np.zeros(0)
        if not len(p):
            return np.zeros(len(R))
        # how far from c the moved points go (voxels): the field must be exact there
        rho_all = self._rho(include_bumps)
        rho_max = float(rho_all.max())
        reach = (rho_max * float(np.linalg.norm(R, ord=2, axis=(1, 2)).max())
                 + float(np.sqrt((t ** 2).sum(axis=1)).max()) / self.vox)
        pf = self._field_for(reach)
        if reference:
            d = _mk.pose_depths(pf, self._lo, self.vox, self.far, np.ascontiguousarray(p),
                                np.ascontiguousarray(dc), self.c, R, t)
            return np.maximum(d, 0.0) / self.vox
        eye = np.einsum("mij,mkj->mik", R, R)
        rigid = bool((t == 0).all() and np.allclose(eye, np.eye(3), rtol=0, atol=1e-9))
        if rigid or self._last_axis is None:
            self._last_axis = self._axis(R) if rigid else self._axis(R[:0])
        axis = self._last_axis
        table, table1, r_scan = self._floor_table(axis)
        if rigid:
            key = (bool(include_bumps), tuple(np.round(axis, 12)))
            if key not in self._sorted:
                rho, ub = _mk.point_bounds(table1, _BIN, self.vox, self._cap, _DIAG, p, dc, self.c)
                keep = np.flatnonzero(ub > 0)
                self._sorted[key] = (p[keep], dc[keep], rho[keep], ub[keep])
            ps, ds, rho, ub = self._sorted[key]
        else:
            ps, ds, rho, ub = p, dc, np.zeros(0), np.zeros(0)
        is_shift = (R == np.eye(3)).all(axis=(1, 2))
        reach = np.zeros(0)
        if not rigid and is_shift.any():
            # the points' safe radii for shifts up to the longest of these (voxels)
            reach_v = float(np.sqrt((t[is_shift] ** 2).sum(axis=1)).max()) / self.vox * (1 + 1e-9) + 1e-9
            key = (bool(include_bumps), tuple(np.round(axis, 12)), reach_v)
            if key not in self._reach:
                self._reach = {key: _mk.safe_reach(table1, _BIN, self.vox, self._cap, _DIAG, rho_all, dc, reach_v)}
            reach = self._reach[key]
        d = _mk.pose_depths_bounded(pf, self._lo, self.vox, self.far, ps, ds, self.c, R, t,
                                    table, _BIN, r_scan, self._cap, _DIAG, axis, rho, ub, rigid,
                                    reach, is_shift, nb.get_num_threads())
        return np.maximum(d, 0.0) / self.vox

    def overlap(self, rotations, *, include_bumps: bool = False) -> np.ndarray:
        """Overlap (voxels) of the child turned about c by each rotation (M, 3, 3)."""
        R = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
        return self._depths(R, np.zeros((len(R), 3)), include_bumps)

    def overlap_moved(self, shifts, *, include_bumps: bool = False) -> np.ndarray:
        """Overlap (voxels) of the child translated by each vector (K, 3) mm."""
        t = np.asarray(shifts, dtype=np.float64).reshape(-1, 3)
        return self._depths(np.broadcast_to(np.eye(3), (len(t), 3, 3)), t, include_bumps)

    @property
    def P(self) -> np.ndarray:
        """The parent's voxels in the box (computed on demand: the box is large)."""
        return self.blk.body == self.parent

    @property
    def C(self) -> np.ndarray:
        """The child's voxels in the box (computed on demand)."""
        return self.blk.body == self.child

    def gap(self) -> float:
        """Smallest voxel-centre distance (mm) from the child to the parent at rest."""
        return self._gap


def check_joint_motion(carved, comps, hull, *, voxel: float | None = None,
                       tolerance: float = TOLERANCE_VOXELS, step: float | None = None,
                       capture_margin: float = 1.5) -> JointMotion:
    """Range sweep, beyond-range, capture and gap checks of one joint (module docstring).

    Parameters
    ----------
    carved : SparseGrid
        The carved grid (negative inside, mm).
    comps : Components
        ``sdfjoint.grid.labels.components(carved)``.
    hull : JointHull
        The joint (its ``joint`` provides ``range_rotations`` and optionally
        ``capture_play`` and ``contact_radius``).
    voxel : float, optional
        Voxel size in mm (default: the grid's).
    tolerance : float
        Overlap (voxels) allowed inside the range and required beyond it.
    step : float, optional
        Angular step (rad) of the range samples and of "one step beyond".
    capture_margin : float
        Voxels past the joint's play that the capture translations go.
    """
    j = hull.joint
    parts = JointParts(carved, comps, hull)
    vox = float(voxel if voxel is not None else parts.vox)
    a, n, f = hull.frame()
    r_contact = float(j.contact_radius)
    if step is None:
        step = 2.5 * vox / r_contact
    nan = float("nan")
    if not parts.separated:
        return JointMotion(False, False, False, False, False, nan, nan, nan, nan, 0, 0, 0,
                           math.degrees(step), "the joint does not separate its parts")
    inside, beyond = j.range_rotations(a, n, f, step)
    ov_in = parts.overlap(inside)
    ov_out = parts.overlap(beyond)
    dirs = _fibonacci(26)
    play = np.asarray(j.capture_play(dirs, a, n, f), dtype=np.float64)
    fin = np.isfinite(play)
    ov_cap = np.zeros(len(dirs))
    ov_cap[fin] = parts.overlap_moved((play[fin] + capture_margin * vox)[:, None] * dirs[fin])
    gap = parts.gap()
    worst_in = float(ov_in.max()) if len(ov_in) else 0.0
    least_out = float(ov_out.min()) if len(ov_out) else nan
    least_cap = float(ov_cap.min())
    res = JointMotion(
        separated=True,
        range_ok=worst_in <= tolerance,
        beyond_ok=bool(len(ov_out)) and least_out > tolerance,
        capture_ok=least_cap >= CAPTURE_VOXELS,
        gap_ok=gap >= tol.min_gap(j.d, vox),
        worst_inside_overlap=worst_in, least_beyond_overlap=least_out,
        least_capture_overlap=least_cap, min_gap_mm=gap,
        n_inside=len(ov_in), n_beyond=len(ov_out), n_capture=len(ov_cap),
        step_deg=math.degrees(step))
    bad = [name for name, ok in (("range", res.range_ok), ("beyond", res.beyond_ok),
                                 ("capture", res.capture_ok), ("gap", res.gap_ok)) if not ok]
    if bad:
        res.reason = "fails: " + ", ".join(bad)
    return res
