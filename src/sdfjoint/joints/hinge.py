"""Hinge joints whose smallest critical cross-section is maximised (§5.2, eq. 5, Fig. 7, Fig. 8).

Geometry we generate. Joint frame [a, n, f] (:func:`sdfjoint.joints.ball.joint_frame`),
local coordinates x along the hinge axis a, y along f, z along n (from parent
to child), ρ = sqrt(y² + z²) the distance from the axis, and φ = atan2(y, z)
the angle from n towards f. The child turns about a: a turn by ψ > 0 tilts n
towards f (forward swing γf), ψ < 0 backward (γb). Parameters (R, r, b) of
eq. 5, clearance d, and derived ones:

* pin radius p = r − d, knuckle (the paper's toroid) outer radius L = R − d,
  ring thickness w = L − r;
* **parent** (fork and pin): keeps ``{z <= h} \\ (S ∪ O) ∪ P`` with the slot
  S = {|x| < b/2, ρ < R}, the pin P = {ρ <= p} (it crosses the slot and is
  held by the prongs |x| >= b/2 on both sides) and the opening
  O = {|x| < b/2, −(α + γb) <= φ <= α + γf, ρ <= ρ_o} that lets the neck swing;
* **child** (knuckle and neck): keeps ``{|x| <= b/2 − d, ρ >= r} ∩ (K ∪ N) ∪ T``
  with the knuckle K = {ρ <= L}, the neck N = (W(α) ⊖ d) ∩ {ρ <= ρ_n}, W(α)
  the wedge |φ| <= α (eroded by d: its edges sit d inside), and
  T = {z cos γf − y sin γf >= h + d} ∩ {z cos γb + y sin γb >= h + d}, the
  child's full body above the parent's top (every turn in [−γb, γf] keeps it
  above z = h + d).

The knuckle is round about a, the pin sits in its hole with play d, the faces
are d from the prongs: turning leaves K clear of the parent; N turned by ψ stays
inside O eroded by d (W(α) turned lies in O's wedge, and ρ_n + d = ρ_o), T stays
above h + d. Turning further, T meets the prongs' top z = h (the stop) and N meets
O's edge; both gaps d close first at the body's edge (lateral distance ≈ r_max),
so the child stops d / r_max past each end (``contact_radius``,
``range_rotations``). Pushed, the child moves freely by |t·a| <= d, |t⊥| <= d
(``capture_play``; up to √2 d between a and the n-f plane). h and α:
cos α = h / L (Fig. 8), the wedge edge meets the knuckle's rim at height h; α
is chosen so that A4 = A2 (below). ρ_n: T contains the segment |y| <= w (all x)
from height z_2 = max_± (h + d + w sin γ±)/cos γ± up, so the neck is kept
unclipped up to z_2: ρ_n = z_2 / cos α + d, ρ_o = ρ_n + d. The cut reaches
down to the slot's bottom −R, or to −ρ_o sin δ where a swing opens O below
z = 0 (``zone_z_lo``), and up to where T covers the body (``zone_z_top``): for
swings near 90° T starts far up (1 / cos γ), as the ball's T does for β.
Friction bumps (§5.3) sit on the knuckle's rim where the slot's wall is over
the whole swing (``bump_centres``).

Critical areas of that geometry (mm², derived from it; sections are planes):

* **A1** — the pin in double shear (Beer et al.): the parent's section in the
  planes x = ±(b/2 − d/2) (the gaps between the knuckle's faces and the
  prongs) inside the slot is the pin's disc: ``A1 = 2 π p²``.
* **A2** — the knuckle's ring torn off the pin: the child's section at z = 0 is
  two rectangles (b − 2d) × (L − r): ``A2 = 2 (b − 2d) w``. Planes 0 <= z <= r cut
  the ring chords sqrt(L² − z²) − sqrt(r² − z²), which grow with z.
* **A4** — the neck (Fig. 7, brown): above the hole the child's section at z is
  (b − 2d) × 2 max(sqrt(L² − z²), z tan α − d / cos α) (knuckle chord or eroded
  wedge), smallest where the two meet. With the meeting point on the rim at
  half-width w, (z_w, w) = L (cos θ_w, sin θ_w), the eroded wedge's edge passes
  it when ``sin(α − θ_w) = d / L``: so ``α = asin(w / L) + asin(d / L)`` gives
  A4 = A2 ("we choose h so that A2 and A4 are equal"; h = L cos α). Above z_2,
  T adds a section of at least (b − 2d) · 2w. The swing does not reduce A4 here
  (the child's wedge is fixed; the range widens the parent's opening), so the
  paper's A' goes to A3 as its §5.2 text says.
* **A3** — the fork: the parent's section in a plane z = z0 across the slot.
  The body is modelled as the paper's disc of radius r_max about n (a cylinder
  of radius r_max along n; the slot's corners lie in the inscribed sphere by
  the constraint r_max² > (b/2)² + R²). In the strip |x| < b/2 (for each x the
  body spans |y| <= Y(x) = sqrt(r_max² − x²)) the plane loses the slot's chord
  |y| < c = sqrt(R² − z0²), keeps the pin's chord sqrt(p² − z0²) and, where a
  swing makes α + γ > 90° (δ = α + γ − 90° > 0), loses on that side the part
  of the opening below z = 0: y >= |z0| cot δ and ρ <= ρ_o, i.e.
  ``A'(z0) = ∫_{−b/2}^{b/2} max(0, min(Y(x), e) − m) dx``, m = max(c, |z0| cot δ),
  e = sqrt(ρ_o² − z0²) (closed form, :func:`_strip_integral`). So
  ``S(z0) = π r_max² − 2 b c + 2 b sqrt(p² − z0²) − A'_f(z0) − A'_b(z0)`` and
  ``A3 = min over −p <= z0 <= 0 of S(z0)``. The paper's A3 is S(0) without A'
  (π r_max² − 2 b (R − (r − d))); but S decreases from z0 = 0 towards the pin's
  bottom (the removed chord minus the pin's grows with |z0|), so without swing
  reductions the weakest plane is the pin's tangent plane z0 = −p,
  ``π r_max² − 2 b sqrt(R² − p²)``; below the pin S grows again (c shrinks, and
  |z0| cot δ grows), so no lower plane is weaker. With A' the minimum can move
  up to z0 = 0, so it is found numerically (nested samples).

Constraints (eq. 5, the third with r_max² as meant): r > d, R > d + r,
r_max² > (b/2)² + R², b > 2d; swings 0 <= γf, γb < 90° (T must exist).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from . import _hinge_kernels as _ho
from . import _row
from ..errors import SettingsError
from ..tolerances import defaults
from .registry import KERNEL_HINGE, Joint, register_joint

#: Friction bumps on the knuckle's rim when the joint settings do not say (§5.3).
DEFAULT_BUMPS = 6
#: samples of z0 in [−p, 0] per level of the nested search for A3's plane, and levels
_Z_SAMPLES = 33
_Z_LEVELS = 4


def hinge_geometry(R, r, b, d: float, gamma_f: float, gamma_b: float) -> dict:
    """Derived quantities of the generated hinge (module docstring); arrays broadcast."""
    R = np.asarray(R, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = r - d
        L = R - d
        w = L - r
        alpha = np.arcsin(np.clip(w / L, -1, 1)) + np.arcsin(np.clip(d / L, -1, 1))
        h = L * np.cos(alpha)
        hd = h + d
        z2 = np.maximum((hd + w * math.sin(gamma_f)) / math.cos(gamma_f),
                        (hd + w * math.sin(gamma_b)) / math.cos(gamma_b))
        rn = z2 / np.cos(alpha) + d
        ro = rn + d
        zw = np.sqrt(np.maximum(L * L - w * w, 0.0))
    return {"p": p, "L": L, "w": w, "alpha": alpha, "h": h, "z2": z2, "rn": rn, "ro": ro,
            "zw": zw, "R": R, "r": r, "b": b}


def _strip_integral(m, e, r_max: float, hb):
    """∫_{−hb}^{hb} max(0, min(Y(x), e) − m) dx with Y(x) = sqrt(r_max² − x²) (closed form)."""
    def G(x):  # ∫_0^x Y
        return 0.5 * (x * np.sqrt(np.maximum(r_max * r_max - x * x, 0.0))
                      + r_max * r_max * np.arcsin(np.clip(x / r_max, -1.0, 1.0)))

    xe = np.sqrt(np.maximum(r_max * r_max - e * e, 0.0))
    xm = np.sqrt(np.maximum(r_max * r_max - m * m, 0.0))
    x1 = np.minimum(hb, xe)
    x2 = np.minimum(hb, xm)
    val = 2.0 * ((e - m) * x1 + G(x2) - G(x1) - m * (x2 - x1))
    return np.where(e > m, np.maximum(val, 0.0), 0.0)


def parent_section(z0, R, r, b, r_max: float, d: float, gamma_f: float, gamma_b: float):
    """S(z0): the parent's section (mm²) in the plane z = z0 (−p <= z0 <= 0), module docstring.

    Broadcasts over all arguments. Returns (S, A'_f, A'_b).
    """
    g = hinge_geometry(R, r, b, d, gamma_f, gamma_b)
    z0 = np.asarray(z0, dtype=np.float64)
    R, b, p, ro, alpha = g["R"], g["b"], g["p"], g["ro"], g["alpha"]
    az = np.abs(z0)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.sqrt(np.maximum(R * R - z0 * z0, 0.0))
        pin = np.sqrt(np.maximum(p * p - z0 * z0, 0.0))
        e = np.sqrt(np.maximum(ro * ro - z0 * z0, 0.0))
        reds = []
        for gam in (gamma_f, gamma_b):
            delta = alpha + gam - 0.5 * math.pi
            cut = np.where(delta > 0, az / np.tan(np.where(delta > 0, delta, 1.0)), np.inf)
            m = np.maximum(c, cut)
            reds.append(np.where(delta > 0, _strip_integral(np.where(np.isfinite(m), m, e), e,
                                                            r_max, 0.5 * b), 0.0))
    s = math.pi * r_max * r_max - 2.0 * b * c + 2.0 * b * pin - reds[0] - reds[1]
    return s, reds[0], reds[1]


def _a3(R, r, b, r_max, d, gamma_f, gamma_b, floor=None):
    """A3 and its plane z0: min of S over [−p, 0] (module docstring); arrays broadcast.

    Without a swing reduction S falls monotonically to the pin's tangent plane
    z0 = −p (closed form); where a swing cuts below z = 0 (α + γ > 90°) the
    minimum is found by nested samples. With ``floor`` (an array like R), points
    whose lower bound of A3 is at least ``floor`` get that bound instead (the
    optimiser's min(A1, A2, A3) does not need A3 there): each side loses at most
    the strip's body section up to ρ_o, ∫ min(Y, ρ_o) dx (the slot chord is
    below Y), or 2b·R/2 per side without a cut.
    """
    R, r, b = (np.asarray(v, dtype=np.float64) for v in (R, r, b))
    shape = np.broadcast(R, r, b).shape
    R, r, b = (np.broadcast_to(v, shape).ravel() for v in (R, r, b))
    g = hinge_geometry(R, r, b, d, gamma_f, gamma_b)
    p = g["p"]
    a3 = math.pi * r_max * r_max - 2.0 * b * np.sqrt(np.maximum(R * R - p * p, 0.0))
    z3 = -p.copy()
    need = np.ones(a3.shape, dtype=bool)
    if floor is not None:
        lb = np.full(a3.shape, math.pi * r_max * r_max)
        for gam in (gamma_f, gamma_b):
            side = _strip_integral(np.zeros_like(R), g["ro"], r_max, 0.5 * b)
            lb -= np.where(g["alpha"] + gam > 0.5 * math.pi, side, b * R)
        need = ~(lb >= np.broadcast_to(floor, shape).ravel())
        a3 = np.where(need, a3, lb)
    cut = np.nonzero(need & (g["alpha"] + max(gamma_f, gamma_b) > 0.5 * math.pi))[0]
    if len(cut):
        a3[cut], z3[cut] = _a3_search(R[cut, None], r[cut, None], b[cut, None], r_max, d,
                                      gamma_f, gamma_b)
    return a3.reshape(shape), z3.reshape(shape)


def _a3_search(R, r, b, r_max, d, gamma_f, gamma_b):
    """min over t in [0, 1] of S(−t p) for column arrays R, r, b: nested sample brackets.

    _Z_SAMPLES samples over [0, 1], then _Z_LEVELS − 1 times as many over the
    two sample spacings around the best one (a bracket 2 / (_Z_SAMPLES − 1) as
    wide): the plane is found to (2 / (_Z_SAMPLES − 1))^_Z_LEVELS of p.
    """
    p = r - d
    lo = np.zeros_like(p)
    hi = np.ones_like(p)
    u = np.linspace(0.0, 1.0, _Z_SAMPLES)[None, :]
    best = np.full(p.shape[0], np.inf)
    best_t = np.zeros(p.shape[0])
    for _ in range(_Z_LEVELS):
        t = lo + (hi - lo) * u
        S = parent_section(-t * p, R, r, b, r_max, d, gamma_f, gamma_b)[0]
        S = np.where(np.isnan(S), np.inf, S)
        k = np.argmin(S, axis=1)
        rows = np.arange(len(k))
        sk = S[rows, k]
        better = sk < best
        best = np.where(better, sk, best)
        best_t = np.where(better, t[rows, k], best_t)
        spacing = (hi - lo)[:, 0] / (_Z_SAMPLES - 1)
        lo = np.maximum(best_t - spacing, 0.0)[:, None]
        hi = np.minimum(best_t + spacing, 1.0)[:, None]
    return best, -best_t * p[:, 0]


def hinge_areas(R, r, b, r_max: float, d: float, gamma_f: float, gamma_b: float):
    """Critical areas (A1, A2, A3) in mm² of the generated hinge (module docstring).

    ``R``, ``r`` and ``b`` may be arrays (broadcast); parameters violating the
    constraints of eq. 5 give NaN.
    """
    R = np.asarray(R, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ok = (r > d) & (R > d + r) & (r_max * r_max > 0.25 * b * b + R * R) & (b > 2 * d)
    p = r - d
    a1 = 2.0 * math.pi * p * p
    a2 = 2.0 * (b - 2 * d) * (R - d - r)
    a3, _ = _a3(np.where(ok, R, 2 * d + 1.0), np.where(ok, r, 1.5 * d), np.where(ok, b, 3 * d),
                r_max, d, gamma_f, gamma_b)
    nan = np.nan
    return (np.where(ok, a1, nan), np.where(ok, a2, nan), np.where(ok, a3, nan))


@dataclass(kw_only=True)
class PinnedHinge(Joint):
    """The fields of a hinge turning on a pin in a knuckle (mm, radians): swings γf, γb and eq. 5's (R, r, b)."""

    gamma_f: float
    gamma_b: float
    R: float = float("nan")
    r: float = float("nan")
    b: float = float("nan")

    #: friction bumps when the joint settings do not say (§5.3)
    default_bumps: ClassVar[int] = 0

    @classmethod
    def optimise(cls, r_max: float, d: float, gamma_f: float, gamma_b: float, a_min: float) -> "PinnedHinge":
        """The type's (R, r, b) maximising its smallest critical area at r_max for the swings (radians)."""
        raise NotImplementedError

    @classmethod
    def design(cls, spec, r_max: float, d: float, *, a_min: float, bump_radius: float,
               bumps: int | None) -> "PinnedHinge":
        """:meth:`optimise` at r_max with the spec's swings ``gamma_f_deg`` and ``gamma_b_deg``."""
        j = cls.optimise(r_max, d, math.radians(spec.gamma_f_deg), math.radians(spec.gamma_b_deg), a_min)
        return with_bumps(j, bump_radius, cls.default_bumps if bumps is None else bumps)


@register_joint("hinge")
@dataclass(kw_only=True)
class Hinge(PinnedHinge):
    """Optimised hinge parameters (mm, radians) and their critical areas (mm²).

    ``R``: slot radius (the knuckle is R − d), ``r``: the knuckle's hole (the pin
    is r − d), ``b``: slot width (the knuckle is b − 2d) — eq. 5's (R, r, b).
    Friction bumps (§5.3) sit on the knuckle's rim.
    """

    kernel = KERNEL_HINGE
    #: γ < 90° (T must exist); towards 90° T starts 1 / cos γ up the child and the cut runs far along it
    max_range_deg = 80.0

    default_bumps = DEFAULT_BUMPS

    @classmethod
    def optimise(cls, r_max: float, d: float, gamma_f: float, gamma_b: float, a_min: float) -> "Hinge":
        """Eq. 5 at r_max (:func:`optimize_hinge`)."""
        return optimize_hinge(r_max, d, gamma_f=gamma_f, gamma_b=gamma_b, a_min=a_min)

    # -- derived geometry ---------------------------------------------------------------
    def _g(self) -> dict:
        return {k: float(v) for k, v in hinge_geometry(self.R, self.r, self.b, self.d,
                                                         self.gamma_f, self.gamma_b).items()}

    @property
    def r_pin(self) -> float:
        return self.r - self.d

    @property
    def width(self) -> float:
        return self.b

    @property
    def alpha(self) -> float:
        return self._g()["alpha"]

    @property
    def h(self) -> float:
        return self._g()["h"]

    @property
    def a4(self) -> float:
        """The neck's section A4 (equal to A2 by the choice of α)."""
        g = self._g()
        return 2.0 * (self.b - 2 * self.d) * g["w"]

    @property
    def a3_plane(self) -> float:
        """z0 (mm along n from c) of A3's plane."""
        return float(_a3(self.R, self.r, self.b, self.r_max, self.d, self.gamma_f, self.gamma_b)[1])

    # -- the hull (sdfjoint.carving) ---------------------------------------------------
    def fill_params(self, p: np.ndarray) -> None:
        """Write this joint's fields into a hull parameter row (layout in :mod:`sdfjoint.joints._row`)."""
        _hk = _row
        g = self._g()
        p[_row.D] = self.d
        p[_hk.HR] = self.R
        p[_hk.HRI] = self.r
        p[_hk.HPIN] = g["p"]
        p[_hk.HHB] = 0.5 * self.b
        p[_hk.HL] = g["L"]
        p[_hk.HALPHA] = g["alpha"]
        p[_hk.HH] = g["h"]
        p[_hk.HGF] = self.gamma_f
        p[_hk.HGB] = self.gamma_b
        p[_hk.HRN] = g["rn"]
        p[_hk.HRO] = g["ro"]

    def _delta_max(self) -> float:
        return max(0.0, self.alpha + max(self.gamma_f, self.gamma_b) - 0.5 * math.pi)

    def zone_z_lo(self, radius: float) -> float:
        """Lowest z the cut reaches: the slot's bottom, or the opening's below z = 0."""
        g = self._g()
        return -(max(self.R, g["ro"] * math.sin(self._delta_max())) + self.d)

    def zone_radius(self) -> float:
        """How far from the axis n the hinge itself reaches sideways: its slot's corner, plus d."""
        return math.hypot(self.R, self.b / 2) + self.d

    def zone_z_top(self, radius: float) -> float:
        """Highest z the cut needs at distance ``radius`` from the axis: where T starts."""
        hd = self.h + self.d
        return max((hd + radius * math.sin(g)) / math.cos(g) for g in (self.gamma_f, self.gamma_b))

    def child_point(self, center: np.ndarray, n: np.ndarray) -> np.ndarray:
        """A point of the child part: in the knuckle's ring on its top."""
        n = np.asarray(n, dtype=np.float64)
        return np.asarray(center, dtype=np.float64) + 0.5 * (self.r + self.R - self.d) * n

    def parent_point(self, center: np.ndarray, n: np.ndarray, r_max: float) -> np.ndarray:
        """A point of the parent part: the pin's axis at c (clear of the rim's bump dimples)."""
        return np.array(center, dtype=np.float64)

    # -- motion and friction -------------------------------------------------------------
    @staticmethod
    def rotation(a: np.ndarray, angle: float) -> np.ndarray:
        """Rotation matrix by ``angle`` (rad) about the unit axis a (Rodrigues; +: n towards f)."""
        a = np.asarray(a, dtype=np.float64)
        a = a / np.linalg.norm(a)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)

    @property
    def contact_radius(self) -> float:
        """Distance from the axis at which the range's stop is met (mm): the body's edge.

        Turned past γ, T's face (at h + d over the prongs' top h) drops by ε y
        at lateral distance y, so the parts meet at the body's edge first; the
        body is modelled as the disc of radius r_max (module docstring).
        """
        return self.r_max

    def range_rotations(self, a, n, f, step: float) -> tuple[np.ndarray, np.ndarray]:
        """Turns of the child about a through c (world frame, ``x' = c + R (x − c)``).

        ``inside`` (M, 3, 3): from −γb to γf, spaced at most ``step`` (rad).
        ``beyond`` (2, 3, 3): past each end by d / contact_radius (the clearance
        d, used up at the body's edge) plus one ``step``: γf + ε and −(γb + ε).
        """
        return hinge_turns(a, self.gamma_f, self.gamma_b, self.d / self.contact_radius, step)

    def capture_play(self, w: np.ndarray, a: np.ndarray, n: np.ndarray, f: np.ndarray) -> np.ndarray:
        """How far (mm) the child can translate along world unit directions w (k, 3).

        The pin has play d in its hole across a, the knuckle's faces d to the
        prongs along a (the knuckle's rim, the neck and T are d or more from the
        parent along the same directions), so the free translations are
        |t·a| <= d and |t − (t·a) a| <= d (:func:`pin_play`).
        """
        return pin_play(w, a, self.d)

    def bump_centres(self, center, a, n, f) -> np.ndarray:
        """Centres (k, 3) of friction bumps on the knuckle's rim (ρ = R − d, x = 0), §5.3.

        ``bump_count`` bumps spread evenly over the arc of the rim that stays over the
        slot's wall for every turn in the range, a dimple's angular radius
        asin((r_b + d) / (R − d)) clear of the opening: rest angles φ (from n
        towards f) with α + γf + γb + m <= φ <= 2π − (α + γf + γb + m). So they
        rub the wall over the whole swing. Fewer (or none) when the arc is too
        short for that many dimples side by side; ``extra["bumps_dropped"]`` says so.
        """
        L = self.R - self.d
        m = math.asin(min(1.0, (self.bump_radius + self.d) / L))
        lo = self.alpha + self.gamma_f + self.gamma_b + m
        return rim_bumps(self, center, n, f, L, lo, 2 * math.pi - lo)

    # -- the report ----------------------------------------------------------------------
    def parameters(self) -> dict:
        """R, r, b, h (mm) and the swings (degrees)."""
        mm = lambda x: round(float(x), 4) if math.isfinite(float(x)) else None  # noqa: E731
        deg = lambda x: round(math.degrees(float(x)), 3)  # noqa: E731
        return {"R": mm(self.R), "r": mm(self.r), "b": mm(self.b), "h": mm(self.h),
                "gamma_f_deg": deg(self.gamma_f), "gamma_b_deg": deg(self.gamma_b)}




def with_bumps(j: Joint, bump_radius: float, count: int) -> Joint:
    """``j`` with ``count`` friction bumps of radius r_b (§5.3); none where r_b is 0."""
    if bump_radius > 0:
        j.bump_radius, j.bump_count = bump_radius, count
    return j


def rim_bumps(j: Joint, center, n, f, L: float, lo: float, hi: float) -> np.ndarray:
    """Centres (k, 3) of ``j.bump_count`` friction bumps on a knuckle's rim (ρ = L, x = 0), §5.3.

    Spread evenly over the rest angles lo <= φ <= hi (from n towards f), at
    least a dimple's angular width 2 asin((r_b + d) / L) apart; fewer (or none)
    when the arc is too short for that many, noted in ``j.extra["bumps_dropped"]``.
    """
    k = int(j.bump_count) if j.bump_radius > 0 else 0
    if k <= 0:
        return np.zeros((0, 3))
    c, n, f = (np.asarray(v, dtype=np.float64) for v in (center, n, f))
    m = math.asin(min(1.0, (j.bump_radius + j.d) / L))
    fit = 0 if hi < lo else 1 + int((hi - lo) / (2 * m))
    if fit < k:
        j.extra["bumps_dropped"] = (f"{k - fit} of {k}: the knuckle's rim has room for {fit} "
                                    f"outside the range's opening")
        k = fit
    if k == 0:
        return np.zeros((0, 3))
    phis = [0.5 * (lo + hi)] if k == 1 else np.linspace(lo, hi, k)
    return np.array([c + L * (math.sin(t) * f + math.cos(t) * n) for t in phis])

def hinge_turns(a, gamma_f: float, gamma_b: float, clearance_angle: float, step: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """A hinge's range as turns about a: ``inside`` from −γb to γf spaced at most ``step`` (rad),
    ``beyond`` past each end by ``clearance_angle`` plus one step (the stops just closed)."""
    if not step > 0:
        raise SettingsError(f"range step must be > 0, got {step}")
    m = max(2, int(math.ceil((gamma_f + gamma_b) / step)) + 1)
    inside = np.array([Hinge.rotation(a, t) for t in np.linspace(-gamma_b, gamma_f, m)])
    eps = clearance_angle + step
    beyond = np.array([Hinge.rotation(a, gamma_f + eps), Hinge.rotation(a, -gamma_b - eps)])
    return inside, beyond


def pin_play(w: np.ndarray, a: np.ndarray, d: float) -> np.ndarray:
    """Free travel (mm) along unit directions w (k, 3) of a part held by a pin along a with play d
    in its hole and faces d from the prongs: ``d / max(|w·a|, |w − (w·a) a|)``."""
    w = np.asarray(w, dtype=np.float64).reshape(-1, 3)
    wa = np.abs(w @ np.asarray(a, dtype=np.float64))
    wp = np.sqrt(np.maximum(1.0 - wa * wa, 0.0))
    return d / np.maximum(wa, wp)

def _params_uv(u, r_max: float, d: float):
    """(R, r, b) from normalised coordinates u in [0, 1]³ (each constraint a box bound).

    The cube's faces map a relative 1e-12 inside the strict constraints, so the
    optimum on a constraint (the inscribed sphere's, typically) is reachable.
    """
    e = 1e-12
    u0, u1, u2 = (e + (1 - 2 * e) * np.asarray(v, dtype=np.float64) for v in u)
    r = d + u0 * (r_max - d)
    r_hi = math.sqrt(max(r_max * r_max - d * d, 0.0))
    R = r + d + u1 * (r_hi - r - d)
    b_hi = 2.0 * np.sqrt(np.maximum(r_max * r_max - R * R, 0.0))
    b = 2 * d + u2 * (b_hi - 2 * d)
    return R, r, b


def _min_area_u(u, r_max, d, gamma_f, gamma_b):
    """min(A1, A2, A3) at normalised u (0 where infeasible); A3 searched only where it may bind."""
    R, r, b = _params_uv(u, r_max, d)
    R, r, b = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (R, r, b)))
    ok = (r > d) & (R > d + r) & (r_max * r_max > 0.25 * b * b + R * R) & (b > 2 * d)
    a1 = 2.0 * math.pi * (r - d) ** 2
    a2 = 2.0 * (b - 2 * d) * (R - d - r)
    m12 = np.minimum(a1, a2)
    a3, _ = _a3(np.where(ok, R, 2 * d + 1.0), np.where(ok, r, 1.5 * d), np.where(ok, b, 3 * d),
                r_max, d, gamma_f, gamma_b, floor=m12)
    m = np.minimum(m12, a3)
    return np.where(ok, np.maximum(m, 0.0), 0.0)


def optimize_hinge(r_max: float, d: float, *, gamma_f: float = math.radians(defaults.gamma_deg),
                   gamma_b: float = math.radians(defaults.gamma_deg), a_min: float = 10.0) -> Hinge:
    """Maximise min(A1, A2, A3) over (R, r, b) (eq. 5), reductions A' recomputed each step.

    A coarse grid over the normalised feasible box (:func:`_params_uv`: each
    constraint a face of the unit cube), zoomed in around the best cell a few
    times, then Nelder–Mead on −min A_i. Every evaluation recomputes the swing
    reductions A' and A3's plane, except where a bound that includes the
    swings already shows A3 above min(A1, A2) (the objective is exact either
    way). Typically the optimum lies on the inscribed sphere's constraint
    r_max² = (b/2)² + R² with A1 = A2 and A3 above them. Rejected
    (``feasible=False``, with the reason) when no feasible (R, r, b) has a
    positive minimal area, or when it is below ``a_min`` (§4).
    """
    if not (d > 0 and math.isfinite(d)):
        raise SettingsError(f"clearance d must be > 0 mm, got {d}")
    for name, g in (("forward swing gamma_f", gamma_f), ("backward swing gamma_b", gamma_b)):
        if not (0 <= g < 0.5 * math.pi):
            raise SettingsError(f"hinge {name} must be in [0, 90) degrees, got {math.degrees(g):g}")
    j = Hinge(r_max=float(r_max), d=float(d), gamma_f=float(gamma_f), gamma_b=float(gamma_b))
    if not (math.isfinite(r_max) and r_max * r_max > d * d + 4 * d * d):
        j.reason = (f"infeasible: r_max = {r_max:.3f} mm leaves no room for a pin, knuckle and slot "
                    f"with d = {d:.3f} mm (needs r_max² > (b/2)² + R² with b > 2d, R > 2d)")
        return j
    lo = np.zeros(3)
    hi = np.ones(3)
    best_m, best_u = 0.0, np.full(3, 0.5)
    n = 20
    fix = (float(r_max), float(d), float(gamma_f), float(gamma_b))
    for _ in range(6):
        axes = [np.linspace(lo[i], hi[i], n) for i in range(3)]
        # the grid's first maximum of _min_area_u, in numba (_hinge_opt_kernels)
        m, *idx = _ho.grid_best(*axes, *fix)
        if m > best_m:
            best_m = float(m)
            best_u = np.array([axes[i][idx[i]] for i in range(3)])
        span = (hi - lo) / (n - 1) * 3
        lo = np.maximum(best_u - span, 0.0)
        hi = np.minimum(best_u + span, 1.0)
    if best_m <= 0:
        j.reason = (f"infeasible: no slot radius R, hole radius r and width b satisfy the constraints "
                    f"for r_max = {r_max:.3f} mm, d = {d:.3f} mm")
        return j

    # Nelder-Mead on -_min_area_u (scipy's, in numba) from best_u + {0, 0.01 e_i}
    x, fun, _ = _ho.nelder_mead(best_u + np.vstack([np.zeros(3), np.eye(3) * 0.01]), *fix, 1e-9, 1e-10, 800)
    u = np.clip(x, 0.0, 1.0) if -fun >= best_m else best_u
    R, r, b = (float(v) for v in _params_uv(u, r_max, d))
    j.R, j.r, j.b = R, r, b
    areas = hinge_areas(R, r, b, r_max, d, gamma_f, gamma_b)
    j.areas = tuple(float(a) for a in areas)  # type: ignore[assignment]
    j.feasible = True
    if j.min_area < a_min:
        j.reason = f"too weak: minimal critical area {j.min_area:.2f} mm² < A_min = {a_min:g} mm²"
        j.feasible = False
    return j
