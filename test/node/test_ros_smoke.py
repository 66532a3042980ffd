"""ROS 2 smoke tests: two ``tps_ping`` console-script processes talk over DDS (loopback)."""

import signal
import time

import pytest
import yaml

from support.ros_helpers import PING_YAML, Proc, ping_cmd, summary_line
from tps_sim_bridge.nodes.ping import EXIT_BAD_PARAMETER, EXIT_NO_DISCOVERY, parse_summary

pytestmark = pytest.mark.ros


def _yaml_params():
    return yaml.safe_load(PING_YAML.read_text())['/**']['ros__parameters']


def test_ping_yaml_applies_to_any_node():
    params = _yaml_params()
    assert params['role'] == 'ping'
    assert params['count'] > 0 and 0 < params['rate_hz'] <= 1000


def test_ping_pong_round_trip(ros_env, console_script):
    n = _yaml_params()['count']
    exe = console_script('tps_ping')
    pong = Proc(ping_cmd(exe, role='pong'), ros_env)
    try:
        ping = Proc(ping_cmd(exe, role='ping'), ros_env).wait(timeout=30)
    finally:
        pong_result = pong.stop(signal.SIGTERM)
    assert ping.returncode == 0, ping.stderr
    s = parse_summary(summary_line(ping.stdout))
    assert (s['sent'], s['received'], s['lost'], s['corrupt']) == (n, n, 0, 0)
    assert 0 < s['rtt_median_ms'] <= s['rtt_p99_ms'] <= s['rtt_max_ms'] < 1000
    assert 'ping=/uav1/ping pong=/uav1/pong' in ping.stderr   # -r __ns:=/uav1 applied
    # pong shuts down cleanly on SIGTERM and echoed every ping
    assert pong_result.returncode == 0, pong_result.stderr
    assert f'echoed={n}' in pong_result.stdout


def test_other_namespace_does_not_answer(ros_env, console_script):
    exe = console_script('tps_ping')
    pong = Proc(ping_cmd(exe, role='pong', ns='/uav1'), ros_env)
    try:
        ping = Proc(ping_cmd(exe, role='ping', ns='/uav2',
                             params=['discovery_timeout_s:=2.0']), ros_env).wait(timeout=30)
    finally:
        pong.stop()
    assert ping.returncode == EXIT_NO_DISCOVERY
    assert 'no pong matched on /uav2/ping' in ping.stderr
    assert parse_summary(summary_line(ping.stdout))['sent'] == 0


def test_sigint_ends_endless_ping_with_summary(ros_env, console_script):
    exe = console_script('tps_ping')
    pong = Proc(ping_cmd(exe, role='pong'), ros_env)
    ping = Proc(ping_cmd(exe, role='ping', params=['count:=0', 'rate_hz:=50.0']), ros_env)
    try:
        assert ping.wait_for_text('pong matched', timeout=15), ping.output_so_far()
        time.sleep(0.5)                              # ~25 pings at 50 Hz
        assert ping.popen.poll() is None, 'count:=0 must keep pinging until signalled'
        result = ping.stop(signal.SIGINT)
    finally:
        ping.kill()
        pong.stop()
    assert result.returncode == 0, result.stderr
    s = parse_summary(summary_line(result.stdout))
    assert s['sent'] > 0 and s['received'] == s['sent'] and s['lost'] == 0


@pytest.mark.parametrize('override, name', [
    ('role:=bogus', 'role'),
    ('rate_hz:=-1.0', 'rate_hz'),
    ('rate_hz:=0.0', 'rate_hz'),
    ('rate_hz:=5', 'rate_hz'),            # an integer where a double is declared
    ('count:=-1', 'count'),
    ('topic_prefix:=a b', 'topic_prefix'),
    ('discovery_timeout_s:=0.0', 'discovery_timeout_s'),
])
def test_bad_parameter_fails_start_up(ros_env, console_script, override, name):
    cmd = ping_cmd(console_script('tps_ping'), params=[override])
    r = Proc(cmd, ros_env).wait(timeout=20)
    assert r.returncode == EXIT_BAD_PARAMETER, (r.stdout, r.stderr)
    assert f"invalid parameter '{name}'" in r.stderr
    assert 'summary' not in r.stdout
