"""Every shipped SITL scenario through every node at real-time factor 1.0, in real time (no
lock-step): the setpoint rate the report sees, the setpoint latency where the node chain
ends (the plant's figure: vehicle sample handed out -> its SET_ATTITUDE_TARGET / target
received, wall clock) and each process's CPU (% of one core), as tps_sitl records them in
result.json. ``--stacks 2`` flies two complete stacks at once (two tps_sitl runs, each its
plant, mocap_ingest, tps_controller, mavlink_bridge, recorder and runner, on two ROS
domains). Printed, never asserted.

Run: make bench, or .venv/bin/python bench/bench_sitl.py [--scenarios NAME ...] [--stacks 2]
     [--lock-step] [--compose]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def run(names, stacks: int, extra: list) -> None:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] != "LOCALHOST":
        sys.exit("ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST for this benchmark")
    for name in names:
        outs = [Path(tempfile.mkdtemp(prefix=f"bench_sitl_{name}_")) / "out" for _ in range(stacks)]
        procs = [subprocess.Popen([str(BIN / "tps_sitl"), "run", str(REPO / "config" / "scenarios" / f"{name}.yaml"),
                                   "--out", str(o), "--speed", "1", *extra],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for o in outs]
        for p in procs:
            p.wait()
        for i, o in enumerate(outs):
            try:
                res = json.loads((o / "result.json").read_text())
                summary = json.loads((o / "report" / "summary.json").read_text())
            except (OSError, ValueError) as err:
                print(f"{name} [{i + 1}/{stacks}]: no result ({err})", flush=True)
                continue
            run_ = res["run"]
            sp = next(iter(summary.get("vehicles", {}).values()), {}).get("setpoints") or {}
            lat = next(iter((run_.get("setpoint_latency") or {}).values()), None)
            tr = next(iter(summary.get("vehicles", {}).values()), {}).get("tracking_error") or {}
            cpu = ", ".join(f"{k} {v:g}" for k, v in (run_.get("cpu_pct") or {}).items())
            ls = run_.get("lock_step")
            print(f"{name} [{i + 1}/{stacks}]: {'PASS' if res['passed'] else 'FAIL'}, rtf "
                  f"{run_.get('achieved_rtf') or float('nan'):.2f}, setpoints {sp.get('tracking_rate_hz', float('nan')):.1f} Hz "
                  f"while tracking"
                  + (f", latency median {lat['median_ms']:.2f} ms p99 {lat['p99_ms']:.2f} ms max {lat['max_ms']:.2f} ms"
                     if lat else "")
                  + (f", RMS {1e3 * tr['rms_m']:.1f} mm" if tr.get("rms_m") is not None else "")
                  + (f", lock-step {ls}" if ls else "") + f"; CPU % {cpu}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", nargs="+", help="names in config/scenarios (default: every one)")
    ap.add_argument("--stacks", type=int, default=1)
    ap.add_argument("--lock-step", action="store_true", help="fly them lock-step instead")
    ap.add_argument("--compose", action="store_true", help="compose mocap/controller/bridge")
    a = ap.parse_args()
    names = a.scenarios or sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))
    extra = ["--lock-step" if a.lock_step else "--real-time"] + (["--compose"] if a.compose else [])
    run(names, a.stacks, extra)
    return 0


if __name__ == "__main__":
    sys.exit(main())
