"""ament_python build of tps_lab; also `pip install -e .` for a plain-venv workflow.

Two consumers, one file:

* colcon (colcon-ros' ament_python task -> colcon-core's Python build task) runs
  `setup.py egg_info build install --record ... --single-version-externally-managed`
  (or `setup.py develop --editable` with --symlink-install) with the Python colcon runs
  on. It reads `install_scripts` from setup.cfg [install] itself and passes it on the
  command line, because setuptools ignores install-dir options in config files inside a
  virtualenv; [develop] script_dir is honoured by setuptools directly. So executables
  land in install/tps_lab/lib/tps_lab/, where `ros2 run tps_lab <exe>` looks.
* pip (`pip install -e .`, PEP 660): pip builds an editable wheel and writes the console
  scripts itself into the environment's scripts dir (.venv/bin), ignoring both setup.cfg
  sections. Only the removed legacy path (`setup.py develop`, pip < 25.3 without
  PEP 517) would honour [develop] script_dir and hide the scripts in .venv/lib/tps_lab;
  the Makefile upgrades pip before installing, and test/test_install.py checks .venv/bin.

pip installs no data_files: code finds config/ through package-relative paths.
"""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'tps_lab'
HERE = os.path.dirname(os.path.abspath(__file__))


def _config_files():
    """config/**/*.yaml -> share/tps_lab/config/<same subfolder>, relative to setup.py."""
    by_dest = {}
    for path in sorted(glob('config/**/*.yaml', root_dir=HERE, recursive=True)):
        dest = os.path.join('share', PACKAGE, os.path.dirname(path))
        by_dest.setdefault(dest, []).append(path)
    return sorted(by_dest.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(
        include=['tps_control', 'tps_control.*', 'tps_sync', 'tps_sync.*', 'tps_shell', 'tps_shell.*',
                 'tps_sim_bridge', 'tps_sim_bridge.*'],
        exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py', root_dir=HERE))),
    ] + _config_files(),
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='tps_lab maintainers',
    maintainer_email='tps_lab@example.org',
    description='TPS controllers, attitude synchronization and SIL/MAVLink tooling '
                'for ROS 2 Jazzy',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            # --- console scripts = `ros2 run tps_lab <name>` executables -------------
            # Add one line per node here (name = module:function), e.g.
            #   'tps_controller = tps_control.node:main',
            'tps_ping = tps_sim_bridge.nodes.ping:main',
            'tps_controller = tps_control.node:main',
            'mocap_ingest = tps_sim_bridge.nodes.mocap_ingest:main',
            'bag_record = tps_sim_bridge.nodes.bag_record:main',
            'bag_replay = tps_sim_bridge.nodes.bag_replay:main',
            'flight_report = tps_sim_bridge.bags.flight_report:main',
            'sil_plant = tps_sim_bridge.nodes.sil_plant:main',
            'mavlink_bridge = tps_sim_bridge.nodes.mavlink_bridge:main',
            'sitl_json_physics = tps_sim_bridge.sil.sitl_json:main',
            'tps_sitl = tps_sim_bridge.sitl.runner:main',
            'tps_compose = tps_shell.compose:main',
            'sync_agent = tps_sync.node:main',
            # --- end of console scripts ----------------------------------------------
        ],
    },
)
