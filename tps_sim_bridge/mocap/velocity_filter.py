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
both, and checks them against simulations with known truth (numbers in docs/running.md, mocap_ingest).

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

from tps_control import rot3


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
    """The shared linear part: X (rows position/velocity/acceleration, columns the three
    axes) and one covariance P (3x3) valid for every axis. Plain floats (lists of rows):
    this runs per mocap frame per body, where numpy's call overhead on 3x3 operands was
    most of the cost; ``steady_state`` below (numpy, scipy) checks the same recursion."""

    def __init__(self, params: FilterParams):
        self.params = params
        self.r = params.measurement_std ** 2
        self.reset((0.0, 0.0, 0.0))

    def reset(self, first):
        self.X = [list(first), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        p = self.params
        self.P = [[p.measurement_std ** 2, 0.0, 0.0], [0.0, p.initial_velocity_std ** 2, 0.0],
                  [0.0, 0.0, p.initial_acceleration_std ** 2]]

    def predict(self, dt: float):
        """X <- F X, P <- F P F^T + Q, written out (F is upper triangular, P symmetric)."""
        h = 0.5 * dt * dt
        x0, x1, x2 = self.X
        self.X = [[a + dt * b + h * c for a, b, c in zip(x0, x1, x2)],
                  [b + dt * c for b, c in zip(x1, x2)], list(x2)]
        (a, b, c), (_, d, e), (_, _, f) = self.P
        r00, r01, r02 = a + dt * b + h * c, b + dt * d + h * e, c + dt * e + h * f   # rows of F P
        r11, r12 = d + dt * e, e + dt * f
        q = self.params.jerk_psd
        d2 = dt * dt
        d3 = d2 * dt
        p00 = r00 + dt * r01 + h * r02 + q * d3 * d2 / 20.0
        p01 = r01 + dt * r02 + q * d2 * d2 / 8.0
        p02 = r02 + q * d3 / 6.0
        p11 = r11 + dt * r12 + q * d3 / 3.0
        p12 = r12 + q * d2 / 2.0
        p22 = f + q * dt
        self.P = [[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]]

    def correct(self, innovation):
        """Measurement of row 0 (H = e0^T): gain, state, Joseph-form covariance (stays SPD)."""
        P, r = self.P, self.r
        s = P[0][0] + r
        k0, k1, k2 = P[0][0] / s, P[1][0] / s, P[2][0] / s
        e0, e1, e2 = innovation
        self.X = [[x + k * e for x, e in zip(row, (e0, e1, e2))] for row, k in zip(self.X, (k0, k1, k2))]
        p0, p1, p2 = P
        rows = ([(1.0 - k0) * x for x in p0], [y - k1 * x for x, y in zip(p0, p1)],
                [y - k2 * x for x, y in zip(p0, p2)])          # (I - K H) P
        K = (k0, k1, k2)
        self.P = [[(1.0 - k0) * ap[0] + r * K[i] * k0, -k1 * ap[0] + ap[1] + r * K[i] * k1,
                   -k2 * ap[0] + ap[2] + r * K[i] * k2] for i, ap in enumerate(rows)]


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

    def reset(self, t: float, p):
        self._k.reset(tuple(float(c) for c in p))
        self.t = t

    def update_floats(self, t: float, p) -> tuple:
        """:meth:`update` on a 3-tuple of floats, returning 3-tuples (the per-frame path)."""
        if self.t is None:
            self.reset(t, p)
        else:
            self._k.predict(_dt(t, self.t))
            x0 = self._k.X[0]
            self._k.correct((p[0] - x0[0], p[1] - x0[1], p[2] - x0[2]))
            self.t = t
        X = self._k.X
        return tuple(X[0]), tuple(X[1]), tuple(X[2])

    def update(self, t: float, p: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fuse the position p measured at t; returns (position, velocity, acceleration)."""
        return tuple(np.array(x) for x in self.update_floats(t, tuple(float(c) for c in p)))

    @property
    def covariance(self) -> np.ndarray:
        """Per-axis covariance of (position, velocity, acceleration)."""
        return np.array(self._k.P)

    @property
    def velocity_variance(self) -> float:
        return self._k.P[1][1]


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

    def reset(self, t: float, R):
        self._k.reset((0.0, 0.0, 0.0))
        self.R = rot3.from_array(R)
        self.t = t

    def update_floats(self, t: float, R) -> tuple:
        """:meth:`update` on a rot3 matrix, returning (rot3 R_hat, omega, alpha) tuples."""
        if self.R is None:
            self.reset(t, R)
        else:
            k = self._k
            k.predict(_dt(t, self.t))           # X[0]: rotation since self.R (body frame)
            R_pred = rot3.mul(self.R, rot3.exp(k.X[0]))
            k.X[0] = [0.0, 0.0, 0.0]            # re-centre the error state on R_pred
            k.correct(rot3.log(rot3.mul_t(R_pred, R)))
            self.R = rot3.mul(R_pred, rot3.exp(k.X[0]))
            k.X[0] = [0.0, 0.0, 0.0]
            self.t = t
        X = self._k.X
        return self.R, tuple(X[1]), tuple(X[2])

    def update(self, t: float, R: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fuse the attitude R measured at t; returns (R_hat, omega_body, alpha_body)."""
        return tuple(np.array(x) for x in self.update_floats(t, rot3.from_array(R)))

    @property
    def covariance(self) -> np.ndarray:
        return np.array(self._k.P)

    @property
    def rate_variance(self) -> float:
        return self._k.P[1][1]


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
