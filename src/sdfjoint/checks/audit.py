"""The print, verified: per-joint and overall checks of the carved character (issue 5).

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

import dataclasses
import logging
import math

import numpy as np

log = logging.getLogger(__name__)

#: Angles (radians in the joint objects) written in degrees in the report's ``params``.
_ANGLES = ("beta", "gamma_f", "gamma_b", "frame_rotation", "alpha", "phi_a", "phi_b")


def motion_checker():
    """The range sweep and capture of one joint: ``check_joint_motion(grid, comps, hull, *, voxel)``."""
    from .motion import check_joint_motion

    return check_joint_motion


def _as_dict(result) -> dict:
    if isinstance(result, dict):
        return dict(result)
    if hasattr(result, "as_dict"):
        return result.as_dict()
    if dataclasses.is_dataclass(result):
        return dataclasses.asdict(result)
    return dict(vars(result))


def _vec(a) -> list[float]:
    return [round(float(x), 5) for x in np.asarray(a, dtype=np.float64).ravel()]


def joint_fields(joint) -> dict:
    """The joint's own parameters (numbers, strings, its opening), enough to rebuild it (mm, deg)."""
    out = {}
    if dataclasses.is_dataclass(joint):
        for fl in dataclasses.fields(joint):
            v = getattr(joint, fl.name)
            if isinstance(v, bool) or isinstance(v, str):
                out[fl.name] = v
            elif isinstance(v, (int, float)) and math.isfinite(float(v)):
                out[fl.name] = (round(math.degrees(v), 6) if fl.name in _ANGLES else
                                (int(v) if isinstance(v, int) else round(float(v), 6)))
    op = getattr(joint, "opening", None)
    if op is not None and hasattr(op, "phi_a"):
        out["opening"] = {"phi_a": round(math.degrees(op.phi_a), 6), "phi_b": round(math.degrees(op.phi_b), 6)}
    return out


def rebuild_joint(cls_path: str, fields: dict):
    """The joint object of :func:`joint_fields` (None when its class cannot be rebuilt)."""
    import importlib

    try:
        mod, name = cls_path.rsplit(".", 1)
        cls = getattr(importlib.import_module(mod), name)
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        kw = {k: (math.radians(v) if k in _ANGLES else v) for k, v in fields.items()
              if k in names and k != "opening"}
        if "opening" in fields and "opening" in names:
            from ..joints.ball import Opening

            kw["opening"] = Opening(math.radians(fields["opening"]["phi_a"]),
                                    math.radians(fields["opening"]["phi_b"]))
        return cls(**kw)
    except Exception as exc:  # a report of another sdfjoint: its joints cannot be re-checked
        log.info("cannot rebuild joint %s: %s", cls_path, exc)
        return None


def joint_description(hull) -> dict:
    """What ``sdfjoint verify`` needs of a joint to re-check it from files (mm, degrees)."""
    from ..joints.ball import joint_frame

    j, loc = hull.joint, hull.location
    a, n, f = (hull.frame() if hasattr(hull, "frame")
               else joint_frame(loc.normal, getattr(j, "frame_rotation", 0.0)))
    params = joint_fields(j)
    params.setdefault("r_max", round(float(loc.r_max), 6))
    bumps = hull.bump_centres() if hasattr(hull, "bump_centres") else np.zeros((0, 3))
    return {"type": getattr(j, "type", "ball"), "class": f"{type(j).__module__}.{type(j).__qualname__}",
            "center": _vec(loc.center), "normal": _vec(n), "r_max": round(float(loc.r_max), 6),
            "frame": {"a": _vec(a), "n": _vec(n), "f": _vec(f)},
            "child_point": _vec(hull.child_point()), "parent_point": _vec(hull.parent_point()),
            "bumps": [_vec(b) for b in np.asarray(bumps).reshape(-1, 3)],
            "bump_radius": float(getattr(hull, "bump_radius", 0.0) or 0.0),
            "params": params, "angle_unit": "deg"}


def run_motion(check, grid, comps, hull, *, voxel: float) -> dict:
    """One joint's motion check as a dict with ``separate``, ``range_ok``, ``capture_ok``, parts.

    ``range_ok`` includes the *beyond* check (the child stops at the range's
    end). A check that raises fails the joint (its message is the reason).
    """
    checker = getattr(check, "__module__", "?")
    try:
        res = _as_dict(check(grid, comps, hull, voxel=voxel))
    except Exception as exc:  # a check that cannot run fails, it does not pass
        log.warning("motion check failed to run: %s", exc)
        res = {"range_ok": False, "capture_ok": False, "reason": f"check did not run: {exc}"}
    res["checker"] = checker
    pts = np.array([hull.child_point(), hull.parent_point()], dtype=np.float64)
    res.setdefault("child_part", int(comps.body_of_points(pts[:1])[0]))
    res.setdefault("parent_part", int(comps.body_of_points(pts[1:])[0]))
    res.setdefault("separate", bool(res.get("separated", res["child_part"] >= 0 and res["parent_part"] >= 0
                                            and res["child_part"] != res["parent_part"])))
    res["sweep_ok"] = bool(res.get("range_ok", False))
    res["range_ok"] = bool(res["sweep_ok"] and res.get("beyond_ok", True))
    res["capture_ok"] = bool(res.get("capture_ok", False))
    return res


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


def _why_range(mo: dict, d: float, voxel: float) -> str:
    if isinstance(mo.get("worst_inside_overlap"), (int, float)) and math.isfinite(mo["worst_inside_overlap"]):
        return f"the child overlaps its parent by {mo['worst_inside_overlap']:.2f} voxels within the range"
    return mo.get("reason") or "no result"


def _why_capture(mo: dict) -> str:
    if isinstance(mo.get("least_capture_overlap"), (int, float)) and math.isfinite(mo["least_capture_overlap"]):
        return (f"pulled out past its play the child overlaps its parent by only "
                f"{mo['least_capture_overlap']:.2f} voxels")
    return mo.get("reason") or "no result"


def audit_print(mesh, face_part: np.ndarray, carved_parts, joints: list[dict], motions: list[dict], *,
                d: float, voxel: float, parts_match: bool, expected_parts: int,
                part_fab: np.ndarray | None = None, names: list[tuple[str, str]] | None = None,
                gaps: tuple | None = None, defects: tuple | None = None, voids_allowed: bool = False) -> dict:
    """All checks of the print (module docstring) as the report's ``print_checks`` section.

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
        e = dict(t)
        e["body"] = int(body[p])
        if part_fab is not None and p < len(part_fab):
            e["fabrication_body"] = int(part_fab[p])
        if body[p] >= 0:
            e["point"] = _vec(rep_pts[body[p]])
        parts.append(e)
    failed: list[str] = []
    jout = []
    for i, (desc, mo) in enumerate(zip(joints, motions)):
        par, chi = names[i] if names else ("?", f"joint {i}")
        label = f"joint {par} -> {chi}"
        e = {"parent": par, "child": chi, **desc}
        pc = part_of_body.get(int(mo.get("child_part", -1)))
        pp = part_of_body.get(int(mo.get("parent_part", -1)))
        sep = bool(mo.get("separate", pc is not None and pp is not None and pc != pp))
        sep = sep and pc is not None and pp is not None and pc != pp
        e["parts"] = {"child": pc, "parent": pp}
        e["separate"] = sep
        gap = None
        if sep:
            g = pair_gaps.get((min(pc, pp), max(pc, pp)), math.inf)
            if part_fab is not None and part_fab[pc] != part_fab[pp]:  # not measured as one group
                g = min_gaps_labelled(mesh, face_part, [pc, pp], within=d + 2 * voxel,
                                      cell=max(d + 2 * voxel, 8 * voxel))[0]
            gap = round(g, 4) if math.isfinite(g) else None
        e["gap_mm"] = gap
        e["gap_ok"] = bool(sep and (gap is None or gap >= d - voxel))
        e["motion"] = {k: v for k, v in mo.items() if k not in ("child_part", "parent_part", "separate")}
        e["range_ok"] = bool(mo.get("range_ok", False))
        e["capture_ok"] = bool(mo.get("capture_ok", False))
        e["ok"] = all(e[k] for k in ("separate", "gap_ok", "range_ok", "capture_ok"))
        if not sep:
            failed.append(f"{label}: parts not separate (child and parent are "
                          f"{'one part' if pc == pp and pc is not None else 'not both found'})")
        else:
            if not e["gap_ok"]:
                failed.append(f"{label}: gap {gap:.3f} mm < d - voxel = {d - voxel:.3f} mm")
            if not mo.get("sweep_ok", e["range_ok"]):
                failed.append(f"{label}: range sweep failed ({_why_range(mo, d, voxel)})")
            elif not e["range_ok"]:
                failed.append(f"{label}: moves beyond its range (least overlap one step beyond: "
                              f"{mo.get('least_beyond_overlap', float('nan')):.2f} voxels)")
            if not e["capture_ok"]:
                failed.append(f"{label}: capture failed ({_why_capture(mo)})")
        jout.append(e)
    overall = {
        "parts": n_parts, "expected_parts": int(expected_parts), "parts_separate": bool(parts_match),
        "min_gap_mm": round(best, 4) if math.isfinite(best) else None,
        "min_gap_pair": list(pair) if pair else None,
        "gap_ok": bool(not math.isfinite(best) or best >= d - voxel),
        "range_ok": all(j["range_ok"] for j in jout), "capture_ok": all(j["capture_ok"] for j in jout),
        "joints_separate": all(j["separate"] for j in jout),
        "watertight": bool(topo) and all(t["watertight"] for t in topo),
        "manifold": bool(topo) and all(t["manifold"] for t in topo),
    }
    n_voids, void_mm3 = sealed_voids(mesh)
    overall.update({"voids": n_voids, "voids_mm3": round(void_mm3, 4),
                    "voids_ok": bool(voids_allowed or n_voids == 0)})
    if not parts_match:
        failed.insert(0, f"parts: {n_parts} parts, expected {expected_parts} (links as the joints divide "
                         f"them), {carved_parts.count} bodies in the grid")
    if not overall["gap_ok"]:
        failed.append(f"gap: parts {pair[0]} and {pair[1]} are {best:.3f} mm apart < d - voxel = "
                      f"{d - voxel:.3f} mm")
    if not overall["voids_ok"]:
        failed.append(f"voids: {n_voids} sealed cavities inside the parts ({void_mm3:.3g} mm³; a printer "
                      "traps resin or support in them)")
    for t in topo:
        if not t["watertight"]:
            failed.append(f"part {t['part']}: not watertight ({t['open_faces']} faces on open or "
                          "mis-oriented edges)")
        elif not t["manifold"]:
            failed.append(f"part {t['part']}: not manifold ({t['faces_at_pinched_vertices']} faces "
                          "at pinched vertices)")
    return {"d_mm": d, "voxel_mm": voxel, "joints": jout, "parts": parts, "overall": overall,
            "failed": failed, "ok": not failed}
