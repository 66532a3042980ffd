"""tps_compose: several nodes in one process on one executor, each with its own parameter file
and namespace, behaving as the separate processes do (real DDS on loopback)."""
from __future__ import annotations

import signal

import pytest

from support.controller_ros import NS, QUAD_YAML, REPO, Harness
from support.ros_helpers import Proc
from test_controller_node import DT, T0, check_against_core, fly, started

pytestmark = pytest.mark.ros
MOCAP_YAML = REPO / 'config' / 'mocap_ingest.yaml'


def test_composed_controller_matches_the_core_beside_mocap_ingest(ros_env, console_script, tmp_path):
    # mocap_ingest tracks another body here: its (true) tracking_lost must not hold the controller
    other = tmp_path / 'mocap.yaml'
    other.write_text(MOCAP_YAML.read_text().replace('bodies: [uav1]', 'bodies: [box]')
                     .replace('output_namespaces: [uav1]', 'output_namespaces: [box]')
                     .replace('      uav1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]', '      box: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]'))
    cmd = [str(console_script('tps_compose')), '--node', 'tps_controller', str(QUAD_YAML), NS,
           '--node', 'mocap_ingest', str(other), '--ros-args', '-p', 'use_sim_time:=true']
    proc = Proc(cmd, ros_env)
    h = Harness(int(ros_env['ROS_DOMAIN_ID']), 'thrust_rates')
    try:
        h.wait_for_discovery(timeout=20.0)
        assert proc.popen.poll() is None, proc.output_so_far()
        def names():
            return {(ns, n) for n, ns in h.node.get_node_names_and_namespaces()}
        assert h.spin_until(lambda: {('/uav1', 'tps_controller'), ('/', 'mocap_ingest')} <= names(), 15.0), names()
        h.hold_clock(T0 - DT)
        sent = {}
        t0 = started(h, sent)
        fly(h, 2, 60, sent)
        h.spin(0.2)
        assert check_against_core(h, 'thrust_rates', sent, t0) >= 40
    finally:
        h.close()
        result = proc.stop(signal.SIGINT)
    assert result.returncode == 0, result.stderr
    assert 'executor events, 2 node(s) in this process' in result.stderr


def test_a_bad_parameter_of_any_composed_node_stops_it_naming_the_parameter(ros_env, console_script, tmp_path):
    bad = tmp_path / 'mocap.yaml'
    bad.write_text(MOCAP_YAML.read_text().replace('max_speed: 10.0', 'max_speed: -1.0'))
    cmd = [str(console_script('tps_compose')), '--node', 'tps_controller', str(QUAD_YAML), NS,
           '--node', 'mocap_ingest', str(bad)]
    result = Proc(cmd, ros_env).wait(30)
    assert result.returncode == 2
    assert "invalid parameter 'max_speed'" in result.stderr, result.stderr


@pytest.mark.parametrize('args, text', [
    (['--node', 'sil_plant', 'x.yaml'], 'not composable'),
    (['--node', 'tps_controller'], 'needs EXECUTABLE PARAMS_FILE'),
    (['--node', 'tps_controller', 'x.yaml', 'uav1'], "must start with '/'"),
])
def test_bad_command_lines_are_refused(ros_env, console_script, args, text):
    result = Proc([str(console_script('tps_compose')), *args], ros_env).wait(30)
    assert result.returncode == 2 and text in result.stderr, result.stderr
