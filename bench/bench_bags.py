"""Bag costs: writing one rclpy-serialized Odometry (MCAP), reading + decoding one, and
flight_report's load + summary + plots of a 40 s two-body flight (median, p99; printed,
never asserted). Run: make bench (or .venv/bin/python bench/bench_bags.py).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from support import flight_bag  # noqa: E402  (the synthetic flight of the report tests)

from tps_sim_bridge.bags import extract, io, report, summary  # noqa: E402

N = 5000


def stats(ns):
    a = np.asarray(ns, float) / 1e3
    return f"median {np.median(a):.1f} us, p99 {np.percentile(a, 99):.1f} us"


def main():
    with tempfile.TemporaryDirectory() as d:
        data = serialize_message(Odometry())
        w = io.BagWriter(Path(d) / "b")
        w.add_topic("/uav1/odom", "nav_msgs/msg/Odometry")
        write = []
        for k in range(N):
            t0 = time.perf_counter_ns()
            w.write("/uav1/odom", k, data)
            write.append(time.perf_counter_ns() - t0)
        w.close()
        read = []
        it = io.read(Path(d) / "b")
        while True:
            t0 = time.perf_counter_ns()
            rec = next(it, None)
            if rec is None:
                break
            rec.decode()
            read.append(time.perf_counter_ns() - t0)
        print(f"bag write (MCAP, one Odometry, {N} messages): {stats(write)}")
        print(f"bag read + decode (one Odometry): {stats(read)}")
        bag = flight_bag.write(Path(d) / "flight")
        runs = []
        for k in range(3):
            t0 = time.perf_counter()
            fl = extract.load(bag)
            s, arrays = summary.summarize(fl, 5.0, [0.2])
            out = Path(d) / f"out{k}"
            out.mkdir()
            report.write_all(fl, arrays, s, out)
            runs.append(time.perf_counter() - t0)
        n = sum(c for _, c in io.topics(bag).values())
        print(f"flight_report of a 40 s two-body flight ({n} records), 3 runs: "
              f"median {np.median(runs):.2f} s, max {max(runs):.2f} s")


if __name__ == "__main__":
    main()
