"""sync_agent across hosts: two network namespaces joined by a veth pair stand for two
machines (DDS discovery SUBNET inside them, as between lab PCs). Agents a1, a2 live in one,
a3, a4 in the other, on the cycle a1-a2-a3-a4-a1 (edges a2-a3 and a4-a1 cross the link); a
kinematic test plant in each namespace (support.kinematic_agents: R' = R S(omega)) closes
the loop. With the link up all four synchronize; cutting it drops the crossing edges (each
agent keeps one neighbour), both halves keep running, and while it is cut one half is turned
by 0.5 rad -- the halves then disagree, each agreeing within itself; restored, all four
synchronize again.

Needs root and ``ip`` (network namespaces); skipped otherwise, with that reason."""
import json
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from support.ros_helpers import REPO, Proc

pytestmark = [pytest.mark.ros,
              pytest.mark.skipif(os.geteuid() != 0 or shutil.which('ip') is None,
                                 reason='network namespaces need root and iproute2 (ip)')]
NS = ('tps_sync_a', 'tps_sync_b')
VETH = ('tps_veth_a', 'tps_veth_b')
ADDR = ('10.77.0.1/24', '10.77.0.2/24')
CYCLE = {'a1': ('a4', 'a2'), 'a2': ('a1', 'a3'), 'a3': ('a2', 'a4'), 'a4': ('a3', 'a1')}
START = {'a1': '0.5,0,0', 'a2': '0,0.5,0.3', 'a3': '-0.4,0.2,-0.5', 'a4': '0.2,-0.5,1.0'}


def _ip(*args, ns=None):
    cmd = (['ip', 'netns', 'exec', ns] if ns else []) + ['ip', *args]
    subprocess.run(cmd, check=True, capture_output=True)


@pytest.fixture
def namespaces():
    for ns in NS:
        subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
    for ns in NS:
        _ip('netns', 'add', ns)
    _ip('link', 'add', VETH[0], 'netns', NS[0], 'type', 'veth', 'peer', 'name', VETH[1], 'netns', NS[1])
    for ns, dev, addr in zip(NS, VETH, ADDR):
        _ip('addr', 'add', addr, 'dev', dev, ns=ns)
        _ip('link', 'set', dev, 'up', ns=ns)
        _ip('link', 'set', 'lo', 'up', ns=ns)
        _ip('route', 'add', 'default', 'dev', dev, ns=ns)      # multicast discovery goes out here
    yield
    for ns in NS:
        subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def _spread(n, agents):
    return max(math.degrees(math.acos(min(1.0, float(np.dot(n[a], n[b]))))) for a in agents for b in agents)


def _last(proc):
    lines = [ln for ln in proc.output_so_far().splitlines() if ln.startswith('{"t"')]
    return json.loads(lines[-1]) if lines else None


def test_agents_on_two_hosts_cut_and_rejoin(namespaces, ros_env, console_script):
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', PYTHONPATH=str(REPO / 'test'))
    halves = (('a1', 'a2'), ('a3', 'a4'))
    kick_at = time.time() + 40.0
    procs = []
    try:
        for ns, agents in zip(NS, halves):
            extra = ['--kick-at', repr(kick_at), '0.5,0,0'] if agents == halves[1] else []
            procs.append(Proc(['ip', 'netns', 'exec', ns, sys.executable, '-m', 'support.kinematic_agents',
                               *[f'{a}:{START[a]}' for a in agents], '--seconds', '120', *extra], env, cwd=REPO))
            for a in agents:
                procs.append(Proc(['ip', 'netns', 'exec', ns, console_script('sync_agent'), '--ros-args',
                                   '--params-file', str(REPO / 'config' / 'sync_agent.yaml'), '-r', f'__ns:=/{a}',
                                   '-p', f'agent:={a}', '-p', f'neighbours:=[{", ".join(CYCLE[a])}]',
                                   '-p', 'dwell_s:=0.2', '-p', 'diagnostics_period_s:=0.25'], env))

        def state():
            a, b = _last(procs[0]), _last(procs[3])
            if a is None or b is None:
                return None, None
            return {**a['n'], **b['n']}, {**a['neighbours'], **b['neighbours']}

        def wait(pred, timeout):
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                n, nb = state()
                if n is not None and len(n) == 4 and pred(n, nb):
                    return n, nb
                time.sleep(0.25)
            return state()

        n, nb = wait(lambda n, nb: _spread(n, CYCLE) < 2.0 and all(len(nb.get(a, [])) == 2 for a in CYCLE), 35.0)
        assert n is not None and _spread(n, CYCLE) < 2.0, (n, nb, procs[1].output_so_far()[-2000:])
        assert all(sorted(nb[a]) == sorted(CYCLE[a]) for a in CYCLE), nb          # the whole cycle, across the link
        _ip('link', 'set', VETH[0], 'down', ns=NS[0])                               # cut
        time.sleep(max(0.0, kick_at - time.time()) + 6.0)                            # the kick, then settle
        n, nb = state()
        assert all(len(nb[a]) == 1 for a in CYCLE), nb                              # crossing edges dropped
        assert _spread(n, halves[0]) < 2.0 and _spread(n, halves[1]) < 2.0          # each half in step
        assert _spread(n, CYCLE) > 20.0, n                                           # the halves apart
        _ip('link', 'set', VETH[0], 'up', ns=NS[0])                                 # restore
        n, nb = wait(lambda n, nb: _spread(n, CYCLE) < 2.0, 30.0)
        assert _spread(n, CYCLE) < 2.0, (n, nb)
        assert all(len(nb[a]) == 2 for a in CYCLE), nb
        assert all(p.popen.poll() is None for p in procs)                          # nobody died
    finally:
        for p in procs:
            p.stop()
