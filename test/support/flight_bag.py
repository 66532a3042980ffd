"""A synthetic slung-load flight bag with known metrics (test helper; rosbags only).

Sim time T0 + s, 100 Hz mocap for /uav1 and /load; the controller (system with a load,
force level) starts TRACKING at s = 0.5 (trajectory time t = s - 0.5) the circle
r = 1 m, period 10 s, z = 1 m. Truth, by construction:

* the load (the tracked body) is at ref(t) + (A sin(2 pi t), 0, 0) after a transient that
  ends at t = 2 s; over t in [5, 37) (32 whole periods) RMS = A / sqrt(2), max = A;
* the vehicle is L above the load along the cable, swinging in x by a(s) = B sin(pi s)
  while TRACKING: over s in [5.5, 37.5) (whole periods of a) std(a) = B / sqrt(2); in the
  HOLD after the dropout by 5 a(s), which the cable metric (TRACKING rows only) leaves out;
* mocap drops out for s in [37.5, 38.5): 100 odometry messages missing per body, the
  controller withholds (HOLD), the bridge goes SETPOINT_STALE, then recovers and holds
  the load exactly at the anchor;
* setpoints: received LAT_SP after the odometry stamp they carry; b_hat = 0.2 (1 - e^(-t/3));
* sat_tilt is set for s in [0.5, 1.0).
"""
from __future__ import annotations

import json

import numpy as np

from tps_sim_bridge.bags import io

T0 = 1000.0
A, B, L = 0.002, np.radians(2.0), 0.5
LAT_ODOM, LAT_SP = 0.001, 0.004
END_S, GAP = 40.5, (37.5, 38.5)
LABELS = ['t', 'stamp', 'thrust', 'tilt', 'sat_thrust', 'sat_tilt', 'e_x', 'e_y', 'e_z',
          'ref_x', 'ref_y', 'ref_z', 'yaw_ref', 'b_hat']
B_TRUE = 0.2


def ref(t):
    w = 2 * np.pi / 10.0
    return np.array((np.cos(w * t), np.sin(w * t), 1.0))


def load_pos(t):
    e = np.array((A * np.sin(2 * np.pi * t), 0.0, 0.0))
    if t < 2.0:
        e = e + np.array((0.3 * (1 - t / 2.0), 0.0, 0.0))
    return ref(t) + e


def write(path, with_counts=True):
    ts = io.typestore()
    T = ts.types
    Time, Header = T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header']
    P3, Q, V3 = T['geometry_msgs/msg/Point'], T['geometry_msgs/msg/Quaternion'], T['geometry_msgs/msg/Vector3']

    def stamp(s):
        ns = int(round((T0 + s) * 1e9))
        return Time(ns // 1_000_000_000, ns % 1_000_000_000), ns

    def odom(s, p, child):
        st, _ = stamp(s)
        pose = T['geometry_msgs/msg/PoseWithCovariance'](
            T['geometry_msgs/msg/Pose'](P3(*p), Q(0.0, 0.0, 0.0, 1.0)), np.zeros(36))
        tw = T['geometry_msgs/msg/TwistWithCovariance'](
            T['geometry_msgs/msg/Twist'](V3(0.0, 0.0, 0.0), V3(0.0, 0.0, 0.0)), np.zeros(36))
        return T['nav_msgs/msg/Odometry'](Header(st, 'world'), child, pose, tw)

    def log(s):
        return int(round((T0 + s) * 1e9))

    recs = []   # (log_ns, topic, msg)
    layout = T['std_msgs/msg/MultiArrayLayout'](
        [T['std_msgs/msg/MultiArrayDimension'](','.join(LABELS), len(LABELS), len(LABELS))], 0)
    hold_p = load_pos(0.0)
    for k in range(int(END_S * 100) + 1):
        s = k / 100.0
        if GAP[0] <= s < GAP[1]:
            continue
        t = s - 0.5
        anchor = load_pos(GAP[0] - 0.5 - 0.01)     # where the load was last seen
        p_load = load_pos(max(t, 0.0)) if s < GAP[1] else anchor
        a = B * np.sin(np.pi * s) * (1.0 if s < GAP[1] else 5.0)   # HOLD: swings 5x (not counted)
        P = p_load + L * np.array((-np.sin(a), 0.0, np.cos(a)))   # n = (p - P)/L = (sin a, 0, -cos a)
        recs.append((log(s + LAT_ODOM), '/uav1/odom', odom(s, P, 'uav1/base_link')))
        recs.append((log(s + LAT_ODOM), '/load/odom', odom(s, p_load, 'load/base_link')))
        tracking = s >= 0.5 and s < GAP[0]
        if s >= GAP[1]:
            tt, r = s - GAP[1], anchor                  # HOLD at the anchor, exactly there
        elif tracking:
            tt, r = t, ref(t)
        else:
            tt, r = s, hold_p
        st, _ = stamp(s)
        f = np.array((0.3, -0.2, 15.5))
        wrench = T['geometry_msgs/msg/Wrench'](V3(*f), V3(0.0, 0.0, 0.0))
        recs.append((log(s + LAT_SP), '/uav1/setpoint/force',
                     T['geometry_msgs/msg/WrenchStamped'](Header(st, 'world'), wrench)))
        e = p_load - r
        row = [tt, T0 + s, float(np.linalg.norm(f)), 0.03, 0.0, float(0.5 <= s < 1.0),
               *e, *r, 0.0, B_TRUE * (1 - np.exp(-max(t, 0.0) / 3.0))]
        recs.append((log(s + LAT_SP), '/uav1/controller/state',
                     T['std_msgs/msg/Float64MultiArray'](layout, np.array(row, dtype=float))))
    S = T['std_msgs/msg/String']
    for s, topic, text in [
            (0.002, '/uav1/controller/status', 'HOLD output=on: first odometry: holding'),
            (0.002, '/uav1/controller/abort', 'NONE'),
            (0.49, '/uav1/controller/status', 'TRACKING output=on: started the trajectory (t = 0)'),
            (0.6, '/uav1/bridge/status', 'ACTIVE'),
            (GAP[0] + 0.1, '/uav1/controller/status', 'HOLD output=off: output withheld: odometry stale'),
            (GAP[0] + 0.1, '/uav1/controller/abort', 'HOLD: odometry stale 0.10 s on /uav1/odom'),
            (GAP[0] + 0.35, '/uav1/bridge/status', 'SETPOINT_STALE'),
            (GAP[1] + 0.001, '/uav1/controller/status', "HOLD output=on: recovered from 'odometry stale'"),
            (GAP[1] + 0.001, '/uav1/controller/abort', 'NONE'),
            (GAP[1] + 0.05, '/uav1/bridge/status', 'ACTIVE')]:
        recs.append((log(s + LAT_SP), topic, S(text)))
    recs.sort(key=lambda r: r[0])
    with io.BagWriter(path) as w:
        for _, topic, m in recs:
            if not w.has_topic(topic):
                w.add_topic(topic, type(m).__msgtype__)
        for log_ns, topic, m in recs:
            w.write_msg(topic, log_ns, m)
        if with_counts:
            counts = {t: {'received': n, 'written': n, 'write_failed': 0, 'dds_lost': 0,
                          'subscribed': True} for t, n in w.counts.items()}
            w.set_custom_data('tps_lab.counts', json.dumps(counts))
    return path

