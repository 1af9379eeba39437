"""Rig presets: the joint each major joint of a humanoid rig asks for, from its bones' roles (beyond the paper).

The paper's users switched joints to hinges by hand and typed their angles
(§6: "Grumpy" got ten hinges). A rig whose naming :func:`~sdfjoint.rig.roles.rig_roles`
recognises already says which joint is a knee; :func:`rig_preset` gives, per
child bone, the joint a humanoid's joint wants (:class:`PresetRequest`):

* **knees** (the shin link) and **elbows** (the forearm link): a hinge that
  swings past 90° (:data:`FOLD_TYPE`, ``"deep_hinge"``), γf = :data:`FOLD_GAMMA_F_DEG`,
  γb = :data:`FOLD_GAMMA_B_DEG`, whose forward swing folds the child to the
  side it bends to: the frame's f (n turns towards f) is turned towards
  :attr:`PresetRequest.fold` at the joint's location
  (:meth:`~sdfjoint.joints.settings.JointSpec.at_normal`);
* **hips** (thigh) and **shoulders** (upper arm): balls of openings
  :data:`HIP_BETA_DEG` and :data:`SHOULDER_BETA_DEG` (wider than the
  default 5°; a wider shoulder's cut moves further along the short upper arm,
  where §5.4 finds it colliding with the elbow's);
* the **neck** (the neck and head links): a ball with an elliptical opening,
  φa = :data:`NECK_PHI_A_DEG` side to side and φb = :data:`NECK_PHI_B_DEG`
  nodding (φb lies along f, which is turned towards the figure's front);
* every other joint: the defaults.

Where a request cannot be made at its location, the carve narrows its range
to the largest that builds, and failing that makes the default joint
(:func:`fit_request`); where §5.4 excludes a joint of a collision group with
requests, the lowest of them in :data:`GIVE_WAY` give way (a fold first
swings less, the rest are withdrawn) and the joints are placed again
(:meth:`RigPreset.give_way`). The report says what was asked
and what was built.

**The fold direction** of a knee or an elbow comes from the rig's rest pose
(bone origins, print frame): with P the parent bone's origin, J the joint's
(the child bone's origin) and C the child end (the origin of the foot or the
hand below it), unit u1 = (J − P)/|J − P| and u2 = (C − J)/|C − J|, the child
has already turned from u1 towards u2 − u1 by the bend angle acos(u1·u2), so
a bend above :data:`BEND_CLEAR_DEG` folds it on towards u2 − u1 (the concave
side). A straighter chain takes the figure's front: with "left" the mean of
the left-minus-right origins of the thighs and upper arms and "up" the hips
towards the neck, forward = left × up (right-handed: glTF's figure faces +Z
with its left at +X and up +Y, so in the print frame, glTF's (x, y, z) as
(x, −z, y), forward is −Y); knees fold to −forward, elbows to +forward (a
T-pose's forearm then folds in front of the chest). A clear rest-pose bend
against that side is used and noted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import SettingsError
from ..joints.settings import JointSpec
from .roles import PRESETS, RigRoles, rig_roles

__all__ = ["BEND_CLEAR_DEG", "FOLD_GAMMA_B_DEG", "FOLD_GAMMA_F_DEG", "FOLD_NARROW_GAMMA_F_DEG", "FOLD_TYPE",
           "GIVE_WAY", "HIP_BETA_DEG", "MODES", "NECK_PHI_A_DEG", "NECK_PHI_B_DEG", "PresetFit", "PresetRequest", "RigPreset", "SHOULDER_BETA_DEG",
           "carve_preset", "fit_request", "preset_report", "request_spec", "rest_origins", "rig_preset"]

#: ``--rig`` values: recognise the naming, no preset, or one naming forced
MODES = ("auto", "none") + PRESETS
#: knees and elbows: the hinge that swings past 90° forward (sdfjoint.joints.deep_hinge)
FOLD_TYPE = "deep_hinge"
FOLD_GAMMA_F_DEG = 140.0
FOLD_GAMMA_B_DEG = 5.0
#: a fold in a collision group where §5.4 excluded a joint first narrows to this forward swing
FOLD_NARROW_GAMMA_F_DEG = 135.0
#: hips and shoulders: balls with these openings
HIP_BETA_DEG = 30.0
SHOULDER_BETA_DEG = 10.0
#: the neck: an elliptical opening, side to side (φa, towards ±a) and nodding (φb, along f: the figure's front)
NECK_PHI_A_DEG = 20.0
NECK_PHI_B_DEG = 30.0
#: a rest-pose bend of more than this (degrees) says which way a knee or an elbow folds
BEND_CLEAR_DEG = 3.0
#: halvings of a request's range when it cannot be made (rig.animation.fit_down; 1/8 of the range)
FIT_STEPS = 3

#: which requests give way first where §5.4 excludes a joint of their collision group (RigPreset.give_way)
GIVE_WAY = {"hip": 0, "shoulder": 0, "neck": 1, "knee": 2, "elbow": 2}
#: role of the child link -> the joint's name, and its plural
_JOINTS = {"shin": ("knee", "knees"), "forearm": ("elbow", "elbows"), "thigh": ("hip", "hips"),
           "upper_arm": ("shoulder", "shoulders"), "neck": ("neck", "neck"), "head": ("neck", "neck")}
#: the end of a folding chain below the joint's child: the child end C
_CHAIN_END = {"shin": "foot", "forearm": "hand"}
#: which side of the figure's front each folding joint's child folds to
_FOLDS_TO = {"shin": -1.0, "forearm": 1.0}


@dataclass(frozen=True)
class PresetRequest:
    """The joint a preset asks for at one child bone (degrees; ``keys`` are JointSpec keys).

    ``fold`` is the unit world direction (print frame) the frame's f is
    turned towards (a knee's or an elbow's fold, the neck's front), None for
    none; ``axis_source`` says where it came from ("rest-pose bend" or
    "forward"), ``bend_deg`` the rest pose's bend at the joint.
    """

    bone: str
    role: str
    side: str | None
    joint: str
    keys: dict
    fold: tuple[float, float, float] | None = None
    axis_source: str | None = None
    bend_deg: float | None = None
    notes: tuple[str, ...] = ()

    def over(self, base: JointSpec) -> JointSpec:
        """`base` with this request's keys and fold direction (the preset over the defaults)."""
        keys = dict(self.keys)
        if "beta_deg" in keys:
            keys.update(phi_a_deg=None, phi_b_deg=None)  # a constant opening asked
        return replace(base, **keys, f_direction=self.fold)

    def range_text(self) -> str:
        """The range asked: ``γf 140° γb 5°``, ``β 30°`` or ``20°×30°``."""
        k = self.keys
        if "gamma_f_deg" in k:
            return f"γf {k['gamma_f_deg']:g}° γb {k['gamma_b_deg']:g}°"
        if "phi_a_deg" in k:
            return f"{k['phi_a_deg']:g}°×{k['phi_b_deg']:g}°"
        return f"β {k['beta_deg']:g}°"

    def to_json(self) -> dict:
        return {"bone": self.bone, "role": self.role, "side": self.side, "joint": self.joint, "asked": dict(self.keys),
                "fold": None if self.fold is None else [round(float(x), 4) for x in self.fold],
                "axis_source": self.axis_source,
                "bend_deg": None if self.bend_deg is None else round(self.bend_deg, 2), "notes": list(self.notes)}


@dataclass(frozen=True)
class RigPreset:
    """The preset a carve uses (``--rig``): the naming recognised and each child bone's request.

    ``mode`` is what was asked (auto, none or a naming), ``naming`` the preset
    used (None: none, the defaults everywhere), ``recognised`` the naming
    :func:`rig_roles` finds by itself, ``forward`` the figure's front (print
    frame, unit) where the rig shows one.
    """

    mode: str
    naming: str | None
    recognised: str | None
    forward: tuple[float, float, float] | None = None
    requests: dict[str, PresetRequest] = field(default_factory=dict)
    #: requests withdrawn after §5.4 excluded a joint of their collision group (:meth:`give_way`): bone -> why
    withdrawn: dict[str, str] = field(default_factory=dict)
    #: folds narrowed to FOLD_NARROW_GAMMA_F_DEG after §5.4 excluded a joint of their group: bone -> why
    narrowed: dict[str, str] = field(default_factory=dict)

    def request(self, bone: str) -> PresetRequest | None:
        """The request for the joint whose child link is `bone` (its fold narrowed where it gave way so),
        None for the defaults (or withdrawn)."""
        r = None if bone in self.withdrawn else self.requests.get(bone)
        if r is not None and bone in self.narrowed:
            r = replace(r, keys={**r.keys, "gamma_f_deg": min(r.keys["gamma_f_deg"], FOLD_NARROW_GAMMA_F_DEG)})
        return r

    def give_way(self, outcomes: Sequence, children: Sequence[str]) -> "RigPreset | None":
        """This preset with the requests that give way in collision groups where §5.4 excluded a joint.

        `outcomes` are the resolution's outcomes (carving.collisions.JointOutcome)
        of the joints whose child links are `children`. In each group with an
        excluded joint and requests, the requests of the lowest rank of
        :data:`GIVE_WAY` give way (the wider balls before the neck before the
        folds): a fold swinging further than :data:`FOLD_NARROW_GAMMA_F_DEG`
        is first narrowed to it (a deep hinge's zone grows with its swing),
        any other request is withdrawn (the default joint instead), so the
        carve can place the group again. None when no request gives way.
        """
        groups: dict[int, list[tuple[str, str]]] = {}
        for o, bone in zip(outcomes, children):
            if o.group:
                groups.setdefault(o.group[0], []).append((bone, o.status))
        withdrawn, narrowed = dict(self.withdrawn), dict(self.narrowed)
        for members in groups.values():
            excluded = [b for b, status in members if status == "excluded"]
            asked = [b for b, _ in members if b in self.requests and b not in withdrawn]
            if not excluded or not asked:
                continue
            low = min(GIVE_WAY[self.requests[b].joint] for b in asked)
            why = f"§5.4 excluded {', '.join(excluded)} in its collision group"
            for b in asked:
                if GIVE_WAY[self.requests[b].joint] != low:
                    continue
                if b not in narrowed and self.requests[b].keys.get("gamma_f_deg", 0.0) > FOLD_NARROW_GAMMA_F_DEG:
                    narrowed[b] = f"{why}: γf narrowed to {FOLD_NARROW_GAMMA_F_DEG:g}°"
                else:
                    withdrawn[b] = f"{why}: the default joint instead"
        if withdrawn == self.withdrawn and narrowed == self.narrowed:
            return None
        return replace(self, withdrawn=withdrawn, narrowed=narrowed)

    def text(self) -> str:
        """What the preset chose, in words (the summary's line)."""
        if self.naming is None:
            why = "--rig none" if self.mode == "none" else "no humanoid naming recognised"
            return f"no rig preset ({why}): default joints"
        by: dict[str, list[PresetRequest]] = {}
        for r in self.requests.values():
            by.setdefault(r.joint, []).append(r)
        parts = []
        if "knee" in by or "elbow" in by:
            first = by.get("knee", by.get("elbow"))[0]
            names = " and ".join(_JOINTS[k][1] for k in ("shin", "forearm") if _JOINTS[k][0] in by)
            parts.append(f"{names} {first.keys['type'].replace('_', ' ')}s {first.range_text()}")
        balls = [f"{_JOINTS[k][1]} balls {by[_JOINTS[k][0]][0].range_text()}" for k in ("thigh", "upper_arm")
                 if _JOINTS[k][0] in by]
        if balls:
            parts.append(" and ".join(balls))
        if "neck" in by:
            parts.append(f"neck elliptical {by['neck'][0].range_text()}")
        return f"rig preset {self.naming}: " + ", ".join(parts)

    def to_json(self) -> dict:
        return {"mode": self.mode, "preset": self.naming, "recognised": self.recognised,
                "withdrawn": dict(self.withdrawn), "narrowed": dict(self.narrowed),
                "forward": None if self.forward is None else [round(float(x), 4) for x in self.forward],
                "text": self.text(), "requests": [r.to_json() for r in self.requests.values()]}


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if not (n > 1e-12) else np.asarray(v, dtype=np.float64) / n


def _forward(roles: RigRoles, index: dict[str, int], points: np.ndarray) -> np.ndarray | None:
    """The figure's front: left × up from the left and right thighs and upper arms and the spine (print frame)."""
    sides = []
    for role in ("thigh", "upper_arm"):
        left, right = roles.bones(role, "L"), roles.bones(role, "R")
        if left and right:
            sides.append(points[index[left[0]]] - points[index[right[0]]])
    low = roles.bones("hips") or roles.bones("spine")
    high = roles.bones("neck") or roles.bones("head")
    up = (_unit(points[index[high[0]]] - points[index[low[0]]]) if low and high else None)
    if up is None:
        up = np.array([0.0, 0.0, 1.0])
    side = _unit(np.mean(sides, axis=0)) if sides else None
    if side is None:
        return None
    return _unit(np.cross(side, up))


def _chain_end(bone: int, end_role: str, names: list[str], kids: list[list[int]], roles: RigRoles) -> int | None:
    """The first bone with `end_role` below `bone` (through bones of its own role: twist bones)."""
    own = roles.role(names[bone])
    stack = list(kids[bone])
    while stack:
        k = stack.pop(0)
        r = roles.role(names[k])
        if r is not None and r.role == end_role:
            return k
        if r is not None and own is not None and r.role == own.role:
            stack.extend(kids[k])
    return None


def _fold(bone: int, role: str, names, parents, kids, roles, origins, forward) -> tuple:
    """(fold direction, axis source, bend in degrees, notes) of a knee or an elbow (module docstring)."""
    expected = None if forward is None else _FOLDS_TO[role] * forward
    bend, notes = None, []
    if origins is not None and parents[bone] >= 0:
        end = _chain_end(bone, _CHAIN_END[role], names, kids, roles)
        p = int(parents[bone])
        while p >= 0 and np.linalg.norm(origins[p] - origins[bone]) < 1e-9:  # a parent at the joint itself
            p = int(parents[p])
        u1 = _unit(origins[bone] - origins[p]) if p >= 0 else None
        u2 = _unit(origins[end] - origins[bone]) if end is not None else None
        if u1 is not None and u2 is not None:
            bend = math.degrees(math.acos(max(-1.0, min(1.0, float(u1 @ u2)))))
            side = _unit(u2 - u1)
            if bend > BEND_CLEAR_DEG and side is not None:
                if expected is not None and float(side @ expected) < 0:
                    notes.append(f"the rest pose bends it {bend:.1f}° towards the figure's "
                                 f"{'back' if _FOLDS_TO[role] > 0 else 'front'}; it folds that way")
                return side, "rest-pose bend", bend, notes
    if expected is None:
        return None, None, bend, ["no fold direction: the rig shows neither a clear bend nor the figure's front"]
    how = "the figure's back" if _FOLDS_TO[role] < 0 else "the figure's front"
    notes.append(f"towards {how}" + (f" (the rest-pose bend, {bend:.1f}°, is not clear)" if bend is not None
                                     else " (no bone positions)"))
    return expected, "forward", bend, notes


def rig_preset(mode: str, names: Sequence[str], parents: Sequence[int], origins: np.ndarray | None = None,
               centroids: np.ndarray | None = None) -> RigPreset:
    """The preset of `mode` (:data:`MODES`) for a rig, and the joint it asks of each major joint (module docstring).

    Parameters
    ----------
    mode : str
        ``auto`` (the naming :func:`rig_roles` recognises; none for a rig it
        does not), ``none`` (no requests), or a naming of :data:`PRESETS`.
    names, parents : sequences
        The links (``SkinnedMesh.link_names``, ``.link_parent``).
    origins : (L, 3) ndarray, optional
        Each bone's rest-pose origin (print frame; :func:`rest_origins`): the
        folds from the rest pose and the figure's front. Without them the
        front comes from `centroids` (each link's vertices' centroid) and the
        knees and elbows fold to it.

    Raises
    ------
    SettingsError
        `mode` is not one of :data:`MODES`, or a naming the rig does not have.
    """
    if mode not in MODES:
        raise SettingsError(f"rig must be one of {', '.join(MODES)}, got '{mode}'", param="rig")
    names = [str(n) for n in names]
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    found = rig_roles(names, parents)
    if mode == "none":
        return RigPreset(mode, None, found.preset)
    roles = found if mode == "auto" else rig_roles(names, parents, preset=mode)
    if mode != "auto" and roles.failed:
        have = f"it reads as {found.preset}" if found.preset else "no humanoid naming is recognised"
        raise SettingsError(f"rig {mode}: the rig's bone names are not the {mode} naming ({have}); "
                            f"presets: {', '.join(MODES)}", param="rig")
    if roles.failed:
        return RigPreset(mode, None, None)
    index = {n: i for i, n in enumerate(names)}
    points = origins if origins is not None else centroids
    forward = None if points is None else _forward(roles, index, np.asarray(points, dtype=np.float64))
    kids: list[list[int]] = [[] for _ in names]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[int(p)].append(i)
    requests = {}
    for bone, r in roles.roles.items():
        if r.role not in _JOINTS:
            continue
        i = index[bone]
        parent_role = roles.role(names[parents[i]]) if parents[i] >= 0 else None
        if parent_role is not None and parent_role.role == r.role:
            continue  # a twist or part bone of the same role: the joint is at the first bone
        joint = _JOINTS[r.role][0]
        if r.role in _FOLDS_TO:
            fold, source, bend, notes = _fold(i, r.role, names, parents, kids, roles,
                                              None if origins is None else np.asarray(origins, dtype=np.float64),
                                              forward)
            keys = {"type": FOLD_TYPE, "gamma_f_deg": FOLD_GAMMA_F_DEG, "gamma_b_deg": FOLD_GAMMA_B_DEG}
        elif r.role in ("thigh", "upper_arm"):
            fold, source, bend, notes = None, None, None, []
            keys = {"type": "ball", "beta_deg": HIP_BETA_DEG if r.role == "thigh" else SHOULDER_BETA_DEG}
        else:
            fold, source, bend = forward, ("forward" if forward is not None else None), None
            notes = [] if forward is not None else ["no front: the ellipse lies along the frame's default f"]
            keys = {"type": "ball", "phi_a_deg": NECK_PHI_A_DEG, "phi_b_deg": NECK_PHI_B_DEG}
        requests[bone] = PresetRequest(bone, r.role, r.side, joint, keys,
                                       None if fold is None else tuple(float(x) for x in fold), source, bend,
                                       tuple(notes))
    return RigPreset(mode, roles.preset, found.preset,
                     None if forward is None else tuple(float(x) for x in forward), requests)


def rest_origins(path: str | Path, link_node: Sequence[int]) -> np.ndarray | None:
    """Each link's bone origin in the rest pose, print frame directions (glTF's (x, y, z) as (x, −z, y)).

    The origins are the joint nodes' world translations (in the file's units:
    only directions are used). None for a file read through assimp.
    """
    from ..io.gltf import read_document
    from ..io.load import ASSIMP_SUFFIXES
    from ..io.scene import SceneGraph

    if Path(path).suffix.lower() in ASSIMP_SUFFIXES:
        return None
    scene = SceneGraph(read_document(Path(path)))
    scene.read_scene()
    pos = np.array([scene.world[int(n)][:3, 3] for n in link_node], dtype=np.float64).reshape(-1, 3)
    return np.stack([pos[:, 0], -pos[:, 2], pos[:, 1]], axis=1)


@dataclass
class PresetFit:
    """What a request became at its location: the spec asked and the one built, and why they differ."""

    asked: dict
    built: dict | None = None
    note: str = ""

    def to_json(self) -> dict:
        return {"asked": self.asked, "built": self.built, "note": self.note}


def _range_keys(spec: JointSpec) -> tuple[str, ...]:
    from .animation import RANGE_KEYS

    if spec.type == "ball" and spec.elliptical:
        return ("phi_a_deg", "phi_b_deg")
    return RANGE_KEYS.get(spec.type, ())


def _spec_keys(spec: JointSpec) -> dict:
    """The type and range of `spec` (the frame is the location's: the report's ``built`` entry has it)."""
    keys = ("type",) + _range_keys(spec)
    return {k: (round(v, 3) if isinstance(v, float) else v) for k in keys if (v := getattr(spec, k)) is not None}


def request_spec(request: PresetRequest, default: JointSpec, file_keys: dict) -> JointSpec:
    """`default` < the request < `file_keys` (a bone's own ``frame_rotation_deg`` replaces the fold)."""
    spec = request.over(default)
    if "frame_rotation_deg" in file_keys:
        spec = replace(spec, f_direction=None)
    return replace(spec, **file_keys).validate(f"the rig preset's joint {request.bone}")


def fit_request(request: PresetRequest, default: JointSpec, file_keys: dict, build: Callable[[JointSpec], tuple]
                ) -> tuple[JointSpec, tuple, PresetFit]:
    """The spec (`default` < the request < `file_keys`), what `build` made of it, and the fit (module docstring).

    ``build(spec)`` is as for :func:`sdfjoint.rig.animation.fit_range`. A
    request the location cannot make has its range narrowed to the largest
    that can (:func:`~sdfjoint.rig.animation.fit_down`, :data:`FIT_STEPS`
    halvings); when none can, the default joint is made instead. A bone's
    own settings-file keys are kept as they are: a type or a range set there
    is not narrowed, and a ``frame_rotation_deg`` there replaces the fold.
    """
    from .animation import fit_down

    spec = request_spec(request, default, file_keys)
    fit = PresetFit(asked=_spec_keys(spec))
    keys = _range_keys(spec)
    if "type" in file_keys or any(k in file_keys for k in keys):
        made = build(spec)
        fit.built = _spec_keys(spec) if made[1] is not None else None
        return spec, made, fit
    fitted, made, first = fit_down(spec, keys, build, FIT_STEPS)
    if made[1] is None and spec.type != default.type:
        fallback = replace(default, **file_keys)
        tried = build(fallback)
        if tried[1] is not None:
            fit.built = _spec_keys(fallback)
            fit.note = (f"the {spec.type.replace('_', ' ')} cannot be made here ({first[2] or 'rejected'}): "
                        f"the default {fallback.type} instead")
            return fallback, tried, fit
    if made[1] is not None:
        fit.built = _spec_keys(fitted)
        if fitted is not spec:
            fit.note = (", ".join(f"{k.replace('_deg', '')} {getattr(spec, k):g}° -> {getattr(fitted, k):.1f}°"
                                  for k in keys) + f": the range asked cannot be made here ({first[2] or 'rejected'})")
    return fitted, made, fit


def carve_preset(mode: str, path: str | Path, mesh) -> RigPreset:
    """The carve's preset for the loaded character `mesh` (io.skinned.SkinnedMesh) of file `path`."""
    if mode == "none":
        return rig_preset(mode, mesh.link_names, mesh.link_parent)
    origins = rest_origins(path, mesh.link_node)
    centroids = None
    if origins is None:  # each link's vertices' centroid stands for its bone, for the figure's front
        owner = np.argmax(mesh.weights, axis=1)
        centroids = np.array([mesh.vertices[owner == k].mean(axis=0) if np.any(owner == k) else np.zeros(3)
                              for k in range(mesh.n_links)])
    return rig_preset(mode, mesh.link_names, mesh.link_parent, origins, centroids)


def preset_report(preset: RigPreset | None, fits: dict, seg, names: Sequence[str], reports: Sequence) -> dict:
    """The report's ``rig_preset`` section: the preset, and per request what was asked, the axis, what was built.

    `fits` are the placement's :class:`PresetFit` by transition index,
    `reports` the carve's joints (report.JointReport).
    """
    if preset is None:
        return {"mode": None, "preset": None}
    fit_of = {names[seg.transitions[t].child]: f for t, f in fits.items()}
    out = preset.to_json()
    joints = []
    for r in preset.requests.values():
        e = r.to_json()
        rep = next((j for j in reports if j.child == r.bone and j.accepted), None)
        rep = rep or next((j for j in reports if j.child == r.bone), None)
        fit = fit_of.get(r.bone)
        e["designed"] = None if fit is None else fit.to_json()
        e["built"] = None if rep is None or not rep.accepted or rep.joint is None else {
            "type": rep.type, **{k: v for k, v in rep.joint.parameters().items() if k.endswith("_deg")},
            "frame_rotation_deg": round(math.degrees(rep.joint.frame_rotation), 3)}
        e["reason"] = None if rep is None or rep.accepted else rep.reason
        e["withdrawn"] = preset.withdrawn.get(r.bone)
        e["narrowed"] = preset.narrowed.get(r.bone)
        joints.append(e)
    out["joints"] = joints
    out.pop("requests")
    return out
