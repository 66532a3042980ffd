"""CPU of each node of one vehicle's stack (% of one core) at 100, 200 and 500 Hz of mocap.

mocap_ingest, tps_controller and mavlink_bridge as separate processes, driven by
bench/stack_harness.py (poses in, SET_ATTITUDE_TARGET out, real DDS and UDP on loopback),
once per executor of the node shell (TPS_LAB_EXECUTOR=events, the default, and single =
rclpy's SingleThreadedExecutor) and once composed (tps_compose, one process). With
``--baseline DIR`` (a checkout of an older commit, e.g. ``git worktree add /tmp/base
57d3782``) that tree's nodes run too, in the same invocation: the before/after table.
Printed, never asserted.

Run: make bench, or .venv/bin/python bench/bench_node_cpu.py [--seconds 20] [--rates 100 200 500]
     [--baseline DIR]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stack_harness import Stack, percentiles  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 200.0, 500.0])
    ap.add_argument("--baseline", type=Path, help="another checkout whose nodes to measure too")
    ap.add_argument("--configs", nargs="+", default=["events", "single", "composed"],
                    help="events | single | composed | baseline")
    a = ap.parse_args()
    configs = list(a.configs) + (["baseline"] if a.baseline and "baseline" not in a.configs else [])
    rows = []
    for rate in a.rates:
        for c in configs:
            stack = Stack(rate, composed=c == "composed", tree=a.baseline if c == "baseline" else None,
                          extra_env={"TPS_LAB_EXECUTOR": "single" if c == "single" else "events"})
            stack.start()
            r = stack.run(a.seconds)
            lat = r["latency_s"]
            med, p99, mx = percentiles(lat) if lat else (float("nan"),) * 3
            cpu = r["cpu_pct"]
            total = sum(cpu.values())
            print(f"{rate:5.0f} Hz {c:9s} " + "  ".join(f"{n} {v:5.1f} %" for n, v in cpu.items())
                  + f"  total {total:5.1f} %;  pose -> SET_ATTITUDE_TARGET {len(lat)}/{r['sent']}"
                  + (f" median {1e3 * med:.2f} ms p99 {1e3 * p99:.2f} ms max {1e3 * mx:.2f} ms" if lat else ""),
                  flush=True)
            rows.append((rate, c, cpu, r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
