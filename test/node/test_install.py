"""Installation: console scripts in the venv (pip -e) and a colcon ament_python build."""

import importlib.metadata
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from support.ros_helpers import REPO, Proc, ping_cmd, summary_line
from tps_sim_bridge.nodes.ping import EXIT_BAD_PARAMETER, parse_summary

# top-level entries of the work tree that are not part of the package source
NOT_SOURCE = {'.git', '.venv', 'build', 'install', 'log', 'out', '.ros_home',
              '.pytest_cache', '.hypothesis', '.benchmarks'}


def tps_lab_scripts() -> dict:
    """name -> 'module:function' of every console script the tps_lab distribution declares."""
    eps = importlib.metadata.distribution('tps_lab').entry_points
    return {ep.name: ep.value for ep in eps if ep.group == 'console_scripts'}


def test_every_node_is_a_console_script_that_imports(console_script):
    scripts = tps_lab_scripts()
    assert {'tps_ping', 'tps_controller', 'mocap_ingest'} <= set(scripts)
    for name, target in scripts.items():
        assert os.access(console_script(name), os.X_OK), name
        module, func = target.split(':')
        probe = subprocess.run([sys.executable, '-c', f'import {module} as m; assert callable(m.{func})'],
                               capture_output=True, text=True, timeout=60)
        assert probe.returncode == 0, (name, probe.stderr)


def test_console_script_on_venv_path(ros_env, console_script):
    exe = console_script('tps_ping')
    assert os.access(exe, os.X_OK)
    # the [develop]/[install] script dirs of setup.cfg are for colcon only
    assert not (Path(sys.prefix) / 'lib' / 'tps_lab' / 'tps_ping').exists()
    eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group='console_scripts')}
    assert eps.get('tps_ping') == 'tps_sim_bridge.nodes.ping:main'
    # the entry point imports and runs: a bad parameter is reported by name
    r = Proc(ping_cmd(exe, params=['role:=bogus']), ros_env).wait(timeout=20)
    assert r.returncode == EXIT_BAD_PARAMETER
    assert "invalid parameter 'role'" in r.stderr


def _copy_source(dst: Path):
    def ignore(directory, names):
        ignored = {n for n in names if n in {'__pycache__'} or n.endswith('.egg-info')}
        if Path(directory).resolve() == REPO:
            ignored |= {n for n in names if n in NOT_SOURCE or n.startswith('.venv')}
        return ignored
    shutil.copytree(REPO, dst, ignore=ignore, symlinks=True)


@pytest.mark.ros
def test_colcon_build_and_run_from_install(tmp_path, ros_env):
    colcon = Path(sys.executable).parent / 'colcon'   # the venv's colcon -> the venv's python
    assert colcon.is_file(), 'colcon-common-extensions missing from the venv'
    src = tmp_path / 'src' / 'tps_lab'
    _copy_source(src)
    env = dict(ros_env, COLCON_HOME=str(tmp_path / 'colcon_home'))
    for k in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env.pop(k, None)
    build = subprocess.run(
        [str(colcon), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', str(src), '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install'), '--event-handlers', 'console_direct+'],
        cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=240)
    assert build.returncode == 0, build.stdout + build.stderr
    assert 'Finished <<< tps_lab' in build.stdout + build.stderr
    prefix = tmp_path / 'install' / 'tps_lab'
    exe = prefix / 'lib' / 'tps_lab' / 'tps_ping'
    for name in tps_lab_scripts():   # what `ros2 run tps_lab <name>` executes
        assert os.access(prefix / 'lib' / 'tps_lab' / name, os.X_OK), name
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'tps_lab').is_file()
    assert (prefix / 'share' / 'tps_lab' / 'package.xml').is_file()
    installed_yaml = prefix / 'share' / 'tps_lab' / 'config' / 'ping.yaml'
    assert installed_yaml.read_text() == (REPO / 'config' / 'ping.yaml').read_text()
    for yml in (REPO / 'config').rglob('*.yaml'):    # subfolders (scenarios/) too
        assert (prefix / 'share' / 'tps_lab' / yml.relative_to(REPO)).is_file(), yml

    setup = tmp_path / 'install' / 'local_setup.sh'
    assert setup.is_file()

    def sourced(cmd: str) -> list:
        return ['bash', '-c', f'. "{setup}" && {cmd}']

    # what `ros2 run tps_lab tps_ping` resolves, and that Python imports the install tree
    probe = subprocess.run(sourced(
        f'"{sys.executable}" -c "import ament_index_python as a, tps_sim_bridge.nodes.ping as m;'
        "print(a.get_package_prefix('tps_lab')); print(m.__file__)\""),
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, probe.stderr
    pkg_prefix, module_file = probe.stdout.split()
    assert Path(pkg_prefix) == prefix
    assert Path(module_file).is_relative_to(prefix), module_file

    # the installed executable, with the installed YAML, as a pong/ping pair
    pong = Proc(sourced('exec ' + ' '.join(
        f"'{a}'" for a in ping_cmd(exe, role='pong', params_file=installed_yaml))), env, cwd=tmp_path)
    try:
        ping = Proc(sourced('exec ' + ' '.join(
            f"'{a}'" for a in ping_cmd(exe, role='ping', params_file=installed_yaml,
                                        params=['count:=5']))), env, cwd=tmp_path).wait(timeout=40)
    finally:
        pong_result = pong.stop()
    assert ping.returncode == 0, ping.stdout + ping.stderr
    s = parse_summary(summary_line(ping.stdout))
    assert (s['sent'], s['received'], s['lost']) == (5, 5, 0)
    assert pong_result.returncode == 0 and 'echoed=5' in pong_result.stdout
