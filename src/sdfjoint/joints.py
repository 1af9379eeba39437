"""Ball-and-socket joints whose smallest critical cross-section is maximised (§5.2, eq. 4).

Geometry we generate (joint frame: apex at the centre c, z along the joint's
orientation n from parent to child, ρ the distance from the axis):

* socket (cavity) sphere S(c, r), ball S(c, r') with r' = r − d (gap d);
* the parent keeps ``{z <= h}`` minus the cavity and minus the *opening cone*
  K(α + β) (apex c, half-angle α + β), where cos α = h / r puts the rim of the
  socket's lip exactly on the plane z = h (Fig. 8) and β is the opening range;
* the child keeps the ball, the cone K(α) eroded by d (its neck) and the region
  ``T = {z >= (h + d)/cos β + ρ tan β}`` above the lip.

Tilting the child by up to β about c keeps it inside K(α + β) eroded by d and
above ``z = h + d``, so the gap d holds over the whole range.

Critical areas of that geometry (derived from it, §5.2 / Fig. 7):

* **A1** — the parent's section through the equator z = 0: the inscribed
  sphere's disc with the cavity removed, ``π (r_max² − r²)``. Valid while
  α + β < 90° (a wider opening cuts below the equator; such joints are rejected).
* **A2** — the lip that keeps the ball in: pulling the ball out along n shears
  the parent along the cylinder of radius r' from the cavity sphere (height
  s = sqrt(r² − r'²)) up to where the parent ends at that radius, the plane h or
  the opening cone at height r'/tan(α + β), whichever is lower:
  ``2π r' max(0, min(h, r'/tan(α + β)) − s)``. This is eq. 6's reduction of the
  open cylinder ``2π r' (h − s)`` for a constant opening φ(θ) = β, integrated in
  closed form (the integrand is r' min(h − s, max(0, f)) with
  f = h − r'/tan(α + β); the paper prints θ r' where r' is meant).
* **A3** — the child's neck: the narrowest section perpendicular to n of the
  union ball ∪ eroded cone ∪ T, ``π min_z ρ(z)²`` with
  ρ(z) = max(sqrt(r'² − z²), z tan α − d / cos α, (z − z_T)/tan β).

Constraints (eq. 4): r_max > r > d and r − d > h > sqrt(r² − (r − d)²),
plus α + β < 90°.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .errors import SettingsError

#: Default opening range β of the paper's "default joints" (a few degrees).
DEFAULT_BETA_DEG = 5.0


@dataclass
class BallSocket:
    """Optimised ball-and-socket parameters (mm, radians) and their areas (mm²)."""

    r_max: float
    d: float
    beta: float
    r: float = float("nan")
    h: float = float("nan")
    areas: tuple[float, float, float] = (float("nan"),) * 3
    feasible: bool = False
    reason: str = ""
    type: str = "ball"
    extra: dict = field(default_factory=dict)
    #: rotation of the joint frame's a about n (rad), from the user's settings
    frame_rotation: float = 0.0

    @property
    def min_area(self) -> float:
        finite = [a for a in self.areas if math.isfinite(a)]
        return float(min(finite)) if len(finite) == 3 else 0.0

    @property
    def r_ball(self) -> float:
        return self.r - self.d

    @property
    def alpha(self) -> float:
        return math.acos(self.h / self.r)

    # -- what carve.JointHull asks of every joint type ---------------------------------
    def fill_params(self, p: np.ndarray) -> None:
        """Write this joint's fields into a hull parameter row (layout in _carve_kernels)."""
        from . import _carve_kernels as _k

        p[_k.TYPE] = _k.TYPE_BALL
        p[_k.R] = self.r
        p[_k.RP] = self.r - self.d
        p[_k.H] = self.h
        p[_k.ALPHA] = self.alpha
        p[_k.BETA] = self.beta
        p[_k.D] = self.d

    def zone_z_lo(self) -> float:
        """Lowest z (joint frame, from c along n) the cut reaches: below the cavity."""
        return -(self.r + self.d)

    def zone_z_top(self, radius: float) -> float:
        """Highest z the cut needs at distance ``radius`` from the axis: where T starts."""
        return (self.h + self.d) / math.cos(self.beta) + radius * math.tan(self.beta)

    def child_point(self, center: np.ndarray, n: np.ndarray) -> np.ndarray:
        """A point of the child part: the ball's centre."""
        return np.array(center, dtype=np.float64)

    def parent_point(self, center: np.ndarray, n: np.ndarray, r_max: float) -> np.ndarray:
        """A point of the parent part: inside the socket's wall below the cavity."""
        depth = self.r + 0.5 * max(r_max - self.r, 0.0)
        return center - depth * n


def joint_frame(n: np.ndarray, rotation: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joint frame [a, n, f] of §5.2: orthonormal, right-handed (a × n = f).

    Defined by the joint location up to a rotation of a about n: ``rotation``
    (radians) turns the default a (``plane_basis(n)[0]``) about n. A hinge turns
    about a; θ = 0 of an elliptical opening φ(θ) lies along f.
    """
    from .locate import plane_basis

    n = np.asarray(n, dtype=np.float64)
    n = n / np.linalg.norm(n)
    u, v = plane_basis(n)
    c, s = math.cos(rotation), math.sin(rotation)
    a = c * u + s * v
    f = np.cross(a, n)
    return a, n, f


def design_joint(spec, r_max: float, d: float, *, a_min: float):
    """The joint the user's :class:`~sdfjoint.settings.JointSpec` asks for, optimised at r_max.

    Ball-and-socket (eq. 4) or hinge (eq. 5); the result has ``feasible`` and
    ``reason`` like :func:`optimize_ball_socket`. ``spec.type == "none"`` is the
    caller's business (no joint).
    """
    if spec.type == "hinge":
        from .hinge import optimize_hinge

        j = optimize_hinge(r_max, d, gamma_f=math.radians(spec.gamma_f_deg),
                           gamma_b=math.radians(spec.gamma_b_deg), a_min=a_min)
    elif spec.type == "ball":
        j = optimize_ball_socket(r_max, d, beta=math.radians(spec.beta_deg), a_min=a_min)
    else:
        raise SettingsError(f"joint type must be ball or hinge here, got '{spec.type}'")
    j.frame_rotation = math.radians(spec.frame_rotation_deg)
    return j


def _neck_radius(r, h, d, beta, n=257):
    """ρ* of A3 for arrays r, h (broadcast), by dense sampling plus the exact crossing."""
    rp = r - d
    alpha = np.arccos(np.clip(h / r, -1.0, 1.0))
    zt = (h + d) / np.cos(beta)
    # exact crossing of the ball and the eroded cone: sqrt(rp² − z²) = z tanα − d/cosα
    ta = np.tan(alpha)
    c0 = d / np.cos(alpha)
    # (1 + ta²) z² − 2 ta c0 z + c0² − rp² = 0, larger root
    A = 1.0 + ta * ta
    Bq = -2.0 * ta * c0
    C = c0 * c0 - rp * rp
    disc = np.maximum(Bq * Bq - 4 * A * C, 0.0)
    z_star = (-Bq + np.sqrt(disc)) / (2 * A)
    z_star = np.clip(z_star, 0.0, rp)
    rho_cross = np.sqrt(np.maximum(rp * rp - z_star * z_star, 0.0))
    rho_cross = np.maximum(rho_cross, z_star * ta - c0)
    if beta > 0:
        rho_cross = np.maximum(rho_cross, (z_star - zt) / math.tan(beta))
    # the T region can only widen the neck; if the cone is empty at the ball's top
    # (rp tanα <= c0) the child is disconnected from its neck: ρ* = 0.
    disconnected = rp * ta - c0 <= 0
    return np.where(disconnected, 0.0, rho_cross)


def ball_socket_areas(r, h, r_max: float, d: float, beta: float):
    """Critical areas (A1, A2, A3) in mm² of the generated ball-and-socket (module docstring).

    ``r`` and ``h`` may be arrays (broadcast). Infeasible parameter pairs give NaN.
    """
    r = np.asarray(r, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    rp = r - d
    s = np.sqrt(np.maximum(r * r - rp * rp, 0.0))
    ok = (r < r_max) & (r > d) & (h < rp) & (h > s)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.arccos(np.clip(h / r, -1.0, 1.0))
        ok &= alpha + beta < math.pi / 2
        a1 = math.pi * (r_max * r_max - r * r)
        top = np.minimum(h, rp / np.tan(alpha + beta))
        a2 = 2.0 * math.pi * rp * np.maximum(0.0, top - s)
        a3 = math.pi * _neck_radius(r, h, d, beta) ** 2
    nan = np.nan
    return (np.where(ok, a1, nan), np.where(ok, a2, nan), np.where(ok, a3, nan))


def _min_area_uv(u, v, r_max, d, beta):
    """min(A1, A2, A3) at normalised coordinates u, v in (0, 1) (0 where infeasible)."""
    r = d + u * (r_max - d)
    rp = r - d
    s = np.sqrt(np.maximum(r * r - rp * rp, 0.0))
    h = s + v * (rp - s)
    a = ball_socket_areas(r, h, r_max, d, beta)
    m = np.fmin(np.fmin(a[0], a[1]), a[2])
    return np.where(np.isnan(m), 0.0, m), r, h


def optimize_ball_socket(r_max: float, d: float, *, beta: float = math.radians(DEFAULT_BETA_DEG),
                         a_min: float = 10.0) -> BallSocket:
    """Maximise min(A1, A2, A3) over (r, h) (eq. 4).

    Max-min of three areas over two parameters: a coarse grid over the feasible
    box (normalised so that every constraint is a box bound), zoomed in around
    the best cell a few times, then polished with Nelder–Mead on −min A_i.
    The joint is rejected (``feasible=False``) when no feasible (r, h) has a
    positive minimal area, or when that area is below ``a_min`` (§4).
    """
    if not (d > 0 and math.isfinite(d)):
        raise SettingsError(f"clearance d must be > 0 mm, got {d}")
    if not (0 <= beta < math.pi / 2):
        raise SettingsError(f"opening range must be in [0, 90) degrees, got {math.degrees(beta)}")
    j = BallSocket(r_max=float(r_max), d=float(d), beta=float(beta))
    if not (r_max > d):
        j.reason = f"infeasible: r_max = {r_max:.3f} mm is not larger than d = {d:.3f} mm"
        return j
    lo = np.array([0.0, 0.0])
    hi = np.array([1.0, 1.0])
    best = (0.0, 0.5, 0.5)
    n = 48
    for _ in range(6):
        us = np.linspace(lo[0], hi[0], n)
        vs = np.linspace(lo[1], hi[1], n)
        U, Vv = np.meshgrid(us, vs, indexing="ij")
        M, _, _ = _min_area_uv(U, Vv, r_max, d, beta)
        i, k = np.unravel_index(int(np.argmax(M)), M.shape)
        if M[i, k] > best[0]:
            best = (float(M[i, k]), float(us[i]), float(vs[k]))
        du = (hi[0] - lo[0]) / (n - 1) * 3
        dv = (hi[1] - lo[1]) / (n - 1) * 3
        lo = np.maximum([best[1] - du, best[2] - dv], 0.0)
        hi = np.minimum([best[1] + du, best[2] + dv], 1.0)
    if best[0] <= 0:
        j.reason = (f"infeasible: no socket radius r and lip height h satisfy the constraints "
                    f"for r_max = {r_max:.3f} mm, d = {d:.3f} mm, range {math.degrees(beta):.1f}°")
        return j

    def neg(x):
        m, _, _ = _min_area_uv(np.clip(x[0], 0, 1), np.clip(x[1], 0, 1), r_max, d, beta)
        return -float(m)

    res = minimize(neg, x0=[best[1], best[2]], method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 400})
    u, v = (float(np.clip(res.x[0], 0, 1)), float(np.clip(res.x[1], 0, 1)))
    if -res.fun < best[0]:
        u, v = best[1], best[2]
    m, r, h = _min_area_uv(np.array(u), np.array(v), r_max, d, beta)
    j.r, j.h = float(r), float(h)
    j.areas = tuple(float(a) for a in ball_socket_areas(j.r, j.h, r_max, d, beta))  # type: ignore[assignment]
    j.feasible = True
    if j.min_area < a_min:
        j.reason = f"too weak: minimal critical area {j.min_area:.2f} mm² < A_min = {a_min:g} mm²"
        j.feasible = False
    return j
