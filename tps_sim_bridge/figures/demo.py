"""`make demo`: the quadrotor flies the 1 m circle through the TPS law, in process.

Until the SITL runner exists this is the main job: torque level and rate level (first-
order rate loop, 0.05 s), control at 200 Hz with zero-order hold, physics at 1 kHz.
Prints the metrics and writes out/demo/quadrotor_circle.png.
"""
from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from tps_control import QuadrotorController, QuadrotorParams, trajectories

from tps_sim_bridge.sil.closed_loop import FlightLog, fly_quadrotor, settle_time
from tps_sim_bridge.plant import QuadrotorPlant, QuadrotorPlantParams, QuadrotorState


def fly(level: str, duration: float) -> FlightLog:
    traj = trajectories.Circle(center=(0, 0, 1), radius=1.0, period=10.0, yaw_rate=0.1)
    ctrl = QuadrotorController(QuadrotorParams(), traj, level=level)
    plant = QuadrotorPlant(QuadrotorPlantParams(inner_loop=level), QuadrotorState(p=np.array((0.0, 0.0, 1.0))))
    return fly_quadrotor(ctrl, plant, duration)


def plot(logs: dict[str, FlightLog], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 8))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax_err, ax_v, ax_thr = (fig.add_subplot(2, 2, k) for k in (2, 3, 4))
    ref = next(iter(logs.values())).reference
    ax3.plot(*ref.T, "b--", lw=1, label="reference")
    for level, log in logs.items():
        ax3.plot(*log.p.T, lw=1, label=f"{level} level")
        ax_err.semilogy(log.t, np.linalg.norm(log.position_error, axis=1), label=level)
        ax_v.semilogy(log.t, np.maximum(log.lyapunov, 1e-16), label=level)
        ax_thr.plot(log.t, log.thrust, label=level)
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="path (ENU)")
    ax3.legend(fontsize=8)
    ax_err.set(xlabel="t (s)", ylabel="|p - p*| (m)", title="position error")
    ax_v.set(xlabel="t (s)", ylabel="V", title="Lyapunov function (V_x torque, V_xbar rate)")
    ax_thr.set(xlabel="t (s)", ylabel="T (N)", title="thrust command")
    for ax in (ax_err, ax_v, ax_thr):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("IRIS+ (1.442 kg) on a 1 m circle, period 10 s, through the TPS law (thesis 2.2-2.3)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    ap.add_argument("--duration", type=float, default=40.0, help="flight time, s (default 40)")
    args = ap.parse_args(argv)
    logs = {}
    for level in ("torque", "rate"):
        t0 = time.perf_counter()
        log = fly(level, args.duration)
        wall = time.perf_counter() - t0
        logs[level] = log
        t1 = args.duration
        t0m = max(0.0, t1 - 10.0)
        print(f"{level:6s} level: RMS |p - p*| over [{t0m:.0f}, {t1:.0f}] s = "
              f"{log.rms_position_error(t0m, t1) * 1e3:8.3f} mm, max {log.max_position_error(t0m, t1) * 1e3:8.3f} mm; "
              f"max yaw error {np.degrees(log.max_yaw_error(t0m, t1)):.3f} deg; "
              f"|e| < 1 cm from t = {settle_time(log, 0.01):.2f} s; "
              f"simulated {args.duration:.0f} s in {wall:.1f} s")
    path = pathlib.Path(args.out) / "quadrotor_circle.png"
    plot(logs, path)
    print(f"plot: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
