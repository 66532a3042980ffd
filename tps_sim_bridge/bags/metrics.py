"""Flight metrics as pure functions on numpy arrays (s, m, rad; no rclpy, no bags)."""
from __future__ import annotations

import math

import numpy as np


def after(t: np.ndarray, t_settle: float) -> np.ndarray:
    """Boolean mask of the samples at or after the settling time."""
    return np.asarray(t) >= t_settle


def rms_max(x: np.ndarray) -> tuple[float, float]:
    """RMS and max of |x| (rows are samples; vectors by their Euclidean norm); NaN, NaN if empty."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    mag = np.linalg.norm(x, axis=1) if x.ndim == 2 else np.abs(x)
    return float(np.sqrt(np.mean(mag ** 2))), float(np.max(mag))


def interp_rows(t_query: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of x (N, k) sampled at increasing t, at t_query.
    Outside [t[0], t[-1]] the ends are held (np.interp)."""
    x = np.asarray(x, dtype=float)
    return np.stack([np.interp(t_query, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def cable_angles(P_vehicle: np.ndarray, p_load: np.ndarray) -> np.ndarray:
    """(N, 3): swing angle about the world x-z plane, y-z plane, and the total angle from
    the downward vertical (rad), of the cable n = (p - P)/|p - P| (ENU, z up).

    Hanging straight down gives (0, 0, 0); a load displaced towards +x gives theta_x > 0.
    """
    d = np.asarray(p_load, float) - np.asarray(P_vehicle, float)
    n = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.stack([np.arctan2(n[:, 0], -n[:, 2]), np.arctan2(n[:, 1], -n[:, 2]),
                     np.arccos(np.clip(-n[:, 2], -1.0, 1.0))], axis=1)


def relative_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle (rad, [0, pi]) of Ra_k^T Rb_k for stacks (N, 3, 3): the attitude disagreement."""
    tr = np.einsum("nji,nji->n", Ra, Rb)  # trace(Ra^T Rb)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def time_to_sync(t: np.ndarray, angles: np.ndarray, threshold: float) -> float:
    """First time from which every column of ``angles`` (N, pairs) stays below ``threshold``
    to the end; NaN if the last sample is not below it."""
    a = np.asarray(angles, float)
    ok = np.all(a.reshape(len(a), -1) < threshold, axis=1)
    if not len(ok) or not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(t[0] if not len(bad) else t[bad[-1] + 1])


def rate(log: np.ndarray) -> dict:
    """Message rate from receive times: rate_hz = (N - 1)/span, interval median/p99/max (s)."""
    log = np.asarray(log, float)
    if len(log) < 2:
        return {"count": int(len(log)), "rate_hz": math.nan, "interval_median_s": math.nan,
                "interval_p99_s": math.nan, "interval_max_s": math.nan}
    dt = np.diff(log)
    return {"count": int(len(log)), "rate_hz": float((len(log) - 1) / (log[-1] - log[0])),
            "interval_median_s": float(np.median(dt)), "interval_p99_s": float(np.percentile(dt, 99)),
            "interval_max_s": float(dt.max())}


def latency(log: np.ndarray, stamp: np.ndarray) -> dict:
    """Receive time minus the stamp carried (s): median, p99, max. Meaningful only when the
    recorder and the stamps share a clock (both sim time, or both wall time)."""
    lat = np.asarray(log, float) - np.asarray(stamp, float)
    if not len(lat):
        return {"median_s": math.nan, "p99_s": math.nan, "max_s": math.nan}
    return {"median_s": float(np.median(lat)), "p99_s": float(np.percentile(lat, 99)),
            "max_s": float(lat.max())}


def gaps(stamp: np.ndarray, factor: float = 1.5) -> dict:
    """Gaps in a periodic stream: intervals longer than ``factor`` x the median interval.
    ``missing`` estimates the messages absent from them (round(dt / median) - 1 each)."""
    s = np.asarray(stamp, float)
    if len(s) < 3:
        return {"gaps": 0, "missing": 0, "longest_s": 0.0, "first_at": math.nan}
    dt = np.diff(s)
    med = float(np.median(dt))
    big = dt > factor * med
    return {"gaps": int(big.sum()), "missing": int(np.sum(np.round(dt[big] / med) - 1)),
            "longest_s": float(dt.max()), "first_at": float(s[:-1][big][0]) if big.any() else math.nan}


def spans(t: np.ndarray, flag: np.ndarray) -> list[tuple[float, float]]:
    """[(start, end)] of the runs where flag is true (end = the last true sample's time)."""
    f = np.asarray(flag, bool)
    out, start = [], None
    for ti, fi in zip(t, f):
        if fi and start is None:
            start = ti
        if fi:
            last = ti
        elif start is not None:
            out.append((float(start), float(last)))
            start = None
    if start is not None:
        out.append((float(start), float(last)))
    return out


def format_deg(x) -> str:
    """A figure in degrees, or 'n/a' when there is none (None or NaN: no sample to judge)."""
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.2f} deg"
