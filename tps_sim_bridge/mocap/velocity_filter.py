"""Velocity and angular-velocity estimation from mocap poses: constant-acceleration Kalman
filters, for control loops at 100-500 Hz.

Model (per axis, white jerk of power spectral density ``jerk_psd`` = q): state
x = (position, velocity, acceleration),

    F(dt) = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]
    Q(dt) = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]

measured position with noise std ``measurement_std`` = sigma. dt is the actual interval
between capture stamps, so uneven rates and dropped frames are handled exactly (the
covariance grows over a gap, the next frames get more weight).

Delay/noise trade-off: the filter is a type-3 tracker, so a constant acceleration is tracked
with zero steady-state error; its bandwidth grows like (q / (sigma^2 dt))^(1/6). A larger
q means less lag and more velocity noise. :func:`steady_state` gives, from the discrete
algebraic Riccati equation, the gain and the velocity noise std for a stationary body, and
:func:`velocity_response` the complex gain (hence the lag in seconds) of the velocity
estimate against the true velocity of a sinusoid. ``bench/bench_mocap_filter.py`` prints
both, and checks them against simulations with known truth (numbers in the README).

The three axes share one covariance (same model and noise on each axis), so a step costs a
few 3x3 products.

Angular velocity (:class:`AngularRateFilter`): the same model on SO(3), in the body frame,
multiplicative: the prediction is R exp(S(omega dt + alpha dt^2/2)), the innovation the
rotation vector log(R_pred^T R_meas) (body frame), corrected with the same gain structure.
The error dynamics' cross-axis coupling -S(omega) theta is left out of the covariance
propagation; it vanishes for rotation about a fixed axis and is second order in omega dt
otherwise (omega dt < 0.03 rad at 200 Hz and 6 rad/s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np
import scipy.linalg

from tps_control.geometry import exp_so3

from .frames import log_so3


def transition(dt: float) -> np.ndarray:
    return np.array(((1.0, dt, 0.5 * dt * dt), (0.0, 1.0, dt), (0.0, 0.0, 1.0)))


def process_noise(dt: float, q: float) -> np.ndarray:
    d2 = dt * dt
    d3 = d2 * dt
    return q * np.array(((d3 * d2 / 20.0, d2 * d2 / 8.0, d3 / 6.0),
                         (d2 * d2 / 8.0, d3 / 3.0, d2 / 2.0),
                         (d3 / 6.0, d2 / 2.0, dt)))


@dataclass(frozen=True)
class FilterParams:
    """measurement_std: sigma of the measured position (m) or attitude (rad, per axis);
    jerk_psd: q (m^2/s^5 or rad^2/s^5); initial_*_std: prior std of velocity and
    acceleration at (re)initialisation, from the first frame alone."""

    measurement_std: float
    jerk_psd: float
    initial_velocity_std: float
    initial_acceleration_std: float

    def __post_init__(self):
        for name in ('measurement_std', 'jerk_psd', 'initial_velocity_std',
                     'initial_acceleration_std'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {v}')

    def initial_covariance(self) -> np.ndarray:
        return np.diag((self.measurement_std ** 2, self.initial_velocity_std ** 2,
                        self.initial_acceleration_std ** 2))


class _Kernel:
    """The shared linear part: X (3x3, rows position/velocity/acceleration, columns the
    three axes) and one covariance P (3x3) valid for every axis."""

    def __init__(self, params: FilterParams):
        self.params = params
        self.r = params.measurement_std ** 2
        self.X = np.zeros((3, 3))
        self.P = params.initial_covariance()

    def reset(self, first: np.ndarray):
        self.X = np.zeros((3, 3))
        self.X[0] = first
        self.P = self.params.initial_covariance()

    def predict(self, dt: float):
        F = transition(dt)
        self.X = F @ self.X
        self.P = F @ self.P @ F.T + process_noise(dt, self.params.jerk_psd)

    def correct(self, innovation: np.ndarray):
        P = self.P
        K = P[:, 0] / (P[0, 0] + self.r)
        self.X += np.outer(K, innovation)
        IKH = np.eye(3)
        IKH[:, 0] -= K
        self.P = IKH @ P @ IKH.T + self.r * np.outer(K, K)   # Joseph form: stays SPD


def _dt(t: float, t_last: float) -> float:
    dt = t - t_last
    if not dt > 0.0:
        raise ValueError(f'stamps must increase: t={t!r} after {t_last!r}')
    return dt


class ConstantAccelerationFilter:
    """Position, velocity and acceleration (world frame) from measured positions."""

    def __init__(self, params: FilterParams):
        self._k = _Kernel(params)
        self.t = None

    def clear(self):
        """Forget the state: the next update initialises from its measurement alone."""
        self.t = None

    def reset(self, t: float, p: np.ndarray):
        self._k.reset(np.asarray(p, dtype=float))
        self.t = t

    def update(self, t: float, p: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fuse the position p measured at t; returns (position, velocity, acceleration)."""
        if self.t is None:
            self.reset(t, p)
        else:
            self._k.predict(_dt(t, self.t))
            self._k.correct(np.asarray(p, dtype=float) - self._k.X[0])
            self.t = t
        X = self._k.X
        return X[0].copy(), X[1].copy(), X[2].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Per-axis covariance of (position, velocity, acceleration)."""
        return self._k.P.copy()


class AngularRateFilter:
    """Attitude, body angular velocity and acceleration from measured attitudes."""

    def __init__(self, params: FilterParams):
        self._k = _Kernel(params)
        self.R = None
        self.t = None

    def clear(self):
        """Forget the state: the next update initialises from its measurement alone."""
        self.R = None
        self.t = None

    def reset(self, t: float, R: np.ndarray):
        self._k.reset(np.zeros(3))
        self.R = np.array(R, dtype=float)
        self.t = t

    def update(self, t: float, R: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fuse the attitude R measured at t; returns (R_hat, omega_body, alpha_body)."""
        if self.R is None:
            self.reset(t, R)
        else:
            k = self._k
            k.predict(_dt(t, self.t))           # X[0]: rotation since self.R (body frame)
            R_pred = self.R @ exp_so3(k.X[0])
            k.X[0] = 0.0                        # re-centre the error state on R_pred
            k.correct(log_so3(R_pred.T @ np.asarray(R, dtype=float)))
            self.R = R_pred @ exp_so3(k.X[0])
            k.X[0] = 0.0
            self.t = t
        X = self._k.X
        return self.R.copy(), X[1].copy(), X[2].copy()

    @property
    def covariance(self) -> np.ndarray:
        return self._k.P.copy()


# -- steady-state analysis (the documented delay/noise trade-off) -----------------------

@dataclass(frozen=True)
class SteadyState:
    """Steady state at a fixed rate: gain K, closed-loop matrix A = (I - K H) F of the
    posterior recursion x_k = A x_{k-1} + K z_k, and the std of (position, velocity,
    acceleration) estimates caused by measurement noise alone on a stationary body."""

    K: np.ndarray
    A: np.ndarray
    noise_std: np.ndarray


def steady_state(dt: float, params: FilterParams) -> SteadyState:
    F = transition(dt)
    H = np.array(((1.0, 0.0, 0.0),))
    r = params.measurement_std ** 2
    P = scipy.linalg.solve_discrete_are(F.T, H.T, process_noise(dt, params.jerk_psd),
                                        np.array(((r,),)))
    K = P[:, 0] / (P[0, 0] + r)
    A = (np.eye(3) - np.outer(K, H[0])) @ F
    C = scipy.linalg.solve_discrete_lyapunov(A, r * np.outer(K, K), method='bilinear')
    return SteadyState(K=K, A=A, noise_std=np.sqrt(np.diag(C)))


def velocity_response(dt: float, params: FilterParams, omega: float) -> complex:
    """Estimated velocity / true velocity for the position sin-wave e^{i omega t} (steady
    state). Its lag in seconds is ``-cmath.phase(g) / omega``, its amplitude ``abs(g)``."""
    ss = steady_state(dt, params)
    zinv = complex(math.cos(omega * dt), -math.sin(omega * dt))
    X = np.linalg.solve(np.eye(3) - ss.A * zinv, ss.K.astype(complex))
    return complex(X[1] / (1j * omega))
