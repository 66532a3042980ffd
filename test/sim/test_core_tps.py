"""The TPS backstepping law of Section 2.2.4: exact derivatives and the Lyapunov claims."""
import math

import numpy as np
import pytest

from tps_control import (BarrierVTheta, BoundedDoubleIntegrator, ControllerDomainError,
                         ControllerInputError, TPSController)
from tps_control.geometry import exp_so3

G0 = 9.81


def gravity(t):
    """A time-varying g(t) in the box of (2.2.11), with its two derivatives."""
    g = np.array((0.3 * np.sin(t), 0.2 * np.cos(2 * t), G0 + 0.5 * np.sin(3 * t)))
    gd = np.array((0.3 * np.cos(t), -0.4 * np.sin(2 * t), 1.5 * np.cos(3 * t)))
    gdd = np.array((-0.3 * np.sin(t), -0.8 * np.cos(2 * t), -4.5 * np.sin(3 * t)))
    return g, gd, gdd


def random_state(rng, cone=None):
    """(p, v, n, omega) with n on S^2 (within `cone` rad of e3 if given) and n^T omega = 0."""
    p, v = rng.normal(0, 1.5, 3), rng.normal(0, 1.5, 3)
    if cone is None:
        n = rng.normal(size=3)
    else:
        tilt, az = rng.uniform(0, cone), rng.uniform(0, 2 * np.pi)
        n = np.array((np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)))
    n /= np.linalg.norm(n)
    w = rng.normal(size=3)
    return p, v, n, w - n * (n @ w)


CONTROLLERS = {
    "linear": TPSController(),
    "barrier": TPSController(v_theta=5.0, k_theta=2.0, v_omega=10.0, k_omega=2.0, eps=1.5),
    "ecc16": TPSController(di=BoundedDoubleIntegrator.scaled_to(0.5), v_theta=5.0, k_theta=2.0,
                           v_omega=10.0, k_omega=2.0),
}


def flow(tps, t, x, h):
    """x = (p, v, n, omega) moved by h along p' = v, v' = T n - g, n' = omega x n, omega fixed."""
    p, v, n, w = x
    g = gravity(t)[0]
    out = tps.control(p, v, n, w, *gravity(t))
    return p + h * v, v + h * (out.T * n - g), exp_so3(h * w) @ n


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_tau_omega_cl_is_the_time_derivative_of_omega_cl(name):
    """(2.2.38) against a central difference of omega_cl along the open-loop flow."""
    tps, rng, h = CONTROLLERS[name], np.random.default_rng(7), 1e-5
    for _ in range(20):
        x = random_state(rng, cone=1.0 if name == "barrier" else None)
        t = rng.uniform(0, 10)
        out = tps.control(*x, *gravity(t))

        def omega_cl(dt):
            p, v, n = flow(tps, t, x, dt)
            return tps.control(p, v, n, x[3] - n * (n @ x[3]), *gravity(t + dt), check=False).omega_cl

        fd = (omega_cl(h) - omega_cl(-h)) / (2 * h)
        assert np.allclose(fd, out.tau_omega_cl, rtol=1e-6, atol=1e-6 * (1 + np.abs(fd).max()))


def closed_loop_field(tps, t, x, torque=True):
    p, v, n, w = np.split(x, 4)
    g, gd, gdd = gravity(t)
    out = tps.control(p, v, n, w, g, gd, gdd, check=False, torque=torque)
    if torque:
        dw = out.tau - n * (n @ out.tau)  # omega' = Pi(n) tau
        return np.concatenate((v, out.T * n - g, np.cross(w, n), dw)), out
    # steps 1-2 only: omega follows omega_cl exactly
    return np.concatenate((v, out.T * n - g, np.cross(out.omega_cl, n), 0 * w)), out


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("torque", [True, False])
def test_V_derivative_equals_minus_W(name, torque):
    """dV_x/dt = -W_x (2.2.46), and dV_xbar/dt = -W_xbar (2.2.37) when omega = omega_cl."""
    tps, rng, h = CONTROLLERS[name], np.random.default_rng(11), 1e-6
    for _ in range(20):
        x = np.concatenate(random_state(rng, cone=1.0 if name == "barrier" else None))
        t = rng.uniform(0, 10)
        f, out = closed_loop_field(tps, t, x, torque)

        def V(dt):
            return closed_loop_field(tps, t + dt, x + dt * f, torque)[1].V

        dV = (V(h) - V(-h)) / (2 * h)
        assert math.isclose(dV, -out.W, rel_tol=1e-5, abs_tol=1e-6)
        assert out.W >= 0.0


def simulate(tps, x0, duration=6.0, h=4e-3):
    """RK4 on the continuous closed loop (the law evaluated at every stage, no hold)."""
    x, t, Vs = x0.copy(), 0.0, []
    for _ in range(int(duration / h)):
        k1, out = closed_loop_field(tps, t, x)
        Vs.append(out.V)
        k2 = closed_loop_field(tps, t + h / 2, x + h / 2 * k1)[0]
        k3 = closed_loop_field(tps, t + h / 2, x + h / 2 * k2)[0]
        k4 = closed_loop_field(tps, t + h, x + h * k3)[0]
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        n = x[6:9] / np.linalg.norm(x[6:9])  # RK4 leaves |n| - 1 ~ 1e-12; keep the checks exact
        x[6:9], x[9:] = n, x[9:] - n * (n @ x[9:])
        t += h
    return x, np.array(Vs), out


@pytest.mark.parametrize("name", ["linear", "barrier"])
def test_V_non_increasing_along_closed_loops_from_random_starts(name):
    tps, rng = CONTROLLERS[name], np.random.default_rng(3)
    for _ in range(6):
        x0 = np.concatenate(random_state(rng, cone=1.2 if name == "barrier" else 2.5))
        x, Vs, out = simulate(tps, x0)
        # only integration error may make V grow: bound it far below the decrease seen
        assert np.max(np.diff(Vs)) <= 1e-7 * Vs[0], np.max(np.diff(Vs))
        assert Vs[-1] < 0.5 * Vs[0]


def test_barrier_keeps_n_in_its_cone_and_n_converges_to_n_star():
    """Theorem 2.2.8 with eps <= 2: xi stays below eps and n -> n_star = g/|g|."""
    tps = CONTROLLERS["barrier"]
    rng = np.random.default_rng(5)
    x0 = np.concatenate(random_state(rng, cone=1.0))
    x, Vs, out = simulate(tps, x0, duration=25.0, h=5e-3)
    assert out.xi < tps.V_theta.eps
    g = gravity(25.0 - 5e-3)[0]
    assert np.linalg.norm(x[:6]) < 0.05
    assert x[6:9] @ (g / np.linalg.norm(g)) > 0.999


def test_bad_inputs_raise_named_errors():
    tps = TPSController()
    x = [np.zeros(3), np.zeros(3), np.array((0, 0, 1.0)), np.zeros(3)]
    g = gravity(0.0)
    with pytest.raises(ControllerInputError, match="p contains NaN"):
        tps.control(np.array((np.nan, 0, 0)), *x[1:], *g)
    with pytest.raises(ControllerInputError, match="n must be a unit vector"):
        tps.control(x[0], x[1], np.array((0, 0, 1.1)), x[3], *g)
    with pytest.raises(ControllerInputError, match="orthogonal"):
        tps.control(*x[:3], np.array((0, 0, 1.0)), *g)
    with pytest.raises(ControllerInputError, match="shape"):
        tps.control(np.zeros(2), *x[1:], *g)
    with pytest.raises(ControllerDomainError, match="u_inf"):
        tps.control(*x, np.array((0, 0, 1.0)), g[1], g[2])


def test_barrier_domain_violation_is_reported():
    tps = CONTROLLERS["barrier"]
    n = np.array((1.0, 0.0, 0.0))  # 90 degrees from n_cl ~ e3: xi ~ 1 < 1.5 is fine
    tps.control(np.zeros(3), np.zeros(3), n, np.zeros(3), *gravity(0.0))
    with pytest.raises(ControllerDomainError, match="barrier"):
        tps.control(np.zeros(3), np.zeros(3), np.array((0, 0, -1.0)), np.zeros(3), *gravity(0.0))


def test_barrier_V_theta_derivatives():
    for alpha in (1.0, 2.0):
        V = BarrierVTheta(5.0, 1.5, alpha)
        for s in (0.0, 0.3, 1.0, 1.4):
            d = V.derivatives(s)
            h = 1e-7
            assert math.isclose((V(s + h) - V(s - h)) / (2 * h) if s > 0 else (V(h) - V(0)) / h, d[1], rel_tol=1e-5)
            assert math.isclose((V.derivatives(s + h)[1] - V.derivatives(max(s - h, 0))[1]) / (h + min(h, s)),
                                d[2], rel_tol=1e-4, abs_tol=1e-6)


@pytest.mark.parametrize("kwargs, name", [
    (dict(k_theta=0.0), "k_theta"), (dict(v_omega=-1.0), "v_omega"), (dict(k_omega=-1.0), "k_omega"),
    (dict(v_theta=float("nan")), "v_theta"), (dict(eps=2.5), "eps"),
])
def test_bad_gains_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TPSController(**kwargs)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_lyapunov_directional_derivative(name):
    """dV_x[(0, d_v, 0, d_omega)], used by the disturbance estimator, against finite differences."""
    tps, rng, h = CONTROLLERS[name], np.random.default_rng(13), 1e-6
    for _ in range(20):
        p, v, n, w = random_state(rng, cone=1.0 if name == "barrier" else None)
        d_v, d_w = rng.normal(size=3), rng.normal(size=3)
        g = gravity(rng.uniform(0, 10))
        out = tps.control(p, v, n, w, *g)

        def V(s):
            return tps.control(p, v + s * d_v, n, w + s * d_w, *g, check=False).V

        fd = (V(h) - V(-h)) / (2 * h)
        assert math.isclose(tps.lyapunov_derivative(out, d_v, d_w), fd, rel_tol=1e-6, abs_tol=1e-7)
