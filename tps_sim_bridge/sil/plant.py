"""The SIL world without ROS: physics (tps_sim_bridge.plant.world) + one emulated autopilot
per vehicle (``SilVehicle``) + simulated mocap of every body.

``SilPlant.step()`` advances one fixed physics step (ZOH inputs). Every
physics_rate/autopilot_rate steps -- fixed sim-time instants, so the loop is deterministic
given the MAVLink input it is fed -- each vehicle reads its own MAVLink link, runs its
Copter state machine and inner loops, and sends acks and telemetry; then every vehicle's
inputs go through its realism chain into the world, which steps all of them together.
A plant of one vehicle (``SilPlant.single``) is the N = 1 case of the same loop, and
answers for that vehicle (``plant.copter`` is ``plant.vehicles[0].copter``). Mocap frames are captured at
their rate from the backend's body poses. The node (tps_sim_bridge.nodes.sil_plant) only publishes
what this returns and paces it against the wall clock -- or, with a ``lockstep``
(tps_sim_bridge.sil.lockstep), waits while :meth:`SilPlant.lock_limit` says the chain has not
answered: setpoints are then held until their frame's capture time + the stated delay.
``chain_latency_s`` holds, per setpoint whose time_boot_ms names a vehicle sample, the wall
time from handing that sample out (the node publishes it at once) to the setpoint's
arrival: the mocap -> MAVLink latency of the whole node chain, measured where it ends.
A manipulator vehicle (kind ``manipulator``) has two more plant inputs, which ArduPilot does
not have: the joint torque (:meth:`SilVehicle.joint_torque`, world N m, stamped with the
frame it answers; zero once older than ``joint_timeout_s``) and its end mass
(:meth:`SilVehicle.load_mass`, a grasp or a release, applied at once). Under lock-step a
frame of such a vehicle then waits for both answers while the joint torques flow: its
setpoint and its joint torque, each applied at capture + delay.
World ENU, body FLU, SI.
"""
from __future__ import annotations

from dataclasses import dataclass

import heapq
import math
import time
from collections import deque

import numpy as np

from tps_sim_bridge.autopilot.copter import (MAV_CMD_REQUEST_MESSAGE, MAV_CMD_SET_MESSAGE_INTERVAL,
                                             MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, Copter, VehicleTruth)
from tps_sim_bridge.autopilot.inner_loops import AttitudeRateController, ThrustMap, angle_boost
from tps_sim_bridge.autopilot.telemetry import MSG_IDS, Telemetry
from tps_sim_bridge.sil.lockstep import LockStep, ms_tag
from tps_sim_bridge.sil.simulated_mocap import SimulatedMocap

# setpoints whose time_boot_ms the bridge fills with the capture stamp they were computed from
TAGGED_SETPOINTS = ("SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED")
_ZERO3 = np.zeros(3)


def _prune(tags: dict, t: float, keep_s: float = 1.0) -> None:
    """Drop the ms-tag entries older than keep_s (frames no answer will name any more)."""
    if len(tags) > 400:
        for k in [k for k, t0 in tags.items() if t0 < t - keep_s]:
            del tags[k]


@dataclass(frozen=True)
class BatteryModel:
    """Constant voltage; current proportional to thrust (hover_current_a at m g)."""

    voltage_v: float = 16.0
    capacity_mah: float = 5000.0
    hover_current_a: float = 15.0


@dataclass
class TruthSample:
    """Ground truth of one body at a mocap capture instant (world ENU / body FLU)."""

    t: float
    body: str
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray | None
    omega: np.ndarray | None


class SilVehicle:
    """One vehicle's autopilot side: the emulated Copter, its inner loops and thrust map, its
    telemetry and MAVLink link, its lock-step; ``backend``: its slot of the world (through
    its realism chain), whose ``step`` stages the inputs for the world's step."""

    def __init__(self, backend, copter: Copter, inner: AttitudeRateController, thrust_map: ThrustMap,
                 telemetry: Telemetry | None = None, link=None, weight_n: float = 14.15,
                 battery: BatteryModel | None = None, lockstep: LockStep | None = None,
                 wall_clock=time.monotonic, bodies=None, slot=None):
        self.backend, self.copter, self.inner, self.thrust_map = backend, copter, inner, thrust_map
        # the world slot itself (the backend may be its realism chain): the manipulator's inputs
        self.slot = slot if slot is not None else getattr(backend, "backend", backend)
        self.manipulator = getattr(self.slot, "manipulator", None)   # its end-mass body, or None
        self.telemetry, self.link = telemetry or Telemetry(), link
        self.name = backend.vehicle_name
        self.bodies = tuple(bodies) if bodies is not None else (self.name,)
        self.weight_n = weight_n
        self.battery = battery or BatteryModel()
        self.consumed_mah = 0.0
        self.thrust = 0.0
        self.torque = np.zeros(3)
        self.demand = None
        self.lockstep = lockstep
        self._held: list = []      # (apply at, seq, apply(t)) of answers the lock-step holds
        self._partial: dict = {}   # capture stamp -> bodies delivered so far (lock-step)
        self.wall_clock = wall_clock
        self._out_wall: dict = {}  # ms tag of a vehicle sample -> wall time it was handed out
        self.chain_latency_s: deque = deque(maxlen=100_000)   # sample out -> its setpoint in
        self._seq = 0
        self.torque_timeout_s = 0.2
        self._external = None            # (stamp s, torque) from the plant's torque input
        self.joint_timeout_s = 0.1
        self._joint = None               # (stamp s, torque world) from the joint-torque input
        self._joint_seen = -math.inf     # sim time the last joint torque arrived
        self._joint_tags: dict = {}      # ms tag -> sim t: frames whose joint torque came first
        self._waiting: dict = {}         # ms tag -> sim t: setpoints whose frame waits for its joint torque
        self.joint_counts = {"torques": 0, "waited": 0, "mass_changes": 0}

    # -- the manipulator's plant inputs -------------------------------------------------------
    def joint_torque(self, stamp_s: float, torque, t: float) -> None:
        """The joint torque on the manipulator (N m, world) computed from the mocap frame of
        ``stamp_s``: applied while younger than joint_timeout_s, then zero (the joint goes
        limp). Under lock-step it is held until capture + delay; while the joint torques flow,
        a frame is answered when its setpoint and its joint torque have both come."""
        if self.manipulator is None:
            raise ValueError(f"{self.name} has no manipulator (kind 'manipulator'): no joint torque input")
        tau = np.asarray(torque, dtype=float)
        if tau.shape != (3,) or not np.all(np.isfinite(tau)) or not math.isfinite(stamp_s):
            raise ValueError(f"joint torque {torque!r} at {stamp_s!r}: three finite numbers and a finite stamp")
        self.joint_counts["torques"] += 1
        self._joint_seen = t
        ms = ms_tag(stamp_s)

        def apply(_t, e=(float(stamp_s), tau)):
            self._joint = e
        ls = self.lockstep
        if ls is None:
            apply(t)
            return
        due = ls.due(ms)
        if due is not None and due > t + 1e-9:
            heapq.heappush(self._held, (due, self._seq, apply))
            self._seq += 1
        else:
            apply(t)
        if self._waiting.pop(ms, None) is not None:
            ls.setpoint(ms, t)           # its setpoint came first: the frame is answered now
        else:
            self._joint_tags[ms] = t
            _prune(self._joint_tags, t)

    def load_mass(self, mass: float) -> None:
        """The manipulator's end mass (kg), now: a grasp (heavier) or a release (lighter)."""
        if self.manipulator is None:
            raise ValueError(f"{self.name} has no manipulator (kind 'manipulator'): no end mass to change")
        m = float(mass)
        if not (math.isfinite(m) and m > 0.0):
            raise ValueError(f"end mass {mass!r}: a positive number of kg")
        self.slot.set_load_mass(m)
        self.joint_counts["mass_changes"] += 1

    def _joint_streaming(self, t: float) -> bool:
        return self.manipulator is not None and t - self._joint_seen <= self.joint_timeout_s

    def external_torque(self, stamp_s: float, torque, t: float) -> None:
        """A body torque (N m, FLU) for this vehicle on the plant's torque input, computed from
        the mocap frame of ``stamp_s``: it replaces the inner loops' torque while younger than
        torque_timeout_s (ArduPilot has no torque interface: this is the plant's own input, for
        stands and torque laws). Under lock-step it is the chain's answer to that frame and is
        applied at capture + delay, like a MAVLink setpoint."""
        tau = np.asarray(torque, dtype=float)
        if tau.shape != (3,) or not np.all(np.isfinite(tau)) or not math.isfinite(stamp_s):
            raise ValueError(f"external torque {torque!r} at {stamp_s!r}: three finite numbers and a finite stamp")
        self._answered(ms_tag(stamp_s), t, lambda _t, e=(float(stamp_s), tau): setattr(self, "_external", e))

    def _answered(self, ms: int, t: float, apply, with_joint: bool = False) -> None:
        """The chain's answer to the frame tagged ``ms`` (a setpoint's time_boot_ms, a torque's
        stamp): its latency is measured, and under lock-step ``apply(t)`` waits in the one queue
        until capture + delay; otherwise it runs now. ``with_joint`` (a setpoint): while the
        manipulator's joint torques flow, the frame is answered once its joint torque came too."""
        out = self._out_wall.pop(ms, None)
        if out is not None:
            self.chain_latency_s.append(self.wall_clock() - out)
        if (with_joint and self.lockstep is not None and self._joint_tags.pop(ms, None) is None
                and self._joint_streaming(t)):
            due = self.lockstep.due(ms)
            if due is not None:          # the frame waits for its joint torque (joint_torque resolves it)
                self._waiting[ms] = t
                _prune(self._waiting, t)
                self.joint_counts["waited"] += 1
                if due > t + 1e-9:
                    heapq.heappush(self._held, (due, self._seq, apply))
                    self._seq += 1
                else:
                    apply(t)
                return
        if self.lockstep is not None:
            due = self.lockstep.setpoint(ms, t)
            if due is not None and due > t + 1e-9:
                heapq.heappush(self._held, (due, self._seq, apply))
                self._seq += 1
                return
        apply(t)

    def truth(self) -> VehicleTruth:
        s = self.backend.vehicle()
        return VehicleTruth(s.p, s.v, s.R, s.omega, bool(self.backend.on_ground))

    def battery_state(self) -> tuple[float, float, float, float]:
        """(voltage V, current A, consumed mAh, remaining %) for SYS_STATUS/BATTERY_STATUS:
        the realism chain's sagging pack when the backend has one, else the constant model."""
        pack = getattr(self.backend, "battery", None)
        if pack is not None:
            used = (pack.params.soc0 - pack.soc) * pack.params.capacity_ah * 1000.0
            return pack.voltage, pack.current, used, 100.0 * pack.soc
        b = self.battery
        current = b.hover_current_a * self.thrust / self.weight_n
        remaining = max(0.0, 100.0 * (1.0 - self.consumed_mah / b.capacity_mah))
        return b.voltage_v, current, self.consumed_mah, remaining

    def receive(self, t: float) -> None:
        """Read the link at sim time t: setpoints the lock-step holds go to their queue,
        the rest to the autopilot now."""
        if self.link is None:
            return
        cop, ls = self.copter, self.lockstep
        for msg in self.link.poll():
            kind = msg.get_type()
            if kind == "REQUEST_DATA_STREAM":
                if msg.target_system in (0, cop.cfg.sysid):
                    self.telemetry.request_data_stream(msg.req_stream_id, msg.req_message_rate,
                                                       bool(msg.start_stop))
                continue
            if kind in TAGGED_SETPOINTS:
                self._answered(msg.time_boot_ms, t, lambda t_, m=msg: cop.handle(m, t_), with_joint=True)
                continue
            if ls is not None:
                if kind == "VISION_POSITION_ESTIMATE":
                    ls.navigation(msg.usec)
                elif kind == "ODOMETRY":
                    ls.navigation(msg.time_usec)
            cop.handle(msg, t)

    def lock_limit(self) -> float:
        """The sim time the plant may step to before the chain answers (inf: free)."""
        return math.inf if self.lockstep is None else self.lockstep.limit()

    def autopilot_tick(self, t: float, dt_ap: float) -> None:
        cop = self.copter
        self.receive(t)
        while self._held and self._held[0][0] <= t + 1e-9:
            heapq.heappop(self._held)[2](t)
        d = self.demand = cop.update(t, dt_ap, self.truth())
        est = cop.estimate
        if d.kind in ("off", "idle"):
            self.inner.reset()
            self.thrust, self.torque = 0.0, np.zeros(3)
        else:
            throttle = d.throttle
            if d.boost_cos_target is not None:
                throttle = angle_boost(throttle, float(est.R[2, 2]), d.boost_cos_target)
            throttle = min(max(throttle, 0.0), 1.0)
            self.thrust = self.thrust_map.force(throttle, float(cop.params["MOT_THST_EXPO"]))
            self.torque = self.inner.update(dt_ap, est.R, est.omega, R_d=d.R_d, omega_d=d.omega_d,
                                            integrate=not est.on_ground)
        if self._external is not None and t - self._external[0] <= self.torque_timeout_s:
            self.torque = self._external[1]
        if self.manipulator is not None:   # the joint torque while fresh, else a limp joint
            fresh = self._joint is not None and t - self._joint[0] <= self.joint_timeout_s
            self.slot.set_joint_torque(self._joint[1] if fresh else _ZERO3)
        self._send_outbox(t)
        for name in self.telemetry.due(t):
            self._send(*Telemetry.build(name, t, cop, self.battery_state()))

    def _send_outbox(self, t: float) -> None:
        box, self.copter.outbox = self.copter.outbox, []
        for name, fields in box:
            if name == "_STREAM":
                cmd, p = fields["command"], fields["params"]
                if cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
                    ok = self.telemetry.set_message_interval(int(p[0]), float(p[1]))
                    self._send("COMMAND_ACK", {"command": cmd, "result": MAV_RESULT_ACCEPTED if ok else MAV_RESULT_DENIED})
                elif cmd == MAV_CMD_REQUEST_MESSAGE:
                    names = [n for n, i in MSG_IDS.items() if i == int(p[0])]
                    self._send("COMMAND_ACK", {"command": cmd, "result": MAV_RESULT_ACCEPTED if names else MAV_RESULT_DENIED})
                    if names:
                        self._send(*Telemetry.build(names[0], t, self.copter, self.battery_state()))
                continue
            if not name.startswith("_"):
                self._send(name, fields)

    def _send(self, name: str, fields: dict) -> None:
        if self.link is not None:
            self.link.send(name, fields)

    def samples_out(self, samples, wall: float) -> None:
        """Mocap samples handed out now: the vehicle's own start its latency clock; under
        lock-step, frames that went out whole (every body of the vehicle's one capture, which
        may be delivered over a few steps) are the ones its controller answers. A frame
        missing a body (a dropout) is expected never."""
        for s in samples:
            if s.body == self.name:
                self._out_wall[ms_tag(s.stamp)] = wall
                if self.lockstep is not None:
                    self.lockstep.sample_out(s.stamp)
        if len(self._out_wall) > 400:        # answered ones are popped; drop the unanswered
            for k in list(self._out_wall)[:200]:
                del self._out_wall[k]
        if self.lockstep is None:
            return
        n = len(self.bodies)
        for s in samples:
            if s.body not in self.bodies:
                continue
            got = self._partial.setdefault(s.stamp, set())
            got.add(s.body)
            if len(got) == n:
                del self._partial[s.stamp]
                self.lockstep.published(s.stamp)
        if samples:
            for stamp in [st for st in self._partial if st < samples[-1].stamp - 1.0]:
                del self._partial[stamp]


class SilPlant:
    """The world and its vehicles, stepped at physics_rate_hz; autopilots at autopilot_rate_hz."""

    def __init__(self, world, vehicles: list[SilVehicle], mocap: SimulatedMocap,
                 physics_rate_hz: int = 1200, autopilot_rate_hz: int = 400, wall_clock=time.monotonic):
        if physics_rate_hz % autopilot_rate_hz:
            raise ValueError(f"autopilot_rate_hz {autopilot_rate_hz} must divide physics_rate_hz {physics_rate_hz}")
        if [v.name for v in vehicles] != list(world.vehicle_names):
            raise ValueError(f"one SilVehicle per world vehicle, in order: {world.vehicle_names}")
        self.world, self.vehicles, self.mocap = world, list(vehicles), mocap
        self.dt = 1.0 / physics_rate_hz
        self.every = physics_rate_hz // autopilot_rate_hz
        self.dt_ap = self.every * self.dt
        self.n = 0
        self.t0 = world.t
        self.wall_clock = wall_clock
        self._by_body = {v.name: v for v in self.vehicles}

    @classmethod
    def single(cls, backend, copter: Copter, inner: AttitudeRateController, thrust_map: ThrustMap,
               mocap: SimulatedMocap, telemetry: Telemetry | None = None, link=None,
               physics_rate_hz: int = 1200, autopilot_rate_hz: int = 400, weight_n: float = 14.15,
               battery: BatteryModel | None = None, lockstep: LockStep | None = None,
               realism=None, wall_clock=time.monotonic) -> "SilPlant":
        """A plant of one vehicle on a single-vehicle backend (realism: RealismParams or None)."""
        from tps_sim_bridge.plant.world import World
        world = World([backend])
        return cls(world, [vehicle_of(world, 0, copter, inner, thrust_map, telemetry, link, weight_n, battery,
                                      lockstep, realism, wall_clock)],
                   mocap, physics_rate_hz, autopilot_rate_hz, wall_clock)

    def __getattr__(self, name):
        """A plant of one vehicle answers for it (``plant.copter``, ``plant.link``, ...)."""
        vehicles = self.__dict__.get("vehicles")
        if vehicles is not None and len(vehicles) == 1 and not name.startswith("__"):
            return getattr(vehicles[0], name)
        raise AttributeError(name)

    @property
    def t(self) -> float:
        return self.t0 + self.n * self.dt   # exact multiples: no drift from summing dt

    def lock_limit(self) -> float:
        """The sim time the plant may step to before every vehicle's chain answers."""
        return min((v.lock_limit() for v in self.vehicles), default=math.inf)

    def receive(self, t: float) -> None:
        for v in self.vehicles:
            v.receive(t)

    def step(self) -> tuple[list, list[TruthSample]]:
        """One physics step; returns (mocap samples now due, ground-truth samples captured)."""
        if self.n % self.every == 0:
            t = self.t
            for v in self.vehicles:
                v.autopilot_tick(t, self.dt_ap)
        for v in self.vehicles:                # through each realism chain, staged in the world
            v.backend.step(self.dt, v.thrust, v.torque)
        self.world.advance(self.dt)
        for v in self.vehicles:
            v.consumed_mah += v.battery_state()[1] * self.dt / 3.6
        self.n += 1
        t = self.t
        truths = []
        if t >= self.mocap.next_capture_time() - 0.5 * self.dt:
            poses = self.world.body_poses()
            self.mocap.capture(t, poses)
            for body, (p, R) in poses.items():
                v = self._by_body.get(body)
                s = v.backend.vehicle() if v is not None else None
                truths.append(TruthSample(t, body, p, R, s.v if s else None, s.omega if s else None))
        due = self.mocap.due(t)
        if due:
            wall = self.wall_clock()
            for v in self.vehicles:
                v.samples_out(due, wall)
        return due, truths


def vehicle_of(world, index: int, copter: Copter, inner: AttitudeRateController, thrust_map: ThrustMap,
               telemetry: Telemetry | None = None, link=None, weight_n: float = 14.15,
               battery: BatteryModel | None = None, lockstep: LockStep | None = None, realism=None,
               wall_clock=time.monotonic) -> SilVehicle:
    """The SilVehicle of world vehicle ``index``: its slot, through VehicleRealism(realism)
    when given; its bodies for lock-step are the slot's member's (vehicle + its load)."""
    slot = world.slots[index]
    backend = slot
    if realism is not None:
        from tps_sim_bridge.plant.realism import VehicleRealism
        backend = VehicleRealism(slot, realism)
    return SilVehicle(backend, copter, inner, thrust_map, telemetry, link, weight_n, battery, lockstep,
                      wall_clock, bodies=world.bodies_of(index), slot=slot)
