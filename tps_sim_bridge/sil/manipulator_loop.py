"""The quadrotor-manipulator flight in process with the SIL plant's physics and rate loop (no
ROS, no MAVLink): the in-process reference of the manipulator's SITL flight.

What the thesis's loop (tps_sim_bridge.sil.closed_loop.fly_manipulator: the attitude an
input) leaves out and the SITL loop has, this one has too: the vehicle is the rigid body of
a ``manipulator`` backend (model or mujoco, tps_sim_bridge.plant.backends), its body rates
are tracked by the emulated autopilot's rate loop (tps_sim_bridge.autopilot.inner_loops,
the plant YAML's gains) at ``autopilot_rate_hz``, the physics steps at ``physics_rate_hz``,
the controller sees the mocap chain (``MocapMeasurement``: noise and mocap_ingest's velocity
filter) at ``control_rate_hz``, and its command (thrust, body rates, the manipulator's torque)
reaches the plant at the first autopilot tick at or after capture + ``delay_s`` -- the
lock-step's stated delay. Left out: ArduCopter's estimator (yaw from external navigation),
MAVLink's float32 and the thrust curve's round trip.
"""
from __future__ import annotations

import collections

import numpy as np

from tps_control.manipulator import ManipulatorController
from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController
from tps_sim_bridge.sil.closed_loop import ManipulatorLog, MocapMeasurement


def fly_manipulator_rate_loop(controller: ManipulatorController, backend, duration: float, *,
                              inner: AttitudeRateController | None = None, disturbance: float = 0.0,
                              physics_rate_hz: int = 1200, autopilot_rate_hz: int = 400,
                              control_rate_hz: int = 200, delay_s: float = 0.010,
                              mocap: MocapMeasurement | None = None, between=None) -> ManipulatorLog:
    """Fly ``duration`` s from the backend's state; the controller's time is the plant's.

    disturbance: b (N) added to the thrust (the plant's realism.thrust_disturbance);
    ``between(t, backend, controller)``, if given, runs before each control sample. Returns
    the ManipulatorLog of the control samples (true P and n against their references)."""
    inner = inner if inner is not None else AttitudeRateController()
    if physics_rate_hz % autopilot_rate_hz or physics_rate_hz % control_rate_hz:
        raise ValueError("the autopilot and control rates must divide the physics rate")
    dt = 1.0 / physics_rate_hz
    every_ap, every_ctl = physics_rate_hz // autopilot_rate_hz, physics_rate_hz // control_rate_hz
    rate_max = inner.params.rate_max
    queue = collections.deque()           # (apply at, thrust, body rates, joint torque)
    s = backend.vehicle()
    thrust, rates, joint = backend.params.mass * backend.params.gravity, np.zeros(3), np.zeros(3)
    torque = np.zeros(3)
    rows = []
    t0 = backend.t
    for k in range(int(round(duration * physics_rate_hz)) + 1):
        t = t0 + k * dt
        if k % every_ctl == 0:
            if between is not None:
                between(t, backend, controller)
            s = backend.vehicle()
            p, v = backend.load_state()
            if mocap is not None:
                (P_m, V_m), (p_m, v_m) = mocap.measure(t, (s.p, s.v), (p, v))
            else:
                P_m, V_m, p_m, v_m = s.p, s.v, p, v
            cmd = controller.update(t, P_m, V_m, p_m, v_m, s.R)
            n = (s.p - p) / np.linalg.norm(s.p - p)
            rows.append((t, s.p.copy(), cmd.reference, n, cmd.direction_reference, cmd))
            queue.append((t + delay_s, cmd.thrust, cmd.body_rates, cmd.joint_torque))
        if k * dt >= duration - 1e-12:
            break
        if k % every_ap == 0:
            while queue and queue[0][0] <= t + 1e-9:
                _, thrust, rates, joint = queue.popleft()
            s = backend.vehicle()
            torque = inner.update(every_ap * dt, s.R, s.omega, omega_d=np.clip(rates, -rate_max, rate_max))
            backend.set_joint_torque(joint)
        backend.step(dt, thrust + disturbance, torque)
    return ManipulatorLog(*[np.array(c) for c in zip(*rows)])
