"""In-process closed loops: a core controller sampled at a fixed rate (zero-order hold)
driving a core plant integrated at a finer fixed step. No rclpy, no wall clock."""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from tps_control.disturbance import smooth_projection
from tps_control.geometry import heading, wrap_angle
from tps_control.manipulator import ManipulatorController
from tps_control.quadrotor import QuadrotorController
from tps_control.saturated_load import SaturatedLoadController
from tps_control.slung_load import SlungLoadController
from tps_control.two_quad_load import TwoQuadLoadController

from tps_sim_bridge.mocap.velocity_filter import ConstantAccelerationFilter, FilterParams
from tps_sim_bridge.plant.manipulator import ManipulatorPlant, ManipulatorState, field_of
from tps_sim_bridge.plant.quadrotor import QuadrotorPlant
from tps_sim_bridge.plant.slung_load import SlungLoadPlant
from tps_sim_bridge.plant import two_quad_point


@dataclass
class TrackingLog:
    """Samples at the control instants: time, tracked position p and its reference."""

    t: np.ndarray
    p: np.ndarray
    reference: np.ndarray

    @property
    def position_error(self) -> np.ndarray:
        return self.p - self.reference

    def window(self, t0: float, t1: float) -> np.ndarray:
        return (self.t >= t0) & (self.t <= t1)

    def rms_position_error(self, t0: float, t1: float) -> float:
        """RMS of |p - p_star| over [t0, t1] (m)."""
        e = self.position_error[self.window(t0, t1)]
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))

    def max_position_error(self, t0: float, t1: float) -> float:
        return float(np.max(np.linalg.norm(self.position_error[self.window(t0, t1)], axis=1)))


@dataclass
class FlightLog(TrackingLog):
    """A quadrotor flight: the state the controller saw and what it commanded."""

    v: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    yaw: np.ndarray
    yaw_reference: np.ndarray
    thrust: np.ndarray
    command: np.ndarray
    lyapunov: np.ndarray
    lyapunov_rate: np.ndarray

    def max_yaw_error(self, t0: float, t1: float) -> float:
        d = np.array([wrap_angle(a) for a in self.yaw - self.yaw_reference])
        return float(np.max(np.abs(d[self.window(t0, t1)])))


@dataclass
class SlungLoadLog(TrackingLog):
    """A slung-load flight; p is the load, P the vehicle; cable angles (phi, theta) of (2.5.2).

    ``commands`` holds the controller's command objects; ``command_field`` reads one field
    of them (b_hat, lyapunov, integral, ... whichever the law provides) as an array.
    """

    v: np.ndarray
    P: np.ndarray
    V: np.ndarray
    force: np.ndarray
    tension: np.ndarray
    cable_angles: np.ndarray
    taut: np.ndarray
    commands: np.ndarray

    def command_field(self, name: str) -> np.ndarray:
        return np.array([getattr(c, name) for c in self.commands])

    @property
    def b_hat(self) -> np.ndarray:
        return self.command_field("b_hat")

    @property
    def lyapunov(self) -> np.ndarray:
        return self.command_field("lyapunov")

    def cable_angle_std_deg(self, t0: float, t1: float) -> float:
        """The larger standard deviation of the two cable angles over [t0, t1] (deg)."""
        return float(np.degrees(np.max(np.std(self.cable_angles[self.window(t0, t1)], axis=0))))


def _sampled_loop(plant, duration: float, control_rate: float, physics_step: float, control,
                  delay_samples: int = 0) -> list:
    """control(t, state) -> (log row, plant inputs held until the next sample). With
    ``delay_samples`` = n the plant gets the inputs computed n samples earlier (the first
    sample's until then): a transport delay of n / control_rate s between the measurement
    and the actuator."""
    dt = 1.0 / control_rate
    steps = int(round(duration * control_rate))
    rows, queue = [], collections.deque()
    for k in range(steps + 1):
        row, hold = control(plant.t, plant.state)
        rows.append(row)
        if k == steps:
            break
        queue.append(hold)
        plant.advance(dt, *(queue.popleft() if len(queue) > delay_samples else queue[0]),
                      max_step=physics_step)
    return [np.array(c) for c in zip(*rows)]


def delay_in_samples(delay_s: float, control_rate: float) -> int:
    """A transport delay (s) as whole control periods; one that is not a multiple is refused."""
    n = delay_s * control_rate
    if not (math.isfinite(n) and n >= 0 and abs(n - round(n)) < 1e-6):
        raise ValueError(f"command delay {delay_s!r} s: must be a whole number of control periods "
                         f"(1/{control_rate} s) and >= 0")
    return int(round(n))


def fly_quadrotor(controller: QuadrotorController, plant: QuadrotorPlant, duration: float,
                  control_rate: float = 200.0, physics_step: float = 1e-3) -> FlightLog:
    """Run controller and plant together for ``duration`` s from the plant's state.

    The plant's inner_loop must match the controller's level: "torque" applies
    cmd.torque, "rate" applies cmd.body_rates. Each command is held for 1/control_rate s.
    """
    level = plant.params.inner_loop
    if level != controller.level:
        raise ValueError(f"plant inner_loop {level!r} does not match controller level {controller.level!r}")

    def control(t, s):
        cmd = controller.update(t, s.p, s.v, s.R, s.omega)
        u = cmd.torque if level == "torque" else cmd.body_rates
        row = (t, s.p, cmd.reference, s.v, s.R, s.omega, heading(s.R), cmd.yaw_reference,
               cmd.thrust, u, cmd.lyapunov, cmd.lyapunov_rate)
        return row, (cmd.thrust, u)

    return FlightLog(*_sampled_loop(plant, duration, control_rate, physics_step, control))


class MocapMeasurement:
    """What mocap_ingest hands the controller, in process: each body's position with white
    noise ``position_noise_m`` (the SIL plant's mocap model), its velocity from the same
    constant-acceleration Kalman filter mocap_ingest runs (``jerk_psd``), one frame per
    control sample. ``measure(t, *bodies)`` takes and returns (position, velocity) pairs.
    The velocity filters start from zero velocity: start the flight at rest."""

    def __init__(self, bodies: int, position_noise_m: float = 0.0005, jerk_psd: float = 1000.0,
                 seed: int = 0):
        prm = FilterParams(position_noise_m, jerk_psd, initial_velocity_std=1.0,
                           initial_acceleration_std=10.0)
        self.noise = position_noise_m
        self.filters = [ConstantAccelerationFilter(prm) for _ in range(bodies)]
        self.rng = np.random.default_rng(seed)

    def measure(self, t: float, *bodies):
        out = []
        for f, (p, _true_v) in zip(self.filters, bodies):   # velocity: the filter's, as mocap_ingest
            p_m = np.asarray(p, float) + self.rng.normal(0.0, self.noise, 3)
            _, v_m, _ = f.update(t, p_m)     # the first frame initialises at rest: start at rest
            out.append((p_m, v_m))
        return out


def fly_slung_load(controller: SlungLoadController | SaturatedLoadController, plant: SlungLoadPlant,
                   duration: float, control_rate: float = 200.0, physics_step: float = 1e-3,
                   mocap: MocapMeasurement | None = None, command_delay_s: float = 0.0) -> SlungLoadLog:
    """Slung-load closed loop (either law); cmd.force_world is held for 1/control_rate s.
    With ``mocap`` the controller sees measured states (MocapMeasurement), else the truth;
    ``command_delay_s`` delays each force to the plant (the SITL's mocap-to-autopilot
    transport), a multiple of 1/control_rate."""
    delay = delay_in_samples(command_delay_s, control_rate)
    def control(t, s):
        if mocap is None:
            cmd = controller.update(t, s.P, s.V, s.p, s.v)
        else:
            (P, V), (p, v) = mocap.measure(t, (s.P, s.V), (s.p, s.v))
            cmd = controller.update(t, P, V, p, v)
        row = (t, s.p, cmd.reference, s.v, s.P, s.V, cmd.force_world, cmd.tension,
               plant.cable_angles(), plant.taut, cmd)
        return row, (cmd.force_world,)

    return SlungLoadLog(*_sampled_loop(plant, duration, control_rate, physics_step, control, delay))


def _rk4_with_law(f, t: float, x: np.ndarray, h: float):
    """One RK4 step of a continuous-time closed loop, the law evaluated at every stage:
    ``f(t, x) -> (x', command)``. Returns (x after h, the command at (t, x))."""
    k1, cmd = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)[0]
    k3 = f(t + h / 2, x + h / 2 * k2)[0]
    k4 = f(t + h, x + h * k3)[0]
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), cmd


@dataclass
class ManipulatorLog(TrackingLog):
    """A quadrotor-manipulator flight: p is the quadrotor (P of 2.6), reference P_star; n the
    manipulator direction and n_star its reference; ``commands`` the ManipulatorCommands."""

    n: np.ndarray
    n_star: np.ndarray
    commands: np.ndarray

    def command_field(self, name: str) -> np.ndarray:
        return np.array([getattr(c, name) for c in self.commands])

    def orientation_error(self) -> np.ndarray:
        """|n - n_star| per sample."""
        return np.linalg.norm(self.n - self.n_star, axis=1)


def fly_manipulator(controller: ManipulatorController, plant: ManipulatorPlant, duration: float,
                    control_rate: float | None = 200.0, physics_step: float = 1e-3,
                    log_every: int = 1, between=None) -> ManipulatorLog:
    """Quadrotor-manipulator closed loop. ``control_rate`` (Hz): the command (thrust, varpi,
    joint torque) is held for 1/control_rate s and the estimate advanced by the controller;
    None: the continuous-time loop of 2.6.6, the law evaluated at every RK4 stage and b_hat
    integrated with the state (b_hat' = (k_b/2) Proj(y, b_hat), (2.6.31)), step
    ``physics_step``. ``between(t, plant, controller)``, if given, runs before each sample (a
    mission: grasps, releases, new references) -- in the continuous loop before each step."""
    rows = []

    def row(t, s, cmd):
        n = (s.P - s.p) / np.linalg.norm(s.P - s.p)
        return (t, s.P.copy(), cmd.reference, n, cmd.direction_reference, cmd)

    if control_rate is not None:
        dt = 1.0 / control_rate
        steps = int(round(duration * control_rate))
        for k in range(steps + 1):
            if between is not None:
                between(plant.t, plant, controller)
            s = plant.state
            cmd = controller.update(plant.t, s.P, s.V, s.p, s.v, s.r)
            if k % log_every == 0 or k == steps:
                rows.append(row(plant.t, s, cmd))
            if k < steps:
                plant.advance(dt, cmd.thrust, cmd.angular_velocity, cmd.joint_torque, max_step=physics_step)
        return ManipulatorLog(*[np.array(c) for c in zip(*rows)])
    est = controller.estimator

    def f(t, x):
        s = ManipulatorState.of(x[:15])
        cmd, y = controller.law(t, s.P, s.V, s.p, s.v, s.r, x[15])
        rate = 0.0 if est is None else 0.5 * est.k_b * float(smooth_projection(y, x[15], est.b_max, est.eps))
        return np.append(field_of(plant.params, x[:15], cmd.thrust, cmd.angular_velocity, cmd.joint_torque,
                                  plant.b), rate), cmd
    h = physics_step
    steps = int(round(duration / h))
    x = np.append(plant.state.vector(), 0.0 if est is None else est.b_hat)
    for k in range(steps + 1):
        if between is not None:
            between(plant.t, plant, controller)
            x = np.append(plant.state.vector(), x[15])
        t = plant.t
        x_next, cmd = _rk4_with_law(f, t, x, h)
        if k % log_every == 0 or k == steps:
            rows.append(row(t, plant.state, cmd))
        if k == steps:
            break
        x = x_next
        s = ManipulatorState.of(x[:15])
        plant._project(s)
        plant.state, plant.t = s, t + h
        x[:15] = s.vector()
    if est is not None:
        est.reset(float(x[15]))
    return ManipulatorLog(*[np.array(c) for c in zip(*rows)])


@dataclass
class TwoQuadLoadLog(TrackingLog):
    """Two vehicles carrying one load: p the load, reference p_star; ``y`` the model states
    (p, v, P1, V1, P2, V2) and ``commands`` the TwoQuadLoadCommands at the logged samples."""

    y: np.ndarray
    commands: np.ndarray

    def command_field(self, name: str) -> np.ndarray:
        return np.array([getattr(c, name) for c in self.commands])


def fly_two_quad_load(controller: TwoQuadLoadController, model: two_quad_point.TwoQuadPointModel, duration: float,
                      control_rate: float | None = 200.0, physics_step: float = 1e-3,
                      log_every: int = 1, command_delay_s: float = 0.0) -> TwoQuadLoadLog:
    """The 2.7 closed loop on the force-input model. ``control_rate`` (Hz): U1, U2 held for
    1/control_rate s, each reaching the model ``command_delay_s`` late (a multiple of the
    period: the SITL's capture-to-setpoint delay); None: continuous time (Fig 2.26's
    "z' = f_z(z, u_z^cl(z, u_x^cl))"), the law at every RK4 stage, step ``physics_step``."""
    rows = []
    prm = model.params

    def law(t, y):
        return controller.update(t, *(y[3 * k:3 * k + 3] for k in range(6)))
    if control_rate is not None:
        dt = 1.0 / control_rate
        steps = int(round(duration * control_rate))
        sub = max(1, int(math.ceil(dt / physics_step - 1e-9)))
        delay = delay_in_samples(command_delay_s, control_rate)
        queue = collections.deque()
        for k in range(steps + 1):
            cmd = law(model.t, model.y)
            if k % log_every == 0 or k == steps:
                rows.append((model.t, model.y[0:3].copy(), cmd.reference, model.y.copy(), cmd))
            if k < steps:
                queue.append(cmd)
                held = queue.popleft() if len(queue) > delay else queue[0]
                for _ in range(sub):
                    model.step(dt / sub, held.force1_world, held.force2_world)
        return TwoQuadLoadLog(*[np.array(c) for c in zip(*rows)])

    def f(t, y):
        cmd = law(t, y)
        return two_quad_point.field_of(prm, y, cmd.force1_world, cmd.force2_world)[0], cmd
    h = physics_step
    steps = int(round(duration / h))
    for k in range(steps + 1):
        t, y = model.t, model.y
        y_next, cmd = _rk4_with_law(f, t, y, h)
        if k % log_every == 0 or k == steps:
            rows.append((t, y[0:3].copy(), cmd.reference, y.copy(), cmd))
        if k == steps:
            break
        model.y, model.t = y_next, t + h
        model.project()
    return TwoQuadLoadLog(*[np.array(c) for c in zip(*rows)])


def settle_time(log: TrackingLog, tol: float) -> float:
    """First time after which |p - p_star| stays below tol (m); inf if never."""
    err = np.linalg.norm(log.position_error, axis=1)
    above = np.nonzero(err >= tol)[0]
    if above.size == 0:
        return float(log.t[0])
    if above[-1] == len(err) - 1:
        return math.inf
    return float(log.t[above[-1] + 1])
