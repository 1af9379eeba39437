"""Does a carved joint move through its range, and only its range, and hold its part? (§5.2, §5.3)

Checks one joint on the carved grid (negative inside, mm), generic over joint
types: the joint class supplies its range and play, this module moves voxels.

* The grid is read as a dense box of half-size ``1.25 r_max`` around the joint
  centre c; the box's inside is labelled (6-connected, as
  :func:`sdfjoint.topology.components`) and each label mapped to the print's
  body with :meth:`~sdfjoint.topology.Components.body_of_points`. The child
  and parent are the bodies of ``hull.child_point()`` / ``hull.parent_point()``.
* The child's surface shell (voxel centres inside the child within 2.5 voxels
  of its surface, away from the friction bumps: their interference with the
  socket wall is the design) is moved rigidly. The *overlap* of a pose is the
  deepest any moved point lands inside the parent, read from the parent's own
  signed distance (trilinear, clamped at the grid's band), in voxels.
* **range**: every rotation of ``joint.range_rotations(a, n, f, step)``'s
  ``inside`` set (about c) overlaps by at most ``tolerance`` voxels;
  **beyond**: every rotation of its ``beyond`` set overlaps by more;
* **capture**: moved along each of 26 directions w by the play the joint
  allows (``joint.capture_play(w, a, n, f)``; d where the class has none) plus
  1.5 voxels, the child overlaps the parent by at least half a voxel: it
  cannot slide out;
* **gap**: at rest the two parts are at least d − 1 voxel apart (voxel-centre
  distance, Euclidean distance transform).

``step`` defaults to 2.5 voxels at the joint's contact radius
(``joint.contact_radius``, else r_max): the angle at which the range's limit
surfaces move by 2.5 voxels, so that one step beyond the clearance d the
overlap is measurable.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage

#: moved child points deeper than this (voxels) inside the parent count as overlap
TOLERANCE_VOXELS = 1.0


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


class _Block:
    """A dense box of the carved grid around c, labelled by part."""

    def __init__(self, grid, comps, center, half):
        self.grid = grid
        vox = grid.voxel
        lo = np.floor(grid.world_to_voxel(center - half)).astype(np.int64) - 2
        hi = np.ceil(grid.world_to_voxel(center + half)).astype(np.int64) + 3
        self.lo = lo
        self.vals = grid.dense(tuple(lo), tuple(hi - lo))
        lab, nl = ndimage.label(self.vals < 0)
        flat = lab.ravel()
        ids, first = np.unique(flat, return_index=True)
        body = np.full(nl + 1, -1, dtype=np.int64)
        sel = ids > 0
        if sel.any():
            ijk = np.stack(np.unravel_index(first[sel], lab.shape), axis=1)
            body[ids[sel]] = comps.body_of_points(grid.voxel_to_world(ijk + lo))
        self.body = body[lab]
        self.vox = vox

    def world(self, ijk):
        return self.grid.voxel_to_world(ijk + self.lo)

    def coords(self, pts):
        return (self.grid.world_to_voxel(pts) - self.lo).T


def check_joint_motion(carved, comps, hull, *, voxel: float | None = None,
                       tolerance: float = TOLERANCE_VOXELS, step: float | None = None) -> JointMotion:
    """Range sweep, beyond-range, capture and gap checks of one joint (module docstring).

    Parameters
    ----------
    carved : SparseGrid
        The carved grid (negative inside, mm).
    comps : Components
        ``sdfjoint.topology.components(carved)``.
    hull : JointHull
        The joint (its ``joint`` provides ``range_rotations`` and optionally
        ``capture_play`` and ``contact_radius``).
    voxel : float, optional
        Voxel size in mm (default: the grid's).
    tolerance : float
        Overlap (voxels) allowed inside the range and required beyond it.
    step : float, optional
        Angular step (rad) of the range samples and of "one step beyond".
    """
    vox = float(voxel if voxel is not None else carved.voxel)
    j = hull.joint
    loc = hull.location
    c = np.asarray(loc.center, dtype=np.float64)
    a, n, f = hull.frame()
    r_contact = float(getattr(j, "contact_radius", loc.r_max))
    if step is None:
        step = 2.5 * vox / r_contact
    half = 1.25 * loc.r_max + 2 * vox
    child_b = int(comps.body_of_points(hull.child_point())[0])
    parent_b = int(comps.body_of_points(hull.parent_point())[0])
    nan = float("nan")
    if child_b < 0 or parent_b < 0 or child_b == parent_b:
        return JointMotion(False, False, False, False, False, nan, nan, nan, nan, 0, 0, 0,
                           math.degrees(step), "the joint does not separate its parts")
    blk = _Block(carved, comps, c, half)
    band = float(carved.band)
    P = blk.body == parent_b
    C = blk.body == child_b
    pf = np.where(P, blk.vals, band).astype(np.float32)
    # the child's surface shell within the checked ball, bumps left out
    shell = C & (blk.vals > -2.5 * vox)
    ijk = np.argwhere(shell)
    pts = blk.world(ijk)
    keep = np.linalg.norm(pts - c, axis=1) <= half - 2 * vox
    bumps = hull.bump_centres() if hasattr(hull, "bump_centres") else np.zeros((0, 3))
    if len(bumps):
        rb = hull.bump_radius
        db = np.linalg.norm(pts[:, None, :] - bumps[None], axis=2).min(axis=1)
        keep &= db > rb + 1.5 * vox
    pts = pts[keep]
    q = pts - c

    def overlap(moved):
        v = ndimage.map_coordinates(pf, blk.coords(moved), order=1, mode="constant", cval=band)
        return max(0.0, float(-v.min())) / vox if len(v) else 0.0

    inside, beyond = j.range_rotations(a, n, f, step)
    ov_in = [overlap(c + q @ R.T) for R in inside]
    ov_out = [overlap(c + q @ R.T) for R in beyond]
    dirs = _fibonacci(26)
    if hasattr(j, "capture_play"):
        play = np.asarray(j.capture_play(dirs, a, n, f), dtype=np.float64)
    else:
        play = np.full(len(dirs), j.d)
    ov_cap = [overlap(pts + (p + 1.5 * vox) * w) if math.isfinite(p) else 0.0
              for w, p in zip(dirs, play)]
    # gap at rest: voxel-centre distance from the child to the parent
    dist = ndimage.distance_transform_edt(~P, sampling=vox)
    cm = C.copy()
    cm[tuple(np.argwhere(C & ~shell).T)] = False
    gap = float(dist[cm].min()) if cm.any() else nan
    worst_in = max(ov_in) if ov_in else 0.0
    least_out = min(ov_out) if ov_out else nan
    least_cap = min(ov_cap) if ov_cap else nan
    res = JointMotion(
        separated=True,
        range_ok=worst_in <= tolerance,
        beyond_ok=bool(ov_out) and least_out > tolerance,
        capture_ok=least_cap >= 0.5,
        gap_ok=gap >= j.d - vox,
        worst_inside_overlap=worst_in, least_beyond_overlap=least_out,
        least_capture_overlap=least_cap, min_gap_mm=gap,
        n_inside=len(ov_in), n_beyond=len(ov_out), n_capture=len(ov_cap),
        step_deg=math.degrees(step))
    bad = [name for name, ok in (("range", res.range_ok), ("beyond", res.beyond_ok),
                                 ("capture", res.capture_ok), ("gap", res.gap_ok)) if not ok]
    if bad:
        res.reason = "fails: " + ", ".join(bad)
    return res
