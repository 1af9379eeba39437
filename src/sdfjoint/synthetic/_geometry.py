"""Closed, outward-oriented surfaces the characters are built of: boxes, capsules, spheres, surfaces of revolution."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["box", "capped_cylinder", "grid_box", "icosphere", "orient_outward", "revolve", "rotation", "uv_sphere"]


def orient_outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Flip all faces if the closed surface encloses negative signed volume."""
    tri = vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    return faces if volume > 0 else faces[:, ::-1].copy()


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def box(centre: np.ndarray, half: Any) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned closed box with half-extents `half` (scalar or (3,)), outward oriented."""
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads], dtype=np.int64)
    vertices = centre + half * corners
    return vertices, orient_outward(vertices - centre, faces)


def _weld(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than 1e-9 of the piece's size (a closed, welded piece)."""
    size = float(np.ptp(vertices, axis=0).max())
    key = np.round(vertices / (1e-9 * size)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    return vertices[first], faces[keep]


def grid_box(centre: Any, half: Any, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box tessellated into squares of about `edge` per face."""
    centre = np.asarray(centre, dtype=np.float64)
    half = np.asarray(half, dtype=np.float64) * np.ones(3)
    verts, faces = [], []
    n_v = 0
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        nu = max(1, int(math.ceil(2 * half[u] / edge)))
        nw = max(1, int(math.ceil(2 * half[w] / edge)))
        gu, gw = np.meshgrid(np.linspace(-1, 1, nu + 1), np.linspace(-1, 1, nw + 1), indexing="ij")
        for side in (-1.0, 1.0):
            p = np.zeros(((nu + 1) * (nw + 1), 3))
            p[:, axis] = side
            p[:, u], p[:, w] = gu.reshape(-1), gw.reshape(-1)
            i, k = np.meshgrid(np.arange(nu), np.arange(nw), indexing="ij")
            a = (i * (nw + 1) + k).reshape(-1)
            b, c, d = a + (nw + 1), a + (nw + 2), a + 1
            quad = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
            if side < 0:
                quad = quad[:, ::-1]
            verts.append(centre + half * p)
            faces.append(quad + n_v)
            n_v += len(p)
    v, f = _weld(np.concatenate(verts), np.concatenate(faces))
    return v, orient_outward(v - centre, f)


def _frame_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +Y to the unit vector `direction`."""
    y = np.array([0.0, 1.0, 0.0])
    d = direction / np.linalg.norm(direction)
    axis = np.cross(y, d)
    s, c = float(np.linalg.norm(axis)), float(y @ d)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return rotation(axis, math.atan2(s, c))


def capped_cylinder(p0: Any, p1: Any, radius: float, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder from `p0` to `p1`, flat caps, facets of about `edge`."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    segments = max(8, int(math.ceil(2 * math.pi * radius / edge)))
    rings = max(1, int(math.ceil(length / edge)))
    caps = max(1, int(math.ceil(radius / edge)))
    # profile (radius, height) from the bottom centre round to the top centre
    prof_r = np.concatenate([np.linspace(0, radius, caps + 1)[1:], np.full(rings - 1, radius),
                             np.linspace(radius, 0, caps + 1)[:-1]])
    prof_y = np.concatenate([np.zeros(caps), np.linspace(0, length, rings + 1)[1:-1], np.full(caps, length)])
    return revolve(prof_r, prof_y, segments, p0, _frame_to(p1 - p0), length)


def uv_sphere(centre: Any, radius: float, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere, facets of about `edge`."""
    centre = np.asarray(centre, dtype=np.float64)
    segments = max(8, int(math.ceil(2 * math.pi * radius / edge)))
    stacks = max(4, segments // 2)
    phi = np.pi * np.arange(1, stacks) / stacks
    return revolve(radius * np.sin(phi), radius * (1 - np.cos(phi)), segments, centre - [0, radius, 0],
                   np.eye(3), 2 * radius)


def revolve(prof_r: np.ndarray, prof_y: np.ndarray, segments: int, base: np.ndarray, rot: np.ndarray,
            top: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution of a profile about local +Y, closed by the two poles (0, 0) and (0, top)."""
    theta = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(theta), np.zeros(segments), -np.sin(theta)], axis=1)
    rows = len(prof_r)
    side = prof_r[:, None, None] * ring[None]
    side[:, :, 1] = prof_y[:, None]
    local = np.concatenate([side.reshape(-1, 3), [[0.0, 0.0, 0.0], [0.0, top, 0.0]]])
    bottom, tip = rows * segments, rows * segments + 1
    r, s = np.meshgrid(np.arange(rows - 1), np.arange(segments), indexing="ij")
    a = r * segments + s
    b = r * segments + (s + 1) % segments
    c, d = b + segments, a + segments
    quads = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], axis=2).reshape(-1, 3)
    s1 = np.arange(segments)
    s2 = (s1 + 1) % segments
    last = (rows - 1) * segments
    faces = np.concatenate([quads, np.stack([np.full(segments, bottom), s2, s1], axis=1),
                            np.stack([np.full(segments, tip), last + s1, last + s2], axis=1)]).astype(np.int64)
    faces = orient_outward(local - [0.0, top / 2, 0.0], faces)
    return base + local @ rot.T, faces


def icosphere(centre, radius: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented icosphere (trimesh's) at ``centre``."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=float(radius))
    return np.asarray(ico.vertices) + np.asarray(centre, dtype=np.float64), np.asarray(ico.faces, dtype=np.int64)
