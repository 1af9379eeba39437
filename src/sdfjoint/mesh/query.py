"""Exact point-to-mesh distance queries on a numba BVH (private).

Used by the fabrication stage (§3.1 of Bächer et al. 2012: the fabrication
mesh and its distance field) and by later stages: ``r_max`` (distance from a
joint centre to the surface, §5.1) and gap checks between output parts.

The BVH is built by recursive median split of triangle centroids along the
longest axis of their bounding box (leaves of at most ``LEAF`` triangles);
queries are a per-point stack traversal, nearer child first, that prunes every
node whose box lower bound is not below the best squared distance so far.
Distances are exact point-triangle distances (Ericson, *Real-Time Collision
Detection*, 5.1.5), not approximations.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

LEAF = 4
_STACK = 128


# --------------------------------------------------------------------------- #
# triangle normals, point-triangle closest point
# --------------------------------------------------------------------------- #
@nb.njit(cache=True, inline="always")
def cross(ux, uy, uz, vx, vy, vz):
    """u x v."""
    return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx


@nb.njit(cache=True, inline="always")
def edge_cross(ax, ay, az, bx, by, bz, cx, cy, cz):
    """(b - a) x (c - a): the normal of triangle (a, b, c), twice its area long."""
    return cross(bx - ax, by - ay, bz - az, cx - ax, cy - ay, cz - az)


@nb.njit(cache=True, inline="always")
def _closest_on_segment(px, py, pz, ax, ay, az, bx, by, bz):
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    dd = dx * dx + dy * dy + dz * dz
    t = 0.0
    if dd > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / dd
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    return ax + t * dx, ay + t * dy, az + t * dz


@nb.njit(cache=True)
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle (a, b, c) to p (Ericson's Voronoi-region method).

    Degenerate (collinear) triangles fall back to the closest of their edges.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        den = d1 - d3
        v = d1 / den if den != 0.0 else 0.0
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        den = d2 - d6
        w = d2 / den if den != 0.0 else 0.0
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        den = (d4 - d3) + (d5 - d6)
        w = (d4 - d3) / den if den != 0.0 else 0.0
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
    s = va + vb + vc
    if not s > 0.0:
        # degenerate triangle: best of the three edges
        qx, qy, qz = _closest_on_segment(px, py, pz, ax, ay, az, bx, by, bz)
        best = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
        rx, ry, rz = qx, qy, qz
        qx, qy, qz = _closest_on_segment(px, py, pz, bx, by, bz, cx, cy, cz)
        d = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
        if d < best:
            best = d
            rx, ry, rz = qx, qy, qz
        qx, qy, qz = _closest_on_segment(px, py, pz, cx, cy, cz, ax, ay, az)
        d = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
        if d < best:
            rx, ry, rz = qx, qy, qz
        return rx, ry, rz
    inv = 1.0 / s
    v = vb * inv
    w = vc * inv
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@nb.njit(cache=True, inline="always")
def dist2_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Squared distance from p to triangle (a, b, c)."""
    qx, qy, qz = closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    return (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2


@nb.njit(cache=True, inline="always")
def _closest_stored(stri, k, px, py, pz):
    """Closest point of stored triangle ``stri[k]`` to p and its squared distance."""
    qx, qy, qz = closest_point_triangle(
        px, py, pz,
        stri[k, 0, 0], stri[k, 0, 1], stri[k, 0, 2],
        stri[k, 1, 0], stri[k, 1, 1], stri[k, 1, 2],
        stri[k, 2, 0], stri[k, 2, 1], stri[k, 2, 2])
    return qx, qy, qz, (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2


# --------------------------------------------------------------------------- #
# BVH build
# --------------------------------------------------------------------------- #
@nb.njit(cache=True)
def _build_bvh(tri, leaf):
    """Median-split BVH over triangles ``tri`` (F, 3, 3).

    Returns ``order`` (F,) (triangle of each leaf slot), node boxes
    ``bmin``/``bmax`` (N, 3), ``child`` (N,) (index of the left child, the right
    one follows it; -1 for a leaf) and ``start``/``count`` (N,) leaf ranges.
    """
    n = tri.shape[0]
    cen = np.empty((n, 3))
    for f in range(n):
        for d in range(3):
            cen[f, d] = (tri[f, 0, d] + tri[f, 1, d] + tri[f, 2, d]) / 3.0
    order = np.arange(n)
    max_nodes = 2 * n + 1
    bmin = np.empty((max_nodes, 3))
    bmax = np.empty((max_nodes, 3))
    child = np.full(max_nodes, -1, dtype=np.int64)
    start = np.zeros(max_nodes, dtype=np.int64)
    count = np.zeros(max_nodes, dtype=np.int64)
    st_node = np.empty(max_nodes, dtype=np.int64)
    st_lo = np.empty(max_nodes, dtype=np.int64)
    st_hi = np.empty(max_nodes, dtype=np.int64)
    sp = 0
    st_node[0] = 0
    st_lo[0] = 0
    st_hi[0] = n
    sp = 1
    n_nodes = 1
    while sp > 0:
        sp -= 1
        node = st_node[sp]
        lo = st_lo[sp]
        hi = st_hi[sp]
        cmin = np.full(3, np.inf)
        cmax = np.full(3, -np.inf)
        for d in range(3):
            bmin[node, d] = np.inf
            bmax[node, d] = -np.inf
        for k in range(lo, hi):
            f = order[k]
            for d in range(3):
                for v in range(3):
                    x = tri[f, v, d]
                    if x < bmin[node, d]:
                        bmin[node, d] = x
                    if x > bmax[node, d]:
                        bmax[node, d] = x
                c = cen[f, d]
                if c < cmin[d]:
                    cmin[d] = c
                if c > cmax[d]:
                    cmax[d] = c
        if hi - lo <= leaf:
            start[node] = lo
            count[node] = hi - lo
            continue
        axis = 0
        ext = cmax[0] - cmin[0]
        for d in range(1, 3):
            if cmax[d] - cmin[d] > ext:
                ext = cmax[d] - cmin[d]
                axis = d
        sub = order[lo:hi].copy()
        keys = np.empty(hi - lo)
        for k in range(hi - lo):
            keys[k] = cen[sub[k], axis]
        idx = np.argsort(keys, kind="mergesort")
        for k in range(hi - lo):
            order[lo + k] = sub[idx[k]]
        mid = (lo + hi) // 2
        left = n_nodes
        n_nodes += 2
        child[node] = left
        st_node[sp] = left
        st_lo[sp] = lo
        st_hi[sp] = mid
        sp += 1
        st_node[sp] = left + 1
        st_lo[sp] = mid
        st_hi[sp] = hi
        sp += 1
    return order, bmin[:n_nodes].copy(), bmax[:n_nodes].copy(), child[:n_nodes].copy(), \
        start[:n_nodes].copy(), count[:n_nodes].copy()


@nb.njit(cache=True, inline="always")
def _gap1(p, lo, hi):
    """Squared distance from p to the interval [lo, hi] (0 inside)."""
    x = lo - p
    if x > 0.0:
        return x * x
    x = p - hi
    if x > 0.0:
        return x * x
    return 0.0


@nb.njit(cache=True, inline="always")
def _gap2(px, py, pz, lx, ly, lz, hx, hy, hz):
    """Squared distance from p to the box [l, h] (0 inside)."""
    return _gap1(px, lx, hx) + _gap1(py, ly, hy) + _gap1(pz, lz, hz)


@nb.njit(cache=True, inline="always")
def _box_d2(px, py, pz, bmin, bmax, node):
    """Squared distance from p to BVH node ``node``'s box."""
    return _gap2(px, py, pz, bmin[node, 0], bmin[node, 1], bmin[node, 2],
                 bmax[node, 0], bmax[node, 1], bmax[node, 2])


@nb.njit(cache=True)
def _nearest(px, py, pz, stri, sface, bmin, bmax, child, start, count, best):
    """Nearest triangle to p closer than ``sqrt(best)``: (d2, qx, qy, qz, face), face -1 if none.

    Stack traversal, nearer child first (the left one on a tie), pruning nodes
    whose box is not below the best squared distance so far. The winner is the
    first triangle of that order reaching the least squared distance, so any
    start bound above it gives the same winner.
    """
    bq0 = np.nan
    bq1 = np.nan
    bq2 = np.nan
    bf = -1
    stack = np.empty(_STACK, dtype=np.int64)
    sp = 0
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if _box_d2(px, py, pz, bmin, bmax, node) >= best:
            continue
        c = child[node]
        if c < 0:
            for k in range(start[node], start[node] + count[node]):
                qx, qy, qz, d = _closest_stored(stri, k, px, py, pz)
                if d < best or bf < 0 and d <= best:
                    best = d
                    bq0 = qx
                    bq1 = qy
                    bq2 = qz
                    bf = sface[k]
        else:
            dl = _box_d2(px, py, pz, bmin, bmax, c)
            dr = _box_d2(px, py, pz, bmin, bmax, c + 1)
            if sp + 2 > _STACK:
                # cannot happen for a median-split tree of < 2**100 triangles
                continue
            if dl <= dr:
                if dr < best:
                    stack[sp] = c + 1
                    sp += 1
                if dl < best:
                    stack[sp] = c
                    sp += 1
            else:
                if dl < best:
                    stack[sp] = c
                    sp += 1
                if dr < best:
                    stack[sp] = c + 1
                    sp += 1
    return best, bq0, bq1, bq2, bf


@nb.njit(cache=True, parallel=True)
def _query(points, stri, sface, bmin, bmax, child, start, count, max_d2,
           out_d2, out_q, out_f):
    """Nearest triangle of each point; ``stri`` is ``tri`` in leaf order."""
    for p in nb.prange(points.shape[0]):
        best, bq0, bq1, bq2, bf = _nearest(points[p, 0], points[p, 1], points[p, 2], stri, sface,
                                           bmin, bmax, child, start, count, max_d2)
        out_d2[p] = best
        out_q[p, 0] = bq0
        out_q[p, 1] = bq1
        out_q[p, 2] = bq2
        out_f[p] = bf


# Relative (and absolute, mm^2) margins of the grouped query: far above the
# rounding of a squared distance (~1e-15 relative), far below any real gap.
_TAU = 1e-6
_ALPHA = 1e-16


@nb.njit(cache=True)
def _gather(cx, cy, cz, lim2, stri, bmin, bmax, child, start, count, out_k, out_d):
    """Leaf slots of the triangles within ``sqrt(lim2)`` of c and their distances to c."""
    stack = np.empty(_STACK, dtype=np.int64)
    stack[0] = 0
    sp = 1
    n = 0
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if _box_d2(cx, cy, cz, bmin, bmax, node) > lim2:
            continue
        c = child[node]
        if c < 0:
            for k in range(start[node], start[node] + count[node]):
                qx, qy, qz, d = _closest_stored(stri, k, cx, cy, cz)
                if d <= lim2:
                    out_k[n] = k
                    out_d[n] = math.sqrt(d)
                    n += 1
        elif sp + 2 <= _STACK:
            stack[sp] = c
            stack[sp + 1] = c + 1
            sp += 2
    return n


@nb.njit(cache=True, parallel=True)
def _query_groups(points, goff, nchunk, exact_faces, stri, sface, tbox, plane, bmin, bmax, child,
                  start, count, out_d2, out_q, out_f):
    """Nearest triangle of each point, a group of nearby points at a time.

    For the group's box centre ``c`` (``R``: the farthest point from it) the
    candidates are the triangles within ``d(c) + 2 R`` of ``c``, sorted by that
    distance ``dc``: the nearest triangle of a point ``x`` of the group lies
    within ``d(x) + |x - c| <= d(c) + 2 R`` of ``c`` (``d`` is 1-Lipschitz).
    Each point tests them in order, stops once ``dc - |x - c|`` (a lower bound
    of its distance to the rest) passes its best, and skips a triangle whose
    bounding box or plane is farther than its best (all bounds with margins far
    above rounding). The least squared distance found is the one :func:`_query`
    finds. When another triangle comes within a relative ``_TAU`` of it with a
    different closest point (a shared edge: a tie that :func:`_query` settles
    by its traversal order) the point is queried again with :func:`_nearest`,
    bounded just above it, which gives :func:`_query`'s very triangle; so the
    distances and closest points equal :func:`_query`'s bit for bit. With
    ``exact_faces`` any such tie is queried again (also at a shared vertex,
    where the closest point is the same), and the faces are equal too.
    """
    n_groups = goff.shape[0] - 1
    n_tri = stri.shape[0]
    for ch in nb.prange(nchunk):
        g_lo = ch * n_groups // nchunk
        g_hi = (ch + 1) * n_groups // nchunk
        ck = np.empty(n_tri, dtype=np.int64)
        cd = np.empty(n_tri)
        for g in range(g_lo, g_hi):
            lo = goff[g]
            hi = goff[g + 1]
            if hi <= lo:
                continue
            mn0 = mn1 = mn2 = np.inf
            mx0 = mx1 = mx2 = -np.inf
            for p in range(lo, hi):
                mn0 = min(mn0, points[p, 0])
                mn1 = min(mn1, points[p, 1])
                mn2 = min(mn2, points[p, 2])
                mx0 = max(mx0, points[p, 0])
                mx1 = max(mx1, points[p, 1])
                mx2 = max(mx2, points[p, 2])
            cx = 0.5 * (mn0 + mx0)
            cy = 0.5 * (mn1 + mx1)
            cz = 0.5 * (mn2 + mx2)
            rad = 0.0
            for p in range(lo, hi):
                rad = max(rad, math.sqrt((points[p, 0] - cx) ** 2 + (points[p, 1] - cy) ** 2
                                         + (points[p, 2] - cz) ** 2))
            dc2 = _nearest(cx, cy, cz, stri, sface, bmin, bmax, child, start, count, np.inf)[0]
            lim = (math.sqrt(dc2) + 2.0 * rad) * (1.0 + 4.0 * _TAU) + 1e-7
            n = _gather(cx, cy, cz, lim * lim, stri, bmin, bmax, child, start, count, ck, cd)
            o = np.argsort(cd[:n])
            sk = ck[:n][o]
            sd = cd[:n][o]
            for p in range(lo, hi):
                px = points[p, 0]
                py = points[p, 1]
                pz = points[p, 2]
                # |x - c|, rounded up well past its rounding error
                r = math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2) * (1.0 + _TAU) + 1e-9
                best = np.inf
                second = np.inf
                bq0 = np.nan
                bq1 = np.nan
                bq2 = np.nan
                bk = -1
                for i in range(n):
                    cut = best * (1.0 + 4.0 * _TAU) + 4.0 * _ALPHA
                    lb = sd[i] - r
                    if lb > 0.0 and lb * lb > cut:
                        break
                    k = sk[i]
                    e = _gap2(px, py, pz, tbox[k, 0], tbox[k, 1], tbox[k, 2],
                              tbox[k, 3], tbox[k, 4], tbox[k, 5])
                    if e * (1.0 - _TAU) > cut:
                        continue
                    e = abs(plane[k, 0] * px + plane[k, 1] * py + plane[k, 2] * pz - plane[k, 3]) - 1e-9
                    if e > 0.0 and e * e > cut:
                        continue
                    qx, qy, qz, d = _closest_stored(stri, k, px, py, pz)
                    if d < best:
                        second = best
                        best = d
                        bq0 = qx
                        bq1 = qy
                        bq2 = qz
                        bk = k
                    elif d < second and (exact_faces or qx != bq0 or qy != bq1 or qz != bq2):
                        second = d
                bf = sface[bk] if bk >= 0 else -1
                if bk < 0 or second <= best * (1.0 + _TAU) + _ALPHA:
                    best, bq0, bq1, bq2, bf = _nearest(
                        px, py, pz, stri, sface, bmin, bmax, child, start, count,
                        best * (1.0 + 2.0 * _TAU) + 2.0 * _ALPHA if bk >= 0 else np.inf)
                out_d2[p] = best
                out_q[p, 0] = bq0
                out_q[p, 1] = bq1
                out_q[p, 2] = bq2
                out_f[p] = bf


class MeshQuery:
    """Exact unsigned distance and closest point queries against a triangle mesh.

    Built once per mesh (a median-split bounding volume hierarchy compiled with
    numba); queries run in parallel over points. Used for the fabrication mesh
    of §3.1, ``r_max`` at joint centres (§5.1) and gap checks between parts.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
        Vertex positions (mm).
    faces : (F, 3) array_like of int
        Triangles (vertex indices); orientation and manifoldness do not matter.

    Examples
    --------
    >>> q = MeshQuery(mesh.vertices, mesh.faces)
    >>> d = q.distance(points)             # (N,) float64
    >>> d, closest, face = q.closest(points)
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) == 0:
            raise ValueError("MeshQuery needs at least one triangle")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError("face indices out of range")
        tri = np.ascontiguousarray(v[f])
        if not np.isfinite(tri).all():
            raise ValueError("non-finite vertex coordinates")
        order, self._bmin, self._bmax, self._child, self._start, self._count = _build_bvh(tri, LEAF)
        self._tri = np.ascontiguousarray(tri[order])
        self._face = np.ascontiguousarray(order.astype(np.int64))
        self._tbox = self._plane = None  # bounds of the grouped query (_bounds)
        self.n_faces = int(len(f))

    def closest(self, points: np.ndarray, max_distance: float = np.inf
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface point of each query point.

        Parameters
        ----------
        points : (N, 3) array_like of float
            Query points (mm).
        max_distance : float, optional
            Stop looking beyond this distance: points with nothing closer get
            ``dist = inf``, ``closest = nan`` and ``face_index = -1``.

        Returns
        -------
        dist : (N,) float64
            Exact unsigned distance to the nearest triangle.
        closest_points : (N, 3) float64
            The nearest point on the mesh.
        face_index : (N,) int64
            Index (into the ``faces`` given) of the triangle holding it.
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        n = len(pts)
        d2 = np.empty(n)
        q = np.empty((n, 3))
        fi = np.empty(n, dtype=np.int64)
        md2 = float(max_distance) ** 2 if np.isfinite(max_distance) else np.inf
        if n:
            _query(pts, self._tri, self._face, self._bmin, self._bmax, self._child,
                   self._start, self._count, md2, d2, q, fi)
        d = np.sqrt(d2)
        d[fi < 0] = np.inf
        return d, q, fi

    def _bounds(self):
        """Triangle boxes (lo, hi) and unit planes (n, n·a) in leaf order, made on first use.

        Slivers (edges within 1e-3 rad of parallel) get a zero plane: their
        computed normal is too rough to bound with.
        """
        if self._tbox is None:
            tri = self._tri
            self._tbox = np.ascontiguousarray(np.concatenate([tri.min(axis=1), tri.max(axis=1)], axis=1))
            e1 = tri[:, 1] - tri[:, 0]
            e2 = tri[:, 2] - tri[:, 0]
            nrm = np.cross(e1, e2)
            ln = np.linalg.norm(nrm, axis=1)
            ok = ln > 1e-3 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
            nrm = np.where(ok[:, None], nrm / np.where(ok, ln, 1.0)[:, None], 0.0)
            off = np.einsum("ij,ij->i", nrm, tri[:, 0])
            self._plane = np.ascontiguousarray(np.concatenate([nrm, off[:, None]], axis=1))
        return self._tbox, self._plane

    def closest_grouped(self, points: np.ndarray, offsets: np.ndarray, *, faces: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`closest` for points that come in spatially compact groups, bit for bit.

        Group ``g`` is ``points[offsets[g]:offsets[g + 1]]`` (e.g. a lattice
        block of a few hundred points a few mm wide). Each group gathers once
        the triangles that can be nearest to any of its points; every point
        then tests only those, nearest first (see :func:`_query_groups`). Any
        grouping gives the same distances and closest points as
        :meth:`closest` (ties between triangles are settled by its traversal);
        compact groups are what makes it fast (the 8**3 blocks of the scale
        axis lattice).

        Parameters
        ----------
        points : (N, 3) array_like of float
            Query points (mm).
        offsets : (G + 1,) array_like of int
            Group boundaries: non-decreasing from 0 to N.
        faces : bool, keyword-only
            Also make ``face_index`` equal :meth:`closest`'s where several
            triangles share the closest point (a vertex); this re-queries
            those points. Without it ``face_index`` is a
            triangle holding the closest point.

        Returns
        -------
        dist, closest_points, face_index
            As :meth:`closest` (without ``max_distance``).
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        n = len(pts)
        goff = np.ascontiguousarray(np.asarray(offsets, dtype=np.int64).reshape(-1))
        if len(goff) == 0 or goff[0] != 0 or goff[-1] != n or (np.diff(goff) < 0).any():
            raise ValueError("offsets must rise from 0 to the number of points")
        d2 = np.empty(n)
        q = np.empty((n, 3))
        fi = np.empty(n, dtype=np.int64)
        n_groups = len(goff) - 1
        if n:
            tbox, plane = self._bounds()
            nchunk = max(1, min(n_groups, 8 * nb.get_num_threads()))
            _query_groups(pts, goff, nchunk, bool(faces), self._tri, self._face, tbox, plane,
                          self._bmin, self._bmax, self._child, self._start, self._count, d2, q, fi)
        d = np.sqrt(d2)
        d[fi < 0] = np.inf
        return d, q, fi

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact unsigned distance (mm) from each point to the nearest triangle, (N,) float64."""
        return self.closest(points)[0]
