"""Process supervision of tps_sitl: a node that dies fails the run with its last log lines;
Ctrl-C (SIGINT) and a killed runner leave no process behind. Real nodes, real DDS."""
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

from support.ros_helpers import REPO, Proc
from tps_sim_bridge.sitl.processes import Supervisor, free_domain_id, _domain_in_use

pytestmark = pytest.mark.ros
SCENARIO = REPO / 'config' / 'scenarios' / 'quadrotor_circle_force.yaml'


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is gone for our purpose (its parent, the runner, is what reaps it)
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def _pids(text):
    return {m.group(1): int(m.group(2)) for m in re.finditer(r'started (\w+) \(\w+\) pid (\d+)', text)}


def _runner(ros_env, console_script, scenario, out, *extra):
    return Proc([console_script('tps_sitl'), 'run', str(scenario), '--out', str(out),
                 '--domain-id', ros_env['ROS_DOMAIN_ID'], *extra], ros_env, cwd=REPO)


def test_stubborn_child_gets_sigterm_then_sigkill(tmp_path):
    sup = Supervisor(tmp_path / 'logs', dict(os.environ))
    code = ('import signal, time\n'
            'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
            'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
            'print("ready", flush=True)\n'
            'time.sleep(60)\n')
    c = sup.start('stubborn', [sys.executable, '-c', code])
    polite = sup.start('polite', [sys.executable, '-c', 'import time; print("ready", flush=True); time.sleep(60)'])
    deadline = time.monotonic() + 60   # interpreters start slowly on a loaded machine
    ready = lambda x: 'ready' in x.tail().splitlines()[1:]   # line 0 is the command   # noqa: E731
    while not (ready(c) and ready(polite)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert ready(c) and ready(polite)
    t0 = time.monotonic()
    codes = sup.stop_all(grace_s=(0.5, 0.5))
    assert codes == {'polite': -signal.SIGINT, 'stubborn': -signal.SIGKILL}
    assert time.monotonic() - t0 < 5
    log = c.log_path.read_text()
    assert 'no exit 0.5 s after SIGINT' in log and 'no exit 0.5 s after SIGTERM' in log
    assert not _alive(c.pid) and not _alive(polite.pid)


def test_dead_lists_unexpected_exits_with_their_tail(tmp_path):
    sup = Supervisor(tmp_path / 'logs', dict(os.environ))
    c = sup.start('dies', [sys.executable, '-c', 'import sys; [print("line", i) for i in range(30)]; sys.exit(4)'])
    sup.start('lives', [sys.executable, '-c', 'import time; time.sleep(60)'])
    c.popen.wait(timeout=10)
    assert [d.name for d in sup.dead()] == ['dies']
    assert c.popen.returncode == 4
    assert c.tail(3).splitlines() == ['line 27', 'line 28', 'line 29']
    sup.stop_all(grace_s=(2.0, 1.0))
    assert sup.dead() == []


def test_free_domain_id_avoids_a_domain_in_use(ros_env):
    """A live rclpy participant on domain d binds 7410 + 250 d: d counts as in use."""
    import rclpy
    from rclpy.context import Context
    d = free_domain_id(low=150, high=232)
    assert not _domain_in_use(d)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=d)
    try:
        node = rclpy.create_node('probe', context=ctx)
        assert _domain_in_use(d)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_a_node_that_dies_fails_the_run_with_its_last_log_lines(tmp_path, ros_env, console_script):
    raw = yaml.safe_load(SCENARIO.read_text())
    raw['nodes']['mocap']['parameters'] = {'max_speed': -1.0}
    scn = tmp_path / 'dies.yaml'
    scn.write_text(yaml.safe_dump(raw, sort_keys=False))
    p = _runner(ros_env, console_script, scn, tmp_path / 'out')
    r = p.wait(90)
    assert r.returncode == 3, r.stdout + r.stderr
    assert re.search(r'node mocap \(pid \d+\) died with exit code 2; its last log lines', r.stderr), r.stderr
    assert "max_speed" in r.stderr.split('died with exit code')[1]       # the node's own message
    pids = _pids(r.stderr)
    assert set(pids) == {'plant', 'mocap', 'controller', 'bridge'}
    assert not any(_alive(pid) for pid in pids.values()), pids
    result = yaml.safe_load((tmp_path / 'out' / 'result.json').read_text())
    assert result['passed'] is False
    assert result['mission']['reason'] == 'node mocap died (exit 2)'


def _wait_for(proc, pattern, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if re.search(pattern, proc.output_so_far()):
            return True
        assert proc.popen.poll() is None, proc.output_so_far()
        time.sleep(0.1)
    return False


def test_ctrl_c_stops_every_node_and_closes_the_bag(tmp_path, ros_env, console_script):
    p = _runner(ros_env, console_script, SCENARIO, tmp_path / 'out', '--speed', '1')
    assert _wait_for(p, r'step 3/8 arm|step 4/8', 60), p.output_so_far()
    pids = _pids(p.output_so_far())
    assert len(pids) == 4
    p.popen.send_signal(signal.SIGINT)
    r = p.wait(60)
    assert r.returncode == 130, r.stdout + r.stderr
    assert not any(_alive(pid) for pid in pids.values()), pids
    assert (tmp_path / 'out' / 'bag' / 'metadata.yaml').is_file()   # bag_record closed it
    result = yaml.safe_load((tmp_path / 'out' / 'result.json').read_text())
    assert result['mission']['reason'] == 'interrupted'
    assert result['run']['exit_codes']['bag_record'] in (0, 1)       # a clean close (1: topics never seen)
    # every node was stopped by the runner (0 after SIGINT; on a loaded machine a slow shutdown
    # may have needed the SIGTERM that follows after the grace period)
    assert all(result['run']['exit_codes'][n] in (0, -signal.SIGTERM) for n in pids), result['run']['exit_codes']


def test_a_killed_runner_takes_its_nodes_with_it(tmp_path, ros_env, console_script):
    p = _runner(ros_env, console_script, SCENARIO, tmp_path / 'out', '--speed', '1')
    assert _wait_for(p, r'started bridge', 60), p.output_so_far()
    pids = _pids(p.output_so_far())
    p.popen.kill()
    p.popen.wait()
    end = time.monotonic() + 20
    while time.monotonic() < end and any(_alive(pid) for pid in pids.values()):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids.values()), pids
