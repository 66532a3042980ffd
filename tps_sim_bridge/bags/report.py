"""Flight-report plots (matplotlib, Agg backend; no rclpy). Each function writes one PNG and
returns its path, or None when the bag lacks what it needs (the caller says so).

Time axis everywhere: seconds since the first odometry stamp. Vertical lines mark events:
red = abort / failsafe / land, orange = hold / output withheld / tracking lost, grey = other
mode changes; saturation spans are shaded.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tps_sim_bridge.bags.extract import Flight  # noqa: E402
from tps_sim_bridge.bags.metrics import format_deg  # noqa: E402
from tps_sim_bridge.bags.shadow import REF_LABELS  # noqa: E402

DPI = 110


def _event_color(text: str) -> str:
    up = text.upper()
    if any(w in up for w in ("ABORT", "FAILSAFE", "LAND", "BRAKE", "LOST=TRUE")):
        return "tab:red"
    if any(w in up for w in ("HOLD", "WITHHELD", "STALE", "LINK_LOST")):
        return "tab:orange"
    if any(w in up for w in ("TRACKING", "ACTIVE", "LOST=FALSE")):
        return "tab:green"
    return "0.6"


def _gapped(t, y):
    """t, y with a NaN row inserted in every gap longer than 3 median intervals, so that
    a dropout shows as a break, not as a line drawn across it."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 3:
        return t, y
    dt = np.diff(t)
    cut = np.flatnonzero(dt > 3.0 * np.median(dt)) + 1
    if not len(cut):
        return t, y
    nan_row = np.full((len(cut),) + y.shape[1:], np.nan)
    return np.insert(t, cut, np.nan), np.insert(y, cut, nan_row, axis=0)


def _short(e) -> str:
    text = e["text"]
    if e["topic"].endswith("controller/status"):
        text = text.split(":", 1)[0]
    return text if len(text) <= 40 else text[:39] + "~"


def _mark_events(ax, events):
    """Events over the data already drawn; the x range stays the data's (events.png has all)."""
    lim = ax.get_xlim()
    for e in events:
        if "t_end" in e:
            ax.axvspan(e["t"], max(e["t_end"], e["t"] + 1e-3), color="tab:purple", alpha=0.12, lw=0)
        else:
            ax.axvline(e["t"], color=_event_color(e["text"]), lw=0.8, ls="--", alpha=0.8)
    ax.set_xlim(lim)


def _finish(fig, ax, events, ylabel: str, title: str, out: Path, name: str) -> Path:
    """Events, labels, grid, legend, save: the tail of every single-axes time plot."""
    _mark_events(ax, events)
    ax.set_xlabel("time since first odometry (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, name)


def _save(fig, out: Path, name: str) -> Path:
    path = out / name
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _ns_name(ns: str) -> str:
    return ns.strip("/").replace("/", "_") or "root"


def path_3d(fl: Flight, ns: str, arrays: dict, summary: dict, out: Path) -> Path | None:
    st = fl.state.get(ns)
    tr = summary["vehicles"][ns]["tracking_error"]
    bodies = [b for b in (ns, "/load") if b in fl.odom]
    if not bodies:
        return None
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    for b, color in zip(bodies, ("tab:blue", "tab:green")):
        p = fl.odom[b].p
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=1.2, label=f"{b} (odometry)")
        ax.scatter(*p[0], color=color, marker="o", s=25)
    if st is not None and all(n in st.labels for n in REF_LABELS):
        ref = np.stack([st.col(n) for n in REF_LABELS[:3]], axis=1)
        what = tr.get("tracked_body", ns) if tr.get("available") else ns
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1.0, label=f"reference ({what})")
    if "/load" in fl.odom and ns in fl.odom:
        veh, load = fl.odom[ns], fl.odom["/load"]
        for k in np.linspace(0, len(veh.stamp) - 1, 12).astype(int):
            j = min(np.searchsorted(load.stamp, veh.stamp[k]), len(load.stamp) - 1)
            seg = np.stack([veh.p[k], load.p[j]])
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="0.5", lw=0.6)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.set_title(f"{ns}: path vs reference (world ENU; dots: start; grey: cable)")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, out, f"path_3d_{_ns_name(ns)}.png")


def position_error(fl, ns, arrays, summary, out) -> Path | None:
    a = arrays["vehicles"][ns].get("tracking")
    if a is None:
        return None
    tr = summary["vehicles"][ns]["tracking_error"]
    t, e, mode = a["_t_axis"], a["_err"], a["_mode"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    tg, eg = _gapped(t, e)
    for j, (c, lab) in enumerate(zip(("tab:red", "tab:green", "tab:blue"), "xyz")):
        ax1.plot(tg, 1e3 * eg[:, j], color=c, lw=1.0, label=f"e_{lab}")
    norm = np.linalg.norm(e, axis=1)
    ax2.semilogy(tg, np.maximum(1e3 * np.linalg.norm(eg, axis=1), 1e-3), color="k", lw=1.0,
                 label="|e|")
    settled = (mode == "TRACKING") & (a["_t_axis"] >= a["_track_start"] + tr["settle_time_s"])
    if settled.any():
        big = float(np.max(np.abs(e[settled]))) * 1e3
        if big > 0 and big * 4 < float(np.nanmax(np.abs(eg))) * 1e3:
            ax1.set_ylim(-3 * big, 3 * big)   # the settled error, not the transient, sets the scale
            ax1.text(0.01, 0.97, "y range: 3x the settled error (transient clipped)",
                     transform=ax1.transAxes, va="top", fontsize=8)
    track = mode == "TRACKING"
    if track.any():
        ax2.semilogy(t[~track], np.maximum(1e3 * norm[~track], 1e-3), ".", color="0.6", ms=2,
                     label="not TRACKING")
        t_start = a["_track_start"]
        for ax in (ax1, ax2):
            ax.axvline(t_start + tr["settle_time_s"], color="k", lw=0.8, ls=":")
        ax2.text(t_start + tr["settle_time_s"], ax2.get_ylim()[1], " settled", va="top", fontsize=8)
    for ax in (ax1, ax2):
        _mark_events(ax, summary["events"])
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    ax1.set_ylabel("error (mm)")
    ax2.set_ylabel("|error| (mm, log)")
    ax2.set_xlabel("time since first odometry (s)")
    rms = tr.get("rms_m")
    ax1.set_title(f"{ns}: position error of {tr['tracked_body']} (odometry - reference); "
                  f"RMS after settling {'n/a' if rms is None else f'{1e3 * rms:.2f} mm'}")
    fig.tight_layout()
    return _save(fig, out, f"position_error_{_ns_name(ns)}.png")


def cable_angles(fl, ns, arrays, summary, out) -> Path | None:
    a = arrays["vehicles"][ns].get("cable")
    if a is None:
        return None
    cb = summary["vehicles"][ns]["cable_angles"]
    fig, ax = plt.subplots(figsize=(10, 4))
    tg, deg = _gapped(a["t"], np.degrees(a["angles"]))
    ax.plot(tg, deg[:, 0], lw=1.0, label=f"swing x (std {format_deg(cb['std_x_deg'])})")
    ax.plot(tg, deg[:, 1], lw=1.0, label=f"swing y (std {format_deg(cb['std_y_deg'])})")
    ax.plot(tg, deg[:, 2], "k", lw=0.8, alpha=0.6, label="from vertical")
    ax.axvline(cb["from_s"], color="k", lw=0.8, ls=":")
    return _finish(fig, ax, summary["events"], "cable angle (deg)",
                   f"{ns}: cable angles (load relative to vehicle; std from {cb['from_s']:.1f} s, "
                   "dotted)", out, f"cable_angles_{_ns_name(ns)}.png")


def estimator(fl, ns, arrays, summary, out) -> Path | None:
    a = arrays["vehicles"][ns].get("estimator")
    if a is None:
        return None
    es = summary["vehicles"][ns]["estimator"]
    fig, ax = plt.subplots(figsize=(10, 4))
    for j, name in enumerate(es["columns"]):
        line, = ax.plot(*_gapped(a["t"], a["b_hat"][:, j]), lw=1.2, label=name)
        if a["truth"] is not None:
            ax.plot(a["t"], a["truth"][:, j], ls="--", color=line.get_color(), lw=1.0,
                    label=f"{name.replace('b_hat', 'b')} truth")
    title = f"{ns}: disturbance estimate" + ("" if a["truth"] is not None else " (truth unknown)")
    return _finish(fig, ax, summary["events"], "thrust disturbance (N)", title, out,
                   f"estimator_{_ns_name(ns)}.png")


def commands(fl, ns, arrays, summary, out) -> Path | None:
    sp = fl.setpoints.get(ns)
    if sp is None:
        return None
    t, v = _gapped(sp.stamp - fl.t0, sp.values)
    od = fl.odom.get(ns)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    if sp.kind == "force":
        thrust = np.linalg.norm(v[:, :3], axis=1)
        tilt = np.degrees(np.arctan2(np.hypot(v[:, 0], v[:, 1]), v[:, 2]))
        ax2.plot(t, tilt, lw=1.0, label="commanded tilt")
        ax2.plot(t, np.degrees(v[:, 3]), lw=1.0, label="yaw reference")
        if od is not None:
            ax2.plot(od.stamp - fl.t0, np.degrees(np.arccos(np.clip(od.R[:, 2, 2], -1, 1))),
                     lw=0.8, alpha=0.7, label="measured tilt")
            ax2.plot(od.stamp - fl.t0, np.degrees(np.arctan2(od.R[:, 1, 0], od.R[:, 0, 0])),
                     lw=0.8, alpha=0.7, label="measured yaw")
        ax2.set_ylabel("attitude (deg)")
    elif sp.kind == "thrust_rates":
        thrust = v[:, 0]
        for j, lab in enumerate(("roll rate p", "pitch rate q", "yaw rate r")):
            line, = ax2.plot(t, v[:, j + 1], lw=1.0, label=f"commanded {lab}")
            if od is not None:
                ax2.plot(od.stamp - fl.t0, od.w_body[:, j], lw=0.7, alpha=0.6,
                         color=line.get_color(), ls=":")
        ax2.set_ylabel("body rates (rad/s; dotted: measured)")
    else:
        thrust = v[:, 0]
        for j, lab in enumerate(("tau_x", "tau_y", "tau_z")):
            ax2.plot(t, v[:, j + 1], lw=1.0, label=lab)
        ax2.set_ylabel("body torque (N m)")
    ax1.plot(t, thrust, "k", lw=1.0, label="commanded thrust")
    ax1.set_ylabel("thrust (N)")
    ax2.set_xlabel("time since first odometry (s)")
    ax1.set_title(f"{ns}: commands ({sp.kind}); shaded: saturation, dashed: events")
    for ax in (ax1, ax2):
        _mark_events(ax, summary["events"])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, out, f"commands_{_ns_name(ns)}.png")


def timeline(fl, arrays, summary, out) -> Path | None:
    evs = summary["events"]
    if not evs:
        return None
    topics = sorted({e["topic"] for e in evs})
    names = [t.replace("controller/state", "saturation (controller/state)") for t in topics]
    fig, ax = plt.subplots(figsize=(11, 1.2 + 0.6 * len(topics)))
    for y, topic in enumerate(topics):
        mine = [e for e in evs if e["topic"] == topic]
        for k, e in enumerate(mine):
            if "t_end" in e:
                ax.barh(y, max(e["t_end"] - e["t"], 0.02), left=e["t"], height=0.5,
                        color="tab:purple", alpha=0.5)
                continue
            ax.plot(e["t"], y, "|", ms=16, mew=2, color=_event_color(e["text"]))
            ax.annotate(_short(e), (e["t"], y), xytext=(3, 6 + 7 * (k % 2)),
                        textcoords="offset points", fontsize=7, rotation=0)
    ax.set_yticks(range(len(topics)))
    ax.set_yticklabels(names, fontsize=8)
    ax.set_ylim(-0.6, len(topics) - 0.2)
    ends = [o.stamp[-1] - fl.t0 for o in fl.odom.values()]
    lo = min(0.0, min(e["t"] for e in evs)) - 0.5
    hi = max([e.get("t_end", e["t"]) for e in evs] + ends)
    ax.set_xlim(lo, hi + 0.15 * (hi - lo) + 0.5)   # room for the last labels
    ax.set_xlabel("time since first odometry (s)")
    ax.set_title("events: modes, requests, failsafe / bridge, tracking, saturation (bars)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, out, "events.png")


def sync_angles(fl, arrays, summary, out) -> Path | None:
    a = arrays.get("sync")
    if a is None:
        return None
    sy = summary["synchronization"]
    fig, ax = plt.subplots(figsize=(10, 4))
    for j, pair in enumerate(a["pairs"]):
        ax.plot(a["t"], np.degrees(a["angles"][:, j]), lw=1.0, label=pair)
    ax.axhline(math.degrees(sy["threshold_rad"]), color="k", ls=":", lw=0.8)
    if sy["time_to_sync_s"] is not None:
        ax.axvline(sy["time_to_sync_s"], color="tab:green", lw=1.0, ls="--")
    return _finish(fig, ax, [], "relative attitude (deg)", "attitude disagreement between "
                   "agents (dotted: threshold, dashed: synchronized)", out, "sync_angles.png")


def write_all(fl: Flight, arrays: dict, summary: dict, out: Path) -> tuple[list, list]:
    """(written PNG paths, [what was not plotted and why])."""
    written, skipped = [], []
    for ns in summary["vehicles"]:
        for fn, why in ((path_3d, "no odometry"),
                        (position_error, "no controller/state reference"),
                        (cable_angles, "no /load/odom"),
                        (estimator, "no b_hat in controller/state"),
                        (commands, "no setpoints")):
            p = fn(fl, ns, arrays, summary, out)
            (written.append(p) if p else skipped.append(f"{fn.__name__} {ns}: {why}"))
    for fn, why in ((timeline, "no events"), (sync_angles, "not a multi-agent sync flight")):
        p = fn(fl, arrays, summary, out)
        (written.append(p) if p else skipped.append(f"{fn.__name__}: {why}"))
    return written, skipped
