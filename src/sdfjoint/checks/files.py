"""``sdfjoint verify OUT.stl --report OUT.report.json``: the print checks on files alone.

The checks of :mod:`sdfjoint.checks.audit`, re-run from the written mesh and its
report, with nothing of the carve kept in memory:

1. the mesh is read (STL or 3MF; vertices welded by position) and
   re-voxelised at the carve's voxel with
   :func:`sdfjoint.solid.fabrication.build_fabrication_grid` (the six-ray winding
   number of §3.1 keeps a ball inside its socket's cavity a body of its own;
   ``closed=True``: no classification of buried faces; distances out to the
   full band only in the boxes the motion checks read, elsewhere out to 1.5
   voxels, which leaves every sign, and so the parts, unchanged);
2. its connected bodies (:func:`sdfjoint.grid.labels.components`) label the
   mesh's surfaces into parts (cavity walls join the body they bound), which
   must be as many as the report expects;
3. every part must be watertight and manifold; no two parts carved from one
   input body (the report's part points say which) may come closer than
   d minus one voxel;
4. every joint of the report (its centre, frame, type, parameters, friction
   bumps and a point of its child and of its parent; its joint class by
   name) is rebuilt and gets the same range sweep, beyond-range and capture
   as in the carve (:func:`sdfjoint.checks.motion.check_joint_motion`) on the
   re-voxelised print.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError, SettingsError

MESH_SUFFIXES = (".stl", ".3mf", ".ply")


def _check_mesh_path(path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise SettingsError(f"mesh to verify must end in {' or '.join(MESH_SUFFIXES)}, got '{p.name}'")
    if not p.is_file():
        raise SettingsError(f"mesh file {p} does not exist")
    return p


def _weld_exact(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge bit-identical float32 positions: (unique vertices in order of first
    appearance, index of each input row); a hash table, not a sort of every corner."""
    from ..solid._closed_kernels import weld_bits

    bits = np.ascontiguousarray(v, dtype=np.float32).view(np.uint32).reshape(-1, 3)
    inv = np.empty(len(bits), dtype=np.int64)
    first = weld_bits(bits, inv)
    return v[first].astype(np.float64), inv


def _read_binary_stl(p: Path):
    """A binary STL's mesh, its corners welded where bit-identical (None if not binary STL)."""
    from ..mesh.extract import PrintMesh

    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(84)
        if len(head) < 84:
            return None
        n = int(np.frombuffer(head[80:84], dtype="<u4")[0])
        if size != 84 + 50 * n:
            return None  # ASCII STL (or a broken one): trimesh reads it
        if n == 0:
            raise InputError(f"{p.name} holds no triangles")
        rec = np.fromfile(fh, dtype=np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                          count=n)
    v = rec["v"].reshape(-1, 3)
    if not np.isfinite(v).all():
        raise InputError(f"{p.name} has non-finite vertex coordinates")
    verts, inv = _weld_exact(v)
    return PrintMesh(verts, inv.reshape(-1, 3))


def read_print_mesh(path):
    """The print mesh of an STL or 3MF file (mm), vertices welded by position.

    Binary STL is read directly (numpy and a hash-table weld; 9.7M triangles in about 5 s), ASCII
    STL and 3MF through trimesh.
    """
    import trimesh

    from ..mesh.extract import PrintMesh

    p = _check_mesh_path(path)
    if p.suffix.lower() == ".stl":
        m = _read_binary_stl(p)
        if m is not None:
            return m
    try:
        m = trimesh.load(str(p), force="mesh", process=True)
    except Exception as exc:
        raise InputError(f"cannot read {p.name} as a mesh: {exc}") from None
    if not hasattr(m, "faces") or len(m.faces) == 0:
        raise InputError(f"{p.name} holds no triangles")
    return PrintMesh(np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64))


def read_report(path) -> dict:
    """The carve's JSON report (SettingsError when missing or not a carve report)."""
    import json

    p = Path(path)
    if not p.is_file():
        raise SettingsError(f"report {p} does not exist (sdfjoint carve writes OUT.report.json "
                            "beside the mesh; pass --report)")
    try:
        rep = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"report {p.name} is not JSON: {exc}") from None
    if not isinstance(rep, dict) or "settings" not in rep or "joints" not in rep:
        raise InputError(f"{p.name} is not an sdfjoint carve report (no settings or joints)")
    return rep


def _joints_of(rep: dict) -> list[dict]:
    """Joint descriptions (audit.joint_description) of the report, each naming its joint type."""
    pc = rep.get("print_checks")
    joints = (pc or {}).get("joints")
    if joints is None or any("type" not in j or "params" not in j for j in joints):
        raise InputError("the report does not describe its joints (written by an older sdfjoint); "
                         "carve the character again")
    keys = ("parent", "child", "type", "class", "center", "normal", "r_max", "frame", "child_point",
            "parent_point", "bumps", "bump_radius", "params")
    return [{k: j[k] for k in keys if k in j} for j in joints]


class _FileHull:
    """A joint read back from the report, with what the motion checks ask of a JointHull."""

    def __init__(self, desc: dict):
        from types import SimpleNamespace

        from .audit import rebuild_joint

        prm = desc.get("params", {})
        self.desc = desc
        r_max = float(desc.get("r_max", prm.get("r_max")))
        self.location = SimpleNamespace(center=np.array(desc["center"], dtype=np.float64),
                                        normal=np.array(desc["normal"], dtype=np.float64), r_max=r_max)
        joint = rebuild_joint(desc["type"], prm)
        if joint is None:
            raise InputError(f"joint {desc.get('parent', '?')} -> {desc.get('child', '?')}: cannot rebuild "
                             f"its type '{desc['type']}' from the report")
        self.joint = joint
        self.bump_radius = float(desc.get("bump_radius", 0.0) or 0.0)
        self._bumps = np.array(desc.get("bumps") or np.zeros((0, 3)), dtype=np.float64).reshape(-1, 3)

    def frame(self):
        fr = self.desc["frame"]
        return tuple(np.array(fr[k], dtype=np.float64) for k in ("a", "n", "f"))

    def child_point(self):
        return np.array(self.desc["child_point"], dtype=np.float64)

    def parent_point(self):
        return np.array(self.desc["parent_point"], dtype=np.float64)

    def bump_centres(self):
        return self._bumps


def _motion_box(hull: "_FileHull", voxel: float) -> np.ndarray:
    """(lo, hi) corners (mm) holding the block that the joint's motion check reads
    (motion.JointParts: half-width min(reach, 1.25 r_max) + 4 voxels, padded by 3 voxels),
    with a margin of 4 more voxels."""
    r_max = float(hull.location.r_max)
    reach = float(hull.joint.motion_radius)
    half = min(reach, 1.25 * r_max) + 4 * voxel + 7 * voxel
    c = hull.location.center
    return np.array([c - half, c + half])


def verify_files(mesh_path, report_path, *, voxel: float | None = None, progress=None) -> dict:
    """Re-run the print checks on ``mesh_path`` with the joints of ``report_path`` (module docstring).

    Returns the ``print_checks`` dict of :func:`sdfjoint.checks.audit.audit_print`
    (``failed`` lists one line per failed check) plus ``files``.
    """
    from .audit import audit_print, motion_checker, part_bodies, run_motion
    from ..solid.fabrication import build_fabrication_grid
    from ..grid.labels import components

    import time

    t0 = time.perf_counter()
    seconds = {}
    _check_mesh_path(mesh_path)
    rep = read_report(report_path)
    joints = _joints_of(rep)
    hulls = [_FileHull(j) for j in joints]  # every joint rebuilt before the mesh is read
    mesh = read_print_mesh(mesh_path)
    seconds["read"] = time.perf_counter() - t0
    s = rep["settings"]
    d = float(s["clearance_mm"])
    voxel = float(voxel if voxel is not None else s["voxel_mm"])
    if not (math.isfinite(voxel) and 0 < voxel < d):
        raise SettingsError(f"voxel must be > 0 and below d = {d:g} mm, got {voxel:g}", param="voxel")
    # a print mesh has no buried faces (its shells never overlap): no classification of its
    # triangles; a hole in one (reported below) still leaves the six-ray sign of the rest
    # distances are read only around the joints (the motion checks' blocks, motion.JointParts);
    # elsewhere only signs (parts, specks) matter
    fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=voxel,
                                 band_voxels=float(s.get("band_voxels", 3.0)), progress=progress,
                                 closed=True, full_band_boxes=[_motion_box(h, voxel) for h in hulls])
    grid = fab.grid
    comps = components(grid)
    seconds["voxelise"] = time.perf_counter() - t0 - sum(seconds.values())
    # the mesh's surfaces, labelled by the body they bound
    labels, n_shells = mesh.face_components()
    body = part_bodies(mesh, labels, n_shells, comps)
    bodies, shell_part = np.unique(body, return_inverse=True)
    face_part = shell_part.reshape(-1)[labels]
    n_parts = len(bodies)
    # which input body each part was carved from: the report's part points
    part_fab = None
    rparts = (rep.get("print_checks") or {}).get("parts") or []
    if rparts and all("point" in p and "fabrication_body" in p for p in rparts):
        pb = comps.body_of_points(np.array([p["point"] for p in rparts], dtype=np.float64))
        fab_of = {int(b): int(p["fabrication_body"]) for b, p in zip(pb, rparts) if b >= 0}
        part_fab = np.array([fab_of.get(int(b), -1 - i) for i, b in enumerate(bodies)], dtype=np.int64)
    expected = int((rep.get("print_checks") or {}).get("overall", {}).get("expected_parts")
                   or rep.get("output", {}).get("expected_parts", n_parts))
    check = motion_checker()
    t1 = time.perf_counter()
    motions = [run_motion(check, grid, comps, h, voxel=voxel) for h in hulls]
    seconds["motion"] = time.perf_counter() - t1
    parts_match = bool(n_parts == expected == comps.count and not (bodies < 0).any())
    out = audit_print(mesh, face_part, comps, [{k: v for k, v in j.items() if k not in ("parent", "child")}
                                               for j in joints], motions,
                      d=d, voxel=voxel, parts_match=parts_match, expected_parts=expected,
                      part_fab=part_fab, names=[(j["parent"], j["child"]) for j in joints],
                      voids_allowed=bool(s.get("keep_voids", False))).to_json()
    if (bodies < 0).any():
        out["failed"].insert(0, "parts: a surface of the mesh bounds no solid of the re-voxelised print")
        out["ok"] = False
    seconds["total"] = time.perf_counter() - t0
    seconds["checks"] = seconds["total"] - seconds["read"] - seconds["voxelise"] - seconds["motion"]
    out["seconds"] = {k: round(v, 3) for k, v in seconds.items()}
    out["files"] = {"mesh": str(mesh_path), "report": str(report_path), "voxel_mm": voxel,
                    "shells": int(n_shells), "bodies_in_grid": int(comps.count)}
    return out


def verify_mesh(mesh_path) -> dict:
    """The checks a print mesh allows without its carve's report: surfaces, watertight, manifold, voids.

    For any STL, 3MF or PLY: every edge must be shared by exactly two oppositely
    oriented faces and every vertex must have one fan of faces
    (:func:`sdfjoint.checks.parts.mesh_defects`), and no closed surface may face
    inwards (:func:`sdfjoint.checks.audit.sealed_voids`: a sealed cavity). Returns
    ``{"files", "overall", "failed", "ok"}`` shaped as :func:`verify_files`'s.
    """
    from .audit import sealed_voids
    from .parts import mesh_defects

    _check_mesh_path(mesh_path)
    mesh = read_print_mesh(mesh_path)
    n_shells = mesh.face_components()[1]
    bad_face, pinched = mesh_defects(mesh)
    n_voids, void_mm3 = sealed_voids(mesh)
    open_f = int(bad_face.sum())
    pinch_f = int((pinched & ~bad_face).sum())
    failed = []
    if open_f:
        failed.append(f"mesh: not watertight ({open_f} faces on open or mis-oriented edges)")
    if pinch_f:
        failed.append(f"mesh: not manifold ({pinch_f} faces at pinched vertices)")
    if n_voids:
        failed.append(f"voids: {n_voids} sealed cavities inside the parts ({void_mm3:.3g} mm³)")
    overall = {"shells": int(n_shells), "parts": int(n_shells - n_voids), "watertight": open_f == 0,
               "manifold": open_f == 0 and pinch_f == 0, "voids": n_voids, "voids_mm3": round(void_mm3, 4)}
    return {"files": {"mesh": str(mesh_path), "report": None, "shells": int(n_shells)},
            "overall": overall, "failed": failed, "ok": not failed}
