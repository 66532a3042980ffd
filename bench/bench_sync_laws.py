"""Compute time of one agent's synchronization command (tps_sync), per law (median, p99).

An agent with three neighbours (Fig 3.19's busiest), measurements from random attitudes.
Printed, never asserted: these machines are small and noisy. Run: make bench (or
.venv/bin/python bench/bench_sync_laws.py).
"""
from __future__ import annotations

import gc
import time

import numpy as np
from scipy.spatial.transform import Rotation

from tps_sync import linear, s2_rates, s2_torque, so3_rates
from tps_sync.kinematic import constant_weight

N_CALLS = 5000


def timed(fn) -> np.ndarray:
    out = np.empty(N_CALLS)
    gc.disable()
    try:
        for k in range(N_CALLS):
            t0 = time.perf_counter()
            fn()
            out[k] = time.perf_counter() - t0
    finally:
        gc.enable()
    return out * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    Rs = Rotation.random(4, random_state=1).as_matrix()
    e1 = np.array((1.0, 0.0, 0.0))
    h_rot = [Rs[0].T @ R for R in Rs[1:]]
    h_dir = [Rs[0].T @ R @ e1 for R in Rs[1:]]
    weights = [constant_weight(1.0)] * 3
    dist = [linear(5.0)] * 3
    omega = rng.normal(size=3)
    laws = {
        "so3_rates (3.3.16)": lambda: so3_rates(h_rot, weights),
        "s2_rates (3.3.30)": lambda: s2_rates(e1, h_dir, weights),
        "s2_torque (3.4.34)": lambda: s2_torque(e1, h_dir, omega, dist, 10.0, 1.0),
        "s2_torque constrained (3.4.39)": lambda: s2_torque(e1, h_dir, omega, dist, 10.0, 1.0, constrained=True),
    }
    print(f"one agent, three neighbours, {N_CALLS} calls each (us)")
    for name, fn in laws.items():
        us = timed(fn)
        print(f"{name:32s} median {np.median(us):7.1f}  p99 {np.percentile(us, 99):7.1f}")


if __name__ == "__main__":
    main()
