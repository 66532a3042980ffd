"""ArduPilot SITL JSON physics interface: the plant as the external physics of a real
ArduPilot SITL (``arducopter --model JSON``, ArduPilot libraries/SITL/SIM_JSON.cpp and
libraries/SITL/examples/JSON/readme.md).

Protocol (as the readme and SIM_JSON.cpp have it):

* SITL sends, by UDP to the physics on port 9002, a binary servo packet: little-endian
  uint16 magic = 18458, uint16 frame_rate (Hz), uint32 frame_count, uint16 pwm[16] (us);
  with SERVO_32_ENABLE = 1, magic 29569 and pwm[32]. The physics answers to the packet's
  source address.
* The answer is one JSON object on its own line, preceded and terminated by "\\n":
  timestamp (s, physics time), imu {gyro (rad/s, body FRD), accel_body (m/s^2, body FRD,
  specific force: at rest it reads (0, 0, -g))}, position (m, NED), velocity (m/s, NED),
  quaternion [q1, q2, q3, q4] = [w, x, y, z] of the body(FRD)-to-NED rotation (SIM_JSON
  builds its DCM with Quaternion::rotation_matrix). SIM_JSON's parser finds each key with
  strstr and reads the value right after '":' with sscanf("[%f, %f, %f]"): so no space
  after the colon (separators (",", ":")), arrays written "[a,b,c]".
* Lock-step: one physics step of 1/frame_rate per servo packet. frame_count increments per
  packet; a repeated frame_count is SIM_JSON re-sending after 1 s without an answer: the
  last answer is sent again without stepping; a smaller frame_count means SITL restarted:
  the physics is reset; a jump forward is counted as lost frames and the physics carries on
  with one step (as ArduPilot's example backends do).

Motors: ArduCopter's quad X (AP_MotorsMatrix.cpp, setup_quad_matrix, MOTOR_FRAME_TYPE_X):
motor 1 at 45 deg (front right) CCW, 2 at -135 deg (back left) CCW, 3 at -45 deg (front
left) CW, 4 at 135 deg (back right) CW; angles from the nose, clockwise seen from above;
outputs 1-4 = pwm[0..3] (SERVOn_FUNCTION 33..36). Each motor's thrust is
``motor_thrust_max * ((1 - expo) u + expo u^2)``, u = (pwm - pwm_min)/(pwm_max - pwm_min)
clipped to [0, 1]: the curve MOT_THST_EXPO linearises, so with the same expo ArduPilot's
thrust model is exact. A propeller's drag torque is yaw_coefficient * thrust, reacting on
the body against its spin (a CCW propeller yaws the body clockwise seen from above).
The mixer returns collective thrust (N, body z) and body torque (N m, FLU) for the backend.

ENU/FLU <-> NED/FRD only here, through ``frames_ned``. No rclpy.
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import socket
import struct
import sys
import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np

from tps_control.geometry import rot_to_quat

from tps_sim_bridge.mavlink.frames_ned import enu_to_ned, flu_to_frd, rot_enu_flu_to_ned_frd, to_wxyz
from tps_sim_bridge.plant.backends import PhysicsBackend, make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorPlantParams
from tps_sim_bridge.plant.realism import RealismParams, VehicleRealism

DEFAULT_PORT = 9002
MAGIC_16, MAGIC_32 = 18458, 29569
_SERVO = {MAGIC_16: struct.Struct("<HHI16H"), MAGIC_32: struct.Struct("<HHI32H")}
# (angle from the nose in degrees, clockwise seen from above; yaw factor: +1 CCW propeller)
QUAD_X = ((45.0, 1.0), (-135.0, 1.0), (-45.0, -1.0), (135.0, -1.0))
_E3 = np.array((0.0, 0.0, 1.0))


@dataclass(frozen=True)
class ServoPacket:
    frame_rate: int
    frame_count: int
    pwm: tuple


def parse_servo_packet(data: bytes) -> ServoPacket:
    """Decode a SITL servo packet (16 or 32 channels); ValueError naming what is wrong."""
    if len(data) < 2:
        raise ValueError(f"servo packet of {len(data)} bytes is too short for a magic")
    magic = struct.unpack_from("<H", data)[0]
    fmt = _SERVO.get(magic)
    if fmt is None:
        raise ValueError(f"servo packet magic {magic} is neither {MAGIC_16} (16 channels) nor {MAGIC_32} (32)")
    if len(data) != fmt.size:
        raise ValueError(f"servo packet with magic {magic} must be {fmt.size} bytes, got {len(data)}")
    fields = fmt.unpack(data)
    if fields[1] == 0:
        raise ValueError("servo packet frame_rate is 0")
    return ServoPacket(fields[1], fields[2], fields[3:])


def pack_servo_packet(frame_rate: int, frame_count: int, pwm) -> bytes:
    """A servo packet as SITL sends it: 16 channels, or 32 when len(pwm) == 32."""
    pwm = tuple(int(p) for p in pwm)
    magic = MAGIC_32 if len(pwm) == 32 else MAGIC_16
    if len(pwm) not in (16, 32):
        raise ValueError(f"a servo packet has 16 or 32 pwm values, got {len(pwm)}")
    return _SERVO[magic].pack(magic, frame_rate, frame_count, *pwm)


@dataclass(frozen=True)
class QuadXParams:
    """Motor model of the quad X. Defaults: an IRIS+-like frame (0.275 m arms, 550 mm motor
    to motor diagonal) whose four motors together give QuadrotorPlantParams().thrust_max."""

    pwm_min: float = 1000.0
    pwm_max: float = 2000.0
    motor_thrust_max: float = QuadrotorPlantParams().thrust_max / 4.0  # N per motor
    thrust_expo: float = 0.65  # MOT_THST_EXPO
    arm_length: float = 0.275  # m, centre of mass to each motor
    yaw_coefficient: float = 0.016  # m: propeller drag torque per newton of thrust

    def __post_init__(self):
        if not self.pwm_max > self.pwm_min:
            raise ValueError(f"pwm_max ({self.pwm_max}) must exceed pwm_min ({self.pwm_min})")
        for name in ("motor_thrust_max", "arm_length", "yaw_coefficient"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not -1.0 <= self.thrust_expo <= 1.0:
            raise ValueError(f"thrust_expo must be in [-1, 1], got {self.thrust_expo!r}")


def motor_thrusts(pwm, prm: QuadXParams) -> np.ndarray:
    """Thrust (N) of motors 1-4 from pwm[0..3] (us)."""
    u = np.clip((np.asarray(pwm[:4], dtype=float) - prm.pwm_min) / (prm.pwm_max - prm.pwm_min), 0.0, 1.0)
    return prm.motor_thrust_max * ((1.0 - prm.thrust_expo) * u + prm.thrust_expo * u * u)


def mix(thrusts: np.ndarray, prm: QuadXParams) -> tuple[float, np.ndarray]:
    """Collective thrust (N, +body z) and body torque (N m, FLU) of the four motor thrusts."""
    tau = np.zeros(3)
    for f, (angle, yaw_factor) in zip(thrusts, QUAD_X):
        a = math.radians(angle)
        x, y = prm.arm_length * math.cos(a), -prm.arm_length * math.sin(a)  # FLU: y is left
        tau += (y * f, -x * f, -yaw_factor * prm.yaw_coefficient * f)
    return float(np.sum(thrusts)), tau


def state_line(t: float, p, v, R, omega, specific_force_flu) -> bytes:
    """The JSON answer for world-ENU/body-FLU state; see the module docstring."""
    q = to_wxyz(rot_to_quat(rot_enu_flu_to_ned_frd(R)))
    msg = {
        "timestamp": float(t),
        "imu": {"gyro": flu_to_frd(omega).tolist(), "accel_body": flu_to_frd(specific_force_flu).tolist()},
        "position": enu_to_ned(p).tolist(),
        "velocity": enu_to_ned(v).tolist(),
        "quaternion": [float(c) for c in q],
    }
    return b"\n" + json.dumps(msg, separators=(",", ":")).encode("ascii") + b"\n"


class SitlJsonPhysics:
    """The lock-step protocol on top of a backend (no sockets): ``handle(packet) -> reply``.

    ``new_backend()`` builds the physics (called at start and on a SITL restart).
    ``realism``: optional realism chain between the motors and the backend.
    """

    def __init__(self, new_backend: Callable[[], PhysicsBackend], motors: QuadXParams | None = None,
                 realism: RealismParams | None = None):
        self.new_backend = new_backend
        self.motors = motors if motors is not None else QuadXParams()
        self.realism_params = realism
        self.frames = self.duplicates = self.lost_frames = self.resets = self.bad_packets = 0
        self.last_error = ""
        self._reset()

    def _reset(self) -> None:
        self.backend = self.new_backend()
        self.chain = VehicleRealism(self.backend, self.realism_params) if self.realism_params else None
        self.last_frame: int | None = None
        self.last_reply: bytes | None = None

    def handle(self, data: bytes) -> bytes | None:
        """One servo packet in, the answer out (None for a bad packet, counted and kept in
        ``last_error``)."""
        try:
            pkt = parse_servo_packet(data)
        except ValueError as exc:
            self.bad_packets += 1
            self.last_error = str(exc)
            return None
        if self.last_frame is not None:
            if pkt.frame_count == self.last_frame:
                self.duplicates += 1
                return self.last_reply
            if pkt.frame_count < self.last_frame:
                self.resets += 1
                self._reset()
            elif pkt.frame_count > self.last_frame + 1:
                self.lost_frames += pkt.frame_count - self.last_frame - 1
        self.last_frame = pkt.frame_count
        self.last_reply = self.step(1.0 / pkt.frame_rate, pkt.pwm)
        self.frames += 1
        return self.last_reply

    def step(self, dt: float, pwm) -> bytes:
        """One physics step with these servo outputs; the JSON answer for the new state."""
        thrust, torque = mix(motor_thrusts(pwm, self.motors), self.motors)
        v0 = self.backend.vehicle().v
        (self.chain or self.backend).step(dt, thrust, torque)
        s = self.backend.vehicle()
        g = getattr(getattr(self.backend, "params", None), "gravity", 9.81)
        specific_force = s.R.T @ ((s.v - v0) / dt + g * _E3)  # what an IMU measures, body FLU
        return state_line(self.backend.t, s.p, s.v, s.R, s.omega, specific_force)


class SitlJsonServer:
    """UDP endpoint of ``SitlJsonPhysics``: binds (host, port), answers each packet's sender."""

    def __init__(self, physics: SitlJsonPhysics, host: str = "127.0.0.1", port: int = DEFAULT_PORT):
        self.physics = physics
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.address = self.sock.getsockname()
        self._stop = threading.Event()

    def serve(self, timeout: float = 0.1) -> None:
        """Answer packets until ``stop()``."""
        self.sock.settimeout(timeout)
        while not self._stop.is_set():
            try:
                data, sender = self.sock.recvfrom(512)
            except socket.timeout:
                continue
            except OSError:
                if self._stop.is_set():
                    break
                raise
            reply = self.physics.handle(data)
            if reply is not None:
                self.sock.sendto(reply, sender)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self.stop()
        self.sock.close()


def main(argv=None) -> int:
    """Serve the plant's physics to an ArduPilot SITL started with ``--model JSON``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("model", "mujoco"), default="model")
    ap.add_argument("--system", choices=("quadrotor", "slung_load"), default="quadrotor")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT)
    args = ap.parse_args(argv)
    # SIGINT stops the server even when inherited ignored (a background job of a script)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    physics = SitlJsonPhysics(lambda: make_backend(args.engine, args.system))
    server = SitlJsonServer(physics, args.host, args.port)
    print(f"SITL JSON physics {args.engine}/{args.system} on udp {server.address[0]}:{server.address[1]}", flush=True)
    try:
        server.serve()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
        print(f"frames={physics.frames} duplicates={physics.duplicates} lost={physics.lost_frames} "
              f"resets={physics.resets} bad_packets={physics.bad_packets}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
