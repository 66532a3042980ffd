"""MAVLink 2 signing and source filtering of mavlink_bridge (a separate process).

The SIL plant's emulation has no signing parameter, so the autopilot side here is a
pymavlink connection that signs with the shared key (pymavlink's own MAVLink 2 signing,
the real protocol); the intruder is a second, unsigned pymavlink connection sending
HEARTBEATs and COMMAND_LONG disarm with the autopilot's system id."""
import os
import time

import pytest

from support.bridge_harness import BRIDGE_YAML, Client, _cmd, free_udp_port
from support.ros_helpers import Proc

os.environ.setdefault('MAVLINK20', '1')
from pymavlink import mavutil  # noqa: E402

pytestmark = pytest.mark.ros
KEY = bytes(range(32))


def _bridge(env, console_script, port, extra=()):
    return Proc(_cmd(console_script('mavlink_bridge'), BRIDGE_YAML,
                     [f'connection.url:=udpin:127.0.0.1:{port}', 'thrust.max_thrust_n:=28.29',
                      'extnav.enabled:=false', 'diagnostics_period_s:=0.2', *extra], ns='/uav1'), env)


def _pump(conns, seconds, cli):
    """Each conn sends a heartbeat (and a disarm if flagged) at 20 Hz; reads what comes back."""
    got = {id(c): [] for c, _ in conns}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for c, intruder in conns:
            c.mav.heartbeat_send(2, 3, 81, 4, 4)
            if intruder:
                c.mav.command_long_send(255, 191, 400, 0, 0, 21196, 0, 0, 0, 0, 0)
            while (m := c.recv_msg()) is not None:
                got[id(c)].append(m)
        cli.spin(0.05)
    return got


def test_signing_rejects_and_counts_an_unsigned_intruder(ros_env, console_script, tmp_path):
    key_file = tmp_path / 'key'
    key_file.write_text(KEY.hex() + '\n')
    key_file.chmod(0o600)
    port = free_udp_port()
    bridge = _bridge(ros_env, console_script, port, [f'signing.key_file:={key_file}'])
    cli = Client(int(ros_env['ROS_DOMAIN_ID']))
    autopilot = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=1, source_component=1)
    autopilot.setup_signing(KEY, sign_outgoing=True, allow_unsigned_callback=lambda mav, mid: False)
    intruder = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=1, source_component=1)
    try:
        assert cli.wait_for(lambda: bridge.popen.poll() is None and 'signing' in cli.diag, 20), bridge.output_so_far()
        got = _pump([(autopilot, False), (intruder, True)], 4.0, cli)
        assert cli.wait_for(lambda: int(cli.diag['signature_rejected']) > 100, 5), cli.diag
        d = cli.diag
        assert d['signing'] == 'True' and d['link'] == 'LINK_OK', d
        # every unsigned intruder message rejected (two per round), none accepted as data
        assert int(d['signature_rejected']) == int(d['bad_data'])
        # what the bridge sends is signed with the key: the autopilot side accepted it
        hb = [m for m in got[id(autopilot)] if m.get_type() == 'HEARTBEAT']
        assert hb and all(m._signed for m in hb)
        assert key_file.read_text().strip() not in bridge.output_so_far()
    finally:
        autopilot.close()
        intruder.close()
        cli.close()
        bridge.stop()


def test_without_signing_foreign_system_ids_are_ignored_and_counted(ros_env, console_script):
    port = free_udp_port()
    bridge = _bridge(ros_env, console_script, port)
    cli = Client(int(ros_env['ROS_DOMAIN_ID']))
    autopilot = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=1, source_component=1)
    stranger = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=42, source_component=1)
    try:
        assert cli.wait_for(lambda: 'signing' in cli.diag, 20), bridge.output_so_far()
        _pump([(autopilot, False), (stranger, True)], 3.0, cli)
        assert cli.wait_for(lambda: int(cli.diag['foreign_sysid_ignored']) > 60, 5), cli.diag
        assert cli.diag['link'] == 'LINK_OK' and cli.diag['armed'] == 'False'
    finally:
        autopilot.close()
        stranger.close()
        cli.close()
        bridge.stop()


def test_bad_key_file_stops_at_startup_naming_the_parameter(ros_env, console_script, tmp_path):
    bad = tmp_path / 'key'
    bad.write_text('not a key')
    r = _bridge(ros_env, console_script, free_udp_port(), [f'signing.key_file:={bad}']).wait(30)
    assert r.returncode == 2
    assert "invalid parameter 'signing.key_file'" in r.stderr and 'not a key' not in r.stderr


def test_missing_mass_stops_at_startup(ros_env, console_script, tmp_path):
    yaml = tmp_path / 'b.yaml'
    yaml.write_text('/**:\n  ros__parameters:\n    thrust.max_thrust_n: 28.0\n')
    cmd = [str(console_script('mavlink_bridge')), '--ros-args', '--params-file', str(yaml)]
    r = Proc(cmd, ros_env).wait(30)
    assert r.returncode == 2 and "invalid parameter 'vehicle_mass_kg': missing" in r.stderr, r.stderr
