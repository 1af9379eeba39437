"""Synthetic skinned characters written as real glTF 2.0 files (tests, examples, calibration).

Each character has an analytic segmentation (the smooth LBS weights of §3.1,
eq. 1, switching link at known planes), and is written in the rest pose with
non-trivial joint frames so that a loader has to compose them.

Characters (:mod:`.characters`, :mod:`.robot`)
    :func:`cylinder_character` (a capped cylinder, a chain of links),
    :func:`star_character` (a hub with limbs: a branching link tree),
    :func:`speckled_character` (a chain with a cavity, eyes, specks and a loose
    piece), :func:`robot_character` (33 overlapping rigid pieces over
    :data:`ROBOT_BONES`); :func:`outer_area` measures a union of pieces.
Humanoids (:mod:`.humanoid`)
    :func:`humanoid_character`: a mirror-symmetric rigged humanoid in T or A
    pose whose torso is wider than its limbs, thighs touching at the crotch or
    not, its bones named in one of :data:`HUMANOID_NAMINGS`
    (:func:`humanoid_bone_names`).
Files
    :func:`write_character` (:mod:`.writer`) writes any :class:`Character`
    with variations of the glTF encoding (normalised integer weights, sparse
    accessors, several skins, side-by-side buffers, Draco, a rigid piece under
    a joint, a mesh outside the skeleton); :func:`skinned_cylinder`,
    :func:`skinned_star`, :func:`skinned_speckled`, :func:`skinned_robot` and
    :func:`skinned_humanoid`
    make a character and write it in one call.
"""

from ._base import Character
from .characters import (
    cylinder_character,
    skinned_cylinder,
    skinned_speckled,
    skinned_star,
    speckled_character,
    star_arm_directions,
    star_character,
)
from .humanoid import HUMANOID_NAMINGS, humanoid_bone_names, humanoid_character, skinned_humanoid
from .robot import ROBOT_BONES, outer_area, robot_character, robot_pieces, skinned_robot
from .writer import quaternion as _quaternion  # noqa: F401  (tests/test_load_variants.py builds rotations with it)
from .writer import write_character

__all__ = [
    "Character",
    "HUMANOID_NAMINGS",
    "ROBOT_BONES",
    "cylinder_character",
    "humanoid_bone_names",
    "humanoid_character",
    "outer_area",
    "robot_character",
    "robot_pieces",
    "skinned_cylinder",
    "skinned_humanoid",
    "skinned_robot",
    "skinned_speckled",
    "skinned_star",
    "speckled_character",
    "star_arm_directions",
    "star_character",
    "write_character",
]
