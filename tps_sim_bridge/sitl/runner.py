"""``tps_sitl``: fly a scenario end to end, every node a separate process.

    tps_sitl run config/scenarios/<name>.yaml [--out DIR] [--speed X] [--domain-id N]
    tps_sitl run SCENARIO --attach [--out DIR]       # nodes already up (launch/sitl.launch.py)
    tps_sitl check config/scenarios/<name>.yaml      # validate, print the node commands

``run`` picks a free ROS_DOMAIN_ID (or ``--domain-id``) and a free MAVLink UDP port per
plant, starts ``bag_record`` and the scenario's nodes (tps_sim_bridge.sitl.processes), and
flies the mission (tps_sim_bridge.sitl.mission) from an in-process rclpy node on the same
domain: service calls to the bridge and the controller, subscriptions to /clock, the
bridge's mode/armed/failsafe topics, /diagnostics and its mavlink/odom (the autopilot's
altitude). A progress
line (step, sim time, altitude, armed, mode) goes to stderr. Then the bag is closed, every
node stopped (SIGINT, SIGTERM, SIGKILL), ``flight_report`` writes DIR/report, and the pass
criteria are judged on its summary plus the mission's results (DIR/result.json).

DIR (default out/<scenario name>) holds logs/<node>.log, params/<node>.params.yaml (each
node's only parameter file), bag/, report/, result.json. An
existing DIR is reused only if an earlier run made it.

Exit codes: 0 pass; 1 a criterion or the mission failed; 2 bad arguments or scenario;
3 a node died (its last log lines are printed); 130 interrupted (Ctrl-C / SIGTERM).
"""
from __future__ import annotations

import argparse
import ast
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import List, Optional

from tps_sim_bridge.sitl import mission as mission_mod
from tps_sim_bridge.sitl import processes, results
from tps_shell.runtime import make_executor

from tps_sim_bridge.sitl.scenario import (ComposedSpec, ScenarioError, build_nodes, config_root, link_names, load,
                                          plant_names)

EXIT_PASS, EXIT_FAIL, EXIT_BAD, EXIT_NODE_DIED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
MARKER = '.tps_sitl_run'
CALL_TIMEOUT_S = 30.0        # wall: an unanswered service call fails the step
STALL_S = 15.0               # wall: /clock not advancing this long fails the run
OBSERVER_NICE = 10           # runner and recorder


def parse_args(argv):
    p = argparse.ArgumentParser(prog='tps_sitl', description='SITL runner: fly a scenario file '
                                'through every node as a separate process.')
    sub = p.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('run', help='fly the scenario, record, report, judge')
    r.add_argument('scenario', help='scenario YAML (config/scenarios/*.yaml)')
    r.add_argument('--out', help='output directory (default out/<scenario name>)')
    r.add_argument('--speed', type=float, help="real-time factor of the plant (overrides the scenario's)")
    r.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID to use (default: a free one; '
                   'with --attach: ROS_DOMAIN_ID of the environment)')
    r.add_argument('--attach', action='store_true', help='the nodes run already (e.g. started by '
                   'launch/sitl.launch.py): fly, record and report only')
    for flag, dest, value, text in (
            ('--lock-step', 'lock_step', True, 'lock-step plant and nodes (overrides the scenario)'),
            ('--real-time', 'lock_step', False, 'no lock-step: paced by the wall clock only'),
            ('--compose', 'compose', True, 'mocap_ingest, tps_controller and mavlink_bridge in one '
             'tps_compose process'),
            ('--separate', 'compose', False, 'every node its own process (overrides compose:)')):
        r.add_argument(flag, dest=dest, action='store_const', const=value, help=text)
    c = sub.add_parser('check', help='validate the scenario and print the node commands')
    c.add_argument('scenario')
    a = p.parse_args(argv)
    if getattr(a, 'speed', None) is not None and not 0 < a.speed <= 100:
        p.error(f'--speed {a.speed} must be in (0, 100]')
    if getattr(a, 'domain_id', None) is not None and not 0 <= a.domain_id <= 232:
        p.error(f'--domain-id {a.domain_id} must be in 0..232')
    return a


def prepare_out(out: Path) -> None:
    if out.exists():
        if not (out / MARKER).exists() and any(out.iterdir()):
            raise ScenarioError(f'--out {out}: not empty and not made by tps_sitl; refusing to write there')
        for sub in ('bag', 'report', 'logs', 'params'):
            shutil.rmtree(out / sub, ignore_errors=True)
        (out / 'result.json').unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text('made by tps_sitl\n')


class _Signals:
    def __init__(self):
        self.count = 0

    def __call__(self, signum, frame):
        self.count += 1
        if self.count >= 3:
            raise KeyboardInterrupt


def make_runner_node(ctx, vehicle: str, node_name: str = 'tps_sitl', controller_ns: str | None = None):
    """The runner's node for one vehicle: its bridge in /<vehicle>, its controller in
    ``controller_ns`` (default the same; another vehicle's when one controller flies both)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger

    from tps_shell import qos, stamps

    latched, events, sensor, clock_qos = qos.latched(1), qos.latched(50), qos.sensor(5), qos.clock()
    ns = f'/{vehicle}'
    cns = controller_ns or ns

    class Runner:
        def __init__(self):
            self.node = rclpy.create_node(node_name, context=ctx)
            self.t = None
            self.obs = mission_mod.Observation(t=0.0)
            self.failsafe = []
            self.controller_status = ''
            n = self.node
            n.create_subscription(Clock, '/clock', self._clock, clock_qos)
            n.create_subscription(String, f'{ns}/mavlink/mode', lambda m: setattr(self.obs, 'mode', m.data), latched)
            n.create_subscription(Bool, f'{ns}/mavlink/armed', lambda m: setattr(self.obs, 'armed', m.data), latched)
            n.create_subscription(String, f'{ns}/mavlink/failsafe', lambda m: self.failsafe.append(m.data), events)
            n.create_subscription(String, f'{cns}/controller/status',
                                  lambda m: setattr(self, 'controller_status', m.data), latched)
            # altitude as the autopilot reports it (bridge telemetry, ~10 Hz): cheap to follow, and
            # it keeps coming while the mocap is out
            n.create_subscription(Odometry, f'{ns}/mavlink/odom', self._odom, sensor)
            n.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 20)
            self.clients = {}
            self.pending = None    # (name, future or None, since)

        def _clock(self, m):
            self.t = stamps.to_s(m.clock)

        def _odom(self, m):
            self.obs.altitude = m.pose.pose.position.z

        def _diag(self, m):
            for st in m.status:
                if st.name.startswith('mavlink_bridge') and f'{ns}/' in st.name:
                    kv = {x.key: x.value for x in st.values}
                    for key, attr in (('extnav_sent', 'extnav_sent'), ('setpoints_sent', 'setpoints_sent')):
                        try:
                            setattr(self.obs, attr, int(kv.get(key, '0')))
                        except ValueError:
                            pass

        def observation(self):
            self.obs.t = self.t
            self.obs.failsafe = tuple(self.failsafe)
            self.obs.controller_status = self.controller_status
            return self.obs

        def _full(self, name):
            return f'{cns if name.startswith("controller/") else ns}/{name}'

        def call(self, name):
            full = self._full(name)
            if full not in self.clients:
                self.clients[full] = self.node.create_client(Trigger, full)
            self.pending = [name, None, time.monotonic()]

        def poll_call(self):
            """(name, success, message) when the outstanding call is answered or gave up."""
            if self.pending is None:
                return None
            name, fut, since = self.pending
            full = self._full(name)
            cli = self.clients[full]
            if fut is None:
                if cli.service_is_ready():
                    self.pending[1] = cli.call_async(Trigger.Request())
                elif time.monotonic() - since > CALL_TIMEOUT_S:
                    self.pending = None
                    return name, False, f'service {full} not available after {CALL_TIMEOUT_S:g} s'
                return None
            if fut.done():
                self.pending = None
                r = fut.result()
                return name, bool(r.success), r.message
            if time.monotonic() - since > CALL_TIMEOUT_S:
                self.pending = None
                return name, False, f'no answer from {full} within {CALL_TIMEOUT_S:g} s'
            return None

    return Runner()


class Progress:
    def __init__(self, stream, name: str, n_steps: int):
        self.stream, self.name, self.n = stream, name, n_steps
        self.tty = stream.isatty()
        self._last, self._phase = 0.0, None

    def __call__(self, mis, obs, wall):
        now = time.monotonic()
        changed = mis.phase != self._phase
        if not changed and now - self._last < (0.25 if self.tty else 10.0):
            return
        self._last, self._phase = now, mis.phase
        alt = '  -  ' if obs.altitude is None else f'{obs.altitude:5.2f}'
        line = (f'tps_sitl {self.name}: step {min(mis.i + 1, self.n)}/{self.n} {mis.phase:<17} '
                f'sim {obs.t or 0:7.2f} s  wall {wall:6.1f} s  z {alt} m  '
                f'{"armed" if obs.armed else "disarmed"} {obs.mode or "-"}')
        self.stream.write(('\r' + line.ljust(110)) if self.tty else line + '\n')
        self.stream.flush()


def _fly(scn, sup, flights, ex, sig, wall0):
    """The mission loop over every vehicle's (runner, mission, progress); returns (exit code
    or None, death message)."""
    last_t, last_change = None, time.monotonic()
    missions = [mis for _, mis, _ in flights]
    clock = flights[0][0]          # every runner hears the one /clock

    def abort(t, why):
        for mis in missions:
            mis.abort(t, why)

    while not all(mis.finished for mis in missions):
        ex.spin_once(timeout_sec=0.01)
        now = time.monotonic()
        t = clock.t
        if sig.count:
            abort(t or 0.0, 'interrupted')
            return EXIT_INTERRUPTED, ''
        dead = sup.dead()
        if dead:
            c = dead[0]
            msg = (f'node {c.name} (pid {c.pid}) died with exit code {c.popen.returncode}; '
                   f'its last log lines ({c.log_path}):\n{c.tail(20)}')
            abort(t or 0.0, f'node {c.name} died (exit {c.popen.returncode})')
            return EXIT_NODE_DIED, msg
        if t is None:
            if now - wall0 > scn.startup_timeout_s:
                abort(0.0, f'no /clock within startup_timeout_s = {scn.startup_timeout_s:g} s (wall)')
                return EXIT_FAIL, ''
            continue
        if t != last_t:
            last_t, last_change = t, now
        elif now - last_change > STALL_S:
            abort(t, f'sim time stalled at {t:.3f} s for {STALL_S:g} s (wall)')
            return EXIT_FAIL, ''
        for runner, mis, progress in flights:
            if runner.t is None:
                continue
            answer = runner.poll_call()
            if answer is not None:
                mis.reply(*answer)
            obs = runner.observation()
            if runner.pending is None:
                for name in mis.update(obs):
                    runner.call(name)
            progress(mis, obs, now - wall0)
    return None, ''


def combined_results(missions: dict) -> dict:
    """The ``mission.*`` metrics of several vehicles' missions: completed when every one is;
    state, reason and failed_step of the first that failed; each in ``missions``."""
    res = {v: m.results() for v, m in missions.items()}
    failed = [(v, r) for v, r in res.items() if r['state'] != mission_mod.PASSED]
    first = failed[0] if failed else None
    times = [r['sim_time_s'] for r in res.values() if r['sim_time_s'] is not None]
    return {'completed': all(r['completed'] for r in res.values()),
            'state': first[1]['state'] if first else mission_mod.PASSED,
            'reason': '; '.join(f'{v}: {r["reason"]}' for v, r in failed if r['reason']),
            'failed_step': first[1]['failed_step'] if first else None,
            'failsafe_land': any(r['failsafe_land'] for r in res.values()),
            'disarmed': all(r['disarmed'] for r in res.values()),
            'sim_time_s': max(times) if times else None,
            'log': [f'{v}: {line}' for v, r in res.items() for line in r['log']],
            'vehicles': res}


def _lock_step_counts(sup, plants):
    """The plants' lock-step counts (frames, setpoints, late, timeouts, nav), summed."""
    total = {}
    for name in plants:
        lines = [ln for ln in sup.get(name).tail(50).splitlines() if 'achieved real-time factor' in ln]
        for counts in re.findall(r'lock-step(?: \w+)? (\{[^}]*\})', lines[-1] if lines else ''):
            for k, v in ast.literal_eval(counts).items():   # every vehicle's, summed
                total[k] = total.get(k, 0) + v
    return total or None


def _chain_latency(sup, plants):
    """The plants' setpoint latency line (sample out -> setpoint at the autopilot, wall, ms)."""
    out = {}
    for name in plants:
        m = re.findall(r'setpoint latency \(.*?\): median ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms, '
                       r'n ([0-9]+)', sup.get(name).tail(50))
        if m:
            med, p99, mx, n = m[-1]
            out[name] = {'median_ms': float(med), 'p99_ms': float(p99), 'max_ms': float(mx), 'n': int(n)}
    return out or None


def _achieved_rtf(sup, plants):
    vals = []
    for name in plants:
        m = re.findall(r'achieved real-time factor ([0-9.]+)', sup.get(name).tail(50))
        if m:
            vals.append(float(m[-1]))
    return min(vals) if vals else None


def run(args) -> int:
    wall0 = time.monotonic()
    try:
        scn = load(args.scenario)
        out = Path(args.out or Path('out') / scn.name)
        prepare_out(out)
        plants = plant_names(scn)
        ports = {link: processes.free_udp_port() for link in link_names(scn)}
        specs = [] if args.attach else build_nodes(scn, config_root(), ports, args.speed,
                                                   args.lock_step, args.compose)
        exes = {s.name: processes.find_executable(s.executable) for s in specs}
        recorder = processes.find_executable('bag_record')
        reporter = processes.find_executable('flight_report')
    except (ScenarioError, FileNotFoundError) as e:
        print(f'tps_sitl: {e}', file=sys.stderr)
        return EXIT_BAD
    speed = args.speed if args.speed is not None else scn.real_time_factor
    lock = scn.lock_step if args.lock_step is None else args.lock_step
    if args.domain_id is not None:
        domain = args.domain_id
    elif args.attach:
        domain = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    else:
        domain = processes.free_domain_id()
    env = processes.ros_env(domain, home=out.resolve() / 'ros_home')
    (out / 'ros_home').mkdir(exist_ok=True)
    (out / 'scenario.yaml').write_text(Path(args.scenario).read_text())
    print(f'tps_sitl {scn.name}: ROS_DOMAIN_ID={domain}, '
          + ('attached to running nodes' if args.attach else f'MAVLink UDP {ports}, speed {speed:g}'
             + (f', lock-step (delay {1e3 * scn.lock_step_delay_s:g} ms)' if lock else ', real time'))
          + f', out {out}',
          file=sys.stderr, flush=True)

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    sig = _Signals()
    old = {s: signal.signal(s, sig) for s in (signal.SIGINT, signal.SIGTERM)}
    sup = processes.Supervisor(out / 'logs', env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    ex = None
    names = scn.vehicle_names
    several = len(names) > 1
    missions = {v: mission_mod.Mission(scn.mission_of(v), scn.faults) for v in names}
    runners = {}
    code, death, cpu_pct = None, '', {}
    try:
        ex = make_executor(context=ctx)
        for v in names:
            runners[v] = make_runner_node(ctx, v, f'tps_sitl_{v}' if several else 'tps_sitl',
                                          scn.controller_namespace(v))
            ex.add_node(runners[v].node)
        flights = [(runners[v], missions[v], Progress(sys.stderr, f'{scn.name}/{v}' if several else scn.name,
                                                       len(missions[v].steps))) for v in names]
        # the recorder (and this runner) observe: niced, they give way to the loop on a full machine
        sup.start('bag_record', [recorder, '-o', str(out / 'bag'), '--storage', scn.record_storage,
                                 '--use-sim-time', *scn.record_topics], nice=OBSERVER_NICE)
        for s in specs:
            child = sup.start(s.name, s.argv(exes[s.name], s.write_params(out / 'params')))
            print(f'tps_sitl {scn.name}: started {s.name} ({s.executable}) pid {child.pid}',
                  file=sys.stderr, flush=True)
        os.nice(OBSERVER_NICE)   # the nodes started at the shell's niceness: we are below them
        cpu0, cpu_wall0 = sup.cpu_seconds(), time.monotonic()
        code, death = _fly(scn, sup, flights, ex, sig, wall0)
        cpu1, cpu_wall = sup.cpu_seconds(), time.monotonic() - cpu_wall0
        cpu_pct = {n: round(100.0 * (cpu1[n] - cpu0[n]) / cpu_wall, 1) for n in cpu1 if n in cpu0}
    except KeyboardInterrupt:
        t = next((r.t for r in runners.values() if r.t is not None), 0.0)
        for mis in missions.values():
            mis.abort(t, 'interrupted')
        code = EXIT_INTERRUPTED
    finally:
        if sys.stderr.isatty():
            sys.stderr.write('\n')
        if death:
            print(f'tps_sitl: {death}', file=sys.stderr, flush=True)
        if sig.count >= 2:
            sup.kill_all()
        rec_code = sup.stop(sup.get('bag_record'), grace_s=(30.0, 5.0)) if sup.children else None
        codes = sup.stop_all()
        codes['bag_record'] = rec_code
        if ex is not None:
            ex.shutdown()
        for r in runners.values():
            r.node.destroy_node()
        rclpy.shutdown(context=ctx)
        for s, h in old.items():
            signal.signal(s, h)
    mres = combined_results(missions) if several else missions[names[0]].results()
    run_info = {'wall_time_s': time.monotonic() - wall0, 'sim_time_s': mres['sim_time_s'], 'speed': speed,
                'achieved_rtf': None if args.attach else _achieved_rtf(sup, plants), 'domain_id': domain, 'exit_codes': codes,
                'recorder_exit_code': codes.get('bag_record'), 'cpu_pct': cpu_pct,
                'lock_step': _lock_step_counts(sup, plants) if lock else None,
                'setpoint_latency': None if args.attach else _chain_latency(sup, plants),
                'composed': [m.name for s in specs if isinstance(s, ComposedSpec) for m in s.members]}
    summary = None
    if (out / 'bag' / 'metadata.yaml').exists():
        cmd = [reporter, str(out / 'bag'), '--out', str(out / 'report'), '--settle-time',
               repr(scn.settle_time_s), '--no-progress']
        if scn.b_true:
            cmd += ['--b-true', *[repr(b) for b in scn.b_true]]
        with open(out / 'logs' / 'flight_report.log', 'w') as log:
            rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL).returncode
        run_info['report_exit_code'] = rc
        if rc == 0:
            summary = json.loads((out / 'report' / 'summary.json').read_text())
        else:
            tail = (out / 'logs' / 'flight_report.log').read_text(errors='replace').splitlines()[-8:]
            print(f'tps_sitl: flight_report failed (exit {rc}); its last lines:\n' + '\n'.join(tail),
                  file=sys.stderr, flush=True)
    else:
        print(f'tps_sitl: no bag to report on ({out / "bag"} has no metadata.yaml)', file=sys.stderr)
    m = results.metrics(summary, mres, run_info)
    passed, outcomes = results.judge(scn, m)
    passed = passed and code is None
    (out / 'result.json').write_text(json.dumps(
        {'scenario': scn.name, 'passed': passed, 'mission': mres, 'run': run_info,
         'criteria': [{'criterion': o.criterion.text, 'passed': o.passed, 'actual': o.actual,
                       'message': o.message} for o in outcomes]}, indent=2, default=str))
    print(results.text(scn, m, outcomes, passed, out), flush=True)
    if code is not None:
        return code
    return EXIT_PASS if passed else EXIT_FAIL


def check(args) -> int:
    try:
        scn = load(args.scenario)
        specs = build_nodes(scn, config_root(), {p: 14550 + i for i, p in enumerate(link_names(scn))})
    except ScenarioError as e:
        print(f'tps_sitl: {e}', file=sys.stderr)
        return EXIT_BAD
    print(f'{scn.name}: ' + (f'{len(scn.vehicles)} vehicles, ' if scn.vehicles else '')
          + f'{len(scn.mission)} mission steps, {len(scn.faults)} faults, '
          f'{len(scn.criteria)} pass criteria; nodes:')
    for s in specs:
        print(f'  {s.name}: ' + ' '.join(s.argv(s.executable, f'<out>/params/{s.name}.params.yaml')))
        print(f'      {len(s.parameters)} parameters; from the scenario and the runner: '
              + ', '.join(f'{k}={s.parameters[k]!r}' for k in s.changed))
    return EXIT_PASS


def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return run(args) if args.cmd == 'run' else check(args)


if __name__ == '__main__':
    sys.exit(main())
