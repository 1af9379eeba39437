"""A hinge that bends like a knee: the cut-away clevis (beyond the paper; areas as in §5.2).

The paper's hinge (:mod:`sdfjoint.joints.hinge`) keeps the child's whole body
above a plane that each swing tilts, so its swings stay below 90°. A knee or
an elbow bends 120–150°. Here both parts are cut away on the bend side, as a
folding knee is, and the fork's prongs are rounded about the pin, so the child
swings to γf ≥ 135° forward.

Geometry. Joint frame [a, n, f] (:func:`sdfjoint.joints.frame.joint_frame`);
local x along the hinge axis a, y along f (the bend side), z along n (parent to
child), ρ = sqrt(y² + z²), φ = atan2(y, z) the angle from n towards f. The
child turns about a: ψ > 0 tilts n towards f (forward swing γf), ψ < 0 back
(γb). Parameters (R, r, b) as eq. 5's: slot radius R, the knuckle's hole r,
slot width b; pin radius p = r − d, knuckle and prong-end radius L = R − d.

* **child sector** C = {φ_b <= φ <= φ_f}, φ_f = 90° − γf/2, φ_b = −(90° − γb/2);
  **parent sector** P, its mirror image in z = 0 (90° + γf/2 <= φ <= 270° − γb/2).
  Each is convex (angle 180° − (γf + γb)/2) and eroded by d/2: C', P'.
  Turned by ψ in [−γb, γf] the child's sector stays in the angles between
  P's faces, its eroded faces at least d from P''s: at ψ = γf the front faces
  lie parallel, d apart; at −γb the back faces.
* **parent keeps** PK = (P' \\ S) ∪ {ρ <= p} ∪ E: the slot S = {|x| < b/2, ρ < R}
  is cut from the parent's sector, the pin crosses the slot, and the prongs'
  ends E = {|x| >= b/2, ρ <= L} are round about the pin and hold it.
* **child keeps** CK = (C' ∩ {ρ >= R}) ∪ ({|x| <= b/2 − d} ∩ {ρ >= r} ∩ ({ρ <= L} ∪ C')):
  its sector beyond the slot's radius, and between the prongs the knuckle
  (the ring r <= ρ <= L) joined to the sector.

Turning keeps ρ: the knuckle turns in the slot (d from the pin radially, d from
the prongs' faces axially), the child's sector beyond R turns round the prongs'
ends (d radially) and between P''s faces. So the child turns freely over
[−γb, γf]; past either end its face meets the parent's at the body's edge
first (``contact_radius`` r_max). Pushed, the pin's play d in its hole and the
faces' d along a hold it (``capture_play``, as the paper's hinge). The cut
reaches up the child to where C' covers the body's radius and down the parent
to where P' does (``zone_z_top``, ``zone_z_lo``): a V-notch of opening
angle γf on the bend side. Friction bumps (§5.3) sit on the knuckle's rim
under the parent's sector and rub the slot's wall over the first part of
the swing (``bump_centres``).

Critical areas (mm², sections are planes z = z0, the body the paper's disc
of radius r_max about n, as for the hinge's A3):

* **A1** — the pin in double shear: ``2 π p²`` (planes x = ±(b/2 − d/2)).
* **A2** — the knuckle's ring at z0 = 0, ``2 (b − 2d)(L − r)`` (C' does not
  reach z = 0: its eroded apex lies above the axis).
* **A3** — the fork: ``min over −R <= z0 <= 0`` of the parent's section
  S_P(z0). Between the prongs it keeps P'(z0) outside the slot's chord
  |y| < sqrt(R² − z0²) and the pin's chord |y| <= sqrt(p² − z0²); beside the
  slot P'(z0) ∪ {|y| <= sqrt(L² − z0²)} (the prongs' round ends). P'(z0) is an
  interval of y (two half-planes at height z0); each piece is a strip of the
  disc integrated in closed form (:func:`_strip_area`). Below −R the section
  only grows (P'(z0) widens, the slot and the ends are passed).
* **A4** — the child: ``min over 0 <= z0 <= R`` of the child's section
  S_C(z0): between the prongs C'(z0) ∪ the ring's chords, less the hole's
  chord; beside the knuckle C'(z0) less the chord |y| < sqrt(R² − z0²). S_C(0)
  is A2, so A4 <= A2; above R it only grows.

A3 and A4 are the parent and child losing their sectors' wedges: a swing γf
costs each part a wedge γf/2 of its section near the axis, which is what a
fold of 135° must cost with the axis on the limb's centre line.

Constraints: those of eq. 5 (r > d, R > d + r, r_max² > (b/2)² + R², b > 2d),
swings 0 <= γf, γb <= 160° (the sectors keep an angle of 180° − (γf + γb)/2 > 0; a
swing of 0 keeps that face on the plane z = 0).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import SettingsError
from .hinge import PinnedHinge, _params_uv, hinge_turns, pin_play, rim_bumps
from . import _row
from .registry import KERNEL_DEEP_HINGE, register_joint

#: the largest forward swing a deep hinge is designed for (the sectors must keep an angle)
MAX_SWING_DEG = 160.0
#: friction bumps on the knuckle's rim when the joint settings do not say (§5.3)
DEFAULT_BUMPS = 3
#: samples of z0 per level of the nested search for A3's and A4's planes, and levels
_Z_SAMPLES = 7
_Z_LEVELS = 3


def _faces(d: float, gamma_f, gamma_b):
    """(sin, cos) of φ_f and φ_b's complements: the child sector's eroded faces as y-bounds.

    At height z the eroded child sector C' is ``c1(z) <= y <= c2(z)`` with
    ``c2 = (z sin φ_f − d/2) / cos φ_f`` and ``c1 = (d/2 + z sin φ_b) / cos φ_b``.
    """
    pf = 0.5 * math.pi - 0.5 * np.maximum(np.asarray(gamma_f, dtype=np.float64), 1e-9)
    pb = -(0.5 * math.pi - 0.5 * np.maximum(np.asarray(gamma_b, dtype=np.float64), 1e-9))
    return np.sin(pf), np.cos(pf), np.sin(pb), np.cos(pb)


def child_interval(z, d: float, gamma_f, gamma_b):
    """(c1, c2): the eroded child sector C' at height z is c1 <= y <= c2 (empty when c1 >= c2)."""
    sf, cf, sb, cb = _faces(d, gamma_f, gamma_b)
    z = np.asarray(z, dtype=np.float64)
    return (0.5 * d + z * sb) / cb, (z * sf - 0.5 * d) / cf


def _edge_integral(x, r_max: float):
    """∫_0^x sqrt(r_max² − t²) dt for 0 <= x <= r_max."""
    x = np.clip(x, 0.0, r_max)
    return 0.5 * (x * np.sqrt(np.maximum(r_max * r_max - x * x, 0.0))
                  + r_max * r_max * np.arcsin(np.clip(x / r_max, -1.0, 1.0)))


def _capped(t, x1, x2, r_max: float):
    """M(t) = ∫_{x1}^{x2} min(Y(x), t) dx, Y(x) = sqrt(r_max² − x²), for t >= 0 and 0 <= x1 <= x2."""
    t = np.clip(t, 0.0, r_max)
    xt = np.sqrt(np.maximum(r_max * r_max - t * t, 0.0))  # Y(x) >= t for x <= xt
    x1 = np.clip(x1, 0.0, r_max)
    x2 = np.clip(x2, x1, r_max)
    flat = t * np.maximum(np.minimum(x2, xt) - x1, 0.0)
    lo = np.minimum(np.maximum(x1, xt), x2)
    return flat + _edge_integral(x2, r_max) - _edge_integral(lo, r_max)


def _strip_area(y1, y2, x1, x2, r_max: float):
    """Area of {x1 <= |x| <= x2, y1 <= y <= y2} inside the disc of radius r_max (both signs of x).

    ``∫ |[y1, y2] ∩ [−Y, Y]| dx = F(y2) − F(y1)`` with F(t) = sign(t) M(|t|).
    """
    y1 = np.asarray(y1, dtype=np.float64)
    y2 = np.asarray(y2, dtype=np.float64)

    def F(t):
        return np.sign(t) * _capped(np.abs(t), x1, x2, r_max)

    return 2.0 * np.maximum(F(y2) - F(y1), 0.0)


def _chord(radius, z0):
    return np.sqrt(np.maximum(radius * radius - z0 * z0, 0.0))


def _without(c1, c2, h):
    """The interval [c1, c2] less (−h, h): its parts below and above, as (lo, hi) pairs."""
    return (c1, np.minimum(c2, -h)), (np.maximum(c1, h), c2)


def child_section(z0, R, r, b, r_max: float, d: float, gamma_f, gamma_b):
    """S_C(z0) (mm²): the child's section in the plane z = z0 >= 0 (module docstring); broadcasts."""
    R, r, b, z0 = (np.asarray(v, dtype=np.float64) for v in (R, r, b, z0))
    L = R - d
    c1, c2 = child_interval(z0, d, gamma_f, gamma_b)
    hr, hl, hR = _chord(r, z0), _chord(L, z0), _chord(R, z0)
    mid = 0.5 * b - d
    area = 0.0
    # between the prongs: (C' ∪ ring) less the hole, on each side of it
    for (lo, hi), (rl, rh) in zip(_without(c1, c2, hr), ((-hl, -hr), (hr, hl))):
        both_lo, both_hi = np.maximum(lo, rl), np.minimum(hi, rh)
        area = area + (_strip_area(lo, hi, 0.0, mid, r_max) + _strip_area(rl, rh, 0.0, mid, r_max)
                       - _strip_area(both_lo, both_hi, 0.0, mid, r_max))
    # beside the knuckle: C' beyond the slot's radius
    for lo, hi in _without(c1, c2, hR):
        area = area + _strip_area(lo, hi, mid, r_max, r_max)
    return area


def parent_section(z0, R, r, b, r_max: float, d: float, gamma_f, gamma_b):
    """S_P(z0) (mm²): the parent's section in the plane z = z0 <= 0 (module docstring); broadcasts."""
    R, r, b, z0 = (np.asarray(v, dtype=np.float64) for v in (R, r, b, z0))
    L, p = R - d, r - d
    c1, c2 = child_interval(-z0, d, gamma_f, gamma_b)  # P' is C' mirrored in z = 0
    hp, hl, hR = _chord(p, z0), _chord(L, z0), _chord(R, z0)
    hb = 0.5 * b
    area = _strip_area(-hp, hp, 0.0, hb, r_max)  # the pin
    for lo, hi in _without(c1, c2, hR):  # P' outside the slot, between the prongs
        area = area + _strip_area(lo, hi, 0.0, hb, r_max)
    # beside the slot: P' ∪ the prongs' round ends
    area = area + (_strip_area(c1, c2, hb, r_max, r_max) + _strip_area(-hl, hl, hb, r_max, r_max)
                   - _strip_area(np.maximum(c1, -hl), np.minimum(c2, hl), hb, r_max, r_max))
    return area


def _smallest(section, span, R, r, b, r_max, d, gamma_f, gamma_b):
    """min over z0 = t · span (t in [0, 1]) of ``section``; arrays (N,).

    Nested samples, and the planes tangent to the round faces (|z0| = p, r, L,
    R), where a section has a kink that samples step over.
    """
    R, r, b, span = (np.asarray(v, dtype=np.float64).reshape(-1, 1) for v in (R, r, b, span))
    lo = np.zeros_like(R)
    hi = np.ones_like(R)
    u = np.linspace(0.0, 1.0, _Z_SAMPLES)[None, :]
    best = np.full(R.shape[0], np.inf)
    best_t = np.zeros(R.shape[0])
    rows = np.arange(R.shape[0])
    def keep_lowest(t):
        s = section(t * span, R, r, b, r_max, d, gamma_f, gamma_b)
        k = np.argmin(s, axis=1)
        better = s[rows, k] < best
        return np.where(better, s[rows, k], best), np.where(better, t[rows, k], best_t)

    for _ in range(_Z_LEVELS):
        best, best_t = keep_lowest(lo + (hi - lo) * u)
        w = (hi - lo)[:, 0] / (_Z_SAMPLES - 1)
        lo = np.maximum(best_t - w, 0.0)[:, None]
        hi = np.minimum(best_t + w, 1.0)[:, None]
    best, best_t = keep_lowest(np.clip(np.hstack([r - d, r, R - d, R]) / span, 0.0, 1.0))
    return best, best_t * span[:, 0]


def deep_hinge_areas(R, r, b, r_max: float, d: float, gamma_f: float, gamma_b: float):
    """Critical areas (A1, A2, A3, A4) in mm² and A3's and A4's planes z0 (module docstring).

    ``R``, ``r``, ``b`` broadcast; parameters violating the constraints give NaN.
    """
    R, r, b = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (R, r, b)))
    shape = R.shape
    R, r, b = R.ravel(), r.ravel(), b.ravel()
    ok = (r > d) & (R > d + r) & (r_max * r_max > 0.25 * b * b + R * R) & (b > 2 * d)
    p, L = r - d, R - d
    a1 = 2.0 * math.pi * p * p
    a2 = 2.0 * (b - 2 * d) * (L - r)
    a3, z3 = _smallest(lambda z, *k: parent_section(-z, *k), R, R, r, b, r_max, d, gamma_f, gamma_b)
    a4, z4 = _smallest(child_section, R, R, r, b, r_max, d, gamma_f, gamma_b)
    out = [np.where(ok, a, np.nan).reshape(shape) for a in (a1, a2, a3, a4)]
    return tuple(out), (np.where(ok, -z3, np.nan).reshape(shape), np.where(ok, z4, np.nan).reshape(shape))


def _min_area(u, r_max, d, gamma_f, gamma_b, floor: float = 0.0):
    """min(A1, A2, A3, A4) at normalised u (3, N) (0 where infeasible): the optimiser's objective.

    Points whose min(A1, A2) is at most ``floor`` get that value: they cannot
    beat it, and their sections (A3, A4) are not searched.
    """
    R, r, b = _params_uv(u, r_max, d)
    R, r, b = np.broadcast_arrays(R, r, b)
    p = r - d
    m = np.minimum(2.0 * math.pi * p * p, 2.0 * (b - 2 * d) * (R - d - r))
    ok = (r > d) & (R > d + r) & (r_max * r_max > 0.25 * b * b + R * R) & (b > 2 * d) & (m > floor)
    if ok.any():
        (_, _, a3, a4), _ = deep_hinge_areas(R[ok], r[ok], b[ok], r_max, d, gamma_f, gamma_b)
        m = m.copy()
        m[ok] = np.minimum(m[ok], np.minimum(a3, a4))
    return np.where(np.isfinite(m), np.maximum(m, 0.0), 0.0)


def _sector_sdf(y, z, t1: float, t2: float):
    """Exact 2D signed distance to the convex sector t1 <= φ <= t2 (−π < t1 < t2 < π), apex at 0."""
    def ray(t):
        st, ct = math.sin(t), math.cos(t)
        return np.where(y * st + z * ct >= 0.0, np.abs(y * ct - z * st), np.hypot(y, z))

    phi = np.arctan2(y, z)
    dist = np.minimum(ray(t1), ray(t2))
    return np.where((phi >= t1) & (phi <= t2), -dist, dist)


@register_joint("deep_hinge")
@dataclass(kw_only=True)
class DeepHinge(PinnedHinge):
    """A cut-away clevis hinge (mm, radians): forward swing γf up to MAX_SWING_DEG.

    ``R``: slot radius (the knuckle and the prongs' ends are R − d), ``r``: the
    knuckle's hole (the pin is r − d), ``b``: slot width; friction bumps on the knuckle's rim.
    """

    kernel = KERNEL_DEEP_HINGE
    max_range_deg = MAX_SWING_DEG

    default_bumps = DEFAULT_BUMPS

    @classmethod
    def optimise(cls, r_max: float, d: float, gamma_f: float, gamma_b: float, a_min: float) -> "DeepHinge":
        """The (R, r, b) maximising min(A1, A2, A3, A4) at r_max (:func:`optimize_deep_hinge`)."""
        return optimize_deep_hinge(r_max, d, gamma_f=gamma_f, gamma_b=gamma_b, a_min=a_min)

    # -- geometry ------------------------------------------------------------------------
    @property
    def p(self) -> float:
        return self.r - self.d

    @property
    def L(self) -> float:
        return self.R - self.d

    def _sectors(self) -> tuple[float, float]:
        return 0.5 * math.pi - 0.5 * self.gamma_f, -(0.5 * math.pi - 0.5 * self.gamma_b)

    def fill_params(self, p: np.ndarray) -> None:
        """The hinge block of the hull parameter row (:mod:`sdfjoint.joints._row`) that
        ``carving._hinge_kernels.deep_hinge_hull_sdf_point`` reads."""
        p[_row.D] = self.d
        p[_row.HR] = self.R
        p[_row.HRI] = self.r
        p[_row.HPIN] = self.p
        p[_row.HHB] = 0.5 * self.b
        p[_row.HL] = self.L
        p[_row.HGF] = self.gamma_f
        p[_row.HGB] = self.gamma_b

    def hull_model(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The removed volume max(−PK, −CK) in numpy (module docstring), the compiled hull's reference.

        Joint-frame coordinates: x along f, y along a, z along n; no zone.
        """
        yf, xa = np.asarray(x, dtype=np.float64), np.abs(np.asarray(y, dtype=np.float64))
        z = np.asarray(z, dtype=np.float64)
        d, hb = self.d, 0.5 * self.b
        rho = np.hypot(yf, z)
        t_f, t_b = self._sectors()
        child_sector = _sector_sdf(yf, z, t_b, t_f) + 0.5 * d
        parent_sector = _sector_sdf(yf, -z, t_b, t_f) + 0.5 * d
        slot = np.maximum(xa - hb, rho - self.R)
        ends = np.maximum(hb - xa, rho - self.L)
        pk = np.minimum(np.minimum(np.maximum(parent_sector, -slot), rho - self.p), ends)
        knuckle = np.maximum(np.maximum(xa - (hb - d), self.r - rho), np.minimum(rho - self.L, child_sector))
        ck = np.minimum(np.maximum(child_sector, self.R - rho), knuckle)
        return np.maximum(-pk, -ck)

    def _cover_height(self, radius: float) -> float:
        """The height above the axis from which C' covers the body out to ``radius`` sideways."""
        sf, cf, sb, cb = (float(v) for v in _faces(self.d, self.gamma_f, self.gamma_b))
        front = (radius * cf + 0.5 * self.d) / sf
        back = (0.5 * self.d + radius * cb) / max(-sb, 1e-12)
        return max(front, back, self.R + self.d)

    def zone_z_lo(self, radius: float) -> float:
        """The parent's notch, down to where P' covers the body's ``radius``."""
        return -(self._cover_height(radius) + self.d)

    def zone_radius(self) -> float:
        """The slot's corner, plus d."""
        return math.hypot(self.R, 0.5 * self.b) + self.d

    def zone_z_top(self, radius: float) -> float:
        """The child's notch, up to where C' covers the body's ``radius``."""
        return self._cover_height(radius) + self.d

    def child_point(self, center: np.ndarray, n: np.ndarray) -> np.ndarray:
        """In the knuckle's ring on its top."""
        return np.asarray(center, dtype=np.float64) + 0.5 * (self.r + self.L) * np.asarray(n, dtype=np.float64)

    def parent_point(self, center: np.ndarray, n: np.ndarray, r_max: float) -> np.ndarray:
        """The pin's axis at c."""
        return np.asarray(center, dtype=np.float64)

    # -- motion and friction ---------------------------------------------------------------
    def range_rotations(self, a, n, f, step: float) -> tuple[np.ndarray, np.ndarray]:
        """Turns about a from −γb to γf, and past each end by d / contact_radius plus one step."""
        return hinge_turns(a, self.gamma_f, self.gamma_b, self.d / self.contact_radius, step)

    def capture_play(self, w, a, n, f) -> np.ndarray:
        """The pin's play d across a and the faces' d along a, as the paper's hinge."""
        return pin_play(w, a, self.d)

    def bump_centres(self, center, a, n, f) -> np.ndarray:
        """Friction bumps (§5.3) on the knuckle's rim (ρ = L, x = 0), under the parent's sector.

        At rest angles φ (from n towards f) whose dimple lies in P' for every
        turn back to −γb: 90° + γf/2 + γb + m <= φ <= 270° − γb/2 − m, m the
        dimple's angular radius asin((r_b + d) / L). A bump rubs the slot's wall
        from −γb until it turns out of P' (270° − γb/2 − φ), then runs free in
        the open notch: no rim angle stays under P' over a swing wider than P''s
        own angle, 180° − (γf + γb)/2.
        """
        m = math.asin(min(1.0, (self.bump_radius + self.d) / self.L))
        lo = 0.5 * math.pi + 0.5 * self.gamma_f + self.gamma_b + m
        hi = 1.5 * math.pi - 0.5 * self.gamma_b - m
        return rim_bumps(self, center, n, f, self.L, lo, hi)

    # -- the report ------------------------------------------------------------------------
    def parameters(self) -> dict:
        """R, r, b, the pin p (mm) and the swings (degrees)."""
        mm = lambda x: round(float(x), 4) if math.isfinite(float(x)) else None  # noqa: E731
        return {"R": mm(self.R), "r": mm(self.r), "b": mm(self.b), "p": mm(self.p),
                "gamma_f_deg": round(math.degrees(self.gamma_f), 3),
                "gamma_b_deg": round(math.degrees(self.gamma_b), 3)}


#: the optimiser's lattice: points per axis, zoom levels, and the next level's half-width in cells
_GRID, _GRID_LEVELS, _GRID_SPAN = 8, 9, 1.5


@functools.lru_cache(maxsize=512)
def _optimum(r_max: float, d: float, gamma_f: float, gamma_b: float) -> tuple | None:
    """(R, r, b, areas) maximising min(A1, A2, A3, A4), or None where no feasible point has an area.

    A lattice of _GRID³ points over the normalised box, then _GRID_LEVELS − 1
    times one over ±_GRID_SPAN cells around the best point so far (each level
    shrinks the window by (_GRID − 1) / (2 _GRID_SPAN)).
    """
    fix = (r_max, d, gamma_f, gamma_b)
    lo, hi = np.zeros(3), np.ones(3)
    best_m, best_u = 0.0, np.full(3, 0.5)
    for _ in range(_GRID_LEVELS):
        axes = [np.linspace(lo[i], hi[i], _GRID) for i in range(3)]
        U = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
        m = _min_area(U, *fix, floor=best_m)
        k = int(np.argmax(m))
        if m[k] > best_m:
            best_m, best_u = float(m[k]), U[:, k].copy()
        span = (hi - lo) / (_GRID - 1) * _GRID_SPAN
        lo, hi = np.maximum(best_u - span, 0.0), np.minimum(best_u + span, 1.0)
    if best_m <= 0:
        return None
    R, r, b = (float(v) for v in _params_uv(best_u, r_max, d))
    areas, _ = deep_hinge_areas(R, r, b, r_max, d, gamma_f, gamma_b)
    return R, r, b, tuple(float(a) for a in areas)


def optimize_deep_hinge(r_max: float, d: float, *, gamma_f: float = math.radians(140.0),
                        gamma_b: float = math.radians(5.0), a_min: float = 10.0) -> DeepHinge:
    """Maximise min(A1, A2, A3, A4) over (R, r, b) (module docstring; eq. 5's constraints).

    A grid over the normalised feasible box (the hinge's ``_params_uv``: each
    constraint a face of the unit cube), zoomed in around the best point
    (:func:`_optimum`, kept for repeated calls). Rejected (``feasible=False``, with the
    reason) when nothing feasible has a positive area, or it is below A_min (§4).
    """
    if not (d > 0 and math.isfinite(d)):
        raise SettingsError(f"clearance d must be > 0 mm, got {d}")
    for name, g in (("forward swing gamma_f", gamma_f), ("backward swing gamma_b", gamma_b)):
        if not (0 <= g <= math.radians(MAX_SWING_DEG)):
            raise SettingsError(f"deep hinge {name} must be in [0, {MAX_SWING_DEG:g}] degrees, "
                                f"got {math.degrees(g):g}")
    j = DeepHinge(r_max=float(r_max), d=float(d), gamma_f=float(gamma_f), gamma_b=float(gamma_b))
    if not (math.isfinite(r_max) and r_max * r_max > 5 * d * d):
        j.reason = (f"infeasible: r_max = {r_max:.3f} mm leaves no room for a pin, knuckle and slot "
                    f"with d = {d:.3f} mm")
        return j
    opt = _optimum(float(r_max), float(d), float(gamma_f), float(gamma_b))
    if opt is None:
        j.reason = (f"infeasible: no slot radius R, hole radius r and width b satisfy the constraints "
                    f"for r_max = {r_max:.3f} mm, d = {d:.3f} mm")
        return j
    j.R, j.r, j.b, j.areas = opt
    j.feasible = True
    if j.min_area < a_min:
        j.reason = f"too weak: minimal critical area {j.min_area:.2f} mm² < A_min = {a_min:g} mm²"
        j.feasible = False
    return j
