"""Attitude and rate inner loops and the thrust mapping of the emulated autopilot.

World ENU, body FLU, SI units, rotations body-to-world. What each piece models:

* ``thrust_curve`` is ArduPilot's Thrust_Linearization::apply_thrust_curve_and_volt_scaling
  (libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp) with lift_max = 1 and no battery
  scaling: actuator = ((e - 1) + sqrt((1 - e)^2 + 4 e t)) / (2 e), e = MOT_THST_EXPO, linear
  for e = 0. It inverts the motor model ``motor_thrust_fraction`` f(a) = (1 - e) a + e a^2,
  so with the vehicle's true expo equal to MOT_THST_EXPO the force is thrust_max * t.
  (MOT_SPIN_MIN/MAX offsets are left out: actuator 0 means zero force here.)
* ``angle_boost`` is AC_AttitudeControl_Multi::get_throttle_boosted (current master):
  throttle * clamp(10 cos_tilt, 0, 1) / clamp(cos(_thrust_angle), 0.1, 1), only while
  ATC_ANGLE_BOOST = 1 (default 1). cos_tilt is AHRS cos_pitch * cos_roll; _thrust_angle,
  although held in a local called cos_tilt_target, is the CURRENT body lean angle
  (AC_AttitudeControl::thrust_vector_rotation_angles, from attitude_body), so both
  factors come from the vehicle's attitude, not the target's. Every path that sets the
  throttle in GUIDED (set_throttle_out(..., apply_angle_boost=true) for thrust, the z
  controller for climb rates) and STABILIZE boosts.
* ``AttitudeRateController``: attitude error -> body-rate demand (P, gain ang_p: the same
  meaning as ATC_ANG_*_P, rad/s per rad) plus the target's feed-forward rate, limited to
  rate_max; then a rate PID producing angular acceleration (1/s, 1/s^2 units -- not
  ArduPilot's motor-output units) and torque J alpha + omega x J omega, clipped to
  torque_max. ArduPilot's input shaping (ATC_INPUT_TC), square-root controller and
  throttle/attitude mixing priority are left out.
* ``attitude_model = "first_order"`` replaces the attitude P loop by the thesis' model of an
  attitude inner loop (2.5.26), r' = k_theta_bar Pi(r) r_d (r = R e3): the world rate
  k_theta_bar r x r_d produces exactly that r' (derivation: (r x r_d) x r = Pi(r) r_d);
  the rate PID then tracks it, so (2.5.26) holds up to the rate loop's tracking error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control import rot3

from tps_control.errors import finite_vector, positive
from tps_control.geometry import wrap_angle
from tps_control.quadrotor import IRIS_INERTIA

_E3 = np.array((0.0, 0.0, 1.0))
ATTITUDE_MODELS = ("pid", "first_order")


def thrust_curve(thrust: float, expo: float) -> float:
    """Normalised thrust 0..1 -> actuator 0..1 (ArduPilot's thrust linearisation)."""
    t = min(max(float(thrust), 0.0), 1.0)
    e = min(max(float(expo), -1.0), 1.0)
    if e == 0.0:
        return t
    a = ((e - 1.0) + math.sqrt(max((1.0 - e) ** 2 + 4.0 * e * t, 0.0))) / (2.0 * e)
    return min(max(a, 0.0), 1.0)


def motor_thrust_fraction(actuator: float, expo_true: float) -> float:
    """The motors' force as a fraction of thrust_max at actuator a: (1 - e) a + e a^2."""
    a = min(max(float(actuator), 0.0), 1.0)
    return (1.0 - expo_true) * a + expo_true * a * a


def angle_boost(throttle: float, cos_tilt: float, cos_thrust_angle: float) -> float:
    """ArduPilot's angle boost: throttle * inverted_factor / cos(_thrust_angle), where
    _thrust_angle is the current lean (so cos_thrust_angle is normally cos_tilt too)."""
    inverted = min(max(10.0 * cos_tilt, 0.0), 1.0)
    return throttle * inverted / min(max(cos_thrust_angle, 0.1), 1.0)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector phi with exp(S(phi)) = R, |phi| <= pi."""
    c = max(-1.0, min(1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    v = np.array((R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]))
    theta = math.acos(c)
    if theta < 1e-6:
        return 0.5 * v
    if math.pi - theta < 1e-4:  # near pi: axis from the symmetric part
        i = int(np.argmax(np.diag(R)))
        axis = (R[:, i] + np.eye(3)[i]) / math.sqrt(max(2.0 * (1.0 + R[i, i]), 1e-12))
        return theta * axis / np.linalg.norm(axis)
    return (theta / (2.0 * math.sin(theta))) * v


@dataclass(frozen=True)
class InnerLoopParams:
    """Gains and limits. ang_p (1/s) per body axis; rate_p (1/s), rate_i (1/s^2),
    rate_d (-), rate_imax (rad/s^2) of the rate PID; rate_max (rad/s); torque_max (N m);
    inertia (kg m^2); k_theta_bar (1/s) for attitude_model "first_order"."""

    inertia: np.ndarray = field(default_factory=lambda: IRIS_INERTIA.copy())
    torque_max: np.ndarray = field(default_factory=lambda: np.array((2.0, 2.0, 0.5)))
    ang_p: np.ndarray = field(default_factory=lambda: np.array((4.5, 4.5, 4.5)))
    rate_p: np.ndarray = field(default_factory=lambda: np.array((25.0, 25.0, 10.0)))
    rate_i: np.ndarray = field(default_factory=lambda: np.array((10.0, 10.0, 2.0)))
    rate_d: np.ndarray = field(default_factory=lambda: np.array((0.0, 0.0, 0.0)))
    rate_imax: float = 20.0
    rate_max: np.ndarray = field(default_factory=lambda: np.array((6.0, 6.0, 3.0)))
    attitude_model: str = "pid"
    k_theta_bar: float = 5.0

    def __post_init__(self):
        J = np.asarray(self.inertia, dtype=float)
        J = np.diag(J) if J.shape == (3,) else J
        if J.shape != (3, 3) or not np.allclose(J, J.T) or np.min(np.linalg.eigvalsh(J)) <= 0:
            raise ValueError(f"inertia must be symmetric positive definite, got {self.inertia!r}")
        object.__setattr__(self, "inertia", J)
        for name in ("torque_max", "ang_p", "rate_p", "rate_i", "rate_d", "rate_max"):
            v = finite_vector(name, np.broadcast_to(np.asarray(getattr(self, name), float), (3,)))
            if np.any(v < 0) or (name in ("torque_max", "rate_max", "ang_p", "rate_p") and np.any(v == 0)):
                raise ValueError(f"{name} must be positive, got {v}")
            object.__setattr__(self, name, v.copy())
        object.__setattr__(self, "rate_imax", positive("rate_imax", self.rate_imax))
        object.__setattr__(self, "k_theta_bar", positive("k_theta_bar", self.k_theta_bar))
        if self.attitude_model not in ATTITUDE_MODELS:
            raise ValueError(f"attitude_model must be one of {ATTITUDE_MODELS}, got {self.attitude_model!r}")


class AttitudeRateController:
    """Attitude (or rate) demand -> body torque (N m, FLU)."""

    def __init__(self, params: InnerLoopParams | None = None):
        self.params = params if params is not None else InnerLoopParams()
        self.reset()

    def reset(self) -> None:
        self.integral = (0.0, 0.0, 0.0)
        self._last_error: tuple | None = None
        self.rate_demand = np.zeros(3)
        p = self.params
        # plain floats for the 400 Hz loop (numpy's per-call overhead on 3-vectors dominated)
        self._J = rot3.from_array(p.inertia)
        self._k = tuple(tuple(float(x) for x in v) for v in (p.ang_p, p.rate_p, p.rate_i, p.rate_d,
                                                                  p.rate_max, p.torque_max))

    def rate_from_attitude(self, R: np.ndarray, R_d: np.ndarray, omega_ff: np.ndarray) -> np.ndarray:
        """Body-rate demand (rad/s, FLU) for the attitude target R_d with the target-frame
        feed-forward rate omega_ff, before the rate limit."""
        return np.array(self._rate_from_attitude(rot3.from_array(R), rot3.from_array(R_d),
                                                 tuple(float(c) for c in omega_ff)))

    def _rate_from_attitude(self, R, R_d, omega_ff) -> tuple:
        prm = self.params
        ff = rot3.apply_t(R, rot3.apply(R_d, omega_ff))
        if prm.attitude_model == "first_order":
            r = (R[0][2], R[1][2], R[2][2])
            r_d = (R_d[0][2], R_d[1][2], R_d[2][2])
            k = prm.k_theta_bar
            w_world = (k * (r[1] * r_d[2] - r[2] * r_d[1]), k * (r[2] * r_d[0] - r[0] * r_d[2]),
                       k * (r[0] * r_d[1] - r[1] * r_d[0]))
            yaw_err = wrap_angle(math.atan2(R_d[1][0], R_d[0][0]) - math.atan2(R[1][0], R[0][0]))
            wb = rot3.apply_t(R, w_world)
            return (wb[0] + ff[0], wb[1] + ff[1], wb[2] + self._k[0][2] * yaw_err + ff[2])
        e = rot3.log(rot3.mul_t(R, R_d))
        return tuple(kp * x + f for kp, x, f in zip(self._k[0], e, ff))

    def update(self, dt: float, R: np.ndarray, omega: np.ndarray, *, R_d: np.ndarray | None = None,
               omega_d: np.ndarray | None = None, integrate: bool = True) -> np.ndarray:
        """Torque for an attitude target (R_d, omega_d = feed-forward) or, with R_d None, a
        body-rate target omega_d. ``integrate`` False freezes the integrator (on the ground)."""
        _, rate_p, rate_i, rate_d, rate_max, torque_max = self._k
        w_ff = (0.0, 0.0, 0.0) if omega_d is None else tuple(float(c) for c in omega_d)
        Rf = rot3.from_array(R)
        w_d = w_ff if R_d is None else self._rate_from_attitude(Rf, rot3.from_array(R_d), w_ff)
        w_d = tuple(min(max(w, -m), m) for w, m in zip(w_d, rate_max))
        self.rate_demand = np.array(w_d)
        w = tuple(float(c) for c in omega)
        err = tuple(a - b for a, b in zip(w_d, w))
        imax = self.params.rate_imax
        if integrate:
            self.integral = tuple(min(max(i + ki * e * dt, -imax), imax)
                                  for i, ki, e in zip(self.integral, rate_i, err))
        last = self._last_error
        d = (0.0, 0.0, 0.0) if last is None or dt <= 0 else tuple((e - l) / dt for e, l in zip(err, last))
        self._last_error = err
        alpha = tuple(kp * e + i + kd * dd for kp, e, i, kd, dd in zip(rate_p, err, self.integral, rate_d, d))
        Ja, Jw = rot3.apply(self._J, alpha), rot3.apply(self._J, w)
        tau = (Ja[0] + w[1] * Jw[2] - w[2] * Jw[1], Ja[1] + w[2] * Jw[0] - w[0] * Jw[2],
               Ja[2] + w[0] * Jw[1] - w[1] * Jw[0])                      # J alpha + omega x J omega
        return np.array([min(max(t, -m), m) for t, m in zip(tau, torque_max)])


@dataclass(frozen=True)
class ThrustMap:
    """Normalised thrust (ArduPilot's mixer thrust, 0..1) -> collective force (N)."""

    thrust_max: float
    expo_true: float = 0.65

    def force(self, throttle: float, mot_thst_expo: float) -> float:
        return self.thrust_max * motor_thrust_fraction(thrust_curve(throttle, mot_thst_expo), self.expo_true)
