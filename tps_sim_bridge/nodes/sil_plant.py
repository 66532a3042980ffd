"""``sil_plant``: the SIL stand-in for vehicles + autopilots + mocap system.

A world of one or more vehicles (``backend``/``system``/``vehicle_names``, built by
tps_sim_bridge.sil.world_build), per vehicle the emulated ArduCopter (MAVLink on TCP
``mavlink.tcp_host:mavlink.tcp_port`` + 10 i, optional UDP out for one vehicle) and
simulated mocap of every body, stepped at ``physics_rate_hz`` by
``tps_sim_bridge.sil.plant.SilPlant``.
Publishes (names relative to the node namespace unless absolute):

* ``/clock`` rosgraph_msgs/Clock every 1/``clock_rate_hz`` of sim time (best effort, keep last 1);
* ``mocap.topic_format`` (default ``/mocap/{body}/pose``) geometry_msgs/PoseStamped per body,
  frame ``world_frame_id``, stamp = capture time (sim), published at capture + latency
  (best effort, keep last 10);
* with ``torque_topic_format`` (e.g. ``/{vehicle}/torque_command``) it subscribes one
  geometry_msgs/WrenchStamped per vehicle: the plant's torque input (body torque, stamp =
  the mocap frame answered), replacing the emulated inner loops' torque while fresh;
* for every manipulator vehicle (``system: manipulator``) it subscribes
  ``joint_torque_topic_format`` (default ``/{vehicle}/joint_torque``) geometry_msgs/WrenchStamped:
  the joint torque on the bar (torque, N m world ENU; stamp = the mocap frame answered; zero
  once older than ``joint_torque_timeout_s``), and ``load_mass_topic_format`` (default
  ``/{vehicle}/load_mass``) std_msgs/Float64: the end mass in kg, a grasp or a release at once;
* ``ground_truth_topic_format`` (default ``/{body}/ground_truth``) nav_msgs/Odometry at each
  capture instant, exact pose; twist (vehicle only; zero for other bodies) in the child
  frame ``{body}/base_link`` (FLU), as Odometry defines it (best effort, keep last 10).

Sim time starts at ``initial_time_s``; ``real_time_factor`` paces it against the wall
clock (1 = real time, 2 = twice as fast, 0 = as fast as it can). The stamps are the plant's
own sim time (it is the /clock source), so use_sim_time does not change them.
Exit codes: 0 after SIGINT/SIGTERM, 2 invalid parameter (also: the MAVLink port cannot be bound).
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Optional

import numpy as np

from tps_control.geometry import rot_to_quat
from tps_shell import cdr, stamps
from tps_shell.params import ConfigError
from tps_shell.runtime import EXIT_BAD_PARAMETER, EXIT_OK, run_node  # noqa: F401
from tps_sim_bridge.autopilot.mavlink_link import wait_any
from tps_sim_bridge.sil import plant_params

NODE_NAME = 'sil_plant'
_ZERO36 = (0.0,) * 36


def make_node_class():
    import rclpy
    from rclpy.node import Node
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from tps_shell import qos
    from tps_shell.ros_params import load

    sensor_qos, clock_qos = qos.sensor(10), qos.clock()

    class SilPlantNode(Node):
        def __init__(self, **kwargs):
            super().__init__(NODE_NAME, **kwargs)
            self.p = plant_params.check(load(self, plant_params.specs()))
            self.plant = self._build_plant()
            self.clock_pub = self.create_publisher(Clock, '/clock', clock_qos)
            self.mocap_pubs, self.truth_pubs = {}, {}
            for body in self.plant.mocap.bodies:
                self.mocap_pubs[body] = self.create_publisher(
                    PoseStamped, self.p['mocap.topic_format'].format(body=body), sensor_qos)
                self.truth_pubs[body] = self.create_publisher(
                    Odometry, self.p['ground_truth_topic_format'].format(body=body), sensor_qos)
            frame = self.p['world_frame_id']
            self._pose_enc = cdr.PoseStampedEncoder(frame)
            self._truth_enc = {body: cdr.OdometryEncoder(frame, f'{body}/base_link')
                               for body in self.plant.mocap.bodies}
            self._truth_subs = {}
            if self.p['torque_topic_format']:      # the plant's own torque input (not ArduPilot's)
                from geometry_msgs.msg import WrenchStamped
                for v in self.plant.vehicles:
                    self.create_subscription(WrenchStamped, self.p['torque_topic_format'].format(vehicle=v.name),
                                             lambda m, v=v: self._on_torque(v, m), sensor_qos, raw=True)
            # a manipulator's joint torque and end mass: the plant's own inputs (ArduPilot has neither)
            self.joint_inputs = [v for v in self.plant.vehicles if v.manipulator is not None]
            if self.joint_inputs and self.p['joint_torque_topic_format']:
                from geometry_msgs.msg import WrenchStamped
                for v in self.joint_inputs:
                    self.create_subscription(WrenchStamped, self.p['joint_torque_topic_format'].format(vehicle=v.name),
                                             lambda m, v=v: self._on_joint_torque(v, m), sensor_qos, raw=True)
            if self.joint_inputs and self.p['load_mass_topic_format']:
                from std_msgs.msg import Float64
                for v in self.joint_inputs:
                    self.create_subscription(Float64, self.p['load_mass_topic_format'].format(vehicle=v.name),
                                             lambda m, v=v: self._on_load_mass(v, m), qos.reliable(10))
            self._next_clock = self.plant.t
            self._events_seen = [0] * len(self.plant.vehicles)

        def _build_plant(self):
            from tps_sim_bridge.sil.world_build import build_plant
            return build_plant(self.p)

        def _on_torque(self, vehicle, raw):
            self._torque_input(vehicle.external_torque, 'torque', vehicle, raw)

        def _on_joint_torque(self, vehicle, raw):
            self._torque_input(vehicle.joint_torque, 'joint torque', vehicle, raw)

        def _torque_input(self, apply, what, vehicle, raw):
            """A stamped torque for ``apply(stamp_s, torque, now)``; a bad one is dropped, said."""
            m = cdr.decode_vector6_stamped(raw)
            try:
                apply(m.stamp.ns * 1e-9, m.second, self.plant.t)
            except ValueError as e:
                self.get_logger().warning(f'{what} input {vehicle.name}: dropped: {e}')

        def _on_load_mass(self, vehicle, msg):
            try:
                vehicle.load_mass(msg.data)
            except ValueError as e:
                self.get_logger().warning(f'end mass input {vehicle.name}: dropped: {e}')
                return
            self.get_logger().info(f'{vehicle.name}: end mass {msg.data:g} kg at sim t={self.plant.t:.3f} s')

        # -- publishing -------------------------------------------------------------
        @staticmethod
        def _sec_ns(t):
            return stamps.split_ns(round(t * 1e9))

        def publish(self, samples, truths) -> None:
            """Mocap poses, ground truth (only while someone listens: it is for recorders)
            and /clock, serialized by tps_shell.cdr."""
            for s in samples:
                self.mocap_pubs[s.body].publish(self._pose_enc.encode(
                    *self._sec_ns(s.stamp), s.p.tolist(), s.q.tolist()))
            for tr in truths:
                pub = self.truth_pubs[tr.body]
                if not self._truth_wanted(tr.body, pub):
                    continue
                R = tr.R
                if tr.v is not None:
                    v, w = (R.T @ tr.v).tolist(), tr.omega.tolist()
                else:
                    v = w = (0.0, 0.0, 0.0)
                pub.publish(self._truth_enc[tr.body].encode(
                    *self._sec_ns(tr.t), tr.p.tolist(), rot_to_quat(R).tolist(), _ZERO36, v, w, _ZERO36))
            t = self.plant.t
            if t >= self._next_clock - 1e-9:
                self.clock_pub.publish(cdr.encode_clock(*self._sec_ns(t)))
                self._next_clock += 1.0 / self.p['clock_rate_hz']
            several = len(self.plant.vehicles) > 1
            for i, v in enumerate(self.plant.vehicles):
                ev = v.copter.events
                if len(ev) > self._events_seen[i]:
                    for e in ev[self._events_seen[i]:]:
                        self.get_logger().warning(f'autopilot {v.name}: {e}' if several else f'autopilot: {e}')
                    self._events_seen[i] = len(ev)

        def _truth_wanted(self, body, pub) -> bool:
            """Whether the body's ground-truth topic has a subscriber (asked once a second)."""
            now = time.monotonic()
            known = self._truth_subs.get(body)
            if known is None or now - known[1] > 1.0:
                known = self._truth_subs[body] = (pub.get_subscription_count() > 0, now)
            return known[0]

    return SilPlantNode, rclpy


def _run(node, executor, signals) -> int:
    """The physics loop, never faster than real_time_factor (0: as fast as it can); under
    lock-step it also waits for the node chain's answers (tps_sim_bridge.sil.lockstep), and after
    a wait paces on from there (no catching up: a burst of frames would overrun best-effort
    readers). ROS callbacks run in the pacing waits and every 20 ms."""
    plant, rtf = node.plant, node.p['real_time_factor']
    ls = plant.vehicles[0].lockstep      # every vehicle has one, or none does
    ports = ', '.join(f'{v.name} {v.link.tcp_port}' for v in plant.vehicles)
    print(f'{NODE_NAME}: MAVLink TCP {node.p["mavlink.tcp_host"]}:{plant.vehicles[0].link.tcp_port} '
          + (f'(vehicles: {ports}) ' if len(plant.vehicles) > 1 else '')
          + f'backend={node.p["backend"]}/{node.p["system"]} bodies={plant.mocap.bodies} '
          f'physics={node.p["physics_rate_hz"]} Hz rtf={rtf}'
          + (f' lock-step delay {ls.cfg.delay_s} s' if ls else ''), flush=True)
    wall0, sim0 = time.monotonic(), plant.t
    pace_wall, pace_sim = wall0, sim0     # the pacing origin (moved on after lock-step waits)
    next_spin = wall0
    try:
        while signals.count == 0:
            if plant.t + plant.dt > plant.lock_limit() + 1e-9:
                _wait_for_chain(node, executor, signals)
                pace_wall, pace_sim = time.monotonic(), plant.t    # pace on from here
                continue
            samples, truths = plant.step()
            node.publish(samples, truths)
            now = time.monotonic()
            if rtf > 0.0:                 # the pace ceiling, with or without lock-step
                ahead = (plant.t - pace_sim) / rtf - (now - pace_wall)
                if ahead > 0.002:
                    _sleep_spinning(executor, ahead)
                    now = time.monotonic()
            if now >= next_spin:
                executor.spin_once(timeout_sec=0.0)
                next_spin = now + 0.02
    finally:
        for v in plant.vehicles:
            v.link.close()
    achieved = (plant.t - sim0) / max(time.monotonic() - wall0, 1e-9)
    lat = sorted(x for v in plant.vehicles for x in v.chain_latency_s)
    if lat:
        print(f'{NODE_NAME}: setpoint latency (sample out -> setpoint in, wall): '
              f'median {1e3 * lat[len(lat) // 2]:.2f} ms, p99 {1e3 * lat[int(0.99 * (len(lat) - 1))]:.2f} ms, '
              f'max {1e3 * lat[-1]:.2f} ms, n {len(lat)}', flush=True)
    print(f'{NODE_NAME}: stopped at sim t={plant.t:.3f} s, achieved real-time factor {achieved:.3f}'
          + (''.join(f', lock-step{" " + v.name if len(plant.vehicles) > 1 else ""} {v.lockstep.counts}'
                     for v in plant.vehicles if v.lockstep))
          + ''.join(f', joint input {v.name} {v.joint_counts}' for v in plant.vehicles if v.manipulator is not None),
          flush=True)
    return EXIT_OK


def _sleep_spinning(executor, seconds: float) -> None:
    """Sleep, handing the time to ROS callbacks (the EventsExecutor handles one per spin)."""
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0.0005:
        executor.spin_once(timeout_sec=left)


def _wait_for_chain(node, executor, signals) -> None:
    """Lock-step: the chain has not answered the oldest expected frame; read the link until
    it does, or give up after lock_step.timeout_s (counted, logged)."""
    plant = node.plant
    deadline = time.monotonic() + plant.vehicles[0].lockstep.cfg.timeout_s
    next_spin = time.monotonic() + 0.02
    while plant.t + plant.dt > plant.lock_limit() + 1e-9 and signals.count == 0:
        now = time.monotonic()
        if now >= deadline:
            for v in plant.vehicles:     # the ones holding the plant back
                ls = v.lockstep
                if plant.t + plant.dt <= ls.limit() + 1e-9:
                    continue
                waited = ls.pending[0] if ls.pending else math.nan
                ls.give_up()
                node.get_logger().warning(
                    f'lock-step{" " + v.name if len(plant.vehicles) > 1 else ""}: no answer for the frame of {waited:.3f} s within {ls.cfg.timeout_s} s '
                    f'(wall), at sim t={plant.t:.3f} s (last setpoint for {ls.last_setpoint:.3f} s, '
                    f'last navigation {ls.last_navigation:.3f} s); free-running until the chain '
                    f'answers again ({ls.counts["timeouts"]} timeouts)')
            return
        if node.p['torque_topic_format']:
            # the answers come over DDS too (the torque input): hand the wait to the executor,
            # which handles one callback per spin -- ten stands answer ten per frame
            executor.spin_once(timeout_sec=min(0.002, max(0.0, deadline - now)))
            plant.receive(plant.t)
            continue
        if node.joint_inputs:
            # a manipulator's frame is answered over MAVLink and DDS (its joint torque): both
            executor.spin_once(timeout_sec=min(0.0005, max(0.0, deadline - now)))
            wait_any([v.link for v in plant.vehicles], min(0.0005, max(0.0, deadline - time.monotonic())))
            plant.receive(plant.t)
            continue
        wait_any([v.link for v in plant.vehicles], min(deadline, next_spin) - now)
        plant.receive(plant.t)
        if time.monotonic() >= next_spin:
            executor.spin_once(timeout_sec=0.0)
            next_spin = time.monotonic() + 0.02


def main(args: Optional[List[str]] = None) -> int:
    """Console script ``sil_plant``; accepts the usual ``--ros-args ...``."""
    SilPlantNode, _ = make_node_class()

    def make():
        try:
            return SilPlantNode()
        except OSError as e:
            raise ConfigError('mavlink.tcp_port', f'cannot listen: {e}') from None

    return run_node(NODE_NAME, make, args, _run)


if __name__ == '__main__':
    sys.exit(main())
