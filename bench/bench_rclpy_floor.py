"""The floor under every node: CPU of a process that only takes Odometry messages at 200 Hz
(a sink), or takes and publishes them again (a relay), with rclpy's message objects or raw
bytes, on the EventsExecutor (% of one core, utime + stime over 15 s). What a tps_lab node
costs above these figures is its own work. Printed, never asserted.

Run: .venv/bin/python bench/bench_rclpy_floor.py [rate_hz]
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stack_harness import cpu_seconds, ros_environment  # noqa: E402

SECONDS = 15.0


def child(mode: str, seconds: float) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import qos_profile_sensor_data as qos

    rclpy.init()
    node = rclpy.create_node(f"floor_{mode}")
    ex = EventsExecutor()
    ex.add_node(node)
    raw = mode.startswith("raw")
    if mode.endswith("relay"):
        pub = node.create_publisher(Odometry, "/floor/out", qos)
        node.create_subscription(Odometry, "/floor/in", pub.publish, qos, raw=raw)
    else:
        node.create_subscription(Odometry, "/floor/in", lambda m: None, qos, raw=raw)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)


def main(rate: float) -> None:
    env = ros_environment()
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data as qos

    rclpy.init()
    node = rclpy.create_node("floor_driver")
    pub = node.create_publisher(Odometry, "/floor/in", qos)
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "world", "uav1/base_link"
    for mode in ("sink", "rawsink", "relay", "rawrelay"):
        p = subprocess.Popen([sys.executable, __file__, "--child", mode, str(SECONDS + 8)], env=env)
        time.sleep(4.0)                                  # start-up and discovery
        c0, t0, k = cpu_seconds(p.pid), time.monotonic(), 0
        while time.monotonic() - t0 < SECONDS:
            pub.publish(msg)
            k += 1
            time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
        cpu = 100.0 * (cpu_seconds(p.pid) - c0) / (time.monotonic() - t0)
        p.wait()
        print(f"{mode:9s} Odometry at {rate:.0f} Hz: {cpu:5.1f} % of one core", flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2], float(sys.argv[3]))
    else:
        main(float(sys.argv[1]) if len(sys.argv) > 1 else 200.0)
