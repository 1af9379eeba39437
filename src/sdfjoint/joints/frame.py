"""The joint frame [a, n, f] of §5.2 and the rotations the joint types' motion models use."""

from __future__ import annotations

import math

import numpy as np

from ..rig.locate import plane_basis


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    x, y, z = axis / np.linalg.norm(axis)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def rotation_to(m: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the local axis (0, 0, 1) to the unit vector m."""
    z = np.array([0.0, 0.0, 1.0])
    ax = np.cross(z, m)
    s = np.linalg.norm(ax)
    if s < 1e-12:
        return np.eye(3)
    return rotation_about(ax / s, math.atan2(s, float(m[2])))


def joint_frame(n: np.ndarray, rotation: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joint frame [a, n, f] of §5.2: orthonormal, right-handed (a × n = f).

    Defined by the joint location up to a rotation of a about n: ``rotation``
    (radians) turns the default a (``plane_basis(n)[0]``) about n. A hinge turns
    about a; θ = 0 of an elliptical opening φ(θ) lies along f.
    """
    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    u, v = plane_basis(n)
    c, s = math.cos(rotation), math.sin(rotation)
    a = c * u + s * v
    f = np.cross(a, n)
    return a, n, f
