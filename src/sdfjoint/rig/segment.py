"""Rigid segmentation and transitions from skinning weights (§5.1, eqs. 2–3).

Each vertex goes to its link of maximal weight; edges whose two ends go to
different links are *transition edges*. Characters built from rigid pieces
parented to bones (each piece wholly one link) meet by overlapping rather than
by shared edges: there the edges of one piece that cross the surface of a
piece of another link are transition edges too (their transition point is the
edge's midpoint, on the intersection curve of the two pieces). Transition
edges are they are grouped by ordered link pair
(m, o) with m closer to the root (eq. 2); every edge gives a *transition point*
(eq. 3); PCA of a transition's points gives its centre p and orientation
n = s·e_λ1, oriented from the root towards the leaves; transitions whose
largest variance is at least f times the middle one are degenerate (they do not
span a closed loop) and are filtered out.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..tolerances import defaults
from ..errors import SettingsError
from ..io.skinned import SkinnedMesh

log = logging.getLogger(__name__)

#: Degeneracy factor f of §5.1; the paper used f in [3.5, 4.0].
DEFAULT_DEGENERACY_FACTOR = defaults.degeneracy_factor
#: Fewest transition points for a meaningful PCA plane.
MIN_TRANSITION_POINTS = 4


@dataclass
class Transition:
    """An oriented transition (m, o) between a link and one further from the root.

    Attributes
    ----------
    parent, child : int
        Links m and o (m closer to, or as close to, the root as o).
    center : (3,) ndarray
        Transition centre p^(m,o), mean of the transition points (mm).
    normal : (3,) ndarray
        Orientation n^(m,o) = s·e_λ1, unit, pointing from m towards o.
    eigenvalues : (3,) ndarray
        PCA variances λ1 <= λ2 <= λ3 (mm²).
    points : (N, 3) ndarray
        Transition points p_jk (eq. 3).
    kept : bool
        False for filtered transitions; ``reason`` says why.
    ambiguous_order : bool
        True when m and o have the same depth and the order was drawn by the seed.
    source : str
        "edges" (transition edges of the skin) or "contact" (overlapping pieces).
    merged_from : list of (int, int)
        For a ``source`` "merged" transition, the link pairs whose borders it
        joins (:func:`_merged_limb_borders`).
    flipped : bool
        True when the child link's centroid turned n round against the edge
        ends' votes (:func:`_orient_towards_child`).
    """

    parent: int
    child: int
    center: np.ndarray
    normal: np.ndarray
    eigenvalues: np.ndarray
    points: np.ndarray
    kept: bool = True
    reason: str = ""
    ambiguous_order: bool = False
    source: str = "edges"
    merged_from: list = field(default_factory=list)
    flipped: bool = False

    @property
    def ratio(self) -> float:
        """λ3 / λ2, the degeneracy measure of §5.1."""
        l2 = float(self.eigenvalues[1])
        return float(self.eigenvalues[2]) / l2 if l2 > 0 else float("inf")


@dataclass
class Segmentation:
    """Per-vertex links and the transitions between them (§5.1)."""

    labels: np.ndarray
    transitions: list[Transition]
    degeneracy_factor: float
    link_vertex_counts: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def kept(self) -> list[Transition]:
        return [t for t in self.transitions if t.kept]

    @property
    def filtered(self) -> list[Transition]:
        return [t for t in self.transitions if not t.kept]


def segment(
    mesh: SkinnedMesh,
    *,
    degeneracy_factor: float = DEFAULT_DEGENERACY_FACTOR,
    seed: int = 0,
    min_points: int = MIN_TRANSITION_POINTS,
    contact: bool = True,
    parents: dict[tuple[int, int], int] | None = None,
) -> Segmentation:
    """Segment ``mesh`` into rigid links and estimate oriented transitions (§5.1).

    Parameters
    ----------
    mesh : SkinnedMesh
        Welded skinned mesh in mm.
    degeneracy_factor : float, keyword-only
        f of §5.1: reject a transition when λ3 >= f·λ2.
    seed : int, keyword-only
        Seed of the choice of link order for ambiguous transitions (equal depth),
        so that runs are repeatable.
    min_points : int, keyword-only
        Transitions with fewer points are filtered ("too few points").
    contact : bool, keyword-only
        Also find transitions where pieces of different links overlap.
    parents : dict, keyword-only
        ``{(a, b): m}`` with a < b: the user's link order (§5.2) for the
        ambiguous transition between links a and b, m its parent; overrides
        the seed's draw (which is still made, so other draws do not change).

    Returns
    -------
    Segmentation
    """
    if not (np.isfinite(degeneracy_factor) and degeneracy_factor > 1.0):
        raise SettingsError(f"degeneracy_factor must be > 1, got {degeneracy_factor}", param="degeneracy_factor")
    V = mesh.vertices
    W = mesh.weights
    labels = np.argmax(W, axis=1).astype(np.int64)
    wmax = W[np.arange(len(V)), labels].astype(np.float64)
    depth = mesh.link_depth()

    # Unique edges of the triangles whose ends belong to different links (eq. 2).
    f = mesh.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=0)
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    lj, lk = labels[edges[:, 0]], labels[edges[:, 1]]
    cross = lj != lk
    edges, lj, lk = edges[cross], lj[cross], lk[cross]

    # Orient each edge so that j is on the link closer to the root (m) and k on o.
    swap = depth[lj] > depth[lk]
    edges[swap] = edges[swap][:, ::-1]
    lj, lk = labels[edges[:, 0]], labels[edges[:, 1]]

    # Ambiguous pairs (same depth): order drawn once per unordered pair from the seed.
    rng = np.random.default_rng(seed)
    pair_lo = np.minimum(lj, lk)
    pair_hi = np.maximum(lj, lk)
    pairs = np.unique(np.stack([pair_lo, pair_hi], axis=1), axis=0)
    transitions: list[Transition] = []
    for a, b in pairs:
        sel = (pair_lo == a) & (pair_hi == b)
        e = edges[sel]
        ambiguous = bool(depth[a] == depth[b])
        if ambiguous:
            m, o = (int(a), int(b)) if rng.random() < 0.5 else (int(b), int(a))
            if parents and (int(a), int(b)) in parents:
                m = parents[(int(a), int(b))]
                o = int(a) + int(b) - m
            # put the m end first on every edge
            flip = labels[e[:, 0]] != m
            e = e.copy()
            e[flip] = e[flip][:, ::-1]
        else:
            m, o = int(labels[e[0, 0]]), int(labels[e[0, 1]])
        transitions.append(_transition(V, wmax, e, m, o, ambiguous, degeneracy_factor, min_points))

    # Rigid pieces of different links that overlap (§3.1's "set of individual,
    # overlapping mesh components"): their intersection curves are transitions.
    contact = contact_points(mesh, labels) if contact else {}
    if contact:
        by_pair = {(min(t.parent, t.child), max(t.parent, t.child)): i for i, t in enumerate(transitions)}
        for (a, b), (pts, va, vb) in contact.items():
            ambiguous = bool(depth[a] == depth[b])
            first = depth[a] < depth[b] or (ambiguous and rng.random() < 0.5)
            if ambiguous and parents and (min(a, b), max(a, b)) in parents:
                first = parents[(min(a, b), max(a, b))] == a
            if first:
                m, o, vm, vo = a, b, va, vb
            else:
                m, o, vm, vo = b, a, vb, va
            key = (min(a, b), max(a, b))
            if key in by_pair:
                old = transitions[by_pair[key]]
                if old.kept:
                    continue  # the skin's own transition edges take precedence
            t = _transition_from_points(pts, vm, vo, m, o, ambiguous, degeneracy_factor, min_points)
            t.source = "contact"
            if key in by_pair:
                transitions[by_pair[key]] = t
            else:
                transitions.append(t)

    transitions += _merged_limb_borders(mesh, V, wmax, labels, edges, transitions, degeneracy_factor, min_points)
    for t in transitions:
        _orient_towards_child(t, V, labels)

    counts = np.bincount(labels, minlength=mesh.n_links)
    seg = Segmentation(labels, transitions, float(degeneracy_factor), counts)
    log.info("segmentation: %d transitions, %d kept", len(transitions), len(seg.kept))
    return seg


def _subtree(link_parent: np.ndarray, root: int) -> np.ndarray:
    """Mask of the links in the subtree of ``root`` (itself included)."""
    inside = np.zeros(len(link_parent), dtype=bool)
    inside[root] = True
    changed = True
    while changed:
        grow = (link_parent >= 0) & ~inside
        grow[grow] = inside[link_parent[grow]]
        changed = bool(grow.any())
        inside |= grow
    return inside


def _merged_limb_borders(mesh: SkinnedMesh, V, wmax, labels, edges, transitions, f, min_points) -> list[Transition]:
    """One transition for a limb whose border with the body is split over several links (§5.1, beyond the paper).

    An arm's skin may border its clavicle, two spine links and the neck: each
    piece of that border alone has too few points or is degenerate, so the
    limb gets no joint. Where link o's own transition (with its parent P(o))
    is filtered and o's subtree borders two or more links outside it, the
    transition edges between the subtree and the rest of the body form one
    loop: that loop becomes the transition from P(o) to the subtree's link
    that most of the loop surrounds, ``source`` "merged", and goes through the
    degeneracy filter like any other. When it is kept, the pieces it was made
    of are filtered ("merged into ...") and listed in its ``merged_from``.
    Links are taken from the root outward, and a piece serves one merged
    transition at most.
    """
    parent = mesh.link_parent
    by_pair = {(min(t.parent, t.child), max(t.parent, t.child)): t for t in transitions}
    lj, lk = labels[edges[:, 0]], labels[edges[:, 1]]
    used: set = set()
    out = []
    for o in np.argsort(mesh.link_depth(), kind="stable").tolist():
        m = int(parent[o])
        if m < 0:
            continue
        own = by_pair.get((min(m, o), max(m, o)))
        if own is not None and own.kept:
            continue
        sub = _subtree(parent, o)
        across = sub[lj] != sub[lk]
        if not across.any():
            continue
        e = edges[across].copy()
        flip = sub[labels[e[:, 0]]]  # put the end outside the subtree first (the m side)
        e[flip] = e[flip][:, ::-1]
        outer, inner = labels[e[:, 0]], labels[e[:, 1]]
        pieces = sorted({(min(a, b), max(a, b)) for a, b in zip(outer.tolist(), inner.tolist())})
        if len(pieces) < 2 or used.intersection(pieces):
            continue
        # named after the subtree's link that most of the loop surrounds (a limb's
        # first link may be a sliver at its root)
        child = int(np.bincount(inner, minlength=mesh.n_links).argmax())
        t = _transition(V, wmax, e, m, child, False, f, min_points)
        t.source = "merged"
        t.merged_from = pieces
        out.append(t)
        if not t.kept:
            continue
        used.update(pieces)
        for key in pieces:
            if key in by_pair:
                piece = by_pair[key]
                piece.reason = (piece.reason + "; " if piece.reason else "") + \
                    f"merged into the transition of {mesh.link_names[child]}"
                piece.kept = False
    return out


def _transition(V, wmax, e, m, o, ambiguous, f, min_points) -> Transition:
    j, k = e[:, 0], e[:, 1]
    wj, wk = wmax[j], wmax[k]
    # eq. 3: transition point of edge {j, k}
    pts = (wj[:, None] * V[j] + wk[:, None] * V[k]) / (wj + wk)[:, None]
    return _transition_from_points(pts, V[j], V[k], m, o, ambiguous, f, min_points)


def _transition_from_points(pts, vm, vo, m, o, ambiguous, f, min_points) -> Transition:
    """PCA plane of transition points; vm / vo: edge ends on the m and o sides."""
    center = pts.mean(axis=0)
    if len(pts) < min_points:
        return Transition(m, o, center, np.array([0.0, 0.0, 1.0]), np.zeros(3), pts, False,
                          f"too few transition points ({len(pts)} < {min_points})", ambiguous)
    cov = np.cov((pts - center).T, bias=True)
    lam, vec = np.linalg.eigh(cov)  # ascending: λ1 <= λ2 <= λ3
    e1 = vec[:, 0]
    # Orientation from the root towards the leaves: the m-side ends behind the
    # plane, the o-side ends in front of it (§5.1, choice of s).
    votes = np.count_nonzero((vo - center) @ e1 > 0) + np.count_nonzero((vm - center) @ e1 < 0)
    s = 1.0 if votes >= len(vm) else -1.0
    normal = s * e1
    t = Transition(m, o, center, normal, lam, pts, True, "", ambiguous)
    if lam[2] >= f * lam[1]:
        t.kept = False
        t.reason = f"degenerate: λ3/λ2 = {t.ratio:.2f} >= f = {f:g} (transition points do not span a loop)"
    return t


def _orient_towards_child(t: Transition, V: np.ndarray, labels: np.ndarray) -> None:
    """Make n point from m into o by o's own geometry: n · (centroid of o − p) > 0 (§5.1, the sign s).

    The edge-end votes of :func:`_transition_from_points` decide the sign where
    o's centroid lies within 1 % of the transition's extent of its plane (a link
    that is little more than the ring around its transition).
    """
    if not t.eigenvalues[2] > 0:
        return
    child = V[labels == t.child]
    if not len(child):
        return
    g = float((child.mean(axis=0) - t.center) @ t.normal)
    if g < -0.01 * float(np.sqrt(t.eigenvalues[2])):
        t.normal = -t.normal
        t.flipped = True


def mesh_pieces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component of each vertex through the faces (scipy.sparse.csgraph)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]], axis=0)
    g = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(n_vertices, n_vertices))
    return connected_components(g, directed=False)[1]


def contact_points(mesh: SkinnedMesh, labels: np.ndarray) -> dict:
    """Transition points where pieces of different links overlap.

    For every pair of mesh pieces (connected components) with overlapping
    bounding boxes, the edges of one whose ends lie on either side of the other
    (winding number 1/2) cross its surface; each such edge whose own link
    differs from the link of the other piece near the crossing gives a
    transition point at its midpoint. Returns ``{(a, b): (points, ends_a, ends_b)}``
    for link pairs a < b, with the edge ends on the a side and on the b side.
    """
    from scipy.spatial import cKDTree

    from ..mesh.winding import winding_numbers

    V, F = mesh.vertices, mesh.faces
    piece = mesh_pieces(F, len(V))
    n = int(piece.max()) + 1 if len(piece) else 0
    if n < 2:
        return {}
    face_piece = piece[F[:, 0]]
    edges = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    edge_piece = piece[edges[:, 0]]
    order = np.argsort(edge_piece, kind="stable")
    edges_of = np.split(edges[order], np.cumsum(np.bincount(edge_piece, minlength=n))[:-1])
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    np.minimum.at(lo, piece, V)
    np.maximum.at(hi, piece, V)
    f_order = np.argsort(face_piece, kind="stable")
    faces_of = np.split(F[f_order], np.cumsum(np.bincount(face_piece, minlength=n))[:-1])
    v_order = np.argsort(piece, kind="stable")
    verts_of = np.split(v_order, np.cumsum(np.bincount(piece, minlength=n))[:-1])
    out: dict = {}
    for b in range(n):
        fb = faces_of[b]
        if len(fb) < 4:
            continue
        vb_idx = verts_of[b]
        tree = None
        # the edges of every piece a whose box meets b's, and their ends in b's
        # box: one winding-number query against b for all of them
        near = []
        meets = np.flatnonzero(~((lo > hi[b]).any(axis=1) | (hi < lo[b]).any(axis=1)))
        for a in meets.tolist():
            if a == b:
                continue
            ea = edges_of[a]
            if len(ea) == 0:
                continue
            ends = np.unique(ea)
            ends = ends[((V[ends] >= lo[b]) & (V[ends] <= hi[b])).all(axis=1)]
            if len(ends):
                near.append((ea, ends))
        if not near:
            continue
        query = np.concatenate([e for _, e in near])
        w = np.zeros(len(V))
        w[query] = winding_numbers(V, fb, V[query])  # a vertex is of one piece: no overlap
        for ea, _ in near:
            cross = (w[ea[:, 0]] > 0.5) != (w[ea[:, 1]] > 0.5)
            if not cross.any():
                continue
            ec = ea[cross]
            # each crossing edge as (end outside b, end inside b): on a's side, on b's side
            inside0 = w[ec[:, 0]] > 0.5
            ec = np.where(inside0[:, None], ec[:, ::-1], ec)
            mid = 0.5 * (V[ec[:, 0]] + V[ec[:, 1]])
            if tree is None:
                tree = cKDTree(V[vb_idx])
            lb = labels[vb_idx[tree.query(mid)[1]]]
            la = labels[ec[:, 0]]
            for x, y in set(zip(la.tolist(), lb.tolist())):
                if x == y:
                    continue
                sel = (la == x) & (lb == y)
                key = (min(x, y), max(x, y))
                pts = mid[sel]
                # both ends of a crossing edge belong to piece a (link x); the one inside
                # piece b stands for link y's side of the contact surface
                ends_x = V[ec[sel][:, 0]]
                ends_y = V[ec[sel][:, 1]]
                side_a, side_b = (ends_x, ends_y) if x < y else (ends_y, ends_x)
                if key in out:
                    p0, a0, b0 = out[key]
                    out[key] = (np.concatenate([p0, pts]), np.concatenate([a0, side_a]),
                                np.concatenate([b0, side_b]))
                else:
                    out[key] = (pts, side_a, side_b)
    return out
