"""A procedural rigged humanoid: torso, spine, neck, head, clavicles, arms and legs, in the common rig namings.

The figure stands for the rigged humanoids users bring (Mixamo, Unreal,
Rigify, CC/iClone and plain joint-named rigs): a pelvis and a chest clearly
wider than the limbs, arms entering at the sides of the chest below the
clavicles, legs entering at the pelvis, thighs that may touch at the crotch,
and an exact mirror symmetry through x = 0.

Geometry
    The surface is the zero level set of a smooth union of ellipsoids and
    tapered capsules (the torso, the limbs), meshed by marching cubes on the
    half x >= 0 and closed by its mirror image, so that vertices, weights and
    bone origins are mirror images to the last bit.
Weights (the smooth LBS weights of §3.1, eq. 1)
    Each vertex belongs to a *region* (the torso, each leg, each arm with its
    clavicle) by which region's primitives are nearest (signed distance), with
    a linear blend over `crease` mm across the crease where a limb meets the
    body; inside a region the weight switches bone at planes through the
    joints (normal to the bisector of the two bones), with a linear blend over
    a fraction `blend` of the mean length of the two links, reaching 1/2 on
    the plane (as :func:`~sdfjoint.synthetic.characters.cylinder_character` does).
    On the seam x = 0 a left bone and its right mirror image can weigh the
    same (where the thighs touch at the crotch): a max-weight segmentation
    breaks that tie one way, the only asymmetry it can see.

Frame and units: glTF's, Y up, the figure faces +Z, its left side is +X;
millimetres by default (``unit="m"`` writes metres).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SettingsError
from ._base import Character, at_least, check_blend, positive
from ._geometry import orient_outward
from .writer import write_generated

__all__ = ["HUMANOID_NAMINGS", "humanoid_bone_names", "humanoid_character", "skinned_humanoid"]

#: Rig namings :func:`humanoid_character` writes.
HUMANOID_NAMINGS = ("mixamo", "unreal", "rigify", "cc", "plain")

#: Height the proportions below are given for (mm); the figure is scaled to `height`.
_BASE_HEIGHT = 170.0


@dataclass(frozen=True)
class _Primitive:
    """An ellipsoid (``radii``) or a capsule from ``a`` to ``b`` tapering from ``ra`` to ``rb`` (mm)."""

    region: str
    a: tuple[float, float, float]
    b: tuple[float, float, float] | None = None
    ra: float = 0.0
    rb: float = 0.0
    radii: tuple[float, float, float] | None = None

    def mirrored(self, region: str) -> "_Primitive":
        flip = (lambda p: None if p is None else (-p[0], p[1], p[2]))  # noqa: E731
        return _Primitive(region, flip(self.a), flip(self.b), self.ra, self.rb, self.radii)

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance, negative inside: exact for a capsule of one radius, first order for a tapered
        capsule and an ellipsoid (whose zero level sets are exact)."""
        a = np.asarray(self.a)
        if self.radii is not None:  # ellipsoid: the first-order distance |q/r| - 1 scaled by min(r)
            q = (p - a) / np.asarray(self.radii)
            return (np.linalg.norm(q, axis=-1) - 1.0) * min(self.radii)
        b = np.asarray(self.b)
        ab = b - a
        t = np.clip(((p - a) @ ab) / float(ab @ ab), 0.0, 1.0)
        return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - (self.ra + t * (self.rb - self.ra))


def _smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: min(a, b) filleted where |a - b| < k."""
    h = np.clip(k - np.abs(a - b), 0.0, None) / k
    return np.minimum(a, b) - h * h * k / 4


def _layout(pose: str, thighs_touch: bool, spine_links: int, clavicles: bool):
    """Bones ``(key, parent, origin)`` and primitives of the left half and the middle, at the base height.

    Keys are naming-independent: ``hips``, ``spine0..``, ``neck``, ``head`` and
    ``clavicle``, ``upper_arm``, ``forearm``, ``hand``, ``thigh``, ``shin``,
    ``foot`` with ``_L`` / ``_R``.
    """
    hip_x = 7.0 if thighs_touch else 10.5
    thigh_r = 8.5 if thighs_touch else 7.6
    shoulder = np.array([15.0, 131.0, 0.0])
    if pose == "T":
        arm = np.array([1.0, 0.0, 0.0])
    else:  # "A": arms 45 degrees down from the T pose, turned about z at the shoulder
        arm = np.array([math.sqrt(0.5), -math.sqrt(0.5), 0.0])
    # the rest pose bends each elbow a little backwards and each knee a little forwards (as rigs are
    # built), so that it shows which way they bend
    elbow, wrist = shoulder + 27.0 * arm + [0.0, 0.0, -0.8], shoulder + 51.0 * arm
    hand_tip = shoulder + 65.0 * arm  # the tip of the hand
    hip, knee, ankle = (hip_x, 88.0, 0.0), (hip_x, 48.0, 0.8), (hip_x, 9.0, 0.0)

    spine_y = {2: (100.0, 116.0), 3: (100.0, 111.0, 122.0)}[spine_links]
    bones: list[tuple[str, str | None, tuple[float, float, float]]] = [("hips", None, (0.0, 92.0, 0.0))]
    for k, y in enumerate(spine_y):
        bones.append((f"spine{k}", "hips" if k == 0 else f"spine{k - 1}", (0.0, y, 0.0)))
    chest = f"spine{spine_links - 1}"
    bones += [("neck", chest, (0.0, 139.0, 0.0)), ("head", "neck", (0.0, 150.0, 0.0))]
    left = []
    if clavicles:
        left.append(("clavicle", chest, (3.0, 134.0, 0.0)))
    left += [
        ("upper_arm", "clavicle" if clavicles else chest, tuple(shoulder)),
        ("forearm", "upper_arm", tuple(elbow)),
        ("hand", "forearm", tuple(wrist)),
        ("thigh", "hips", hip),
        ("shin", "thigh", knee),
        ("foot", "shin", ankle),
    ]

    middle = [
        _Primitive("torso", (0.0, 91.0, 0.0), radii=(16.0, 10.0, 10.0)),  # pelvis
        _Primitive("torso", (0.0, 105.0, 0.0), radii=(13.5, 12.0, 8.5)),  # abdomen
        _Primitive("torso", (0.0, 123.0, 0.0), radii=(19.0, 14.0, 10.0)),  # chest
        _Primitive("torso", (0.0, 133.0, 0.0), (0.0, 150.0, 0.5), 5.0, 4.6),  # neck
        _Primitive("torso", (0.0, 159.0, 1.0), radii=(9.5, 11.0, 10.5)),  # head
    ]
    limbs = [
        # the clavicle's capsule shapes the top of the shoulder; without clavicle bones it is the chest's
        _Primitive("arm" if clavicles else "torso", (3.0, 134.0, 0.0), tuple(shoulder), 5.5, 5.5),
        _Primitive("arm", tuple(shoulder), tuple(elbow), 5.2, 4.2),
        _Primitive("arm", tuple(elbow), tuple(wrist), 4.2, 3.2),
        _Primitive("arm", tuple(wrist + 1.0 * arm), tuple(wrist + 11.5 * arm), 3.4, 2.6),  # hand
        _Primitive("leg", hip, knee, thigh_r, 5.2),
        _Primitive("leg", knee, ankle, 5.0, 3.3),
        _Primitive("leg", (hip_x, 4.0, -3.0), (hip_x, 3.8, 17.0), 3.6, 3.2),  # foot, heel to toes
    ]
    chains = {
        "torso": [("hips", None), *[(f"spine{k}", (0.0, 1.0, 0.0)) for k in range(spine_links)],
                  ("neck", (0.0, 1.0, 0.0)), ("head", (0.0, 1.0, 0.0))],
        "arm": ([("clavicle", None)] if clavicles else []) + [("upper_arm", None), ("forearm", None), ("hand", None)],
        "leg": [("thigh", None), ("shin", None), ("foot", None)],
    }
    tips = {"hand": tuple(hand_tip), "foot": (hip_x, 3.8, 20.0), "head": (0.0, 170.0, 0.0)}
    return bones, left, middle, limbs, chains, tips


def humanoid_bone_names(naming: str = "mixamo", *, spine_links: int = 3, clavicles: bool = True) -> dict[str, str]:
    """The bone name of each naming-independent key of :func:`humanoid_character` in `naming`.

    Keys: ``hips``, ``spine0`` .. ``spine{spine_links - 1}``, ``neck``, ``head``,
    and ``clavicle``, ``upper_arm``, ``forearm``, ``hand``, ``thigh``, ``shin``,
    ``foot`` with ``_L`` (the figure's left, +X) and ``_R``.
    """
    if naming not in HUMANOID_NAMINGS:
        raise SettingsError(f"naming must be one of {', '.join(HUMANOID_NAMINGS)}; got {naming!r}")
    if spine_links not in (2, 3):
        raise SettingsError(f"spine_links must be 2 or 3, got {spine_links!r}")
    n = spine_links
    sided = ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot")
    if naming == "mixamo":
        mid = {"hips": "Hips", "neck": "Neck", "head": "Head"}
        mid.update({f"spine{k}": "Spine" + (str(k) if k else "") for k in range(n)})
        limb = dict(zip(sided, ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot")))
        names = {**mid, **{f"{k}_{s}": f"{side}{v}" for k, v in limb.items()
                           for s, side in (("L", "Left"), ("R", "Right"))}}
        names = {k: "mixamorig:" + v for k, v in names.items()}
    elif naming == "unreal":
        names = {"hips": "pelvis", "neck": "neck_01", "head": "head"}
        names.update({f"spine{k}": f"spine_{k + 1:02d}" for k in range(n)})
        limb = dict(zip(sided, ("clavicle", "upperarm", "lowerarm", "hand", "thigh", "calf", "foot")))
        names.update({f"{k}_{s}": f"{v}_{s.lower()}" for k, v in limb.items() for s in "LR"})
    elif naming == "rigify":  # the Blender human metarig: the spine, neck and head are spine.00N
        names = {"hips": "spine", "neck": f"spine.{n + 1:03d}", "head": f"spine.{n + 2:03d}"}
        names.update({f"spine{k}": f"spine.{k + 1:03d}" for k in range(n)})
        limb = dict(zip(sided, ("shoulder", "upper_arm", "forearm", "hand", "thigh", "shin", "foot")))
        names.update({f"{k}_{s}": f"{v}.{s}" for k, v in limb.items() for s in "LR"})
    elif naming == "cc":
        spines = ("Waist", "Spine01", "Spine02")[3 - n:]
        names = {"hips": "CC_Base_Hip", "neck": "CC_Base_NeckTwist01", "head": "CC_Base_Head"}
        names.update({f"spine{k}": f"CC_Base_{spines[k]}" for k in range(n)})
        limb = dict(zip(sided, ("Clavicle", "Upperarm", "Forearm", "Hand", "Thigh", "Calf", "Foot")))
        names.update({f"{k}_{s}": f"CC_Base_{s}_{v}" for k, v in limb.items() for s in "LR"})
    else:  # plain: joints named by the joint at their start (SMPL's style)
        names = {"hips": "pelvis", "neck": "neck", "head": "head"}
        names.update({f"spine{k}": f"spine{k + 1}" for k in range(n)})
        limb = dict(zip(sided, ("collar", "shoulder", "elbow", "wrist", "hip", "knee", "ankle")))
        names.update({f"{k}_{s}": f"{side}_{v}" for k, v in limb.items()
                      for s, side in (("L", "left"), ("R", "right"))})
    if not clavicles:
        names = {k: v for k, v in names.items() if not k.startswith("clavicle")}
    return names


def humanoid_character(
    *,
    naming: str = "mixamo",
    pose: str = "T",
    thighs_touch: bool = True,
    spine_links: int = 3,
    clavicles: bool = True,
    height: float = _BASE_HEIGHT,
    unit: str = "mm",
    voxel: float | None = None,
    blend: float = 0.2,
    crease: float | None = None,
) -> Character:
    """A rigged humanoid in the rest pose, mirror symmetric through x = 0.

    Parameters
    ----------
    naming : {'mixamo', 'unreal', 'rigify', 'cc', 'plain'}
        Bone names (:func:`humanoid_bone_names`).
    pose : {'T', 'A'}
        Arms out, or 45 degrees down; in both the elbows are bent 0.8 mm
        backwards and the knees 0.8 mm forwards (at 170 mm), so that the rest
        pose shows which way they bend.
    thighs_touch : bool
        The thighs' surfaces overlap a little below the crotch (by up to about
        1 mm on each side of x = 0 at 170 mm), as real characters' do; if
        False they stand at least 5 mm apart.
    spine_links : {2, 3}
        Links between the hips and the neck.
    clavicles : bool
        Clavicle bones between the chest and the upper arms.
    height : float
        Height of the figure (head top; the soles stand on y = 0), in mm.
    unit : {'mm', 'm'}
        Unit of the coordinates written.
    voxel : float or None
        Marching cubes step in mm (default ``height / 170``, at most
        ``8 height / 170``).
    blend : float
        Width of the weight blend across each joint's plane, as a fraction of
        the mean length of its two links, in [0, 1).
    crease : float or None
        Width in mm of the weight blend across the crease where a limb meets
        the body (default ``2 height / 170``).

    Returns
    -------
    Character
        Bones in tree order (the hips first); left bones (+X) precede their
        right mirror images.
    """
    from skimage.measure import marching_cubes  # heavy import kept local

    if pose not in ("T", "A"):
        raise SettingsError(f"pose must be 'T' or 'A', got {pose!r}")
    if unit not in ("mm", "m"):
        raise SettingsError(f"unit must be 'mm' or 'm', got {unit!r}")
    spine_links = at_least(spine_links, 2, "spine_links")
    names = humanoid_bone_names(naming, spine_links=spine_links, clavicles=bool(clavicles))
    height = positive(height, "height")
    blend = check_blend(blend)
    s = height / _BASE_HEIGHT
    voxel = positive(voxel if voxel is not None else s, "voxel") / s  # in base-height mm
    if voxel > 8.0:  # coarser steps lose the forearms and hands (radius 2.6 to 4.2 mm at 170 mm)
        raise SettingsError(f"voxel must be at most {8.0 * s:g} mm for a figure {height:g} mm tall, got {voxel * s:g}")
    crease = positive(crease if crease is not None else 2.0 * s, "crease") / s

    bones, left, middle, limbs, chains, tips = _layout(pose, bool(thighs_touch), spine_links, bool(clavicles))
    prims = list(middle)
    for p in limbs:  # a limb's primitive and its mirror image, in the limb's region of each side
        left_region, right_region = (p.region, p.region) if p.region == "torso" else (f"{p.region}_L",
                                                                                     f"{p.region}_R")
        prims += [_Primitive(left_region, p.a, p.b, p.ra, p.rb, p.radii), p.mirrored(right_region)]

    # --- the surface: marching cubes on x >= 0 (x = 0 a grid plane), closed by its mirror image
    lo = np.array([0.0, -3.0 * voxel, -25.0])
    hi = np.array([100.0, _BASE_HEIGHT + 3.0 * voxel, 30.0])
    counts = np.ceil((hi - lo) / voxel).astype(np.int64) + 1
    if int(np.prod(counts)) > 40_000_000:
        raise SettingsError(f"voxel {voxel * s:g} mm is too small for this figure ({int(np.prod(counts))} samples)")
    axes = [lo[i] + voxel * np.arange(counts[i]) for i in range(3)]
    field = np.full(tuple(counts), np.inf)
    for x_index in range(counts[0]):  # slab by slab to bound memory
        gy, gz = np.meshgrid(axes[1], axes[2], indexing="ij")
        p = np.stack([np.full_like(gy, axes[0][x_index]), gy, gz], axis=-1)
        d = prims[0].distance(p)
        for prim in prims[1:]:
            d = _smooth_min(d, prim.distance(p), 2.0)  # 2 mm fillets at the base height
        field[x_index] = d
    field[field == 0.0] = 1e-9  # no vertex exactly on a grid point: none falls on x = 0 off the seam
    verts, faces, _, _ = marching_cubes(field, 0.0, spacing=(voxel, voxel, voxel))
    half = verts.astype(np.float64) + lo
    seam = half[:, 0] == 0.0
    index = np.arange(len(half))
    mirror_index = np.where(seam, index, len(half) + np.cumsum(~seam) - 1)
    vertices = np.concatenate([half, half[~seam] * [-1.0, 1.0, 1.0]])
    faces = faces.astype(np.int64)
    faces = np.concatenate([faces, mirror_index[faces][:, ::-1]])
    faces = orient_outward(vertices, faces)

    # --- weights: the half's, mirrored with left and right bones swapped
    keys = [b[0] for b in bones] + [f"{k}_{side}" for side in "LR" for k, _, _ in left]
    parent_key = {b[0]: b[1] for b in bones}
    origin = {b[0]: np.array(b[2]) for b in bones}
    for side, sx in (("L", 1.0), ("R", -1.0)):
        for k, par, o in left:
            parent_key[f"{k}_{side}"] = par if par not in {k2 for k2, _, _ in left} else f"{par}_{side}"
            origin[f"{k}_{side}"] = np.array(o) * [sx, 1.0, 1.0]
    tips.update({f"{k}_{side}": np.array(tips[k]) * [sx, 1.0, 1.0]
                 for k in ("hand", "foot") for side, sx in (("L", 1.0), ("R", -1.0))})
    order = _tree_order(keys, parent_key)
    column = {k: i for i, k in enumerate(order)}
    w_half = _weights(half, prims, chains, origin, tips, column, blend, crease)
    swap = np.array([column[_other_side(k)] for k in order])
    w_half[seam] = 0.5 * (w_half[seam] + w_half[seam][:, swap])
    weights = np.concatenate([w_half, w_half[~seam][:, swap]])

    scale = s * (1e-3 if unit == "m" else 1.0)
    return Character(
        vertices=vertices * scale,
        faces=faces,
        weights=weights,
        joint_names=[names[k] for k in order],
        joint_parent=np.array([-1 if parent_key[k] is None else column[parent_key[k]] for k in order],
                              dtype=np.int64),
        joint_origins=np.array([origin[k] for k in order]) * scale,
    )


def _other_side(key: str) -> str:
    if key.endswith("_L"):
        return key[:-2] + "_R"
    if key.endswith("_R"):
        return key[:-2] + "_L"
    return key


def _tree_order(keys: list[str], parent: dict[str, str | None]) -> list[str]:
    """`keys` with every parent before its children, in the given order otherwise."""
    out: list[str] = []
    placed: set[str] = set()
    while len(out) < len(keys):
        for k in keys:
            if k not in placed and (parent[k] is None or parent[k] in placed):
                out.append(k)
                placed.add(k)
    return out


def _weights(p: np.ndarray, prims: list[_Primitive], chains: dict, origin: dict, tips: dict,
             column: dict[str, int], blend: float, crease: float) -> np.ndarray:
    """LBS weights of points `p` (base-height mm): region blend at creases, chain blend at joint planes."""
    regions = sorted({q.region for q in prims})
    dist = np.stack([np.min(np.stack([q.distance(p) for q in prims if q.region == r]), axis=0)
                     for r in regions], axis=1)  # (V, regions)
    rho = np.empty_like(dist)
    for i in range(len(regions)):
        others = np.min(np.delete(dist, i, axis=1), axis=1)
        rho[:, i] = np.clip(0.5 - (dist[:, i] - others) / crease, 0.0, 1.0)
    rho /= rho.sum(axis=1, keepdims=True)

    weights = np.zeros((len(p), len(column)))
    for i, region in enumerate(regions):
        if not rho[:, i].any():
            continue
        kind, _, side = region.partition("_")
        chain = [k if not side else f"{k}_{side}" for k, _ in chains[kind]]
        ends = [origin[k] for k in chain[1:]] + [np.asarray(tips[chain[-1]] if chain[-1] in tips else
                                                            origin[chain[-1]], dtype=np.float64)]
        starts = [origin[k] for k in chain]
        t_prev = np.ones(len(p))
        link = np.zeros((len(p), len(chain)))
        for j in range(1, len(chain)):
            fixed = chains[kind][j][1]
            u0 = starts[j] - starts[j - 1]
            u1 = ends[j] - starts[j]
            normal = np.asarray(fixed, dtype=np.float64) if fixed is not None else (
                u0 / np.linalg.norm(u0) + u1 / np.linalg.norm(u1))
            normal = normal / np.linalg.norm(normal)
            width = blend * (float(np.linalg.norm(u0)) + float(np.linalg.norm(u1))) / 2
            sd = (p - starts[j]) @ normal
            t = np.clip(sd / width + 0.5, 0.0, 1.0) if width > 0 else (sd >= 0).astype(np.float64)
            t = np.minimum(t, t_prev)  # past a later plane only if past the earlier ones
            link[:, j - 1] += t_prev - t
            t_prev = t
        link[:, -1] += t_prev
        for j, k in enumerate(chain):
            weights[:, column[k]] += rho[:, i] * link[:, j]
    return weights


def skinned_humanoid(path: str | os.PathLike, *, seed: int | None = None, **options: Any) -> Path:
    """Write :func:`humanoid_character` as glTF.

    `options` are the keywords of :func:`humanoid_character` (``naming``,
    ``pose``, ``thighs_touch``, ``spine_links``, ``clavicles``, ``height``,
    ``unit``, ``voxel``, ``blend``, ``crease``) and of
    :func:`~sdfjoint.synthetic.writer.write_character`, whose `seed` this is:
    by default ``None``, so that the bones' rest transforms are translations,
    mirror images left and right, and the vertices keep their order.
    """
    return write_generated(path, humanoid_character, seed=seed, options=options)
