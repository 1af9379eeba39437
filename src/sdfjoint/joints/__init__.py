"""Joints (§5.2, §5.3): the registry of joint types and the two the paper designs.

:mod:`.registry` defines what a joint type is (:class:`~.registry.Joint`) and
holds them by name; :mod:`.ball` (ball-and-socket, eq. 4), :mod:`.hinge`
(eq. 5) and :mod:`.deep_hinge` (a knee-like hinge beyond the paper) register themselves;
:mod:`.settings` reads the user's per-joint
settings; :mod:`.frame` is the joint frame [a, n, f].
"""

from . import ball, deep_hinge, hinge  # noqa: F401  (registers "ball", "hinge" and "deep_hinge")
from .registry import Joint, design_joint, joint_type, joint_type_names, register_joint

__all__ = ["Joint", "design_joint", "joint_type", "joint_type_names", "register_joint"]
