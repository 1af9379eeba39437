"""Procedural characters with an analytic segmentation: a cylinder chain, a star, a speckled chain (§3.1).

Each character has an analytic segmentation: a vertex's largest skinning
weight switches link exactly at planes through the link boundaries, with a
linear blend over a fraction ``blend`` of a link length around each boundary
(the smooth LBS weights of §3.1, eq. 1).  ``skinned_*`` write them as glTF
through :func:`~sdfjoint.synthetic.writer.write_character`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SettingsError
from ._base import Character, at_least, check_blend, positive
from ._geometry import icosphere, orient_outward, revolve
from .writer import write_generated

__all__ = [
    "cylinder_character",
    "skinned_cylinder",
    "skinned_speckled",
    "skinned_star",
    "speckled_character",
    "star_arm_directions",
    "star_character",
]


def _chain_weights(c: np.ndarray, boundaries: np.ndarray, blend: float) -> np.ndarray:
    """Weights over a chain of ``len(boundaries) + 1`` links for chain coordinate `c`.

    Link ``k`` owns ``boundaries[k-1] <= c < boundaries[k]`` (in link lengths);
    across each boundary the weight ramps linearly over a width ``blend``,
    reaching 1/2 exactly on the boundary.
    """
    if blend > 0:
        t = np.clip((c[:, None] - boundaries[None, :]) / blend + 0.5, 0.0, 1.0)
    else:
        t = (c[:, None] >= boundaries[None, :]).astype(np.float64)
    ones = np.ones((len(c), 1))
    zeros = np.zeros((len(c), 1))
    return np.concatenate([ones, t], axis=1) - np.concatenate([t, zeros], axis=1)


def cylinder_character(*, n_links: int = 3, radius: float = 5.0, length: float = 30.0, segments: int = 48,
                       rings_per_link: int = 8, blend: float = 0.15) -> Character:
    """A closed, capped cylinder along +Y (y = 0 .. `length`) with a chain of links.

    Link ``k`` spans ``k h <= y <= (k + 1) h`` with ``h = length / n_links``;
    joint ``k`` sits on the axis at ``y = k h`` (the root at the bottom).

    Parameters
    ----------
    n_links : int
        Number of links (joints) in the chain, at least 1.
    radius, length : float
        Cylinder size (any unit; the loader rescales).
    segments : int
        Vertices around each ring, at least 3.
    rings_per_link : int
        Rings of vertices per link along the axis (ring spacing ``h / rings_per_link``).
    blend : float
        Width of the linear weight blend around each boundary, as a fraction of `h`.

    Returns
    -------
    Character
        ``(n_links * rings_per_link + 1) * segments + 2`` vertices and
        ``2 * segments * (n_links * rings_per_link + 1)`` triangles.
    """
    n_links = at_least(n_links, 1, "n_links")
    segments = at_least(segments, 3, "segments")
    rings_per_link = at_least(rings_per_link, 1, "rings_per_link")
    radius, length = positive(radius, "radius"), positive(length, "length")
    blend = check_blend(blend)

    rows = n_links * rings_per_link + 1
    vertices, faces = revolve(np.full(rows, radius), np.linspace(0.0, length, rows), segments, np.zeros(3),
                              np.eye(3), length)

    h = length / n_links
    weights = _chain_weights(vertices[:, 1] / h, np.arange(1, n_links, dtype=np.float64), blend)
    origins = np.zeros((n_links, 3))
    origins[:, 1] = h * np.arange(n_links)
    return Character(
        vertices=vertices,
        faces=faces,
        weights=weights,
        joint_names=[f"link{k}" for k in range(n_links)],
        joint_parent=np.arange(n_links, dtype=np.int64) - 1,
        joint_origins=origins,
    )


def star_arm_directions(arms: int) -> np.ndarray:
    """Unit directions of the arms of :func:`star_character` in the glTF XY plane.

    Arm 0 points down (-Y); the others follow at equal angles.
    """
    angle = -np.pi / 2 + 2 * np.pi * np.arange(arms) / arms
    return np.stack([np.cos(angle), np.sin(angle), np.zeros(arms)], axis=1)


def star_character(*, arms: int = 3, links_per_arm: int = 2, hub_radius: float = 6.0, arm_radius: float = 3.0,
                   arm_length: float = 20.0, blend: float = 0.15, voxel: float | None = None) -> Character:
    """A hub (sphere) with `arms` capsule limbs in the glTF XY plane: a branching link tree.

    The root link is the hub, centred at the origin.  Arm ``i`` points along
    :func:`star_arm_directions` ``[i]``; it starts at distance `hub_radius` from
    the centre and is split into `links_per_arm` links of length
    ``arm_length / links_per_arm``.  A vertex belongs to the arm it lies
    furthest along; the hub/arm boundary is the plane at distance `hub_radius`
    along the arm, the others are planes at every link length after it.

    The surface is the zero level set of ``min(sphere, capsules)``, meshed by
    marching cubes at `voxel` (default ``arm_radius / 4``): closed, welded and
    oriented outward.

    Returns
    -------
    Character
        Joint 0 is the hub; joint ``1 + i * links_per_arm + k`` is link ``k`` of arm ``i``.
    """
    from skimage.measure import marching_cubes  # heavy import kept local

    arms = at_least(arms, 2, "arms")
    if arms > 8:
        raise SettingsError(f"arms must be at most 8, got {arms}")
    links_per_arm = at_least(links_per_arm, 1, "links_per_arm")
    hub_radius, arm_radius = positive(hub_radius, "hub_radius"), positive(arm_radius, "arm_radius")
    arm_length = positive(arm_length, "arm_length")
    if arm_radius >= hub_radius:
        raise SettingsError(f"arm_radius ({arm_radius}) must be smaller than hub_radius ({hub_radius})")
    blend = check_blend(blend)
    voxel = positive(voxel if voxel is not None else arm_radius / 4, "voxel")

    dirs = star_arm_directions(arms)
    reach = hub_radius + arm_length
    half = reach + arm_radius + 3 * voxel
    n = int(math.ceil(2 * half / voxel)) + 1
    if n**3 > 64_000_000:
        raise SettingsError(f"voxel {voxel} is too small for this star ({n}^3 samples)")
    axis = -half + voxel * np.arange(n)
    gx, gy, gz = np.meshgrid(axis, axis, axis, indexing="ij")
    p = np.stack([gx, gy, gz], axis=-1)
    field = np.linalg.norm(p, axis=-1) - hub_radius
    for d in dirs:
        t = np.clip(p @ d, 0.0, reach)
        field = np.minimum(field, np.linalg.norm(p - t[..., None] * d, axis=-1) - arm_radius)
    verts, faces, _, _ = marching_cubes(field, 0.0, spacing=(voxel, voxel, voxel))
    vertices = verts.astype(np.float64) - half
    faces = orient_outward(vertices, faces.astype(np.int64))

    seg = arm_length / links_per_arm
    along = vertices @ dirs.T  # (V, arms)
    arm = np.argmax(along, axis=1)
    c = (along[np.arange(len(vertices)), arm] - hub_radius) / seg
    chain = _chain_weights(c, np.arange(links_per_arm, dtype=np.float64), blend)  # hub + arm links
    n_joints = 1 + arms * links_per_arm
    weights = np.zeros((len(vertices), n_joints))
    weights[:, 0] = chain[:, 0]
    for k in range(links_per_arm):
        weights[np.arange(len(vertices)), 1 + arm * links_per_arm + k] = chain[:, 1 + k]

    names, parent, origins = ["hub"], [-1], [np.zeros(3)]
    for i in range(arms):
        for k in range(links_per_arm):
            names.append(f"arm{i}_{k}")
            parent.append(0 if k == 0 else len(names) - 2)
            origins.append(dirs[i] * (hub_radius + k * seg))
    return Character(
        vertices=vertices,
        faces=faces,
        weights=weights,
        joint_names=names,
        joint_parent=np.array(parent, dtype=np.int64),
        joint_origins=np.array(origins),
    )


def speckled_character(*, n_links: int = 3, radius: float = 5.0, length: float = 45.0,
                       specks: int = 200, speck_radius: float = 0.35, eye_gap: float = 0.25,
                       void_radius: float = 2.0, loose_radius: float = 2.5, seed: int = 0) -> Character:
    """A capped cylinder chain (:func:`cylinder_character`) with the extra pieces real characters carry.

    * a sealed cavity: an inward-facing sphere of `void_radius` inside the root
      link, at ``y = h / 2``;
    * two "eyes", spheres of radius 1 that float `eye_gap` off the top link's
      side (a gap below the clearance d: they belong to the figure);
    * `specks` tiny spheres of `speck_radius` (hair tips, lashes) scattered
      1 to 3 units off the side, some beside the joints' planes;
    * one loose sphere of `loose_radius`, 3 units off the middle link (big
      enough to print as a part of its own).

    Every extra piece is bound rigidly (weight 1) to the link it sits beside.
    The units are the loader's: written as is and carved at ``--height`` equal
    to `length`, they are millimetres.
    """
    specks = at_least(specks, 0, "specks")
    for name, v in (("speck_radius", speck_radius), ("eye_gap", eye_gap), ("void_radius", void_radius),
                    ("loose_radius", loose_radius)):
        positive(v, name)
    base = cylinder_character(n_links=n_links, radius=radius, length=length)
    h = length / n_links
    if not void_radius < min(radius, h / 2) - 0.5:
        raise SettingsError(f"void_radius must be below {min(radius, h / 2) - 0.5:g}, got {void_radius!r}")
    rng = np.random.default_rng(seed)
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    v, f = icosphere([0.0, h / 2, 0.0], void_radius, 3)
    pieces.append((v, f[:, ::-1].copy()))  # inward-facing: the wall of a cavity
    y_eye = length - h / 2
    for side in (-1.0, 1.0):
        ang = side * 0.35
        r = radius + eye_gap + 1.0
        pieces.append(icosphere([r * math.sin(ang), y_eye, r * math.cos(ang)], 1.0, 2))
    for k in range(specks):
        if k % 4 == 0 and n_links > 1:  # beside a joint's plane
            y = h * rng.integers(1, n_links) + rng.uniform(-1.0, 1.0)
        else:
            y = rng.uniform(1.0, length - 1.0)
        ang = rng.uniform(0.0, 2 * math.pi)
        r = radius + speck_radius + rng.uniform(1.0, 3.0)
        pieces.append(icosphere([r * math.cos(ang), y, r * math.sin(ang)], speck_radius, 0))
    mid = h * (n_links // 2) + h / 2
    pieces.append(icosphere([-(radius + 3.0 + loose_radius), mid, 0.0], loose_radius, 2))

    verts, faces, weights = [base.vertices], [base.faces], [base.weights]
    n = len(base.vertices)
    for pv, pf in pieces:
        link = int(np.clip(np.floor(pv[:, 1].mean() / h), 0, n_links - 1))
        w = np.zeros((len(pv), n_links))
        w[:, link] = 1.0
        verts.append(pv)
        faces.append(pf + n)
        weights.append(w)
        n += len(pv)
    return Character(vertices=np.concatenate(verts), faces=np.concatenate(faces),
                     weights=np.concatenate(weights), joint_names=base.joint_names,
                     joint_parent=base.joint_parent, joint_origins=base.joint_origins)


def skinned_cylinder(path: str | os.PathLike, *, seed: int | None = 0, **options: Any) -> Path:
    """Write :func:`cylinder_character` as a glTF file.

    The cylinder runs along glTF +Y from ``y = 0`` to ``y = length`` with
    ``n_links`` joints in a chain, the root at the bottom.  `options` are the
    keywords of :func:`cylinder_character` (``n_links``, ``radius``,
    ``length``, ``segments``, ``rings_per_link``, ``blend``) and of
    :func:`write_character` (``weights``, ``draco``, ``rigid_under``, ...),
    whose `seed` this is.
    """
    return write_generated(path, cylinder_character, seed=seed, options=options)


def skinned_star(path: str | os.PathLike, *, seed: int | None = 0, **options: Any) -> Path:
    """Write :func:`star_character` (a hub with ``arms`` limbs, branching links) as glTF.

    `options` are the keywords of :func:`star_character` (``arms``,
    ``links_per_arm``, ``hub_radius``, ``arm_radius``, ``arm_length``,
    ``blend``, ``voxel``) and of :func:`write_character`, whose `seed` this is.
    """
    return write_generated(path, star_character, seed=seed, options=options)


def skinned_speckled(path: str | os.PathLike, *, seed: int | None = 0, character_seed: int = 0,
                     **options: Any) -> Path:
    """Write :func:`speckled_character` as glTF.

    `character_seed` is the `seed` of :func:`speckled_character` (where the
    specks go), `seed` that of :func:`write_character`; `options` are the
    keywords of either.
    """
    return write_generated(path, speckled_character, seed=seed, options={**options, "seed": character_seed})
