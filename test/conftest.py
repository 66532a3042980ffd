"""pytest set-up shared by all tests: the tiers, and ROS 2 isolation.

Tiers, one folder each, marked by folder (``-m unit`` etc.):

* ``unit``: pure cores -- math, parameter tables, state machines, encoders (seconds);
* ``sim``: in-process simulation -- control laws and plants integrated over time, the
  emulated autopilot, Lyapunov claims along trajectories (no ROS);
* ``node``: nodes over real DDS on loopback and real sockets (processes or in-process);
* ``sitl``: flights against the SIL plant: the bridge's SIL flights, a flown bag replayed
  through the nodes, pymavlink and MAVProxy flying the emulated autopilot, the SITL runner's
  process handling and the scenario flights of tps_sitl (minutes).

``make test-fast`` runs the first three, ``make test`` all four. Shared helpers live in
``support/`` (one ``spin_until``: support.spin).

* ROS_AUTOMATIC_DISCOVERY_RANGE is set to LOCALHOST when missing; any other value makes
  every ROS test (one that uses ``ros_env`` or is marked ``ros``) fail at once, because
  default DDS discovery would multicast off this machine.
* ROS_DOMAIN_ID: the run's base id comes from the environment (the Makefile computes one
  per run) or from the PID; in-process nodes use it. ``ros_env`` hands each test a
  further id, base + 1, base + 2, ... wrapped into 1..232, so tests never hear each other.
"""

import itertools
import os
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))   # `support` for every tier
from support.ros_helpers import console_script as _console_script  # noqa: E402

RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
# settings that could widen discovery beyond this machine or this test
FOREIGN = ('ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER', 'ROS_LOCALHOST_ONLY',
           'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')

os.environ.setdefault(RANGE, 'LOCALHOST')
for _k in FOREIGN:
    os.environ.pop(_k, None)
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 200 + 1))
try:
    BASE_DOMAIN_ID = int(os.environ['ROS_DOMAIN_ID'])
except ValueError:
    BASE_DOMAIN_ID = -1
if not 0 <= BASE_DOMAIN_ID <= 232:
    raise pytest.UsageError(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']!r} is not in 0..232")
if 'ROS_HOME' not in os.environ:  # rclpy writes its logs below ROS_HOME (or HOME/.ros)
    os.environ['ROS_HOME'] = tempfile.mkdtemp(prefix='tps_lab_ros_home_')

_ids = itertools.count(1)


TIERS = {
    'unit': 'pure cores: math, parameter tables, state machines, encoders',
    'sim': 'in-process simulation: laws and plants integrated over time (no ROS)',
    'node': 'nodes over real DDS on loopback and real sockets',
    'sitl': 'flights against the SIL plant (bridge, replay, ground stations, the SITL runner)',
}


def pytest_configure(config):
    config.addinivalue_line('markers', 'ros: the test starts ROS 2 nodes (in or out of process)')
    for tier, what in TIERS.items():
        config.addinivalue_line('markers', f'{tier}: {what} (set from the test folder)')


def pytest_collection_modifyitems(config, items):
    for item in items:
        tier = Path(str(item.fspath)).parent.name
        if tier in TIERS:
            item.add_marker(getattr(pytest.mark, tier))


@pytest.fixture(autouse=True)
def _refuse_wide_discovery(request):
    is_ros = 'ros_env' in request.fixturenames or request.node.get_closest_marker('ros')
    if is_ros and os.environ.get(RANGE) != 'LOCALHOST':
        pytest.fail(f'{RANGE}={os.environ.get(RANGE)!r}: ROS tests run only with LOCALHOST',
                    pytrace=False)


@pytest.fixture
def ros_env(tmp_path_factory):
    """Environment for ROS subprocesses: localhost discovery, a fresh domain id, ROS_HOME."""
    return _ros_env(tmp_path_factory)


@pytest.fixture(scope='module')
def ros_env_module(tmp_path_factory):
    """:func:`ros_env` shared by the tests of one module (processes started together)."""
    return _ros_env(tmp_path_factory)


def _ros_env(tmp_path_factory):
    env = {k: v for k, v in os.environ.items() if k not in FOREIGN}
    env[RANGE] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str((BASE_DOMAIN_ID - 1 + next(_ids)) % 232 + 1)
    env['ROS_HOME'] = os.environ['ROS_HOME']
    home = env.get('HOME')
    if not home or not os.access(home, os.W_OK):
        env['HOME'] = str(tmp_path_factory.mktemp('home'))
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    return env


@pytest.fixture
def console_script():
    """console_script(name) -> path of that console script in this venv's bin/."""
    return _console_script
