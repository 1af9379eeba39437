"""What every joint type is, and the one registry of them (§5.2: "applies to other joint designs also").

A joint type is a dataclass deriving from :class:`Joint`, registered under its
name with ``@register_joint("name")``. It owns, in its own module:

* its **optimiser model**: :meth:`Joint.design` builds the joint whose smallest
  critical area is maximised at the location's r_max (eq. 4 for the ball, eq. 5
  for the hinge), with ``feasible``, ``reason`` and ``areas``;
* its **hull parameters** for the carve kernels: :meth:`Joint.fill_params`
  writes its block of the parameter row and :attr:`Joint.kernel` names its hull
  in :mod:`sdfjoint.carving._kernels` (``KERNEL_SAMPLED``: the hull is
  :meth:`Joint.local_hull_sdf`, sampled on the zone's lattice, for a type that
  has no compiled hull);
* its **zone extents** (:meth:`zone_z_lo`, :meth:`zone_radius`,
  :meth:`zone_z_top`) and points of its child and parent parts;
* its **motion** model (:attr:`motion_radius`, :attr:`contact_radius`,
  :meth:`range_rotations`, :meth:`capture_play`, :meth:`bump_centres`);
* how it is **written to and rebuilt from the report** (:meth:`report_fields`,
  :meth:`parameters`, :meth:`from_report`).

Carve, collisions, motion, audit, verify, calibrate and the CLI ask the
registry (:func:`joint_type`, :func:`joint_type_names`) and these methods; none
of them tests what a joint can do.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, ClassVar, TypeVar

import numpy as np

from ..errors import SettingsError

#: hull kernels of sdfjoint.carving._kernels (the row's KERNEL field)
KERNEL_BALL = 0.0
KERNEL_HINGE = 1.0
KERNEL_SAMPLED = 2.0
KERNEL_DEEP_HINGE = 3.0

#: Angles (radians in the joint objects) written in degrees in the report's ``params``.
REPORT_ANGLES = ("beta", "gamma_f", "gamma_b", "frame_rotation", "alpha", "phi_a", "phi_b")

_REGISTRY: dict[str, type["Joint"]] = {}

J = TypeVar("J", bound="type[Joint]")


def register_joint(name: str) -> Callable[[J], J]:
    """Class decorator: make ``cls`` the joint type called ``name`` (one name, one class)."""

    def deco(cls: J) -> J:
        if not (isinstance(name, str) and name.isidentifier()) or name == "none":
            raise ValueError(f"a joint type's name must be an identifier other than 'none', got {name!r}")
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"joint type '{name}' is registered already ({_REGISTRY[name].__qualname__})")
        cls.type_name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def unregister_joint(name: str) -> None:
    """Remove a joint type (tests register their own and take them out again)."""
    _REGISTRY.pop(name, None)


def joint_type_names() -> tuple[str, ...]:
    """The registered joint types, in registration order (``ball`` and ``hinge`` first: the
    package :mod:`sdfjoint.joints` imports them before this module can be used)."""
    return tuple(_REGISTRY)


def joint_type(name: str) -> type["Joint"]:
    """The joint class registered as ``name``; SettingsError names the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SettingsError(f"unknown joint type '{name}'; known: {', '.join(_REGISTRY)}, none") from None


@dataclass
class Joint:
    """The fields every joint type has (mm, radians) and the protocol the stages use.

    ``areas`` are the type's critical areas (mm²), ``feasible`` and ``reason``
    the optimiser's verdict against A_min (§4); ``extra`` holds notes (e.g.
    ``bumps_dropped``); ``frame_rotation`` turns the joint frame's a about n
    (§5.2 User-Intervention); ``bump_radius`` r_b and ``bump_count`` the friction
    bumps (§5.3).
    """

    r_max: float
    d: float
    areas: tuple[float, ...] = (float("nan"),) * 3
    feasible: bool = False
    reason: str = ""
    extra: dict = field(default_factory=dict)
    frame_rotation: float = 0.0
    bump_radius: float = 0.0
    bump_count: int = 0

    #: the registry's name of this class (set by :func:`register_joint`)
    type_name: ClassVar[str] = ""
    #: which hull kernel carves it (KERNEL_*)
    kernel: ClassVar[float] = KERNEL_SAMPLED
    #: the largest range angle (degrees: a ball's opening β, a hinge's swings γf, γb) a range taken
    #: from the animations may ask of this type (sdfjoint.rig.animation); None: none is taken
    max_range_deg: ClassVar[float | None] = None

    @property
    def type(self) -> str:
        return self.type_name

    # -- design ------------------------------------------------------------------------
    @classmethod
    def design(cls, spec, r_max: float, d: float, *, a_min: float, bump_radius: float,
               bumps: int | None) -> "Joint":
        """The joint ``spec`` (a :class:`~sdfjoint.joints.settings.JointSpec`) asks for at r_max.

        ``bump_radius`` is r_b (0: no friction bumps), ``bumps`` their count (None:
        the type's default).
        """
        raise NotImplementedError

    @property
    def min_area(self) -> float:
        """The smallest critical area (mm²); 0 when any is undefined."""
        finite = [a for a in self.areas if math.isfinite(a)]
        return float(min(finite)) if finite and len(finite) == len(self.areas) else 0.0

    # -- hull ----------------------------------------------------------------------------
    def fill_params(self, p: np.ndarray) -> None:
        """Write this type's fields into a hull parameter row (layout: carving._kernels)."""

    def local_hull_sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The type's own hull (no zone, no bumps), signed distance in the joint frame.

        Coordinates from c along f (x), a (y) and n (z). Used only by types whose
        ``kernel`` is ``KERNEL_SAMPLED``: the carve samples it on the zone's lattice.
        """
        raise NotImplementedError(f"joint type '{self.type}' has a compiled hull")

    def zone_z_lo(self, radius: float) -> float:
        """Lowest z (joint frame, from c along n) the cut reaches, the body ``radius`` wide about n."""
        raise NotImplementedError

    def zone_radius(self) -> float:
        """How far from the axis n the joint itself reaches sideways (mm)."""
        return -self.zone_z_lo(0.0)

    def zone_z_top(self, radius: float) -> float:
        """Highest z the cut needs at distance ``radius`` from the axis n."""
        raise NotImplementedError

    def child_point(self, center: np.ndarray, n: np.ndarray) -> np.ndarray:
        """A point inside the child part."""
        raise NotImplementedError

    def parent_point(self, center: np.ndarray, n: np.ndarray, r_max: float) -> np.ndarray:
        """A point inside the parent part."""
        raise NotImplementedError

    def bump_centres(self, center, a, n, f) -> np.ndarray:
        """World centres (k, 3) of the friction bumps (§5.3); none by default."""
        return np.zeros((0, 3))

    # -- motion (sdfjoint.checks.motion) -------------------------------------------------
    @property
    def motion_radius(self) -> float:
        """Distance from c within which the parts meet over the range (mm)."""
        return 1.25 * self.r_max

    @property
    def contact_radius(self) -> float:
        """Distance from c at which the range's limits are met (mm)."""
        return self.r_max

    def range_rotations(self, a, n, f, step: float) -> tuple[np.ndarray, np.ndarray]:
        """Rotations about c inside the range and just beyond it, (M, 3, 3) and (K, 3, 3)."""
        raise NotImplementedError

    def capture_play(self, w, a, n, f) -> np.ndarray:
        """How far (mm) the child translates along world unit directions w (k, 3) before it meets its parent.

        By default the clearance d in every direction (the parts are d apart).
        """
        return np.full(len(np.asarray(w).reshape(-1, 3)), float(self.d))

    # -- the report ----------------------------------------------------------------------
    def parameters(self) -> dict:
        """The type's own parameters for the report's joint entry (mm, degrees)."""
        return {}

    def report_fields(self) -> dict:
        """The joint's fields (numbers, strings), enough to rebuild it (mm, degrees)."""
        out = {"type": self.type}
        for fl in dataclasses.fields(self):
            v = getattr(self, fl.name)
            if isinstance(v, (bool, str)):
                out[fl.name] = v
            elif isinstance(v, (int, float)) and math.isfinite(float(v)):
                out[fl.name] = (round(math.degrees(v), 6) if fl.name in REPORT_ANGLES else
                                (int(v) if isinstance(v, int) else round(float(v), 6)))
        return out

    @classmethod
    def from_report(cls, fields: dict) -> "Joint":
        """The joint of :meth:`report_fields` (angles in degrees)."""
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        kw = {k: (math.radians(v) if k in REPORT_ANGLES else v) for k, v in fields.items()
              if k in names and not isinstance(v, dict)}
        kw.pop("type", None)
        return cls(**kw)


def design_joint(spec, r_max: float, d: float, *, a_min: float, bump_radius: float | None = None) -> Joint:
    """The joint the user's :class:`~sdfjoint.joints.settings.JointSpec` asks for, optimised at r_max.

    The spec's type picks the class from the registry; ``bump_radius`` is the
    printer's r_b (None: no friction bumps), ``spec.bumps`` their count (None:
    the type's default, 0: none). ``spec.type == "none"`` is the caller's
    business (no joint).
    """
    nb = None if spec.bumps is None else int(spec.bumps)
    if nb is not None and nb < 0:
        raise SettingsError(f"bumps must be >= 0, got {nb}")
    j = joint_type(spec.type).design(spec, r_max, d, a_min=a_min,
                                     bump_radius=float(bump_radius) if bump_radius else 0.0, bumps=nb)
    j.frame_rotation = math.radians(spec.frame_rotation_deg)
    return j
