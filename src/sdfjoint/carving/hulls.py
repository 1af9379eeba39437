"""Joint hulls as implicit CSG and carving them out of the fabrication grid (§5.3).

A ball-and-socket's *joint hull* H is the volume removed from the fabrication
solid F (regions as in :mod:`sdfjoint.joints.ball`, joint frame z along n):

* parent keeps  PK = {z <= h} \\ (S(c, r) ∪ O), the opening O = K(α + β) for a
  constant range β, Ω ⊕ α for an elliptical one (:mod:`sdfjoint.joints.ball`)
* child keeps   CK = S(c, r') ∪ (K(α) ⊖ d) ∪ T,  T = {z >= (h + d)/cos β + ρ tan β}
* zone          Z  = the piece of the body, between z = −(r + d) and z_top,
  that is connected to the transition's cross-section (found by labelling the
  inside of a stack of cross-sections in the joint frame, dilated by two
  samples): the cut goes through all of that piece and through nothing else,
  so a neighbouring limb inside the same slab is left whole; z_top is where T
  meets the piece's largest radius R
* hull          H  = Z \\ (PK ∪ CK)

With signed distances (negative inside) ``sdf_H = max(sdf_Z, −sdf_PK, −sdf_CK)``
and carving is ``F ← max(F, −sdf_H)``, evaluated in numba kernels on the bricks
that the hull's surface crosses; tiles wholly inside a hull become outside
tiles. Friction bumps (§5.3): ``H' = (H ∪ dimples) \\ bumps`` with bumps of radius
r_b on the positive part and dimples of radius r_b + d at the same centres cut
from the negative part (``_carve_kernels.bumps_sdf``; placement by the joint
type, e.g. :meth:`sdfjoint.joints.ball.BallSocket.bump_local`).

Joint-joint collisions (§5.4) are overlaps, inside the body, of the joints'
volumes (hull ∪ inscribed sphere S(c, r_max)) inflated by d/2, tested on the
grid's lattice.
"""

from __future__ import annotations

import hashlib
import logging
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from . import _kernels as _k
from . import _zone_kernels as _zk
from ..grid import _kernels as _gk
from ..grid.sparse import BRICK, SparseGrid
from ..joints import _row
from ..joints.frame import joint_frame
from ..joints.registry import KERNEL_SAMPLED, Joint
from ..rig.locate import JointLocation, plane_basis

log = logging.getLogger(__name__)


@dataclass
class Zone:
    """The piece of the body a joint cuts through, as a signed distance stack (joint frame).

    ``sdf[k, i, j]`` is the signed distance (mm, negative inside the zone) at
    local coordinates ``a = a0 + i*step``, ``b = b0 + j*step`` along u, v and
    ``z = z0 + k*dz`` along n, relative to the joint centre.
    """

    u: np.ndarray
    v: np.ndarray
    a0: float
    b0: float
    z0: float
    step: float
    dz: float
    sdf: np.ndarray
    radius: float
    z_lo: float
    z_top: float
    #: layers of the side-wall stack; a sampled hull's follow them in ``sdf`` (Joint.local_hull_sdf)
    layers: int = 0

    def __post_init__(self):
        if not self.layers:
            self.layers = int(self.sdf.shape[0])

    def lattice(self, n: np.ndarray) -> np.ndarray:
        """The side-wall stack's points relative to the joint centre, (K, M0, M1, 3) mm."""
        K, M0, M1 = self.layers, self.sdf.shape[1], self.sdf.shape[2]
        a = self.a0 + self.step * np.arange(M0)
        b = self.b0 + self.step * np.arange(M1)
        z = self.z0 + self.dz * np.arange(K)
        return (a[None, :, None, None] * self.u + b[None, None, :, None] * self.v
                + z[:, None, None, None] * np.asarray(n, dtype=np.float64))

    def with_sampled_hull(self, joint: Joint, a: np.ndarray, n: np.ndarray, f: np.ndarray) -> "Zone":
        """This zone with ``joint.local_hull_sdf`` sampled on its lattice as the layers after its own."""
        q = self.lattice(n)
        own = joint.local_hull_sdf(q @ f, q @ a, q @ n).reshape(q.shape[:3])
        sdf = np.ascontiguousarray(np.concatenate([self.sdf[:self.layers], own]), dtype=np.float64)
        return Zone(self.u, self.v, self.a0, self.b0, self.z0, self.step, self.dz, sdf, self.radius,
                    self.z_lo, self.z_top, self.layers)


class ZoneError(Exception):
    """The body around a joint cannot be cut locally (the reason is the message).

    ``too_wide``: the body reaches on beyond the zone within the joint's slab
    (a limb entering a wider body); a cut further along the limb may succeed.
    """

    def __init__(self, message: str, *, too_wide: bool = False):
        super().__init__(message)
        self.too_wide = too_wide


@dataclass
class JointHull:
    """A placed joint of any registered type: location, optimised parameters and its zone (mm, rad)."""

    location: JointLocation
    joint: Joint
    zone: Zone
    #: friction bump centres (k, 3) world; None: the joint's own, unchecked
    bumps: np.ndarray | None = None
    #: why bumps were left out (empty when none were)
    bumps_dropped: str = ""

    @classmethod
    def build(cls, grid: SparseGrid, location: JointLocation, joint: Joint) -> "JointHull":
        """Find the joint's zone on the fabrication grid; raises ZoneError when it cannot.

        Friction bumps (§5.3) whose dimple, the sphere of radius r_b + d, would
        come closer than one voxel to the body's surface are dropped, so no
        dimple breaks through the print's outer wall; ``bumps_dropped`` says so.
        """
        zone = build_zone(grid, location, joint)
        if joint.kernel == KERNEL_SAMPLED:
            a, n, f = joint_frame(location.normal, joint.frame_rotation)
            zone = zone.with_sampled_hull(joint, a, n, f)
        hull = cls(location, joint, zone)
        hull.bumps, hull.bumps_dropped = hull._checked_bumps(grid)
        return hull

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joint frame [a, n, f] (§5.2) of this joint."""
        return joint_frame(self.location.normal, self.joint.frame_rotation)

    @property
    def bump_radius(self) -> float:
        return float(self.joint.bump_radius or 0.0)

    def bump_centres(self) -> np.ndarray:
        """The friction bumps' centres (k, 3), world mm: checked ones after build()."""
        if self.bumps is not None:
            return self.bumps
        if self.bump_radius <= 0:
            return np.zeros((0, 3))
        a, n, f = self.frame()
        return np.asarray(self.joint.bump_centres(self.location.center, a, n, f), dtype=np.float64)

    def _checked_bumps(self, grid: SparseGrid) -> tuple[np.ndarray, str]:
        b = self.bump_centres()
        notes = [str(self.joint.extra["bumps_dropped"])] if self.joint.extra.get("bumps_dropped") else []
        if len(b) > _row.MAX_BUMPS:
            notes.append(f"{len(b) - _row.MAX_BUMPS} beyond the {_row.MAX_BUMPS} a joint can hold")
            b = b[:_row.MAX_BUMPS]
        if len(b):
            # the dimple grown by one voxel must lie inside the solid: every point of
            # that sphere (sampled closer than a voxel) inside the fabrication grid
            reach = self.bump_radius + self.joint.d + grid.voxel
            m = max(64, int(4 * math.pi * reach * reach / (0.5 * grid.voxel) ** 2))
            k = np.arange(m) + 0.5
            zc = 1 - 2 * k / m
            ph = math.pi * (1 + math.sqrt(5)) * k
            sph = np.stack([np.sqrt(1 - zc * zc) * np.cos(ph), np.sqrt(1 - zc * zc) * np.sin(ph), zc], 1)
            vals = grid.sample((b[:, None, :] + reach * sph[None]).reshape(-1, 3)).reshape(len(b), m)
            ok = (vals < 0).all(axis=1)
            if not ok.all():
                notes.append(f"{int((~ok).sum())} of {len(b)}: their dimples would break through the "
                             "body's surface")
                b = b[ok]
        msg = "; ".join(notes)
        if msg:
            log.info("joint at %s: friction bumps dropped (%s)", np.round(self.location.center, 2), msg)
        return b, msg

    def params(self) -> np.ndarray:
        """Parameter row for the numba kernels (layout in :mod:`sdfjoint.joints._row`).

        The shared fields (centre, frame, zone) are written here, the joint
        type's own by ``joint.fill_params``.
        """
        j, loc, zn = self.joint, self.location, self.zone
        a, n, f = joint_frame(loc.normal, j.frame_rotation)
        p = np.zeros(_row.NPARAM)
        p[_row.CX:_row.CZ + 1] = loc.center
        p[_row.NX:_row.NZ + 1] = n
        p[_row.AX:_row.AZ + 1] = a
        p[_row.FX:_row.FZ + 1] = f
        p[_row.D] = j.d
        p[_row.RCUT] = zn.radius
        p[_row.ZLO] = zn.z_lo
        p[_row.ZTOP] = zn.z_top
        p[_row.RMAX] = loc.r_max
        p[_row.UX:_row.UZ + 1] = zn.u
        p[_row.VX:_row.VZ + 1] = zn.v
        p[_row.A0], p[_row.B0], p[_row.Z0] = zn.a0, zn.b0, zn.z0
        p[_row.STEP], p[_row.DZ] = zn.step, zn.dz
        p[_row.ZK] = zn.layers
        p[_row.KERNEL] = j.kernel
        j.fill_params(p)
        b = self.bump_centres()
        if len(b) and self.bump_radius > 0:
            b = b[:_row.MAX_BUMPS]
            p[_row.NBUMP] = len(b)
            p[_row.RBUMP] = self.bump_radius
            p[_row.BUMP0:_row.BUMP0 + 3 * len(b)] = b.reshape(-1)
        return p

    def aabb(self, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """World bounding box of the joint volume (zone stack ∪ S(c, r_max) ∪ dimples)."""
        zn, loc = self.zone, self.location
        n = loc.normal / np.linalg.norm(loc.normal)
        M0, M1 = zn.sdf.shape[1:]
        corners = []
        for a in (zn.a0, zn.a0 + zn.step * (M0 - 1)):
            for b in (zn.b0, zn.b0 + zn.step * (M1 - 1)):
                for z in (zn.z_lo, zn.z_top):
                    corners.append(loc.center + a * zn.u + b * zn.v + z * n)
        corners = np.array(corners)
        lo = np.minimum(corners.min(axis=0), loc.center - loc.r_max)
        hi = np.maximum(corners.max(axis=0), loc.center + loc.r_max)
        b = self.bump_centres()
        if len(b):  # the dimples (radius r_b + d) may reach past r_max
            rd = self.bump_radius + self.joint.d
            lo = np.minimum(lo, b.min(axis=0) - rd)
            hi = np.maximum(hi, b.max(axis=0) + rd)
        return lo - margin, hi + margin

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance to the hull (removed volume), negative inside."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty(len(pts))
        _k.hull_sdf_points(self.params(), self.zone.sdf, pts, out)
        return out

    def volume_sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance to hull ∪ S(c, r_max), the volume the joint occupies."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty(len(pts))
        _k.joint_volume_sdf_points(self.params(), self.zone.sdf, pts, out)
        return out

    @property
    def normal(self) -> np.ndarray:
        n = self.location.normal
        return n / np.linalg.norm(n)

    def child_point(self) -> np.ndarray:
        """A point of the child part (the ball's centre, the hinge's pin)."""
        return self.joint.child_point(self.location.center, self.normal)

    def parent_point(self) -> np.ndarray:
        """A point of the parent part (inside the socket's wall)."""
        return self.joint.parent_point(self.location.center, self.normal, self.location.r_max)


#: The zone reaches at most this many times the transition loop's radius from c.
ZONE_LOOP_FACTOR = 1.5


def build_zone(grid: SparseGrid, loc: JointLocation, joint: Joint, *,
               samples: int = 128) -> Zone:
    """Label the body's piece around the joint between z_lo and z_top (module docstring).

    The piece is sought within ``ZONE_LOOP_FACTOR`` times the transition loop's
    radius of c (at least the cross-section's radius): a plane that runs on
    into the rest of the body (a shoulder's plane through the chest) must not
    cut it. When the body still reaches that far inside the joint's slab, the
    cut could not separate the links and :class:`ZoneError` says so.
    """
    n = loc.normal / np.linalg.norm(loc.normal)
    u, v = plane_basis(n)
    d = joint.d
    pad = grid.band + 0.5 * math.sqrt(3.0) * BRICK * grid.voxel + 2 * grid.voxel
    # the joint's own sideways extent from its axis (the ball's cavity + d, the hinge's slot)
    r_in = joint.zone_radius()
    reach = max(ZONE_LOOP_FACTOR * loc.loop_radius, r_in + d) + 2 * grid.voxel
    radius = min(reach, max(loc.section_radius, r_in + d))
    half = reach + pad
    step = max(grid.voxel, 2 * half / samples)
    m = int(math.ceil(half / step))
    ax = np.arange(-m, m + 1) * step
    rho = np.hypot(ax[:, None], ax[None, :])  # distance from the axis of lattice column (i, j)
    c = np.ascontiguousarray(loc.center, dtype=np.float64)
    for _ in range(3):
        z_lo = joint.zone_z_lo(radius + 2 * step) - grid.voxel
        z_top = joint.zone_z_top(radius + 2 * step) + grid.voxel
        K = max(2, int(math.ceil((z_top - z_lo) / step)) + 1)
        dz = (z_top - z_lo) / (K - 1)
        zs = z_lo + dz * np.arange(K)
        k0 = int(np.argmin(np.abs(zs)))
        key = _piece_key(grid, c, n, u, v, half, z_lo, z_top, step, m, reach)
        piece = _PIECES.get(key)
        if piece is None:
            # the 6-connected piece of {F < 0, rho <= reach} holding the centre (flood fill)
            piece = [*_zk.zone_piece(grid.index, grid.tile, grid.bricks, np.float32(grid.band), grid.origin,
                                     grid.voxel, c, n, u, v, zs, ax, rho, reach, reach - 1.5 * step, k0, m),
                     None]
            _remember(key, piece)
        else:
            _PIECES.move_to_end(key)
        comp, status, rho_top = piece[:3]
        if status == _zk.PIECE_CENTRE_OUTSIDE:
            raise ZoneError("the joint centre is not inside the solid")
        if status == _zk.PIECE_TOO_WIDE:
            raise ZoneError(f"the body reaches beyond {reach:.1f} mm of the joint centre within the "
                            "joint's slab, so a local cut cannot separate the links", too_wide=True)
        rho_max = float(rho_top) + step
        if rho_max <= radius + 2 * step:
            break
        radius = rho_max
    # grown by two lattice steps within each cross-section, then its exact signed distance
    if piece[3] is None:
        piece[3] = np.ascontiguousarray(_zk.signed_edt(_zk.dilate_in_plane(comp), (dz, step, step)),
                                        dtype=np.float64)
        _remember(key, piece)
    sd = piece[3]
    return Zone(u, v, float(ax[0]), float(ax[0]), float(z_lo), float(step), float(dz),
                np.ascontiguousarray(sd, dtype=np.float64), float(rho_max), float(z_lo), float(z_top))


#: the zone pieces found lately (build_zone), by the inputs and the grid values they read: a joint
#: re-optimised at a shrunk r_max (§5.4), or placed again, often asks for the same piece; at most
#: _PIECES_BYTES of them, the least recently used dropped first
_PIECES: "OrderedDict[bytes, list]" = OrderedDict()
_PIECES_BYTES = 256 * 2**20


def _piece_key(grid: SparseGrid, c, n, u, v, half: float, z_lo: float, z_top: float, step: float, m: int,
               reach: float) -> bytes:
    """A digest of what a zone piece depends on: the lattice, and every brick and tile its box holds."""
    h = hashlib.blake2b(digest_size=20)
    for x in (grid.voxel, grid.band, half, z_lo, z_top, step, float(m), reach):
        h.update(np.float64(x).tobytes())
    for arr in (grid.origin, c, n, u, v):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    corners = np.array([c + a * u + b * v + z * n for a in (-half, half) for b in (-half, half)
                        for z in (z_lo, z_top)])
    lo, hi = _brick_range(grid, corners.min(axis=0) - grid.voxel, corners.max(axis=0) + grid.voxel)
    box = tuple(slice(int(lo[i]), int(hi[i]) + 1) for i in range(3))
    idx = np.ascontiguousarray(grid.index[box])
    h.update(np.asarray(lo, dtype=np.int64).tobytes())
    h.update(np.asarray(idx.shape, dtype=np.int64).tobytes())
    h.update(idx.tobytes())
    h.update(np.ascontiguousarray(grid.tile[box]).tobytes())
    h.update(np.ascontiguousarray(grid.bricks[idx[idx >= 0]]).tobytes())
    return h.digest()


def _remember(key: bytes, piece: list) -> None:
    _PIECES[key] = piece
    _PIECES.move_to_end(key)
    size = lambda p: sum(a.nbytes for a in (p[0], p[3]) if a is not None)  # noqa: E731
    total = sum(size(p) for p in _PIECES.values())
    while total > _PIECES_BYTES and len(_PIECES) > 1:
        _, old = _PIECES.popitem(last=False)
        total -= size(old)


def _brick_range(grid: SparseGrid, lo: np.ndarray, hi: np.ndarray):
    a = np.floor((lo - grid.origin) / grid.voxel / BRICK).astype(np.int64)
    b = np.floor((hi - grid.origin) / grid.voxel / BRICK).astype(np.int64)
    nb = np.array(grid.index.shape)
    a = np.clip(a, 0, nb - 1)
    b = np.clip(b, 0, nb - 1)
    return a, b


@dataclass
class CarveUndo:
    """What :func:`carve_in_place` changed: enough to restore the grid, or to compare with it.

    ``coords`` are the bricks the hulls touched (brick coordinates); those that
    were bricks before (``existed``) had the values ``saved`` (in the order of
    ``coords[existed]``), the others were tiles; ``tile`` is the tile signs
    before the carve. Every other brick of the grid still holds the input's values.
    """

    coords: np.ndarray
    existed: np.ndarray
    saved: np.ndarray
    tile: np.ndarray

    def touched(self) -> np.ndarray:
        """The touched bricks as a mask over the brick lattice."""
        m = np.zeros(self.tile.shape, dtype=bool)
        m[self.coords[:, 0], self.coords[:, 1], self.coords[:, 2]] = True
        return m


def _hull_bricks(grid: SparseGrid, hull: JointHull) -> tuple[np.ndarray, np.ndarray]:
    """The hull's parameter row and the bricks its surface crosses or that lie inside it."""
    half_diag = 0.5 * math.sqrt(3.0) * BRICK * grid.voxel
    prm = hull.params()
    a, b = _brick_range(grid, *hull.aabb(margin=grid.band + grid.voxel))
    ii, jj, kk = np.meshgrid(*(np.arange(a[t], b[t] + 1) for t in range(3)), indexing="ij")
    bc = np.stack([ii.ravel(), jj.ravel(), kk.ravel()], axis=1)
    centres = grid.origin + grid.voxel * (bc * BRICK + 0.5 * (BRICK - 1))
    hv = np.empty(len(bc))
    _k.hull_sdf_points(prm, hull.zone.sdf, np.ascontiguousarray(centres), hv)
    slot = grid.index[bc[:, 0], bc[:, 1], bc[:, 2]]
    tile = grid.tile[bc[:, 0], bc[:, 1], bc[:, 2]]
    # bricks the hull's surface crosses or that lie inside it; outside tiles stay outside
    sel = (hv <= grid.band + half_diag) & ~((slot < 0) & (tile > 0))
    return prm, bc[sel]


def carve_in_place(grid: SparseGrid, hulls: list[JointHull]) -> CarveUndo:
    """Carve every hull out of ``grid`` itself: F ← max(F, −H) (§5.3); returns the undo record.

    The bricks that any hull's surface crosses, or that lie inside a hull, are
    saved, allocated once (from their tiles, in the grid's spare slots: no copy
    of the pool), every hull's kernel runs on its bricks, and bricks left
    uniform at ±band become tiles again.
    """
    work = [_hull_bricks(grid, h) for h in hulls]
    allc = (grid.unique_bricks(np.concatenate([w[1] for w in work])) if work
            else np.zeros((0, 3), dtype=np.int64))
    slot0 = grid.index[allc[:, 0], allc[:, 1], allc[:, 2]]
    existed = slot0 >= 0
    undo = CarveUndo(allc, existed, grid.bricks[slot0[existed]], grid.tile.copy())
    grid.activate(allc)
    for hull, (prm, wb) in zip(hulls, work):
        if not len(wb):
            continue
        slots = grid.index[wb[:, 0], wb[:, 1], wb[:, 2]].astype(np.int64)
        lo_world = grid.origin + grid.voxel * (wb * BRICK).astype(np.float64)
        _k.carve_bricks(grid.bricks, slots, np.ascontiguousarray(lo_world),
                        grid.voxel, np.float32(grid.band), prm, hull.zone.sdf)
    grid.compact()
    return undo


def uncarve(grid: SparseGrid, undo: CarveUndo) -> None:
    """Put back what :func:`carve_in_place` changed (the grid reads as before it)."""
    c = undo.coords
    if not len(c):
        return
    slots = grid.activate(c)
    grid.bricks[slots[undo.existed]] = undo.saved
    grid.tile[...] = undo.tile
    t = ~undo.existed
    grid.bricks[slots[t]] = (undo.tile[c[t, 0], c[t, 1], c[t, 2]].astype(np.float32)
                             * np.float32(grid.band))[:, None, None, None]
    grid.compact()


def carve(grid: SparseGrid, hulls: list[JointHull]) -> SparseGrid:
    """Carve every hull out of a copy of ``grid`` (:func:`carve_in_place` on the copy)."""
    out = grid.copy()
    carve_in_place(out, hulls)
    return out


def outside_input(carved: SparseGrid, undo: CarveUndo) -> float:
    """How far the carved surface sticks out of the input (mm; <= 0: not at all).

    :meth:`SparseGrid.max_of_at_surface` against the input as it was, but only
    around the bricks the carve touched: every other brick still holds the
    input's own values, so its crossings lie on the input's surface (F = 0).
    The input there is rebuilt from ``undo`` and the untouched neighbours.
    """
    if not len(undo.coords):
        return 0.0
    from scipy import ndimage as _nd

    touched = undo.touched()
    c = undo.coords
    ring1 = _nd.binary_dilation(touched, structure=np.ones((3, 3, 3), bool))
    ring2 = _nd.binary_dilation(ring1, structure=np.ones((3, 3, 3), bool))
    # the input on ring2: saved values where it was a brick, its tile where it was
    # one, the carved grid's (unchanged) values elsewhere
    before = SparseGrid(carved.voxel, carved.origin.copy(), carved.band,
                        np.full(carved.index.shape, -1, dtype=np.int32), undo.tile,
                        np.zeros((0, BRICK, BRICK, BRICK), np.float32), np.zeros((0, 3), np.int32))
    keep_c = np.argwhere(ring2 & ~touched & (carved.index >= 0))
    saved_c = c[undo.existed]
    allc = np.concatenate([saved_c, keep_c]).astype(np.int32)
    before.coords = allc
    before.bricks = np.concatenate(
        [undo.saved, carved.bricks[carved.index[keep_c[:, 0], keep_c[:, 1], keep_c[:, 2]]]])
    before.index[allc[:, 0], allc[:, 1], allc[:, 2]] = np.arange(len(allc), dtype=np.int32)
    cc = carved.coords
    slots = np.flatnonzero(ring1[cc[:, 0], cc[:, 1], cc[:, 2]])
    return max(0.0, carved.max_of_at_surface(before, slots))


def overlap_box(a: JointHull, b: JointHull, inflate: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The intersection of two joints' inflated bounding boxes, or None when their
    boxes or bounding spheres already keep them apart (§5.4's culling)."""
    return box_overlap(a.aabb(margin=inflate), b.aabb(margin=inflate))


def box_overlap(box_a, box_b) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`overlap_box` on boxes ``(lo, hi)`` already inflated."""
    (lo_a, hi_a), (lo_b, hi_b) = box_a, box_b
    lo = np.maximum(lo_a, lo_b)
    hi = np.minimum(hi_a, hi_b)
    if (lo > hi).any():
        return None
    ra = np.linalg.norm(hi_a - lo_a) / 2
    rb = np.linalg.norm(hi_b - lo_b) / 2
    if np.linalg.norm((lo_a + hi_a) / 2 - (lo_b + hi_b) / 2) > ra + rb:
        return None
    return lo, hi


def joints_collide(grid: SparseGrid, a: JointHull, b: JointHull, *, inflate: float) -> bool:
    """True when the joints' volumes, inflated by ``inflate``, overlap inside the body (§5.4).

    Bounding boxes and spheres cull first; then the two volumes' signed
    distances are compared on a lattice of spacing 2 voxels inside the boxes'
    intersection, with a tolerance of half that lattice's diagonal (the SDFs are
    1-Lipschitz, so no overlap thicker than zero is missed).
    """
    box = overlap_box(a, b, inflate)
    if box is None:
        return False
    lo, hi = box
    step = 2.0 * grid.voxel
    n = np.maximum(np.ceil((hi - lo) / step).astype(np.int64) + 1, 1)
    tol = 0.5 * math.sqrt(3.0) * step
    return bool(_overlap(grid.index, grid.tile, grid.bricks, np.float32(grid.band), grid.origin,
                         grid.voxel, lo, step, n, a.params(), a.zone.sdf, b.params(), b.zone.sdf,
                         inflate + tol, tol))


import numba as _nb  # noqa: E402


@_nb.njit(cache=True, parallel=True)
def _overlap(index, tile, bricks, band, origin, voxel, lo, step, n, pa, za, pb, zb, thr, tol):
    hits = 0
    for i in _nb.prange(n[0]):
        x = lo[0] + i * step
        for j in range(n[1]):
            y = lo[1] + j * step
            for k in range(n[2]):
                z = lo[2] + k * step
                if _k.joint_volume_sdf_point(pa, za, x, y, z) >= thr:
                    continue
                if _k.joint_volume_sdf_point(pb, zb, x, y, z) >= thr:
                    continue
                fi = (x - origin[0]) / voxel
                fj = (y - origin[1]) / voxel
                fk = (z - origin[2]) / voxel
                f = _gk.voxel_value(index, tile, bricks, band, int(round(fi)), int(round(fj)),
                                    int(round(fk)))
                if f < tol:
                    hits += 1
    return hits > 0
