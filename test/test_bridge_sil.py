"""mavlink_bridge against the sil_plant autopilot emulation over real UDP MAVLink, with
mocap_ingest providing the external navigation (separate processes, real DDS)."""
import math

import pytest

from bridge_harness import GOOD_AUTOPILOT, Client, Sil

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
    ok, msg = cli.call('controller/hold')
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


@pytest.mark.parametrize('path,level', [('rates', 'thrust_rates'), ('attitude', 'force')])
def test_circle_through_the_plant(sil_factory, path, level):
    sil, cli = sil_factory(plant_params=GOOD_AUTOPILOT, bridge_params=(f'setpoint_path:={path}',),
                           controller=(f'output_level:={level}',))
    window = _fly_circle(sil, cli)
    radial, vertical = _circle_errors(window)
    print(f'circle {path}: max radial error {radial:.3f} m, max altitude error {vertical:.3f} m '
          f'over {window[-1][0] - window[0][0]:.1f} s')
    assert radial < 0.15 and vertical < 0.15
