"""Range sweep and capture of one joint on a voxel grid (private, minimal).

A stand-in for :func:`sdfjoint.motion.check_joint_motion` used by the print
checks (:mod:`sdfjoint.audit`) until that module exists; it works on any grid
whose solid is the carved print (the carve's own grid, or a print re-voxelised
from its mesh), so ``sdfjoint verify`` runs the same check on files alone.

Around the joint centre c the grid is read as a dense box; the box's inside is
labelled and each label mapped to the print's part (``Components``). The
child's boundary voxels are moved rigidly and their gap to the parent's
boundary voxels is estimated as ``|p_c - p_p| - |F(p_c)| - |F(p_p)|`` (the
stored distances of the two voxels to their own surfaces; within a fraction
of a voxel of the surface gap), and -1 where a moved child voxel lands inside
the parent:

* range sweep (§5.2): the child is tilted about c by up to the opening range
  β towards 8 directions around n (ball-and-socket), or turned about the hinge
  axis a by γ_f forward and γ_b backward; the gap must stay at least d minus
  two voxels (one of discretisation on each part) over the whole sweep;
* capture: the child is pulled out of the parent along ±n, ±a and ±f; in
  every direction it must hit the parent within ``max(r_max, 4 d)`` (a ball in
  its socket hits the lip after about d / cos α; a child that is not held
  slides away).
"""

from __future__ import annotations

import math

import numpy as np


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def local_parts(grid, comps, center, radius: float):
    """Dense box of half-width ``radius`` (mm) around ``center``: values and part of each voxel.

    Returns ``(values, part, lo_world)``: float32 signed distances (negative
    inside), the part (``comps`` body, -1 outside) of each voxel, and the world
    position of voxel (0, 0, 0) of the box.
    """
    from scipy import ndimage

    n = np.array(grid.shape)
    c = np.round(grid.world_to_voxel(np.asarray(center, dtype=np.float64))).astype(np.int64)
    r = int(math.ceil(radius / grid.voxel))
    lo = np.clip(c - r, 0, n - 1)
    hi = np.clip(c + r + 1, 1, n)
    shape = tuple(int(x) for x in hi - lo)
    values = grid.dense(tuple(int(x) for x in lo), shape)
    lab, nl = ndimage.label(values < 0)
    part = np.full(values.shape, -1, dtype=np.int32)
    if nl:
        # one voxel per local label, looked up in the print's parts
        flat = lab.ravel()
        order = np.argsort(flat, kind="stable")
        first = order[np.searchsorted(flat[order], np.arange(1, nl + 1))]
        ijk = np.stack(np.unravel_index(first, values.shape), axis=1)
        body = comps.body_of_points(grid.voxel_to_world(ijk + lo))
        lut = np.concatenate([[-1], body]).astype(np.int32)
        part = lut[lab]
    return values, part, grid.voxel_to_world(lo)


def _boundary(mask: np.ndarray) -> np.ndarray:
    from scipy import ndimage

    return mask & ~ndimage.binary_erosion(mask, border_value=1)


def joint_motion(grid, comps, *, center, frame, child_point, parent_point, r_max: float, d: float,
                 kind: str = "ball", beta: float = 0.0, gamma_f: float = 0.0, gamma_b: float = 0.0,
                 radius: float | None = None) -> dict:
    """Range sweep and capture of one joint (module docstring); angles in radians, lengths mm.

    ``frame`` is the joint frame (a, n, f) of §5.2. Returns a dict with
    ``range_ok``, ``capture_ok``, the rest gap, the smallest gap over the
    sweep, the free travel in each pull direction and the child/parent parts.
    """
    from scipy.spatial import cKDTree

    voxel = grid.voxel
    a, n, f = (np.asarray(x, dtype=np.float64) for x in frame)
    c = np.asarray(center, dtype=np.float64)
    if radius is None:
        radius = 2.0 * r_max + d + 4 * voxel
    child = int(comps.body_of_points(np.asarray(child_point, dtype=np.float64)[None])[0])
    parent = int(comps.body_of_points(np.asarray(parent_point, dtype=np.float64)[None])[0])
    out = {"child_part": child, "parent_part": parent, "separate": bool(child >= 0 and parent >= 0
                                                                         and child != parent)}
    if not out["separate"]:
        out.update(range_ok=False, capture_ok=False, rest_gap_mm=None, sweep_min_gap_mm=None,
                   free_travel_mm={}, reason="the joint's child and parent are one part")
        return out
    values, part, lo = local_parts(grid, comps, c, radius)
    cm, pm = part == child, part == parent
    cb, pb = _boundary(cm), _boundary(pm)
    pc = lo + voxel * np.argwhere(cb)
    ac = np.abs(values[cb]).astype(np.float64)
    pp = lo + voxel * np.argwhere(pb)
    ap = np.abs(values[pb]).astype(np.float64)
    tree = cKDTree(pp)
    reach = d + 4 * voxel
    shape = np.array(pm.shape)

    def gap(R: np.ndarray | None, t: np.ndarray | None) -> float:
        q = pc - c
        if R is not None:
            q = q @ R.T
        q = q + c
        if t is not None:
            q = q + t
        ijk = np.round((q - lo) / voxel).astype(np.int64)
        inb = np.all((ijk >= 0) & (ijk < shape), axis=1)
        if pm[tuple(ijk[inb].T)].any():
            return -1.0
        dist, idx = tree.query(q, distance_upper_bound=reach)
        ok = np.isfinite(dist)
        if not ok.any():
            return math.inf
        return float((dist[ok] - ac[ok] - ap[idx[ok]]).min())

    rest = gap(None, None)
    r_eff = float(np.linalg.norm(pc - c, axis=1).max()) if len(pc) else radius
    dtheta = 0.5 * voxel / max(r_eff, voxel)
    poses = []
    if kind == "hinge":
        for ang in (gamma_f, -gamma_b):
            k = max(1, int(math.ceil(abs(ang) / dtheta)))
            poses += [(a, ang * (i + 1) / k) for i in range(k)]
    else:
        k = max(1, int(math.ceil(beta / dtheta))) if beta > 0 else 0
        for j in range(8):
            phi = 2 * math.pi * j / 8
            ax = math.cos(phi) * a + math.sin(phi) * f
            poses += [(ax, beta * (i + 1) / k) for i in range(k)]
    sweep = rest
    for ax, ang in poses:
        g = gap(_rotation(ax, ang), None)
        sweep = min(sweep, g)
        if sweep < 0:
            break
    t_max = max(r_max, 4 * d)
    step = 0.5 * voxel
    travel = {}
    for name, v in (("+n", n), ("-n", -n), ("+a", a), ("-a", -a), ("+f", f), ("-f", -f)):
        t, hit = 0.0, None
        while t < t_max:
            t += step
            if gap(None, t * v) <= 0:
                hit = t
                break
        travel[name] = None if hit is None else round(hit, 4)
    tol = 2 * voxel
    out.update({
        "rest_gap_mm": round(rest, 4) if math.isfinite(rest) else None,
        "sweep_min_gap_mm": round(sweep, 4) if math.isfinite(sweep) else None,
        "sweep": ({"axis": "a", "forward_deg": round(math.degrees(gamma_f), 3),
                   "backward_deg": round(math.degrees(gamma_b), 3)} if kind == "hinge"
                  else {"tilt_deg": round(math.degrees(beta), 3), "directions": 8}),
        "sweep_poses": len(poses),
        "range_ok": bool(sweep >= d - tol),
        "free_travel_mm": travel,
        "capture_limit_mm": round(t_max, 4),
        "capture_ok": all(v is not None for v in travel.values()),
        "child_voxels": int(cm.sum()), "parent_voxels": int(pm.sum()),
    })
    return out


def check_joint_motion(carved_grid, components, hull, *, voxel: float) -> dict:
    """Range sweep and capture of the joint ``hull`` (a :class:`~sdfjoint.carve.JointHull`)."""
    from .joints import joint_frame

    j, loc = hull.joint, hull.location
    frame = (hull.frame() if hasattr(hull, "frame")
             else joint_frame(loc.normal, getattr(j, "frame_rotation", 0.0)))
    return joint_motion(carved_grid, components, center=loc.center, frame=frame,
                        child_point=hull.child_point(), parent_point=hull.parent_point(),
                        r_max=float(loc.r_max), d=float(j.d), kind=getattr(j, "type", "ball"),
                        beta=float(getattr(j, "beta", 0.0) or 0.0),
                        gamma_f=float(getattr(j, "gamma_f", 0.0) or 0.0),
                        gamma_b=float(getattr(j, "gamma_b", 0.0) or 0.0))
