"""The whole carve, stage by stage (Fig. 3), with settings, timings and a report.

``run_carve`` calls each stage in the paper's order: the rig (§5.1), the
fabrication solid (§3.1), joints designed at their locations and their
collisions resolved (§5.1–5.4), the carve (§5.3), the motion checks, the print
mesh and its checks. Each stage hands the next a small record; the result is a
:class:`~sdfjoint.report.CarveResult` that the CLI renders and writes as JSON.
"""

from __future__ import annotations

import logging
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from .errors import SettingsError
from .joints.settings import FUSED, NO_JOINT
from .report import CarveResult, JointReport
from .tolerances import defaults, tol

if TYPE_CHECKING:
    from .joints.settings import JointSpec

log = logging.getLogger(__name__)

Progress = Callable[[str, float], None]


@dataclass
class PrinterSettings:
    """Device-dependent settings of §6 (mm, mm²); the defaults are the default printer profile's."""

    clearance: float = field(default_factory=lambda: _profile().clearance)  # d: minimal distance between parts
    min_area: float = field(default_factory=lambda: _profile().min_area)  # A_min: critical area threshold
    #: r_b: friction bump radius (§5.3); 0 = no bumps
    bump_radius: float = field(default_factory=lambda: _profile().bump_radius)
    name: str = defaults.printer  # the profile these came from (sdfjoint.printers)


def _profile():
    from .printers import get_printer

    return get_printer(defaults.printer)


#: the floating-piece policies of sdfjoint.solid.floating and the joint-centre methods of §5.1
FLOATING_MODES = ("auto", "keep", "drop", "attach")
CENTRES = ("scale-axis", "section")


@dataclass
class CarveSettings:
    """Everything a carve depends on (units: mm, degrees; defaults in :data:`sdfjoint.tolerances.defaults`)."""

    height: float = defaults.height
    voxel: float = defaults.voxel
    printer: PrinterSettings = field(default_factory=PrinterSettings)
    opening_range_deg: float = defaults.beta_deg
    degeneracy_factor: float = defaults.degeneracy_factor
    seed: int = 0
    band_voxels: float = defaults.band_voxels
    max_bytes: int = int(defaults.max_memory_gb * 2**30)
    centres: str = "scale-axis"  # or "section": largest inscribed sphere in the cross-section
    #: pieces floating free of the main body: "auto" (fuse within d, drop specks, keep the rest),
    #: "keep", "drop" or "attach" (sdfjoint.solid.floating)
    floating: str = "auto"
    keep_voids: bool = False  # keep sealed cavities of the solid instead of filling them (sdfjoint.solid.voids)
    #: simplification's error bound (mm) after marching cubes; None: simplify.default_max_error; 0: none
    max_error: float | None = None
    max_triangles: int | None = None  # a budget for the print's triangles (the bound may grow to 4x)
    scale_factor: float = defaults.scale_factor  # s of the scale axis transform (Miklos et al. 2010)
    #: per-joint settings keyed by the child link's bone name (``--joints`` file), over ``default_joint``
    joints: dict = field(default_factory=dict)
    default_joint: "JointSpec | None" = None
    joints_file: str | None = None  # where ``joints`` came from (named in errors and the report)
    #: joint types, ranges and hinge axes from the file's animations (sdfjoint.rig.animation), over
    #: ``default_joint`` and under each bone's own keys of the settings file
    ranges_from_animation: bool = False
    #: the keys each bone's table of the settings file sets (they override the animations' key by
    #: key); a bone of ``joints`` missing here overrides them wholly
    joint_keys: dict = field(default_factory=dict)
    #: the rig preset (sdfjoint.rig.presets, beyond the paper): "auto" (the naming recognised), "none", or
    #: a naming forced; under the animations' ranges and each bone's own keys of the settings file
    rig: str = "auto"

    def simplify_error(self) -> float:
        """The error bound (mm) the print is simplified within (sdfjoint.mesh.simplify)."""
        from .mesh.simplify import default_max_error

        if self.max_error is not None:
            return float(self.max_error)
        return default_max_error(self.voxel, self.printer.clearance)

    def bump_radius_used(self) -> float:
        """r_b as the carve uses it: 0 when the bumps are no larger than d (they would never touch, §5.3)."""
        rb = self.printer.bump_radius
        return 0.0 if rb <= self.printer.clearance else float(rb)

    def joint_spec(self, child_name: str) -> "JointSpec":
        """The user's JointSpec for the joint whose child link is ``child_name`` (§5.2)."""
        from .joints.settings import JointSpec

        if child_name in self.joints:
            return self.joints[child_name]
        if self.default_joint is not None:
            return self.default_joint
        return JointSpec(beta_deg=self.opening_range_deg)

    def file_keys(self, child_name: str) -> dict:
        """The keys the settings file sets for ``child_name`` over what the animations ask (§5.2)."""
        if child_name not in self.joints:
            return {}
        if child_name in self.joint_keys:
            return dict(self.joint_keys[child_name])
        return self.joints[child_name].values()

    def validate(self) -> list[str]:
        """Raise SettingsError (naming the parameter) on an impossible setting; return warnings.

        Reads the settings only: the carve calls it once, before any work.
        """
        warnings = []
        d = self.printer.clearance

        def bad(param: str, message: str):
            raise SettingsError(f"{param} {message}", param=param)

        if not (math.isfinite(self.height) and self.height > 0):
            bad("height", f"must be > 0 mm, got {self.height:g}")
        if not (math.isfinite(d) and d > 0):
            bad("clearance", f"must be > 0 mm, got {d:g}")
        if not (math.isfinite(self.voxel) and self.voxel > 0):
            bad("voxel", f"must be > 0 mm, got {self.voxel:g}")
        if self.voxel >= d:
            bad("voxel", f"{self.voxel:g} mm cannot resolve the clearance d = {d:g} mm: "
                         f"use a voxel below d (d/2 = {d / 2:g} mm or finer is recommended)")
        if self.voxel > d / 2:
            warnings.append(f"voxel {self.voxel:g} mm is coarser than d/2 = {d / 2:g} mm: "
                            "gaps may come out narrower than d by up to one voxel")
        rb = self.printer.bump_radius
        if not (math.isfinite(rb) and rb >= 0):
            bad("bump_radius", f"must be >= 0 mm, got {rb:g}")
        if 0 < rb <= d:
            warnings.append(f"friction bumps left out: r_b = {rb:g} mm is not larger than d = {d:g} mm "
                            "(set --bump-radius above d to get them)")
        if not (math.isfinite(self.printer.min_area) and self.printer.min_area >= 0):
            bad("min_area", f"must be >= 0 mm², got {self.printer.min_area:g}")
        if not (0 <= self.opening_range_deg < 90):
            bad("opening_range_deg", f"must be in [0, 90) degrees, got {self.opening_range_deg:g}")
        if not (self.degeneracy_factor > 1):
            bad("degeneracy_factor", f"must be > 1, got {self.degeneracy_factor:g}")
        if self.floating not in FLOATING_MODES:
            bad("floating", f"must be auto, keep, drop or attach, got '{self.floating}'")
        if self.centres not in CENTRES:
            bad("centres", f"must be 'scale-axis' or 'section', got '{self.centres}'")
        from .rig.presets import MODES

        if self.rig not in MODES:
            bad("rig", f"must be one of {', '.join(MODES)}, got '{self.rig}'")
        if not (math.isfinite(self.scale_factor) and self.scale_factor >= 1.0):
            bad("scale_factor", f"must be >= 1, got {self.scale_factor:g}")
        if self.max_error is not None and not (math.isfinite(self.max_error) and self.max_error >= 0):
            bad("max_error", f"must be >= 0 mm, got {self.max_error:g}")
        margin = tol.min_gap(d, self.voxel)
        if self.max_error is not None and self.max_error >= margin / 2 and self.max_error > 0:
            warnings.append(f"--max-error {self.max_error:g} mm may close the gaps between moving parts below "
                            f"d - voxel = {margin:g} mm (each side moves by up to the error)")
        if self.max_triangles is not None and not (self.max_triangles >= 1):
            bad("max_triangles", f"must be >= 1, got {self.max_triangles}")
        if self.height / self.voxel > 20000:
            bad("voxel", f"{self.voxel:g} mm is too fine for a {self.height:g} mm "
                         "character (more than 20000 voxels along its height)")
        from .joints.settings import validate_joint_specs

        warnings += validate_joint_specs(self)
        return warnings


class _Timer:
    """Each stage's seconds, less the time numba spent compiling in it (``compile``, on its own)."""

    def __init__(self, progress: Progress | None):
        from .kernels import CompileClock

        self.seconds: dict[str, float] = {}
        self.progress = progress
        self.clock = CompileClock()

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
        before = self.clock.seconds
        with self.clock.measure():
            yield
        compiled = self.clock.seconds - before
        # a stage entered again (the carve's retries, its crumbs) adds up
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t - compiled
        if self.progress:
            self.progress(name, 1.0)

    def report(self) -> dict:
        out = {k: round(v, 3) for k, v in self.seconds.items()}
        out["compile"] = round(self.clock.seconds, 3)
        return out


class _Warnings(list):
    """The carve's warnings, each handed to ``warn`` as it is found."""

    def __init__(self, warn: Callable[[str], None] | None):
        super().__init__()
        self.warn = warn

    def append(self, w: str) -> None:
        super().append(w)
        if self.warn is not None:
            self.warn(w)

    def extend(self, ws) -> None:
        for w in ws:
            self.append(w)


def _vec(a) -> list[float]:
    return [round(float(x), 4) for x in np.asarray(a).ravel()]


@dataclass
class _Rig:
    """§5.1: the character and its rigid links and transitions."""

    mesh: object
    seg: object
    #: with ranges from the animations: the file's motion (io.animation.SkeletonMotion) and each kept
    #: transition's (rig.animation.JointMotion, by transition index)
    motion: object = None
    motions: dict = field(default_factory=dict)
    preset: object = None  # the joints the rig preset asks for (rig.presets.RigPreset)


@dataclass
class _Solid:
    """§3.1: the fabrication grid, its bodies and what repair did to them."""

    grid: object
    fab: object
    comps: object
    bodies: int
    voids: object
    floating: list
    changed: object
    min_volume: float
    #: clearance cuts between touching links that are not parent and child (carving.contacts)
    contacts: list = field(default_factory=list)


@dataclass
class _Joints:
    """§5.1–5.4: joint locations, the joints designed there, and the collision resolution's outcome."""

    axis: object
    accepted: list
    rejected: list
    collision_of: dict
    resolution: object
    #: where and from which spec each joint was built; the animations' ranges; the heights too weak
    #: joints are designed at (carving.placement.Placement)
    placed: object = None


@dataclass
class _Cut:
    """§5.3: the carved grid, its bodies and the joints that separate them."""

    grid: object
    parts: object
    accepted: list
    crumbs: np.ndarray
    fab_of_body: np.ndarray
    outside_input: float
    fab_grid_report: dict
    #: what §3.1's repair did, for the report (the fabrication grid itself is the carved one now)
    floating: list
    voids: object
    fab_bodies: int
    min_volume: float
    contacts: list = field(default_factory=list)
    #: range sweep and capture of each accepted joint on the carved grid (checks.audit.joint_motions)
    motions: list = field(default_factory=list)


@dataclass
class _Print:
    """The print mesh, its parts and what was measured on it."""

    mesh: object
    face_part: np.ndarray
    part_fab: np.ndarray
    n_shells: int
    raw_gaps: tuple
    gaps: tuple
    defects: tuple
    checks: dict
    raw_triangles: int
    simplified: object
    grid_report: dict


def run_carve(path: str | Path, settings: CarveSettings, *, progress: Progress | None = None,
              warn: Callable[[str], None] | None = None, keep_grid: bool = False) -> CarveResult:
    """Load, segment, build the fabrication grid, place, optimise and carve joints, mesh, check (Fig. 3).

    Returns the print mesh (mm, Z up, standing on z = 0), its joints, checks
    and report; with ``keep_grid`` also the carved grid (otherwise its bricks
    are freed once meshed). ``warn`` receives each warning as it is found (the
    settings' first). Nothing is written to disk here.
    """
    warnings = _Warnings(warn)
    warnings.extend(settings.validate())
    timer = _Timer(progress)
    rig = _load_and_segment(path, settings, timer, warnings)
    solid = _fabrication_solid(rig, settings, timer)
    joints = _design_joints(rig, solid, settings, timer)
    cut = _carve_joints(solid, joints, timer)
    del solid
    motions = cut.motions
    printed = _mesh_and_verify(cut, settings, timer, keep_grid)
    reports = [_joint_report(rig, h.location, h.joint, True, "", joints.collision_of.get(h.location.transition),
                             hull=h, animation=joints.placed.ranges.get(h.location.transition)) for h in cut.accepted]
    reports += [_joint_report(rig, loc, j, False, why, joints.collision_of.get(loc.transition),
                              animation=joints.placed.ranges.get(loc.transition),
                              min_height=joints.placed.min_height.get(loc.transition))
                for loc, j, why in joints.rejected]
    sections = _report_sections(path, settings, warnings, rig, joints, cut, printed)
    from .rig.roles import major_joints

    sections["rig"] = major_joints(rig.mesh.link_names, rig.mesh.link_parent, [r.child for r in reports if r.accepted])
    from .rig.presets import preset_report

    sections["rig_preset"] = preset_report(rig.preset, joints.placed.preset, rig.seg, rig.mesh.link_names, reports)
    with timer.stage("print checks"):
        from .checks.audit import audit_print, joint_description

        checks = audit_print(
            printed.mesh, printed.face_part, cut.parts, [joint_description(h) for h in cut.accepted], motions,
            d=settings.printer.clearance, voxel=settings.voxel, parts_match=sections["output"]["parts_match"],
            expected_parts=sections["output"]["expected_parts"], part_fab=printed.part_fab,
            names=[(r.parent, r.child) for r in reports[:len(cut.accepted)]],
            gaps=printed.gaps, defects=printed.defects, voids_allowed=settings.keep_voids)
    sections["seconds"] = timer.report()
    return CarveResult(printed.mesh, printed.face_part, reports, checks, sections,
                       cut.grid if keep_grid else None)


def _load_and_segment(path, settings: CarveSettings, timer: _Timer, warnings: list) -> _Rig:
    from .io.load import load_skinned
    from .joints.settings import check_joint_settings
    from .rig.presets import carve_preset
    from .rig.segment import segment

    with timer.stage("load"):
        mesh = load_skinned(path, height=settings.height)
        preset = carve_preset(settings.rig, path, mesh)  # a naming the rig does not have fails here
    with timer.stage("segment"):
        parents = check_joint_settings(settings, mesh, None, warnings)
        seg = segment(mesh, degeneracy_factor=settings.degeneracy_factor, seed=settings.seed, parents=parents)
        check_joint_settings(settings, mesh, seg, warnings)
    if not settings.ranges_from_animation:
        return _Rig(mesh, seg, preset=preset)
    from .rig.animation import transition_motions

    with timer.stage("animation"):
        motion, motions = transition_motions(path, mesh, seg, warnings)
    return _Rig(mesh, seg, motion, motions, preset)


def _fabrication_solid(rig: _Rig, settings: CarveSettings, timer: _Timer) -> _Solid:
    """§3.1: the fused solid's signed distance grid, its sealed voids filled and floating pieces handled."""
    from .carving.contacts import cut_contacts
    from .grid.labels import components
    from .solid.fabrication import build_fabrication_grid
    from .solid.floating import handle_floating, min_printable_volume
    from .solid.voids import fill_voids

    d = settings.printer.clearance
    with timer.stage("fabrication grid"):
        fab = build_fabrication_grid(rig.mesh.vertices, rig.mesh.faces, voxel=settings.voxel,
                                     band_voxels=settings.band_voxels, max_bytes=settings.max_bytes,
                                     progress=timer.within("fabrication grid"))
        grid = fab.grid
    min_volume = min_printable_volume(settings.printer.min_area, d)
    with timer.stage("fabrication bodies"):
        # sealed cavities first: a piece inside one (an eye in a hollow head) is then fused
        voids = fill_voids(grid, fill=not settings.keep_voids)
        comps = components(grid)
        changed, floating = handle_floating(grid, mode=settings.floating, comps=comps,
                                            strut_radius=math.sqrt(settings.printer.min_area / math.pi),
                                            fuse_gap=d, min_volume=min_volume)
        if changed is not grid:
            grid = changed
            comps = components(grid)
    with timer.stage("contact cuts"):
        # before the joints are located: they must see touching links apart
        contacts = cut_contacts(grid, rig.mesh, rig.seg, d)
        if contacts:
            comps = components(grid)
    return _Solid(grid, fab, comps, comps.count, voids, floating, changed, min_volume, contacts)


def _design_joints(rig: _Rig, solid: _Solid, settings: CarveSettings, timer: _Timer) -> _Joints:
    """§5.1 joint locations, §5.2 a joint of the spec's type at each, §5.4 collisions resolved."""
    from .carving.collisions import resolve_on_grid
    from .carving.contacts import ClearanceQuery
    from .carving.placement import place_joints
    from .mesh.query import MeshQuery
    from .rig.locate import exposed_faces, locate_joints
    from .solid.scale_axis import scale_axis

    mesh, seg, grid = rig.mesh, rig.seg, solid.grid
    d = settings.printer.clearance
    rb = settings.bump_radius_used()
    with timer.stage("surface query"):
        query = MeshQuery(mesh.vertices, exposed_faces(mesh.vertices, mesh.faces, grid))
    axis = None
    if settings.centres == "scale-axis":
        with timer.stage("scale axis"):
            axis = scale_axis(grid, query, scale=settings.scale_factor)
    with timer.stage("joint locations"):
        query = ClearanceQuery(query, solid.contacts)  # r_max sees the contact cuts' walls
        locs = locate_joints(seg, grid, query, axis=axis)
    # a preset's requests give way where §5.4 excludes a joint of their group (rig.presets.RigPreset.give_way)
    for _round in range(4):
        with timer.stage("joints"):
            placed = place_joints(locs, mesh, seg, grid, query, axis, settings, rig.motions, rig.preset)
            candidates, rejected, spec_of = placed.candidates, placed.rejected, placed.spec_of
        # §5.4: shrink colliding joints (centres fixed), exclude one only when a group
        # cannot be resolved otherwise (sdfjoint.carving.collisions)
        with timer.stage("collisions"):
            child_of = [mesh.link_names[seg.transitions[h.location.transition].child] for h in candidates]
            resolution = resolve_on_grid(grid, candidates, [spec_of[h.location.transition] for h in candidates],
                                         d=d, a_min=settings.printer.min_area, names=child_of, bump_radius=rb)
        fewer = rig.preset.give_way(resolution.joints, child_of) if rig.preset is not None and _round < 3 else None
        if fewer is None:
            break
        rig.preset = fewer
    collision_of = {h.location.transition: o for h, o in zip(candidates, resolution.joints)}
    accepted: list = []
    for h0, h, o in zip(candidates, resolution.hulls, resolution.joints):
        if h is None:
            rejected.append((h0.location, h0.joint, o.reason))
        else:
            accepted.append(h)
    accepted.sort(key=lambda h: -h.joint.min_area)
    return _Joints(axis, accepted, rejected, collision_of, resolution, placed)


def _carve_joints(solid: _Solid, joints: _Joints, timer: _Timer) -> _Cut:
    """§5.3: carve every accepted hull, then crumbs.

    A joint whose cut does not separate its links, or whose child does not
    move through its range or is not held by it (range sweep and capture on
    the carved grid, sdfjoint.checks.motion), is dropped and the rest carved
    again: its links stay fused instead of failing the print.
    """
    from .carving.hulls import carve_in_place, outside_input, uncarve
    from .checks.audit import joint_motions, motion_failure
    from .checks.parts import separated_joints
    from .grid.labels import components, drop_bodies

    grid = solid.grid
    # the carve works on the fabrication grid itself (no copy of its pool): what it
    # needs of the input later is the undo record and the bodies' labels
    fab_grid_report = {"bricks": grid.n_bricks, "dense_equivalent_mb": round(grid.dense_nbytes() / 2**20, 2),
                       "lattice": list(grid.shape), "fabrication_memory_mb": round(grid.nbytes / 2**20, 2)}
    fab_comp = solid.comps.detached()
    accepted = joints.accepted
    undo = None
    for _round in range(len(accepted) + 1):
        with timer.stage("carve"):
            if undo is not None:
                uncarve(grid, undo)
            undo = carve_in_place(grid, accepted)
            # bodies: only the touched bricks are labelled again
            parts = components(grid, reuse=(fab_comp, undo.touched()))
            ok_mask = separated_joints(parts, accepted)
        why = [None if ok else NOT_SEPARATED for ok in ok_mask]
        if all(ok_mask):
            # range sweep and capture need the carved grid's values; they run before meshing so
            # that their dense blocks never share memory with the print mesh
            with timer.stage("motion"):
                motions = joint_motions(grid, parts, accepted, voxel=grid.voxel)
            why = [motion_failure(m) for m in motions]
            if not any(why):
                break
        keep = []
        for h, w in zip(accepted, why):
            if w is None:
                keep.append(h)
            else:
                joints.rejected.append((h.location, h.joint, w))
        accepted = keep
    # crumbs: bodies with no joint's ball or socket in them that are too small to print
    # (chips the cuts broke off a body, dust the input carried) are removed and reported
    with timer.stage("carve"):
        crumbs = _find_crumbs(parts, accepted, grid.voxel, solid.min_volume,
                              fab_comp.body_of_points(parts.representative_points()))
        if len(crumbs):
            # relabelled over the carved labels (no third label array), only the bricks that held a crumb
            parts = drop_bodies(grid, parts, crumbs)
    if len(crumbs):
        with timer.stage("motion"):
            motions = joint_motions(grid, parts, accepted, voxel=grid.voxel)
    # which fabrication body each carved body came from
    fab_of_body = fab_comp.body_of_points(parts.representative_points())
    # how far the print's surface gets out of the input, measured where marching
    # cubes will put its vertices
    out = outside_input(grid, undo)
    return _Cut(grid, parts, accepted, crumbs, fab_of_body, out, fab_grid_report, solid.floating, solid.voids,
                solid.bodies, solid.min_volume, solid.contacts, motions)


def _mesh_and_verify(cut: _Cut, settings: CarveSettings, timer: _Timer, keep_grid: bool) -> _Print:
    """Marching cubes, the parts and their gaps on the raw mesh, simplification, the carve's own checks."""
    from .checks.parts import check_parts, mesh_defects, part_gaps, split_parts
    from .mesh.extract import extract_mesh
    from .mesh.simplify import simplify_print

    d = settings.printer.clearance
    carved = cut.grid
    with timer.stage("mesh"):
        out = extract_mesh(carved, progress=timer.within("mesh"))
    grid_report = {"bricks_carved": carved.n_bricks, "memory_mb": round(carved.nbytes / 2**20, 2)}
    if not keep_grid:  # part lookups below need the carved grid's index, not its values
        carved.bricks = np.empty((0,) + carved.bricks.shape[1:], dtype=np.float32)  # not a view: frees them
        carved._buf = None
    with timer.stage("verify"):
        face_part, part_fab, n_shells = split_parts(out, cut.parts, cut.fab_of_body)
        # gaps (overall and per pair) measured exactly on marching cubes' even triangles; the
        # simplified print's are bounded below from them (sdfjoint.mesh.simplify.Simplification)
        raw_gaps = part_gaps(out, face_part, part_fab, d=d, voxel=settings.voxel)
    raw_triangles = int(len(out.faces))
    with timer.stage("simplify"):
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
        checks = check_parts(out, n_shells, face_part, part_fab, cut.outside_input, d=d, voxel=settings.voxel,
                             gaps=gaps, defects=defects)
    return _Print(out, face_part, part_fab, n_shells, raw_gaps, gaps, defects, checks, raw_triangles,
                  simplified, grid_report)


#: why a joint was not made, where the reason is the pipeline's own
NOT_SEPARATED = "does not separate its links (the cross-section reaches beyond the hull)"


def _joint_report(rig: _Rig, loc, j, accepted: bool, reason: str, collision=None, hull=None,
                  animation=None, min_height=None) -> JointReport:
    t = rig.seg.transitions[loc.transition]
    names = rig.mesh.link_names
    return JointReport(parent=names[t.parent], child=names[t.child],
                       type=j.type if j is not None else (NO_JOINT if reason == FUSED else None),
                       accepted=accepted, reason=reason, center=loc.center, normal=loc.normal, r_max=loc.r_max,
                       section_radius=loc.section_radius, on_scale_axis=loc.on_scale_axis, offset=loc.offset,
                       joint=j, hull=hull, collision=collision, animation=animation, min_height=min_height)


def _report_sections(path, settings: CarveSettings, warnings: list, rig: _Rig, joints: _Joints, cut: _Cut,
                     printed: _Print) -> dict:
    """The report's sections other than ``joints`` and ``print_checks`` (JSON)."""
    from .joints.settings import joint_settings_report
    from .rig.animation import motion_report
    from .solid.scale_axis import thin_regions

    mesh, seg, axis = rig.mesh, rig.seg, joints.axis
    d = settings.printer.clearance
    # one part per joint plus one per fabrication body that is still printed (a body wholly
    # removed as a crumb is not)
    fab_of_body = cut.fab_of_body
    printed_bodies = int(len(np.unique(fab_of_body[fab_of_body >= 0]))) if len(fab_of_body) else 0
    expected = len(cut.accepted) + printed_bodies
    n_parts = len(printed.part_fab)
    thin = thin_regions(axis, settings.printer.min_area) if axis is not None else []
    res = joints.resolution
    raw_gaps = printed.raw_gaps
    return {
        "input": {"path": str(path), **mesh.info,
                  "left_out": [{"name": x.name, "reason": x.reason} for x in mesh.left_out]},
        "settings": {"height_mm": settings.height, "voxel_mm": settings.voxel,
                     "printer": settings.printer.name,
                     "clearance_mm": d, "min_area_mm2": settings.printer.min_area,
                     "bump_radius_mm": settings.bump_radius_used(),
                     "opening_range_deg": settings.opening_range_deg,
                     "degeneracy_factor": settings.degeneracy_factor, "seed": settings.seed,
                     "centres": settings.centres, "scale_factor": settings.scale_factor,
                     "floating": settings.floating, "keep_voids": settings.keep_voids,
                     "max_error_mm": settings.simplify_error(), "max_triangles": settings.max_triangles,
                     "scale_axis_points": (int(len(axis.points)) if axis is not None else None),
                     "band_voxels": settings.band_voxels,
                     "joint_settings": joint_settings_report(settings),
                     "ranges_from_animation": settings.ranges_from_animation, "rig": settings.rig},
        "warnings": list(warnings),
        "links": [{"name": n, "parent": (mesh.link_names[p] if p >= 0 else None),
                   "vertices": int(seg.link_vertex_counts[i])}
                  for i, (n, p) in enumerate(zip(mesh.link_names, mesh.link_parent))],
        "transitions": [{"parent": mesh.link_names[t.parent], "child": mesh.link_names[t.child],
                         "points": int(len(t.points)), "center": _vec(t.center),
                         "normal": _vec(t.normal), "eigenvalues": _vec(t.eigenvalues),
                         "ratio": (round(t.ratio, 3) if math.isfinite(t.ratio) else None),
                         "kept": t.kept, "reason": t.reason, "ambiguous_order": t.ambiguous_order,
                         "source": t.source,
                         "merged_from": [[mesh.link_names[a], mesh.link_names[b]] for a, b in t.merged_from]}
                        for t in seg.transitions],
        "floating_pieces": [{"body": f.body, "volume_mm3": round(f.volume_mm3, 3),
                             "centre": _vec(f.centre), "gap_mm": round(f.distance_mm, 3),
                             "action": f.action, "reason": f.reason} for f in cut.floating],
        "floating": {"mode": settings.floating, "fuse_gap_mm": d, "min_volume_mm3": round(cut.min_volume, 3),
                     "min_volume_rule": "a ball of cross-section A_min (radius max(sqrt(A_min/pi), d))",
                     **{a: sum(f.action == a for f in cut.floating)
                        for a in ("fused", "attached", "dropped", "kept")}},
        "voids": cut.voids.to_json(),
        "contact_cuts": [c.to_json() for c in cut.contacts],
        "thin_regions": {"count": len(thin), "necks": sum(t.kind == "neck" for t in thin),
                         "note": "cross-sections below A_min (§4), from the scale axis; not "
                         "thickened; necks join thicker parts, tips end one",
                         "thinnest": [{"kind": t.kind, "point": _vec(t.point),
                                       "radius_mm": round(t.radius, 3), "area_mm2": round(t.area, 3),
                                       "axis_points": t.points} for t in thin[:20]]},
        "collisions": {"groups": res.groups, "shrinks": res.shrinks, "resets": res.resets,
                       "excluded": len(res.excluded), "collision_tests": res.collision_tests},
        "grid": {"voxel_mm": settings.voxel, **cut.fab_grid_report, **printed.grid_report},
        "output": {"parts": n_parts, "parts_in_grid": cut.parts.count,
                   "crumbs_removed": int(len(cut.crumbs)),
                   "fabrication_bodies": cut.fab_bodies, "printed_bodies": printed_bodies,
                   "accepted_joints": len(cut.accepted), "expected_parts": expected,
                   "parts_match": n_parts == expected == cut.parts.count, **printed.checks,
                   "triangles": int(len(printed.mesh.faces)), "triangles_raw": printed.raw_triangles,
                   "min_gap_raw_mm": (round(raw_gaps[0], 4) if math.isfinite(raw_gaps[0]) else None)},
        "simplify": printed.simplified.to_json(),
        **({"animation": motion_report(rig.motion, rig.motions, seg)} if settings.ranges_from_animation else {}),
        "seconds": {},
    }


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
