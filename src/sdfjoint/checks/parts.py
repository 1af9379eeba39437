"""Checks of the carved print: parts, watertightness, gaps, containment.

A print-in-place character works when its parts are exactly the links as the
joints divide them, every part is a closed surface, no two parts come closer
than the clearance d (minus one voxel of discretisation), and no part sticks
out of the input solid (by more than one voxel).
"""

from __future__ import annotations

import numpy as np

from ..mesh.topology import mesh_defects  # noqa: F401  (the print checks' callers import it from here)
from ..tolerances import tol


def separated_joints(carved_components, hulls) -> list[bool]:
    """For each joint hull: is its child's ball in another body than its parent's socket?

    ``carved_components`` is :func:`sdfjoint.grid.labels.components` of the carved grid.
    """
    if not hulls:
        return []
    oc = carved_components.body_of_points(np.array([h.child_point() for h in hulls]))
    op = carved_components.body_of_points(np.array([h.parent_point() for h in hulls]))
    return [bool(a >= 0 and b >= 0 and a != b) for a, b in zip(oc, op)]


def min_gaps(parts, *, within: float, cell: float) -> tuple[float, tuple[int, int] | None]:
    """Smallest distance between two different parts (list of PrintMesh), and which pair."""
    from ..mesh.extract import PrintMesh

    verts, faces, label, off = [], [], [], 0
    for i, p in enumerate(parts):
        verts.append(p.vertices)
        faces.append(p.faces + off)
        label.append(np.full(len(p.faces), i, dtype=np.int64))
        off += len(p.vertices)
    if not parts:
        return float("inf"), None
    mesh = PrintMesh(np.concatenate(verts), np.concatenate(faces))
    return min_gaps_labelled(mesh, np.concatenate(label), list(range(len(parts))),
                             within=within, cell=cell)


def min_gaps_labelled(mesh, face_part: np.ndarray, part_ids, *, within: float, cell: float,
                      pair_gaps: dict | None = None) -> tuple[float, tuple[int, int] | None]:
    """Smallest distance between two of the parts ``part_ids`` of one mesh (mm), and which pair.

    Exact point-triangle distances from the smaller part's vertices to the
    larger part's triangles, but only where the two parts come near each other:
    every part sets its bit in the cells (edge ``cell``) its vertices fall in on
    one coarse lattice; only vertices with another, larger part's bit within
    ``within`` plus one triangle's size are measured, against that part's
    triangles in the cells around them (MC vertices lie within a voxel of each
    other, so the vertex-face distance is the surface distance to well within a
    voxel). No part is copied; one two-level grid of triangles per larger part,
    searched by every vertex only within the best distance of its pair so far
    (:mod:`sdfjoint.checks._gap_kernels`). Distances up to ``within`` (inclusive) count.
    Returns (inf, None) when no two parts are that close. ``pair_gaps``, when
    given, receives the smallest distance of every pair ``(a, b)``, a < b, that
    comes within ``within`` (the per-joint gap of :mod:`sdfjoint.checks.audit`).
    """
    from . import _gap_kernels as _gk

    if not (np.isfinite(within) and within >= 0 and np.isfinite(cell) and cell > 0):
        raise ValueError(f"within must be a finite distance >= 0 and cell > 0, got {within!r} and {cell!r}")
    part_ids = [int(p) for p in part_ids]
    if len(part_ids) < 2:
        return float("inf"), None
    if len(part_ids) > 63:  # one int64 bit per part: measure in groups of pairs
        best, pair = float("inf"), None
        for s in range(0, len(part_ids), 31):
            for t in range(s, len(part_ids), 31):
                ids = sorted(set(part_ids[s:s + 31]) | set(part_ids[t:t + 31]))
                g, pr = min_gaps_labelled(mesh, face_part, ids, within=within, cell=cell,
                                          pair_gaps=pair_gaps)
                if g < best:
                    best, pair = g, pr
        return best, pair
    V, F = mesh.vertices, mesh.faces
    if not len(F):
        return float("inf"), None
    face_part = np.asarray(face_part)
    vpart = np.full(len(V), -1, dtype=np.int32)
    emax, nfaces = _gk.vertex_part_and_edge(V, F, face_part, vpart, max(part_ids) + 1)  # checked below
    emax = float(emax)
    box = _gk.bounds(V)
    lo = box[0] - cell
    span = box[1] - lo + cell
    while np.prod(np.ceil(span / cell) + 1) > 2**25:  # at most 256 MB of masks
        cell *= 1.5
    shape = tuple(int(x) for x in np.ceil(span / cell) + 1)
    inv = 1.0 / cell
    r = int(np.floor((within + emax) / cell)) + 1
    for serial in (False, True):
        if serial:  # parts sharing a vertex: the part of its last face, as the serial rule has it
            vpart[:] = -1
            _gk.vertex_part(F, face_part, vpart)
        bit_of = np.zeros(max(int(vpart.max()), max(part_ids)) + 2, dtype=np.int64)
        bigger_of = np.zeros_like(bit_of)
        slot_of = np.full(len(bit_of), -1, dtype=np.int64)
        for n, p in enumerate(part_ids):
            bit_of[p] = np.int64(1) << n
            slot_of[p] = n
        for p in part_ids:  # measured from the smaller part (fewer faces; ties by id) to the larger
            bigger_of[p] = sum(int(bit_of[b]) for b in part_ids if (nfaces[b], b) > (nfaces[p], p))
        mask = np.zeros(shape, dtype=np.int64)
        _gk.part_cell_masks_racy(V, vpart, bit_of, lo, inv, mask)
        cand = np.empty(len(V), dtype=np.int64)
        dil = _gk.dilate_masks(mask, r)
        if _gk.gap_candidates(V, vpart, bit_of, bigger_of, lo, inv, mask, dil, cand):
            _gk.part_cell_masks(V, vpart, bit_of, lo, inv, mask)  # a lost concurrent update: redo
            dil = _gk.dilate_masks(mask, r)
            _gk.gap_candidates(V, vpart, bit_of, bigger_of, lo, inv, mask, dil, cand)
        del mask, dil
        cand_v = np.flatnonzero(cand)
        cand_m = cand[cand_v]
        del cand
        want = np.zeros(shape, dtype=np.int64)
        _gk.spread_candidates(V, cand_v, cand_m, lo, inv, r, want)
        sel_faces = np.empty(len(F), dtype=np.bool_)
        conflicts = _gk.faces_wanted(V, F, face_part, vpart, bit_of, lo, inv, want, sel_faces)
        del want
        if not conflicts:
            break
    if not len(cand_v):
        return float("inf"), None
    sel_faces = np.flatnonzero(sel_faces)
    sel_part = face_part[sel_faces]
    within2 = float(within) ** 2
    sub = max(1, min(8, int(round(cell / (1.5 * max(emax, 1e-12))))))  # sub-cells of about 1.5 edges
    nsl = len(part_ids)
    cmap = np.full(int(np.prod(shape)), -1, dtype=np.int32)
    best, pair = float("inf"), None
    for b in part_ids:
        bb = int(bit_of[b])
        on = (cand_m & bb) != 0
        if not on.any():
            continue
        fb = sel_faces[sel_part == b]
        if not len(fb):
            continue
        pts = cand_v[on]
        slot = slot_of[vpart[pts]]
        grid = _gk.build_cells(V, F, fb, lo, inv, shape, sub, cmap)
        d2, vv = _pair_search(V, F, pts, slot, nsl, within2, lo, inv, shape, grid[:-1], emax)
        _gk.clear_cells(cmap, grid[-1])
        del grid
        found = np.flatnonzero(vv >= 0)
        if not len(found):
            continue
        if pair_gaps is not None:
            for s in found.tolist():
                a = part_ids[s]
                key = (min(a, b), max(a, b))
                g = float(np.sqrt(d2[s]))
                if g < pair_gaps.get(key, float("inf")):
                    pair_gaps[key] = g
        k = min(found.tolist(), key=lambda s: (np.sqrt(d2[s]), vv[s]))  # lowest vertex of the least
        g = float(np.sqrt(d2[k]))
        if g < best:
            a = part_ids[k]
            best, pair = g, (min(a, b), max(a, b))
    return best, pair


def _pair_search(V, F, pts, slot, nsl, within2, lo, inv, shape, grid, emax):
    """Per slot: least squared distance (<= within2) of its vertices ``pts`` to ``grid``, lowest vertex.

    A sample of every 16th vertex first bounds each slot, then all vertices
    are searched within that bound (``vv[s] = -1``: none within).
    """
    from . import _gap_kernels as _gk

    cmap, cbox, cs_off, s_start, sbox, tf, pl, tb = grid
    shape_a = np.asarray(shape, dtype=np.int64)
    bound = np.full(nsl, within2)
    for stride in ((16, 1) if len(pts) >= 4096 else (1,)):
        nch = int(max(1, min(1024, len(pts) // (64 * stride))))
        d2 = np.empty((nch, nsl))
        vv = np.empty((nch, nsl), dtype=np.int64)
        _gk.pair_query(V, F, pts, slot, bound, stride, nch, lo, inv, shape_a, cmap, cbox, cs_off, s_start,
                       sbox, tf, pl, tb, emax, d2, vv)
        bound = np.minimum(bound, d2.min(axis=0))
    # lexicographic (d2, vertex) over the chunks of the last pass
    out_d2 = np.full(nsl, np.inf)
    out_v = np.full(nsl, -1, dtype=np.int64)
    for s in range(nsl):
        ok = vv[:, s] >= 0
        if ok.any():
            m = d2[ok, s].min()
            out_d2[s] = m
            out_v[s] = vv[ok, s][d2[ok, s] == m].min()
    return out_d2, out_v


def part_gaps(mesh, face_part: np.ndarray, part_fab_body: np.ndarray | None, *, d: float,
              voxel: float) -> tuple[float, tuple[int, int] | None, dict]:
    """Smallest gap between parts carved from one fabrication body, which pair, and every pair's.

    Parts of separate input bodies are not measured against each other (they
    are the fabrication solid's own business, §3.1); ``part_fab_body`` None:
    all parts are one group. Distances up to ``d + 2 voxel`` count (a pair
    farther apart is not in the dict).
    """
    n_parts = int(face_part.max()) + 1 if len(face_part) else 0
    groups = (np.unique(part_fab_body) if part_fab_body is not None else [None])
    best, pair, pairs = float("inf"), None, {}
    for fb in groups:
        idx = (np.flatnonzero(part_fab_body == fb) if fb is not None else np.arange(n_parts))
        if len(idx) < 2:
            continue
        gap, pr = min_gaps_labelled(mesh, face_part, idx.tolist(), within=tol.gap_window(d, voxel),
                                    cell=max(tol.gap_window(d, voxel), 8 * voxel), pair_gaps=pairs)
        if gap < best:
            best, pair = gap, pr
    return best, pair, pairs


def split_parts(mesh, carved_components, fab_of_body: np.ndarray):
    """Label the print mesh's faces by part: one part per carved body (cavity walls join their body).

    Every face is labelled by the carved body its first vertex's lattice edge
    comes out of (marching cubes puts each vertex on an edge between an inside
    and an outside sample). Returns ``(face_part, part_fab_body, n_shells)``:
    the part (0..P-1) of every face, the fabrication body each part was carved
    from, and the number of connected surfaces of the mesh.
    """
    from . import _audit_kernels as _ak
    from ..grid import _label_kernels as _lk
    from ..mesh import _defect_kernels as _dk

    if not len(mesh.faces):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 0
    c = carved_components
    g = c.grid
    # the body of every vertex once, then of each face (its first vertex's)
    nv = len(mesh.vertices)
    vbody = np.empty(nv, dtype=np.int64)
    _lk.body_of_vertices(mesh.vertices, np.asarray(g.origin, dtype=np.float64), float(g.voxel),
                         g.index, c.local, c.offset, c.tile_node, c.node_body, vbody)
    body = np.empty(len(mesh.faces), dtype=np.int64)
    counts = _ak.face_bodies(mesh.faces, vbody, body, c.count + 1)
    del vbody
    n_shells = _dk.shells(mesh.faces, nv)  # in parallel over face ranges
    present = np.flatnonzero(counts)  # body + 1 (-1: no inside sample), ascending
    remap = np.full(c.count + 1, -1, dtype=np.int64)
    remap[present] = np.arange(len(present))
    if counts[0] or len(present) != c.count:  # otherwise part = body already
        _ak.remap_bodies(body, remap)
    face_part = body
    bodies = present - 1
    fab = np.array([int(fab_of_body[b]) if b >= 0 else -1 for b in bodies], dtype=np.int64)
    return face_part, fab, n_shells


def check_parts(mesh, n_shells: int, face_part, part_fab_body, outside_input: float, *,
                d: float, voxel: float, gaps=None, defects=None) -> dict:
    """Watertightness, smallest gap and containment of the print (report dict).

    ``outside_input`` is the largest input signed distance on the print's
    surface (:meth:`SparseGrid.max_of_at_surface` of the carved grid against
    the fabrication grid).

    Gaps are measured between parts carved out of the same fabrication body,
    the parts meant to move against each other; separate input bodies may lie
    closer (they are the fabrication solid's own business, §3.1). ``gaps`` is
    :func:`part_gaps` and ``defects`` :func:`mesh_defects` when the caller has
    them already (the print checks share them).
    """
    if defects is not None:  # edge-local: the whole mesh iff every shell
        watertight = bool(len(mesh.faces)) and not bool(defects[0].any())
    else:
        watertight = bool(mesh.is_watertight())
    best, pair = (gaps if gaps is not None else part_gaps(mesh, face_part, part_fab_body, d=d, voxel=voxel))[:2]
    outside = max(float(outside_input), 0.0)
    return {
        "shells": int(n_shells),
        "all_watertight": watertight,
        "min_gap_mm": (round(best, 4) if np.isfinite(best) else None),
        "min_gap_pair": list(pair) if pair else None,
        "gap_ok": bool(not np.isfinite(best) or best >= tol.min_gap(d, voxel)),
        "max_outside_input_mm": round(outside, 4),
        "inside_input_ok": bool(outside <= voxel + 1e-6),
    }
