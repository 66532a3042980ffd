"""Node-level replay (issue #7): a recorded bag's raw mocap, replayed into fresh
``mocap_ingest`` + ``tps_controller`` processes, reproduces the recorded setpoints to 1e-6.

Recording (every node its own process, sim time from ``sil_plant``'s /clock, at half real
time): sil_plant (quadrotor, 100 Hz simulated mocap; no bridge: the test flies it over
MAVLink through the plant's own emulated ArduCopter: GUIDED, arm, take-off to 1 m, then a
position step 0.5 m east / 0.3 m north), mocap_ingest (config/mocap_ingest.yaml, topic
source = the plant's /mocap/uav1/pose) and two tps_controllers on its odometry, both from
config/controller_quadrotor.yaml (thrust_rates): /uav1 as configured (``trigger: timer``)
and /uav1b with ``trigger: odometry``. bag_record records the raw mocap, the odometry and
both controllers' setpoints, controller/state and controller/status.

Replay: fresh mocap_ingest + controllers with the same parameters; ``bag_replay BAG
--topics /mocap/uav1/pose --clock --rate 0.5`` sends only the raw mocap, with /clock = the
recorded receive times; a second bag_record records what the fresh nodes publish.

Comparison (shadow.py's pairing rule): each recorded setpoint is paired with the replayed
setpoint(s) carrying the same odometry stamp (header.stamp = the stamp of the odometry its
tick used) and all four values are compared; the odometry is compared the same way.

What makes this exact, and what it does not cover:

* the controllers HOLD at their first odometry for the whole flight. In HOLD the law does
  not depend on the trajectory time t (a Hover at the anchor; the quadrotor core keeps no
  state), so a setpoint is a function of its odometry and the anchor only. TRACKING is not
  replayed: its t = node clock - the clock at the ``controller/start`` call, and a replay
  reproduces neither that instant nor which tick meets which odometry (the offline
  shadow, tps_sim_bridge/bags/shadow.py, feeds the recorded t instead);
* the anchor is the pose of whichever odometry is newest at a controller's first tick (a
  timing race). The plant's mocap noise is therefore 0 and the vehicle rests on the ground
  for ~1 s of sim time before the take-off: every odometry until then has the same pose,
  so the anchor is the same in both runs whichever frame wins (asserted);
* the replayed bag starts before the recording's mocap_ingest did, so the two Kalman
  filters start at different frames: at rest, on exactly repeated poses, both states are
  exactly (p, 0, 0) and the covariance converges long before the take-off;
* a frame one mocap_ingest got and the other did not (best effort: lost by the first
  recorder or by either mocap_ingest's keep-last-5 reader on this busy machine) makes the
  filters differ for a while: setpoints stamped up to 0.5 s after such a gap during the
  motion are not compared, and counted (``gaps``);
* on the timer a tick uses whichever odometry is newest, so in either run some
  odometries get no tick and others two: pairing by stamp makes the values comparable,
  but fewer recorded setpoints have a twin than with ``trigger: odometry``.
"""
import os
import re
import signal
import time

import numpy as np
import pytest

os.environ.setdefault('MAVLINK20', '1')
from pymavlink import mavutil  # noqa: E402

from support.ros_helpers import REPO, Proc  # noqa: E402
from tps_shell import stamps
from tps_sim_bridge.bags import io  # noqa: E402
from tps_sim_bridge.bags.shadow import setpoint_vector  # noqa: E402

pytestmark = pytest.mark.ros

PLANT_YAML = REPO / 'config' / 'sil_plant_quadrotor.yaml'
INGEST_YAML = REPO / 'config' / 'mocap_ingest.yaml'
CTRL_YAML = REPO / 'config' / 'controller_quadrotor.yaml'
NS_TIMER, NS_ODOM = '/uav1', '/uav1b'      # the two controllers (see start_nodes)
MOCAP, ODOM = '/mocap/uav1/pose', '/uav1/odom'
PERIOD_NS = 10_000_000                    # the plant's mocap at 100 Hz (PLANT_PARAMS)
RATE = 0.5                                # sim seconds per wall second, recording and replay
SETTLE_NS = 500_000_000                   # filter memory after a missing frame (see gaps)
TOLERANCE = 1e-6
GUIDED = 4


def controller_topics(ns):
    return [f'{ns}/setpoint/thrust_rates', f'{ns}/controller/state', f'{ns}/controller/status']


OUTPUTS = [ODOM, *controller_topics(NS_TIMER), *controller_topics(NS_ODOM)]
# the plant: MAVLink on a free port, no external nav needed (no bridge feeds it), mocap
# without noise (see the module docstring: the HOLD anchor); at half real time and 100 Hz
# mocap, so that mocap_ingest's best-effort reader (keep last 5) rarely overflows while
# its process waits for a core on this busy 2-core machine (see input gaps)
PLANT_PARAMS = ['mavlink.tcp_port:=0', 'mavlink.require_external_nav:=false',
                'mocap.position_noise_m:=0.0', 'mocap.attitude_noise_rad:=0.0',
                f'real_time_factor:={RATE}', 'mocap.rate_hz:=100.0']
# identical in the recording and the replay: sim time; the staleness timeouts widened 10x
# (a descheduled process must not look like a mocap outage: this flight is not lock-step, and
# a 0.35 s sim-time stall of the plant once made a controller leave and re-enter HOLD)
INGEST_PARAMS = ['use_sim_time:=true', 'stale_timeout_s:=1.0']
CTRL_PARAMS = ['use_sim_time:=true', 'odom_timeout_s:=1.0']
# the second controller: the same YAML, evaluated on each odometry, in its own namespace
# but on the first one's odometry
CTRL_ODOM_PARAMS = [*CTRL_PARAMS, 'trigger:=odometry', f'odom_topic:={ODOM}',
                    "tracking_lost_topics:=['/uav1/tracking_lost']", 'body_frame:=uav1/base_link']


def ros_args(params_file, params, ns=None):
    out = ['--ros-args', '--params-file', str(params_file)]
    if ns:
        out += ['-r', f'__ns:={ns}']
    for p in params:
        out += ['-p', p]
    return out


def start_nodes(console_script, env):
    """mocap_ingest and the two tps_controllers, with the same parameters in both runs."""
    return [Proc([console_script('mocap_ingest'), *ros_args(INGEST_YAML, INGEST_PARAMS)], env),
            Proc([console_script('tps_controller'),
                  *ros_args(CTRL_YAML, CTRL_PARAMS, NS_TIMER)], env),
            Proc([console_script('tps_controller'),
                  *ros_args(CTRL_YAML, CTRL_ODOM_PARAMS, NS_ODOM)], env)]


def wait_recording(rec, topics, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = rec.output_so_far()
        if all(f'bag_record: recording {t} ' in out for t in topics):
            return
        if rec.popen.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f'bag_record never recorded all of {topics}:\n{rec.output_so_far()}')


def stop_all(procs):
    outs = []
    for p in procs:
        try:
            outs.append(p.stop(signal.SIGINT, timeout=20))
        except AssertionError as err:
            outs.append(err)
    return outs


# -- the flight (MAVLink to the plant's ArduCopter emulation) ----------------------------

def command(m, cmd, *params, timeout=10.0):
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = m.recv_match(type='COMMAND_ACK', blocking=True, timeout=0.5)
        if msg is not None and msg.command == cmd:
            return msg.result
    raise AssertionError(f'no COMMAND_ACK for {cmd}')


def wait_position(m, cond, timeout):
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        p = m.recv_match(type='LOCAL_POSITION_NED', blocking=True, timeout=0.5)
        if p is not None:
            last = p
            if cond(p):
                return p
    raise AssertionError(f'the vehicle never got there; last LOCAL_POSITION_NED {last}')


def fly(port):
    """GUIDED, arm, take off to 1 m, then a position step 0.5 m east / 0.3 m north."""
    m = mavutil.mavlink_connection(f'tcp:127.0.0.1:{port}', source_system=255,
                                   source_component=190)
    try:
        assert m.wait_heartbeat(timeout=15) is not None
        m.set_mode(GUIDED)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            hb = m.recv_match(type='HEARTBEAT', blocking=True, timeout=0.5)
            if hb is not None and hb.custom_mode == GUIDED:
                break
        assert command(m, 400, 1) == 0                       # arm: ACCEPTED
        assert command(m, 22, 0, 0, 0, 0, 0, 0, 1.0) == 0    # take off to 1 m
        wait_position(m, lambda p: p.z < -0.9, 20)
        # position target, LOCAL_NED, only x y z used (type_mask: ignore vel, acc, yaw, yaw rate)
        m.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b110111111000,
                                                 0.3, 0.5, -1.0, 0, 0, 0, 0, 0, 0, 0, 0)
        wait_position(m, lambda p: p.y > 0.35, 20)
        time.sleep(0.5)
    finally:
        m.close()


# -- bags ----------------------------------------------------------------------------------

def load(bag):
    """mocap stamps; odometry by stamp (pose, twist, then the twist covariance diagonal's
    velocity and angular-rate variances); per controller: setpoints by stamp, state rows,
    statuses."""
    run = {'mocap': [], 'odom': {}, 'poses': []}
    sp_topic = {}
    for ns in (NS_TIMER, NS_ODOM):
        run[ns] = {'setpoints': {}, 'states': [], 'statuses': []}
        sp, st, status = controller_topics(ns)
        sp_topic[sp], sp_topic[st], sp_topic[status] = (ns, 'sp'), (ns, 'state'), (ns, 'status')
    topics = [t for t in (MOCAP, *OUTPUTS) if t in io.topics(bag)]
    for rec in io.read(bag, only=topics):
        m = rec.decode()
        if rec.topic == MOCAP:
            run['mocap'].append(stamps.to_ns(m.header.stamp))
            pp, q = m.pose.position, m.pose.orientation
            run['poses'].append((pp.x, pp.y, pp.z, q.x, q.y, q.z, q.w))
            continue
        if rec.topic == ODOM:
            pp, q = m.pose.pose.position, m.pose.pose.orientation
            lv, av = m.twist.twist.linear, m.twist.twist.angular
            run['odom'][stamps.to_ns(m.header.stamp)] = np.array(
                (pp.x, pp.y, pp.z, q.x, q.y, q.z, q.w, lv.x, lv.y, lv.z, av.x, av.y, av.z,
                 m.twist.covariance[0], m.twist.covariance[21]))
            continue
        ns, kind = sp_topic[rec.topic]
        c = run[ns]
        if kind == 'sp':
            c['setpoints'].setdefault(stamps.to_ns(m.header.stamp), []).append(
                np.array(setpoint_vector('thrust_rates', m)))
        elif kind == 'state':
            labels = m.layout.dim[0].label.split(',')
            c['states'].append(dict(zip(labels, (float(x) for x in m.data))))
        else:
            c['statuses'].append(m.data)
    return run


def anchors(c):
    """The distinct HOLD references (x, y, z, yaw) in controller/state."""
    return {tuple(s[k] for k in ('ref_x', 'ref_y', 'ref_z', 'yaw_ref')) for s in c['states']}


def gaps(stamps, period_ns=PERIOD_NS):
    """(last stamp before, first stamp after) for every missing frame in a stamp sequence.

    A frame that one mocap_ingest got and the other did not (lost by the first recorder,
    so never replayed, or by either mocap_ingest's best-effort reader) makes their filters
    differ. While the vehicle rests (every pose the same) the state stays exactly (p, 0, 0)
    in both and only the covariance differs (it re-converges at |eig|^2 <= 0.58 per frame);
    in motion the difference decays at |eig| <= 0.76 per frame at 100 Hz: offline, one
    frame removed from a recorded climb changed the setpoints by <= 5e-5 and by > 1e-9 for
    <= 0.2 s. So setpoints stamped within SETTLE_NS (0.5 s) after a gap that reaches the
    motion are not compared (counted as excluded_after_gaps)."""
    s = sorted(stamps)
    return [(a, b) for a, b in zip(s, s[1:]) if b - a > 1.5 * period_ns]


def excluded(stamp, windows):
    return any(a < stamp <= b + SETTLE_NS for a, b in windows)


def compare_odometry(rec, rep, windows):
    common = [s for s in sorted(set(rec['odom']) & set(rep['odom'])) if not excluded(s, windows)]
    err = np.array([np.abs(rec['odom'][s] - rep['odom'][s]) for s in common])
    cov_differs = int(np.sum(err[:, 13:].max(axis=1) > 1e-12))
    return {'pairs': len(common), 'max_error': float(err[:, :13].max()),
            'covariance_max_error': float(err[:, 13:].max()),
            'covariance_differs_in': cov_differs,
            'unpaired_recorded': len(set(rec['odom']) - set(rep['odom'])),
            'unpaired_replayed': len(set(rep['odom']) - set(rec['odom']))}


def compare_setpoints(rec_c, rep_c, windows, moving):
    """Each recorded setpoint against every replayed one with its odometry stamp."""
    out = {'recorded': sum(len(v) for v in rec_c['setpoints'].values()),
           'replayed': sum(len(v) for v in rep_c['setpoints'].values())}
    pairs, in_motion, skipped, err, worst = 0, 0, 0, np.zeros(4), (0.0, None)
    for stamp, recorded in rec_c['setpoints'].items():
        replayed = rep_c['setpoints'].get(stamp)
        if not replayed:
            continue
        if excluded(stamp, windows):
            skipped += len(recorded)
            continue
        for a in recorded:
            d = np.max([np.abs(a - b) for b in replayed], axis=0)
            err = np.maximum(err, d)
            if d.max() > worst[0]:
                worst = (float(d.max()), stamp * 1e-9, a.tolist())
            pairs += 1
            in_motion += stamp >= moving
    out.update(pairs=pairs, pairs_in_motion=in_motion, excluded_after_gaps=skipped,
               max_error=float(err.max()), max_error_per_value=err.tolist(), worst=worst,
               unpaired_recorded=out['recorded'] - pairs - skipped,
               unpaired_replayed=sum(len(v) for s, v in rep_c['setpoints'].items()
                                     if s not in rec_c['setpoints']))
    return out


def ingest_counts(bag):
    """mocap_ingest's last diagnostic of the body: frames, accepted, rejected_* ..."""
    last = {}
    for rec in io.read(bag, only=['/diagnostics']):
        for st in rec.decode().status:
            if st.name == 'mocap_ingest: uav1':
                last = {kv.key: kv.value for kv in st.values}
    return {k: v for k, v in last.items() if k in ('frames', 'accepted', 'dropouts')
            or (k.startswith('rejected_') and v != '0')}


def motion_start(run):
    """Stamp (ns) of the first raw mocap pose that differs from the first one."""
    first = run['poses'][0]
    moved = [s for s, p in zip(run['mocap'], run['poses']) if p != first]
    assert moved, 'the vehicle never moved'
    return min(moved)


# -- the test --------------------------------------------------------------------------------

def test_replayed_mocap_reproduces_the_recorded_setpoints(tmp_path, ros_env, console_script):
    wall0 = time.monotonic()
    env = ros_env
    bag, replay_bag = tmp_path / 'flight', tmp_path / 'replayed'

    # ---- record a live flight --------------------------------------------------------
    plant = Proc([console_script('sil_plant'), *ros_args(PLANT_YAML, PLANT_PARAMS)], env)
    rec = Proc([console_script('bag_record'), '-o', bag, '--use-sim-time', MOCAP, *OUTPUTS,
                '/diagnostics'], env)
    procs = [plant]
    try:
        assert plant.wait_for_text('MAVLink TCP', 30), plant.output_so_far()
        port = int(re.search(r'MAVLink TCP 127\.0\.0\.1:(\d+)', plant.output_so_far()).group(1))
        wait_recording(rec, [MOCAP], 30)       # the recorder has the mocap before ingest starts
        nodes = start_nodes(console_script, env)
        procs += nodes
        wait_recording(rec, OUTPUTS, 40)
        for ctrl in nodes[1:]:
            assert ctrl.wait_for_text('status: HOLD output=on', 30), ctrl.output_so_far()
        time.sleep(2.0)                        # at rest: the filters settle on repeated poses
        fly(port)
    finally:
        rec_out = rec.stop(signal.SIGINT, timeout=30)
        stop_all(procs)
    assert (bag / 'metadata.yaml').is_file(), rec_out.stdout + rec_out.stderr
    record_wall = time.monotonic() - wall0

    # ---- replay the raw mocap into fresh nodes -----------------------------------------
    rec2 = Proc([console_script('bag_record'), '-o', replay_bag, '--use-sim-time', *OUTPUTS,
                 '/diagnostics'], env)
    nodes = start_nodes(console_script, env)
    try:
        wait_recording(rec2, OUTPUTS, 40)      # every publisher is up and discovered
        time.sleep(1.0)                        # ... and the controllers' odometry readers match
        replay = Proc([console_script('bag_replay'), bag, '--topics', MOCAP, '--clock',
                       '--rate', str(RATE), '--wait-for-subscribers', '30'], env)
        r = replay.wait(120)
        assert r.returncode == 0, r.stdout + r.stderr
        time.sleep(1.0)                        # the last setpoints reach the recorder
    finally:
        rec2_out = rec2.stop(signal.SIGINT, timeout=30)
        stop_all(nodes)
    assert (replay_bag / 'metadata.yaml').is_file(), rec2_out.stdout + rec2_out.stderr

    # ---- compare --------------------------------------------------------------------
    recorded, replayed = load(bag), load(replay_bag)
    moving = motion_start(recorded)
    # frames one side's mocap_ingest saw and the other did not: lost by the first
    # recorder (never replayed) or by either mocap_ingest (a gap in its odometry)
    first = max(min(recorded['odom']), min(replayed['odom']))
    windows = sorted(g for g in gaps(recorded['mocap']) + gaps(recorded['odom'])
                     + gaps(replayed['odom']) if g[1] > first and g[1] + SETTLE_NS >= moving)
    odom = compare_odometry(recorded, replayed, windows)
    res = {ns: compare_setpoints(recorded[ns], replayed[ns], windows, moving)
           for ns in (NS_TIMER, NS_ODOM)}
    wall = time.monotonic() - wall0
    print(f'\nnode replay: wall {wall:.1f} s (recording {record_wall:.1f} s), moving from '
          f'{moving * 1e-9:.3f} s, input gaps reaching the motion {windows}, all: '
          f'{[gaps(r[k]) for r in (recorded, replayed) for k in ("mocap", "odom")]}\n'
          f'odometry: {odom}\nmocap_ingest diagnostics: recording {ingest_counts(bag)}, '
          f'replay {ingest_counts(replay_bag)}')
    for ns, x in res.items():
        print(f'{ns}: {x}')
    print(rec_out.stdout + rec2_out.stdout + r.stdout)

    for ns in (NS_TIMER, NS_ODOM):
        for run in (recorded, replayed):   # HOLD at the first odometry, nothing else
            # (the IDLE status before it is latched with depth 1: a recorder that subscribes
            # after the HOLD one only gets that)
            flying = [x for x in run[ns]['statuses'] if not x.startswith('IDLE output=off')]
            assert len(flying) == 1 and flying[0].startswith('HOLD output=on: first odometry'), \
                run[ns]['statuses']
        assert anchors(recorded[ns]) == anchors(replayed[ns]) and len(anchors(recorded[ns])) == 1
    # the flight is not trivial: take-off to 1 m, then 0.5 m east and 0.3 m north, thrust and rates vary
    pos = np.array([v[:3] for v in recorded['odom'].values()])
    assert np.ptp(pos[:, 2]) > 0.9 and np.ptp(pos[:, 0]) > 0.35 and np.ptp(pos[:, 1]) > 0.2, \
        np.ptp(pos, axis=0)
    sps = np.array([a for v in recorded[NS_ODOM]['setpoints'].values() for a in v])
    assert np.ptp(sps[:, 0]) > 0.5 and np.ptp(sps[:, 1:3], axis=0).min() > 0.05, np.ptp(sps, axis=0)

    # mocap_ingest: the same odometry (pose and twist) for the same frames
    assert odom['max_error'] <= TOLERANCE, odom
    # the controllers: the same setpoint for the same odometry, every value within 1e-6
    for ns, x in res.items():
        assert x['max_error'] <= TOLERANCE, (ns, x)
        assert x['pairs_in_motion'] >= 200, (ns, x)
    # how many are compared: on an idle machine every recorded setpoint of the controller
    # evaluated on each odometry (/uav1b), and 90-95 % of the timer's (/uav1: a tick uses
    # whichever odometry is newest, so some odometries get no tick in one run or the
    # other). On this shared 2-core machine under load mocap_ingest's best-effort reader
    # (keep last 5) misses bursts of frames in either run; each costs SETTLE_NS of
    # comparisons (measured: 63-78 % compared for /uav1b, 55-70 % for /uav1). The bounds
    # keep the comparison from being vacuous without failing on a busy machine.
    assert odom['pairs'] >= 0.5 * len(recorded['odom']), odom
    assert res[NS_ODOM]['pairs'] >= 0.5 * res[NS_ODOM]['recorded'], res[NS_ODOM]
    assert res[NS_TIMER]['pairs'] >= 0.4 * res[NS_TIMER]['recorded'], res[NS_TIMER]
