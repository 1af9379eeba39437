"""Typed results of a carve and of its checks, each with ``.failed`` and ``.to_json()``.

* :class:`JointReport` — one transition's joint: where it is (§5.1), what the
  optimiser made of it (§5.2, its critical areas), what the collision
  resolution did (§5.4), accepted or why not;
* :class:`PartCheck` — one part of the print: watertight and manifold;
* :class:`JointCheck` — one accepted joint on the print: its parts separate,
  its gap is at least d − voxel, its range sweep and capture (§5.2) pass;
* :class:`PrintChecks` — all of those and the overall checks (parts, gaps,
  sealed voids), with one line per failed check;
* :class:`CarveResult` — the print mesh, its parts and the report.

``to_json()`` writes the report's JSON (schema :data:`SCHEMA_VERSION`): the
same keys as the sections the CLI writes into ``X.report.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: The report's schema: 2 adds ``schema_version`` and names joint types by their registry name.
SCHEMA_VERSION = 2


def _vec(a, digits: int = 4) -> list[float]:
    return [round(float(x), digits) for x in np.asarray(a, dtype=np.float64).ravel()]


@dataclass
class JointReport:
    """One transition's joint (the report's ``joints`` entries; mm, mm², degrees)."""

    parent: str
    child: str
    type: str | None
    accepted: bool
    reason: str
    center: np.ndarray
    normal: np.ndarray
    r_max: float
    section_radius: float
    on_scale_axis: bool
    #: the designed joint (None where none was designed: no location, fused by the settings)
    joint: object = None
    #: the placed hull, for accepted joints (bumps as carved)
    hull: object = None
    #: the §5.4 outcome (carving.collisions.JointOutcome), when the joint reached the resolution
    collision: object = None
    #: what the animations asked of it (rig.animation.AnimationRange), with ranges from the animations
    animation: object = None
    #: how far (mm) the joint was moved from its transition into the child link (rig.locate.slide_into_child)
    offset: float = 0.0
    #: a joint too weak or infeasible here: the smallest height (mm) it is designed at (carving.placement)
    min_height: float | None = None

    @property
    def failed(self) -> list[str]:
        """A rejected joint is a design outcome, not a failed check: always empty."""
        return []

    def to_json(self) -> dict:
        e = {"parent": self.parent, "child": self.child, "type": self.type, "accepted": self.accepted,
             "reason": self.reason, "center": _vec(self.center), "normal": _vec(self.normal),
             "r_max": round(float(self.r_max), 4), "section_radius": round(float(self.section_radius), 4),
             "on_scale_axis": bool(self.on_scale_axis), "offset_mm": round(float(self.offset), 3)}
        j = self.joint
        if j is not None:
            params = j.parameters()
            e.update({"r": params.get("r"), "h": params.get("h"),
                      "areas_mm2": [round(a, 3) if math.isfinite(a) else None for a in j.areas],
                      "min_area_mm2": round(j.min_area, 3), "parameters": params,
                      "frame_rotation_deg": round(math.degrees(j.frame_rotation), 3)})
        if self.hull is not None:
            e.update({"bumps": int(len(self.hull.bump_centres())), "bump_radius_mm": self.hull.bump_radius,
                      "bumps_dropped": self.hull.bumps_dropped or None})
        c = self.collision
        e.update({"r_max_initial": round(float(c.r_max_initial if c else self.r_max), 4),
                  "r_max_final": (round(float(c.r_max if c else self.r_max), 4) if self.accepted else None),
                  "status": (c.status if c is not None and (self.accepted or c.status == "excluded")
                             else "rejected"),
                  "group": ("C" + ".".join(str(x) for x in c.group) if c is not None and c.group else None)})
        if self.animation is not None:
            e["animation"] = self.animation.to_json()
        if not self.accepted and self.joint is not None and not self.joint.feasible:
            e["min_height_mm"] = self.min_height
        return e


@dataclass
class PartCheck:
    """One part of the print: closed and manifold (checks.audit.part_topology)."""

    part: int
    faces: int
    watertight: bool
    manifold: bool
    open_faces: int
    faces_at_pinched_vertices: int
    #: the carved grid's body it is, -1 where none was found
    body: int = -1
    fabrication_body: int | None = None
    point: list | None = None

    @property
    def failed(self) -> list[str]:
        if not self.watertight:
            return [f"part {self.part}: not watertight ({self.open_faces} faces on open or mis-oriented edges)"]
        if not self.manifold:
            return [f"part {self.part}: not manifold ({self.faces_at_pinched_vertices} faces at pinched vertices)"]
        return []

    def to_json(self) -> dict:
        e = {"part": self.part, "faces": self.faces, "watertight": self.watertight, "manifold": self.manifold,
             "open_faces": self.open_faces, "faces_at_pinched_vertices": self.faces_at_pinched_vertices,
             "body": int(self.body)}
        if self.fabrication_body is not None:
            e["fabrication_body"] = int(self.fabrication_body)
        if self.point is not None:
            e["point"] = self.point
        return e


@dataclass
class JointCheck:
    """One accepted joint on the print (checks.audit.audit_print), mm and voxels."""

    parent: str
    child: str
    #: what ``sdfjoint verify`` needs to rebuild the joint (checks.audit.joint_description)
    description: dict
    child_part: int | None
    parent_part: int | None
    separate: bool
    gap_mm: float | None
    gap_ok: bool
    #: the range sweep and capture (checks.motion.JointMotion as JSON, plus ``sweep_ok``)
    motion: dict
    sweep_ok: bool
    range_ok: bool
    capture_ok: bool
    d: float
    voxel: float

    @property
    def ok(self) -> bool:
        return self.separate and self.gap_ok and self.range_ok and self.capture_ok

    @property
    def failed(self) -> list[str]:
        label = f"joint {self.parent} -> {self.child}"
        if not self.separate:
            both = self.child_part is not None and self.child_part == self.parent_part
            return [f"{label}: parts not separate (child and parent are "
                    f"{'one part' if both else 'not both found'})"]
        out = []
        if not self.gap_ok:
            out.append(f"{label}: gap {self.gap_mm:.3f} mm < d - voxel = {self.d - self.voxel:.3f} mm")
        mo = self.motion
        if not self.sweep_ok:
            out.append(f"{label}: range sweep failed ({_why_range(mo)})")
        elif not self.range_ok:
            out.append(f"{label}: moves beyond its range (least overlap one step beyond: "
                       f"{_num(mo, 'least_beyond_overlap'):.2f} voxels)")
        if not self.capture_ok:
            out.append(f"{label}: capture failed ({_why_capture(mo)})")
        return out

    def to_json(self) -> dict:
        return {"parent": self.parent, "child": self.child, **self.description,
                "parts": {"child": self.child_part, "parent": self.parent_part}, "separate": self.separate,
                "gap_mm": self.gap_mm, "gap_ok": self.gap_ok, "motion": self.motion,
                "range_ok": self.range_ok, "capture_ok": self.capture_ok, "ok": self.ok}


def _num(mo: dict, key: str) -> float:
    v = mo[key] if key in mo else None
    return float(v) if isinstance(v, (int, float)) else float("nan")


def _why_range(mo: dict) -> str:
    w = _num(mo, "worst_inside_overlap")
    if math.isfinite(w):
        return f"the child overlaps its parent by {w:.2f} voxels within the range"
    return mo["reason"] if mo.get("reason") else "no result"


def _why_capture(mo: dict) -> str:
    c = _num(mo, "least_capture_overlap")
    if math.isfinite(c):
        return f"pulled out past its play the child overlaps its parent by only {c:.2f} voxels"
    return mo["reason"] if mo.get("reason") else "no result"


@dataclass
class PrintChecks:
    """Every check of the print (§4, §5.2, §6): per joint, per part and overall."""

    d: float
    voxel: float
    joints: list[JointCheck]
    parts: list[PartCheck]
    n_parts: int
    expected_parts: int
    parts_match: bool
    #: bodies of the carved grid (named in the parts line when they do not match)
    grid_bodies: int
    min_gap_mm: float
    min_gap_pair: tuple[int, int] | None
    voids: int
    voids_mm3: float
    voids_allowed: bool

    @property
    def gap_ok(self) -> bool:
        return not math.isfinite(self.min_gap_mm) or self.min_gap_mm >= self.d - self.voxel

    @property
    def voids_ok(self) -> bool:
        return self.voids_allowed or self.voids == 0

    def overall(self) -> dict:
        best = self.min_gap_mm
        return {
            "parts": self.n_parts, "expected_parts": int(self.expected_parts),
            "parts_separate": bool(self.parts_match),
            "min_gap_mm": round(best, 4) if math.isfinite(best) else None,
            "min_gap_pair": list(self.min_gap_pair) if self.min_gap_pair else None,
            "gap_ok": self.gap_ok,
            "range_ok": all(j.range_ok for j in self.joints),
            "capture_ok": all(j.capture_ok for j in self.joints),
            "joints_separate": all(j.separate for j in self.joints),
            "watertight": bool(self.parts) and all(p.watertight for p in self.parts),
            "manifold": bool(self.parts) and all(p.manifold for p in self.parts),
            "voids": self.voids, "voids_mm3": round(self.voids_mm3, 4), "voids_ok": self.voids_ok}

    @property
    def failed(self) -> list[str]:
        """One line per failed check: parts, joints, gaps, voids, then each part's surface."""
        out = []
        if not self.parts_match:
            out.append(f"parts: {self.n_parts} parts, expected {self.expected_parts} (links as the joints "
                       f"divide them), {self.grid_bodies} bodies in the grid")
        for j in self.joints:
            out += j.failed
        if not self.gap_ok:
            a, b = self.min_gap_pair
            out.append(f"gap: parts {a} and {b} are {self.min_gap_mm:.3f} mm apart < d - voxel = "
                       f"{self.d - self.voxel:.3f} mm")
        if not self.voids_ok:
            out.append(f"voids: {self.voids} sealed cavities inside the parts ({self.voids_mm3:.3g} mm³; a "
                       "printer traps resin or support in them)")
        for p in self.parts:
            out += p.failed
        return out

    def to_json(self) -> dict:
        failed = self.failed
        return {"d_mm": self.d, "voxel_mm": self.voxel, "joints": [j.to_json() for j in self.joints],
                "parts": [p.to_json() for p in self.parts], "overall": self.overall(),
                "failed": failed, "ok": not failed}


#: The carve's own checks, by the name the CLI's error line gives, and the report key they read.
_OUTPUT_CHECKS = (("parts", "parts_match"), ("watertight", "all_watertight"), ("gap", "gap_ok"),
                  ("inside input", "inside_input_ok"))
_PRINT_CHECKS = (("joint parts", "joints_separate"), ("range", "range_ok"), ("capture", "capture_ok"),
                 ("manifold", "manifold"), ("voids", "voids_ok"))


@dataclass
class CarveResult:
    """What :func:`sdfjoint.carve` produced: the print mesh, its parts, the joints, checks and report."""

    mesh: object
    face_part: np.ndarray
    joints: list[JointReport]
    checks: PrintChecks
    #: the report's other sections (input, settings, links, transitions, grid, output, ...), as JSON
    sections: dict = field(default_factory=dict)
    carved: object = None

    @property
    def parts(self) -> list:
        """The print's parts as separate meshes (copies; one per carved body)."""
        n = int(self.face_part.max()) + 1 if len(self.face_part) else 0
        return [self.mesh.submesh(self.face_part == p) for p in range(n)]

    @property
    def failed(self) -> list[str]:
        """The names of the failed checks (empty when the print passes every one)."""
        o = self.sections["output"]
        po = self.checks.overall()
        return ([name for name, key in _OUTPUT_CHECKS if not o[key]]
                + [name for name, key in _PRINT_CHECKS if not po[key]])

    def to_json(self) -> dict:
        """The report (``X.report.json``), sections in the order the CLI writes them."""
        s = self.sections
        out = {"schema_version": SCHEMA_VERSION}
        for key in s:
            out[key] = s[key]
            if key == "thin_regions":
                out["joints"] = [j.to_json() for j in self.joints]
        out["print_checks"] = self.checks.to_json()
        return out

    @cached_property
    def report(self) -> dict:
        """:meth:`to_json`, built once; the CLI adds the files it wrote to it."""
        return self.to_json()
