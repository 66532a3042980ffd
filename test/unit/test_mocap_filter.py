"""Velocity filters of mocap_ingest on synthetic data with known truth, and the
steady-state analysis (lag, noise) against simulation."""
import cmath
import math

import numpy as np
import pytest

from tps_control.geometry import exp_so3
from tps_sim_bridge.mocap.velocity_filter import (AngularRateFilter,
                                                  ConstantAccelerationFilter, FilterParams,
                                                  process_noise, steady_state,
                                                  velocity_response)

SIGMA = 5e-4
PARAMS = FilterParams(measurement_std=SIGMA, jerk_psd=100.0, initial_velocity_std=10.0,
                      initial_acceleration_std=20.0)


def test_process_noise_is_the_integral_of_white_jerk():
    # Q(dt) = int_0^dt F(s) G q G^T F(s)^T ds, G = e3: numerical quadrature vs closed form
    dt, q = 0.01, 3.0
    s = np.linspace(0.0, dt, 20001)
    col = np.stack((s ** 2 / 2, s, np.ones_like(s)))            # F(s) @ e3
    integrand = q * col[:, None, :] * col[None, :, :]
    Q_num = np.trapezoid(integrand, s, axis=2)
    np.testing.assert_allclose(process_noise(dt, q), Q_num, rtol=1e-6)


def test_constant_acceleration_is_tracked_without_bias():
    f = ConstantAccelerationFilter(PARAMS)
    a = np.array((1.0, -2.0, 0.5))
    v0 = np.array((0.3, 0.0, -1.0))
    dt = 0.005
    for k in range(400):
        t = k * dt
        p_hat, v_hat, a_hat = f.update(t, v0 * t + 0.5 * a * t * t)
    np.testing.assert_allclose(v_hat, v0 + a * t, atol=1e-6)
    np.testing.assert_allclose(a_hat, a, atol=1e-4)


def test_variable_dt_and_a_gap_keep_the_estimate_right():
    rng = np.random.default_rng(1)
    f = ConstantAccelerationFilter(PARAMS)
    v = np.array((2.0, 1.0, 0.0))
    t = 0.0
    for k in range(600):
        gap = 0.05 if k == 300 else rng.uniform(0.002, 0.008)   # jittery 200 Hz + a gap
        t += gap
        _, v_hat, _ = f.update(t, v * t + rng.normal(0, SIGMA, 3))
    np.testing.assert_allclose(v_hat, v, atol=0.1)


def test_stamps_must_increase():
    f = ConstantAccelerationFilter(PARAMS)
    f.update(1.0, np.zeros(3))
    with pytest.raises(ValueError, match='stamps must increase'):
        f.update(1.0, np.zeros(3))


def test_steady_state_noise_matches_monte_carlo():
    rng = np.random.default_rng(7)
    dt = 1 / 200
    ss = steady_state(dt, PARAMS)
    f = ConstantAccelerationFilter(PARAMS)
    vs = []
    for k in range(6000):
        _, v_hat, _ = f.update(k * dt, rng.normal(0.0, SIGMA, 3))
        if k >= 1000:
            vs.append(v_hat)
    measured = float(np.std(np.array(vs)))
    print(f'velocity noise std at 200 Hz: theory {ss.noise_std[1]:.4f} m/s, '
          f'simulated {measured:.4f} m/s')
    assert measured == pytest.approx(ss.noise_std[1], rel=0.1)


@pytest.mark.parametrize('rate, freq_hz', [(100, 1.0), (200, 2.0), (500, 5.0)])
def test_lag_on_a_circle_matches_the_steady_state_response(rate, freq_hz):
    dt, w, r = 1.0 / rate, 2 * math.pi * freq_hz, 0.8
    f = ConstantAccelerationFilter(PARAMS)
    est, true = [], []
    for k in range(int(6 * rate)):
        t = k * dt
        p = np.array((r * math.cos(w * t), r * math.sin(w * t), 1.0))
        _, v_hat, _ = f.update(t, p)
        if t > 2.0:                                              # after settling
            est.append(complex(v_hat[0], v_hat[1]))
            true.append(complex(-r * w * math.sin(w * t), r * w * math.cos(w * t)))
    est, true = np.array(est), np.array(true)
    g_sim = complex(np.vdot(true, est) / np.vdot(true, true))   # est ~ g * true
    g_th = velocity_response(dt, PARAMS, w)
    lag_sim, lag_th = -cmath.phase(g_sim) / w, -cmath.phase(g_th) / w
    print(f'{rate} Hz circle {freq_hz} Hz: lag theory {lag_th * 1e3:.3f} ms sim '
          f'{lag_sim * 1e3:.3f} ms, gain theory {abs(g_th):.4f} sim {abs(g_sim):.4f}')
    assert abs(g_sim - g_th) < 1e-3
    assert abs(lag_sim - lag_th) < 1e-5


def test_more_jerk_psd_means_less_lag_and_more_noise():
    dt, w = 1 / 200, 2 * math.pi * 3
    lags, noises = [], []
    for q in (10.0, 100.0, 1000.0):
        p = FilterParams(SIGMA, q, 10.0, 20.0)
        lags.append(-cmath.phase(velocity_response(dt, p, w)) / w)
        noises.append(steady_state(dt, p).noise_std[1])
    assert lags[0] > lags[1] > lags[2] > 0
    assert noises[0] < noises[1] < noises[2]


def test_angular_rate_from_constant_body_rate_rotation():
    params = FilterParams(0.002, 1000.0, 20.0, 100.0)
    omega = np.array((0.5, -1.0, 2.0))            # rad/s, body frame
    R0 = exp_so3(np.array((0.3, 0.2, -0.1)))
    f = AngularRateFilter(params)
    dt = 1 / 250
    for k in range(500):
        t = k * dt
        R_hat, w_hat, _ = f.update(t, R0 @ exp_so3(omega * t))   # R' = R S(omega)
    np.testing.assert_allclose(w_hat, omega, atol=1e-6)
    np.testing.assert_allclose(R_hat, R0 @ exp_so3(omega * t), atol=1e-9)


def test_angular_rate_noise_and_tracking_of_a_sinusoid_with_noise():
    rng = np.random.default_rng(3)
    params = FilterParams(0.002, 1000.0, 20.0, 100.0)
    f = AngularRateFilter(params)
    dt, w = 1 / 200, 2 * math.pi * 0.5
    errs = []
    for k in range(2000):
        t = k * dt
        yaw = 0.8 * math.sin(w * t)                   # yaw about the fixed z axis
        noise = exp_so3(rng.normal(0.0, 0.002, 3))
        _, w_hat, _ = f.update(t, exp_so3(np.array((0.0, 0.0, yaw))) @ noise)
        if t > 2.0:
            errs.append(w_hat - np.array((0.0, 0.0, 0.8 * w * math.cos(w * t))))
    errs = np.array(errs)
    ss = steady_state(dt, params)
    rms = np.sqrt(np.mean(errs ** 2, axis=0))
    print(f'angular rate error rms {rms} rad/s, steady-state noise {ss.noise_std[1]:.4f}')
    assert np.all(rms < 1.5 * ss.noise_std[1] + 0.01)
