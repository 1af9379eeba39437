"""Ball-and-socket optimiser (§5.2, eq. 4) against brute force."""

import math

import numpy as np
import pytest

from sdfjoint.errors import SettingsError
from sdfjoint.joints.ball import ball_socket_areas, optimize_ball_socket


def brute_force(r_max, d, beta, n=1200):
    """Dense search over the feasible (r, h) box."""
    r = np.linspace(d, r_max, n)[1:-1]
    R, U = np.meshgrid(r, np.linspace(0, 1, n)[1:-1], indexing="ij")
    rp = R - d
    s = np.sqrt(R * R - rp * rp)
    H = s + U * (rp - s)
    a = ball_socket_areas(R, H, r_max, d, beta)
    m = np.fmin(np.fmin(a[0], a[1]), a[2])
    return np.nanmax(m)


@pytest.mark.parametrize("r_max,d,beta_deg", [(5.0, 0.3, 5.0), (8.0, 0.3, 5.0), (4.0, 0.2, 0.0),
                                               (6.0, 0.5, 10.0), (12.0, 0.3, 3.0)])
def test_optimum_matches_brute_force_and_balances_areas(r_max, d, beta_deg):
    beta = math.radians(beta_deg)
    j = optimize_ball_socket(r_max, d, beta=beta, a_min=0.0)
    assert j.feasible
    bf = brute_force(r_max, d, beta)
    # never worse than the dense grid, and not better than the true max (grid is within 0.5%)
    assert j.min_area >= bf * (1 - 1e-6)
    assert j.min_area <= bf * 1.005
    a1, a2, a3 = j.areas
    # the max-min point has three equal critical areas here (interior point A of §5.2)
    assert max(a1, a2, a3) - min(a1, a2, a3) < 1e-3 * min(a1, a2, a3)
    # constraints of eq. 4
    assert r_max > j.r > d
    assert j.r - d > j.h > math.sqrt(j.r ** 2 - (j.r - d) ** 2)


def test_areas_follow_their_definitions():
    r, h, r_max, d = 4.0, 2.5, 5.0, 0.3
    a1, a2, a3 = ball_socket_areas(r, h, r_max, d, 0.0)
    assert a1 == pytest.approx(math.pi * (r_max ** 2 - r ** 2))
    rp = r - d
    s = math.sqrt(r * r - rp * rp)
    assert a2 == pytest.approx(2 * math.pi * rp * (h - s))  # no reduction at β = 0
    # the neck cannot be wider than the ball's section at the lip
    assert 0 < a3 < math.pi * (rp ** 2 - h ** 2) + 1e-9


def test_range_reduces_the_lip_area():
    r, h, r_max, d = 4.0, 3.0, 5.0, 0.3
    _, a2_0, _ = ball_socket_areas(r, h, r_max, d, 0.0)
    _, a2_20, _ = ball_socket_areas(r, h, r_max, d, math.radians(20))
    assert a2_20 < a2_0


def test_infeasible_and_weak_joints_are_rejected():
    j = optimize_ball_socket(0.25, 0.3)
    assert not j.feasible and "infeasible" in j.reason
    j = optimize_ball_socket(2.0, 0.3, a_min=10.0)
    assert not j.feasible and "A_min" in j.reason
    assert 0 < j.min_area < 10.0


def test_bad_settings_raise():
    with pytest.raises(SettingsError):
        optimize_ball_socket(5.0, 0.0)
    with pytest.raises(SettingsError):
        optimize_ball_socket(5.0, 0.3, beta=math.radians(95))


# -- ranges φ(θ) (§5.2 User-Intervention, Fig. 8) ---------------------------------------
from sdfjoint.joints import design_joint
from sdfjoint.joints.ball import Opening
from sdfjoint.joints.frame import joint_frame  # noqa: E402
from sdfjoint.joints.settings import JointSpec  # noqa: E402


def brute_force_opening(r_max, d, op, n=260):
    r = np.linspace(d, r_max, n)[1:-1]
    R, U = np.meshgrid(r, np.linspace(0, 1, n)[1:-1], indexing="ij")
    rp = R - d
    s = np.sqrt(R * R - rp * rp)
    H = s + U * (rp - s)
    a = ball_socket_areas(R, H, r_max, d, op.phi_max, opening=op)
    return np.nanmax(np.fmin(np.fmin(a[0], a[1]), a[2]))


@pytest.mark.parametrize("r_max,d,pa,pb", [(5.0, 0.3, 10.0, 25.0), (6.0, 0.4, 30.0, 8.0),
                                           (5.0, 0.3, 8.0, 70.0)])
def test_elliptic_optimum_matches_brute_force(r_max, d, pa, pb):
    op = Opening(math.radians(pa), math.radians(pb))
    j = optimize_ball_socket(r_max, d, phi_a=op.phi_a, phi_b=op.phi_b, a_min=0.0)
    assert j.feasible and j.opening.phi_a == op.phi_a
    bf = brute_force_opening(r_max, d, op)
    assert j.min_area >= bf * (1 - 1e-6)
    assert j.min_area <= bf * 1.01  # the 260² grid is within 1% of the maximum
    assert max(j.areas) - min(j.areas) < 1e-3 * min(j.areas)


def test_circular_ellipse_is_the_constant_range():
    r, h, r_max, d, beta = 4.0, 3.0, 5.0, 0.3, math.radians(12)
    const = ball_socket_areas(r, h, r_max, d, beta)
    ell = ball_socket_areas(r, h, r_max, d, beta, opening=Opening(beta, beta * (1 + 1e-9)))
    assert np.allclose(const, ell, rtol=1e-4)


def test_opening_boundary_is_the_dilation_of_the_range():
    """γ(θ) (the opening's boundary tilt) is where the angle to Ω reaches α, by brute force."""
    op = Opening(math.radians(12), math.radians(35))
    alpha = math.radians(40)
    th = np.linspace(0, 2 * math.pi, 37)[:-1]
    g = op.gamma(alpha, th)
    for t, gt in zip(th, g):
        for tilt, sign in ((gt - 0.01, -1), (gt + 0.01, 1)):
            u = np.array([math.sin(tilt) * math.cos(t), math.sin(tilt) * math.sin(t), math.cos(tilt)])
            assert sign * (op.angle_to(u) - alpha) > 0
    # along the axes the dilation is radial: γ = α + φ
    assert g[0] == pytest.approx(alpha + op.phi_b, abs=1e-4)
    assert g[9] == pytest.approx(alpha + op.phi_a, abs=1e-4)
    # φ(θ) is the ellipse through φb at θ = 0 and φa at 90°, and never negative
    assert op.phi(0.0) == pytest.approx(op.phi_b) and op.phi(math.pi / 2) == pytest.approx(op.phi_a)
    assert (op.phi(th) >= op.phi_min - 1e-12).all()


def test_a1_and_a2_reductions_follow_the_opening():
    """A1 loses the sectors where the opening passes the equator; A2 integrates eq. 6."""
    r, h, r_max, d = 4.2, 3.3, 5.0, 0.3
    alpha = math.acos(h / r)
    op = Opening(math.radians(8), math.radians(70))
    a1, a2, _ = ball_socket_areas(r, h, r_max, d, op.phi_max, opening=op)
    th = (np.arange(20000) + 0.5) * 2 * math.pi / 20000
    g = op.gamma(alpha, th)
    keep = (g < math.pi / 2).mean() * 2 * math.pi
    assert a1 == pytest.approx(0.5 * (r_max ** 2 - r ** 2) * keep, rel=2e-3)
    rp = r - d
    s = math.sqrt(r * r - rp * rp)
    with np.errstate(divide="ignore"):
        top = np.where(g < math.pi / 2, np.minimum(h, rp / np.tan(g)), 0.0)
    ref = rp * np.mean(np.maximum(0, top - s)) * 2 * math.pi
    assert a2 == pytest.approx(ref, rel=2e-3)
    # a constant range past 90° cuts the parent through at the equator
    a1c, a2c, _ = ball_socket_areas(r, h, r_max, d, math.pi / 2 - alpha + 0.01)
    assert a1c == 0 and a2c == 0


def test_design_joint_passes_the_range_and_bumps():
    j = design_joint(JointSpec(phi_a_deg=10, phi_b_deg=20, bumps=4), 5.0, 0.3, a_min=0, bump_radius=0.7)
    assert j.opening.phi_a == pytest.approx(math.radians(10))
    assert j.opening.phi_b == pytest.approx(math.radians(20))
    assert j.bump_radius == 0.7 and j.bump_count == 4
    a, n, f = joint_frame(np.array([0, 0, 1.0]))
    assert j.bump_centres(np.zeros(3), a, n, f).shape == (4, 3)
    plain = design_joint(JointSpec(), 5.0, 0.3, a_min=0)
    assert plain.bump_radius == 0 and plain.bump_local().shape == (0, 3)
    assert plain.opening.is_constant and plain.beta == pytest.approx(math.radians(5))
    with pytest.raises(SettingsError):
        design_joint(JointSpec(phi_a_deg=10), 5.0, 0.3, a_min=0)
    with pytest.raises(SettingsError):
        design_joint(JointSpec(phi_a_deg=0, phi_b_deg=20), 5.0, 0.3, a_min=0)
    with pytest.raises(SettingsError):
        optimize_ball_socket(5.0, 0.3, phi_a=math.radians(95), phi_b=0.2)


def test_range_rotations_sample_the_range_and_step_past_it():
    j = optimize_ball_socket(5.0, 0.3, phi_a=math.radians(10), phi_b=math.radians(25), a_min=0)
    a, n, f = joint_frame(np.array([0.2, -0.3, 0.9]) / np.linalg.norm([0.2, -0.3, 0.9]))
    step = math.radians(4)
    inside, beyond = j.range_rotations(a, n, f, step)
    for R in np.concatenate([inside, beyond]):
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1)
    M = np.stack([f, a, n], axis=1)
    u_in = (inside @ n) @ M
    ang_in = j.opening.angle_to(u_in)
    ang_out = j.opening.angle_to((beyond @ n) @ M)
    # every sampled axis lies in Ω: its tilt at most φ of its azimuth (the samples on ∂Ω to rounding;
    # angle_to's sign flips there with the last bit of arccos)
    tilt = np.arccos(np.clip(u_in[:, 2], -1, 1))
    assert (tilt <= j.opening.phi(np.arctan2(u_in[:, 1], u_in[:, 0])) + 1e-9).all()
    assert (ang_in <= -0.5 * step).sum() >= 8 and (np.abs(ang_in) < 1e-3).sum() >= 8  # and on ∂Ω
    assert np.allclose(ang_out, j.d / j.r + step, rtol=1e-3)


def test_capture_play_is_d_at_the_wall_and_finite_everywhere():
    j = optimize_ball_socket(5.0, 0.3, a_min=0)
    a, n, f = joint_frame(np.array([0, 0, 1.0]))
    k = np.arange(200) + 0.5
    z = 1 - 2 * k / 200
    ph = math.pi * (1 + math.sqrt(5)) * k
    w = np.stack([np.sqrt(1 - z * z) * np.cos(ph), np.sqrt(1 - z * z) * np.sin(ph), z], 1)
    play = j.capture_play(w, a, n, f)
    assert np.isfinite(play).all() and (play >= j.d - 1e-9).all() and (play < j.r_ball).all()
    assert np.allclose(play[z < 0], j.d)
    # along n: the ball meets the rim where the opening cone K(α + β) cuts the cavity
    ab = j.alpha + j.beta
    up = j.r * math.cos(ab) - math.sqrt(j.r_ball ** 2 - (j.r * math.sin(ab)) ** 2)
    assert j.capture_play(n[None], a, n, f)[0] == pytest.approx(up, rel=1e-3)
