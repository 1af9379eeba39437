"""Resolving joint-joint collisions by shrinking joints, excluding one only when needed (§5.4).

Joint hulls that are optimised one by one for strength (§5.2) may overlap when
joint locations are close (Fig. 2 right, Fig. 10). Moving joint centres would
change the articulation's meaning, so the centres never move; instead the
joints' radii r_max are reduced and the joints re-optimised, and a joint is
excluded only when a collision group cannot be resolved otherwise.

The procedure (§5.4, Fig. 10):

1. The initial hulls come from the joints' optimised parameters at their
   inscribed radius r_max (§5.1-5.3). Two joints *collide* when their hulls,
   inflated by d/2, overlap (the caller's ``collide``; bounding spheres cull
   first, so the exact test runs only on near pairs).
2. Joints are the nodes of the *collision graph*, collisions its edges; its
   connected components of order > 1 are the *collision groups*, pushed onto
   the *collision stack* with history ``(k,)``.
3. While the stack is not empty, pop a group and repeatedly shrink r_max of its
   strongest member (largest minimal critical area; ties: lower index),
   re-optimise it (``make``) and re-check its collisions, until

   * a collision of that joint with a group member got resolved: the group,
     without its resolved edges and nodes, is done, pushed back (one
     component) or split into subgroups ``history + (j,)`` (several);
   * the joint becomes infeasible (``make`` gives no hull: below A_min, no
     feasible parameters, no local cut), or
   * it collides with a hull outside the group (an *outside collision*).

   In the last two cases the group cannot be resolved without excluding a
   joint: the member with the highest ``priority`` (the user's
   ``JointSpec.exclude_priority``), else the one that was weakest after
   initialisation (smallest minimal critical area; among equally weak ones
   the one with the most collisions, :func:`_to_exclude`), is excluded; every group
   descended from the same original group k is popped, and the original group
   k, with its members' radii reset to their initial values and without the
   excluded joint, is pushed back (its collisions are re-computed, so it may
   come back as several subgroups).

Shrink step: ``max(SHRINK_FRACTION * r_max, min_step)``; where that step
makes the joint infeasible, the smallest feasible r_max at least ``min_step``
below the current one is found by bisection first (see :func:`_shrink`), so
the step's coarseness never excludes a joint that a finer step would keep.

Termination: radii only decrease between resets, each shrink by at least
``min_step`` > 0, and a radius ≤ 0 counts as infeasible, so between two
exclusions there are at most Σ r_max / min_step shrinks; every reset follows
an exclusion, which is permanent, so there are at most n resets. Pops that do
not shrink either finish a group or replace it by strictly smaller ones. Outside
collisions are never merged into a group (that could cycle, §5.4). The process
is deterministic: a LIFO stack, groups ordered by their smallest member, and
every choice broken by the joint's index.

Two steps after the stack is empty go beyond the paper. A final check tests
all pairs of kept hulls again (a hull that grows when its r_max shrinks could,
in principle, reach one that was no longer checked); a pair that still collides
loses its weaker joint, and a warning is logged. Then every excluded joint is
tried again, strongest first, at its initial r_max and shrinking down to
infeasibility, against the final hulls (which stay as they are): one that
collides with none is *re-admitted*. Exclusions follow the paper's heuristic
(the weakest member), which in a chain can drop an end joint and later its
neighbour too, after which the first would have fitted; re-admission keeps it.
Both steps are finite (one try per joint, each shrink at least ``min_step``).
"""

from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

log = logging.getLogger(__name__)

#: Each shrink step reduces r_max by this fraction of its current value ...
SHRINK_FRACTION = 0.05
#: ... and by at least this many mm (the grid adapter uses half a voxel, the
#: resolution below which the lattice collision test cannot tell radii apart).
MIN_STEP_MM = 0.01

Hull = Any
#: ``make(index, r_max) -> (hull or None, reason)``: the joint re-optimised at r_max.
Make = Callable[[int, float], "tuple[Hull | None, str]"]


@dataclass
class JointOutcome:
    """What the resolution did to one joint (mm, mm²).

    ``status`` is ``"free"`` (never in a collision), ``"resolved"`` (in a
    collision group and kept, r_max possibly reduced), ``"excluded"``, or
    ``"readmitted"`` (excluded, then put back once the resolution was done).
    ``group`` is the history of the collision group the joint was in (the
    original group ``(k,)`` for kept joints, the group at the time of exclusion
    for excluded ones; None for free joints).
    """

    index: int
    r_max_initial: float
    r_max: float
    min_area_initial: float
    min_area: float
    status: str = "free"
    group: tuple[int, ...] | None = None
    reason: str = ""

    @property
    def shrunk(self) -> bool:
        return self.r_max < self.r_max_initial


@dataclass
class Resolution:
    """Result of :func:`resolve_collisions`: final hulls (None where excluded) and a trace."""

    hulls: list
    joints: list[JointOutcome]
    groups: int = 0
    shrinks: int = 0
    resets: int = 0
    collision_tests: int = 0
    #: (event, group history, joint, detail) in order: "shrink", "resolved", "split",
    #: "complete", "infeasible", "outside", "exclude", "reset", "readmit"
    events: list[tuple] = field(default_factory=list)

    @property
    def kept(self) -> list[int]:
        return [o.index for o in self.joints if o.status != "excluded"]

    @property
    def excluded(self) -> list[int]:
        return [o.index for o in self.joints if o.status == "excluded"]


def _components(nodes: Sequence[int], edges: set[tuple[int, int]]) -> list[list[int]]:
    """Connected components of order > 1, each sorted, ordered by their smallest node."""
    adj: dict[int, list[int]] = {i: [] for i in nodes}
    for a, b in edges:
        adj[a].append(b)
        adj[b].append(a)
    seen: set[int] = set()
    out = []
    for i in sorted(nodes):
        if i in seen or not adj[i]:
            continue
        comp, todo = [], [i]
        seen.add(i)
        while todo:
            x = todo.pop()
            comp.append(x)
            for y in adj[x]:
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
        out.append(sorted(comp))
    return out


class _Collider:
    """Bounding-sphere culling in front of the exact test, with results cached by radii."""

    def __init__(self, collide, bound):
        self.collide = collide
        self.bound = bound
        self.cache: dict[tuple, bool] = {}
        self.tests = 0

    def sphere(self, h):
        c, r = self.bound(h)
        return np.asarray(c, dtype=np.float64), float(r)

    def __call__(self, i, hi, ri, j, hj, rj) -> bool:
        if i > j:
            i, hi, ri, j, hj, rj = j, hj, rj, i, hi, ri
        key = (i, ri, j, rj)
        hit = self.cache.get(key)
        if hit is None:
            (ca, ra), (cb, rb) = self.sphere(hi), self.sphere(hj)
            if np.linalg.norm(ca - cb) > ra + rb:
                hit = False
            else:
                self.tests += 1
                hit = bool(self.collide(hi, hj))
            self.cache[key] = hit
        return hit

    def near_pairs(self, idx: Sequence[int], hulls) -> list[tuple[int, int]]:
        """Pairs whose bounding spheres overlap (k-d tree: cost grows with near pairs)."""
        from scipy.spatial import cKDTree

        idx = list(idx)
        if len(idx) < 2:
            return []
        sph = [self.sphere(hulls[i]) for i in idx]
        cen = np.array([s[0] for s in sph])
        rad = np.array([s[1] for s in sph])
        pairs = cKDTree(cen).query_pairs(2 * float(rad.max()), output_type="ndarray")
        out = []
        for a, b in pairs:
            if np.linalg.norm(cen[a] - cen[b]) <= rad[a] + rad[b]:
                out.append((min(idx[a], idx[b]), max(idx[a], idx[b])))
        return sorted(out)


def resolve_collisions(hulls: Sequence[Hull], *, make: Make, collide: Callable[[Hull, Hull], bool],
                       bound: Callable[[Hull], tuple], strength: Callable[[Hull], float],
                       radius: Callable[[Hull], float], priority: Sequence[float] | None = None,
                       names: Sequence[str] | None = None, shrink: float = SHRINK_FRACTION,
                       min_step: float = MIN_STEP_MM) -> Resolution:
    """Resolve joint-joint collisions of ``hulls`` as §5.4 describes (module docstring).

    Parameters
    ----------
    hulls : sequence
        The initial joint hulls (feasible joints at their inscribed r_max).
    make : callable
        ``make(i, r_max) -> (hull, reason)``: joint ``i`` re-optimised at the
        smaller radius; ``(None, reason)`` when it becomes infeasible.
    collide : callable
        ``collide(a, b) -> bool``: the two hulls, inflated by d/2, overlap.
    bound : callable
        ``bound(h) -> (centre (3,), radius)``: a sphere containing the inflated hull.
    strength : callable
        Minimal critical area of a hull's joint (mm²).
    radius : callable
        A hull's r_max (mm).
    priority : sequence of float, optional
        Exclusion priority per joint (higher = excluded first); ties go to the
        joint that was weakest after initialisation.
    names : sequence of str, optional
        Joint names for the reasons (default ``joint <i>``).
    shrink, min_step : float
        A shrink step takes ``max(shrink * r_max, min_step)`` off r_max.

    Returns
    -------
    Resolution
    """
    if not (0 < shrink < 1):
        raise ValueError(f"`shrink` must be in (0, 1), got {shrink}")
    if not (min_step > 0 and math.isfinite(min_step)):
        raise ValueError(f"`min_step` must be > 0 mm, got {min_step}")
    n = len(hulls)
    prio = [0.0] * n if priority is None else [float(p) for p in priority]
    if len(prio) != n:
        raise ValueError(f"`priority` has {len(prio)} entries for {n} hulls")
    name = (lambda i: f"joint {i}") if names is None else (lambda i: str(names[i]))
    init = list(hulls)
    cur = list(hulls)
    r0 = [float(radius(h)) for h in hulls]
    r = list(r0)
    a0 = [float(strength(h)) for h in hulls]
    area = list(a0)
    active = [True] * n
    out = [JointOutcome(i, r0[i], r0[i], a0[i], a0[i]) for i in range(n)]
    res = Resolution(cur, out)
    col = _Collider(collide, bound)

    def hit(i: int, j: int) -> bool:
        return col(i, cur[i], r[i], j, cur[j], r[j])

    def edges_among(members: Sequence[int]) -> set[tuple[int, int]]:
        return {(a, b) for a, b in col.near_pairs(members, cur) if hit(a, b)}

    stack: list[tuple[tuple[int, ...], list[int]]] = []

    def push_components(hist: tuple[int, ...], comps: list[list[int]]) -> None:
        if len(comps) == 1:
            stack.append((hist, comps[0]))
            return
        res.events.append(("split", hist, None, [tuple(c) for c in comps]))
        for j in reversed(range(len(comps))):
            stack.append((hist + (j,), comps[j]))

    roots = _components(range(n), edges_among(range(n)))
    res.groups = len(roots)
    for k in reversed(range(len(roots))):
        stack.append(((k,), roots[k]))
        for i in roots[k]:
            out[i].status, out[i].group = "resolved", (k,)

    while stack:
        hist, members = stack.pop()
        comps = _components(members, edges_among(members))
        if not comps:
            res.events.append(("complete", hist, None, None))
            continue
        if len(comps) > 1 or comps[0] != members:
            push_components(hist, comps)
            continue
        mset = set(members)
        while True:
            s = max(members, key=lambda i: (area[i], -i))  # the strongest member now
            before = {t for t in members if t != s and hit(s, t)}
            r_new, h_new, why = _shrink(make, s, r[s], shrink, min_step)
            res.shrinks += 1
            if h_new is None:
                outcome = ("infeasible", f"shrinking {name(s)} to r_max = {r_new:.3f} mm made it "
                           f"infeasible ({why})")
                break
            cur[s], r[s], area[s] = h_new, r_new, float(strength(h_new))
            res.events.append(("shrink", hist, s, r_new))
            outside = [t for t in range(n) if active[t] and t not in mset and hit(s, t)]
            if outside:
                outcome = ("outside", f"shrinking {name(s)} made it collide with {name(outside[0])} "
                           "outside the group")
                break
            after = {t for t in before if hit(s, t)}
            if before - after:
                outcome = ("resolved", sorted(before - after))
                break
        kind, detail = outcome
        res.events.append((kind, hist, s, detail))
        if kind == "resolved":
            comps = _components(members, edges_among(members))
            if comps:
                push_components(hist, comps)
            else:
                res.events.append(("complete", hist, None, None))
            continue
        # unresolvable without an exclusion: drop one member, reset the original group
        e = _to_exclude(members, prio, a0, lambda i: sum(hit(i, t) for t in members if t != i))
        active[e] = False
        cur[e] = None
        why = ("its exclusion priority is the highest in the group" if prio[e] > min(prio[i] for i in members)
               else "it was the weakest member after initialisation")
        out[e].status, out[e].group = "excluded", hist
        out[e].reason = f"collision group {_hist(hist)}: {detail}; excluded because {why}"
        res.events.append(("exclude", hist, e, kind))
        k = hist[0]
        stack = [g for g in stack if g[0][0] != k]
        orig = [i for i in roots[k] if active[i]]
        for i in orig:
            cur[i], r[i], area[i] = init[i], r0[i], a0[i]
        res.resets += 1
        res.events.append(("reset", (k,), None, tuple(orig)))
        comps = _components(orig, edges_among(orig))
        if comps:
            push_components((k,), comps)

    # safety net (module docstring): no two kept hulls may collide
    left = [i for i in range(n) if active[i]]
    for a, b in sorted(edges_among(left)):
        if not (active[a] and active[b]):
            continue
        e = min((a, b), key=lambda i: (-prio[i], area[i], i))
        o = b if e == a else a
        log.warning("%s still collides with %s after the resolution; excluding it", name(e), name(o))
        active[e] = False
        cur[e] = None
        out[e].status = "excluded"
        out[e].reason = f"still collides with {name(o)} after the resolution (safety check)"
        res.events.append(("exclude", out[e].group, e, "final check"))
    # re-admission (module docstring): an excluded joint that now fits is put back
    for e in sorted((i for i in range(n) if not active[i]), key=lambda i: (prio[i], -a0[i], i)):
        h, re, why = init[e], r0[e], ""
        others = [t for t in range(n) if active[t]]
        while h is not None:
            cur[e], r[e] = h, re
            if not any(hit(e, t) for t in others):
                break
            re, h, why = _shrink(make, e, re, shrink, min_step)
        if h is None:
            cur[e] = None
            continue
        active[e] = True
        area[e] = float(strength(h))
        out[e].status = "readmitted"
        out[e].reason = f"{out[e].reason}; re-admitted at r_max = {re:.3f} mm: it no longer collides"
        res.events.append(("readmit", out[e].group, e, re))
    res.hulls = cur
    for i in range(n):
        if active[i]:
            out[i].r_max, out[i].min_area = r[i], area[i]
    res.collision_tests = col.tests
    return res


#: Initial minimal areas within this fraction of the weakest count as equally weak.
WEAK_TIE = 0.01


def _to_exclude(members, prio, a0, degree) -> int:
    """The group member to exclude (§5.4): highest priority, then weakest after initialisation.

    The paper does not say how ties are broken; joints within ``WEAK_TIE`` of
    the weakest count as tied, and of those the one with the most collisions
    in the group goes (in a chain of equal joints the middle one, whose
    exclusion resolves two collisions), then the lower index.
    """
    top = max(prio[i] for i in members)
    cand = [i for i in members if prio[i] == top]
    weakest = min(a0[i] for i in cand)
    tied = [i for i in cand if a0[i] <= weakest + WEAK_TIE * abs(weakest)]
    return max(tied, key=lambda i: (degree(i), -i))


def _shrink(make: Make, i: int, r: float, shrink: float, min_step: float):
    """One shrink step of joint i from r_max = r: ``(r_new, hull or None, reason)``.

    The step is ``max(shrink * r, min_step)``; when the joint is infeasible
    there, the smallest feasible radius between ``r - step`` and
    ``r - min_step`` is searched by bisection (to ``min_step``), so that a
    coarse step does not declare a joint infeasible that a smaller one would
    have kept (feasibility is monotone in r_max for the joints of §5.2).
    """
    step = max(shrink * r, min_step)
    lo = r - step
    h, why = make(i, lo) if lo > 0 else (None, "r_max reached 0")
    if h is not None:
        return lo, h, why
    hi = r - min_step
    if hi <= 0:
        return lo, None, why
    h_hi, why_hi = make(i, hi)
    if h_hi is None:
        return hi, None, why_hi
    lo = max(lo, 0.0)
    while hi - lo > min_step:
        mid = 0.5 * (lo + hi)
        h_mid, _ = make(i, mid)
        if h_mid is None:
            lo = mid
        else:
            hi, h_hi = mid, h_mid
    return hi, h_hi, ""


def _hist(hist) -> str:
    return "C" + ".".join(str(x) for x in hist) if hist else "-"


def naive_resolution(hulls: Sequence[Hull], *, collide: Callable[[Hull, Hull], bool],
                     bound: Callable[[Hull], tuple], strength: Callable[[Hull], float],
                     priority: Sequence[float] | None = None) -> list[int]:
    """The paper's "first naive approach" (§5.4): remove joints until no collision is left.

    Joints are kept strongest first (lowest exclusion priority first) at their
    initial size; one that collides with a kept joint is removed. Returns the
    kept indices, sorted.
    """
    n = len(hulls)
    prio = [0.0] * n if priority is None else [float(p) for p in priority]
    col = _Collider(collide, bound)
    order = sorted(range(n), key=lambda i: (prio[i], -float(strength(hulls[i])), i))
    kept: list[int] = []
    for i in order:
        if not any(col(i, hulls[i], 0.0, j, hulls[j], 0.0) for j in kept):
            kept.append(i)
    return sorted(kept)


# ----------------------------------------------------------------- fabrication grid adapter
def grid_resolver(grid, specs: Sequence, *, d: float, a_min: float,
                  bump_radius: float | None = None):
    """The callables :func:`resolve_collisions` needs for :class:`~sdfjoint.carving.hulls.JointHull` s.

    ``specs[i]`` is joint i's :class:`~sdfjoint.joints.settings.JointSpec`. Joints are
    re-optimised with :func:`~sdfjoint.joints.ball.design_joint` at the shrunk r_max
    (centre and orientation unchanged) and their zone rebuilt; a zone that
    cannot be cut (:class:`~sdfjoint.carving.hulls.ZoneError`) counts as infeasible.
    Collisions are :func:`hulls_collide` (the criterion of
    :func:`~sdfjoint.carving.hulls.joints_collide`, coarse to fine) with inflation d/2.
    A hull's inflated bounding box and parameter row are computed once and
    kept for every test it takes part in (a hull does not change once built).
    Returns a dict of keyword arguments (``make`` needs ``hulls`` bound: pass
    it as ``make=kw["make_for"](hulls)``).
    """
    from dataclasses import replace

    from .hulls import JointHull, ZoneError
    from ..joints import design_joint

    # id(hull) -> (weak reference to it, its box inflated by d/2, its parameter row);
    # an entry goes with its hull (a shrunk joint's old hull is not kept alive)
    memo: dict[int, tuple] = {}

    def of(h):
        key = id(h)
        e = memo.get(key)
        if e is None or e[0]() is not h:
            e = memo[key] = (weakref.ref(h, lambda _, key=key: memo.pop(key, None)), h.aabb(margin=d / 2),
                             h.params())
        return e

    def make_for(hulls):
        def make(i: int, r_max: float):
            loc = replace(hulls[i].location, r_max=float(r_max))
            j = design_joint(specs[i], float(r_max), d, a_min=a_min, bump_radius=bump_radius)
            if not j.feasible:
                return None, j.reason
            try:
                return JointHull.build(grid, loc, j), ""
            except ZoneError as exc:
                return None, str(exc)
        return make

    def bound(h):
        lo, hi = of(h)[1]
        return (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)

    def collide(a, b):
        ea, eb = of(a), of(b)
        return hulls_collide(grid, a, b, inflate=d / 2, boxes=(ea[1], eb[1]), params=(ea[2], eb[2]))

    return {"make_for": make_for, "bound": bound, "collide": collide,
            "strength": lambda h: h.joint.min_area, "radius": lambda h: h.location.r_max}


def resolve_on_grid(grid, hulls: Sequence, specs: Sequence, *, d: float, a_min: float,
                    names: Sequence[str] | None = None, shrink: float = SHRINK_FRACTION,
                    min_step: float | None = None, bump_radius: float | None = None) -> Resolution:
    """§5.4 on the fabrication grid: :func:`resolve_collisions` with :func:`grid_resolver`.

    ``min_step`` defaults to half a voxel. Exclusion priorities come from
    ``specs[i].exclude_priority``.
    """
    kw = grid_resolver(grid, specs, d=d, a_min=a_min, bump_radius=bump_radius)
    return resolve_collisions(hulls, make=kw["make_for"](hulls), collide=kw["collide"],
                              bound=kw["bound"], strength=kw["strength"], radius=kw["radius"],
                              priority=[s.exclude_priority for s in specs],
                              names=names, shrink=shrink,
                              min_step=grid.voxel / 2 if min_step is None else min_step)


def naive_on_grid(grid, hulls: Sequence, specs: Sequence, *, d: float) -> list[int]:
    """:func:`naive_resolution` on the fabrication grid (for comparisons)."""
    kw = grid_resolver(grid, specs, d=d, a_min=0.0)
    return naive_resolution(hulls, collide=kw["collide"], bound=kw["bound"], strength=kw["strength"],
                            priority=[s.exclude_priority for s in specs])


# ------------------------------------------------------ coarse-to-fine overlap test
#: Lipschitz bound used on the cell radius when pruning coarse cells. The hulls'
#: fields are exact distances but for the zone's trilinear look-up: its samples are
#: a discrete signed EDT (edt(outside) - edt(inside)), whose neighbours differ by up
#: to two steps across the zone's boundary, so each axis' slope is at most 2 and the
#: gradient at most 2 sqrt(3).
_LIPSCHITZ = 2.0 * math.sqrt(3.0)


def hulls_collide(grid, a, b, *, inflate: float, boxes=None, params=None) -> bool:
    """True when two joint volumes (hull ∪ S(c, r_max)), inflated, overlap inside the body (§5.4).

    The criterion is that of :func:`sdfjoint.carving.hulls.joints_collide`: on a lattice
    of spacing 2 voxels inside the inflated boxes' intersection, some point has
    both volumes' signed distances below ``inflate + tol`` and the fabrication
    grid's (nearest voxel) below ``tol``, tol = half the lattice diagonal. It is
    evaluated coarse to fine: a cell of radius ρ is refined only while both
    distances at its centre are below ``inflate + tol + L ρ`` and the grid's
    below ``tol + L ρ + voxel·√3``, L = 2√3 (``_LIPSCHITZ``) (the distances are Lipschitz, so no cell
    holding a hit is pruned). The cells are walked depth first (in parallel over
    the coarsest ones) and the walk stops at the first hit, so the cost grows with
    the volume near both hulls' surfaces instead of the boxes', and an overlap is
    found without refining all of it.

    ``boxes`` (the two hulls' ``aabb(margin=inflate)``) and ``params`` (their
    ``params()``), when given, save recomputing them.
    """
    from .hulls import box_overlap, overlap_box

    box = overlap_box(a, b, inflate) if boxes is None else box_overlap(*boxes)
    if box is None:
        return False
    lo, hi = box
    step = 2.0 * grid.voxel
    tol = 0.5 * math.sqrt(3.0) * step
    thr = inflate + tol
    nfine = int(np.ceil((hi - lo).max() / step)) + 1
    level = max(0, int(math.ceil(math.log2(max(nfine, 1) / 4.0))))
    size = step * 2 ** level
    n0 = np.maximum(np.ceil((hi - lo + step) / size).astype(np.int64), 1)
    ijk = np.stack(np.meshgrid(*(np.arange(m) for m in n0), indexing="ij"), axis=-1).reshape(-1, 3)
    # cell centres chosen so that level 0 centres are lo + i * step
    roots = np.ascontiguousarray(lo - 0.5 * step + (ijk + 0.5) * size)
    hv = 0.5 * math.sqrt(3.0) * grid.voxel
    # per level l: the thresholds of a cell of size step * 2**l, and its children's offset
    thr_l = np.empty(level + 1)
    ftol_l = np.empty(level + 1)
    off_l = np.zeros(level + 1)
    thr_l[0], ftol_l[0] = thr, tol
    for lv in range(level, 0, -1):
        rho = _LIPSCHITZ * 0.5 * math.sqrt(3.0) * size
        thr_l[lv], ftol_l[lv] = thr + rho, tol + rho + 2 * hv
        size /= 2
        off_l[lv] = 0.5 * size
    pa, pb = (a.params(), b.params()) if params is None else params
    return bool(_collide_walk(grid.index, grid.tile, grid.bricks, np.float32(grid.band), grid.origin,
                              grid.voxel, roots, level, thr_l, ftol_l, off_l, lo - 1e-9, hi + 1e-9,
                              pa, a.zone.sdf, pb, b.zone.sdf))


import numba as _nb  # noqa: E402

from . import _kernels as _ck  # noqa: E402
from ..grid import _kernels as _gk  # noqa: E402


@_nb.njit(cache=True, inline="always")
def _cell_hit(index, tile, bricks, band, origin, voxel, x, y, z, pa, za, pb, zb, thr, ftol):
    """Both joint volumes below ``thr`` and the grid's nearest voxel below ``ftol`` at (x, y, z)."""
    if _ck.joint_volume_sdf_point(pa, za, x, y, z) >= thr:
        return False
    if _ck.joint_volume_sdf_point(pb, zb, x, y, z) >= thr:
        return False
    f = _gk.voxel_value(index, tile, bricks, band, int(round((x - origin[0]) / voxel)),
                        int(round((y - origin[1]) / voxel)), int(round((z - origin[2]) / voxel)))
    return f < ftol


@_nb.njit(cache=True, parallel=True)
def _collide_walk(index, tile, bricks, band, origin, voxel, roots, level, thr_l, ftol_l, off_l, blo, bhi,
                  pa, za, pb, zb):
    """Depth-first coarse-to-fine search for a hit of :func:`hulls_collide` from cells ``roots``
    of level ``level``; a level-0 cell counts only inside the box [blo, bhi]."""
    found = np.zeros(1, dtype=np.int64)
    for r in _nb.prange(roots.shape[0]):
        if found[0]:
            continue
        cap = 8 * (level + 1)
        sx = np.empty(cap)
        sy = np.empty(cap)
        sz = np.empty(cap)
        sl = np.empty(cap, dtype=np.int64)
        sx[0], sy[0], sz[0], sl[0] = roots[r, 0], roots[r, 1], roots[r, 2], level
        sp = 1
        while sp > 0 and not found[0]:
            sp -= 1
            x, y, z, lv = sx[sp], sy[sp], sz[sp], sl[sp]
            if lv == 0:
                if (x < blo[0] or y < blo[1] or z < blo[2] or x > bhi[0] or y > bhi[1] or z > bhi[2]):
                    continue
                if _cell_hit(index, tile, bricks, band, origin, voxel, x, y, z, pa, za, pb, zb,
                             thr_l[0], ftol_l[0]):
                    found[0] = 1
                continue
            if not _cell_hit(index, tile, bricks, band, origin, voxel, x, y, z, pa, za, pb, zb,
                             thr_l[lv], ftol_l[lv]):
                continue
            h = off_l[lv]
            for q in range(8):
                sx[sp] = x + h * (1.0 if q & 4 else -1.0)
                sy[sp] = y + h * (1.0 if q & 2 else -1.0)
                sz[sp] = z + h * (1.0 if q & 1 else -1.0)
                sl[sp] = lv - 1
                sp += 1
    return found[0] > 0
