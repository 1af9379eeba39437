"""Joints (§5.2, §5.3): the registry of joint types and the two the paper designs.

:mod:`.registry` defines what a joint type is (:class:`~.registry.Joint`) and
holds them by name; :mod:`.ball` (ball-and-socket, eq. 4) and :mod:`.hinge`
(eq. 5) register themselves; :mod:`.settings` reads the user's per-joint
settings; :mod:`.frame` is the joint frame [a, n, f].
"""

from . import ball, hinge  # noqa: F401  (registers "ball" and "hinge")
from .registry import Joint, design_joint, joint_type, joint_type_names, register_joint

__all__ = ["Joint", "design_joint", "joint_type", "joint_type_names", "register_joint"]
