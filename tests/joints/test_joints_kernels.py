"""The ball-and-socket optimiser's numba kernels (_socket_kernels) against their numpy/scipy references."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

import sdfjoint.joints._ball_kernels as sk
from sdfjoint.joints.ball import _CONSTANT_TABLE, Opening, _min_area_uv, ball_socket_areas, optimize_ball_socket

RANGES = {"constant": Opening.constant(math.radians(5)), "wide": Opening.constant(math.radians(40)),
          "ellipse": Opening(math.radians(15), math.radians(35)),
          "past 90°": Opening(math.radians(20), math.radians(70))}


def _fixed(op, r_max, d):
    if op.is_constant:
        return (r_max, d, op.phi_max, _CONSTANT_TABLE, 1.0)
    alphas, tab = op._table
    return (r_max, d, op.phi_max, tab, float(alphas[1] - alphas[0]))


@pytest.mark.parametrize("name", list(RANGES))
def test_areas_match_the_vectorised_definition(name):
    op = RANGES[name]
    r_max, d = 6.0, 0.4
    rng = np.random.default_rng(0)
    r = rng.uniform(0.2, 6.5, 3000)
    h = rng.uniform(0.0, 6.0, 3000)
    ref = np.stack(ball_socket_areas(r, h, r_max, d, op.phi_max, opening=op), axis=1)
    got = np.array([sk.areas(a, b, *_fixed(op, r_max, d)) for a, b in zip(r, h)])
    ok = ~np.isnan(ref[:, 0])
    assert ok.sum() > 200 and (~ok).sum() > 200
    assert np.isnan(got[~ok]).all()
    assert np.allclose(got[ok], ref[ok], rtol=1e-10, atol=1e-10)
    # the min on the unit square, with its 0 where infeasible
    u, v = rng.random(500), rng.random(500)
    mref, _, _ = _min_area_uv(u, v, r_max, d, op)
    mgot = np.array([sk.min_area_uv(a, b, *_fixed(op, r_max, d)) for a, b in zip(u, v)])
    assert np.allclose(mgot, mref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", list(RANGES))
def test_nelder_mead_finds_scipys_optimum(name):
    op = RANGES[name]
    fix = _fixed(op, 5.0, 0.3)
    _, u, v = sk.grid_search(32, *fix)
    sim = np.array([(u, v), (u + 0.02, v), (u, v + 0.02)])
    scale = sk.min_area_uv(u, v, *fix)
    ref = minimize(lambda x: -sk.min_area_uv(x[0], x[1], *fix), x0=[u, v], method="Nelder-Mead",
                   options={"xatol": 1e-10, "fatol": 1e-12 * scale, "maxiter": 600, "initial_simplex": sim})
    xu, xv, nfev = sk.nelder_mead(sim, *fix, 1e-10, 1e-12 * scale, 600)
    # the same optimum as scipy's Nelder–Mead from the same simplex, to its tolerances
    assert np.allclose((xu, xv), ref.x, atol=1e-8)
    assert -sk.min_area_uv(xu, xv, *fix) == pytest.approx(ref.fun, rel=1e-10)
    assert 0 < nfev <= 600
    assert ref.fun < -scale  # the polish does improve on the grid


def test_grid_search_is_the_first_maximum_of_the_grid():
    op = RANGES["constant"]
    n = 32
    us = (np.arange(n) + 0.5) / n
    U, V = np.meshgrid(us, us, indexing="ij")
    M, _, _ = _min_area_uv(U, V, 5.0, 0.3, op)
    i, k = np.unravel_index(int(np.argmax(M)), M.shape)
    best, u, v = sk.grid_search(n, *_fixed(op, 5.0, 0.3))
    assert (u, v) == (us[i], us[k])
    assert best == pytest.approx(M[i, k], rel=1e-12)


def test_optimiser_areas_are_those_of_the_returned_parameters():
    for name, op in RANGES.items():
        kw = dict(beta=op.phi_a) if op.is_constant else dict(phi_a=op.phi_a, phi_b=op.phi_b)
        j = optimize_ball_socket(7.0, 0.3, a_min=0.0, **kw)
        assert j.feasible, name
        ref = ball_socket_areas(j.r, j.h, 7.0, 0.3, op.phi_max, opening=op)
        assert np.allclose(j.areas, [float(a) for a in ref], rtol=1e-12), name


def test_constraint_jacobian_is_a_forward_difference_inside_the_box():
    """_fd_jacobian is the constraints' forward difference, stepping back where the box ends,
    and SLSQP finds the same optimum with it as with its own estimate."""
    from scipy.optimize import minimize

    from sdfjoint.joints.ball import _FD_STEP, _SLSQP_LB, _SLSQP_UB, _fd_jacobian

    fix = _fixed(RANGES["constant"], 5.0, 0.3)
    scale = sk.grid_search(32, *fix)[0]

    def cons(x):
        r, h = sk.uv_to_rh(min(max(float(x[0]), 0.0), 1.0), min(max(float(x[1]), 0.0), 1.0), 5.0, 0.3)
        return np.nan_to_num(np.array(sk.areas(r, h, *fix)), nan=0.0) / scale - x[2]

    lb, ub = np.array(_SLSQP_LB), _SLSQP_UB
    rng = np.random.default_rng(4)
    xs = [np.array([rng.random(), rng.random(), 2 * rng.random()]) for _ in range(50)]
    xs += [np.array([ub[0], 0.5, 0.7]), np.array([lb[0], ub[1] - 1e-9, 0.0]), np.array([0.3, lb[1], 1e-9])]
    for x in xs:
        x = np.clip(x, lb, ub)
        f0 = cons(x)
        ref = np.empty((f0.size, 3))
        for i in range(3):
            h = _FD_STEP if x[i] + _FD_STEP <= ub[i] else -_FD_STEP
            x1 = x.copy()
            x1[i] += h
            ref[:, i] = (cons(x1) - f0) / (x1[i] - x[i])
        assert np.allclose(_fd_jacobian(cons, x), ref, rtol=1e-12, atol=1e-12)
    # and SLSQP walks the same way with it as without
    kw = dict(method="SLSQP", jac=lambda x: np.array([0.0, 0.0, -1.0]), options={"ftol": 1e-12, "maxiter": 200},
              bounds=list(zip(_SLSQP_LB, (1 - 1e-6, 1 - 1e-6, None))))
    for x0 in ([0.3, 0.6, 1.0], [0.7, 0.2, 1.0]):
        a = minimize(lambda x: -x[2], x0=x0, constraints=[{"type": "ineq", "fun": cons}], **kw)
        b = minimize(lambda x: -x[2], x0=x0, constraints=[{"type": "ineq", "fun": cons,
                                                          "jac": lambda x: _fd_jacobian(cons, x)}], **kw)
        assert np.allclose(a.x, b.x, atol=1e-8) and a.fun == pytest.approx(b.fun, rel=1e-10)
