"""Latency from a ROS setpoint to the MAVLink message leaving mavlink_bridge, at 200 Hz.

The bridge runs as its own process (udpout to a UDP socket of this script). This script
plays the autopilot with pymavlink (an armed GUIDED HEARTBEAT at 5 Hz, so the failsafe
ladder forwards) and publishes mocap odometry and thrust+rate setpoints at 200 Hz; each
setpoint carries its sequence number in body rate x (1e-4 rad/s per count). Latency =
arrival of the SET_ATTITUDE_TARGET on this socket - the instant just before publish, both
time.monotonic() of this machine. Prints median and p99 (no assertions).
"""
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('MAVLINK20', '1')
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 200 + 20))
os.environ.setdefault('ROS_HOME', tempfile.mkdtemp(prefix='bench_bridge_'))
from pymavlink import mavutil  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
from tps_sim_bridge.mavlink.dialect import COPTER_MODES, mavlink as M  # noqa: E402

# armed, with ArduCopter's base-mode flags (manual input, stabilize, custom mode)
ARMED_FLAGS = (M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
               | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
RATE_HZ, SECONDS = 200.0, 20.0


def main():
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from tps_shell import qos as tps_qos

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    ap = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=1, source_component=1)
    exe = Path(sys.executable).parent / 'mavlink_bridge'
    bridge = subprocess.Popen([str(exe), '--ros-args', '--params-file', str(REPO / 'config/mavlink_bridge.yaml'),
                               '-r', '__ns:=/uav1', '-p', f'connection.url:=udpout:127.0.0.1:{port}',
                               '-p', 'extnav.enabled:=false'], stdout=None if os.environ.get('BENCH_VERBOSE') else subprocess.DEVNULL, stderr=None if os.environ.get('BENCH_VERBOSE') else subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_bridge_latency', namespace='/uav1')
    qos = tps_qos.sensor(5)
    sp = node.create_publisher(TwistStamped, 'setpoint/thrust_rates', qos)
    od = node.create_publisher(Odometry, 'odom', qos)
    sent, lat = {}, []
    try:
        end = time.monotonic() + 15
        while sp.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        period, seq, last_hb = 1.0 / RATE_HZ, 0, 0.0
        t_next = time.monotonic() + 1.0
        t_end = t_next + SECONDS
        while time.monotonic() < t_end:
            now = time.monotonic()
            if now - last_hb > 0.2 and seq > 200:      # armed only once mocap flows (else LAND)
                ap.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, ARMED_FLAGS,
                                      COPTER_MODES['GUIDED'], M.MAV_STATE_ACTIVE)   # armed, GUIDED
                last_hb = now
            if now >= t_next:
                t_next += period
                stamp = node.get_clock().now().to_msg()
                o = Odometry()
                o.header.stamp, o.header.frame_id = stamp, 'world'
                o.pose.pose.orientation.w = 1.0
                od.publish(o)
                m = TwistStamped()
                m.header.stamp = stamp
                m.twist.linear.z = 14.0
                m.twist.angular.x = seq * 1e-4
                sent[seq] = time.monotonic()
                sp.publish(m)
                seq += 1
            while (msg := ap.recv_msg()) is not None:
                if msg.get_type() == 'SET_ATTITUDE_TARGET':
                    k = round(msg.body_roll_rate / 1e-4)
                    if k in sent:
                        lat.append(time.monotonic() - sent.pop(k))
            time.sleep(0.0002)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        bridge.terminate()
        bridge.wait(10)
    if len(lat) < 100:
        print(f'bench_bridge_latency: only {len(lat)} setpoints came through of {seq}')
        return 1
    lat.sort()
    p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
    print(f'bench_bridge_latency: ROS setpoint -> SET_ATTITUDE_TARGET on the wire at {RATE_HZ:.0f} Hz: '
          f'median {1e3 * statistics.median(lat):.3f} ms, p99 {1e3 * p99:.3f} ms, '
          f'received {len(lat)}/{seq} (the rest before arming was seen, or dropped)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
