"""Clearance cuts where links touch of which neither is the other's ancestor (beyond the paper).

Some transitions join links neither of which is the other's ancestor: two
thighs meeting at the crotch, neighbouring fingers. A joint there would close a chain, and left alone the fused solid
(§3.1) holds the two links together, so that even the joints that could move
them stay locked. Such a contact gets a *clearance cut* instead: the slab of
width d + GAP_VOXELS voxels about the transition's PCA plane (§5.1) is removed from the
fabrication grid where the solid belongs to one of the two links (the nearest
skin vertex is theirs) near the transition's points. The grid is changed
in place, before the joints are located, so that the joints see the links
apart. ``F ← max(F, −C)`` with ``C = max(|s| − d/2, region)``, s the signed
distance to the plane and d the gap. A cut that would split a body of the solid (a foot
parented to the rig's root, touching only its leg) is undone: the contact
then stays a transition like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grid.sparse import BRICK
from .hulls import _brick_range

#: the gap is d plus this many voxels: the joints on either side grow their zones by two lattice
#: steps (carving.hulls.build_zone) and their volumes by d/2 (§5.4), which must not meet across it
#: (4 voxels were too few for the synthetic humanoids' hips at 0.25 mm)
GAP_VOXELS = 8.0
#: the cut reaches this many gap widths beyond the box of the transition's points
MARGIN_D = 3.0
#: and at least this many voxels
MARGIN_VOXELS = 4.0


@dataclass
class ContactCut:
    """One clearance cut: the transition it replaces and how much it removed."""

    transition: int
    parent: str
    child: str
    center: np.ndarray
    normal: np.ndarray
    #: voxels that went from inside to outside
    voxels: int
    #: the box the cut is confined to (mm)
    lo: np.ndarray
    hi: np.ndarray
    #: the width of the gap (mm): d + GAP_VOXELS voxels
    gap: float = 0.0

    def to_json(self) -> dict:
        return {"links": [self.parent, self.child], "center": [round(float(x), 4) for x in self.center],
                "normal": [round(float(x), 4) for x in self.normal], "voxels_removed": int(self.voxels),
                "gap_mm": round(float(self.gap), 4)}


def _ancestor(a: int, b: int, link_parent: np.ndarray) -> bool:
    """True when link a is b or one of b's ancestors."""
    while b >= 0:
        if b == a:
            return True
        b = int(link_parent[b])
    return False


def is_contact(t, link_parent: np.ndarray) -> bool:
    """A kept transition between links of which neither is the other's ancestor (siblings, cousins).

    Contacts with an ancestor (a head piece sunk into the body two links up)
    are where a limb's border is split (rig.segment merges those) or where
    rigid pieces overlap by construction: they are left to the joints.
    """
    return (t.kept and t.source != "merged" and not _ancestor(t.parent, t.child, link_parent)
            and not _ancestor(t.child, t.parent, link_parent))


def cut_contacts(grid, mesh, seg, d: float) -> list[ContactCut]:
    """Cut every contact transition of ``seg`` apart by a gap of d in ``grid`` (module docstring).

    The transitions cut are marked filtered, with the reason, so that no joint
    is attempted there.
    """
    from scipy.spatial import cKDTree

    from ..grid.labels import components

    cuts = []
    tree = None
    bodies = None
    for ti, t in enumerate(seg.transitions):
        if not is_contact(t, mesh.link_parent):
            continue
        if tree is None:
            tree = cKDTree(mesh.vertices)
            bodies = components(grid).count
        n = t.normal / np.linalg.norm(t.normal)
        gap = d + GAP_VOXELS * grid.voxel
        lo, hi = _box(grid, t, gap)
        removed, slots, saved = _cut_slab(grid, tree, seg.labels, t, n, gap, lo, hi)
        if removed and components(grid).count > bodies:
            grid.bricks[slots] = saved  # the links touch only here: keep them together
            continue
        t.kept = False
        t.reason = (f"contact of links of which neither is the other's ancestor: cut apart by a gap of "
                    f"{gap:.2f} mm instead of a joint")
        cuts.append(ContactCut(ti, mesh.link_names[t.parent], mesh.link_names[t.child], t.center.copy(), n,
                               removed, lo, hi, gap))
    return cuts


class ClearanceQuery:
    """Distances to the fabrication surface (a :class:`~sdfjoint.mesh.query.MeshQuery`) and to the cuts' walls.

    r_max, the distance from a joint centre to the surface (§5.1), must see a
    contact cut's walls: the slab's faces |s| = gap/2, for points whose
    projection onto the cut's plane lies in its box. Two thighs cut apart at
    the crotch then get inscribed spheres that stay on their own sides.
    """

    def __init__(self, query, cuts: list[ContactCut]):
        self.query = query
        self.cuts = cuts

    def distance(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = self.query.distance(pts)
        for c in self.cuts:
            s = (pts - c.center) @ c.normal
            foot = pts - s[:, None] * c.normal
            within = np.all((foot >= c.lo) & (foot <= c.hi), axis=1)
            out = np.where(within, np.minimum(out, np.maximum(np.abs(s) - 0.5 * c.gap, 0.0)), out)
        return out


def _box(grid, t, gap: float) -> tuple[np.ndarray, np.ndarray]:
    margin = max(MARGIN_D * gap, MARGIN_VOXELS * grid.voxel)
    return t.points.min(axis=0) - margin, t.points.max(axis=0) + margin


def _cut_slab(grid, tree, labels: np.ndarray, t, n: np.ndarray, gap: float, lo: np.ndarray, hi: np.ndarray):
    b0, b1 = _brick_range(grid, lo, hi)
    bc = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(b0, b1)], indexing="ij"), -1).reshape(-1, 3)
    # only bricks and inside tiles hold material
    slot = grid.index[bc[:, 0], bc[:, 1], bc[:, 2]]
    bc = bc[(slot >= 0) | (grid.tile[bc[:, 0], bc[:, 1], bc[:, 2]] < 0)]
    if not len(bc):
        return 0, np.zeros(0, dtype=np.int64), None
    slots = grid.activate(bc)
    saved = grid.bricks[slots].copy()
    local = np.stack(np.meshgrid(*[np.arange(BRICK)] * 3, indexing="ij"), -1).reshape(-1, 3)
    removed = 0
    half = 0.5 * gap
    pair = (t.parent, t.child)
    for s, c in zip(slots.tolist(), bc):
        x = grid.origin + (c * BRICK + local) * grid.voxel
        slab = np.abs((x - t.center) @ n) - half
        near = np.all((x >= lo) & (x <= hi), axis=1)
        sel = near & (slab < grid.band)
        if not sel.any():
            continue
        _, nearest = tree.query(x[sel])
        ours = np.isin(labels[nearest], pair)
        cut = np.full(len(x), np.inf)
        cut[np.flatnonzero(sel)[ours]] = slab[sel][ours]
        vals = grid.bricks[s].reshape(-1)
        new = np.minimum(np.maximum(vals, -cut), grid.band).astype(np.float32)
        removed += int(np.count_nonzero((vals < 0) & (new >= 0)))
        grid.bricks[s] = new.reshape(BRICK, BRICK, BRICK)
    return removed, slots, saved
