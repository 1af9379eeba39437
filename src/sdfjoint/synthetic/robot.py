"""A robot of 33 overlapping closed rigid pieces over 18 bones, and the area of a union of pieces.

The robot stands for characters made of separate, interpenetrating parts
bound rigidly to their bones: the fabrication mesh is their union (§3.1).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ._base import Character, positive
from ._geometry import capped_cylinder, grid_box, uv_sphere
from .writer import write_generated

__all__ = ["ROBOT_BONES", "outer_area", "robot_character", "robot_pieces", "skinned_robot"]


def _mirrored(chain: tuple[str, ...], root: str, origins: tuple[tuple[float, float, float], ...]
              ) -> tuple[tuple[str, str, tuple[float, float, float]], ...]:
    """A chain of bones under `root` on the left (+x) side, then its mirror image on the right."""
    bones = []
    for side, sx in (("L", 1.0), ("R", -1.0)):
        parent = root
        for name, (x, y, z) in zip(chain, origins):
            bones.append((f"{name}.{side}", parent, (sx * x, y, z)))
            parent = f"{name}.{side}"
    return tuple(bones)


#: Bones of :func:`robot_character`: ``(name, parent, origin)`` in glTF units,
#: Y up, the figure in a T pose facing +Z, 162.5 units tall.
ROBOT_BONES: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("hips", None, (0.0, 74.0, 0.0)),
    ("torso", "hips", (0.0, 80.0, 0.0)),
    ("neck", "torso", (0.0, 120.0, 0.0)),
    ("head", "neck", (0.0, 126.0, 0.0)),
    *_mirrored(("antenna",), "head", ((8.0, 148.0, 0.0),)),
    *_mirrored(("upper_arm", "lower_arm", "hand"), "torso", ((23.0, 114.0, 0.0), (48.0, 114.0, 0.0), (72.0, 114.0, 0.0))),
    *_mirrored(("upper_leg", "lower_leg", "foot"), "hips", ((14.0, 72.0, 0.0), (14.0, 42.0, 0.0), (14.0, 8.0, 0.0))),
)


def robot_pieces(edge: float = 1.5) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """The closed pieces of :func:`robot_character`: ``(piece, bone, vertices, faces)``.

    33 boxes, cylinders and spheres over the 18 bones of :data:`ROBOT_BONES`.
    Pieces of neighbouring bones interpenetrate (a shoulder ball sunk into the
    torso, a thigh into the pelvis, a neck into torso and head, ...); some are
    wholly inside another (a core ball in the torso, a battery in the pelvis);
    a chest plate sits flush on the torso's front face, and the eyes are half
    sunk into the head. `edge` is the target facet size (glTF units).
    """
    e = positive(edge, "edge")
    box = lambda c, h: grid_box(c, h, e)  # noqa: E731
    cyl = lambda a, b, r: capped_cylinder(a, b, r, e)  # noqa: E731
    ball = lambda c, r: uv_sphere(c, r, e)  # noqa: E731
    out = [
        ("pelvis", "hips", *box((0, 74, 0), (22, 8, 12))),
        ("battery", "hips", *box((0, 74, 0), (10, 4, 6))),
        ("torso", "torso", *box((0, 100, 0), (20, 20, 11))),
        ("chest_plate", "torso", *box((0, 104, 13), (12, 10, 2))),
        ("core", "torso", *ball((0, 100, 0), 8)),
        ("neck", "neck", *cyl((0, 116, 0), (0, 128, 0), 5)),
        ("head", "head", *box((0, 137, 0), (13, 11, 11))),
    ]
    for sx, side in ((1.0, "L"), (-1.0, "R")):
        out += [
            (f"eye.{side}", "head", *ball((5 * sx, 139, 11), 3.5)),
            (f"antenna_rod.{side}", f"antenna.{side}", *cyl((8 * sx, 144, 0), (10 * sx, 160, 0), 1.2)),
            (f"antenna_tip.{side}", f"antenna.{side}", *ball((10 * sx, 160, 0), 2.5)),
            (f"shoulder.{side}", f"upper_arm.{side}", *ball((23 * sx, 114, 0), 7)),
            (f"upper_arm.{side}", f"upper_arm.{side}", *cyl((23 * sx, 114, 0), (48 * sx, 114, 0), 5)),
            (f"elbow.{side}", f"lower_arm.{side}", *ball((48 * sx, 114, 0), 6)),
            (f"forearm.{side}", f"lower_arm.{side}", *cyl((49 * sx, 114, 0), (75 * sx, 114, 0), 4.5)),
            (f"hand.{side}", f"hand.{side}", *box((78 * sx, 114, 0), (6, 5, 3))),
            (f"thumb.{side}", f"hand.{side}", *box((76 * sx, 114, 4.5), (2, 2, 2.5))),
            (f"thigh.{side}", f"upper_leg.{side}", *cyl((14 * sx, 40, 0), (14 * sx, 76, 0), 7)),
            (f"knee.{side}", f"lower_leg.{side}", *ball((14 * sx, 42, 0), 7)),
            (f"shin.{side}", f"lower_leg.{side}", *cyl((14 * sx, 6, 0), (14 * sx, 39, 0), 5.5)),
            (f"foot.{side}", f"foot.{side}", *box((14 * sx, 4, 4), (7, 4, 12))),
        ]
    return out


def robot_character(*, edge: float = 1.5) -> Character:
    """A robot of 33 overlapping closed rigid pieces over 18 bones (:func:`robot_pieces`).

    Every vertex has weight 1 on its piece's bone (a rigid binding), as in
    robot models made of separate parts; the pieces are separate connected
    components of one mesh and overlap instead of sharing edges, so the
    fabrication mesh is their union (§3.1) and the links meet where pieces of
    different bones interpenetrate.
    """
    names = [b[0] for b in ROBOT_BONES]
    index = {n: i for i, n in enumerate(names)}
    verts, faces, bone = [], [], []
    n_v = 0
    for _, b, v, f in robot_pieces(edge):
        verts.append(v)
        faces.append(f + n_v)
        bone.append(np.full(len(v), index[b], dtype=np.int64))
        n_v += len(v)
    vertices = np.concatenate(verts)
    bone_of = np.concatenate(bone)
    weights = np.zeros((len(vertices), len(names)))
    weights[np.arange(len(vertices)), bone_of] = 1.0
    return Character(
        vertices=vertices,
        faces=np.concatenate(faces).astype(np.int64),
        weights=weights,
        joint_names=names,
        joint_parent=np.array([-1 if p is None else index[p] for _, p, _ in ROBOT_BONES], dtype=np.int64),
        joint_origins=np.array([o for _, _, o in ROBOT_BONES], dtype=np.float64),
    )


def outer_area(vertices: np.ndarray, faces: np.ndarray, pieces: np.ndarray | None = None, *,
               samples: int = 4) -> float:
    """Area of the surface of a union of closed pieces (its outer boundary).

    Each triangle's area counts in the fraction of its `samples` x `samples`
    sub-triangle centres that lie outside every other piece (winding number
    of the other pieces <= 1/2). `pieces` gives the piece of each triangle;
    by default the connected components of the mesh.
    """
    from ..mesh.winding import winding_numbers
    from ..rig.segment import mesh_pieces

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if pieces is None:
        pieces = mesh_pieces(f, len(v))[f[:, 0]]
    n = samples
    bary = np.array([((i + 1 / 3) / n, (j + 1 / 3) / n) for i in range(n) for j in range(n - i)]
                    + [((i + 2 / 3) / n, (j + 2 / 3) / n) for i in range(n) for j in range(n - i - 1)])
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = 0.0
    for p in np.unique(pieces):
        mine = pieces == p
        t = tri[mine]
        pts = (t[:, None, 0] + bary[None, :, 0, None] * (t[:, None, 1] - t[:, None, 0])
               + bary[None, :, 1, None] * (t[:, None, 2] - t[:, None, 0])).reshape(-1, 3)
        others = f[~mine]
        if len(others) == 0:
            total += float(area[mine].sum())
            continue
        free = (winding_numbers(v, others, pts) <= 0.5).reshape(len(t), -1).mean(axis=1)
        total += float((area[mine] * free).sum())
    return total


def skinned_robot(path: str | os.PathLike, *, seed: int | None = 0, **options: Any) -> Path:
    """Write :func:`robot_character` (33 rigid overlapping pieces, 18 bones) as glTF.

    `options` are the ``edge`` of :func:`robot_character` and the keywords of
    :func:`write_character`, whose `seed` this is (e.g. ``draco=True``
    compresses the mesh with KHR_draco_mesh_compression, needing DracoPy;
    ``rigid_under=`` adds an unskinned box parented to a bone).
    """
    return write_generated(path, robot_character, seed=seed, options=options)
