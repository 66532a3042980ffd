"""Vehicle realism between the autopilot's demand and a physics backend, each a parameter.

``VehicleRealism(backend, RealismParams(...)).step(dt, thrust, torque)`` turns the demanded
collective thrust (N, body z) and body torque (N m, FLU) into what the vehicle produces and
steps the backend. Per step, in this order:

1. limits: thrust clipped to [0, thrust_max], torque to [-torque_max, torque_max] per axis
   (what the mixer can ask of the motors);
2. motor lag: first order, x' = (u - x)/tau on thrust and torque. With u held over the step
   the exact solution is used, and the backend gets the step's mean of x(t), so the impulse
   delivered over the step is exact;
3. battery sag: produced thrust and torque scale with (V/V_nom)^2 (rotor speed ~ voltage
   at a fixed ESC duty, thrust ~ speed^2); V from the state of charge and the current the
   rotors draw (``Battery``), with the voltage of the previous step (1 ms lag);
4. constant thrust disturbance b (N, along body z, may be negative): added to the thrust
   (the backend still clips its input to [0, its thrust_max]);
5. wind: on each body with a drag coefficient c (N s/m), F = c (w(t) - v_body) with the
   wind w(t) = mean + a 1 - cos gust (``Wind``); applied as the impulse F dt at the start of
   the step (momentum-exact for a force held over the step). A vehicle resting on the
   ground is held by friction: no wind on it then;
6. rotor drag (``RotorDragParams``): the H-force and climb-rate loss of
   tps_sim_bridge.plant.aero on the vehicle, for the thrust it produces this step and its
   air velocity v - w(t); an impulse at the start of the step, like the wind. Not on the
   ground;
7. scheduled pushes (t, body, impulse N s, world): applied once, at the start of the step
   that contains t.

World ENU, body FLU, SI units. No rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tps_control.errors import finite_scalar, finite_vector, non_negative, non_negative_vector, positive

from tps_sim_bridge.plant.aero import rotor_drag_accel
from tps_sim_bridge.plant.backends import PhysicsBackend


@dataclass(frozen=True)
class BatteryParams:
    """A LiPo pack as an open-circuit voltage falling linearly with the used charge plus an
    internal resistance: E = v_full - k_soc (1 - SoC), V = E - R_int I.

    The current comes from the power P = V I the rotors need: ideal momentum theory for the
    induced power of the total thrust T over the total disc area A, P_mech = T^1.5 /
    sqrt(2 rho A), divided by the efficiency, plus a constant avionics power. Solved,
    I = (E - sqrt(E^2 - 4 R P)) / (2 R); above the pack's maximum power E^2/(4R) the current
    stays at E/(2R) (V = E/2). SoC' = -I / (3600 capacity_Ah), clamped at 0.
    Defaults: an IRIS+-like 3S 5.1 Ah pack with four 10-inch rotors (~11 A in hover).
    """

    v_full: float = 12.6  # V, open circuit at SoC = 1
    v_nominal: float = 11.1  # V at which the thrust map is calibrated (scale 1)
    k_soc: float = 2.1  # V lost from full to empty (open circuit)
    r_internal: float = 0.02  # ohm
    capacity_ah: float = 5.1
    soc0: float = 1.0
    rotor_area: float = 4 * math.pi * 0.127**2  # m^2, total disc area
    air_density: float = 1.225  # kg/m^3
    efficiency: float = 0.6  # mechanical (induced) power / electrical power
    avionics_power: float = 5.0  # W

    def __post_init__(self):
        for name in ("v_full", "v_nominal", "capacity_ah", "rotor_area", "air_density", "efficiency"):
            positive(name, getattr(self, name))
        for name in ("k_soc", "r_internal", "avionics_power"):
            non_negative(name, getattr(self, name))
        if not 0.0 <= self.soc0 <= 1.0:
            raise ValueError(f"soc0 must be in [0, 1], got {self.soc0!r}")
        if self.efficiency > 1.0:
            raise ValueError(f"efficiency must be <= 1, got {self.efficiency!r}")
        if self.k_soc >= self.v_full:
            raise ValueError(f"k_soc ({self.k_soc}) must be below v_full ({self.v_full})")


class Battery:
    """State of charge, voltage and current of a ``BatteryParams`` pack."""

    def __init__(self, params: BatteryParams):
        self.params = params
        self.soc = params.soc0
        self.current = 0.0
        self.voltage = self.open_circuit()

    def open_circuit(self) -> float:
        p = self.params
        return p.v_full - p.k_soc * (1.0 - self.soc)

    def power(self, thrust: float) -> float:
        """Electrical power (W) drawn for a total thrust (N)."""
        p = self.params
        T = max(thrust, 0.0)
        return T**1.5 / math.sqrt(2.0 * p.air_density * p.rotor_area) / p.efficiency + p.avionics_power

    def update(self, dt: float, thrust: float) -> None:
        """Draw the power for ``thrust`` over dt: new current, voltage and SoC."""
        p = self.params
        E, R, P = self.open_circuit(), p.r_internal, self.power(thrust)
        if R == 0.0:
            I = P / E
        else:
            disc = E * E - 4.0 * R * P
            I = (E - math.sqrt(disc)) / (2.0 * R) if disc >= 0.0 else E / (2.0 * R)
        self.current = I
        self.voltage = E - R * I
        self.soc = max(0.0, self.soc - I * dt / (3600.0 * p.capacity_ah))

    def thrust_scale(self) -> float:
        return (self.voltage / self.params.v_nominal) ** 2


@dataclass(frozen=True)
class Wind:
    """Wind velocity (m/s, world) = mean + a discrete 1 - cos gust:
    gust_amplitude * (1 - cos(2 pi (t - gust_start)/gust_duration)) / 2 for t in
    [gust_start, gust_start + gust_duration], else 0. ``drag``: {body name: c (N s/m)}."""

    mean: tuple = (0.0, 0.0, 0.0)
    gust_amplitude: tuple = (0.0, 0.0, 0.0)
    gust_start: float = 0.0
    gust_duration: float = 1.0
    drag: dict = field(default_factory=dict)

    def __post_init__(self):
        finite_vector("wind mean", self.mean)
        finite_vector("gust_amplitude", self.gust_amplitude)
        finite_scalar("gust_start", self.gust_start)
        positive("gust_duration", self.gust_duration)
        for body, c in self.drag.items():
            non_negative(f"drag[{body!r}]", c)

    def velocity(self, t: float) -> np.ndarray:
        w = np.asarray(self.mean, dtype=float)
        s = (t - self.gust_start) / self.gust_duration
        if 0.0 <= s <= 1.0:
            w = w + 0.5 * (1.0 - math.cos(2.0 * math.pi * s)) * np.asarray(self.gust_amplitude, dtype=float)
        return w


@dataclass(frozen=True)
class RotorDragParams:
    """Rotor drag per unit mass d = (d_x, d_y, d_z) (1/s at hover thrust, body axes) of a
    vehicle of ``mass`` kg: its hover thrust m g scales the horizontal part (plant.aero)."""

    d: tuple
    mass: float
    gravity: float = 9.81

    def __post_init__(self):
        object.__setattr__(self, "d", non_negative_vector("rotor_drag (1/s)", self.d))
        positive("rotor drag mass", self.mass)
        positive("gravity", self.gravity)


@dataclass(frozen=True)
class ScheduledPush:
    """An impulse (N s, world) on ``body`` at time t (s)."""

    t: float
    body: str
    impulse: tuple

    def __post_init__(self):
        finite_scalar("push t", self.t)
        finite_vector("push impulse", self.impulse)


@dataclass(frozen=True)
class RealismParams:
    """Each piece off by default: None / 0 / empty."""

    thrust_max: float | None = None  # N
    torque_max: tuple | None = None  # N m per axis
    motor_time_constant: float = 0.0  # s; 0 = no lag
    battery: BatteryParams | None = None
    thrust_disturbance: float = 0.0  # N along body z
    wind: Wind | None = None
    rotor_drag: RotorDragParams | None = None
    pushes: tuple = ()

    def __post_init__(self):
        if self.thrust_max is not None:
            positive("thrust_max", self.thrust_max)
        if self.torque_max is not None:
            lim = finite_vector("torque_max", np.broadcast_to(np.asarray(self.torque_max, float), (3,)))
            if np.any(lim <= 0):
                raise ValueError(f"torque_max must be positive, got {lim}")
        non_negative("motor_time_constant", self.motor_time_constant)
        finite_scalar("thrust_disturbance", self.thrust_disturbance)
        for q in self.pushes:
            if not isinstance(q, ScheduledPush):
                raise ValueError(f"pushes must be ScheduledPush entries, got {q!r}")


def parse_push(text: str) -> ScheduledPush:
    """'t body ix iy iz' (s, body name, N s world ENU) -> ScheduledPush; ValueError names the fault."""
    parts = text.split()
    if len(parts) != 5:
        raise ValueError(f"push {text!r}: expected 't body ix iy iz'")
    try:
        t, ix, iy, iz = float(parts[0]), float(parts[2]), float(parts[3]), float(parts[4])
    except ValueError:
        raise ValueError(f"push {text!r}: t and the impulse must be numbers") from None
    return ScheduledPush(t, parts[1], (ix, iy, iz))


class VehicleRealism:
    """The realism chain in front of ``backend``; ``step`` like a backend's, on demands.

    It is itself a PhysicsBackend: state queries go straight to the wrapped backend.
    """

    def __init__(self, backend: PhysicsBackend, params: RealismParams):
        self.backend = backend
        self.params = params
        bodies = set(backend.body_poses())
        for q in params.pushes:
            if q.body not in bodies:
                raise ValueError(f"push body {q.body!r} is not a body of this backend: {sorted(bodies)}")
        if params.wind is not None:
            velocities = getattr(backend, "body_velocities", None)
            known = set(velocities()) if velocities else {getattr(backend, "vehicle_name", None)}
            for body in params.wind.drag:
                if body not in known:
                    raise ValueError(f"wind drag body {body!r}: this backend reports velocities of {sorted(known)}")
        self._pushes = sorted(params.pushes, key=lambda q: q.t)
        self._torque_max = None if params.torque_max is None else np.broadcast_to(
            np.asarray(params.torque_max, float), (3,)).copy()
        self.battery = Battery(params.battery) if params.battery is not None else None
        self.thrust_state = 0.0  # motor-lag states (N, N m)
        self.torque_state = np.zeros(3)
        self.thrust = 0.0  # what the backend got in the last step (mean over the step)
        self.torque = np.zeros(3)

    def step(self, dt: float, thrust: float, torque) -> None:
        prm = self.params
        dt = positive("dt", dt)
        T = finite_scalar("thrust", thrust)
        tau = finite_vector("torque", torque)
        if prm.thrust_max is not None:
            T = min(max(T, 0.0), prm.thrust_max)
        if self._torque_max is not None:
            tau = np.clip(tau, -self._torque_max, self._torque_max)
        if prm.motor_time_constant > 0.0:
            T, tau = self._lag(dt, T, tau)
        if self.battery is not None:
            s = self.battery.thrust_scale()
            T, tau = s * T, s * tau
            self.battery.update(dt, T)
        T = T + prm.thrust_disturbance
        w = None if prm.wind is None else prm.wind.velocity(self.backend.t)   # once per step
        self._apply_wind(dt, w)
        self._apply_rotor_drag(dt, T, w)
        self._apply_pushes(dt)
        self.thrust, self.torque = T, tau
        self.backend.step(dt, T, tau)

    @property
    def t(self) -> float:
        return self.backend.t

    @t.setter
    def t(self, value: float) -> None:
        self.backend.t = value

    @property
    def on_ground(self) -> bool:
        return self.backend.on_ground

    @property
    def vehicle_name(self) -> str:
        return self.backend.vehicle_name

    def vehicle(self):
        return self.backend.vehicle()

    def body_poses(self):
        return self.backend.body_poses()

    def apply_impulse(self, body: str, impulse) -> None:
        self.backend.apply_impulse(body, impulse)

    def _lag(self, dt: float, T: float, tau: np.ndarray):
        """Exact first-order response over the step: end state and the step's mean."""
        a = math.exp(-dt / self.params.motor_time_constant)
        mean_w = 1.0 - self.params.motor_time_constant / dt * (1.0 - a)  # weight of u in the mean
        T_mean = T + (self.thrust_state - T) * (1.0 - mean_w)
        tau_mean = tau + (self.torque_state - tau) * (1.0 - mean_w)
        self.thrust_state = T + (self.thrust_state - T) * a
        self.torque_state = tau + (self.torque_state - tau) * a
        return T_mean, tau_mean

    def _apply_wind(self, dt: float, w) -> None:
        wind = self.params.wind
        if wind is None or not wind.drag:
            return
        b = self.backend
        velocities = b.body_velocities() if hasattr(b, "body_velocities") else {b.vehicle_name: b.vehicle().v}
        for body, c in wind.drag.items():
            if body == getattr(b, "vehicle_name", None) and b.on_ground:
                continue
            b.apply_impulse(body, c * (w - velocities[body]) * dt)

    def _apply_rotor_drag(self, dt: float, thrust: float, w) -> None:
        drag, b = self.params.rotor_drag, self.backend
        if drag is None or b.on_ground:
            return
        s = b.vehicle()
        v_air = s.v if w is None else s.v - w
        a = rotor_drag_accel(s.R.tolist(), v_air.tolist(), thrust / (drag.mass * drag.gravity), drag.d)
        b.apply_impulse(b.vehicle_name, np.array(a) * (drag.mass * dt))

    def _apply_pushes(self, dt: float) -> None:
        t_end = self.backend.t + dt
        while self._pushes and self._pushes[0].t < t_end:
            q = self._pushes.pop(0)
            self.backend.apply_impulse(q.body, np.asarray(q.impulse, dtype=float))
