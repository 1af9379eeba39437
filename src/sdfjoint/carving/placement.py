"""A joint of the asked type at each location, and where the body is too wide, further along the limb (§5.2).

:func:`place_joints` designs the joint each location's spec asks for (the
user's settings, or the range the animations saw, fitted to what the location
can make: :func:`sdfjoint.rig.animation.fit_range`; or a rig preset's request,
fitted alike: :func:`sdfjoint.rig.presets.fit_request`) and builds its joint
hull; a spec that turns its frame towards a direction (``f_direction``: a
knee's fold) is aimed at each location's n.
Where a limb enters a wider body (a thigh into the pelvis, an arm into the
chest, a neck into the shoulders) the flat cut through its transition runs on
into that body and the zone cannot be built (:class:`ZoneError` with
``too_wide``); the cut is then tried at ``SLIDE_STEP`` loop radii apart along
the child link (:func:`sdfjoint.rig.locate.slide_into_child`), up to
``SLIDE_STEPS`` of them. The first place that builds is kept for that joint,
so the range fitting does not search there again (a range that builds nowhere
does not stop a narrower one from being searched). A child link that branches (a
chest carrying the neck and both arms) is not searched: further along it the
cut would come close to its branches' own joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..joints import design_joint
from ..joints.settings import FUSED, NO_JOINT, default_spec
from ..rig.animation import animation_range, fit_range
from ..rig.locate import slide_into_child
from ..rig.presets import fit_request, request_spec
from .hulls import JointHull, ZoneError

#: where a limb enters a wider body, cuts are tried this far apart along the child link, in loop radii
SLIDE_STEP = 0.25
#: and this many of them (up to two loop radii from the transition)
SLIDE_STEPS = 8


@dataclass
class Placement:
    """Joint hulls built at their locations, and the locations where none could be."""

    candidates: list = field(default_factory=list)
    #: (location, joint or None, reason)
    rejected: list = field(default_factory=list)
    #: what the animations asked of each joint (rig.animation.AnimationRange, by transition index)
    ranges: dict = field(default_factory=dict)
    #: the JointSpec each built joint was designed from, by transition index
    spec_of: dict = field(default_factory=dict)
    #: for a joint too weak or infeasible at this height: the smallest height (mm) it is designed at
    #: (None: not within MAX_SCALE times the height), by transition index
    min_height: dict = field(default_factory=dict)
    #: what a rig preset asked of each joint and what was built (rig.presets.PresetFit), by transition index
    preset: dict = field(default_factory=dict)


#: how many times the height a too weak joint is looked for at
MAX_SCALE = 8.0


def smallest_height(spec, r_max: float, height: float, d: float, a_min: float, bump_radius: float) -> float | None:
    """The smallest figure height (mm) at which the joint ``spec`` asks for is designed, r_max growing with it.

    Scaling the figure scales r_max; d, A_min and r_b are the printer's and
    stay (§6). Bisection on the scale in [1, MAX_SCALE] to 1 % (the design is
    monotone in r_max: a larger sphere admits every smaller joint). The zone
    (whether the cut separates the links) is not part of it.
    """
    def ok(k: float) -> bool:
        return design_joint(spec, k * r_max, d, a_min=a_min, bump_radius=bump_radius).feasible

    if not r_max > 0 or not ok(MAX_SCALE):
        return None
    lo, hi = 1.0, MAX_SCALE
    while hi - lo > 0.01 * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return float(np.ceil(hi * height))


def place_joints(locs, mesh, seg, grid, query, axis, settings, motions: dict, preset=None) -> Placement:
    """§5.2 at every location of ``locs`` (rig.locate.JointLocation), hulls for §5.3 (module docstring).

    ``preset`` is the carve's rig preset (rig.presets.RigPreset), None for none.
    """
    d = settings.printer.clearance
    rb = settings.bump_radius_used()
    out = Placement()
    moved_to: dict = {}  # transition -> the location along the child link that builds
    slides: dict = {}  # (transition, step) -> the location that far along the child link, computed once
    branches = np.bincount(mesh.link_parent[mesh.link_parent >= 0], minlength=mesh.n_links)

    def build_at(spec, loc):
        j = design_joint(spec.at_normal(loc.normal), loc.r_max, d, a_min=settings.printer.min_area, bump_radius=rb)
        if not j.feasible:
            return j, None, j.reason, False
        try:
            return j, JointHull.build(grid, loc, j), "", False
        except ZoneError as exc:
            return j, None, str(exc), exc.too_wide

    def build(spec, loc):
        moved = moved_to.get(loc.transition)
        if moved is not None:
            return build_at(spec, moved)[:3]
        j, hull, why, too_wide = build_at(spec, loc)
        if not too_wide:
            return j, hull, why
        t = seg.transitions[loc.transition]
        if branches[t.child] > 1:
            return j, None, f"{why} (and {mesh.link_names[t.child]} branches: the cut is not moved along it)"
        reach = SLIDE_STEPS * SLIDE_STEP * loc.loop_radius
        failed = f"{why}, nor within {reach:.1f} mm along {mesh.link_names[t.child]}"
        for k in range(1, SLIDE_STEPS + 1):
            if (loc.transition, k) not in slides:
                slides[loc.transition, k] = slide_into_child(loc.transition, t, k * SLIDE_STEP * loc.loop_radius,
                                                             mesh.vertices, mesh.weights, seg.labels, grid, query,
                                                             axis=axis)
            moved = slides[loc.transition, k]
            if not moved.ok:
                continue
            j2, hull2, _, wide2 = build_at(spec, moved)
            if hull2 is not None:
                moved_to[loc.transition] = moved
                return j2, hull2, ""
            if not wide2 and not j2.feasible:
                break  # thinner further on: no cut along the limb can be made
        return j, None, failed

    for loc in locs:
        name = mesh.link_names[seg.transitions[loc.transition].child]
        if loc.transition in motions and settings.file_keys(name).get("type") != NO_JOINT:
            out.ranges[loc.transition] = animation_range(motions[loc.transition], loc.normal)
        if not loc.ok:
            out.rejected.append((loc, None, loc.reason))
            continue
        spec = settings.joint_spec(name)
        request = preset.request(name) if preset is not None else None
        if request is not None:  # the preset's keys over the defaults, under the bone's own
            spec = request_spec(request, default_spec(settings), settings.file_keys(name))
        if loc.transition in out.ranges:  # the animations' range, fitted to what can be made here
            spec, (j, hull, why) = fit_range(out.ranges[loc.transition], default_spec(settings) if request is None
                                             else request.over(default_spec(settings)),
                                             settings.file_keys(name), lambda s: build(s, loc))
        elif spec.type == NO_JOINT:
            out.rejected.append((loc, None, FUSED))
            continue
        elif request is not None:  # the preset's request, fitted to what can be made here
            spec, (j, hull, why), out.preset[loc.transition] = fit_request(
                request, default_spec(settings), settings.file_keys(name), lambda s: build(s, loc))
        else:
            j, hull, why = build(spec, loc)
        out.spec_of[loc.transition] = spec.at_normal((loc if hull is None else hull.location).normal)
        if hull is None and j is not None and not j.feasible:
            out.min_height[loc.transition] = smallest_height(spec, loc.r_max, settings.height, d,
                                                             settings.printer.min_area, rb)
        if hull is None:
            out.rejected.append((loc, j, why))
        else:
            out.candidates.append(hull)
    return out
