"""How many sync_agent processes this machine runs at 100 Hz with < 1 % of commands late.

K agents on a cycle, each a separate ``sync_agent`` process (kinematic S2), and one test plant
process (test/support/kinematic_agents.py) publishing every agent's odometry at 100 Hz and
integrating its body-rate commands; a command is late when it arrives more than one period
(10 ms, wall) after the odometry it answers (the next sample is then out). Per K: the share
of late commands, median and p99 of that delay, over ``--seconds`` (after 3 s of start-up).
Localhost DDS on a fresh domain. Printed, never asserted.
Run: .venv/bin/python bench/bench_sync_agents.py [--agents 2 4 8 12 16] [--seconds 20]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PERIOD_S = 0.01


def run(k: int, seconds: float, domain: int) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain),
               PYTHONPATH=str(REPO / 'test'))
    env.setdefault('ROS_HOME', str(REPO / '.ros_home'))
    names = [f'b{i}' for i in range(k)]
    rng = random.Random(k)
    starts = [f'{n}:{rng.uniform(-0.5, 0.5):.3f},{rng.uniform(-0.5, 0.5):.3f},0' for n in names]
    agents = [subprocess.Popen([str(REPO / '.venv' / 'bin' / 'sync_agent'), '--ros-args', '--params-file',
                                str(REPO / 'config' / 'sync_agent.yaml'), '-r', f'__ns:=/{n}', '-p', f'agent:={n}',
                                '-p', f'neighbours:=[{names[i - 1]}, {names[(i + 1) % k]}]' if k > 2 else
                                f'neighbours:=[{names[1 - i]}]'],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for i, n in enumerate(names)]
    time.sleep(2.0)
    plant = subprocess.run([sys.executable, '-m', 'support.kinematic_agents', *starts, '--seconds', str(seconds + 3.0)],
                           env=env, cwd=REPO, capture_output=True, text=True, timeout=seconds + 120)
    for a in agents:
        a.terminate()
    for a in agents:
        try:
            a.wait(timeout=20)
        except subprocess.TimeoutExpired:      # an overloaded agent may not get to its signal
            a.kill()
            a.wait()
    last = [ln for ln in plant.stdout.splitlines() if ln.startswith('{"latency_s"')][-1]
    lat = json.loads(last)['latency_s']
    skip = int(3.0 / PERIOD_S)                 # start-up: discovery
    delays = sorted(d for v in lat.values() for d in v[skip:])
    n = len(delays)
    late = sum(d > PERIOD_S for d in delays)
    return {'k': k, 'commands': n, 'late_pct': 100.0 * late / max(n, 1),
            'median_ms': 1e3 * delays[n // 2] if n else float('nan'),
            'p99_ms': 1e3 * delays[int(0.99 * (n - 1))] if n else float('nan'),
            'expected': int(k * seconds / PERIOD_S)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='bench_sync_agents')
    p.add_argument('--agents', type=int, nargs='+', default=[2, 4, 8, 12])
    p.add_argument('--seconds', type=float, default=20.0)
    a = p.parse_args(argv)
    for k in a.agents:
        r = run(k, a.seconds, 150 + k % 60)
        print(f'K={k:2d} agents at 100 Hz: {r["commands"]} commands (of ~{r["expected"]}), late {r["late_pct"]:.2f} %, '
              f'delay median {r["median_ms"]:.2f} ms, p99 {r["p99_ms"]:.2f} ms', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
