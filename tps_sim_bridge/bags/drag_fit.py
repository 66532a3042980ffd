"""Fit a vehicle's rotor drag D = diag(d_x, d_y, d_z) (1/s, per unit mass) from a flight bag,
for tps_controller's ``rotor_drag`` (no rclpy).

Model (tps_control.quadrotor, plant.aero): in body axes, with a_b = R^T (v' + g e3),
v_b = R^T v and the thrust ratio s = T / (m g) (the H-force scales with thrust),

    a_b,x = -d_x s v_b,x + c_x,   a_b,y = -d_y s v_b,y + c_y,   a_b,z - T/m = -d_z v_b,z + c_z,

one least-squares line per axis with an offset c (a tilted thrust axis, a mass error). v' is
the central difference of the odometry velocity, smoothed over ``smooth_s``: the mocap
velocity is a filter output, and differencing it amplifies its noise. Without thrust
(no ``<ns>/setpoint/thrust_rates`` in the bag) s = 1 and d_z is not fitted. The commanded
thrust is not the produced one on a real vehicle (the autopilot's thrust model sits
between): d_z from a bag is the weakest of the three.

    python -m tps_sim_bridge.bags.drag_fit BAG [--ns /uav1] --mass 1.442
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

G = 9.81


@dataclass(frozen=True)
class DragFit:
    d: tuple            # (d_x, d_y, d_z) 1/s; d_z nan when the thrust was unknown
    offset: tuple       # c per body axis (m/s^2)
    residual_rms: tuple  # per axis (m/s^2)
    samples: int
    speed_rms: float    # RMS horizontal body speed of the samples used (m/s): the fit's excitation


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    return np.column_stack([np.convolve(x[:, j], k, mode="same") for j in range(x.shape[1])])


def fit_rotor_drag(t, v_world, R, thrust_n=None, mass: float | None = None,
                   smooth_s: float = 0.3, min_speed: float = 0.0) -> DragFit:
    """The fit of the module docstring on samples t (N,) s, v_world (N, 3), R (N, 3, 3), and
    optionally the thrust (N,) N at the same instants with the mass (kg)."""
    t, v, R = np.asarray(t, float), np.asarray(v_world, float), np.asarray(R, float)
    if t.ndim != 1 or len(t) < 20 or v.shape != (len(t), 3) or R.shape != (len(t), 3, 3):
        raise ValueError(f"need >= 20 samples of t (N,), v (N, 3), R (N, 3, 3); got {t.shape}, "
                         f"{v.shape}, {R.shape}")
    if not np.all(np.diff(t) > 0):
        raise ValueError("sample times must increase")
    if thrust_n is not None and (mass is None or not mass > 0):
        raise ValueError("a thrust needs the vehicle mass (kg) to be given")
    n = max(1, int(round(smooth_s / float(np.median(np.diff(t))))))
    vs = _smooth(v, n)
    acc = np.gradient(vs, t, axis=0)
    keep = slice(n, len(t) - n)                   # the smoothing's edges are biased
    Rt = np.transpose(R, (0, 2, 1))
    a_b = np.einsum("nij,nj->ni", Rt, acc + G * np.array((0.0, 0.0, 1.0)))[keep]
    v_b = np.einsum("nij,nj->ni", Rt, vs)[keep]
    if thrust_n is not None:
        T = _smooth(np.asarray(thrust_n, float)[:, None], n)[keep, 0]
        s = T / (mass * G)
    else:
        s = np.ones(len(a_b))
    fast = np.hypot(v_b[:, 0], v_b[:, 1]) >= min_speed
    d, c, res = [], [], []
    for axis in range(3):
        if axis == 2 and thrust_n is None:
            d.append(float("nan")), c.append(float("nan")), res.append(float("nan"))
            continue
        y = a_b[fast, axis] - (T[fast] / mass if axis == 2 else 0.0)
        x = -(s[fast] * v_b[fast, axis] if axis < 2 else v_b[fast, axis])
        A = np.column_stack((x, np.ones_like(x)))
        (d_k, c_k), *_ = np.linalg.lstsq(A, y, rcond=None)
        d.append(float(d_k)), c.append(float(c_k))
        res.append(float(np.sqrt(np.mean((A @ (d_k, c_k) - y) ** 2))))
    speed = float(np.sqrt(np.mean(v_b[fast, 0] ** 2 + v_b[fast, 1] ** 2)))
    return DragFit(tuple(d), tuple(c), tuple(res), int(fast.sum()), speed)


def fit_bag(path, ns: str = "/uav1", mass: float | None = None, start_s: float = 0.0,
            min_speed: float = 0.2) -> DragFit:
    """Fit from the ``<ns>/odom`` of a flight bag (and ``<ns>/setpoint/thrust_rates`` when
    there and ``mass`` is given), from ``start_s`` s after the first odometry."""
    from tps_sim_bridge.bags.extract import load
    fl = load(path)
    if ns not in fl.odom:
        raise ValueError(f"{path}: no {ns}/odom (has {sorted(fl.odom)})")
    od = fl.odom[ns]
    sel = od.stamp >= od.stamp[0] + start_s
    t, R = od.stamp[sel], od.R[sel]
    v = np.einsum("nij,nj->ni", R, od.v_body[sel])
    thrust = None
    sp = fl.setpoints.get(ns)
    if sp is not None and sp.kind == "thrust_rates" and mass is not None:
        thrust = np.interp(t, sp.stamp, sp.values[:, 0])
    return fit_rotor_drag(t, v, R, thrust, mass, min_speed=min_speed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tps_sim_bridge.bags.drag_fit", description=__doc__.split("\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--ns", default="/uav1", help="vehicle namespace (default /uav1)")
    ap.add_argument("--mass", type=float, help="vehicle mass (kg): with a thrust_rates bag, fits d_z too")
    ap.add_argument("--start-s", type=float, default=0.0, help="skip this much of the flight (s)")
    a = ap.parse_args(argv)
    try:
        f = fit_bag(a.bag, a.ns, a.mass, a.start_s)
    except (ValueError, OSError) as e:
        print(f"drag_fit: {e}", file=sys.stderr)
        return 2
    dz = "n/a (no thrust)" if np.isnan(f.d[2]) else f"{f.d[2]:.4f}"
    print(f"rotor_drag: [{f.d[0]:.4f}, {f.d[1]:.4f}, {'0.0' if np.isnan(f.d[2]) else f'{f.d[2]:.4f}'}]"
          f"   # d_z {dz}; {f.samples} samples, RMS horizontal speed {f.speed_rms:.2f} m/s, "
          f"residual RMS {', '.join(f'{r:.3f}' for r in f.residual_rms)} m/s^2")
    return 0


if __name__ == "__main__":
    sys.exit(main())
