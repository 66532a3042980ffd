"""ArduPilot SITL JSON physics interface over real UDP on loopback: a client that does what
ArduPilot's SIM_JSON does (servo packets out, JSON lines back, parsed the way SIM_JSON
parses them), lock-step at 1200 Hz; the quad-X motor model and mixer signs; the frame
counting rules (resend, restart, lost frames); bad packets."""
import math
import re
import signal
import socket
import struct
import subprocess
import threading

import numpy as np
import pytest

from support.plant_helpers import G, M, PRM
from support.ros_helpers import console_script
from tps_sim_bridge.plant.backends import make_backend
from tps_sim_bridge.plant.quadrotor import QuadrotorState
from tps_sim_bridge.sil.sitl_json import (DEFAULT_PORT, QuadXParams, SitlJsonPhysics, SitlJsonServer, mix,
                                      motor_thrusts, pack_servo_packet, parse_servo_packet)

RATE = 1200
A = np.array(((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)))  # ENU <-> NED
B = np.diag((1.0, -1.0, -1.0))  # FLU <-> FRD


# -- what SIM_JSON does with the answer (libraries/SITL/SIM_JSON.cpp, recv_fdm/parse_sensors)
_NUM = r"([-+0-9.eEinfINFaA]+)"
_VEC = {3: re.compile(r"\[\s*" + r"\s*,\s*".join([_NUM] * 3)), 4: re.compile(r"\[\s*" + r"\s*,\s*".join([_NUM] * 4))}
KEYS = (("", "timestamp", 1), ("imu", "gyro", 3), ("imu", "accel_body", 3), ("", "position", 3),
        ("", "quaternion", 4), ("", "velocity", 3))


def sim_json_parse(buffer: bytes) -> dict:
    """'\\n' -> NUL, the text between the last two NULs, then for each key: strstr the
    section, skip it and one character, strstr the key, skip it and two characters ('":'),
    and read the value there (atof, or sscanf "[%f, %f, %f]" which needs the '[' at once)."""
    text = buffer.replace(b"\n", b"\0")
    p2 = text.rfind(b"\0")
    p1 = text.rfind(b"\0", 0, p2)
    assert p2 > 0 and p1 >= 0, "no complete line"
    line = text[p1 + 1:p2].decode("ascii")
    out = {}
    for section, key, n in KEYS:
        i = line.find(section)
        assert i >= 0, section
        i = line.find(key, i + len(section) + 1)
        assert i >= 0, key
        i += len(key) + 2
        if n == 1:
            out[key] = float(re.match(r"\s*" + _NUM, line[i:]).group(1))
        else:
            match = _VEC[n].match(line[i:])
            assert match, f"sscanf would fail on {key}: {line[i:i + 30]!r}"
            out[key] = np.array([float(x) for x in match.groups()])
    return out


def rot_of_wxyz(q) -> np.ndarray:
    w, x, y, z = q
    return np.array(((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
                     (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
                     (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))))


class SitlClient:
    """SIM_JSON's side: send the servo packet, wait for the answer, re-send after 1 s."""

    def __init__(self, address):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(1.0)
        self.address = address

    def exchange(self, frame_count: int, pwm, rate: int = RATE) -> bytes:
        packet = pack_servo_packet(rate, frame_count, pwm)
        for _ in range(5):
            self.sock.sendto(packet, self.address)
            try:
                return self.sock.recv(65000)
            except socket.timeout:
                continue  # SIM_JSON re-sends the same frame
        raise AssertionError("no answer from the physics")

    def close(self):
        self.sock.close()


@pytest.fixture
def server_of():
    started = []

    def start(physics):
        server = SitlJsonServer(physics, "127.0.0.1", 0)
        thread = threading.Thread(target=server.serve, daemon=True)
        thread.start()
        started.append((server, thread))
        return server

    yield start
    for server, thread in started:
        server.stop()
        thread.join(2.0)
        server.close()


def pwm_schedule(k: int) -> list:
    """0.1 s idling on the ground (1300 us), climbing at 1700 us until 1 s, then small
    roll/pitch/yaw differentials (ArduCopter motor order)."""
    base = 1300 if k < RATE // 10 else 1700 if k < RATE else 1640
    d = 0 if k < RATE else int(round(6 * math.sin(2 * math.pi * k / 600)))
    motors = [base + d, base - d, base + 2 * d // 3, base - d // 2]
    return motors + [1500] * 12


@pytest.mark.parametrize("engine", ["model", "mujoco"])
def test_lock_step_at_1200_hz_matches_the_plants_own_integration(server_of, engine):
    physics = SitlJsonPhysics(lambda: make_backend(engine, "slung_load", params=PRM))
    server = server_of(physics)
    client = SitlClient(server.address)
    reference = make_backend(engine, "slung_load", params=PRM)
    prm = QuadXParams()
    worst = 0.0
    try:
        for k in range(2 * RATE):
            pwm = pwm_schedule(k)
            got = sim_json_parse(client.exchange(k, pwm))
            T, tau = mix(motor_thrusts(pwm, prm), prm)
            v0 = reference.vehicle().v
            reference.step(1.0 / RATE, T, tau)
            s = reference.vehicle()
            assert got["timestamp"] == pytest.approx((k + 1) / RATE, abs=1e-12)
            R = A @ rot_of_wxyz(got["quaternion"]) @ B
            errors = (A @ got["position"] - s.p, A @ got["velocity"] - s.v, B @ got["gyro"] - s.omega, R - s.R)
            worst = max(worst, *(float(np.abs(e).max()) for e in errors))
            if 100 <= k < RATE // 10:  # resting on the ground: the IMU reads its push, -g on FRD z
                tol = 1e-9 if engine == "model" else 1e-2  # MuJoCo: a soft contact, settling
                assert np.allclose(got["accel_body"], (0, 0, -G), atol=tol)
                assert np.allclose(got["position"], 0, atol=1e-3)
            if k == RATE // 2:  # climbing, level: specific force is the climb acceleration + g, up
                a_up = (s.v[2] - v0[2]) * RATE + G
                assert got["accel_body"][2] == pytest.approx(-a_up, rel=1e-9) and -got["accel_body"][2] > G
        assert worst < 1e-9, worst
        assert physics.frames == 2 * RATE and physics.duplicates == physics.lost_frames == physics.resets == 0
        assert reference.vehicle().p[2] > 0.5  # it flew
    finally:
        client.close()


def test_repeated_frame_is_answered_again_restart_resets_and_jumps_are_counted(server_of):
    physics = SitlJsonPhysics(lambda: make_backend("model", "quadrotor", params=PRM))
    server = server_of(physics)
    client = SitlClient(server.address)
    try:
        pwm = [1800] * 4 + [1000] * 12
        first = client.exchange(0, pwm)
        second = client.exchange(1, pwm)
        again = client.exchange(1, pwm)  # SIM_JSON re-sending the same frame
        assert again == second and physics.frames == 2 and physics.duplicates == 1
        assert sim_json_parse(second)["timestamp"] == pytest.approx(2 / RATE)
        jumped = sim_json_parse(client.exchange(5, pwm))
        assert physics.lost_frames == 3 and jumped["timestamp"] == pytest.approx(3 / RATE)
        restarted = client.exchange(0, pwm)  # SITL restarted: counting from 0 again
        assert physics.resets == 1 and restarted == first
    finally:
        client.close()


def test_bad_packets_get_no_answer_and_are_counted(server_of):
    physics = SitlJsonPhysics(lambda: make_backend("model", "quadrotor", params=PRM))
    for data, words in ((b"\x01", "too short"), (struct.pack("<HHI16H", 1234, 1200, 0, *[1000] * 16), "magic 1234"),
                        (struct.pack("<HHI15H", 18458, 1200, 0, *[1000] * 15), "must be 40 bytes"),
                        (struct.pack("<HHI16H", 18458, 0, 0, *[1000] * 16), "frame_rate is 0")):
        assert physics.handle(data) is None and words in physics.last_error
    assert physics.bad_packets == 4 and physics.frames == 0
    server = server_of(physics)
    client = SitlClient(server.address)
    try:  # the 32-channel packet of SERVO_32_ENABLE = 1 (magic 29569) is served as well
        reply = client.exchange(0, [1500] * 32)
        assert sim_json_parse(reply)["timestamp"] == pytest.approx(1 / RATE)
    finally:
        client.close()


def test_packet_layout_is_little_endian_as_sitl_sends_it():
    raw = struct.pack("<HHI16H", 18458, 400, 7, *range(1000, 1016))
    pkt = parse_servo_packet(raw)
    assert (pkt.frame_rate, pkt.frame_count, pkt.pwm) == (400, 7, tuple(range(1000, 1016)))
    assert len(raw) == 40 and pack_servo_packet(400, 7, range(1000, 1016)) == raw
    assert len(pack_servo_packet(400, 7, [1000] * 32)) == 72
    assert DEFAULT_PORT == 9002


def test_motor_curve_and_quad_x_mixer_signs():
    prm = QuadXParams()
    f = motor_thrusts([1500] * 4, prm)
    assert np.allclose(f, prm.motor_thrust_max * (0.35 * 0.5 + 0.65 * 0.25))
    assert np.allclose(motor_thrusts([900, 2100, 1000, 2000], prm), (0, prm.motor_thrust_max, 0, prm.motor_thrust_max))
    T, tau = mix(np.full(4, 3.0), prm)
    assert T == 12.0 and np.allclose(tau, 0, atol=1e-15)
    d = prm.arm_length / math.sqrt(2)
    # left motors (2 back-left, 3 front-left) up: the left side rises, +roll about x forward
    _, tau = mix(np.array((0.0, 1.0, 1.0, 0.0)), prm)
    assert tau[0] == pytest.approx(2 * d) and tau[1] == pytest.approx(0, abs=1e-15)
    # front motors (1, 3) up: nose up, which is a negative rotation about y left
    _, tau = mix(np.array((1.0, 0.0, 1.0, 0.0)), prm)
    assert tau[1] == pytest.approx(-2 * d) and tau[0] == pytest.approx(0, abs=1e-15)
    # CCW propellers (1, 2) up: their drag yaws the body clockwise seen from above, -z up
    _, tau = mix(np.array((1.0, 1.0, 0.0, 0.0)), prm)
    assert tau[2] == pytest.approx(-2 * prm.yaw_coefficient) and np.allclose(tau[:2], 0, atol=1e-15)


def test_hover_pwm_holds_the_vehicle():
    """The pwm whose thrust curve gives M g / 4 per motor keeps a level vehicle in the air."""
    prm = QuadXParams()
    e, share = prm.thrust_expo, M * G / 4 / prm.motor_thrust_max
    u = (-(1 - e) + math.sqrt((1 - e) ** 2 + 4 * e * share)) / (2 * e)
    physics = SitlJsonPhysics(lambda: make_backend("model", "quadrotor", params=PRM,
                                                   state=QuadrotorState(p=np.array((0.0, 0.0, 2.0)))))
    pwm = [1000 + 1000 * u] * 4 + [1000] * 12
    for _ in range(RATE):
        physics.step(1.0 / RATE, pwm)
    s = physics.backend.vehicle()
    assert abs(s.p[2] - 2.0) < 1e-9 and np.allclose(s.omega, 0, atol=1e-12)


def test_console_script_serves_sitl_and_reports_on_sigint():
    proc = subprocess.Popen([str(console_script("sitl_json_physics")), "--system", "slung_load", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline()
        match = re.search(r"model/slung_load on udp 127\.0\.0\.1:(\d+)", banner)
        assert match, banner
        client = SitlClient(("127.0.0.1", int(match.group(1))))
        try:
            for k in range(3):
                got = sim_json_parse(client.exchange(k, [1000] * 16))
            assert got["timestamp"] == pytest.approx(3 / RATE)
        finally:
            client.close()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 0 and "frames=3 duplicates=0" in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
