"""Test plant for sync_agent groups: the kinematics the laws of 3.3 assume, R_i' = R_i S(omega_i).

    python -m support.kinematic_agents a1:0.5,0,0 a2:0,0.6,0.3 [--seconds 60] [--kick-at T r,p,y]

For each agent (name:roll,pitch,yaw rad) it publishes ``/<a>/odom`` (nav_msgs/Odometry, stamp
= the wall clock, the ROS default) at 100 Hz, integrates the newest ``/<a>/setpoint/thrust_rates``
body rates (TwistStamped angular; 0 before one arrives or when older than 0.2 s), and prints
a JSON line every 0.25 s: {"t": wall s, "n": {agent: R e3}, "neighbours": {agent: [...]}} (the
sync agents' /diagnostics); at the end one line {"latency_s": {agent: sorted list}}: per
setpoint, its arrival (wall) minus the odometry stamp it answers. ``--kick-at T r,p,y``: at wall time T (unix s) every agent here is
turned by one common rotation (a disturbance of the whole group). Used by
test/node/test_sync_netns.py, where the agents of two network namespaces cannot be watched
from outside.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np


def main(argv=None) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry

    from tps_control.geometry import exp_so3, rot_from_rpy, rot_to_quat
    from tps_shell import qos

    args = sys.argv[1:] if argv is None else argv
    seconds = 60.0
    if '--seconds' in args:
        k = args.index('--seconds')
        seconds = float(args[k + 1])
        args = args[:k] + args[k + 2:]
    kick = None
    if '--kick-at' in args:
        k = args.index('--kick-at')
        kick = (float(args[k + 1]), [float(x) for x in args[k + 2].split(',')])
        args = args[:k] + args[k + 3:]
    R, omega, pubs, neighbours, latency = {}, {}, {}, {}, {}
    rclpy.init()
    node = rclpy.create_node('kinematic_agents')
    for spec in args:
        name, _, rpy = spec.partition(':')
        R[name] = rot_from_rpy(*(float(x) for x in rpy.split(',')))
        omega[name] = (np.zeros(3), -1.0)
        pubs[name] = node.create_publisher(Odometry, f'/{name}/odom', qos.sensor(5))
        latency[name] = []

        def on_rates(m, n=name):
            omega[n] = (np.array((m.twist.angular.x, m.twist.angular.y, m.twist.angular.z)), time.monotonic())
            latency[n].append(time.time() - (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec))

        node.create_subscription(TwistStamped, f'/{name}/setpoint/thrust_rates', on_rates, qos.sensor(5))

    def on_diag(m):
        for st in m.status:
            for a in R:
                if st.name.endswith(f'/{a}'):
                    kv = {x.key: x.value for x in st.values}
                    neighbours[a] = [x for x in kv.get('neighbours', '').split(',') if x]

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 20)
    dt, end, next_print = 0.01, time.monotonic() + seconds, 0.0
    next_tick = time.monotonic()
    try:
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=max(0.0, next_tick - time.monotonic()))
            now = time.monotonic()
            if now < next_tick:
                continue
            next_tick += dt
            if kick is not None and time.time() >= kick[0]:
                Q = rot_from_rpy(*kick[1])
                R = {a: Q @ Ra for a, Ra in R.items()}
                kick = None
            stamp = node.get_clock().now().to_msg()
            for name in R:
                w, at = omega[name]
                if now - at <= 0.2:
                    R[name] = R[name] @ exp_so3(w * dt)
                m = Odometry()
                m.header.stamp, m.header.frame_id, m.child_frame_id = stamp, 'world', f'{name}/base_link'
                m.pose.pose.position.z = 1.0
                q = rot_to_quat(R[name])
                o = m.pose.pose.orientation
                o.x, o.y, o.z, o.w = (float(c) for c in q)
                pubs[name].publish(m)
            if now >= next_print:
                next_print = now + 0.25
                print(json.dumps({'t': time.time(), 'n': {a: (R[a] @ np.array((0.0, 0.0, 1.0))).tolist() for a in R},
                                  'neighbours': neighbours}), flush=True)
    finally:
        print(json.dumps({'latency_s': {a: sorted(v) for a, v in latency.items()}}), flush=True)
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
