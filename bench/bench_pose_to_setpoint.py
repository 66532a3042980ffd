"""Latency from a mocap pose being sent to the controller's setpoint arriving, at 200 Hz,
and the CPU use of both node processes. Printed, never asserted.

Chain (three processes, real DDS on loopback, wall clock):
    this script --PoseStamped /mocap/uav1/pose--> mocap_ingest --/uav1/odom--> tps_controller
    --/uav1/setpoint/thrust_rates--> this script.
The pose follows the controller's own circle reference (a perfectly tracking vehicle),
stamped with the send time; mocap_ingest keeps that stamp, the controller copies it into
the setpoint, so each setpoint maps back to the pose it was computed from. Latency per pose
= receipt of its first setpoint - its send time (monotonic clock of this process). The
controller is timer-driven at 200 Hz, so the figure includes the wait for the next tick
(0..5 ms, depending on the phase between this sender and the timer); it is run a second
time with trigger:=odometry (computed on each odometry). Also printed: pose -> odometry (mocap_ingest alone). CPU: utime + stime
of each process from /proc/<pid>/stat over the measurement window, % of one core.

Run: make bench, or .venv/bin/python bench/bench_pose_to_setpoint.py [seconds]
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
RATE_HZ = 200.0
BIN = Path(sys.executable).parent


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def start(cmd, env):
    log = tempfile.TemporaryFile(mode="w+")
    return subprocess.Popen([str(c) for c in cmd], env=env, stdout=log, stderr=log,
                            stdin=subprocess.DEVNULL), log


def main(seconds: float = 20.0) -> None:
    for trigger in ("timer", "odometry"):
        measure(seconds, trigger)


def measure(seconds: float, trigger: str) -> None:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
        sys.exit("ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST for this benchmark")
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 200 + 1))
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})

    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from tps_shell import qos as tps_qos
    from std_srvs.srv import Trigger

    from tps_control import trajectories

    ingest, ingest_log = start([BIN / "mocap_ingest", "--ros-args", "--params-file",
                                REPO / "config/mocap_ingest.yaml"], env)
    ctrl, ctrl_log = start([BIN / "tps_controller", "--ros-args", "--params-file",
                            REPO / "config/controller_quadrotor.yaml", "-r", "__ns:=/uav1",
                            "-p", f"trigger:={trigger}"], env)
    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench_pose_to_setpoint")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    qos = tps_qos.sensor(50)
    sent: dict[int, float] = {}
    setpoint_at: dict[int, float] = {}
    odom_at: dict[int, float] = {}

    def key(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def on_setpoint(msg):
        setpoint_at.setdefault(key(msg.header.stamp), time.monotonic())

    def on_odom(msg):
        odom_at.setdefault(key(msg.header.stamp), time.monotonic())

    pose_pub = node.create_publisher(PoseStamped, "/mocap/uav1/pose", qos)
    sp_sub = node.create_subscription(TwistStamped, "/uav1/setpoint/thrust_rates", on_setpoint, qos)
    node.create_subscription(Odometry, "/uav1/odom", on_odom, qos)
    start_client = node.create_client(Trigger, "/uav1/controller/start")
    circle = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0)
    try:
        deadline = time.monotonic() + 30.0
        while not (pose_pub.get_subscription_count() and sp_sub.get_publisher_count()
                   and start_client.service_is_ready()):
            if time.monotonic() > deadline or ingest.poll() is not None or ctrl.poll() is not None:
                raise SystemExit("nodes not discovered / exited:\n" + _logs(ingest_log, ctrl_log))
            ex.spin_once(timeout_sec=0.05)

        period = 1.0 / RATE_HZ
        t_traj0 = None

        def run(duration: float, record: bool):
            nonlocal t_traj0
            next_send = time.monotonic()
            end = next_send + duration
            while time.monotonic() < end:
                now = time.monotonic()
                if now >= next_send:
                    stamp = node.get_clock().now()
                    t = 0.0 if t_traj0 is None else stamp.nanoseconds * 1e-9 - t_traj0
                    p = circle.sample(t).pos
                    msg = PoseStamped()
                    msg.header.stamp = stamp.to_msg()
                    msg.header.frame_id = "mocap"
                    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, p)
                    msg.pose.orientation.w = 1.0
                    if record:
                        sent[stamp.nanoseconds] = time.monotonic()
                    pose_pub.publish(msg)
                    next_send += period
                    if next_send < now:
                        next_send = now + period
                ex.spin_once(timeout_sec=max(0.0, min(next_send - time.monotonic(), 0.002)))

        run(2.0, record=False)  # mocap_ingest acquires the body; the controller holds
        fut = start_client.call_async(Trigger.Request())
        t_traj0 = node.get_clock().now().nanoseconds * 1e-9
        while not fut.done():
            run(0.01, record=False)
        if not fut.result().success:
            raise SystemExit(f"controller/start refused: {fut.result().message}\n"
                             + _logs(ingest_log, ctrl_log))
        run(1.0, record=False)
        setpoint_at.clear()
        odom_at.clear()
        cpu0 = {"mocap_ingest": cpu_seconds(ingest.pid), "tps_controller": cpu_seconds(ctrl.pid)}
        wall0 = time.monotonic()
        run(seconds, record=True)
        wall = time.monotonic() - wall0
        cpu = {"mocap_ingest": cpu_seconds(ingest.pid) - cpu0["mocap_ingest"],
               "tps_controller": cpu_seconds(ctrl.pid) - cpu0["tps_controller"]}
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    finally:
        for proc in (ctrl, ingest):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in (ctrl, ingest):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        node.destroy_node()
        rclpy.shutdown()

    lat = np.array([setpoint_at[k] - t0 for k, t0 in sent.items() if k in setpoint_at]) * 1e3
    lat_odom = np.array([odom_at[k] - t0 for k, t0 in sent.items() if k in odom_at]) * 1e3
    lat_ctrl = np.array([setpoint_at[k] - odom_at[k] for k in sent
                         if k in setpoint_at and k in odom_at]) * 1e3
    print(f"trigger={trigger}: pose -> setpoint over {seconds:.0f} s at {RATE_HZ:.0f} Hz: "
          f"{len(sent)} poses sent, "
          f"{len(lat)} reached a setpoint, {len(lat_odom)} an odometry")
    for name, x in (("pose -> setpoint (mocap_ingest + tps_controller)", lat),
                    ("pose -> odometry (mocap_ingest alone)", lat_odom),
                    ("odometry -> setpoint (tps_controller: tick wait + compute)", lat_ctrl)):
        if len(x):
            print(f"  {name}: median {np.median(x):.2f} ms  p99 {np.percentile(x, 99):.2f} ms  "
                  f"max {x.max():.2f} ms")
    for name, c in cpu.items():
        print(f"  CPU {name}: {100.0 * c / wall:.1f} % of one core")
    if not len(lat) or math.isnan(float(np.median(lat))):
        print(_logs(ingest_log, ctrl_log))


def _logs(*logs) -> str:
    out = []
    for log in logs:
        log.seek(0)
        out.append(log.read()[-3000:])
    return "\n---\n".join(out)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 20.0)
