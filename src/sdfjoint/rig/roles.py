"""Anatomical roles of a humanoid rig's bones, from its naming and its bone tree (beyond the paper).

The paper's users chose joint types by hand (§6: "Grumpy" got ten hinges);
every rigged humanoid's bone names already say which link is a thigh or a
forearm. :func:`rig_roles` recognises the common namings (presets):

``mixamo``
    ``mixamorig:Hips``, ``Spine``/``Spine1``/``Spine2``, ``Neck``, ``Head``,
    ``LeftShoulder`` (clavicle), ``LeftArm``, ``LeftForeArm``, ``LeftHand``,
    ``LeftUpLeg``, ``LeftLeg`` (shin), ``LeftFoot``, ``LeftToeBase``,
    ``LeftHandIndex1``; any ``mixamorig<N>:`` namespace or none.
``unreal``
    ``pelvis``, ``spine_01``.., ``neck_01``, ``head``, ``clavicle_l``,
    ``upperarm_l``, ``lowerarm_l``, ``hand_l``, ``thigh_l``, ``calf_l``,
    ``foot_l``, ``ball_l``, ``index_01_l``; twist bones take their bone's role.
``rigify``
    The Blender metarig (``DEF-``/``ORG-`` prefixes allowed): ``spine``
    (the hips), ``spine.001``.. up to the chest, then the neck and the head
    (``spine.004``.. or ``neck``/``head``), ``shoulder.L`` (clavicle),
    ``upper_arm.L``, ``forearm.L``, ``hand.L``, ``thigh.L``, ``shin.L``,
    ``foot.L``, ``toe.L``, ``f_index.01.L``.
``cc``
    Character Creator / iClone: ``CC_Base_Hip``, ``CC_Base_Pelvis``,
    ``CC_Base_Waist``, ``CC_Base_Spine01``, ``CC_Base_NeckTwist01``,
    ``CC_Base_Head``, ``CC_Base_L_Clavicle``, ``CC_Base_L_Upperarm``,
    ``CC_Base_L_Forearm``, ``CC_Base_L_Hand``, ``CC_Base_L_Thigh``,
    ``CC_Base_L_Calf``, ``CC_Base_L_Foot``, ``CC_Base_L_ToeBase``.
``plain``
    Joint-named rigs (SMPL's ``pelvis``, ``left_hip`` (thigh), ``left_knee``
    (shin), ``left_ankle`` (foot), ``left_collar``, ``left_shoulder``
    (upper arm), ``left_elbow`` (forearm), ``left_wrist`` (hand)) and
    descriptive ones (``UpperArmL``, ``lower_leg.R``, ``Thigh_L``, ...), with
    any side mark.

Names are matched case-insensitively on their words: a namespace (``...:``)
and the prefixes ``DEF-``/``ORG-`` are dropped, the rest is split at ``_ . :
- space``, at camel-case and digit boundaries, and the side is read from a
word ``Left``/``Right``/``L``/``R``. The bone tree settles what the words
leave open: a spine bone that carries the arms is the chest, generic spine
bones above it (rigify's ``spine.00N``) are the neck and, the last, the head,
and a spine bone the thighs hang from is the hips (rigify's ``spine``);
a "shoulder" is the clavicle when an upper arm hangs from it and the upper
arm when a forearm ("elbow") does; a foot under a foot is a toe and a hand
under a hand (SMPL's ``left_hand``, rigify's ``palm.01.L``) a finger.

A preset is only recognised with a humanoid's core: both thighs with a shin
below each, both upper arms with a forearm below each, and a neck or a head.
Otherwise the result has ``preset=None`` and no roles at all, rather than a
humanoid reading of a part of the rig: the shared Fox's ``b_LeftUpperArm``,
``b_LeftForeArm`` and ``b_Hip`` read as arm and hip words, but its legs
(``b_LeftLeg01``, ``b_LeftLeg02``) have no thigh word, so a quadruped gets
no humanoid preset; neither does a chain of generic links.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = ["BoneRole", "PRESETS", "ROLES", "RigRoles", "SIDED_ROLES", "bone_words", "rig_roles"]

#: Roles a bone can get.
ROLES = ("hips", "spine", "chest", "neck", "head", "clavicle", "upper_arm", "forearm", "hand", "thigh", "shin",
         "foot", "toe", "finger")
#: Roles that come in a left and a right bone.
SIDED_ROLES = frozenset({"clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe", "finger"})
#: Rig namings recognised, the specific ones first.
PRESETS = ("mixamo", "unreal", "rigify", "cc", "plain")


@dataclass(frozen=True)
class BoneRole:
    """The anatomical role of one bone: ``role`` in :data:`ROLES`, ``side`` "L", "R" or None."""

    role: str
    side: str | None = None


@dataclass(frozen=True)
class RigRoles:
    """A rig's naming preset and the role of each bone it recognised.

    Attributes
    ----------
    preset : str or None
        One of :data:`PRESETS`, or None when the rig is not a recognised humanoid.
    roles : dict of str to BoneRole
        Bone name to role, for the bones recognised (others, such as a tail,
        an end bone or an IK target, are absent); empty when `preset` is None.
    """

    preset: str | None
    roles: dict[str, BoneRole] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        """True when no preset was recognised."""
        return self.preset is None

    def role(self, name: str) -> BoneRole | None:
        """The role of bone `name`, None if it has none."""
        return self.roles.get(name)

    def bones(self, role: str, side: str | None = None) -> list[str]:
        """Bones with `role` (and `side`, if given), in the rig's order."""
        return [n for n, r in self.roles.items() if r.role == role and (side is None or r.side == side)]

    def to_json(self) -> dict:
        return {"preset": self.preset,
                "roles": {n: {"role": r.role, "side": r.side} for n, r in self.roles.items()}}


# Vocabulary of each preset: a run of words (joined, lower case) -> role. "shoulder?" is settled by the
# tree (clavicle or upper arm), "hip?" and "pelvis?" by the side (a sided hip is a thigh, a sided pelvis
# no role).
_MIXAMO = {"hips": "hips", "spine": "spine", "neck": "neck", "head": "head", "shoulder": "clavicle",
           "arm": "upper_arm", "forearm": "forearm", "hand": "hand", "upleg": "thigh", "leg": "shin",
           "foot": "foot", "toebase": "toe", "toe": "toe"}
_UNREAL = {"pelvis": "hips", "spine": "spine", "neck": "neck", "head": "head", "clavicle": "clavicle",
           "upperarm": "upper_arm", "lowerarm": "forearm", "hand": "hand", "thigh": "thigh", "calf": "shin",
           "foot": "foot", "ball": "toe"}
_RIGIFY = {"spine": "spine", "neck": "neck", "head": "head", "shoulder": "clavicle", "upperarm": "upper_arm",
           "forearm": "forearm", "hand": "hand", "palm": "hand", "thigh": "thigh", "shin": "shin",
           "foot": "foot", "toe": "toe", "pelvis": "pelvis?"}
_CC = {"hip": "hips", "pelvis": "hips", "waist": "spine", "spine": "spine", "neck": "neck", "necktwist": "neck",
       "head": "head", "clavicle": "clavicle", "upperarm": "upper_arm", "forearm": "forearm", "hand": "hand",
       "thigh": "thigh", "calf": "shin", "foot": "foot", "toebase": "toe", "toe": "toe"}
_PLAIN = {"hips": "hips", "hip": "hip?", "pelvis": "pelvis?", "spine": "spine", "waist": "spine",
          "abdomen": "spine", "chest": "chest", "upperchest": "chest", "torso": "chest", "neck": "neck",
          "head": "head", "collar": "clavicle", "clavicle": "clavicle", "collarbone": "clavicle",
          "shoulder": "shoulder?", "upperarm": "upper_arm", "uparm": "upper_arm", "elbow": "forearm",
          "loarm": "forearm", "forearm": "forearm", "lowerarm": "forearm", "wrist": "hand", "hand": "hand",
          "palm": "hand", "thigh": "thigh", "upperleg": "thigh", "upleg": "thigh", "knee": "shin",
          "shin": "shin", "calf": "shin", "lowerleg": "shin", "loleg": "shin", "ankle": "foot", "foot": "foot",
          "toe": "toe", "toes": "toe", "toebase": "toe", "ball": "toe"}
_VOCABULARY = {"mixamo": _MIXAMO, "unreal": _UNREAL, "rigify": _RIGIFY, "cc": _CC, "plain": _PLAIN}

#: How each specific preset marks a bone (every bone) and a sided bone's side; plain takes any.
_BONE_MARK = {"cc": re.compile(r"^(?:.*:)?CC_Base_", re.IGNORECASE)}
_SIDE_MARK = {
    "mixamo": re.compile(r"^(?:.*:)?(?:left|right)", re.IGNORECASE),
    "unreal": re.compile(r"_[lr](?:_|$)", re.IGNORECASE),
    "rigify": re.compile(r"\.[lr](?:\.\d+)?$", re.IGNORECASE),
    "cc": re.compile(r"CC_Base_[LR]_", re.IGNORECASE),
}

_FINGER_WORDS = frozenset({"thumb", "index", "middle", "mid", "ring", "pinky", "pinkie", "little", "finger"})
#: Words of helper bones that carry no anatomical role (IK targets, poles, end and control bones).
_SKIP_WORDS = frozenset({"end", "nub", "ik", "pole", "target", "ctrl", "control", "mch", "root", "boneroot",
                         "helper", "socket", "attach", "prop", "weapon"})
_IGNORED_WORDS = frozenset({"twist", "roll", "share", "bend"})  # part bones: the bone's own role
_SIDE_WORDS = {"left": "L", "l": "L", "right": "R", "r": "R"}
_WORD = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")


def bone_words(name: str) -> tuple[list[str], str | None]:
    """The lower-case words of bone `name` (side and digits removed) and its side ("L", "R" or None).

    >>> bone_words("mixamorig1:LeftUpLeg")
    (['up', 'leg'], 'L')
    """
    base = name.rsplit(":", 1)[-1]
    base = re.sub(r"^(?:DEF|ORG)[-_.]", "", base)
    words, side = [], None
    for part in re.split(r"[\s_.:\-|]+", base):
        for w in _WORD.findall(part):
            lw = w.lower()
            if lw.isdigit():
                continue
            if lw in _SIDE_WORDS and side is None:
                side = _SIDE_WORDS[lw]
                continue
            glued = next((m for m in ("left", "right") if lw.startswith(m) and len(lw) > len(m)), None)
            if glued and side is None:  # one-case names: "leftupleg", "RIGHTFOOT"
                side, lw = _SIDE_WORDS[glued], lw[len(glued):]
            words.append(lw)
    return words, side


def _word_role(words: list[str], vocabulary: dict[str, str]) -> str | None:
    """The role of the longest run of `words` found in `vocabulary` (fingers first)."""
    if any(w in _SKIP_WORDS for w in words):
        return None
    if any(w in _FINGER_WORDS for w in words):
        return "finger"
    words = [w for w in words if w not in _IGNORED_WORDS]
    best, best_len = None, 0
    for i in range(len(words)):
        for j in range(i + 1, len(words) + 1):
            key = "".join(words[i:j])
            if key in vocabulary and len(key) > best_len:
                best, best_len = vocabulary[key], len(key)
    return best


def _children(parents: np.ndarray) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in range(len(parents))]
    for i, p in enumerate(parents):
        if p >= 0:
            kids[int(p)].append(i)
    return kids


def _is_descendant(i: int, ancestor: int, parents: np.ndarray) -> bool:
    p = int(parents[i])
    while p >= 0:
        if p == ancestor:
            return True
        p = int(parents[p])
    return False


def _read(names: Sequence[str], parents: np.ndarray, preset: str) -> dict[int, BoneRole]:
    """Roles of the bones under `preset`'s vocabulary and marks, settled by the tree."""
    vocabulary = _VOCABULARY[preset]
    bone_mark, side_mark = _BONE_MARK.get(preset), _SIDE_MARK.get(preset)
    kids = _children(parents)
    words = [bone_words(n) for n in names]
    raw: dict[int, tuple[str, str | None]] = {}
    for i, (name, (w, side)) in enumerate(zip(names, words)):
        if bone_mark is not None and not bone_mark.search(name):
            continue
        role = _word_role(w, vocabulary)
        if role is None:
            continue
        if role == "hip?":
            role = "thigh" if side else "hips"
        elif role == "pelvis?":
            if side:
                continue
            role = "hips"
        elif role == "shoulder?":  # a clavicle carries an upper arm, an upper arm carries a forearm
            below = {_word_role(words[k][0], vocabulary) for k in kids[i]}
            role = "upper_arm" if ("forearm" in below and "upper_arm" not in below) else "clavicle"
        sided = role in SIDED_ROLES
        if sided and (side is None or (side_mark is not None and not side_mark.search(name))):
            continue
        raw[i] = (role, side if sided else None)

    # the spine chain: the bone carrying the arms is the chest; generic spine bones above it are the
    # neck and the last the head (rigify's spine.00N); a spine root carrying the thighs is the hips
    arm_roots = [int(parents[i]) for i, (r, _) in raw.items() if r in ("clavicle", "upper_arm")
                 and parents[i] >= 0 and raw.get(int(parents[i]), ("", None))[0] not in ("clavicle", "upper_arm")]
    chest = next((c for c in arm_roots if raw.get(c, ("", None))[0] == "spine"), None)
    if chest is not None:
        raw[chest] = ("chest", None)
        have = {r for r, _ in raw.values()}
        above = [i for i, (r, _) in raw.items() if r == "spine" and _is_descendant(i, chest, parents)]
        for i in above:
            leaf = not any(raw.get(k, ("", None))[0] == "spine" for k in kids[i])
            raw[i] = ("head", None) if (leaf and "head" not in have) else ("neck", None)
    if "hips" not in {r for r, _ in raw.values()}:
        roots = [i for i, (r, _) in raw.items() if r == "spine"
                 and (parents[i] < 0 or raw.get(int(parents[i]), ("", None))[0] not in ("spine", "chest"))]
        if len(roots) == 1 and any(raw.get(k, ("", None))[0] == "thigh" for k in kids[roots[0]]):
            raw[roots[0]] = ("hips", None)
    # a foot under a foot (SMPL's left_foot under left_ankle) is a toe, a hand under a hand a finger
    for i, (r, s) in list(raw.items()):
        if r in ("foot", "hand") and parents[i] >= 0 and raw.get(int(parents[i]), ("", None))[0] == r:
            raw[i] = ("toe" if r == "foot" else "finger", s)
    return {i: BoneRole(r, s) for i, (r, s) in raw.items()}


def _has_core(roles: dict[int, BoneRole], parents: np.ndarray) -> bool:
    """Both thighs with a shin below, both upper arms with a forearm below, and a neck or a head."""
    def below(upper: str, lower: str, side: str) -> bool:
        ups = [i for i, r in roles.items() if r.role == upper and r.side == side]
        lows = [i for i, r in roles.items() if r.role == lower and r.side == side]
        return any(_is_descendant(lo, up, parents) for lo in lows for up in ups)

    limbs = all(below(u, lo, s) for u, lo in (("thigh", "shin"), ("upper_arm", "forearm")) for s in "LR")
    return limbs and any(r.role in ("neck", "head") for r in roles.values())


def rig_roles(names: Sequence[str], parents: Sequence[int], preset: str | None = None) -> RigRoles:
    """Recognise a humanoid rig's naming and give each bone its anatomical role.

    Parameters
    ----------
    names : sequence of str
        Bone (link) names, e.g. :attr:`SkinnedMesh.link_names <sdfjoint.io.skinned.SkinnedMesh>`.
    parents : sequence of int
        Parent index of each bone, -1 for a root (``SkinnedMesh.link_parent``).
    preset : str, optional
        Read the rig with this naming of :data:`PRESETS` only (``sdfjoint carve
        --rig NAME``); None tries them all.

    Returns
    -------
    RigRoles
        The first specific preset of :data:`PRESETS` (mixamo, unreal, rigify,
        cc) that finds a humanoid's core and the most bones, else ``plain`` if
        it finds the core, else ``preset=None`` and no roles. With `preset`
        given: that one if it finds the core, else ``preset=None``.
    """
    if preset is not None and preset not in PRESETS:
        raise ValueError(f"unknown rig preset {preset!r}; presets: {', '.join(PRESETS)}")
    names = [str(n) for n in names]
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    if len(parents) != len(names):
        raise ValueError(f"names and parents differ in length ({len(names)} vs {len(parents)})")
    if len(parents) and (parents.min() < -1 or parents.max() >= len(names)):
        raise ValueError("parents must index names, -1 for a root")
    best: tuple[int, str, dict[int, BoneRole]] | None = None
    for name in (PRESETS if preset is None else (preset,)):
        if name == "plain" and best is not None:
            break
        roles = _read(names, parents, name)
        if not _has_core(roles, parents):
            continue
        if best is None or len(roles) > best[0]:
            best = (len(roles), name, roles)
    if best is None:
        return RigRoles(None, {})
    _, found, roles = best
    return RigRoles(found, {names[i]: roles[i] for i in sorted(roles)})


#: A humanoid's major joints (issue 11): group -> the roles of the joint's child link, and whether it is sided
MAJOR_GROUPS = {"hips": (("thigh",), True), "knees": (("shin",), True),
                "shoulders": (("upper_arm", "clavicle"), True), "neck or head": (("neck", "head"), False)}


def major_joints(names: Sequence[str], parents: Sequence[int], built: Sequence[str]) -> dict:
    """Which of a recognised humanoid's major joints were built, by the child links of the ``built`` joints.

    ``names`` and ``parents`` are the rig's links (:func:`rig_roles`).
    A sided group counts a side as built when a joint at any of its roles on
    that side is (a shoulder moves at the upper arm or at the clavicle); the
    neck group when the neck or the head moves. The report's ``rig`` entry.
    """
    roles = rig_roles(names, parents)
    out: dict = {"preset": roles.preset}
    if roles.failed:
        return out
    have = [roles.role(n) for n in built]
    groups = {}
    for group, (want, sided) in MAJOR_GROUPS.items():
        sides = ("L", "R") if sided else (None,)
        groups[group] = {"built": sum(any(r is not None and r.role in want and (s is None or r.side == s)
                                          for r in have) for s in sides), "of": len(sides)}
    out["major_joints"] = groups
    out["major_groups_built"] = sum(g["built"] for g in groups.values())
    out["major_groups"] = sum(g["of"] for g in groups.values())
    return out
