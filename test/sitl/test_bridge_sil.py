"""mavlink_bridge against the sil_plant autopilot emulation over real UDP MAVLink, with
mocap_ingest providing the external navigation (separate processes, real DDS)."""
import math

import pytest

from support.bridge_harness import GOOD_AUTOPILOT, LOCK_STEP, Client, Sil, UdpRelay, free_udp_port

pytestmark = pytest.mark.ros


@pytest.fixture
def sil_factory(ros_env, console_script):
    made = []

    def make(**kw):
        sil = Sil(ros_env, console_script, **kw)
        cli = Client(int(ros_env['ROS_DOMAIN_ID']))
        made.append((sil, cli))
        return sil, cli
    yield make
    for sil, cli in made:
        cli.close()
        sil.close()


def _ready(cli, sil):
    assert cli.wait_for(lambda: cli.mode is not None, 30), sil.output('bridge') + sil.output('plant')
    assert cli.wait_for(lambda: int(cli.diag.get('extnav_sent', '0')) > 20, 20), cli.diag


def _hold(cli, tries: int = 10):
    """controller/hold, asked again while refused (up to ~3 s): right after a take-off on a
    busy machine one odometry gap can make it refuse 'cannot hold: odometry stale'. The last
    answer is returned, refusal message included."""
    for _ in range(tries):
        ok, msg = cli.call('controller/hold')
        if ok:
            return ok, msg
        print(f'controller/hold refused, asking again: {msg}')
        cli.spin(0.3)
    return ok, msg


def test_refusal_guid_options_clear_names_the_parameter(sil_factory):
    sil, cli = sil_factory(plant_params=('ardupilot.ATC_ANGLE_BOOST:=0.0',))   # GUID_OPTIONS 0
    _ready(cli, sil)
    assert cli.call('mavlink/set_mode/guided')[0]
    ok, msg = cli.call('mavlink/arm')
    assert not ok
    assert 'GUID_OPTIONS = 0: needs bit 3 set (value 8)' in msg
    assert cli.armed is False


def test_arm_takeoff_land_disarm(sil_factory):
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT)
    _ready(cli, sil)
    assert cli.call('mavlink/set_mode/guided') == (True, 'set mode GUIDED: ACCEPTED')
    ok, msg = cli.call('mavlink/arm')
    assert ok, msg
    assert cli.wait_for(lambda: cli.armed is True, 5)
    ok, msg = cli.call('mavlink/takeoff')
    assert ok, msg
    assert cli.wait_for(lambda: cli.truth and cli.truth[-1][3] > 0.9, 20), cli.truth[-1:]
    ok, msg = cli.call('mavlink/land')
    assert ok, msg
    assert cli.wait_for(lambda: cli.armed is False, 30), (cli.truth[-1:], sil.output('plant')[-2000:])
    assert cli.truth[-1][3] < 0.05


def _fly_circle(sil, cli, seconds=40.0):
    """GUIDED, arm, take off, hold, circle, land through the controller, LAND, disarm.
    Returns the ground-truth samples of the last 10 s (sim time) of the circle."""
    _ready(cli, sil)
    assert cli.call('mavlink/set_mode/guided')[0]
    ok, msg = cli.call('mavlink/arm')
    assert ok, msg
    ok, msg = cli.call('mavlink/takeoff')
    assert ok, msg
    # re-anchor the controller's hold (it first held where it saw the vehicle: the ground)
    # while ArduPilot's take-off still climbs: the bridge withholds setpoints until the
    # take-off has reached 0.95 m and slowed down, so no ground-anchored setpoint gets through
    assert cli.wait_for(lambda: cli.truth and cli.truth[-1][3] > 0.3, 20), cli.truth[-1:]
    ok, msg = _hold(cli)
    assert ok, msg
    assert cli.wait_for(lambda: int(cli.diag.get('setpoints_sent', '0')) > 200, 15), cli.diag
    assert cli.truth[-1][3] > 0.25, (cli.truth[-1], cli.diag, sil.output('bridge')[-3000:])
    ok, msg = cli.call('controller/start')
    assert ok, msg
    t0 = cli.truth[-1][0]
    assert cli.wait_for(lambda: cli.truth[-1][0] >= t0 + seconds, 3 * seconds), cli.truth[-1]
    window = [s for s in cli.truth if s[0] >= t0 + seconds - 10.0]
    assert cli.diag.get('failsafe') == 'ACTIVE', cli.diag
    # forwarded at the controller's 200 Hz (minus the take-off wait): the diagnostics count
    assert int(cli.diag['setpoints_sent']) > 150 * seconds, cli.diag
    ok, msg = cli.call('controller/land')
    assert ok, msg
    assert cli.wait_for(lambda: cli.truth[-1][3] < 0.1, 20), cli.truth[-1]
    ok, msg = cli.call('mavlink/land')
    assert ok, msg
    assert cli.wait_for(lambda: cli.armed is False, 30), sil.output('plant')[-2000:]
    return window


def _circle_errors(window):
    radial = [abs(math.hypot(x, y) - 1.0) for _, x, y, _ in window]
    vertical = [abs(z - 1.0) for *_, z in window]
    return max(radial), max(vertical)


@pytest.mark.parametrize('path,level', [('rates', 'thrust_rates'), ('attitude', 'force'), ('accel', 'force')])
def test_circle_through_the_plant(sil_factory, path, level):
    # lock-step (the SITL scenarios' mode): the errors do not depend on how busy the machine
    # is -- paced by the wall clock alone a loaded run once reached 0.156 m at the force level
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT + LOCK_STEP, bridge_params=(f'setpoint_path:={path}',),
                           controller=(f'output_level:={level}',))
    window = _fly_circle(sil, cli)
    radial, vertical = _circle_errors(window)
    print(f'circle {path}: max radial error {radial:.3f} m, max altitude error {vertical:.3f} m '
          f'over {window[-1][0] - window[0][0]:.1f} s')
    assert radial < 0.15 and vertical < 0.15


def test_refusal_without_external_nav(sil_factory):
    # the odometry never reaches the bridge: mocap_ingest listens to a body nobody publishes
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT)
    sil.procs['mocap'].stop()
    assert cli.wait_for(lambda: cli.mode is not None, 30), sil.output('bridge')
    cli.spin(1.0)
    assert cli.call('mavlink/set_mode/guided')[0]
    ok, msg = cli.call('mavlink/arm')
    assert not ok and cli.armed is False
    assert 'external navigation = never sent: needs a message within 0.5 s' in msg, msg


def test_refusal_partial_rate_bits_bridge_and_plant(sil_factory):
    """The bridge refuses to encode a partial rate mask; one sent raw to the plant (a second
    pymavlink client on its TCP port) makes it stop GUIDED with the reason in its log."""
    import re
    from pymavlink import mavutil
    from tps_sim_bridge.mavlink import setpoints
    with pytest.raises(setpoints.SetpointError, match='type_mask 129: rate bits 0b001 partially set'):
        setpoints.check_attitude_mask(129)
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT)
    _ready(cli, sil)
    assert cli.call('mavlink/set_mode/guided')[0]
    port = int(re.search(r'MAVLink TCP 127.0.0.1:(\d+)', sil.output('plant')).group(1))
    raw = mavutil.mavlink_connection(f'tcp:127.0.0.1:{port}', source_system=255, source_component=190)
    try:
        raw.mav.set_attitude_target_send(0, 1, 1, 129, [1, 0, 0, 0], 0.1, 0.0, 0.0, 0.5)
        assert sil.procs['plant'].wait_for_text('body-rate ignore bits mixed', 10), sil.output('plant')
    finally:
        raw.close()


def _hover_with_controller(sil, cli):
    _ready(cli, sil)
    assert cli.call('mavlink/set_mode/guided')[0]
    ok, msg = cli.call('mavlink/arm')
    assert ok, msg
    assert cli.call('mavlink/takeoff')[0]
    assert cli.wait_for(lambda: cli.truth and cli.truth[-1][3] > 0.5, 20), cli.truth[-1:]
    ok, msg = _hold(cli)
    assert ok, msg
    assert cli.wait_for(lambda: int(cli.diag.get('setpoints_sent', '0')) > 400, 20), cli.diag
    assert cli.diag['failsafe'] == 'ACTIVE', cli.diag
    settle = _sim_wait(cli, 4.0)                   # reach the hold anchor
    assert max(z for *_, z in settle[-100:]) - min(z for *_, z in settle[-100:]) < 0.05
    # and stop there: a fault test starts from a hover, not from the end of a descent
    assert cli.wait_for(lambda: abs(cli.truth[-1][3] - cli.truth[-101][3]) < 0.005, 60), cli.truth[-1]


def _sim_wait(cli, seconds):
    t0 = cli.truth[-1][0]
    assert cli.wait_for(lambda: cli.truth[-1][0] >= t0 + seconds, 4 * seconds + 5)
    return [s for s in cli.truth if s[0] >= t0]


def test_setpoint_stream_stops_plant_holds_position(sil_factory):
    """The controller dies mid-hover: the bridge stops forwarding and sends one position hold at
    the mocap position, and the plant's GUIDED position controller holds there (without it the
    last thrust+rate target acts open loop for GUID_TIMEOUT = 3 s: a 0.3 m sink was seen)."""
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT, controller=('output_level:=thrust_rates',))
    _hover_with_controller(sil, cli)
    sil.procs['controller'].stop()                 # the setpoint stream ends
    assert cli.wait_for(lambda: any('ACTIVE -> SETPOINT_STALE' in f for f in cli.failsafe), 10), cli.failsafe
    after = _sim_wait(cli, 8.0)                    # well past GUID_TIMEOUT = 3 s
    assert sil.procs['bridge'].wait_for_text('sent a position hold at', 5), sil.output('bridge')[-2000:]
    assert cli.wait_for(lambda: int(cli.diag.get('holds_sent', '0')) >= 3, 5), cli.diag   # repeated
    _, x0, y0, z0 = after[0]
    drift = max(math.hypot(x - x0, y - y0) for _, x, y, _ in after)
    sink = max(abs(z - z0) for *_, z in after)
    print(f'stale hold: max horizontal drift {drift * 1e3:.1f} mm, max altitude change {sink * 1e3:.1f} mm, '
          f'max tilt {math.degrees(max(a for t, a in cli.tilts if t >= after[0][0])):.2f} deg over 8 s')
    assert drift < 0.1 and sink < 0.05, (drift, sink)
    assert max(a for t, a in cli.tilts if t >= after[0][0]) < math.radians(3.0)
    assert cli.armed is True and cli.mode == 'GUIDED'
    assert not any('LAND' in f for f in cli.failsafe), cli.failsafe


def test_setpoint_stream_stops_holds_lost_plant_levels_after_guid_timeout(sil_factory):
    """The fallback, and the fault as the issue states it: a link that loses every
    SET_POSITION_TARGET_LOCAL_NED (the bridge repeats its hold every 0.5 s) leaves the last
    thrust+rate target acting until GUID_TIMEOUT = 3 s; then the plant levels the vehicle
    (ModeGuided::angle_control_run: roll = pitch = 0 at the target yaw, climb rate 0) and, with
    no horizontal control in that submode, coasts at the speed the open-loop seconds gave it.
    The bridge's fence is widened here: at up to 1.5 m/s that coast left the default +-3 m box
    in some runs 1.1-1.4 s after GUID_TIMEOUT, and the fence rung's LAND then braked at up to
    19 deg (issue #11: the 4-17 deg first taken for a failed levelling)."""
    bridge_port, relay_port = free_udp_port(), free_udp_port()
    relay = UdpRelay(relay_port, bridge_port, drop_msgids={84})
    try:
        sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT, controller=('output_level:=thrust_rates',),
                               bridge_params=('fence.min:=[-50.0, -50.0, -0.5]', 'fence.max:=[50.0, 50.0, 3.0]'),
                               bridge_port=bridge_port, plant_udp_port=relay_port)
        _hover_with_controller(sil, cli)
        sil.procs['controller'].stop()
        assert cli.wait_for(lambda: any('ACTIVE -> SETPOINT_STALE' in f for f in cli.failsafe), 10), cli.failsafe
        after = _sim_wait(cli, 4.5)
        t0, x0, y0, z0 = after[0]
        open_loop = [a for t, a in cli.tilts if t0 <= t < t0 + 3.0]
        levelled = [a for t, a in cli.tilts if t0 + 3.5 <= t <= t0 + 4.5]
        coast = [s for s in after if s[0] >= t0 + 3.5]
        speed = math.hypot(coast[-1][1] - coast[0][1], coast[-1][2] - coast[0][2]) / (coast[-1][0] - coast[0][0])
        print(f'holds lost: {relay.dropped_ids} dropped; from z {z0:.2f} m until GUID_TIMEOUT tilt up to '
              f'{math.degrees(max(open_loop)):.2f} deg, altitude change '
              f'{max(abs(z - z0) for t, *_, z in after if t < t0 + 3.0) * 1e3:.0f} mm; '
              f'after it tilt up to {math.degrees(max(levelled)):.2f} deg, coasting at {speed:.2f} m/s; '
              f'horizontal drift over 4.5 s {max(math.hypot(x - x0, y - y0) for _, x, y, _ in after):.2f} m')
        assert relay.dropped_ids >= 3                 # the hold went out, repeated, and was lost
        assert levelled and max(levelled) < math.radians(2.0)
        assert min(z for *_, z in after) > 0.05       # still in the air
        # the window measured GUID_TIMEOUT's levelling, not a failsafe LAND's braking
        assert cli.mode == 'GUIDED' and not any('LAND' in f for f in cli.failsafe), (cli.mode, cli.failsafe)
    finally:
        relay.close()


def test_mocap_lost_commands_land(sil_factory):
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT, controller=('output_level:=thrust_rates',))
    _hover_with_controller(sil, cli)
    sil.procs['mocap'].stop()                      # odometry ends: no mocap
    assert cli.wait_for(lambda: cli.mode == 'LAND', 10), (cli.failsafe, cli.mode)
    # the transition is on its own topic: it may arrive after the mode
    assert cli.wait_for(lambda: any('-> LAND (no mocap odometry' in f and 'command LAND' in f
                                    for f in cli.failsafe), 5), cli.failsafe
    assert cli.wait_for(lambda: cli.armed is False, 40), (cli.truth[-1], sil.output('plant')[-1500:])
    assert cli.truth[-1][3] < 0.05


def test_link_cut_for_two_seconds_and_restored(sil_factory):
    bridge_port, relay_port = free_udp_port(), free_udp_port()
    relay = UdpRelay(relay_port, bridge_port)
    try:
        sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT, controller=('output_level:=thrust_rates',),
                               bridge_port=bridge_port, plant_udp_port=relay_port,
                               bridge_params=('failsafe.link_timeout_s:=1.0',))
        _hover_with_controller(sil, cli)
        z0 = cli.truth[-1][3]
        relay.cut = True
        assert cli.wait_for(lambda: any('LINK_OK -> LINK_LOST' in f for f in cli.failsafe), 5), cli.failsafe
        cli.spin(2.0 - 1.0)                        # 2 s of cut in all
        relay.cut = False
        assert cli.wait_for(lambda: any('LINK_LOST -> LINK_OK' in f for f in cli.failsafe), 5), cli.failsafe
        assert relay.dropped > 50
        sent = int(cli.diag['setpoints_sent'])
        assert cli.wait_for(lambda: int(cli.diag['setpoints_sent']) > sent + 200, 10), cli.diag
        assert abs(cli.truth[-1][3] - z0) < 0.2 and cli.armed is True and cli.mode == 'GUIDED'
        # (sequence-gap loss cannot show here: the emulation packs every message with seq 0)
    finally:
        relay.close()
