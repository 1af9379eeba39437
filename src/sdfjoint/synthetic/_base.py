"""The :class:`Character` every generator returns, and the checks of the generators' settings."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError

__all__ = ["Character", "at_least", "check_blend", "positive"]


@dataclass
class Character:
    """A skinned character in glTF units and frame (Y up), rest pose as stored.

    Attributes
    ----------
    vertices : (V, 3) float64 ndarray
        Welded positions.
    faces : (F, 3) int64 ndarray
        Outward-oriented triangles of a closed surface.
    weights : (V, J) float64 ndarray
        Skinning weights, rows summing to 1.
    joint_names : list of str
        Name of each joint node.
    joint_parent : (J,) int64 ndarray
        Parent joint, -1 for the root.
    joint_origins : (J, 3) float64 ndarray
        Rest position of each joint (the start of its link).
    """

    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    joint_names: list[str]
    joint_parent: np.ndarray
    joint_origins: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)


def positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise SettingsError(f"{name} must be a positive number, got {value!r}")
    return value


def at_least(value: int, minimum: int, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise SettingsError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_blend(blend: float) -> float:
    blend = float(blend)
    if not 0 <= blend < 1:
        raise SettingsError(f"blend must lie in [0, 1), got {blend!r}")
    return blend
