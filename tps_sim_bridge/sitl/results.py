"""A run's outcome (no rclpy): metrics = report summary + mission + run, criteria, text."""
from __future__ import annotations

from tps_sim_bridge.bags.metrics import format_deg
from tps_sim_bridge.sitl import criteria as _criteria


def metrics(summary: dict | None, mission: dict, run: dict) -> dict:
    """The dict the pass criteria look into: summary.json's keys, ``mission``, ``run``."""
    m = dict(summary or {})
    m['mission'] = mission
    m['run'] = run
    return m


def judge(scn, m: dict) -> tuple[bool, list]:
    outcomes = _criteria.evaluate_all(scn.criteria, m)
    return all(o.passed for o in outcomes) and bool(outcomes), outcomes


def _hz(x):
    return 'n/a Hz' if x is None or x != x else f'{x:.1f} Hz'


def _mm(x):
    return 'n/a' if x is None else f'{1e3 * x:.1f} mm'


def text(scn, m: dict, outcomes: list, passed: bool, out_dir) -> str:
    """What the runner prints at the end."""
    mis, run = m['mission'], m['run']
    L = [f'== tps_sitl {scn.name}: {"PASS" if passed else "FAIL"}',
         f'mission: {mis["state"]}' + (f' ({mis["reason"]})' if mis.get('reason') else '')
         + f'; sim {run.get("sim_time_s") or 0:.1f} s in {run["wall_time_s"]:.1f} s wall'
         + (f' (real-time factor asked {run["speed"]:g}, achieved {run["achieved_rtf"]:.2f})'
            if run.get('achieved_rtf') else '')]
    ls = run.get('lock_step')
    L.append('mode: ' + (f'lock-step ({ls.get("setpoints", 0)} setpoints of {ls.get("frames", 0)} frames '
                         f'in step, {ls.get("late", 0)} late, {ls.get("timeouts", 0)} timeouts)' if ls
                         else 'real time')
             + (f'; composed {"+".join(run["composed"])}' if run.get('composed') else '')
             + ('; CPU % of a core: ' + ', '.join(f'{n} {v:g}' for n, v in run['cpu_pct'].items())
                if run.get('cpu_pct') else ''))
    for plant, lat in (run.get('setpoint_latency') or {}).items():
        L.append(f'{plant}: setpoint latency, sample out -> setpoint at the autopilot (wall): median '
                 f'{lat["median_ms"]:.2f} ms, p99 {lat["p99_ms"]:.2f} ms, max {lat["max_ms"]:.2f} ms '
                 f'({lat["n"]} setpoints)')
    for ns, v in (m.get('vehicles') or {}).items():
        tr = v.get('tracking_error') or {}
        if tr.get('available'):
            L.append(f'{ns}: tracking error of {tr["tracked_body"]} after {tr["settle_time_s"]:g} s: '
                     f'RMS {_mm(tr["rms_m"])}, max {_mm(tr["max_m"])} ({tr["samples"]} samples)')
        cb = v.get('cable_angles')
        if cb:
            L.append(f'{ns}: cable angle std x {format_deg(cb["std_x_deg"])}, y {format_deg(cb["std_y_deg"])}')
        es = v.get('estimator')
        if es:
            L.append(f'{ns}: b_hat final {[round(b, 4) for b in es["final_b_hat"]]} N'
                     + (f', error {es["final_error"]:.4f} N' if es.get('final_error') is not None else ''))
        sp = v.get('setpoints')
        if sp:
            lat = sp.get('latency')
            L.append(f'{ns}: setpoints {sp["kind"]} at {_hz(sp.get("tracking_rate_hz"))} while '
                     f'tracking ({_hz(sp.get("rate_hz"))} over the recording)'
                     + (f', receipt - stamp at the recorder median {1e3 * lat["median_s"]:.1f} ms, p99 '
                        f'{1e3 * lat["p99_s"]:.1f} ms (the recorder\'s clock is /clock: 10 ms steps)'
                        if lat else ''))
    ev = m.get('events') or []
    if 'events' not in m:
        ev = []
        L.append('events: the report is missing; the mission log is in result.json')
    fs = [e for e in ev if 'failsafe' in e.get('topic', '')]
    if 'events' in m:
        L.append(f'events: {len(ev)} in the report ({len(fs)} failsafe)')
    for e in fs[:6]:
        L.append(f'  {e["t"]:8.3f} s {e["text"]}')
    for o in outcomes:
        L.append(f'[{"PASS" if o.passed else "FAIL"}] {o.criterion.text}: {o.message}')
    if run.get('report_exit_code') == 0:
        L.append(f'report: {out_dir}/report/summary.md (plots in {out_dir}/report/), bag {out_dir}/bag, '
                 f'logs {out_dir}/logs/')
    else:
        L.append(f'report: not written (flight_report exit {run.get("report_exit_code")}: '
                 f'{out_dir}/logs/flight_report.log); bag {out_dir}/bag, logs {out_dir}/logs/')
    return '\n'.join(L)
