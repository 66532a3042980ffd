"""tps_controller as a separate console-script process, talking DDS over loopback to the test.

The test drives /clock (use_sim_time) and odometry, and checks that the setpoints equal the
core controller's output for the same state and time to 1e-9; bad parameters end the
process with exit code 2 and a message naming the parameter.
"""
from __future__ import annotations

import signal

import pytest

from support.controller_ros import NS, QUAD_YAML, Harness
from support.ros_helpers import Proc
from test_controller_node import DT, T0, check_against_core, fly, started
from tps_control.node import EXIT_BAD_PARAMETER

pytestmark = pytest.mark.ros


def controller_cmd(exe, *overrides):
    cmd = [str(exe), '--ros-args', '--params-file', str(QUAD_YAML), '-r', f'__ns:={NS}']
    for o in overrides:
        cmd += ['-p', o]
    return cmd


def test_process_setpoints_match_the_core(ros_env, console_script):
    proc = Proc(controller_cmd(console_script('tps_controller'), 'use_sim_time:=true'), ros_env)
    h = Harness(int(ros_env['ROS_DOMAIN_ID']), 'thrust_rates')
    try:
        h.wait_for_discovery(timeout=20.0)
        assert proc.popen.poll() is None, proc.output_so_far()
        h.hold_clock(T0 - DT)
        sent = {}
        t0 = started(h, sent)
        fly(h, 2, 60, sent)
        h.spin(0.2)
        assert check_against_core(h, 'thrust_rates', sent, t0) >= 40
        assert h.requests == ['NONE']
    finally:
        h.close()
        result = proc.stop(signal.SIGINT)
    assert result.returncode == 0, result.stderr
    assert 'status: TRACKING output=on: started the trajectory' in result.stderr


@pytest.mark.parametrize('override, name', [
    ('mass:=0.0', 'mass'),
    ('trajectory.period:=10', 'trajectory.period'),     # INTEGER where a DOUBLE is declared
    ('trajectory.radius:=4.0', 'trajectory'),           # leaves the geofence
    ('thrust_max:=10.0', 'thrust_max'),                 # below the hover thrust 14.1 N
])
def test_process_bad_parameter_exits_naming_it(ros_env, console_script, override, name):
    result = Proc(controller_cmd(console_script('tps_controller'), override), ros_env).wait(30)
    assert result.returncode == EXIT_BAD_PARAMETER
    assert f"tps_controller: invalid parameter '{name}':" in result.stderr, result.stderr


def test_process_without_parameters_names_the_first_missing(ros_env, console_script):
    result = Proc([str(console_script('tps_controller'))], ros_env).wait(30)
    assert result.returncode == EXIT_BAD_PARAMETER
    assert "invalid parameter 'system': missing" in result.stderr
