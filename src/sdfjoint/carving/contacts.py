"""Clearance cuts where links touch of which neither is the other's ancestor (beyond the paper).

Some transitions join links neither of which is the other's ancestor: two
thighs meeting at the crotch, neighbouring fingers. A joint there would close a chain, and left alone the fused solid
(§3.1) holds the two links together, so that even the joints that could move
them stay locked. Such a contact gets a *clearance cut* instead: the slab of
width d about the transition's PCA plane (§5.1) is removed from the
fabrication grid where the solid belongs to one of the two links (the nearest
skin vertex is theirs) near the transition's points. The grid is changed
in place, before the joints are located, so that the joints see the links
apart. ``F ← max(F, −C)`` with ``C = max(|s| − d/2, region)``, s the signed
distance to the plane. A cut that would split a body of the solid (a foot
parented to the rig's root, touching only its leg) is undone: the contact
then stays a transition like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grid.sparse import BRICK

#: the cut reaches this far (in d) beyond the box of the transition's points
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

    def to_json(self) -> dict:
        return {"links": [self.parent, self.child], "center": [round(float(x), 4) for x in self.center],
                "normal": [round(float(x), 4) for x in self.normal], "voxels_removed": int(self.voxels)}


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
        removed, slots, saved = _cut_slab(grid, tree, seg.labels, t, n, d)
        if removed and components(grid).count > bodies:
            grid.bricks[slots] = saved  # the links touch only here: keep them together
            continue
        t.kept = False
        t.reason = (f"contact of links of which neither is the other's ancestor: cut apart by a gap of "
                    f"d = {d:g} mm instead of a joint")
        cuts.append(ContactCut(ti, mesh.link_names[t.parent], mesh.link_names[t.child], t.center.copy(), n,
                               removed))
    return cuts


def _cut_slab(grid, tree, labels: np.ndarray, t, n: np.ndarray, d: float) -> int:
    margin = max(MARGIN_D * d, MARGIN_VOXELS * grid.voxel)
    lo = t.points.min(axis=0) - margin
    hi = t.points.max(axis=0) + margin
    b0 = np.clip(np.floor((lo - grid.origin) / grid.voxel / BRICK).astype(np.int64), 0, np.array(grid.shape) - 1)
    b1 = np.clip(np.floor((hi - grid.origin) / grid.voxel / BRICK).astype(np.int64), 0, np.array(grid.shape) - 1)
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
    half = 0.5 * d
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
