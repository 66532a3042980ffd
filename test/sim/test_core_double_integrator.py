"""The bounded double-integrator law of Section 2.2.5: functions, derivatives, Lyapunov pair."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tps_control import BoundedDoubleIntegrator, OmegaPolynomial, SigmoidSaturation

H = 1e-6


def central(f, x, h=H):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("sat", [SigmoidSaturation(0.25), SigmoidSaturation(0.7), SigmoidSaturation(0.3, 2.5)])
@pytest.mark.parametrize("s", [-3.0, -0.7, 0.0, 0.2, 1.3, 4.0])
def test_sigma_derivatives_and_integral(sat, s):
    d = sat.derivatives(s)
    for k in range(3):
        assert math.isclose(central(lambda x: sat.derivatives(x)[k], s), d[k + 1], rel_tol=1e-6, abs_tol=1e-8)
    assert math.isclose(central(sat.integral, s), d[0], rel_tol=1e-7, abs_tol=1e-9)
    # membership of Sigma (Definition 2.2.10)
    assert abs(d[0]) < sat.bar and d[1] > 0 and d[1] <= sat.slope_max + 1e-15
    assert (d[0] * s > 0) or s == 0


def test_omega_matches_its_definition():
    """Example 2.2.1: Omega''' = 0 on [0,1), s-1 on [1,2], 1 beyond; Omega(0)=0, Omega'(0)=1."""
    om = OmegaPolynomial()
    for s in np.linspace(0.0, 5.0, 51):
        third = om.derivatives(s)[3]
        expected = 0.0 if s < 1 else (s - 1 if s <= 2 else 1.0)
        assert math.isclose(third, expected, abs_tol=1e-12)
    assert om.derivatives(0.0)[:3] == (0.0, 1.0, 0.0)
    # and integrates back: Omega(s) = int int int Omega''' with those initial values
    s = np.linspace(0, 5, 50001)
    d3 = np.array([om.derivatives(x)[3] for x in s])
    d2 = np.concatenate(([0.0], np.cumsum((d3[1:] + d3[:-1]) / 2 * np.diff(s))))
    d1 = 1.0 + np.concatenate(([0.0], np.cumsum((d2[1:] + d2[:-1]) / 2 * np.diff(s))))
    d0 = np.concatenate(([0.0], np.cumsum((d1[1:] + d1[:-1]) / 2 * np.diff(s))))
    assert np.allclose(d0, [om(x) for x in s], atol=1e-6)


@pytest.mark.parametrize("width", [1.0, 0.6])
@pytest.mark.parametrize("v", [-3.1, -1.5, -0.3, 0.5, 1.2, 1.9, 2.6])
def test_omega_derivatives(width, v):
    om = OmegaPolynomial(width)
    d = om.derivatives(v)
    for k in range(3):
        assert math.isclose(central(lambda x: om.derivatives(x)[k], v), d[k + 1], rel_tol=1e-6, abs_tol=1e-8)


@pytest.mark.parametrize("knot", [1.0, 2.0, -1.0, -2.0])
def test_omega_is_C3_at_the_knots(knot):
    om = OmegaPolynomial()
    left, right = om.derivatives(knot - 1e-9), om.derivatives(knot + 1e-9)
    assert np.allclose(left, right, atol=1e-7)


def test_omega_symmetry_and_growth():
    om = OmegaPolynomial()
    for v in np.linspace(0.01, 6, 100):
        f, d1, d2, d3 = om.derivatives(v)
        g, e1, e2, e3 = om.derivatives(-v)
        assert (g, e1, e2, e3) == (-f, d1, -d2, d3)  # odd
        if v > 1:
            assert f > v  # |Omega(v)| > |v| outside the linear band
        assert d1 >= 1.0


def test_sup_v_over_omega_slope_matches_a_grid():
    om = OmegaPolynomial(1.0)
    v = np.linspace(0, 30, 300001)
    grid = max(x / om.derivatives(x)[1] for x in v[::10])
    fine = np.max(v / np.array([om.derivatives(x)[1] for x in v]))
    assert grid <= om.v_over_slope_max + 1e-12
    assert math.isclose(fine, om.v_over_slope_max, rel_tol=1e-6)


di_default = BoundedDoubleIntegrator()
coords = st.floats(-6, 6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(coords, coords)
def test_law_derivatives_against_finite_differences(p, v):
    jet = di_default.axis_jet(p, v)
    u, u_p, u_v, u_pp, u_pv, u_vv, q, q_p, q_v, V, W = jet
    f = di_default.axis_jet
    h = 1e-6
    # skip the removable 0/0 switch of r at |v| = width where one side uses the quotient
    if abs(abs(v) - 1.0) < 2 * h:
        return
    fdp = [(a - b) / (2 * h) for a, b in zip(f(p + h, v), f(p - h, v))]
    fdv = [(a - b) / (2 * h) for a, b in zip(f(p, v + h), f(p, v - h))]
    tol = dict(rel_tol=1e-5, abs_tol=1e-7)
    assert math.isclose(fdp[0], u_p, **tol) and math.isclose(fdv[0], u_v, **tol)
    assert math.isclose(fdp[1], u_pp, **tol) and math.isclose(fdv[1], u_pv, **tol)
    assert math.isclose(fdv[2], u_vv, **tol) and math.isclose(fdp[2], u_pv, **tol)
    assert math.isclose(fdp[6], q_p, **tol) and math.isclose(fdv[6], q_v, **tol)
    assert math.isclose(fdv[9], q, **tol)  # q is the gradient of V in v
    # (2.2.55): W = -dV (v, u)
    assert math.isclose(-(fdp[9] * v + fdv[9] * u), W, rel_tol=1e-5, abs_tol=1e-8)


@settings(max_examples=300, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50))
def test_law_is_bounded_and_W_positive_definite(p, v):
    u = di_default.axis_jet(p, v)[0]
    W = di_default.axis_jet(p, v)[10]
    assert abs(u) <= di_default.u_inf + 1e-12
    if abs(p) + abs(v) > 1e-6:
        assert W > 0


def test_bound_is_conservative_but_not_loose():
    """B = rho_bar + k sigma_bar + sigma'_bar M with M = sup |v/Omega'(v)| ~ 1.719; the three
    maxima are not reached at once, so sup |u| (about 1.06 m/s^2) lies below B = 1.38."""
    assert math.isclose(di_default.u_inf, 0.70 + 0.25 + 0.25 * 1.7192, rel_tol=1e-4)
    worst = max(abs(di_default.axis_jet(p, v)[0]) for p in np.linspace(-40, 40, 81) for v in np.linspace(-40, 40, 161))
    assert 0.7 * di_default.u_inf < worst <= di_default.u_inf


def test_scaled_law_has_the_requested_bound():
    di = BoundedDoubleIntegrator.scaled_to(0.5)
    assert math.isclose(di.u_inf, 0.5, rel_tol=1e-12)
    worst = max(abs(di.axis_jet(p, v)[0]) for p in np.linspace(-40, 40, 41) for v in np.linspace(-40, 40, 81))
    assert worst <= 0.5


def test_closed_loop_double_integrator_converges_with_V_decreasing():
    di = BoundedDoubleIntegrator()
    x = np.array([3.0, -2.0, 0.5, -4.0, 1.0, 2.5])  # p then v (3 axes)
    h, Vs = 0.01, []

    def f(x):
        return np.concatenate((x[3:], di.control(x[:3], x[3:])))

    for _ in range(6000):
        Vs.append(di.lyapunov(x[:3], x[3:]))
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.all(np.diff(Vs) <= 1e-12)
    assert np.linalg.norm(x) < 1e-3


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(k=0.0), "k"),
        (dict(k=float("nan")), "k"),
        (dict(sigma=SigmoidSaturation(1.5), omega=OmegaPolynomial(1.0)), "sigma.bar"),
    ],
)
def test_bad_parameters_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BoundedDoubleIntegrator(**kwargs)
    with pytest.raises(ValueError, match="bar"):
        SigmoidSaturation(-1.0)
