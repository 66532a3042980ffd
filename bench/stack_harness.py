"""One vehicle's node stack on loopback, driven at a mocap rate, for the shell benchmarks.

    driver (this process) --PoseStamped /mocap/uav1/pose--> mocap_ingest --/uav1/odom-->
    tps_controller (thrust_rates) --/uav1/setpoint/thrust_rates--> mavlink_bridge
    --SET_ATTITUDE_TARGET (UDP)--> driver, playing the autopilot with pymavlink

The poses follow the controller's own circle reference (a perfectly tracking vehicle) and are
stamped with their scheduled send time; the bridge puts a setpoint's stamp (ms) into the
SET_ATTITUDE_TARGET's time_boot_ms, so each message on the wire maps back to the pose it
was computed from: latency = its arrival - the pose's send time (this process's monotonic
clock; the driver sleeps in select() on the MAVLink socket, so an arrival is timed when it
happens). The autopilot answers with an armed GUIDED HEARTBEAT (2 Hz, once external nav
arrives), so the bridge's failsafe ladder forwards. CPU per process: utime + stime from
/proc/<pid>/stat over the window, % of one core.

``Stack(rate_hz, composed=..., tree=...)``: ``composed`` runs the three nodes in one
``tps_compose`` process; ``tree`` runs the nodes of another checkout (e.g. a worktree of an
older commit: ``git worktree add /tmp/base <rev>``) with its own config/, to compare in one
run. Nothing here asserts: the scripts print.
"""
from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
REPO = Path(__file__).resolve().parents[1]
from tps_sim_bridge.mavlink.dialect import COPTER_MODES, mavlink as M  # noqa: E402

# armed, with ArduCopter's base-mode flags (manual input, stabilize, custom mode)
ARMED_FLAGS = (M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
               | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
BIN = Path(sys.executable).parent
NODES = {"mocap_ingest": ("tps_sim_bridge.nodes.mocap_ingest", "config/mocap_ingest.yaml", None),
         "tps_controller": ("tps_control.node", "config/controller_quadrotor.yaml", "/uav1"),
         "mavlink_bridge": ("tps_sim_bridge.nodes.mavlink_bridge", "config/mavlink_bridge.yaml", "/uav1")}


def ros_environment() -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
        sys.exit("ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST for this benchmark")
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 200 + 1))
    env.setdefault("ROS_HOME", tempfile.mkdtemp(prefix="tps_bench_"))
    env.setdefault("HOME", env["ROS_HOME"])
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID",
                                            "ROS_HOME", "HOME")})
    return env


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def percentiles(x) -> tuple[float, float, float]:
    x = np.asarray(x, dtype=float)
    return float(np.median(x)), float(np.percentile(x, 99)), float(x.max())


class Stack:
    def __init__(self, rate_hz: float, composed: bool = False, tree: Path | None = None,
                 extra_env: dict | None = None):
        self.rate_hz, self.composed, self.tree = rate_hz, composed, Path(tree) if tree else None
        self.env = ros_environment()
        self.env.update(extra_env or {})
        self.port = free_udp_port()
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, object] = {}

    # -- processes -------------------------------------------------------------------------
    def _params(self, name: str) -> list:
        common = [f"rate_hz:={os.environ.get('BENCH_CTRL_RATE', self.rate_hz)}"] if name == "tps_controller" else []
        if name == "mavlink_bridge":
            common = [f"connection.url:=udpout:127.0.0.1:{self.port}", "extnav.message:=vision",
                      "thrust.max_thrust_n:=28.29"]
        return common

    def _argv(self, name: str) -> list:
        module, cfg, ns = NODES[name]
        root = self.tree or REPO
        if self.tree is None:
            exe = [str(BIN / name)]
        else:
            exe = [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(self.tree)!r}); "
                   f"from {module} import main; sys.exit(main())"]
        argv = [*exe, "--ros-args", "--params-file", str(root / cfg)]
        if ns:
            argv += ["-r", f"__ns:={ns}"]
        for p in self._params(name):
            argv += ["-p", p]
        return argv

    def start(self) -> None:
        if self.composed:
            # one process: node-local parameter files; the overrides go in a generated file each
            argv = [str(BIN / "tps_compose")]
            for name, (_, cfg, ns) in NODES.items():
                argv += ["--node", name, self._override_file(name, cfg)] + ([ns] if ns else [])
            self._spawn("stack", argv)
        else:
            for name in NODES:
                self._spawn(name, self._argv(name))

    def _override_file(self, name: str, cfg: str) -> str:
        import yaml
        raw = yaml.safe_load((REPO / cfg).read_text())
        params = raw["/**"]["ros__parameters"]
        for p in self._params(name):
            k, v = p.split(":=", 1)
            node = params
            # the bridge's YAML keeps dotted names flat; the others nest them
            parents, leaf = ([], k) if name == "mavlink_bridge" else (k.split(".")[:-1], k.split(".")[-1])
            for q in parents:
                node = node.setdefault(q, {})
            node[leaf] = yaml.safe_load(v)
        path = Path(tempfile.mkdtemp(prefix="tps_bench_")) / f"{name}.yaml"
        path.write_text(yaml.safe_dump(raw))
        return str(path)

    def _spawn(self, name: str, argv: list) -> None:
        log = tempfile.TemporaryFile(mode="w+")
        self.procs[name] = subprocess.Popen(argv, env=self.env, stdout=log, stderr=log,
                                            stdin=subprocess.DEVNULL)
        self.logs[name] = log

    def logs_text(self) -> str:
        out = []
        for name, log in self.logs.items():
            log.seek(0)
            out.append(f"--- {name}\n{log.read()[-3000:]}")
        return "\n".join(out)

    def cpu(self) -> dict[str, float]:
        return {n: cpu_seconds(p.pid) for n, p in self.procs.items()}

    def stop(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(2)
        for p in self.procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()

    # -- the drive ---------------------------------------------------------------------------
    def run(self, seconds: float, warmup_s: float = 3.0) -> dict:
        """Fly ``seconds`` at the rate after a warm-up; returns latencies and CPU per process."""
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from pymavlink import mavutil
        from tps_shell import qos as tps_qos
        from std_srvs.srv import Trigger

        from tps_control import trajectories

        ap = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=1,
                                        source_component=1)
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=int(self.env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("bench_stack_driver", context=ctx)
        qos = tps_qos.sensor(50)
        pub = node.create_publisher(PoseStamped, "/mocap/uav1/pose", qos)
        start = node.create_client(Trigger, "/uav1/controller/start")
        from tps_shell.runtime import make_executor
        ex = make_executor(context=ctx)      # the driver's own cost stays small
        ex.add_node(node)
        circle = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0)
        period = 1.0 / self.rate_hz
        sent: dict[int, float] = {}
        arrivals: dict[int, float] = {}
        state = {"t0": None, "extnav": 0, "armed_since": None}
        msg = PoseStamped()
        msg.header.frame_id = "mocap"
        msg.pose.orientation.w = 1.0
        try:
            deadline = time.monotonic() + 30.0
            while not (pub.get_subscription_count() and start.service_is_ready()):
                if time.monotonic() > deadline or any(p.poll() is not None for p in self.procs.values()):
                    raise SystemExit("stack not discovered / a node exited:\n" + self.logs_text())
                ex.spin_once(timeout_sec=0.05)

            def drive(duration: float, record: bool):
                wall0 = time.time_ns()
                mono0 = time.monotonic()
                k = 0
                end = mono0 + duration
                last_hb = next_spin = 0.0
                while time.monotonic() < end:
                    now = time.monotonic()
                    due = mono0 + k * period
                    if now >= due:
                        stamp_ns = wall0 + int(round(k * period * 1e9))
                        stamp_ns -= stamp_ns % 1_000_000          # whole ms: the key on the wire
                        t = 0.0 if state["t0"] is None else stamp_ns * 1e-9 - state["t0"]
                        p = circle.sample(t).pos
                        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
                        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in p)
                        if record:
                            sent[(stamp_ns // 1_000_000) & 0xFFFFFFFF] = time.monotonic()
                        pub.publish(msg)
                        k += 1
                    while (m := ap.recv_msg()) is not None:
                        kind = m.get_type()
                        if kind == "SET_ATTITUDE_TARGET" and record:
                            arrivals.setdefault(m.time_boot_ms, time.monotonic())
                        elif kind in ("VISION_POSITION_ESTIMATE", "ODOMETRY"):
                            state["extnav"] += 1
                    if state["extnav"] > 5 and now - last_hb > 0.5:
                        ap.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, ARMED_FLAGS,
                                              COPTER_MODES['GUIDED'], M.MAV_STATE_ACTIVE)   # armed, GUIDED
                        last_hb = now
                    if now >= next_spin:              # ROS here only for the start service
                        ex.spin_once(timeout_sec=0.0)
                        next_spin = now + 0.05
                    slack = mono0 + k * period - time.monotonic()
                    if slack > 0.0:                    # wake for the socket: arrival times exact
                        select.select([ap.port], [], [], slack)

            drive(warmup_s, record=False)
            fut = start.call_async(Trigger.Request())
            state["t0"] = node.get_clock().now().nanoseconds * 1e-9
            while not fut.done():
                drive(0.01, record=False)
            drive(1.0, record=False)
            cpu0, wall0 = self.cpu(), time.monotonic()
            drive(seconds, record=True)
            cpu1, wall = self.cpu(), time.monotonic() - wall0
            drive(0.3, record=False)
        finally:
            node.destroy_node()
            rclpy.shutdown(context=ctx)
            ap.close()
            self.stop()
        lat = [arrivals[k] - t for k, t in sent.items() if k in arrivals]
        return {"sent": len(sent), "arrived": len(lat), "latency_s": lat,
                "cpu_pct": {n: 100.0 * (cpu1[n] - cpu0[n]) / wall for n in cpu0}}
