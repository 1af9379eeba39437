"""The print, verified: per-joint and overall checks of the carved character (§4, §5.2, §6).

``sdfjoint carve`` runs these on its own output, ``sdfjoint verify`` on the
files alone (:mod:`sdfjoint.checks.files`). A print-in-place character works
when

* **parts separate**: the print's connected bodies are exactly the links as
  the joints divide them, and every joint's child and parent are two of them;
* **gap**: no two parts that move against each other come closer than the
  clearance d minus one voxel (§4, §6), measured on the mesh once for every
  pair of parts carved from one body (:func:`sdfjoint.checks.parts.part_gaps`); a
  joint's gap is its child's and parent's pair gap;
* **range sweep** and **capture** (§5.2): on the final carved grid, each
  joint's child turns through its range (and no further) without reaching
  into its parent by more than a voxel, and cannot be pulled out of it
  (:func:`sdfjoint.checks.motion.check_joint_motion`, for every joint class);
* **watertight and manifold**: every part is a closed surface whose edges are
  shared by exactly two oppositely oriented faces and whose vertices each have
  one fan of faces.

Each failed check becomes one line of ``failed`` in the report section
``print_checks``.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..report import JointCheck, PartCheck, PrintChecks
from ..tolerances import tol

log = logging.getLogger(__name__)

def motion_checker():
    """The range sweep and capture of one joint: ``check_joint_motion(grid, comps, hull, *, voxel)``."""
    from .motion import check_joint_motion

    return check_joint_motion


def _vec(a) -> list[float]:
    return [round(float(x), 5) for x in np.asarray(a, dtype=np.float64).ravel()]


def rebuild_joint(type_name: str, fields: dict):
    """The joint of ``Joint.report_fields`` by its registered type (None when it cannot be rebuilt)."""
    from ..joints.registry import joint_type

    try:
        return joint_type(type_name).from_report(fields)
    except Exception as exc:  # a report of another sdfjoint: its joints cannot be re-checked
        log.info("cannot rebuild joint of type %s: %s", type_name, exc)
        return None


def joint_description(hull) -> dict:
    """What ``sdfjoint verify`` needs of a joint to re-check it from files (mm, degrees)."""
    j, loc = hull.joint, hull.location
    a, n, f = hull.frame()
    params = j.report_fields()
    params.setdefault("r_max", round(float(loc.r_max), 6))
    bumps = hull.bump_centres()
    return {"type": j.type, "class": f"{type(j).__module__}.{type(j).__qualname__}",
            "center": _vec(loc.center), "normal": _vec(n), "r_max": round(float(loc.r_max), 6),
            "frame": {"a": _vec(a), "n": _vec(n), "f": _vec(f)},
            "child_point": _vec(hull.child_point()), "parent_point": _vec(hull.parent_point()),
            "bumps": [_vec(b) for b in np.asarray(bumps).reshape(-1, 3)],
            "bump_radius": float(hull.bump_radius or 0.0),
            "params": params, "angle_unit": "deg"}


def run_motion(check, grid, comps, hull, *, voxel: float) -> dict:
    """One joint's motion check (a :class:`~sdfjoint.checks.motion.JointMotion`) as the report's dict.

    Adds the bodies of its child and parent (``child_part``, ``parent_part``,
    ``separate``), ``sweep_ok`` (the range sweep alone) and ``range_ok`` that
    includes the *beyond* check (the child stops at the range's end). A check
    that raises fails the joint (its message is the reason).
    """
    pts = np.array([hull.child_point(), hull.parent_point()], dtype=np.float64)
    child, parent = (int(b) for b in comps.body_of_points(pts))
    try:
        res = check(grid, comps, hull, voxel=voxel).as_dict()
    except Exception as exc:  # a check that cannot run fails, it does not pass
        log.warning("motion check failed to run: %s", exc)
        res = {"separated": child >= 0 and parent >= 0 and child != parent, "range_ok": False,
               "beyond_ok": False, "capture_ok": False, "reason": f"check did not run: {exc}"}
    res["checker"] = check.__module__
    res["child_part"], res["parent_part"] = child, parent
    res["separate"] = bool(res["separated"])
    res["sweep_ok"] = bool(res["range_ok"])
    res["range_ok"] = bool(res["sweep_ok"] and res["beyond_ok"])
    res["capture_ok"] = bool(res["capture_ok"])
    return res



def motion_failure(m: dict) -> str | None:
    """Why a joint fails its motion check (:func:`run_motion`'s dict), for the carve that drops it; None: it passed."""
    why = []
    if not m.get("sweep_ok", m["range_ok"]):
        why.append(f"within its range its child reaches {m.get('worst_inside_overlap', float('nan')):.2f} "
                   "voxels into its parent (range sweep)")
    elif not m["range_ok"]:
        why.append("its child does not stop at the end of its range (range sweep)")
    if not m["capture_ok"]:
        why.append("pulled past its play its child is not held (capture check)")
    if not why:
        return None
    ran = not m.get("reason", "").startswith("check did not run")
    return "; ".join(why) + ("" if ran else f" ({m['reason']})") + ": its links are left fused"


def joint_motions(carved, carved_parts, hulls, *, voxel: float) -> list[dict]:
    """Range sweep and capture of every joint on the carved grid (needs its values)."""
    check = motion_checker()
    return [run_motion(check, carved, carved_parts, h, voxel=voxel) for h in hulls]


def part_topology(mesh, face_part: np.ndarray, n_parts: int, defects=None) -> list[dict]:
    """Watertight and manifold, per part of the print mesh (faces labelled by ``face_part``).

    ``defects`` is :func:`sdfjoint.checks.parts.mesh_defects` of the mesh when the
    caller has it already.
    """
    from .parts import mesh_defects

    if not len(mesh.faces):
        return []
    from . import _audit_kernels as _ak

    bad_face, pinched = defects if defects is not None else mesh_defects(mesh)
    nf, open_f, pinch_f = _ak.part_face_stats(face_part, bad_face, pinched, n_parts,
                                              _ak.face_chunks(len(face_part))).sum(axis=0)
    return [{"part": p, "faces": int(nf[p]), "watertight": bool(nf[p] > 0 and open_f[p] == 0),
             "manifold": bool(nf[p] > 0 and open_f[p] == 0 and pinch_f[p] == 0),
             "open_faces": int(open_f[p]), "faces_at_pinched_vertices": int(pinch_f[p])}
            for p in range(n_parts)]


def sealed_voids(mesh) -> tuple[int, float]:
    """Closed surfaces of ``mesh`` that face inwards (negative signed volume): sealed cavities.

    Returns their number and total volume (mm³). Every surface of a proper
    print bounds a part from outside (positive volume); a surface with a
    negative one is the wall of a void enclosed by a part (§3.1: the
    fabrication mesh is the solid's outer boundary). Surfaces smaller in
    volume than 1e-9 of the whole mesh's are rounding, not cavities.
    """
    from . import _audit_kernels as _ak

    if not len(mesh.faces):
        return 0, 0.0
    nv = len(mesh.vertices)
    root = np.empty(nv, dtype=np.int64)
    vol = np.empty(nv, dtype=np.float64)
    ref = np.ascontiguousarray(mesh.vertices.mean(axis=0), dtype=np.float64)
    _ak.shell_volumes(mesh.faces, mesh.vertices, ref, root, vol)
    roots = np.unique(root[root >= 0])
    v = vol[roots]
    tol = 1e-9 * max(float(np.abs(v).sum()), 1e-300)
    neg = v < -tol
    return int(neg.sum()), float(-v[neg].sum())


def part_bodies(mesh, face_part: np.ndarray, n_parts: int, comps, samples: int = 64) -> np.ndarray:
    """The grid's body of each mesh part (-1 where none): a vote of up to ``samples`` of its faces.

    One vertex is not enough: near a thin tip a re-voxelised solid may have no
    inside voxel at a vertex's cell (Fox's hand at 0.15 mm).
    """
    from . import _audit_kernels as _ak

    out = np.full(n_parts, -1, dtype=np.int64)
    if not n_parts:
        return out
    nch = _ak.face_chunks(len(face_part))
    counts = _ak.part_face_counts_chunked(face_part, n_parts, nch)
    nf = counts.sum(axis=0)
    # evenly spaced faces of each part, in face order (ranks among the part's faces)
    ranks = [np.linspace(0, n - 1, min(samples, n)).astype(np.int64) for n in nf.tolist()]
    rank_off = np.zeros(n_parts + 1, dtype=np.int64)
    rank_off[1:] = np.cumsum([len(r) for r in ranks])
    picked = np.empty(int(rank_off[-1]), dtype=np.int64)
    _ak.pick_part_faces(face_part, counts, rank_off, np.concatenate(ranks), picked)
    for k in range(n_parts):
        pick = picked[rank_off[k]:rank_off[k + 1]]
        if not len(pick):
            continue
        b = comps.body_of_surface_points(mesh.vertices[mesh.faces[pick, 0]])
        b = b[b >= 0]
        if len(b):
            out[k] = int(np.bincount(b).argmax())
    return out


def audit_print(mesh, face_part: np.ndarray, carved_parts, joints: list[dict], motions: list[dict], *,
                d: float, voxel: float, parts_match: bool, expected_parts: int,
                part_fab: np.ndarray | None = None, names: list[tuple[str, str]] | None = None,
                gaps: tuple | None = None, defects: tuple | None = None,
                voids_allowed: bool = False) -> PrintChecks:
    """All checks of the print (module docstring): the report's ``print_checks`` section.

    Sealed voids (:func:`sealed_voids`) fail the checks unless ``voids_allowed``
    (a carve with ``keep_voids``).

    ``joints`` are :func:`joint_description` of the accepted joints, ``motions``
    their :func:`joint_motions`; ``names`` the (parent, child) links of each.
    The gaps between parts (:func:`sdfjoint.checks.parts.part_gaps`: the smallest,
    its pair, every pair's) and the mesh's defects
    (:func:`sdfjoint.checks.parts.mesh_defects`) are measured once, here or by the
    caller (``gaps``, ``defects``); a joint's gap is its child's and parent's
    pair gap, over the whole of the two parts.
    """
    from .parts import min_gaps_labelled, part_gaps

    n_parts = int(face_part.max()) + 1 if len(face_part) else 0
    topo = part_topology(mesh, face_part, n_parts, defects)
    if gaps is None:
        gaps = part_gaps(mesh, face_part, part_fab, d=d, voxel=voxel)
    best, pair, pair_gaps = gaps
    best = math.inf if best is None else float(best)
    body = part_bodies(mesh, face_part, n_parts, carved_parts)
    part_of_body = {int(b): p for p, b in enumerate(body) if b >= 0}
    rep_pts = carved_parts.representative_points() if carved_parts.count else np.zeros((0, 3))
    parts = []
    for p, t in enumerate(topo):
        parts.append(PartCheck(**t, body=int(body[p]),
                               fabrication_body=(int(part_fab[p]) if part_fab is not None and p < len(part_fab)
                                                 else None),
                               point=_vec(rep_pts[body[p]]) if body[p] >= 0 else None))
    checks = []
    for i, (desc, mo) in enumerate(zip(joints, motions)):
        par, chi = names[i] if names else ("?", f"joint {i}")
        pc = part_of_body.get(int(mo["child_part"]))
        pp = part_of_body.get(int(mo["parent_part"]))
        sep = bool(mo["separate"]) and pc is not None and pp is not None and pc != pp
        gap = None
        if sep:
            g = pair_gaps.get((min(pc, pp), max(pc, pp)), math.inf)
            if part_fab is not None and part_fab[pc] != part_fab[pp]:  # not measured as one group
                g = min_gaps_labelled(mesh, face_part, [pc, pp], within=tol.gap_window(d, voxel),
                                      cell=max(tol.gap_window(d, voxel), 8 * voxel))[0]
            gap = round(g, 4) if math.isfinite(g) else None
        checks.append(JointCheck(
            parent=par, child=chi, description=desc, child_part=pc, parent_part=pp, separate=sep,
            gap_mm=gap, gap_ok=bool(sep and (gap is None or gap >= tol.min_gap(d, voxel))),
            motion={k: v for k, v in mo.items() if k not in ("child_part", "parent_part", "separate")},
            sweep_ok=bool(mo["sweep_ok"]), range_ok=bool(mo["range_ok"]), capture_ok=bool(mo["capture_ok"]),
            d=d, voxel=voxel))
    n_voids, void_mm3 = sealed_voids(mesh)
    return PrintChecks(d=d, voxel=voxel, joints=checks, parts=parts, n_parts=n_parts,
                       expected_parts=int(expected_parts), parts_match=bool(parts_match),
                       grid_bodies=int(carved_parts.count), min_gap_mm=best,
                       min_gap_pair=tuple(pair) if pair else None, voids=n_voids, voids_mm3=void_mm3,
                       voids_allowed=bool(voids_allowed))
