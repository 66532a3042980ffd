"""tps_controller with system two_quad_load over real DDS (in process): one controller, three
odometry inputs (both vehicles and the load), two force setpoint streams -- vehicle 1's in the
node's namespace, vehicle 2's on its own topic -- with one stamp, equal to
TwoQuadLoadController's U_1, U_2 for the same states; vehicle 2 going stale withholds both
(a shared load is never flown by one vehicle against the other's stale command)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from support.controller_ros import BEST_EFFORT, REPO, from_time, load_system_harness, odom_msg, yaml_params
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from tps_control import BoundedDoubleIntegrator, TPSController, TwoQuadLoadController, TwoQuadLoadParams, trajectories
from tps_control.node import make_node_class

pytestmark = pytest.mark.ros
YAML = REPO / 'config' / 'controller_two_quad_load.yaml'
ControllerNode, _ = make_node_class()
T0, DT = 100.0, 0.005
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def core(P) -> TwoQuadLoadController:
    tps = TPSController(di=BoundedDoubleIntegrator.scaled_to(P['di_u_inf'], k=P['di_k']), v_theta=P['v_theta'],
                        k_theta=P['k_theta'], v_omega=P['v_omega'], k_omega=P['k_omega'])
    traj = trajectories.Circle(center=P['trajectory.center'], radius=P['trajectory.radius'],
                               period=P['trajectory.period'])
    prm = TwoQuadLoadParams(M1=P['mass'], M2=P['vehicle2_mass'], m=P['load_mass'], L1=P['cable_length'],
                            L2=P['cable2_length'], w1=P['load_share'], w2=1.0 - P['load_share'])
    return TwoQuadLoadController(prm, traj, cable_angle=math.radians(P['cable_angle_deg']), tps=tps,
                                 k_omega_theta=P['angle_k_omega'], k_theta=P['angle_k_theta'],
                                 k_omega_psi=P['rotation_k_omega'], cable_tolerance=P['cable_tolerance_m'])


def states(k, L=1.2):
    """(load, vehicle 1, vehicle 2) as (p, v) with both cables taut, the cables 40 deg apart
    and turning slowly; attitudes level (body velocity = world velocity)."""
    s = 0.01 * k
    p = np.array((1.0 + 0.05 * math.sin(s), 0.1 * s, 1.0))
    v = np.array((0.05 * math.cos(s), 0.1, 0.0)) * 0.01 / DT
    out = [(p, v)]
    for sign in (1.0, -1.0):
        th, ps = math.radians(20.0 * sign), 0.2 * s
        n = np.array((math.sin(th) * math.cos(ps), math.sin(th) * math.sin(ps), math.cos(th)))
        dn = np.array((-math.sin(th) * math.sin(ps), math.sin(th) * math.cos(ps), 0.0)) * 0.2 * 0.01 / DT
        out.append((p + L * n, v + L * dn))
    return out


@pytest.fixture
def make(ros_env):
    made = []

    def vehicle2(h):
        h.uav2_pub = h.node.create_publisher(Odometry, '/uav2/odom', BEST_EFFORT)
        h.uav2_setpoints = []
        h.uav2_sub = h.node.create_subscription(WrenchStamped, '/uav2/setpoint/force', h.uav2_setpoints.append,
                                                BEST_EFFORT)
        return h.uav2_pub, h.uav2_sub

    def _make(params=()):
        h = load_system_harness(int(ros_env['ROS_DOMAIN_ID']), YAML, 'force', params, ControllerNode,
                                extra=vehicle2, clock=T0 - DT)
        made.append(h)
        return h

    yield _make
    for h in made:
        h.close()


def step(h, k, sent, vehicle2=True):
    t = T0 + DT * k
    (p, v), (P1, V1), (P2, V2) = states(k)
    sent[int(round(t * 1e9))] = (p, v, P1, V1, P2, V2)
    h.load_pub.publish(odom_msg(t, p, IDENTITY, v, np.zeros(3), child='load/base_link'))
    if vehicle2:
        h.uav2_pub.publish(odom_msg(t, P2, IDENTITY, V2, np.zeros(3), child='uav2/base_link'))
    h.step(t, (P1, IDENTITY, V1, np.zeros(3)))


def test_both_vehicles_forces_match_the_core_and_share_a_stamp(make):
    h = make()
    sent = {}
    step(h, 0, sent)
    assert h.spin_until(lambda: h.last_status().startswith('HOLD output=on')), h.statuses
    assert h.call('start').success
    t0 = h.now
    for k in range(1, 30):
        step(h, k, sent)
    h.spin(0.1)
    c = core(yaml_params(YAML))
    labels, rows = h.state_rows()
    col = {n: i for i, n in enumerate(labels)}
    second = {int(round(from_time(sp.header.stamp) * 1e9)): sp for sp in h.uav2_setpoints}
    checked = 0
    for sp in h.setpoints:
        key = int(round(from_time(sp.header.stamp) * 1e9))
        if key <= int(round(t0 * 1e9)):
            continue
        sp2 = second[key]                           # vehicle 2's setpoint of the same frame
        assert sp.header.frame_id == sp2.header.frame_id == 'world'
        got = np.array([(s.wrench.force.x, s.wrench.force.y, s.wrench.force.z) for s in (sp, sp2)])
        errs = []
        for row in rows[np.round(rows[:, col['stamp']] * 1e9).astype(np.int64) == key]:
            cmd = c.update(row[col['t']], *sent[key])
            errs.append(max(np.max(np.abs(got[0] - cmd.force1_world)), np.max(np.abs(got[1] - cmd.force2_world))))
            if errs[-1] <= 1e-9:
                assert abs(row[col['tension_1']] - cmd.tensions[0]) <= 1e-9
                assert abs(row[col['theta_deg']] - math.degrees(cmd.cable_angle)) <= 1e-9
        assert min(errs) <= 1e-9, errs
        checked += 1
    assert checked >= 20
    assert abs(rows[-1, col['theta_deg']] - 40.0) < 1e-6 and rows[-1, col['singular_margin']] > 0.3


def test_vehicle_2_stale_withholds_both_streams(make):
    h = make()
    sent = {}
    step(h, 0, sent)
    assert h.call('start').success
    for k in range(1, 10):
        step(h, k, sent)
    h.spin(0.05)
    n1, n2 = len(h.setpoints), len(h.uav2_setpoints)
    assert n1 >= 5 and n2 >= 5
    for k in range(10, 60):                     # vehicle 2's mocap goes dark for 0.25 s
        step(h, k, sent, vehicle2=False)
    assert h.spin_until(lambda: h.last_request().startswith('HOLD'), 2.0), h.requests
    assert '/uav2/odom' in h.last_request(), h.last_request()
    # no frame is complete without vehicle 2: neither vehicle got a setpoint after it went dark
    last_ok = int(round((T0 + DT * 9) * 1e9))
    assert all(int(round(from_time(sp.header.stamp) * 1e9)) <= last_ok for sp in h.setpoints[n1 - 1:])
    assert all(int(round(from_time(sp.header.stamp) * 1e9)) <= last_ok for sp in h.uav2_setpoints)
