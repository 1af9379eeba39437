"""Keyframed rotations for synthetic characters: animations with a known axis and range (§5.2 tests).

An :class:`Animation` holds one :class:`RotationKeys` per animated joint: the
joint's rotation relative to its rest pose, as its parent sees it at rest, in
the character's frame (glTF, Y up).  :func:`~sdfjoint.synthetic.writer.write_character`
writes each as a glTF ``rotation`` channel on the joint's node (local rotation
``R_p0ᵀ D R_j0`` for rest world rotations ``R_p0`` of the parent and ``R_j0`` of
the joint), so what a reader recovers does not depend on the random joint
frames the writer gives the nodes.  :func:`swing` and :func:`cone` make the two
motions the tests know the answer of: a swing about one axis through a range
of angles (a hinge) and a tilt by one angle in every direction (a ball).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SettingsError
from ._geometry import rotation

__all__ = ["Animation", "RotationKeys", "cone", "swing"]

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


@dataclass
class RotationKeys:
    """Keys of joint ``joint``'s rotation relative to its rest pose (character frame, Y up).

    ``rotations`` (K, 3, 3) at ``times`` (K,) seconds, increasing;
    ``interpolation`` one of LINEAR, STEP, CUBICSPLINE.  ``tangents`` (K, 2, 4)
    are a CUBICSPLINE channel's in- and out-tangents of the written local
    quaternions (zero when None).
    """

    joint: int
    times: np.ndarray
    rotations: np.ndarray
    interpolation: str = "LINEAR"
    tangents: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        self.rotations = np.asarray(self.rotations, dtype=np.float64).reshape(-1, 3, 3)
        if self.interpolation not in INTERPOLATIONS:
            raise SettingsError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, "
                                f"got {self.interpolation!r}")
        if len(self.times) != len(self.rotations) or len(self.times) == 0:
            raise SettingsError(f"{len(self.times)} key times for {len(self.rotations)} rotations")
        if self.tangents is not None:
            self.tangents = np.asarray(self.tangents, dtype=np.float64).reshape(len(self.times), 2, 4)


@dataclass
class Animation:
    """A named animation of a synthetic character: rotation keys of some of its joints."""

    name: str
    channels: list[RotationKeys] = field(default_factory=list)


def swing(joint: int, axis, angles_deg, *, interpolation: str = "LINEAR", period: float = 1.0) -> RotationKeys:
    """Joint `joint` turning about `axis` (character frame) through `angles_deg`, one key per angle."""
    axis = np.asarray(axis, dtype=np.float64)
    angles = np.radians(np.asarray(angles_deg, dtype=np.float64).reshape(-1))
    rots = np.stack([rotation(axis, float(a)) for a in angles])
    return RotationKeys(joint, np.linspace(0.0, period, len(angles)), rots, interpolation)


def cone(joint: int, bone, angle_deg: float, *, keys: int = 16, interpolation: str = "LINEAR",
         period: float = 1.0) -> RotationKeys:
    """Joint `joint` tilted by `angle_deg` from its bone direction `bone` in every direction (`keys` of them)."""
    b = np.asarray(bone, dtype=np.float64)
    b = b / np.linalg.norm(b)
    helper = np.array([1.0, 0.0, 0.0]) if abs(b[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = np.cross(b, helper)
    u /= np.linalg.norm(u)
    v = np.cross(b, u)
    t = 2 * math.pi * np.arange(keys) / keys
    rots = np.stack([rotation(math.cos(x) * u + math.sin(x) * v, math.radians(angle_deg)) for x in t])
    return RotationKeys(joint, np.linspace(0.0, period, keys), rots, interpolation)
