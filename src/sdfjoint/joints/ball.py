"""Ball-and-socket joints whose smallest critical cross-section is maximised (§5.2, eq. 4).

Geometry we generate
--------------------
Joint frame [a, n, f] (:func:`joint_frame`); local coordinates ``x = q·f``,
``y = q·a``, ``z = q·n`` with q = p − c, ρ the distance from the axis, a
direction's *tilt* its angle from n and its *azimuth* θ = atan2(y, x) (θ = 0
along f, 90° along a).

* The **range** Ω is the set of child axis directions the user allows: tilt
  t <= φ(θ) at azimuth θ. The default joint has a constant φ(θ) = β; the
  elliptical range has semi-axes φb along f and φa along a,
  ``φ(θ) = φa φb / sqrt((φa cos θ)² + (φb sin θ)²)`` — the polar form of the
  ellipse through φ(0) = φb and φ(90°) = φa. (The settings' shorthand
  ``φa sin θ + φb cos θ`` has the same axis values but is negative for half
  of the directions, so it cannot be an opening angle; we read it as this
  ellipse.) Twist about the child's own axis is free (§5.2).
* The **child** keeps the ball S(c, r') (r' = r − d), its neck
  K(α) ⊖ d (the cone of half-angle α about n, eroded by d) and
  ``T = {z >= (h + d)/cos φmax + ρ tan φmax}`` above the lip.
* The **parent** keeps ``{z <= h}`` minus the cavity S(c, r) and minus the
  *opening* O = Ω ⊕ α, all directions within angle α of Ω (the union of the
  neck cones of every allowed pose). cos α = h / r puts the cavity's rim on the
  plane z = h at rest. For constant φ = β, O = K(α + β) (the shipped default).
  γ(θ) is O's boundary tilt at azimuth θ: α + β for constant ranges, and for
  the ellipse the geodesic offset of ∂Ω by α, ``cos α b + sin α ν`` (b on ∂Ω,
  ν its outward normal on the sphere), read off at azimuth θ (Ω is convex, so
  O is {tilt <= γ(θ)}).

Every allowed pose R keeps the gap d: R(S(c, r')) = S(c, r') is d inside the
cavity; R(K(α) ⊖ d) = R(K(α)) ⊖ d ⊂ O ⊖ d; R(T) ⊂ {z >= h + d} because T's
supporting planes are tilted by φmax >= the pose's tilt.

Critical areas of that geometry (derived from it; §5.2 / Fig. 7, 8)
--------------------------------------------------------------------
* **A1** — the parent's section through the equator z = 0: the annulus
  r <= ρ <= r_max (the inscribed sphere's disc minus the cavity) minus the
  directions that the opening reaches at tilt 90°:
  ``A1 = ½ (r_max² − r²) (2π − W)``, W = |{θ : γ(θ) >= 90°}|. This is the
  paper's "similar reduction of A1" when max φ + α exceeds 90°: the opening is
  a cone with apex c, so its section by the equator's plane is a union of
  sectors. For a constant range W is 0 or 2π (the parent is cut through).
* **A2** — the lip that keeps the ball in: pulling the ball out along n shears
  the parent on the cylinder ρ = r' between the cavity (height
  s = sqrt(r² − r'²)) and where the parent ends at that radius, the plane h
  or the opening (height r' cot γ(θ)):
  ``A2 = ∫ r' max(0, min(h, r' cot γ(θ)) − s) dθ``. This is eq. 6: the open
  cylinder 2π r' (h − s) minus ∫ min(h − s, max(0, f(θ))) r' dθ with
  f = h − r' cot γ(θ); the paper prints "θ r' dθ" where r' dθ is meant, calls
  h − s the cylinder's height s, and writes α + φ(θ) for γ(θ), which is exact
  only for constant ranges. Constant φ = β integrates in closed form,
  ``2π r' max(0, min(h, r' cot(α + β)) − s)``.
* **A3** — the child's neck: the narrowest section perpendicular to n of
  ball ∪ eroded cone ∪ T, ``π min_z ρ(z)²`` with
  ρ(z) = max(sqrt(r'² − z²), z tan α − d / cos α, (z − z_T) / tan φmax).

Constraints (eq. 4): r_max > r > d and r − d > h > sqrt(r² − (r − d)²).

Friction bumps (§5.3)
---------------------
``bump_count`` spheres of radius r_b centred on the ball's surface, in a ring
below the equator: at height z = −1.5 (r_b + d), so the dimples (radius
r_b + d, same centres, cut from the socket wall) keep 0.5 (r_b + d) away from
the A1 section and from A2's cylinder, sit in the thick base of the socket that
no range reaches, and stay in contact with the cavity wall in every pose. The
default count is 6 (``DEFAULT_BUMPS``). A bump whose dimple would meet the
opening is dropped (the reason lands in ``extra["bumps_dropped"]``); the carve
also drops bumps whose dimple would break through the body's surface
(:meth:`sdfjoint.carving.hulls.JointHull.build`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import minimize

from . import _ball_kernels as _sk
from . import _row as _k
from ..errors import SettingsError
from ..tolerances import defaults
from .frame import rotation_about, rotation_to
from .registry import KERNEL_BALL, Joint, register_joint

#: Default opening range β of the paper's "default joints" (a few degrees).
DEFAULT_BETA_DEG = defaults.beta_deg
#: Friction bumps in the ring when the joint settings do not say (§5.3).
DEFAULT_BUMPS = 6
#: The bumps' ring sits this many dimple radii (r_b + d) below the equator.
BUMP_DEPTH = 1.5
#: Samples over θ of the opening's boundary for the elliptical areas.
N_THETA = 360
_N_ALPHA = 721
#: the γ table that tells _socket_kernels a range is constant
_CONSTANT_TABLE = np.zeros((1, 1))
#: gradient of the epigraph objective −t (exactly what finite differences give)
_DT = np.array([0.0, 0.0, -1.0])


class Opening:
    """A ball-and-socket's range: opening angle φ(θ) about n (radians; module docstring).

    ``Opening(beta, beta)`` is the constant default range; ``Opening(phi_a, phi_b)``
    the ellipse with semi-axes φb along f (θ = 0) and φa along a (θ = 90°).
    """

    def __init__(self, phi_a: float, phi_b: float):
        for name, v in (("phi_a", phi_a), ("phi_b", phi_b)):
            if not (math.isfinite(v) and 0 <= v < math.pi / 2):
                raise SettingsError(f"opening angle {name} must be in [0, 90) degrees, "
                                    f"got {math.degrees(v):g}")
        if phi_a != phi_b and min(phi_a, phi_b) == 0:
            raise SettingsError("an elliptical range needs both phi_a and phi_b > 0 degrees "
                                "(a range in one plane is a hinge's)")
        self.phi_a = float(phi_a)
        self.phi_b = float(phi_b)

    @classmethod
    def constant(cls, beta: float) -> "Opening":
        return cls(beta, beta)

    @property
    def is_constant(self) -> bool:
        return self.phi_a == self.phi_b

    @property
    def phi_max(self) -> float:
        return max(self.phi_a, self.phi_b)

    @property
    def phi_min(self) -> float:
        return min(self.phi_a, self.phi_b)

    def __repr__(self) -> str:
        return f"Opening(phi_a={math.degrees(self.phi_a):.2f}°, phi_b={math.degrees(self.phi_b):.2f}°)"

    def phi(self, theta):
        """φ(θ) (radians) at azimuths θ."""
        theta = np.asarray(theta, dtype=np.float64)
        if self.is_constant:
            return np.full(theta.shape, self.phi_a)
        a, b = self.phi_a, self.phi_b
        return a * b / np.sqrt((a * np.cos(theta)) ** 2 + (b * np.sin(theta)) ** 2)

    def boundary(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """Points b(θ) of ∂Ω and their outward normals ν (local x=f, y=a, z=n), (..., 3) each."""
        theta = np.asarray(theta, dtype=np.float64)
        ph = self.phi(theta)
        b = np.stack([np.sin(ph) * np.cos(theta), np.sin(ph) * np.sin(theta), np.cos(ph)], axis=-1)
        eps = 1e-6
        ph1, ph0 = self.phi(theta + eps), self.phi(theta - eps)
        b1 = np.stack([np.sin(ph1) * np.cos(theta + eps), np.sin(ph1) * np.sin(theta + eps), np.cos(ph1)], -1)
        b0 = np.stack([np.sin(ph0) * np.cos(theta - eps), np.sin(ph0) * np.sin(theta - eps), np.cos(ph0)], -1)
        t = b1 - b0
        nu = np.cross(t, b)
        norm = np.linalg.norm(nu, axis=-1, keepdims=True)
        # at the pole (φ = 0) the normal is the meridian's direction
        mer = np.stack([np.cos(ph) * np.cos(theta), np.cos(ph) * np.sin(theta), -np.sin(ph)], axis=-1)
        nu = np.where(norm > 1e-12, nu / np.maximum(norm, 1e-300), mer)
        return b, nu

    def dilated(self, alpha: float, n: int = 2048) -> np.ndarray:
        """Points of ∂(Ω ⊕ α), the opening's boundary directions, (n, 3) local."""
        b, nu = _boundary_samples(self.phi_a, self.phi_b, n)
        return math.cos(alpha) * b + math.sin(alpha) * nu

    def gamma(self, alpha: float, theta) -> np.ndarray:
        """γ(θ): the opening Ω ⊕ α's boundary tilt at azimuths θ (radians)."""
        theta = np.asarray(theta, dtype=np.float64)
        if self.is_constant:
            return np.full(theta.shape, alpha + self.phi_a)
        e = self.dilated(alpha)
        t = np.arccos(np.clip(e[:, 2], -1, 1))
        psi = np.arctan2(e[:, 1], e[:, 0])
        order = np.argsort(psi)
        return np.interp(np.mod(theta + math.pi, 2 * math.pi) - math.pi, psi[order], t[order],
                         period=2 * math.pi)

    @property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        return _gamma_table(self.phi_a, self.phi_b)

    def gamma_samples(self, alpha) -> np.ndarray:
        """γ at the N_THETA azimuths (i + ½) 2π / N_THETA for α of any shape: (..., N_THETA)."""
        alpha = np.asarray(alpha, dtype=np.float64)
        if self.is_constant:
            return np.broadcast_to((alpha + self.phi_a)[..., None], alpha.shape + (N_THETA,))
        alphas, tab = self._table
        f = np.clip(alpha / (alphas[1] - alphas[0]), 0, len(alphas) - 1.000001)
        j = f.astype(np.int64)
        w = (f - j)[..., None]
        return tab[j] * (1 - w) + tab[j + 1] * w

    def angle_to(self, u: np.ndarray) -> np.ndarray:
        """Signed angle (radians, negative inside) from local unit directions u (..., 3) to Ω."""
        u = np.asarray(u, dtype=np.float64)
        th = (np.arange(4096) + 0.5) * 2 * math.pi / 4096
        b, _ = self.boundary(th)
        dots = u.reshape(-1, 3) @ b.T
        ang = np.arccos(np.clip(dots.max(axis=1), -1, 1)).reshape(u.shape[:-1])
        tilt = np.arccos(np.clip(u[..., 2], -1, 1))
        inside = tilt <= self.phi(np.arctan2(u[..., 1], u[..., 0]))
        return np.where(inside, -ang, ang)


@lru_cache(maxsize=64)
def _boundary_samples(phi_a: float, phi_b: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    th = (np.arange(n) + 0.5) * 2 * math.pi / n
    b, nu = Opening(phi_a, phi_b).boundary(th)
    b.setflags(write=False)
    nu.setflags(write=False)
    return b, nu


@lru_cache(maxsize=64)
def _gamma_table(phi_a: float, phi_b: float) -> tuple[np.ndarray, np.ndarray]:
    """γ(θ_i; α_j) on N_THETA azimuths × _N_ALPHA neck angles in [0, 90°] (elliptical ranges)."""
    alphas = np.linspace(0.0, math.pi / 2, _N_ALPHA)
    th = (np.arange(N_THETA) + 0.5) * 2 * math.pi / N_THETA
    b, nu = _boundary_samples(phi_a, phi_b, 2048)
    e = np.cos(alphas)[:, None, None] * b[None] + np.sin(alphas)[:, None, None] * nu[None]
    t = np.arccos(np.clip(e[..., 2], -1, 1))
    psi = np.arctan2(e[..., 1], e[..., 0])
    tab = np.empty((len(alphas), N_THETA))
    for k in range(len(alphas)):
        o = np.argsort(psi[k])
        tab[k] = np.interp(th, psi[k, o], t[k, o], period=2 * math.pi)
    tab.setflags(write=False)
    return alphas, tab


@register_joint("ball")
@dataclass(kw_only=True)
class BallSocket(Joint):
    """Optimised ball-and-socket parameters (mm, radians) and their areas (mm²).

    ``beta`` is the largest opening angle φmax (the constant β of default joints);
    ``opening`` the full range (module docstring).
    """

    beta: float
    r: float = float("nan")
    h: float = float("nan")
    opening: Opening | None = None

    kernel = KERNEL_BALL
    #: β < 90° (eq. 4 needs it); towards 90° T starts (h + d) / cos β up the child and the cut runs far along it
    max_range_deg = 80.0

    def __post_init__(self):
        if self.opening is None:
            self.opening = Opening.constant(self.beta)

    @classmethod
    def design(cls, spec, r_max: float, d: float, *, a_min: float, bump_radius: float,
               bumps: int | None) -> "BallSocket":
        """Eq. 4 at r_max: the spec's elliptical range when ``phi_a_deg`` and ``phi_b_deg`` are set,
        else its constant ``beta_deg``."""
        pa, pb = spec.phi_a_deg, spec.phi_b_deg
        if (pa is None) != (pb is None):
            raise SettingsError("an elliptical range needs both phi_a_deg and phi_b_deg")
        kw = {}
        if pa is not None:
            kw = dict(phi_a=math.radians(pa), phi_b=math.radians(pb))
        return optimize_ball_socket(r_max, d, beta=math.radians(spec.beta_deg), a_min=a_min,
                                    bump_radius=bump_radius, bumps=DEFAULT_BUMPS if bumps is None else bumps,
                                    **kw)

    @property
    def r_ball(self) -> float:
        return self.r - self.d

    @property
    def alpha(self) -> float:
        return math.acos(self.h / self.r)

    # -- the hull (sdfjoint.carving) ---------------------------------------------------
    def fill_params(self, p: np.ndarray) -> None:
        """Write this joint's fields into a hull parameter row (layout in :mod:`sdfjoint.joints._row`)."""
        p[_k.R] = self.r
        p[_k.RP] = self.r - self.d
        p[_k.H] = self.h
        p[_k.ALPHA] = self.alpha
        p[_k.BETA] = self.beta
        p[_k.D] = self.d
        for (ks, kc), ang in (((_k.BX_SAB, _k.BX_CAB), self.alpha + self.beta),
                              ((_k.BX_SA, _k.BX_CA), self.alpha),
                              ((_k.BX_STB, _k.BX_CTB), 0.5 * math.pi - self.beta)):
            p[ks], p[kc] = math.sin(ang), math.cos(ang)
        op = self.opening
        if not op.is_constant:
            p[_k.BX_ELLIPTIC] = 1.0
            p[_k.BX_PHIA] = op.phi_a
            p[_k.BX_PHIB] = op.phi_b
            p[_k.BX_PHIMIN] = op.phi_min
            p[_k.BX_EXACT] = _k.EXACT_WITHIN

    def zone_z_lo(self, radius: float) -> float:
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

    # -- friction bumps and motion (§5.3; used by carve and sdfjoint.checks.motion) ----------
    def bump_local(self) -> np.ndarray:
        """Bump centres in the local frame (x=f, y=a, z=n), (k, 3); the ring below the equator.

        Bumps whose dimple would reach into the opening are left out (and named in
        ``extra["bumps_dropped"]``).
        """
        k = int(self.bump_count) if self.bump_radius > 0 else 0
        if k <= 0 or not math.isfinite(self.r):
            return np.zeros((0, 3))
        rp = self.r_ball
        rd = self.bump_radius + self.d
        zb = -BUMP_DEPTH * rd
        if -zb >= rp * math.cos(math.radians(30)):
            self.extra["bumps_dropped"] = (f"all {k}: the ball (r' = {rp:.2f} mm) is too small for "
                                           f"bumps of radius {self.bump_radius:g} mm")
            return np.zeros((0, 3))
        rho = math.sqrt(rp * rp - zb * zb)
        th = (np.arange(k) + 0.5) * 2 * math.pi / k
        pts = np.stack([rho * np.cos(th), rho * np.sin(th), np.full(k, zb)], axis=1)
        # the dimple must stay clear of the opening Ω ⊕ α (angular radius of the dimple)
        ang = math.asin(min(1.0, rd / rp))
        u = pts / rp
        if self.opening.is_constant:
            off = np.arccos(np.clip(u[:, 2], -1, 1)) - (self.alpha + self.beta)
        else:
            off = self.opening.angle_to(u) - self.alpha
        ok = off > ang
        if not ok.all():
            self.extra["bumps_dropped"] = f"{int((~ok).sum())} of {k}: their dimples would meet the opening"
        return pts[ok]

    def bump_centres(self, center: np.ndarray, a: np.ndarray, n: np.ndarray, f: np.ndarray) -> np.ndarray:
        """World centres of the friction bumps (k, 3) for the joint frame [a, n, f] at ``center``."""
        loc = self.bump_local()
        M = np.stack([f, a, n], axis=1)
        return np.asarray(center, dtype=np.float64) + loc @ M.T

    @property
    def contact_radius(self) -> float:
        """Distance from c at which the range's limits are met (the cavity's rim), mm."""
        return self.r

    @property
    def motion_radius(self) -> float:
        """Distance from c within which the parts meet over the range (mm): the lip's outer edge.

        The cavity (r) and the opening's face up to the lip's top plane h, at
        distance h / cos(α + φmax) from c, with a margin of d + r_b; r_max when
        the opening reaches the equator.
        """
        g = self.alpha + self.beta
        top = self.h / math.cos(g) if g < math.pi / 2 - 1e-3 else self.r_max
        return min(self.r_max, max(self.r, top)) + self.d + self.bump_radius

    def range_rotations(self, a: np.ndarray, n: np.ndarray, f: np.ndarray, step: float):
        """Rotations about c (world frame, ``x' = c + R (x − c)``) inside and just beyond the range.

        ``inside`` (M, 3, 3): child axis directions sampled over θ and over the
        opening angle 0 .. φ(θ) every ``step`` (rad), each with a twist about the
        child's axis (free for a ball). ``beyond`` (K, 3, 3): the axis moved
        outward across ∂Ω, along its normal, by d / r (the clearance d, used up
        at the cavity's rim) plus one ``step``.
        """
        op = self.opening
        m = int(min(24, max(8, math.ceil(2 * math.pi * math.sin(max(op.phi_max, 1e-3)) / step))))
        th = np.arange(m) * 2 * math.pi / m
        b, nu = op.boundary(th)
        ph = op.phi(th)
        inside = [np.eye(3), rotation_about(np.array([0, 0, 1.0]), 0.5 * math.pi)]
        golden = math.pi * (3 - math.sqrt(5))
        idx = 0
        for t, p_t in zip(th, ph):
            kk = max(1, int(math.ceil(p_t / step)))
            for k in range(1, kk + 1):
                tilt = p_t * k / kk
                axis = np.array([math.sin(tilt) * math.cos(t), math.sin(tilt) * math.sin(t), math.cos(tilt)])
                idx += 1
                inside.append(rotation_to(axis) @ rotation_about(np.array([0, 0, 1.0]), golden * idx))
        eps = self.d / self.contact_radius + step
        beyond = []
        for bb, nn in zip(b, nu):
            axis = math.cos(eps) * bb + math.sin(eps) * nn
            beyond.append(rotation_to(axis / np.linalg.norm(axis)))
        M = np.stack([f, a, n], axis=1)
        to_world = lambda R: np.einsum("ij,njk,lk->nil", M, np.asarray(R), M)  # noqa: E731
        return to_world(inside), to_world(beyond)

    def capture_play(self, w: np.ndarray, a: np.ndarray, n: np.ndarray, f: np.ndarray) -> np.ndarray:
        """How far (mm) the ball can translate along world unit directions w (k, 3) before it meets the socket.

        d where w points at the cavity wall; through the opening, the first contact
        with the rim (the cavity sphere's intersection with ∂(Ω ⊕ α)) of a ball
        S(t w, r'): ``t = p·w − sqrt(r'² − r² + (p·w)²)`` minimised over rim points p.
        """
        w = np.asarray(w, dtype=np.float64).reshape(-1, 3)
        M = np.stack([f, a, n], axis=1)
        wl = w @ M
        r, rp = self.r, self.r_ball
        if self.opening.is_constant:
            ang = np.arccos(np.clip(wl[:, 2], -1, 1)) - self.beta
            ring_t = np.arange(1024) * 2 * math.pi / 1024
            g = self.alpha + self.beta
            rim = np.stack([np.sin(g) * np.cos(ring_t), np.sin(g) * np.sin(ring_t),
                            np.full_like(ring_t, math.cos(g))], axis=1)
        else:
            ang = self.opening.angle_to(wl)
            rim = self.opening.dilated(self.alpha, 1024)
        rim = r * rim
        pw = wl @ rim.T
        disc = rp * rp - r * r + pw * pw
        t = np.where((disc >= 0) & (pw > 0), pw - np.sqrt(np.maximum(disc, 0)), np.inf)
        through = ang < self.alpha
        return np.where(through, np.minimum(t.min(axis=1), np.inf), self.d)


    # -- the report ----------------------------------------------------------------------
    def parameters(self) -> dict:
        """r, h and the range (degrees): β, or φa and φb of an elliptical one."""
        p = {"r": _mm(self.r), "h": _mm(self.h)}
        if not self.opening.is_constant:
            p.update({"phi_a_deg": _deg(self.opening.phi_a), "phi_b_deg": _deg(self.opening.phi_b)})
        else:
            p["beta_deg"] = _deg(self.beta)
        return p

    def report_fields(self) -> dict:
        out = super().report_fields()
        out["opening"] = {"phi_a": round(math.degrees(self.opening.phi_a), 6),
                          "phi_b": round(math.degrees(self.opening.phi_b), 6)}
        return out

    @classmethod
    def from_report(cls, fields: dict) -> "BallSocket":
        j = super().from_report(fields)
        if "opening" in fields:
            j.opening = Opening(math.radians(fields["opening"]["phi_a"]), math.radians(fields["opening"]["phi_b"]))
        return j


def _mm(x) -> float | None:
    return round(float(x), 4) if math.isfinite(float(x)) else None


def _deg(x) -> float:
    return round(math.degrees(float(x)), 3)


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


def _positive_measure(g: np.ndarray, dth: float) -> np.ndarray:
    """|{θ : g(θ) >= 0}| for periodic samples g (..., N), g linear between samples."""
    g1 = np.roll(g, -1, axis=-1)
    both = (g >= 0) & (g1 >= 0)
    mixed = (g >= 0) != (g1 >= 0)
    pos = np.where(g >= 0, g, g1)
    frac = np.where(mixed, np.abs(pos) / np.maximum(np.abs(g) + np.abs(g1), 1e-300), 0.0)
    return dth * (both.sum(axis=-1) + frac.sum(axis=-1))


def ball_socket_areas(r, h, r_max: float, d: float, beta: float, *, opening: Opening | None = None):
    """Critical areas (A1, A2, A3) in mm² of the generated ball-and-socket (module docstring).

    ``r`` and ``h`` may be arrays (broadcast). Infeasible parameter pairs give NaN.
    ``opening`` (default: the constant ``beta``) is the range; ``beta`` is then
    ignored in favour of ``opening.phi_max``.
    """
    op = opening if opening is not None else Opening.constant(beta)
    r = np.asarray(r, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    r, h = np.broadcast_arrays(r, h)
    rp = r - d
    s = np.sqrt(np.maximum(r * r - rp * rp, 0.0))
    ok = (r < r_max) & (r > d) & (h < rp) & (h > s)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.arccos(np.clip(h / r, -1.0, 1.0))
        ring = 0.5 * (r_max * r_max - r * r)
        if op.is_constant:
            g = alpha + op.phi_a
            a1 = np.where(g >= 0.5 * math.pi, 0.0, 2 * math.pi * ring)
            top = np.where(g >= 0.5 * math.pi, -1.0, np.minimum(h, rp / np.tan(g)))
            a2 = 2.0 * math.pi * rp * np.maximum(0.0, top - s)
        else:
            a1 = np.empty(r.shape)
            a2 = np.empty(r.shape)
            dth = 2 * math.pi / N_THETA
            fa, fr, fh, frp, fs = (x.reshape(-1) for x in (alpha, r, h, rp, s))
            o1, o2 = a1.reshape(-1), a2.reshape(-1)
            for i in range(0, fa.size, 4096):
                sl = slice(i, i + 4096)
                gam = op.gamma_samples(fa[sl])
                W = _positive_measure(gam - 0.5 * math.pi, dth)
                o1[sl] = 0.5 * (r_max * r_max - fr[sl] ** 2) * (2 * math.pi - W)
                cot = np.cos(gam) / np.maximum(np.sin(gam), 1e-300)
                top = np.minimum(fh[sl, None], frp[sl, None] * cot)
                o2[sl] = frp[sl] * dth * np.maximum(0.0, top - fs[sl, None]).sum(axis=-1)
        a3 = math.pi * _neck_radius(r, h, d, op.phi_max) ** 2
    nan = np.nan
    return (np.where(ok, a1, nan), np.where(ok, a2, nan), np.where(ok, a3, nan))


def _uv_to_rh(u, v, r_max, d):
    r = d + u * (r_max - d)
    rp = r - d
    s = np.sqrt(np.maximum(r * r - rp * rp, 0.0))
    return r, s + v * (rp - s)


def _areas_uv(u, v, r_max, d, op):
    r, h = _uv_to_rh(u, v, r_max, d)
    return ball_socket_areas(r, h, r_max, d, op.phi_max, opening=op), r, h


def _min_area_uv(u, v, r_max, d, op):
    """min(A1, A2, A3) at normalised coordinates u, v in (0, 1) (0 where infeasible)."""
    a, r, h = _areas_uv(u, v, r_max, d, op)
    m = np.fmin(np.fmin(a[0], a[1]), a[2])
    return np.where(np.isnan(m), 0.0, m), r, h


#: SLSQP's box (u, v, t) and the step of its finite differences (scipy's default epsilon)
_SLSQP_LB = (1e-6, 1e-6, 0.0)
_SLSQP_UB = np.array([1 - 1e-6, 1 - 1e-6, np.inf])
_FD_STEP = math.sqrt(np.finfo(float).eps)


def _fd_jacobian(fun, x):
    """The constraints' Jacobian as SLSQP estimates it without one (forward differences of
    step ``_FD_STEP``, turned back at the box as ``scipy.optimize._numdiff`` does), without
    its overhead; the same numbers, so SLSQP takes the same steps."""
    lb = np.asarray(_SLSQP_LB)
    ub = _SLSQP_UB
    x0 = np.asarray(x, dtype=np.float64)
    if (x0 < lb).any() or (x0 > ub).any():
        x0 = np.clip(x0, lb, ub)
    f0 = np.atleast_1d(fun(x0))
    J = np.empty((f0.size, x0.size))
    for i in range(x0.size):
        h = _FD_STEP
        lower, upper = x0[i] - lb[i], ub[i] - x0[i]
        fitting = abs(h) <= max(lower, upper)
        if fitting and not (lb[i] <= x0[i] + h <= ub[i]):
            h = -h
        elif not fitting:
            h = upper if upper >= lower else -lower
        x1 = x0.copy()
        x1[i] = x0[i] + h
        J[:, i] = (np.atleast_1d(fun(x1)) - f0) / ((x0[i] + h) - x0[i])
    return J


def optimize_ball_socket(r_max: float, d: float, *, beta: float = math.radians(DEFAULT_BETA_DEG),
                         a_min: float = 10.0, phi_a: float | None = None, phi_b: float | None = None,
                         bump_radius: float = 0.0, bumps: int = DEFAULT_BUMPS) -> BallSocket:
    """Maximise min(A1, A2, A3) over (r, h) (eq. 4), areas and reductions recomputed each step.

    The feasible set is normalised to the unit square (u, v) so that every
    constraint of eq. 4 is a box bound. A coarse 32×32 grid finds the basin;
    then the max-min problem in epigraph form, max t s.t. A_i(u, v) >= t, is
    solved with SLSQP, and Nelder–Mead on −min A_i polishes (the areas have
    kinks where the active section changes). The joint is rejected
    (``feasible=False``) when no feasible (r, h) has a positive minimal area, or
    when that area is below ``a_min`` (§4). ``phi_a``/``phi_b`` (radians, both
    or neither) make the range elliptical; otherwise it is the constant ``beta``.
    """
    if not (d > 0 and math.isfinite(d)):
        raise SettingsError(f"clearance d must be > 0 mm, got {d}")
    if phi_a is None and phi_b is None:
        if not (0 <= beta < math.pi / 2):
            raise SettingsError(f"opening range must be in [0, 90) degrees, got {math.degrees(beta)}")
        op = Opening.constant(beta)
    elif phi_a is None or phi_b is None:
        raise SettingsError("an elliptical range needs both phi_a and phi_b")
    else:
        op = Opening(phi_a, phi_b)
    if bump_radius < 0 or not math.isfinite(bump_radius):
        raise SettingsError(f"bump radius r_b must be >= 0 mm, got {bump_radius}")
    j = BallSocket(r_max=float(r_max), d=float(d), beta=op.phi_max, opening=op,
                   bump_radius=float(bump_radius), bump_count=int(bumps) if bump_radius > 0 else 0)
    if not (r_max > d):
        j.reason = f"infeasible: r_max = {r_max:.3f} mm is not larger than d = {d:.3f} mm"
        return j
    # the areas at one point in numba (_socket_kernels follows ball_socket_areas)
    if op.is_constant:
        tab, dalpha = _CONSTANT_TABLE, 1.0
    else:
        alphas, tab = op._table
        dalpha = float(alphas[1] - alphas[0])
    fix = (float(r_max), float(d), float(op.phi_max), tab, dalpha)
    best = tuple(float(x) for x in _sk.grid_search(32, *fix))
    if best[0] <= 0:
        j.reason = (f"infeasible: no socket radius r and lip height h satisfy the constraints "
                    f"for r_max = {r_max:.3f} mm, d = {d:.3f} mm, range {op!r}")
        return j
    scale = best[0]

    def min_at(x):
        return float(_sk.min_area_uv(float(x[0]), float(x[1]), *fix))

    def cons(x):
        r, h = _sk.uv_to_rh(min(max(float(x[0]), 0.0), 1.0), min(max(float(x[1]), 0.0), 1.0), r_max, d)
        return np.nan_to_num(np.array(_sk.areas(r, h, *fix)), nan=0.0) / scale - x[2]

    cands = [best]
    res = minimize(lambda x: -x[2], x0=[best[1], best[2], 1.0], method="SLSQP", jac=lambda x: _DT,
                   bounds=list(zip(_SLSQP_LB, (1 - 1e-6, 1 - 1e-6, None))),
                   constraints=[{"type": "ineq", "fun": cons, "jac": lambda x: _fd_jacobian(cons, x)}],
                   options={"ftol": 1e-12, "maxiter": 200})
    if res.x is not None:
        cands.append((min_at(res.x), float(res.x[0]), float(res.x[1])))
    x0 = max(cands)[1:]
    # Nelder-Mead (scipy's, in numba) from the simplex x0, x0 + 0.02 e_u, x0 + 0.02 e_v
    sim = np.array([x0, (x0[0] + 0.02, x0[1]), (x0[0], x0[1] + 0.02)], dtype=np.float64)
    xu, xv, _ = _sk.nelder_mead(sim, *fix, 1e-10, 1e-12 * scale, 600)
    cands.append((min_at((xu, xv)), float(np.clip(xu, 0, 1)), float(np.clip(xv, 0, 1))))
    _, u, v = max(cands)
    r, h = _uv_to_rh(np.array(u), np.array(v), r_max, d)
    j.r, j.h = float(r), float(h)
    j.areas = tuple(float(a) for a in ball_socket_areas(j.r, j.h, r_max, d, op.phi_max,  # type: ignore[assignment]
                                                        opening=op))
    j.feasible = True
    if j.min_area < a_min:
        j.reason = f"too weak: minimal critical area {j.min_area:.2f} mm² < A_min = {a_min:g} mm²"
        j.feasible = False
    if j.bump_count:
        j.extra["bumps"] = int(len(j.bump_local()))
    return j
