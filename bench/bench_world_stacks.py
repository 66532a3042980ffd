"""The real-time factor a machine sustains with every node of N vehicles running.

One SITL scenario per N, generated: N quadrotors in one sil_plant world (a grid 1 m apart),
one mocap_ingest for all bodies, per vehicle a tps_controller (hover 1 m above its start) and
a mavlink_bridge -- all of these composed in one tps_compose process unless ``--separate`` --
recorder and runner; lock-step at real-time factor 1, so the flight is the same at any speed
and the achieved factor is what the machine sustains. Take off, hover 10 s, land.

Prints per N: passed, achieved real-time factor, wall time, the processes' CPU (% of one
core, summed and the largest), the lowest setpoint rate of any vehicle. Printed, never
asserted. Run: .venv/bin/python bench/bench_world_stacks.py [--vehicles 1 2 6 10] [--separate]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]


def scenario(n: int, compose: bool) -> dict:
    grid = [(float(i % 5) - 2.0, 0.75 if i >= 5 else -0.75) for i in range(n)]
    vehicles = [{'name': f'uav{i + 1}', 'initial_position': [x, y, 0.0],
                 'nodes': {'controller': {'parameters': {'trajectory.position': [x, y, 1.0]}}}}
                for i, (x, y) in enumerate(grid)]
    names = [v['name'] for v in vehicles]
    return {
        'description': f'{n} quadrotors hovering (bench_world_stacks)',
        'vehicles': vehicles if n > 1 else None,
        'vehicle': 'uav1' if n == 1 else None,
        'real_time_factor': 1.0, 'lock_step': True,
        'compose': ['mocap', 'controller', 'bridge'] if compose else [],
        'nodes': {
            'plant': {'executable': 'sil_plant', 'params_file': 'config/sil_plant_quadrotor.yaml',
                      'parameters': {'ardupilot.GUID_OPTIONS': 8.0, 'ardupilot.ATC_ANGLE_BOOST': 0.0}},
            'mocap': {'executable': 'mocap_ingest', 'params_file': 'config/mocap_ingest.yaml',
                      'parameters': {'bodies': names, 'output_namespaces': names, 'stale_timeout_s': 0.3,
                                     'body_offset': {b: [0.0] * 6 for b in names}}},
            'controller': {'executable': 'tps_controller', 'params_file': 'config/controller_quadrotor.yaml',
                           'per_vehicle': n > 1, **({} if n > 1 else {'namespace': '/uav1'}),
                           'parameters': {'output_level': 'thrust_rates', 'odom_timeout_s': 0.3,
                                          'max_future_s': 0.1, 'trajectory.type': 'hover',
                                          'trajectory.center': None, 'trajectory.radius': None,
                                          'trajectory.period': None, 'trajectory.phase': None,
                                          'trajectory.ramp_time': None,
                                          **({'trajectory.position': [-2.0, -0.75, 1.0]} if n == 1 else {})}},
            'bridge': {'executable': 'mavlink_bridge', 'params_file': 'config/mavlink_bridge.yaml',
                       'per_vehicle': n > 1, **({} if n > 1 else {'namespace': '/uav1'}),
                       'parameters': {'setpoint_path': 'rates', 'extnav.message': 'both',
                                      'thrust.max_thrust_n': 28.29, 'poll_rate_hz': 100.0,
                                      'failsafe.mocap_timeout_s': 1.0, 'failsafe.link_timeout_s': 5.0,
                                      'setpoint_max_age_s': 0.3}}},
        'mission': [{'step': 'wait_heartbeat', 'timeout_s': 120}, {'step': 'wait_external_nav', 'timeout_s': 60},
                    {'step': 'arm', 'timeout_s': 60}, {'step': 'takeoff', 'z': 1.0, 'timeout_s': 60},
                    {'step': 'start_trajectory', 'timeout_s': 60}, {'step': 'fly', 'duration_s': 10.0},
                    {'step': 'land', 'timeout_s': 60}, {'step': 'disarm', 'timeout_s': 60}],
        'record': {'topics': ['/{vehicle}/odom', '/{vehicle}/setpoint/thrust_rates']},
        'pass_criteria': ['mission.completed == true'],
    }


def run(n: int, compose: bool, work: Path) -> dict:
    raw = {k: v for k, v in scenario(n, compose).items() if v is not None}
    path = work / f'world_{n}.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    out = work / f'out_{n}'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    subprocess.run([str(REPO / '.venv' / 'bin' / 'tps_sitl'), 'run', str(path), '--out', str(out)], env=env,
                   cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=3600)
    res = json.loads((out / 'result.json').read_text())
    summary = json.loads((out / 'report' / 'summary.json').read_text()) if (out / 'report' / 'summary.json').exists() else {}
    cpu = res['run'].get('cpu_pct') or {}
    rates = [v.get('setpoints', {}).get('rate_hz') for v in (summary.get('vehicles') or {}).values()]
    rates = [r for r in rates if r is not None]
    return {'n': n, 'passed': res['passed'], 'rtf': res['run'].get('achieved_rtf'), 'wall_s': res['run']['wall_time_s'],
            'cpu_sum': sum(cpu.values()), 'cpu_max': max(cpu.items(), key=lambda kv: kv[1]) if cpu else None,
            'min_rate_hz': min(rates) if rates else None}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='bench_world_stacks')
    p.add_argument('--vehicles', type=int, nargs='+', default=[1, 2, 6])
    p.add_argument('--separate', action='store_true', help='every node its own process')
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='bench_world_') as d:
        for n in a.vehicles:
            r = run(n, not a.separate, Path(d))
            top = f'{r["cpu_max"][0]} {r["cpu_max"][1]:.0f}' if r['cpu_max'] else '-'
            rate = f'{r["min_rate_hz"]:.0f}' if r['min_rate_hz'] else '-'
            print(f'N={n:2d} {"composed" if not a.separate else "separate"}: passed {r["passed"]}, real-time factor '
                  f'{r["rtf"]}, wall {r["wall_s"]:.0f} s, CPU {r["cpu_sum"]:.0f} % of a core (largest {top}), '
                  f'lowest setpoint rate {rate} Hz', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
