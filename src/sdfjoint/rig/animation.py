"""Joint types, ranges and hinge axes from a character's animations (§5.2, beyond the paper).

§5.2 leaves joint types, ranges and hinge axes to the user ("it is unclear
how to estimate [them] from the character's skin"); a rigged character's
animations show how far and about which axes each joint turns.  For the joint
whose child link is o and parent link m, every sample s of every animation
(:mod:`sdfjoint.io.animation`) gives o's rotation relative to its rest pose
in m's frame, ``D(s) = R_m0 R_m(s)⁻¹ R_o(s) R_o0⁻¹`` (world rotations, print
frame: D turns the child about the joint as seen from the parent at rest).
:func:`joint_motion` analyses the rotation vectors ``v_s`` of the ``D(s)``:

* their principal directions (uncentred PCA: the singular values σ1 >= σ2 >=
  σ3 of the stacked ``v_s``, RMS angles along each direction).  A joint whose
  rotations stay near one axis has ``σ2 / σ1 <= HINGE_SPREAD``: it is a
  **hinge** about the first direction (a hinge can turn about one axis only,
  so the off-axis RMS must be small against the swing; 0.2 is an off-axis
  wobble of about a fifth of the swing, as a walk cycle's knee shows);
  otherwise a **ball**;
* a joint that turns less than ``STILL_DEG`` in every sample is *still*: a
  ball with the (nearly zero) opening seen.

At the joint's location (c, n), :func:`animation_range` turns that into the
keys of a :class:`~sdfjoint.joints.settings.JointSpec`:

* a hinge's axis a is the principal axis projected onto the plane ⊥ n (the
  joint frame [a, n, f] of §5.2 needs a ⊥ n); its ``frame_rotation_deg`` is
  a's angle from the frame's default a about n.  The swings are the signed
  angles φ_s of the child's direction ``D(s) n`` about a (φ > 0 tilts n
  towards f = a × n: forward); a is signed so that the larger swing is
  forward: γf = max φ_s, γb = max(-φ_s), both at least 0 (the print is in
  the rest pose, inside the range).  An axis more than ``TILT_NOTE_DEG`` out
  of the plane is reported; more than ``TILT_BALL_DEG`` (the joint turns
  mostly about n itself, which a hinge cannot do and a ball does freely,
  §5.2) makes it a ball;
* a ball's opening β is the largest angle between n and ``D(s) n`` (the
  twist about n is free and not counted).

A hinge whose swing exceeds what ``"hinge"`` builds (its ``max_range_deg``)
asks for ``"deep_hinge"`` (:data:`DEEP_HINGE`, beyond the paper: a hinge that
swings past 90° forward).  Both are clamped to
the joint type's ``max_range_deg`` and then, by
:func:`fit_range`, to the largest range whose joint is feasible and strong
enough (A_min) at the location; each clamp is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
from scipy.spatial.transform import Rotation

from ..joints.settings import JointSpec

if TYPE_CHECKING:
    from ..io.animation import SkeletonMotion
    from ..io.skinned import SkinnedMesh
    from .segment import Segmentation

__all__ = ["AnimationRange", "DEEP_HINGE", "HINGE_SPREAD", "JointMotion", "RANGE_KEYS", "STILL_DEG",
           "animation_range", "fit_down", "fit_range", "joint_motion", "motion_report", "transition_motions"]

#: σ2/σ1 at most: the rotations stay near one axis, a hinge
HINGE_SPREAD = 0.2
#: a joint turning less than this (degrees) in every sample does not move
STILL_DEG = 0.5
#: a hinge axis this far (degrees) out of the plane ⊥ n is reported
TILT_NOTE_DEG = 30.0
#: ... and this far, the joint is made a ball (it mostly twists about n)
TILT_BALL_DEG = 60.0
#: halvings of the range in :func:`fit_range`'s search (1/64 of the range seen)
FIT_STEPS = 6
#: the hinge that swings past the plain hinge's cap (sdfjoint.joints.deep_hinge), for wider swings seen
DEEP_HINGE = "deep_hinge"
#: the range keys of each joint type the animations set
RANGE_KEYS = {"ball": ("beta_deg",), "hinge": ("gamma_f_deg", "gamma_b_deg"),
              DEEP_HINGE: ("gamma_f_deg", "gamma_b_deg")}


def _deg(x: float) -> float:
    return round(math.degrees(float(x)), 2)


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) / np.linalg.norm(v)


@dataclass(frozen=True)
class JointMotion:
    """What the animations show of one joint: link ``child`` turning relative to link ``parent``.

    ``rotations`` are the D(s) (module docstring) in the print frame; ``axis``
    the first principal direction of their rotation vectors (print frame,
    unit); ``singular_deg`` the RMS angles σ1, σ2, σ3 along the three
    principal directions; ``spread`` = σ2/σ1; ``kind`` "hinge", "ball" or
    "still", and ``why`` says so in words.
    """

    parent: str
    child: str
    animations: tuple[str, ...]
    rotations: Rotation
    axis: np.ndarray
    singular_deg: tuple[float, float, float]
    spread: float
    largest_deg: float
    kind: str
    why: str

    @property
    def samples(self) -> int:
        return len(self.rotations)

    def to_json(self) -> dict:
        return {"parent": self.parent, "child": self.child, "kind": self.kind, "why": self.why,
                "animations": list(self.animations), "samples": self.samples,
                "largest_deg": round(self.largest_deg, 2), "spread": round(self.spread, 4),
                "singular_deg": [round(s, 2) for s in self.singular_deg],
                "axis": [round(float(x), 4) for x in self.axis]}


def joint_motion(motion: "SkeletonMotion", parent: int, child: int) -> JointMotion | None:
    """The motion of link `child` relative to link `parent` over every animation that moves it.

    None when no animation has a rotation channel between them (the joint keeps its settings).
    """
    clips = motion.moving(parent, child)
    if not clips:
        return None
    rest_p = Rotation.from_quat(motion.rest[parent])
    rest_c = Rotation.from_quat(motion.rest[child])
    parts = [rest_p * Rotation.from_quat(c.link_rotations[:, parent]).inv() * Rotation.from_quat(
        c.link_rotations[:, child]) * rest_c.inv() for c in clips]
    rot = Rotation.concatenate(parts)
    v = rot.as_rotvec()
    angles = np.linalg.norm(v, axis=1)
    largest = float(np.degrees(angles.max()))
    _, s, vt = np.linalg.svd(v, full_matrices=False)
    sigma = s / math.sqrt(len(v))
    axis = vt[0]
    if float(np.sum(v @ axis > 0)) < 0.5 * len(v):  # the axis most samples turn positively about
        axis = -axis
    spread = float(sigma[1] / sigma[0]) if sigma[0] > 0 else 0.0
    sd = tuple(float(np.degrees(x)) for x in np.pad(sigma, (0, 3 - len(sigma))))
    if largest < STILL_DEG:
        kind, why = "still", f"turns at most {largest:.2f}° (< {STILL_DEG:g}°) in every sample"
    elif spread <= HINGE_SPREAD:
        kind, why = "hinge", (f"rotations stay near one axis: σ2/σ1 = {spread:.3f} <= {HINGE_SPREAD:g} "
                              f"(RMS {sd[0]:.1f}° about it, {sd[1]:.1f}° off it)")
    else:
        kind, why = "ball", (f"rotations spread over several axes: σ2/σ1 = {spread:.3f} > {HINGE_SPREAD:g} "
                             f"(RMS {sd[0]:.1f}° and {sd[1]:.1f}° about two axes)")
    return JointMotion(parent=motion.link_names[parent], child=motion.link_names[child],
                       animations=tuple(c.name for c in clips), rotations=rot, axis=np.asarray(axis, dtype=float),
                       singular_deg=sd, spread=spread, largest_deg=largest, kind=kind, why=why)


@dataclass
class AnimationRange:
    """The joint the animations ask for at one location (§5.2's type, ranges and frame; degrees).

    ``*_seen_deg`` are the angles the animations reach, ``beta_deg`` and
    ``gamma_*_deg`` what is asked of the joint after the clamps (listed in
    ``clamped``).  ``axis`` is the hinge axis a in the print frame (the
    principal axis projected onto the plane ⊥ n, signed so the larger swing is
    forward), ``axis_tilt_deg`` the principal axis' angle out of that plane.
    ``overridden`` names the keys a settings file sets over these.
    """

    motion: JointMotion
    type: str
    beta_deg: float
    gamma_f_deg: float
    gamma_b_deg: float
    frame_rotation_deg: float
    opening_seen_deg: float
    gamma_f_seen_deg: float
    gamma_b_seen_deg: float
    axis: np.ndarray
    axis_tilt_deg: float
    why: str
    clamped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    overridden: tuple[str, ...] = ()

    def keys(self) -> dict:
        """The JointSpec keys the animations set."""
        return {"type": self.type, "beta_deg": self.beta_deg, "gamma_f_deg": self.gamma_f_deg,
                "gamma_b_deg": self.gamma_b_deg, "frame_rotation_deg": self.frame_rotation_deg}

    def range_text(self) -> str:
        """The range asked, in words: ``β 23.1°`` or ``γf 61.0° γb 4.2°``."""
        if self.type != "ball":
            return f"γf {self.gamma_f_deg:.1f}° γb {self.gamma_b_deg:.1f}°"
        return f"β {self.beta_deg:.1f}°"

    def to_json(self) -> dict:
        return {"type": self.type, "why": self.why, "beta_deg": round(self.beta_deg, 2),
                "gamma_f_deg": round(self.gamma_f_deg, 2), "gamma_b_deg": round(self.gamma_b_deg, 2),
                "frame_rotation_deg": round(self.frame_rotation_deg, 3),
                "opening_seen_deg": round(self.opening_seen_deg, 2),
                "gamma_f_seen_deg": round(self.gamma_f_seen_deg, 2),
                "gamma_b_seen_deg": round(self.gamma_b_seen_deg, 2),
                "axis": [round(float(x), 4) for x in self.axis], "axis_tilt_deg": round(self.axis_tilt_deg, 2),
                "clamped": list(self.clamped), "notes": list(self.notes), "overridden": list(self.overridden),
                "motion": self.motion.to_json()}


def _max_range(type_name: str) -> float:
    from ..joints.registry import joint_type

    limit = joint_type(type_name).max_range_deg
    return 0.0 if limit is None else float(limit)


def animation_range(jm: JointMotion, n: np.ndarray) -> AnimationRange:
    """The type, ranges and hinge frame that motion `jm` asks of the joint with normal `n` (module docstring).

    The ranges are clamped to each type's ``max_range_deg``; :func:`fit_range`
    then fits them to the location.
    """
    from ..joints.frame import joint_frame

    n = _unit(n)
    moved = jm.rotations.apply(n).reshape(-1, 3)
    opening = float(np.degrees(np.arccos(np.clip(moved @ n, -1.0, 1.0)).max()))
    u = _unit(jm.axis)
    tilt = float(np.degrees(math.asin(min(1.0, abs(float(u @ n))))))
    a = u - (u @ n) * n
    if np.linalg.norm(a) < 1e-9:  # the axis is n itself: any a ⊥ n, the swings are then 0
        a = joint_frame(n)[0]
    a = _unit(a)
    f = np.cross(a, n)
    phi = np.degrees(np.arctan2(moved @ f, moved @ n))
    if max(0.0, -phi.min()) > max(0.0, phi.max()):  # the larger swing forward
        a, f, phi = -a, -f, -phi
    gf, gb = max(0.0, float(phi.max())), max(0.0, float(-phi.min()))
    a0 = joint_frame(n)[0]  # the frame's a at rotation 0; a turned by ρ about n is cos ρ a0 + sin ρ (n × a0)
    rotation = float(np.degrees(math.atan2(float(a @ np.cross(n, a0)), float(a @ a0))))
    kind, why, notes = jm.kind, jm.why, []
    if kind == "hinge" and tilt > TILT_BALL_DEG:
        kind = "ball"
        why += (f"; but its axis is {tilt:.0f}° out of the plane ⊥ n (> {TILT_BALL_DEG:g}°): it turns mostly "
                "about n itself, which a ball allows and a hinge cannot")
    elif kind == "hinge" and tilt > TILT_NOTE_DEG:
        notes.append(f"the animations' axis is {tilt:.0f}° out of the plane ⊥ n; the hinge turns about its "
                     "projection")
    type_ = "hinge" if kind == "hinge" else "ball"
    if type_ == "hinge" and max(gf, gb) > _max_range("hinge"):
        type_ = DEEP_HINGE
        why += (f"; its swing ({max(gf, gb):.1f}°) is beyond the hinge's {_max_range('hinge'):g}°: a deep hinge "
                f"(up to {_max_range(DEEP_HINGE):g}°)")
    rng = AnimationRange(motion=jm, type=type_, beta_deg=opening, gamma_f_deg=gf, gamma_b_deg=gb,
                         frame_rotation_deg=rotation, opening_seen_deg=opening, gamma_f_seen_deg=gf,
                         gamma_b_seen_deg=gb, axis=a, axis_tilt_deg=tilt, why=why, notes=notes)
    # each key is clamped to the type asked if it has the key, else to the first type that has it (a
    # settings file may change the type)
    clamp_by = {k: t for t, keys in reversed(RANGE_KEYS.items()) for k in keys}
    clamp_by.update({k: type_ for k in RANGE_KEYS[type_]})
    for key, t in clamp_by.items():
        top = _max_range(t)
        seen = getattr(rng, key)
        if seen > top:
            setattr(rng, key, top)
            if t == type_:
                rng.clamped.append(f"{_key_name(key)} {seen:.1f}° -> {top:g}°: the {t} design is built "
                                   f"up to {top:g}°")
    return rng


def _key_name(key: str) -> str:
    return {"beta_deg": "β", "gamma_f_deg": "γf", "gamma_b_deg": "γb"}[key]


def fit_range(rng: AnimationRange, base: JointSpec, file_keys: dict, build: Callable[[JointSpec], tuple]
              ) -> tuple[JointSpec, tuple]:
    """The spec (`base` < the animations' keys < `file_keys`) and what `build` made of it, the range fitted.

    The animations' opening is constant: an elliptical one of `base` is
    dropped unless `file_keys` (the bone's own table) sets it; so is a
    direction `base` turns the frame towards (``f_direction``, a rig
    preset's): the animations set the frame.

    ``build(spec)`` makes the joint of a spec at the location and returns
    ``(joint, built, reason)``: ``built`` is None when the joint cannot be
    made there (infeasible or below A_min, §4; its cut cannot separate the
    links), and ``reason`` says why.  When the range seen cannot be made and
    the settings file sets neither the type nor the range, the range is
    scaled down to the largest that can (:func:`fit_down`) and the clamp
    recorded in ``rng.clamped``; when none can, the result of the range seen
    is returned.
    """
    rng.overridden = tuple(k for k in rng.keys() if k in file_keys)
    asked = rng.keys()
    if "phi_a_deg" not in file_keys and "phi_b_deg" not in file_keys:
        asked.update(phi_a_deg=None, phi_b_deg=None)  # the opening seen is constant, whatever [defaults] says
    spec = replace(base, f_direction=None, **{**asked, **file_keys})
    spec.validate(f"the animations' joint {rng.motion.child}")
    keys = RANGE_KEYS.get(spec.type, ())
    if "type" in file_keys or any(k in file_keys for k in keys):
        return spec, build(spec)
    fitted, made, result = fit_down(spec, keys, build)
    if fitted is not spec:
        steps = [f"{_key_name(k)} {getattr(spec, k):.1f}° -> {getattr(fitted, k):.1f}°" for k in keys
                 if getattr(spec, k) > 0]
        if steps:
            rng.clamped.append(f"{', '.join(steps)}: the {spec.type} of the range seen cannot be made here "
                               f"({result[2] or 'rejected'})")
        for k in keys:
            setattr(rng, k, getattr(fitted, k))
    return fitted, made


def fit_down(spec: JointSpec, keys: tuple[str, ...], build: Callable[[JointSpec], tuple], steps: int = FIT_STEPS
             ) -> tuple[JointSpec, tuple, tuple]:
    """The largest range (the angle keys `keys` of `spec` scaled alike) whose joint `build` makes.

    Returns ``(fitted spec, its build, the build of spec)``: `spec` itself
    when it builds; otherwise, when the range scaled to 0 builds, the largest
    of `steps` halvings (bisection, to 1/2^steps of the range) that does;
    when not even that builds, `spec` again (the range is not what stops it).
    """
    result = build(spec)
    if result[1] is not None or not keys:
        return spec, result, result
    full = {k: getattr(spec, k) for k in keys}

    def scaled(f: float) -> JointSpec:
        return replace(spec, **{k: v * f for k, v in full.items()})

    best = (scaled(0.0), build(scaled(0.0)))
    if best[1][1] is None:  # not even without a range: the range is not what stops it
        return spec, result, result
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        trial = build(scaled(mid))
        if trial[1] is not None:
            lo, best = mid, (scaled(mid), trial)
        else:
            hi = mid
    return best[0], best[1], result


def transition_motions(path: str | Path, mesh: "SkinnedMesh", seg: "Segmentation", warnings: list[str]
                       ) -> tuple["SkeletonMotion | None", dict[int, JointMotion]]:
    """The animations of the glTF file at `path` and the motion of each kept transition of `seg` that moves.

    Skipped channels, a file read through assimp (its animations are not
    read) and a file with no rotation keys are appended to `warnings`; their
    joints keep their settings.
    """
    from ..io.animation import read_motion
    from ..io.load import ASSIMP_SUFFIXES

    name = Path(path).name
    if Path(path).suffix.lower() in ASSIMP_SUFFIXES:
        warnings.append(f"ranges from the animations are read from glTF files; {name} is read through assimp, "
                        "so every joint keeps its settings")
        return None, {}
    motion = read_motion(path, mesh.link_node, mesh.link_names)
    warnings.extend(f"animation: {w}" for w in motion.warnings)
    if not motion.clips:
        warnings.append(f"{name} has no animation with rotation keys on its skeleton "
                        f"({motion.animations_in_file} animations): every joint keeps its settings")
    motions = {}
    for i, t in enumerate(seg.transitions):
        if t.kept:
            m = joint_motion(motion, t.parent, t.child)
            if m is not None:
                motions[i] = m
    return motion, motions


def motion_report(motion: "SkeletonMotion | None", motions: dict[int, JointMotion], seg: "Segmentation") -> dict:
    """The report's ``animation`` section: the animations read, the rule, and each moving joint's motion."""
    clips = motion.clips if motion is not None else []
    return {"animations_in_file": motion.animations_in_file if motion is not None else 0,
            "clips": [{"name": c.name, "samples": int(len(c.times)), "rotation_channels": c.channels,
                       "interpolations": list(c.interpolations),
                       "seconds": [round(float(c.times[0]), 4), round(float(c.times[-1]), 4)]} for c in clips],
            "rule": {"hinge_spread": HINGE_SPREAD, "still_deg": STILL_DEG, "tilt_note_deg": TILT_NOTE_DEG,
                     "tilt_ball_deg": TILT_BALL_DEG,
                     "text": "hinge when the rotation vectors' σ2/σ1 <= hinge_spread (about their first principal "
                             "axis, projected ⊥ n), else a ball with the largest opening seen"},
            "joints": [motions[i].to_json() for i in sorted(motions)]}
