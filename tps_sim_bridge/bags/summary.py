"""The numbers of a flight report (no rclpy): a :class:`Flight` -> a JSON-able dict + Markdown.

Conventions (also in docs/interfaces.md):

* time axis: header stamps (s) minus the first odometry stamp; receive-time-only data
  (status strings) is put on it as is when recorder and stamps share a clock, else (they
  differ by more than 1 s: recorder on wall time, flight on sim time) mapped through the
  odometry's (receive time, stamp) pairs (:func:`log_to_axis`);
* tracking error: the rows of controller/state in TRACKING segments with trajectory time
  t >= ``settle_time``; error = odometry position (linearly interpolated at the row's
  odometry stamp) minus the recorded reference; the tracked body is the one (vehicle or
  /load) closest to the reference on average (the load for load systems);
* cable angles: load position interpolated at the vehicle stamps, over the same
  settling window (from the first TRACKING row + settle_time to the last TRACKING row:
  not the landing, where the cable goes slack);
* orientation error (a manipulator, thesis 2.6): the state column ``n_err`` = |n - n_star| (the
  measured bar direction against its reference) over the tracking error's rows;
* estimator error: state columns ``b_hat*`` against ``b_true`` (given) or ``b_true*`` columns;
* latency: setpoint receive time minus the odometry stamp it carries;
* dropped: bag_record's counts, and gaps in each odometry / setpoint stamp sequence.
"""
from __future__ import annotations

import math

import numpy as np

from tps_sim_bridge.bags import metrics
from tps_sim_bridge.bags.extract import Flight
from tps_sim_bridge.bags.shadow import REF_LABELS, segment_starts

CLOCK_MISMATCH_S = 1.0


def _clean(x):
    """JSON-able: NaN -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def clock_offset(fl: Flight) -> float:
    """median(receive - stamp) of the odometry when it exceeds CLOCK_MISMATCH_S, else 0."""
    lat = [np.median(o.log - o.stamp) for o in fl.odom.values() if len(o.stamp)]
    off = float(np.median(lat)) if lat else 0.0
    return off if abs(off) > CLOCK_MISMATCH_S else 0.0


def log_to_axis(fl: Flight, log: np.ndarray) -> np.ndarray:
    """Receive times -> the plot's time axis (stamp clock - t0). Same clock: log - t0.
    Different clocks (recorder on wall time, flight on sim time, which may run slower or
    faster): through the odometry's (receive, stamp) pairs, interpolated, and extended at
    rate 1 before the first / after the last odometry."""
    log = np.asarray(log, float)
    if clock_offset(fl) == 0.0 or not fl.odom:
        return log - fl.t0
    o = max(fl.odom.values(), key=lambda x: len(x.stamp))
    order = np.argsort(o.log, kind="stable")
    lg, st = o.log[order], np.maximum.accumulate(o.stamp[order])
    out = np.interp(log, lg, st)
    out = np.where(log < lg[0], st[0] - (lg[0] - log), out)
    out = np.where(log > lg[-1], st[-1] + (log - lg[-1]), out)
    return out - fl.t0


def modes(fl: Flight, ns: str):
    """(row modes, warnings) of ns's controller/state rows from its controller/status."""
    st = fl.state[ns]
    ev = next((e for e in fl.events if e.topic == f"{ns.rstrip('/')}/controller/status"), None)
    warnings = []
    t = st.col("t")
    if t is None:
        return np.array(["UNKNOWN"] * len(st.log)), ["controller/state has no 't' column"]
    on = [] if ev is None else [(int(round(l * 1e9)), s) for l, s in zip(ev.log, ev.text)
                                if " output=on" in s]
    starts = segment_starts(list(t), [int(round(l * 1e9)) for l in st.log], on, warnings)
    out = np.empty(len(t), dtype=object)
    bounds = [i for i, _ in starts] + [len(t)]
    for (a, status), b in zip(starts, bounds[1:]):
        out[a:b] = status.split(" ", 1)[0]
    return out, warnings


def tracking(fl: Flight, ns: str, settle_time: float) -> dict | None:
    st = fl.state.get(ns)
    if st is None or not all(n in st.labels for n in REF_LABELS) or st.col("stamp") is None:
        return None
    mode, warnings = modes(fl, ns)
    ref = np.stack([st.col(n) for n in REF_LABELS[:3]], axis=1)
    stamp, t = st.col("stamp"), st.col("t")
    best = None
    for body in [ns, "/load"]:
        o = fl.odom.get(body)
        if o is None or len(o.stamp) < 2:
            continue
        p = metrics.interp_rows(stamp, o.stamp, o.p)
        err = p - ref
        score = float(np.mean(np.linalg.norm(err, axis=1)))
        if best is None or score < best[0]:
            best = (score, body, err)
    if best is None:
        return {"available": False, "why": f"no odometry for {ns} or /load"}
    _, body, err = best
    track = mode == "TRACKING"
    window = track & metrics.after(t, settle_time)
    rms, mx = metrics.rms_max(err[window])
    return {"available": True, "tracked_body": body, "settle_time_s": settle_time,
            "samples": int(window.sum()), "rms_m": rms, "max_m": mx,
            "rms_per_axis_m": [float(np.sqrt(np.mean(err[window, j] ** 2))) if window.any()
                               else math.nan for j in range(3)],
            "tracking_rows": int(track.sum()), "warnings": warnings,
            "_err": err, "_mode": mode, "_t_axis": stamp - fl.t0,
            "_track_start": float(stamp[track][0] - fl.t0) if track.any() else math.nan,
            "_track_end": float(stamp[track][-1] - fl.t0) if track.any() else math.nan}


def cable(fl: Flight, ns: str, start: float, settle_time: float, end: float = math.inf) -> dict | None:
    veh, load = fl.odom.get(ns), fl.odom.get("/load")
    if veh is None or load is None or ns == "/load":
        return None
    inside = (veh.stamp >= load.stamp[0]) & (veh.stamp <= load.stamp[-1])
    ts = veh.stamp[inside]
    ang = metrics.cable_angles(veh.p[inside], metrics.interp_rows(ts, load.stamp, load.p))
    t_axis = ts - fl.t0
    begin = (start if math.isfinite(start) else 0.0) + settle_time
    end = end if math.isfinite(end) else math.inf
    w = (t_axis >= begin) & (t_axis <= end)
    deg = np.degrees(ang[w])
    std = deg[:, :2].std(axis=0) if len(deg) else np.array([math.nan, math.nan])
    return {"from_s": begin, "to_s": end if math.isfinite(end) else None, "samples": int(w.sum()), "std_x_deg": float(std[0]),
            "std_y_deg": float(std[1]), "std_max_deg": float(np.max(std)),
            "max_total_deg": float(deg[:, 2].max()) if len(deg) else math.nan,
            "_t": t_axis, "_angles": ang}


def orientation(fl: Flight, ns: str, settle_time: float) -> dict | None:
    """|n - n_star| of a manipulator (controller/state column n_err) over the TRACKING rows with
    t >= settle_time; None without that column."""
    st = fl.state.get(ns)
    if st is None or "n_err" not in st.labels or st.col("t") is None:
        return None
    mode, _ = modes(fl, ns)
    e, t = st.col("n_err"), st.col("t")
    window = (mode == "TRACKING") & metrics.after(t, settle_time)
    rms, mx = metrics.rms_max(e[window])
    return {"settle_time_s": settle_time, "samples": int(window.sum()), "rms": rms, "max": mx,
            "rms_deg": math.degrees(2 * math.asin(min(rms / 2, 1.0))) if rms == rms else math.nan}


def estimator(fl: Flight, ns: str, b_true, settle_time: float) -> dict | None:
    st = fl.state.get(ns)
    if st is None:
        return None
    cols = [n for n in st.labels if n.startswith("b_hat")]
    if not cols:
        return None
    b_hat = np.stack([st.col(n) for n in cols], axis=1)
    truth_cols = [n for n in st.labels if n.startswith("b_true")]
    if b_true is not None:
        truth = np.broadcast_to(np.asarray(b_true, float), b_hat.shape)
        source = "given (--b-true)"
    elif len(truth_cols) == len(cols):
        truth = np.stack([st.col(n) for n in truth_cols], axis=1)
        source = "controller/state b_true columns"
    else:
        return {"columns": cols, "truth": None, "final_b_hat": b_hat[-1].tolist(),
                "_t": st.col("stamp") - fl.t0, "_b_hat": b_hat, "_truth": None}
    err = b_hat - truth
    t = st.col("t")
    w = metrics.after(t, settle_time) if t is not None else np.ones(len(err), bool)
    rms, _ = metrics.rms_max(err[w])
    return {"columns": cols, "truth": source, "final_b_hat": b_hat[-1].tolist(),
            "final_error": float(np.linalg.norm(err[-1])), "rms_error_after_settle": rms,
            "_t": st.col("stamp") - fl.t0, "_b_hat": b_hat, "_truth": truth}


def synchronization(fl: Flight, threshold: float) -> dict | None:
    """Angles between every pair of agents over time: full relative rotations from the
    odometry, and -- when the agents' sync_agent messages are in the bag -- the angles between
    their synchronized directions R_i n_bar_i (the S2 law's goal; its yaw stays free)."""
    agents = sorted(ns for ns in fl.odom if ns != "/load")
    if len(agents) < 2 or not any("sync" in t for t in fl.topics):
        return None
    base = fl.odom[agents[0]]
    pairs, angles = [], []
    t = base.stamp
    for i, a in enumerate(agents):
        for b in agents[i + 1:]:
            # attitude of b at a's stamps: nearest sample (rotations are not interpolated linearly)
            ra, rb = fl.odom[a], fl.odom[b]
            ia = np.clip(np.searchsorted(ra.stamp, t), 0, len(ra.stamp) - 1)
            ib = np.clip(np.searchsorted(rb.stamp, t), 0, len(rb.stamp) - 1)
            pairs.append(f"{a}-{b}")
            angles.append(metrics.relative_angle(ra.R[ia], rb.R[ib]))
    ang = np.stack(angles, axis=1)
    out = {"pairs": pairs, "threshold_rad": threshold,
           "time_to_sync_s": metrics.time_to_sync(t - fl.t0, ang, threshold),
           "final_max_angle_rad": float(ang[-1].max()), "note": "all pairs of agents "
           "(the neighbour graph is not in the bag)", "_t": t - fl.t0, "_angles": ang}
    senders = sorted(fl.sync)
    if len(senders) >= 2:
        ts = fl.sync[senders[0]][0]
        dirs = []
        for ns in senders:     # each agent's newest direction at or before the first's stamps
            st, d = fl.sync[ns]
            k = np.clip(np.searchsorted(st, ts, side="right") - 1, 0, len(st) - 1)
            dirs.append(d[k])
        worst = np.zeros(len(ts))
        for i in range(len(senders)):
            for j in range(i + 1, len(senders)):
                c = np.clip(np.einsum("ij,ij->i", dirs[i], dirs[j]), -1.0, 1.0)
                worst = np.maximum(worst, np.degrees(np.arccos(c)))
        out["directions"] = {"agents": senders, "initial_max_deg": float(worst[0]),
                             "final_max_deg": float(worst[-1]),
                             "time_to_sync_s": metrics.time_to_sync(ts - fl.t0, worst[:, None],
                                                                    math.degrees(threshold))}
    return out


def separation(fl: Flight) -> dict | None:
    """Group metric of several vehicles: the least distance between any two (odometry, the
    other's position linearly interpolated at one's stamps, over the time both are recorded)."""
    vehicles = sorted(ns for ns in fl.odom if ns != "/load" and not ns.endswith("_load"))
    if len(vehicles) < 2:
        return None
    pairs = {}
    for i, a in enumerate(vehicles):
        for b in vehicles[i + 1:]:
            oa, ob = fl.odom[a], fl.odom[b]
            t = oa.stamp[(oa.stamp >= ob.stamp[0]) & (oa.stamp <= ob.stamp[-1])]
            if t.size == 0:
                continue
            pa = np.column_stack([np.interp(t, oa.stamp, oa.p[:, k]) for k in range(3)])
            pb = np.column_stack([np.interp(t, ob.stamp, ob.p[:, k]) for k in range(3)])
            d = np.linalg.norm(pa - pb, axis=1)
            j = int(np.argmin(d))
            pairs[f"{a}-{b}"] = {"min_m": float(d[j]), "at_s": float(t[j] - fl.t0)}
    if not pairs:
        return None
    worst = min(pairs, key=lambda k: pairs[k]["min_m"])
    return {"min_separation_m": pairs[worst]["min_m"], "pair": worst, "pairs": pairs}


def events(fl: Flight) -> list[dict]:
    """Everything on the event axis: mode/status changes, abort requests, bridge/failsafe
    statuses, tracking_lost changes, saturation spans."""
    out = []
    for e in fl.events:
        for t, text in zip(log_to_axis(fl, e.log), e.text):
            if e.topic.endswith("controller/abort") and text == "NONE":
                continue
            out.append({"t": float(t), "topic": e.topic, "text": text})
    for ns, st in fl.state.items():
        stamp = st.col("stamp")
        for name in ("sat_thrust", "sat_tilt"):
            col = st.col(name)
            if col is None or stamp is None:
                continue
            for a, b in metrics.spans(stamp - fl.t0, col > 0.5):
                out.append({"t": a, "t_end": b, "topic": f"{ns}/controller/state",
                            "text": f"{name} saturated"})
    return sorted(out, key=lambda e: e["t"])


def dropped(fl: Flight) -> dict:
    out = {"recorder": fl.counts, "stream_gaps": {}}
    for ns, o in fl.odom.items():
        out["stream_gaps"][f"{ns.rstrip('/')}/odom"] = metrics.gaps(o.stamp)
    for ns, s in fl.setpoints.items():
        out["stream_gaps"][f"{ns.rstrip('/')}/setpoint/{s.kind}"] = metrics.gaps(np.unique(s.stamp))
    return out


def summarize(fl: Flight, settle_time: float = 5.0, b_true=None, sync_threshold: float = 0.05):
    """(summary dict for summary.json, private arrays for the plots)."""
    s = {"bag": str(fl.path), "topics": {t: {"type": ty, "count": n}
                                          for t, (ty, n) in sorted(fl.topics.items())},
         "time_origin_stamp_s": fl.t0, "clock_offset_s": clock_offset(fl),
         "lacks": list(fl.lacks), "vehicles": {}}
    arrays = {"vehicles": {}}
    for ns in sorted(set(fl.state) | set(fl.setpoints) | {n for n in fl.odom if n != "/load"}):
        v, a = {}, {}
        tr = tracking(fl, ns, settle_time)
        start = end = math.nan
        if tr is not None and tr.get("available"):
            start, end = tr["_track_start"], tr["_track_end"]
            a["tracking"] = {k: tr.pop(k) for k in [k for k in tr if k.startswith("_")]}
        v["tracking_error"] = tr if tr is not None else {
            "available": False, "why": "controller/state with ref_x, ref_y, ref_z, yaw_ref and "
            "stamp is not in the bag"}
        cb = cable(fl, ns, start, settle_time, end)
        if cb is not None:
            a["cable"] = {"t": cb.pop("_t"), "angles": cb.pop("_angles")}
        v["cable_angles"] = cb
        ori = orientation(fl, ns, settle_time)
        if ori is not None:
            v["orientation_error"] = ori
        es = estimator(fl, ns, b_true, settle_time)
        if es is not None:
            a["estimator"] = {k[1:]: es.pop(k) for k in ("_t", "_b_hat", "_truth")}
        v["estimator"] = es
        sp = fl.setpoints.get(ns)
        if sp is not None:
            lat = metrics.latency(sp.log, sp.stamp)
            mismatch = abs(lat["median_s"]) > CLOCK_MISMATCH_S
            stamps = np.unique(sp.stamp)
            stamp_rate = metrics.rate(stamps)["rate_hz"]
            in_track = stamps[(stamps - fl.t0 >= start) & (stamps - fl.t0 <= end)] if start == start else stamps[:0]
            v["setpoints"] = {"kind": sp.kind, **metrics.rate(sp.log),
                              "rate_hz_stamp_clock": stamp_rate,
                              # while TRACKING, on the stamp clock: what the control loop delivered
                              "tracking_rate_hz": metrics.rate(in_track)["rate_hz"],
                              "latency": None if mismatch else lat,
                              "latency_note": ("recorder clock and stamps differ: not "
                                               "measurable from this bag") if mismatch else
                              "setpoint receive time - odometry stamp it carries"}
        s["vehicles"][ns] = v
        arrays["vehicles"][ns] = a
    sy = synchronization(fl, sync_threshold)
    if sy is not None:
        arrays["sync"] = {"t": sy.pop("_t"), "angles": sy.pop("_angles"), "pairs": sy["pairs"]}
    s["synchronization"] = sy
    s["group"] = separation(fl)
    s["events"] = events(fl)
    s["dropped"] = dropped(fl)
    return _clean(s), arrays


def markdown(s: dict) -> str:
    """summary.md: the same numbers for a person."""
    L = [f"# Flight report: `{s['bag']}`", ""]

    def f(x, unit="", scale=1.0, nd=4):
        return "n/a" if x is None else f"{x * scale:.{nd}g}{unit}"
    for ns, v in s["vehicles"].items():
        L += [f"## {ns}", ""]
        tr = v["tracking_error"]
        if tr.get("available"):
            L.append(f"* tracking error ({tr['tracked_body']}, TRACKING rows with t >= "
                     f"{tr['settle_time_s']:g} s, {tr['samples']} samples): RMS "
                     f"{f(tr['rms_m'], ' mm', 1e3)}, max {f(tr['max_m'], ' mm', 1e3)}")
        else:
            L.append(f"* tracking error: not available ({tr.get('why')})")
        cb = v["cable_angles"]
        if cb:
            to = "the end" if cb.get("to_s") is None else f"{cb['to_s']:.1f} s"
            L.append(f"* cable angle std from {cb['from_s']:.1f} s to {to}: x {f(cb['std_x_deg'], ' deg')}, "
                     f"y {f(cb['std_y_deg'], ' deg')} (max total {f(cb['max_total_deg'], ' deg')})")
        ori = v.get("orientation_error")
        if ori:
            L.append(f"* manipulator direction error |n - n_star| (TRACKING rows with t >= "
                     f"{ori['settle_time_s']:g} s, {ori['samples']} samples): RMS {f(ori['rms'])} "
                     f"({f(ori['rms_deg'], ' deg')}), max {f(ori['max'])}")
        es = v["estimator"]
        if es:
            if es.get("truth"):
                L.append(f"* estimator: final b_hat {es['final_b_hat']}, final error "
                         f"{f(es['final_error'], ' N')}, RMS after settling "
                         f"{f(es['rms_error_after_settle'], ' N')} (truth: {es['truth']})")
            else:
                L.append(f"* estimator: final b_hat {es['final_b_hat']} (truth unknown)")
        sp = v.get("setpoints")
        if sp:
            lat = sp["latency"]
            L.append(f"* setpoints ({sp['kind']}): {sp['count']} at {f(sp['rate_hz'], ' Hz')} "
                     f"received ({f(sp['rate_hz_stamp_clock'], ' Hz')} on the stamp clock), "
                     f"interval p99 {f(sp['interval_p99_s'], ' ms', 1e3)}; latency "
                     + (f"median {f(lat['median_s'], ' ms', 1e3)}, p99 {f(lat['p99_s'], ' ms', 1e3)}, "
                        f"max {f(lat['max_s'], ' ms', 1e3)}" if lat else sp["latency_note"]))
        L.append("")
    sy = s["synchronization"]
    if sy:
        L += ["## Synchronization", "", f"* time to synchronization (all pair angles < "
              f"{sy['threshold_rad']:g} rad): {f(sy['time_to_sync_s'], ' s')}", ""]
        di = sy.get("directions")
        if di:
            L[-1:] = [f"* synchronized directions R_i n_bar_i ({len(di['agents'])} agents): largest pair "
                      f"angle {f(di['initial_max_deg'], ' deg')} at the start, {f(di['final_max_deg'], ' deg')} "
                      f"at the end; all within {math.degrees(sy['threshold_rad']):.3g} deg from "
                      f"{f(di['time_to_sync_s'], ' s')}", ""]
    gr = s.get("group")
    if gr:
        L += ["## Group", "", f"* least separation {f(gr['min_separation_m'], ' m')} ({gr['pair']}, at "
              f"{gr['pairs'][gr['pair']]['at_s']:.1f} s)", ""]
    L += ["## Dropped messages", ""]
    rec = s["dropped"]["recorder"]
    if rec:
        for t, c in rec.items():
            L.append(f"* `{t}`: received {c['received']}, written {c['written']}, lost "
                     f"{c['write_failed'] + c['dds_lost']}" + ("" if c["subscribed"] else
                                                              " (never published)"))
    else:
        L.append("* recorder counts: not in the bag")
    for t, g in s["dropped"]["stream_gaps"].items():
        L.append(f"* `{t}` stamp gaps: {g['gaps']} (about {g['missing']} messages missing, "
                 f"longest {f(g['longest_s'], ' s')})")
    L += ["", "## Events", ""]
    L += [f"* {e['t']:.3f} s `{e['topic']}`: {e['text']}" for e in s["events"]] or ["* none"]
    if s["lacks"]:
        L += ["", "## Not in the bag", ""] + [f"* {x}" for x in s["lacks"]]
    return "\n".join(L) + "\n"
