"""The whole carve, stage by stage (Fig. 3), with settings, timings and a report.

``run_carve`` calls each stage's function in the paper's order and collects
what a user needs to judge the result; the CLI prints it and writes it as JSON.
"""

from __future__ import annotations

import logging
import math
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import SettingsError

log = logging.getLogger(__name__)

Progress = Callable[[str, float], None]


@dataclass
class PrinterSettings:
    """Device-dependent settings of §6 (mm, mm²)."""

    clearance: float = 0.3  # d: minimal distance between parts
    min_area: float = 10.0  # A_min: critical area threshold
    bump_radius: float = 0.7  # r_b: friction bump radius (§5.3); 0 = no bumps
    name: str = "objet-veroclear"  # the profile these came from (sdfjoint.printers)


@dataclass
class CarveSettings:
    """Everything a carve depends on (units: mm, degrees)."""

    height: float = 150.0
    voxel: float = 0.15
    printer: PrinterSettings = field(default_factory=PrinterSettings)
    opening_range_deg: float = 5.0
    degeneracy_factor: float = 3.75
    seed: int = 0
    band_voxels: float = 3.0
    max_bytes: int = 8 * 2**30
    centres: str = "scale-axis"  # or "section": largest inscribed sphere in the cross-section
    #: pieces floating free of the main body: "auto" (fuse within d, drop specks, keep the rest),
    #: "keep", "drop" or "attach" (sdfjoint.solid.floating)
    floating: str = "auto"
    keep_voids: bool = False  # keep sealed cavities of the solid instead of filling them (sdfjoint.solid.voids)
    #: simplification's error bound (mm) after marching cubes; None: simplify.default_max_error; 0: none
    max_error: float | None = None
    max_triangles: int | None = None  # a budget for the print's triangles (the bound may grow to 4x)
    scale_factor: float = 1.1  # s of the scale axis transform (Miklos et al. 2010)
    #: per-joint settings keyed by the child link's bone name (``--joints`` file), over ``default_joint``
    joints: dict = field(default_factory=dict)
    default_joint: "JointSpec | None" = None
    joints_file: str | None = None  # where ``joints`` came from (named in errors and the report)

    def simplify_error(self) -> float:
        """The error bound (mm) the print is simplified within (sdfjoint.mesh.simplify)."""
        from .mesh.simplify import default_max_error

        if self.max_error is not None:
            return float(self.max_error)
        return default_max_error(self.voxel, self.printer.clearance)

    def joint_spec(self, child_name: str) -> "JointSpec":
        """The user's JointSpec for the joint whose child link is ``child_name`` (§5.2)."""
        from .joints.settings import JointSpec

        if child_name in self.joints:
            return self.joints[child_name]
        if self.default_joint is not None:
            return self.default_joint
        return JointSpec(beta_deg=self.opening_range_deg)

    def validate(self) -> list[str]:
        """Raise SettingsError on an impossible setting; return warnings."""
        warnings = []
        d = self.printer.clearance
        if not (math.isfinite(self.height) and self.height > 0):
            raise SettingsError(f"--height must be > 0 mm, got {self.height:g}")
        if not (math.isfinite(d) and d > 0):
            raise SettingsError(f"--clearance must be > 0 mm, got {d:g}")
        if not (math.isfinite(self.voxel) and self.voxel > 0):
            raise SettingsError(f"--voxel must be > 0 mm, got {self.voxel:g}")
        if self.voxel >= d:
            raise SettingsError(
                f"--voxel {self.voxel:g} mm cannot resolve the clearance d = {d:g} mm: "
                f"use a voxel below d (d/2 = {d / 2:g} mm or finer is recommended)")
        if self.voxel > d / 2:
            warnings.append(f"voxel {self.voxel:g} mm is coarser than d/2 = {d / 2:g} mm: "
                            "gaps may come out narrower than d by up to one voxel")
        rb = self.printer.bump_radius
        if not (math.isfinite(rb) and rb >= 0):
            raise SettingsError(f"--bump-radius must be >= 0 mm, got {rb:g}")
        if 0 < rb <= d:  # a bump no larger than the gap would never touch the socket (§5.3)
            warnings.append(f"friction bumps left out: r_b = {rb:g} mm is not larger than d = {d:g} mm "
                            "(set --bump-radius above d to get them)")
            self.printer.bump_radius = 0.0
        if not (math.isfinite(self.printer.min_area) and self.printer.min_area >= 0):
            raise SettingsError(f"--min-area must be >= 0 mm², got {self.printer.min_area:g}")
        if not (0 <= self.opening_range_deg < 90):
            raise SettingsError(f"--range must be in [0, 90) degrees, got {self.opening_range_deg:g}")
        if not (self.degeneracy_factor > 1):
            raise SettingsError(f"--degeneracy-factor must be > 1, got {self.degeneracy_factor:g}")
        if self.floating not in ("auto", "keep", "drop", "attach"):
            raise SettingsError(f"--floating must be auto, keep, drop or attach, got '{self.floating}'")
        if self.centres not in ("scale-axis", "section"):
            raise SettingsError(f"--centres must be 'scale-axis' or 'section', got '{self.centres}'")
        if not (math.isfinite(self.scale_factor) and self.scale_factor >= 1.0):
            raise SettingsError(f"--scale-factor must be >= 1, got {self.scale_factor:g}")
        if self.max_error is not None and not (math.isfinite(self.max_error) and self.max_error >= 0):
            raise SettingsError(f"--max-error must be >= 0 mm, got {self.max_error:g}")
        if self.max_error is not None and self.max_error >= (d - self.voxel) / 2 and self.max_error > 0:
            warnings.append(f"--max-error {self.max_error:g} mm may close the gaps between moving parts below "
                            f"d - voxel = {d - self.voxel:g} mm (each side moves by up to the error)")
        if self.max_triangles is not None and not (self.max_triangles >= 1):
            raise SettingsError(f"--max-triangles must be >= 1, got {self.max_triangles}")
        if self.height / self.voxel > 20000:
            raise SettingsError(f"--voxel {self.voxel:g} mm is too fine for a {self.height:g} mm "
                                "character (more than 20000 voxels along its height)")
        from .joints.settings import validate_joint_specs

        warnings += validate_joint_specs(self)
        return warnings


@dataclass
class CarveResult:
    """What ``run_carve`` produced: the print mesh, its parts and the report."""

    mesh: object
    face_part: np.ndarray
    report: dict
    carved: object = None

    @property
    def parts(self) -> list:
        """The print's parts as separate meshes (copies; one per carved body)."""
        n = int(self.face_part.max()) + 1 if len(self.face_part) else 0
        return [self.mesh.submesh(self.face_part == p) for p in range(n)]


class _Timer:
    def __init__(self, progress: Progress | None):
        self.seconds: dict[str, float] = {}
        self.progress = progress

    def within(self, stage: str) -> Progress | None:
        """A progress callback for a stage's own steps: reported as fractions of ``stage``."""
        if self.progress is None:
            return None
        return lambda step, f: self.progress(f"{stage} ({step})" if step and step != stage else stage,
                                             min(max(float(f), 0.0), 1.0) * 0.999 + 1e-6)

    @contextmanager
    def stage(self, name: str):
        if self.progress:
            self.progress(name, 0.0)
        t = time.perf_counter()
        yield
        # a stage entered again (the carve's retries, its crumbs) adds up
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t
        if self.progress:
            self.progress(name, 1.0)


def _vec(a) -> list[float]:
    return [round(float(x), 4) for x in np.asarray(a).ravel()]


def run_carve(path: str | Path, settings: CarveSettings, *, progress: Progress | None = None,
              keep_grid: bool = False) -> CarveResult:
    """Load, segment, build the fabrication grid, place, optimise and carve joints, mesh.

    Returns the print mesh (mm, Z up, standing on z = 0) and a report dict;
    with ``keep_grid`` also the carved grid (otherwise its bricks are freed once
    meshed). Nothing is written to disk here.
    """
    from .carving.hulls import JointHull, ZoneError, carve_in_place, outside_input as carve_outside, uncarve
    from .mesh.extract import extract_mesh
    from .solid.fabrication import build_fabrication_grid
    from .joints.ball import design_joint
    from .io.load import load_skinned
    from .rig.locate import exposed_faces, locate_joints
    from .solid.floating import handle_floating, min_printable_volume
    from .solid.voids import fill_voids
    from .solid.scale_axis import scale_axis, thin_regions
    from .mesh.query import MeshQuery
    from .rig.segment import segment
    from .grid.labels import components
    from .checks.parts import check_parts, mesh_defects, part_gaps, separated_joints, split_parts

    warnings = settings.validate()
    timer = _Timer(progress)
    d = settings.printer.clearance
    beta = math.radians(settings.opening_range_deg)

    with timer.stage("load"):
        mesh = load_skinned(path, height=settings.height)
    from .joints.settings import check_joint_settings

    with timer.stage("segment"):
        parents = check_joint_settings(settings, mesh, None, warnings)
        seg = segment(mesh, degeneracy_factor=settings.degeneracy_factor, seed=settings.seed, parents=parents)
        check_joint_settings(settings, mesh, seg, warnings)
    with timer.stage("fabrication grid"):
        fab = build_fabrication_grid(mesh.vertices, mesh.faces, voxel=settings.voxel,
                                     band_voxels=settings.band_voxels, max_bytes=settings.max_bytes,
                                     progress=timer.within("fabrication grid"))
        grid = fab.grid
    min_volume = min_printable_volume(settings.printer.min_area, d)
    with timer.stage("fabrication bodies"):
        # sealed cavities first: a piece inside one (an eye in a hollow head) is then fused
        voids = fill_voids(grid, fill=not settings.keep_voids)
        fab_comp = components(grid)
        changed, floating = handle_floating(grid, mode=settings.floating, comps=fab_comp,
                                            strut_radius=math.sqrt(settings.printer.min_area / math.pi),
                                            fuse_gap=d, min_volume=min_volume)
        if changed is not grid:
            grid = changed
            fab_comp = components(grid)
        fab_bodies = fab_comp.count
    with timer.stage("surface query"):
        query = MeshQuery(mesh.vertices, exposed_faces(mesh.vertices, mesh.faces, grid))
    axis = None
    if settings.centres == "scale-axis":
        with timer.stage("scale axis"):
            axis = scale_axis(grid, query, scale=settings.scale_factor)
    with timer.stage("joint locations"):
        locs = locate_joints(seg, grid, query, axis=axis)
    with timer.stage("joints"):
        candidates: list[JointHull] = []
        rejected: list[tuple[object, object, str]] = []
        for loc in locs:
            if not loc.ok:
                rejected.append((loc, None, loc.reason))
                continue
            spec = settings.joint_spec(mesh.link_names[seg.transitions[loc.transition].child])
            if spec.type == "none":
                rejected.append((loc, None, "fused by the joint settings"))
                continue
            j = design_joint(spec, loc.r_max, d, a_min=settings.printer.min_area,
                             bump_radius=settings.printer.bump_radius)
            if not j.feasible:
                rejected.append((loc, j, j.reason))
                continue
            try:
                candidates.append(JointHull.build(grid, loc, j))
            except ZoneError as exc:
                rejected.append((loc, j, str(exc)))
    # §5.4: shrink colliding joints (centres fixed), exclude one only when a group
    # cannot be resolved otherwise (sdfjoint.carving.collisions)
    with timer.stage("collisions"):
        from .carving.collisions import resolve_on_grid

        child_of = [mesh.link_names[seg.transitions[h.location.transition].child] for h in candidates]
        resolution = resolve_on_grid(grid, candidates, [settings.joint_spec(c) for c in child_of],
                                     d=d, a_min=settings.printer.min_area, names=child_of,
                                     bump_radius=settings.printer.bump_radius)
        collision_of = {h.location.transition: o for h, o in zip(candidates, resolution.joints)}
        accepted: list[JointHull] = []
        for h0, h, o in zip(candidates, resolution.hulls, resolution.joints):
            if h is None:
                rejected.append((h0.location, h0.joint, o.reason))
            else:
                accepted.append(h)
        accepted.sort(key=lambda h: -h.joint.min_area)
    # the carve works on the fabrication grid itself (no copy of its pool): what it
    # needs of the input later is the undo record and the bodies' labels
    fab_grid_report = {"bricks": grid.n_bricks, "dense_equivalent_mb": round(grid.dense_nbytes() / 2**20, 2),
                       "lattice": list(grid.shape), "fabrication_memory_mb": round(grid.nbytes / 2**20, 2)}
    fab_comp = fab_comp.detached()
    undo = None
    for _round in range(len(accepted) + 1):
        with timer.stage("carve"):
            if undo is not None:
                uncarve(grid, undo)
            undo = carve_in_place(grid, accepted)
            carved = grid
            # bodies: only the touched bricks are labelled again
            carved_parts = components(carved, reuse=(fab_comp, undo.touched()))
            ok_mask = separated_joints(carved_parts, accepted)
        if all(ok_mask):
            break
        keep = []
        for h, ok in zip(accepted, ok_mask):
            if ok:
                keep.append(h)
            else:
                rejected.append((h.location, h.joint,
                                 "does not separate its links (the cross-section reaches beyond the hull)"))
        accepted = keep
    # crumbs: bodies with no joint's ball or socket in them that are too small to print
    # (chips the cuts broke off a body, dust the input carried) are removed and reported
    with timer.stage("carve"):
        crumbs = _find_crumbs(carved_parts, accepted, settings.voxel, min_volume,
                              fab_comp.body_of_points(carved_parts.representative_points()))
        if len(crumbs):
            from .grid.labels import drop_bodies

            # relabelled over the carved labels (no third label array), only the bricks that held a crumb
            carved_parts = drop_bodies(carved, carved_parts, crumbs)
    # which fabrication body each carved body came from; then drop the labels
    fab_of_body = fab_comp.body_of_points(carved_parts.representative_points())
    del fab_comp
    # how far the print's surface gets out of the input, measured where marching
    # cubes will put its vertices; then the fabrication grid is no longer needed
    outside_input = carve_outside(carved, undo)
    del grid, fab, changed, undo  # (changed: the same fabrication grid, or the one floating pieces changed)
    # range sweep and capture need the carved grid's values (audit.py); they run before
    # meshing so that their dense blocks never share memory with the print mesh
    with timer.stage("motion"):
        from .checks.audit import joint_description, joint_motions

        motions = joint_motions(carved, carved_parts, accepted, voxel=settings.voxel)
    with timer.stage("mesh"):
        out = extract_mesh(carved, progress=timer.within("mesh"))
    report_grid = {"bricks_carved": carved.n_bricks, "memory_mb": round(carved.nbytes / 2**20, 2)}
    if not keep_grid:  # part lookups below need the carved grid's index, not its values
        carved.bricks = np.empty((0,) + carved.bricks.shape[1:], dtype=np.float32)  # not a view: frees them
        carved._buf = None
    with timer.stage("verify"):
        face_part, part_fab, n_shells = split_parts(out, carved_parts, fab_of_body)
        # gaps (overall and per pair) measured exactly on marching cubes' even triangles; the
        # simplified print's are bounded below from them (sdfjoint.mesh.simplify.Simplification)
        raw_gaps = part_gaps(out, face_part, part_fab, d=d, voxel=settings.voxel)
    raw_triangles = int(len(out.faces))
    with timer.stage("simplify"):
        from .mesh.simplify import simplify_print

        out, face_part, simplified = simplify_print(out, face_part, max_error=settings.simplify_error(),
                                                    max_triangles=settings.max_triangles,
                                                    progress=timer.within("simplify"))
    with timer.stage("verify"):
        if simplified.triangles_after != raw_triangles:
            from .checks import _audit_kernels as _ak

            n_shells = _ak.shells(out.faces, len(out.vertices))  # of the mesh written
        # the gaps of the print written: no surface moved farther from its raw one than
        # deviation_to_raw, so no two parts came closer by more than twice that
        gaps = _gaps_less(raw_gaps, 2.0 * simplified.deviation_to_raw_mm)
        defects = mesh_defects(out)
        checks = check_parts(out, n_shells, face_part, part_fab, outside_input, d=d, voxel=settings.voxel,
                             gaps=gaps, defects=defects)
        n_parts = len(part_fab)

    # one part per joint plus one per fabrication body that is still printed (a body wholly
    # removed as a crumb is not)
    printed_bodies = int(len(np.unique(fab_of_body[fab_of_body >= 0]))) if len(fab_of_body) else 0
    expected = len(accepted) + printed_bodies
    thin = thin_regions(axis, settings.printer.min_area) if axis is not None else []
    report = {
        "input": {"path": str(path), **mesh.info,
                  "left_out": [{"name": x.name, "reason": x.reason} for x in mesh.left_out]},
        "settings": {"height_mm": settings.height, "voxel_mm": settings.voxel,
                     "printer": settings.printer.name,
                     "clearance_mm": d, "min_area_mm2": settings.printer.min_area,
                     "bump_radius_mm": settings.printer.bump_radius,
                     "opening_range_deg": settings.opening_range_deg,
                     "degeneracy_factor": settings.degeneracy_factor, "seed": settings.seed,
                     "centres": settings.centres, "scale_factor": settings.scale_factor,
                     "floating": settings.floating, "keep_voids": settings.keep_voids,
                     "max_error_mm": settings.simplify_error(), "max_triangles": settings.max_triangles,
                     "scale_axis_points": (int(len(axis.points)) if axis is not None else None),
                     "band_voxels": settings.band_voxels,
                     "joint_settings": _joint_settings_report(settings)},
        "warnings": warnings,
        "links": [{"name": n, "parent": (mesh.link_names[p] if p >= 0 else None),
                   "vertices": int(seg.link_vertex_counts[i])}
                  for i, (n, p) in enumerate(zip(mesh.link_names, mesh.link_parent))],
        "transitions": [{"parent": mesh.link_names[t.parent], "child": mesh.link_names[t.child],
                         "points": int(len(t.points)), "center": _vec(t.center),
                         "normal": _vec(t.normal), "eigenvalues": _vec(t.eigenvalues),
                         "ratio": (round(t.ratio, 3) if math.isfinite(t.ratio) else None),
                         "kept": t.kept, "reason": t.reason, "ambiguous_order": t.ambiguous_order}
                        for t in seg.transitions],
        "floating_pieces": [{"body": f.body, "volume_mm3": round(f.volume_mm3, 3),
                             "centre": _vec(f.centre), "gap_mm": round(f.distance_mm, 3),
                             "action": f.action, "reason": f.reason} for f in floating],
        "floating": {"mode": settings.floating, "fuse_gap_mm": d, "min_volume_mm3": round(min_volume, 3),
                     "min_volume_rule": "a ball of cross-section A_min (radius max(sqrt(A_min/pi), d))",
                     **{a: sum(f.action == a for f in floating)
                        for a in ("fused", "attached", "dropped", "kept")}},
        "voids": voids.to_json(),
        "thin_regions": {"count": len(thin), "necks": sum(t.kind == "neck" for t in thin),
                         "note": "cross-sections below A_min (§4), from the scale axis; not "
                         "thickened; necks join thicker parts, tips end one",
                         "thinnest": [{"kind": t.kind, "point": _vec(t.point),
                                       "radius_mm": round(t.radius, 3), "area_mm2": round(t.area, 3),
                                       "axis_points": t.points} for t in thin[:20]]},
        "joints": [_joint_entry(mesh, seg, h.location, h.joint, True, "",
                                collision_of.get(h.location.transition), hull=h) for h in accepted]
        + [_joint_entry(mesh, seg, loc, j, False, why, collision_of.get(loc.transition))
           for loc, j, why in rejected],
        "collisions": {"groups": resolution.groups, "shrinks": resolution.shrinks,
                       "resets": resolution.resets, "excluded": len(resolution.excluded),
                       "collision_tests": resolution.collision_tests},
        "grid": {"voxel_mm": settings.voxel, **fab_grid_report, **report_grid},
        "output": {"parts": n_parts, "parts_in_grid": carved_parts.count,
                   "crumbs_removed": int(len(crumbs)),
                   "fabrication_bodies": fab_bodies, "printed_bodies": printed_bodies,
                   "accepted_joints": len(accepted), "expected_parts": expected,
                   "parts_match": n_parts == expected == carved_parts.count, **checks,
                   "triangles": int(len(out.faces)), "triangles_raw": raw_triangles,
                   "min_gap_raw_mm": (round(raw_gaps[0], 4) if math.isfinite(raw_gaps[0]) else None)},
        "simplify": simplified.to_json(),
        "seconds": {k: round(v, 3) for k, v in timer.seconds.items()},
    }
    with timer.stage("print checks"):  # per joint and overall (issue 5, audit.py)
        from .checks.audit import audit_print

        report["print_checks"] = audit_print(
            out, face_part, carved_parts, [joint_description(h) for h in accepted], motions,
            d=d, voxel=settings.voxel, parts_match=report["output"]["parts_match"], expected_parts=expected,
            part_fab=part_fab, names=[(e["parent"], e["child"]) for e in report["joints"][:len(accepted)]],
            gaps=gaps, defects=defects, voids_allowed=settings.keep_voids)
        del gaps, defects
    report["seconds"] = {k: round(v, 3) for k, v in timer.seconds.items()}
    return CarveResult(out, face_part, report, carved if keep_grid else None)


def _gaps_less(gaps: tuple, by: float) -> tuple:
    """``part_gaps``' (smallest, pair, per-pair) with every distance lowered by ``by`` mm (at least 0)."""
    best, pair, pairs = gaps
    if by <= 0:
        return gaps
    return (max(best - by, 0.0), pair, {k: max(v - by, 0.0) for k, v in pairs.items()})


#: Bodies smaller than this (mm³) that hold no joint's ball or socket are removed, whatever else.
CRUMB_MM3 = 1.0


def _find_crumbs(carved_parts, hulls, voxel: float, min_volume: float, fab_of_body: np.ndarray) -> np.ndarray:
    """Carved bodies to remove: no joint's ball or socket in them, and too small to print.

    A chip (a body cut off a fabrication body that also has other carved
    bodies) is a crumb below ``min_volume`` (:func:`sdfjoint.solid.floating.min_printable_volume`:
    it would rattle loose in a joint's gap); a whole fabrication body, which
    the floating-piece policy has already judged, only below ``CRUMB_MM3``.
    """
    if carved_parts.count <= 1:
        return np.zeros(0, dtype=np.int64)
    keep = set()
    if hulls:
        pts = np.array([p for h in hulls for p in (h.child_point(), h.parent_point())])
        keep = set(int(b) for b in carved_parts.body_of_points(pts) if b >= 0)
    keep.add(0)  # the largest body is never a crumb
    fab = np.asarray(fab_of_body)
    per_fab = np.bincount(fab[fab >= 0]) if (fab >= 0).any() else np.zeros(0, dtype=np.int64)
    chip = np.array([f >= 0 and per_fab[f] > 1 for f in fab], dtype=bool)
    volume = carved_parts.voxels * voxel ** 3
    small = np.where(chip, volume < min_volume, volume < CRUMB_MM3)
    return np.array([b for b in range(carved_parts.count) if small[b] and b not in keep], dtype=np.int64)


def _joint_settings_report(settings: CarveSettings) -> dict:
    """The joint settings a carve used (§5.2): file, defaults, and each bone's spec."""
    from .joints.settings import default_spec

    dflt = default_spec(settings)
    return {"file": settings.joints_file, "defaults": dflt.values(),
            "joints": {b: s.values() for b, s in settings.joints.items()}}


def _joint_parameters(j) -> dict:
    """The joint type's own parameters (mm, degrees): ball (r, h, range), hinge (R, r, b, h, swings)."""
    deg = lambda x: round(math.degrees(float(x)), 3)  # noqa: E731
    mm = lambda x: round(float(x), 4) if math.isfinite(float(x)) else None  # noqa: E731
    if j.type == "hinge":
        return {"R": mm(j.R), "r": mm(j.r), "b": mm(j.b), "h": mm(getattr(j, "h", float("nan"))),
                "gamma_f_deg": deg(j.gamma_f), "gamma_b_deg": deg(j.gamma_b)}
    p = {"r": mm(j.r), "h": mm(j.h)}
    op = getattr(j, "opening", None)
    if op is not None and not op.is_constant:
        p.update({"phi_a_deg": deg(op.phi_a), "phi_b_deg": deg(op.phi_b)})
    else:
        p["beta_deg"] = deg(j.beta)
    return p


def _joint_entry(mesh, seg, loc, j, accepted: bool, reason: str, collision=None, hull=None) -> dict:
    """One joint of the report; ``collision`` is its §5.4 outcome (collisions.JointOutcome)."""
    t = seg.transitions[loc.transition]
    e = {"parent": mesh.link_names[t.parent], "child": mesh.link_names[t.child],
         "type": j.type if j is not None else ("none" if reason == "fused by the joint settings" else None),
         "accepted": accepted, "reason": reason,
         "center": _vec(loc.center), "normal": _vec(loc.normal),
         "r_max": round(float(loc.r_max), 4), "section_radius": round(float(loc.section_radius), 4),
         "on_scale_axis": bool(getattr(loc, "on_scale_axis", False))}
    if j is not None:
        e.update({"r": round(j.r, 4) if math.isfinite(j.r) else None,
                  "h": round(j.h, 4) if math.isfinite(j.h) else None,
                  "areas_mm2": [round(a, 3) if math.isfinite(a) else None for a in j.areas],
                  "min_area_mm2": round(j.min_area, 3), "parameters": _joint_parameters(j),
                  "frame_rotation_deg": round(math.degrees(getattr(j, "frame_rotation", 0.0)), 3)})
    if hull is not None:
        e.update({"bumps": int(len(hull.bump_centres())), "bump_radius_mm": hull.bump_radius,
                  "bumps_dropped": hull.bumps_dropped or None})
    # §5.4: initial and final r_max, and what the collision resolution did
    c = collision
    e.update({"r_max_initial": round(float(c.r_max_initial if c else loc.r_max), 4),
              "r_max_final": (round(float(c.r_max if c else loc.r_max), 4) if accepted else None),
              "status": (c.status if c is not None and (accepted or c.status == "excluded") else "rejected"),
              "group": ("C" + ".".join(str(x) for x in c.group) if c is not None and c.group else None)})
    return e
