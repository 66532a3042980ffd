"""mocap_ingest velocity filter: the delay/noise trade-off on synthetic data with known
truth, and the compute time of one frame through the tracker (median, p99).

For each frame rate and jerk PSD q (measurement noise 0.5 mm):
* v_noise: std of the velocity estimate of a stationary body, theory (Riccati/Lyapunov)
  and simulated (20 s of white measurement noise);
* lag/gain at f: delay (ms) and amplitude ratio of the velocity estimate on a circle of
  radius 0.5 m at f Hz, theory (steady-state frequency response) and simulated.
Printed, never asserted. Run: make bench (or .venv/bin/python bench/bench_mocap_filter.py).
"""
from __future__ import annotations

import cmath
import gc
import math
import time

import numpy as np

from tps_sim_bridge.mocap.checks import JumpLimits, StampLimits
from tps_sim_bridge.mocap.frames import BodyOffset, WorldTransform
from tps_sim_bridge.mocap.tracker import BodyTracker, RawPose, TrackerConfig
from tps_sim_bridge.mocap.velocity_filter import (ConstantAccelerationFilter, FilterParams,
                                                  steady_state, velocity_response)

SIGMA = 5e-4


def simulated_noise(rate, params, rng):
    f = ConstantAccelerationFilter(params)
    dt = 1.0 / rate
    vs = [f.update(k * dt, rng.normal(0.0, SIGMA, 3))[1] for k in range(int(20 * rate))]
    return float(np.std(np.array(vs[int(2 * rate):])))


def simulated_circle(rate, params, freq, r=0.5):
    f = ConstantAccelerationFilter(params)
    dt, w = 1.0 / rate, 2 * math.pi * freq
    est, true = [], []
    for k in range(int(8 * rate)):
        t = k * dt
        _, v, _ = f.update(t, np.array((r * math.cos(w * t), r * math.sin(w * t), 0.0)))
        if t > 3.0:
            est.append(complex(v[0], v[1]))
            true.append(complex(-r * w * math.sin(w * t), r * w * math.cos(w * t)))
    est, true = np.array(est), np.array(true)
    return complex(np.vdot(true, est) / np.vdot(true, true))


def trade_off_table():
    rng = np.random.default_rng(0)
    print('rate_hz  jerk_psd  v_noise_theory  v_noise_sim   lag1Hz_ms(th/sim)  gain1Hz'
          '   lag5Hz_ms(th/sim)  gain5Hz')
    for rate in (100, 200, 500):
        for q in (10.0, 100.0, 1000.0, 10000.0):
            p = FilterParams(SIGMA, q, 10.0, 20.0)
            ss = steady_state(1.0 / rate, p)
            cols = []
            for fr in (1.0, 5.0):
                w = 2 * math.pi * fr
                g_th = velocity_response(1.0 / rate, p, w)
                g_sim = simulated_circle(rate, p, fr)
                cols.append(f'{-cmath.phase(g_th) / w * 1e3:6.2f}/{-cmath.phase(g_sim) / w * 1e3:6.2f}'
                            f'     {abs(g_th):.3f}')
            print(f'{rate:7d}  {q:8.0f}  {ss.noise_std[1]:11.4f} m/s  '
                  f'{simulated_noise(rate, p, rng):7.4f} m/s   {cols[0]}   {cols[1]}')


def tracker_timing():
    cfg = TrackerConfig(
        world=WorldTransform(), offset=BodyOffset(),
        stamps=StampLimits(0.05, 0.5), jumps=JumpLimits(10.0, 20.0, 0.01, 0.05),
        position_filter=FilterParams(SIGMA, 100.0, 10.0, 20.0),
        attitude_filter=FilterParams(0.002, 1000.0, 20.0, 100.0),
        stale_timeout_s=0.1, recovery_frames=10)
    tr = BodyTracker('uav1', cfg)
    samples = []
    gc.disable()
    try:
        for k in range(20000):
            t = k / 200
            yaw = 0.1 * t
            raw = RawPose(stamp=t, position=np.array((math.cos(t), math.sin(t), 1.0)),
                          quat_xyzw=np.array((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))))
            t0 = time.perf_counter_ns()
            tr.process(raw, t + 0.002)
            samples.append(time.perf_counter_ns() - t0)
    finally:
        gc.enable()
    s = np.array(samples[100:]) / 1e3
    print(f'BodyTracker.process (checks + frames + both filters): median '
          f'{np.median(s):.1f} us, p99 {np.percentile(s, 99):.1f} us')


if __name__ == '__main__':
    trade_off_table()
    tracker_timing()
