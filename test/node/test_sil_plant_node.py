"""``sil_plant`` as a subprocess over real DDS: /clock advances at the real-time factor and
its rate; the mocap stream reproduces its configured rate, latency, noise and dropouts
(measured from the published messages, against the ground-truth topic and /clock);
invalid parameters stop it with exit code 2 naming the parameter."""
import time

import numpy as np
import pytest

from support.ros_helpers import REPO, Proc

YAML = REPO / "config" / "sil_plant_quadrotor.yaml"


def sim(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


@pytest.mark.ros
def test_clock_and_mocap_statistics(ros_env, console_script):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    rate, lat, jit, noise, drop = 240.0, 0.02, 0.002, 0.002, 0.1   # 240 Hz: every 5th physics step
    proc = Proc([console_script("sil_plant"), "--ros-args", "--params-file", str(YAML),
                 "-p", "mavlink.tcp_port:=0", "-p", f"mocap.rate_hz:={rate}", "-p", f"mocap.latency_s:={lat}",
                 "-p", f"mocap.jitter_s:={jit}", "-p", f"mocap.position_noise_m:={noise}",
                 "-p", f"mocap.dropout_prob:={drop}", "-p", "seed:=11", "-p", "clock_rate_hz:=500.0"], ros_env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("sil_plant_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    clock, poses, truth = [], [], {}
    last_clock = [None]

    def on_clock(m):
        last_clock[0] = sim(m.clock)
        clock.append((time.monotonic(), last_clock[0]))

    def on_pose(m):
        poses.append((sim(m.header.stamp), last_clock[0], m.header.frame_id,
                      np.array((m.pose.position.x, m.pose.position.y, m.pose.position.z))))

    def on_truth(m):
        p = m.pose.pose.position
        truth[round(sim(m.header.stamp) * rate)] = np.array((p.x, p.y, p.z))

    deep = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=200)
    node.create_subscription(Clock, "/clock", on_clock, deep)
    node.create_subscription(PoseStamped, "/mocap/uav1/pose", on_pose, deep)
    node.create_subscription(Odometry, "/uav1/ground_truth", on_truth, deep)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(poses) < 50:
            ex.spin_once(timeout_sec=0.05)
        assert poses, proc.output_so_far()
        clock.clear()
        poses.clear()
        end = time.monotonic() + 8.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        r = proc.stop()
    assert r.returncode == 0, r.stderr
    # /clock: monotonic, 500 Hz of sim time (1200 Hz physics grid), sim advancing at the
    # real-time factor 1
    (w0, c0), (w1, c1) = clock[0], clock[-1]
    assert all(b[1] > a[1] for a, b in zip(clock, clock[1:]))
    gaps = np.diff([c for _, c in clock])
    assert abs((len(clock) - 1) / (c1 - c0) - 500.0) < 10.0 and gaps.min() > 1.6e-3
    # pacing never runs ahead of the requested factor; how far it falls behind depends on
    # the machine's load (it is measured in bench/bench_sil_plant_rtf.py, not asserted)
    assert 0.3 < (c1 - c0) / (w1 - w0) < 1.1
    # mocap: frame, capture stamps on the 240 Hz grid, dropouts, latency, noise
    assert {f for _, _, f, _ in poses} == {"world"}
    stamps = np.array([s for s, _, _, _ in poses])
    k = np.round(stamps * rate)
    assert np.allclose(stamps * rate, k, atol=1e-3)
    expected = k[-1] - k[0] + 1
    assert abs(len(poses) / expected - (1 - drop)) < 0.04, (len(poses), expected)
    # latency: the last /clock value seen when a pose arrives, minus its stamp. /clock
    # comes every 2 ms, so that is ~1 ms behind the true time on average. Median and MAD:
    # robust to the stalls a loaded machine gives either process.
    lats = np.array([c - s for s, c, _, _ in poses if c is not None]) + 0.001
    med = float(np.median(lats))
    mad_std = 1.4826 * float(np.median(np.abs(lats - med)))
    assert abs(med - lat) < 0.002, (med, mad_std)
    assert 0.001 < mad_std < 0.0035, (med, mad_std)
    d = np.array([p - truth[int(kk)] for (s, _, _, p), kk in zip(poses, k) if int(kk) in truth])
    assert len(d) > 0.8 * len(poses)
    assert np.allclose(d.std(axis=0), noise, rtol=0.15) and np.all(np.abs(d.mean(axis=0)) < 3e-4)


@pytest.mark.ros
@pytest.mark.parametrize("param,needle", [("mocap.rate_hz:=50.0", "mocap.rate_hz"),
                                          ("autopilot_rate_hz:=700", "autopilot_rate_hz"),
                                          ("inner.attitude_model:=bang_bang", "inner.attitude_model"),
                                          ("mocap.occlusions:=['uav1 x 2']", "mocap.occlusions"),
                                          ("backend:=nosuch", "backend")])
def test_invalid_parameter_exits_2_naming_it(ros_env, console_script, param, needle):
    proc = Proc([console_script("sil_plant"), "--ros-args", "--params-file", str(YAML),
                 "-p", "mavlink.tcp_port:=0", "-p", param], ros_env)
    r = proc.wait(30)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"invalid parameter '{needle}'" in r.stderr
