"""Joint locations on kept transitions: centre c and r_max (§5.1).

For each kept transition (p, n) we cut the fabrication solid with the plane
through p with normal n, keep the connected piece of that cross-section that
the transition's points surround, and place the joint centre c at the point of
the piece with the largest inscribed sphere; r_max is the distance from c to the
surface (the sphere that bounds the socket, §5.2).

Without a scale axis this is the "largest inscribed sphere in the cross-section"
placement. Given a :class:`~sdfjoint.solid.scale_axis.ScaleAxis` (Miklos et al. 2010),
c is instead the scale-axis point closest to p among those within one lattice
step of the plane and within the transition's loop (distance from p at most the
loop radius), projected onto the plane, as §5.1 places it; r_max is still the
exact distance from c to the surface.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from .segment import Segmentation, Transition

if TYPE_CHECKING:
    from ..solid.scale_axis import ScaleAxis

log = logging.getLogger(__name__)


@dataclass
class JointLocation:
    """An oriented joint location (c, n) with its inscribed radius (mm).

    Attributes
    ----------
    transition : int
        Index into ``Segmentation.transitions``.
    center : (3,) ndarray
        Joint centre c, inside the body.
    normal : (3,) ndarray
        Orientation n (from parent link to child link).
    r_max : float
        Radius of the largest sphere centred at c inside the solid.
    section_radius : float
        Radius around c that covers the whole cross-section piece (the joint
        hull must cut through all of it).
    section_area : float
        Area of the cross-section piece (mm²).
    loop_radius : float
        Largest distance from c of the transition's points (they lie on the
        surface around the limb, so this bounds the limb's section).
    ok : bool
        False when no joint can be placed; ``reason`` says why.
    on_scale_axis : bool
        True when c was placed on the scale axis (``locate_joints(axis=...)``).
    offset : float
        How far (mm) the cut was moved from its transition into the child link
        (:func:`slide_into_child`); 0 on the transition.
    """

    transition: int
    center: np.ndarray
    normal: np.ndarray
    r_max: float = 0.0
    section_radius: float = 0.0
    section_area: float = 0.0
    loop_radius: float = 0.0
    ok: bool = True
    reason: str = ""
    on_scale_axis: bool = False
    offset: float = 0.0


NO_AXIS_POINT = "the transition plane meets no scale-axis point inside the body"


def exposed_faces(vertices: np.ndarray, faces: np.ndarray, grid) -> np.ndarray:
    """Faces that lie (at least partly) on the fabrication solid's surface (§3.1).

    Faces buried inside overlapping pieces are no surface of the fused solid:
    r_max, the distance from a joint centre to the surface, must ignore them.
    A face is kept when any of four points on it (centroid and three points
    towards its corners) has the grid's outside within half a voxel along its
    normal.
    """
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    cen = tri.mean(axis=1)
    pts = [cen] + [cen + (2.0 / 3.0) * (tri[:, i] - cen) for i in range(3)]
    off = 0.5 * grid.voxel
    keep = np.zeros(len(faces), dtype=bool)
    for p in pts:
        keep |= grid.sample(p + off * n) >= 0
        keep |= grid.sample(p - off * n) >= 0
    return faces[keep]


def plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v with (u, v, n) right-handed and orthonormal."""
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return u, v


def locate_joints(seg: Segmentation, grid, query, *, samples: int = 96,
                  axis: "ScaleAxis | None" = None) -> list[JointLocation]:
    """Joint location for each kept transition of ``seg``.

    Parameters
    ----------
    seg : Segmentation
    grid : SparseGrid
        Fabrication grid (negative inside); used for the inside test.
    query : MeshQuery
        Exact distance to the fabrication surface; used for r_max.
    samples : int, keyword-only
        Cross-section samples per side.
    axis : ScaleAxis, optional, keyword-only
        Place c on this scale axis (§5.1): the axis point closest to the
        transition centre p within one lattice step of the plane and within
        the loop radius of p, projected onto the plane. A transition whose
        plane meets no such point gets ``ok=False``. Without it, c is the
        centre of the largest inscribed sphere of the cross-section.
    """
    out = []
    for ti, t in enumerate(seg.transitions):
        if not t.kept:
            continue
        out.append(_locate_one(ti, t, grid, query, samples, axis))
    return out


def _locate_one(ti: int, t: Transition, grid, query, samples: int, axis=None) -> JointLocation:
    p, n = t.center, t.normal
    u, v = plane_basis(n)
    rel = t.points - p
    pa, pb = rel @ u, rel @ v
    radius = max(float(np.max(np.hypot(pa, pb))) * 1.5, 4 * grid.voxel)
    for _ in range(4):
        step = max(grid.voxel, 2 * radius / samples)
        m = int(np.ceil(radius / step))
        ax = np.arange(-m, m + 1) * step
        A, Bb = np.meshgrid(ax, ax, indexing="ij")
        P = p + A[..., None] * u + Bb[..., None] * v
        inside = grid.sample(P.reshape(-1, 3)).reshape(A.shape) < 0
        lab, nlab = ndimage.label(inside)
        if nlab == 0:
            return JointLocation(ti, p, n, ok=False,
                                 reason="the transition plane meets no inside point of the solid")
        # the piece that the transition points surround
        ia = np.clip(np.round(pa / step).astype(int) + m, 0, 2 * m)
        ib = np.clip(np.round(pb / step).astype(int) + m, 0, 2 * m)
        near = ndimage.grey_dilation(lab, size=(5, 5))
        votes = np.bincount(near[ia, ib], minlength=nlab + 1)
        votes[0] = 0
        if votes.max() == 0:
            d2 = np.where(lab > 0, A * A + Bb * Bb, np.inf)
            best = int(lab.flat[int(np.argmin(d2))])
        else:
            best = int(np.argmax(votes))
        piece = lab == best
        border = piece[0, :].any() or piece[-1, :].any() or piece[:, 0].any() or piece[:, -1].any()
        if not border:
            break
        radius *= 2.0
    # c stays within the transition's loop: the plane may run on into a larger
    # body (a leg's plane through the chest) whose inscribed sphere is not this joint's
    loop = float(np.max(np.hypot(pa, pb)))
    if axis is not None:
        return _on_axis(ti, t, grid, query, axis, P, piece, step, loop)
    within = piece & ((A - pa.mean()) ** 2 + (Bb - pb.mean()) ** 2 <= loop * loop)
    if not within.any():
        within = piece
    cand = P[within]
    dist = query.distance(cand)
    k = int(np.argmax(dist))
    c = cand[k]
    # refine c around the best sample on a finer in-plane lattice
    fine = np.linspace(-step, step, 9)
    FA, FB = np.meshgrid(fine, fine, indexing="ij")
    Q = c + FA.reshape(-1, 1) * u + FB.reshape(-1, 1) * v
    qi = grid.sample(Q) < 0
    if qi.any():
        dq = np.where(qi, query.distance(Q), -np.inf)
        if dq.max() > dist[k]:
            c = Q[int(np.argmax(dq))]
    r_max = float(query.distance(c[None])[0])
    spread = np.linalg.norm(cand - c, axis=1).max()
    loop_c = float(np.max(np.linalg.norm(t.points - c, axis=1)))
    loc = JointLocation(ti, c, n, r_max=r_max, section_radius=float(spread + 1.5 * step + grid.voxel),
                        section_area=float(piece.sum() * step * step), loop_radius=loop_c)
    log.debug("joint at %s r_max %.3f section radius %.3f", c, r_max, loc.section_radius)
    return loc


def _on_axis(ti: int, t: Transition, grid, query, axis, P, piece, step: float, loop: float) -> JointLocation:
    """Joint centre on the scale axis: the axis point closest to p on the plane (§5.1)."""
    from ..solid.scale_axis import axis_point_on_plane

    p, n = t.center, t.normal
    nn = n / np.linalg.norm(n)
    tol = float(axis.step) if axis.step > 0 else float(grid.voxel)
    k = axis_point_on_plane(axis, p, nn, tol=tol, max_distance=loop)
    if k is None:
        return JointLocation(ti, p, n, ok=False, reason=NO_AXIS_POINT, on_scale_axis=True)
    x = np.asarray(axis.points[k], dtype=np.float64)
    c = x - float((x - p) @ nn) * nn
    if not grid.sample(c[None])[0] < 0:
        c = x  # the projection left a sliver of the body: keep the axis point itself
    # the axis is sampled on a lattice: within one lattice step on the plane, move c to
    # where the inscribed sphere is largest (the medial point the sample stands for)
    u, v = plane_basis(nn)
    fine = np.linspace(-tol, tol, 9)
    FA, FB = np.meshgrid(fine, fine, indexing="ij")
    Q = c + FA.reshape(-1, 1) * u + FB.reshape(-1, 1) * v
    dq = np.where(grid.sample(Q) < 0, query.distance(Q), -np.inf)
    if dq.max() > float(query.distance(c[None])[0]):
        c = Q[int(np.argmax(dq))]
    r_max = float(query.distance(c[None])[0])
    cand = P[piece]
    spread = float(np.linalg.norm(cand - c, axis=1).max()) if len(cand) else 0.0
    loop_c = float(np.max(np.linalg.norm(t.points - c, axis=1)))
    loc = JointLocation(ti, c, n, r_max=r_max, section_radius=float(spread + 1.5 * step + grid.voxel),
                        section_area=float(piece.sum() * step * step), loop_radius=loop_c,
                        on_scale_axis=True)
    log.debug("joint on the scale axis at %s r_max %.3f section radius %.3f", c, r_max, loc.section_radius)
    return loc


def limb_direction(t: Transition, own: np.ndarray) -> np.ndarray:
    """The child link's direction from its transition: towards the centroid of ``own`` (its vertices).

    A low-poly limb's transition loop may lie far off square to the limb, so
    its normal n only stands in where that centroid does not lie ahead of the
    transition (a link that bends back on itself, or one with no vertices).
    """
    n = t.normal / np.linalg.norm(t.normal)
    if not len(own):
        return n
    w = own.mean(axis=0) - t.center
    norm = float(np.linalg.norm(w))
    if norm == 0.0 or float(w @ n) <= 0.0:
        return n
    return w / norm


#: a vertex is the child link's own for :func:`slide_into_child` when its weight there is at least this
OWN_WEIGHT = 0.5
#: rays from the limb's axis that find its outline in a moved cut's plane
OUTLINE_RAYS = 24


def _outline(grid, p: np.ndarray, w: np.ndarray, reach: float) -> np.ndarray:
    """Where rays from p in the plane ⊥ w first leave the solid (the limb's outline there), mm.

    Rays that run on past twice the median exit (into a wider body the plane
    still meets) are dropped. Empty when p is outside the solid.
    """
    if not grid.sample(p[None])[0] < 0:
        return np.zeros((0, 3))
    u, v = plane_basis(w)
    step = 0.5 * grid.voxel
    r = np.arange(1, int(np.ceil(reach / step)) + 1) * step
    ang = 2 * np.pi * np.arange(OUTLINE_RAYS) / OUTLINE_RAYS
    dirs = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v
    pts = p + dirs[:, None, :] * r[None, :, None]
    inside = grid.sample(pts.reshape(-1, 3)).reshape(pts.shape[:2]) < 0
    leaves = ~inside.all(axis=1)
    first = np.argmax(~inside, axis=1)
    exits = r[first[leaves]]
    if not len(exits):
        return np.zeros((0, 3))
    keep = exits <= 2.0 * np.median(exits)
    return p + dirs[leaves][keep] * exits[keep][:, None]


def slide_into_child(ti: int, t: Transition, distance: float, vertices: np.ndarray, weights: np.ndarray,
                     labels: np.ndarray, grid, query, *, axis: "ScaleAxis | None" = None,
                     samples: int = 96) -> JointLocation:
    """A joint location ``distance`` mm from transition ``t`` into its child link (§5.1, moved off p).

    Where a limb enters a wider body (a thigh into the pelvis, an arm into the
    chest) the plane through the transition runs on into that body, and no
    local cut through it separates the links. Further along the limb its
    cross-section stands alone: the cut is made there, across the limb's
    direction (:func:`limb_direction`, from the child's own vertices: its
    label, with weight at least ``OWN_WEIGHT``, so that a seam shared half and
    half with a neighbour, as where two thighs touch, is no one's). The limb's
    outline in that plane (:func:`_outline`) stands for the transition's loop;
    c is then found as for a transition (on the scale axis when ``axis`` is
    given) and ``offset`` records ``distance``.
    """
    own = vertices[(labels == t.child) & (weights[:, t.child] >= OWN_WEIGHT)]
    w = limb_direction(t, own)
    p = t.center + distance * w
    reach = 3.0 * float(np.max(np.linalg.norm(t.points - t.center, axis=1)))
    pts = _outline(grid, p, w, reach)
    if len(pts) < OUTLINE_RAYS // 2:
        return JointLocation(ti, p, w, ok=False, offset=distance,
                             reason=f"the child link has no cross-section {distance:.1f} mm from its transition")
    centre = pts.mean(axis=0)
    moved = Transition(t.parent, t.child, centre, w, t.eigenvalues, pts, True, "", t.ambiguous_order, t.source)
    loc = _locate_one(ti, moved, grid, query, samples, axis)
    loc.offset = float(distance)
    return loc
