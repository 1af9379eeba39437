"""Per-joint user settings (§5.2 "User-Intervention"): type, ranges, frame rotation.

:class:`JointSpec` is what the user asks of one joint; the joint settings file
(TOML, keyed by the child link's bone name) maps bone names to specs over a
global default.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Joint types a user can ask for: ``none`` fuses the two links (no joint).
JOINT_TYPES = ("ball", "hinge", "none")


@dataclass
class JointSpec:
    """What the user asks of one joint (degrees; None = the default of its type).

    ``beta_deg`` is the ball-and-socket's constant opening range β; ``phi_a_deg``
    and ``phi_b_deg``, when both set, make it elliptical, φ(θ) = φa sin θ + φb cos θ.
    ``gamma_f_deg`` / ``gamma_b_deg`` are a hinge's forward and backward swings.
    ``frame_rotation_deg`` turns the joint frame's a (and f) about n.
    ``order`` overrides the link order of an ambiguous transition
    ("parent-first" keeps the skeleton's order, "child-first" flips n).
    ``exclude_priority``: higher = excluded first when §5.4 must drop a joint.
    """

    type: str = "ball"
    beta_deg: float = 5.0
    phi_a_deg: float | None = None
    phi_b_deg: float | None = None
    gamma_f_deg: float = 45.0
    gamma_b_deg: float = 45.0
    frame_rotation_deg: float = 0.0
    order: str | None = None
    bumps: int | None = None
    exclude_priority: float = 0.0
    extra: dict = field(default_factory=dict)
