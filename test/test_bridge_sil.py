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
