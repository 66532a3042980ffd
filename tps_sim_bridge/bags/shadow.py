"""Shadow replay (no rclpy): re-run the controller core on a bag's recorded odometry and
compare its output with the setpoints recorded from the tps_controller node.

The controller is built exactly as the node builds it: parameters from the same YAML
files (``/**: ros__parameters``, nested keys flattened to ``trajectory.type`` ...) through
tps_control.app.config.load_config and the system adapter registry of tps_control.app.systems;
odometry goes through tps_control.app.odom_gate (frames, quaternion normalisation, body ->
world velocity) and the output through tps_control.app.safety.limit, as in the node.

What the bag must hold (topics resolved in the node's namespace): the vehicle odometry,
the setpoint topic of the output level, ``controller/state`` (its ``t`` and ``stamp`` say
which trajectory time and which odometry each tick used) and ``controller/status`` (the
mode of each segment). Pairing and bookkeeping:

* each controller/state row pairs with the setpoint carrying the same odometry stamp (the
  one received nearest in time, when several ticks used one odometry); rows or setpoints
  without a partner (a best-effort message lost by the recorder) are counted, not compared;
* the supervisor restarts ``t`` at every trajectory change, so a segment starts where ``t``
  decreases; its mode is the n-th ``output=on`` status (one per segment), or the status
  nearest in receive time when the counts differ (then a warning says so);
* TRACKING segments use the configured trajectory; HOLD segments a Hover at the state's
  reference (``ref_x, ref_y, ref_z, yaw_ref``) of their first row; LANDING segments the
  landing descent from that reference, only when their first row is at t = 0 (a landing
  started by a service call between ticks has no recorded anchor: skipped, with the
  reason). Where the state carries the reference, the reconstructed reference is compared
  too (``ref_error``), which checks this bookkeeping.
* load systems: the load odometry used is the one with the vehicle's stamp, else the
  newest older one (exact when both come from one mocap frame, as in SIL). Stateful cores
  (the disturbance estimator) are exact only when no state row was lost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from tps_shell import stamps
from tps_control.app import safety
from tps_control.app.config import ConfigError, load_config
from tps_control.app.odom_gate import OdometryGate, Rejected
from tps_control.app.supervisor import Anchor, landing_trajectory
from tps_control.app.systems import adapter_class
from tps_control import trajectories

from tps_sim_bridge.bags import io

SETPOINT_TOPIC = {"force": "setpoint/force", "thrust_rates": "setpoint/thrust_rates",
                  "torque": "setpoint/thrust_torque"}
REF_LABELS = ("ref_x", "ref_y", "ref_z", "yaw_ref")


class ShadowError(ValueError):
    """The bag or the parameters cannot support a shadow run; the message says what lacks."""


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[prefix + str(k)] = v
    return out


def yaml_parameters(paths, node_name: str = "tps_controller", namespace: str = "/") -> dict:
    """Flat parameter dict of ROS 2 parameter files, later files winning; a file's sections
    apply as rcl does: '/**', the node name, or the fully qualified name."""
    fq = f"{namespace.rstrip('/')}/{node_name}"
    out = {}
    for path in paths:
        doc = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(doc, dict):
            raise ShadowError(f"{path}: not a ROS 2 parameter file")
        for key in ("/**", node_name, fq, fq.lstrip("/")):
            section = doc.get(key)
            if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
                out.update(flatten(section["ros__parameters"]))
    return out


def resolve(topic: str, namespace: str) -> str:
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/")
    return f"{ns.rstrip('/')}/{topic}"


def build_adapter(params: dict, namespace: str):
    """(adapter, config) as tps_controller builds them from these parameters."""
    if params.get("system") is None:
        raise ConfigError("system", "missing: it has no default, set it (see config/controller_*.yaml)")
    Adapter = adapter_class(params["system"])
    cfg = load_config(dict(params), Adapter.params, namespace)
    return Adapter(cfg), cfg, Adapter


def setpoint_vector(level: str, msg) -> tuple:
    """The four numbers of a setpoint message (docs/interfaces.md)."""
    if level == "thrust_rates":
        tw = msg.twist
        return (tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z)
    f, tq = msg.wrench.force, msg.wrench.torque
    if level == "force":
        return (f.x, f.y, f.z, tq.z)
    return (f.z, tq.x, tq.y, tq.z)


def output_vector(level: str, cmd, lim) -> tuple:
    """The node's setpoint values for a core command after the limits."""
    if level == "force":
        return (*lim.force_world, cmd.yaw_reference)
    if level == "thrust_rates":
        return (lim.thrust, *cmd.body_rates)
    return (lim.thrust, *cmd.torque)


@dataclass
class Segment:
    mode: str
    status: str
    rows: int = 0
    compared: int = 0
    t_first: float = math.nan
    t_last: float = math.nan
    max_error: float = 0.0
    ref_error: float = 0.0
    skipped: str = ""


@dataclass
class ShadowResult:
    level: str
    tolerance: float
    compared: int = 0
    max_error: float = 0.0
    max_error_per_axis: list = field(default_factory=lambda: [0.0] * 4)
    max_ref_error: float = 0.0
    worst: dict = field(default_factory=dict)
    unpaired_states: int = 0
    unpaired_setpoints: int = 0
    segments: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return self.compared > 0 and self.max_error <= self.tolerance \
            and self.max_ref_error <= self.tolerance

    def summary(self) -> str:
        axes = " ".join(f"{e:.3g}" for e in self.max_error_per_axis)
        return (f"shadow {'PASS' if self.passed else 'FAIL'}: compared={self.compared} "
                f"max_error={self.max_error:.3g} (per value: {axes}) "
                f"max_ref_error={self.max_ref_error:.3g} tolerance={self.tolerance:g} "
                f"unpaired_states={self.unpaired_states} "
                f"unpaired_setpoints={self.unpaired_setpoints} segments={len(self.segments)}")

    def as_dict(self) -> dict:
        return {"passed": self.passed, "level": self.level, "tolerance": self.tolerance,
                "compared": self.compared, "max_error": self.max_error,
                "max_error_per_value": self.max_error_per_axis,
                "max_ref_error": self.max_ref_error, "worst": self.worst,
                "unpaired_states": self.unpaired_states,
                "unpaired_setpoints": self.unpaired_setpoints,
                "segments": [vars(s) for s in self.segments], "warnings": self.warnings}


def _mode(status: str) -> str:
    return status.split(" ", 1)[0]


def run(bag, params: dict, namespace: str, tolerance: float = 1e-6) -> ShadowResult:
    """Shadow-run the controller configured by ``params`` on ``bag``."""
    adapter, cfg, Adapter = build_adapter(params, namespace)
    level = cfg.output_level
    odom_t = resolve(cfg.odom_topic, namespace)
    sp_t = resolve(SETPOINT_TOPIC[level], namespace)
    state_t = resolve("controller/state", namespace)
    status_t = resolve("controller/status", namespace)
    load_t = resolve(cfg.load_odom_topic, namespace) if "load" in Adapter.inputs else None
    have = io.topics(bag)
    needed = [t for t in (odom_t, sp_t, state_t, status_t, load_t) if t is not None]
    missing = [t for t in needed if t not in have]
    if missing:
        raise ShadowError(f"{bag}: the bag lacks {missing} (record the odometry, the "
                          f"{level} setpoint, controller/state and controller/status)")
    odom, loads, states, setpoints, statuses = {}, [], [], {}, []
    for rec in io.read(bag, only=needed):
        m = rec.decode()
        if rec.topic == odom_t:
            odom[stamps.to_ns(m.header.stamp)] = m
        elif rec.topic == load_t:
            loads.append((stamps.to_ns(m.header.stamp), m))
        elif rec.topic == state_t:
            states.append((rec.log_ns, m))
        elif rec.topic == sp_t:
            setpoints.setdefault(stamps.to_ns(m.header.stamp), []).append(
                (rec.log_ns, setpoint_vector(level, m)))
        else:
            statuses.append((rec.log_ns, m.data))
    if not states:
        raise ShadowError(f"{bag}: no {state_t} messages: nothing says which t each tick used")
    labels = states[0][1].layout.dim[0].label.split(",") if states[0][1].layout.dim else []
    col = {n: i for i, n in enumerate(labels)}
    for need in ("t", "stamp"):
        if need not in col:
            raise ShadowError(f"{state_t}: layout label {labels!r} has no {need!r}")
    has_ref = all(n in col for n in REF_LABELS)
    loads.sort(key=lambda x: x[0])
    by_seconds = {ns * 1e-9: ns for ns in odom}  # the node's stamp = stamp_ns * 1e-9
    result = ShadowResult(level, tolerance)

    ts = [float(m.data[col["t"]]) for _, m in states]
    starts = segment_starts(ts, [ns for ns, _ in states],
                            [(ns, st) for ns, st in statuses if " output=on" in st], result.warnings)
    bounds = [i for i, _ in starts] + [len(states)]
    for (a, status), b in zip(starts, bounds[1:]):
        seg = Segment(_mode(status), status, rows=b - a)
        result.segments.append(seg)
        first = states[a][1].data
        seg.t_first, seg.t_last = float(first[col["t"]]), float(states[b - 1][1].data[col["t"]])
        traj = _segment_trajectory(seg, cfg, first, col, has_ref)
        if traj is None:
            continue
        adapter.set_trajectory(traj)
        adapter.set_mode(seg.mode)
        for log_ns, sm in states[a:b]:
            row = sm.data
            stamp_ns = by_seconds.get(float(row[col["stamp"]]))
            queue = setpoints.get(stamp_ns) if stamp_ns is not None else None
            if not queue:
                result.unpaired_states += 1
                continue
            # several ticks may have used one odometry: the setpoint published with this
            # row (same tick) is the one received nearest to it
            k = min(range(len(queue)), key=lambda i: abs(queue[i][0] - log_ns))
            recorded = np.array(queue.pop(k)[1])
            samples = {"vehicle": _sample(cfg, cfg.body_frame, odom_t, odom[stamp_ns])}
            if load_t is not None:
                samples["load"] = _load_sample(cfg, load_t, loads, stamp_ns)
            t = float(row[col["t"]])
            cmd = adapter.compute(t, samples)
            lim = safety.limit(cmd.force_world, cmd.thrust, cfg.limits, shape_force=level == "force")
            err = np.abs(np.array(output_vector(level, cmd, lim)) - recorded)
            e = float(err.max())
            result.compared += 1
            seg.compared += 1
            seg.max_error = max(seg.max_error, e)
            result.max_error_per_axis = [max(x, float(y)) for x, y in zip(result.max_error_per_axis, err)]
            if e > result.max_error or not result.worst:
                result.worst = {"t": t, "stamp": stamp_ns * 1e-9, "mode": seg.mode,
                                "recorded": recorded.tolist(),
                                "shadow": list(map(float, output_vector(level, cmd, lim)))}
            result.max_error = max(result.max_error, e)
            if has_ref:
                r_err = _ref_error(traj, t, row, col)
                seg.ref_error = max(seg.ref_error, r_err)
                result.max_ref_error = max(result.max_ref_error, r_err)
    result.unpaired_setpoints = sum(len(q) for q in setpoints.values())
    return result


def segment_starts(ts, logs, on_statuses, warnings) -> list:
    """[(first row index, status)] of the trajectory segments of controller/state rows.

    Within a segment t strictly increases (a timer fires only when the clock advances), so
    t[i] <= t[i-1] is a segment start, and so is row 0. A segment started by a service call
    between ticks can instead continue upwards from a shorter old one; its output=on status
    (published in the service callback, before the next tick) then marks it: the first
    row received after that status. A tick-started segment publishes its first row just
    before its status, so a status also claims the start right before it.
    """
    starts = {0: None} | {i: None for i in range(1, len(ts)) if ts[i] <= ts[i - 1]}
    for log_ns, status in on_statuses:
        i0 = next((i for i, ln in enumerate(logs) if ln > log_ns), len(ts))
        if i0 == len(ts):
            continue  # after the last row: a segment without rows
        for cand in (i0 - 1, i0):
            if cand in starts and starts[cand] is None:
                starts[cand] = status
                break
        else:
            if i0 in starts:  # an earlier status of a segment that produced no row
                warnings.append(f"status {starts[i0]!r} had no controller/state row")
            starts[i0] = status
    out = []
    for i in sorted(starts):
        if starts[i] is None:
            warnings.append(f"no output=on status for the segment starting at row {i} "
                            f"(t = {ts[i]:.4f} s): mode unknown, skipped")
        out.append((i, starts[i] or "UNKNOWN"))
    return out


def _segment_trajectory(seg: Segment, cfg, first_row, col, has_ref):
    if seg.mode == "TRACKING":
        return cfg.trajectory()
    if seg.mode not in ("HOLD", "LANDING"):
        seg.skipped = f"mode {seg.mode!r}: no trajectory to rebuild"
        return None
    if not has_ref:
        seg.skipped = f"{seg.mode}: controller/state has no {REF_LABELS} to rebuild the anchor"
        return None
    anchor = Anchor(np.array([float(first_row[col[n]]) for n in REF_LABELS[:3]]),
                    float(first_row[col["yaw_ref"]]))
    if seg.mode == "HOLD":
        return trajectories.Hover(position=anchor.position, yaw=anchor.yaw)
    if float(first_row[col["t"]]) != 0.0:
        seg.skipped = ("LANDING started between ticks (t of its first row is "
                       f"{float(first_row[col['t']]):.4f} s, not 0): its anchor is not recorded")
        return None
    return landing_trajectory(anchor, cfg.land_z, cfg.land_speed)


def _ref_error(traj, t, row, col) -> float:
    """max |rebuilt - recorded| over the reference position (m) and yaw (rad)."""
    ref = traj.sample(t)
    rebuilt = np.array((*ref.pos, ref.yaw[0]))
    recorded = np.array([float(row[col[n]]) for n in REF_LABELS])
    return float(np.max(np.abs(rebuilt - recorded)))


def _sample(cfg, child_frame, topic, m):
    """The node's OdometrySample of a recorded Odometry (same gate, fresh per message)."""
    gate = OdometryGate(cfg.checks, child_frame, topic)
    p, q = m.pose.pose.position, m.pose.pose.orientation
    lv, av = m.twist.twist.linear, m.twist.twist.angular
    stamp_ns = stamps.to_ns(m.header.stamp)
    try:
        return gate.offer(stamp_ns * 1e-9, stamp_ns, m.header.frame_id, m.child_frame_id,
                          (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (lv.x, lv.y, lv.z),
                          (av.x, av.y, av.z))
    except Rejected as err:
        raise ShadowError(f"recorded odometry the node accepted is rejected here: {err} "
                          "(wrong namespace or parameters?)") from None


def _load_sample(cfg, topic, loads, stamp_ns):
    older = [m for s, m in loads if s <= stamp_ns]
    if not older:
        raise ShadowError(f"{topic}: no load odometry at or before stamp {stamp_ns * 1e-9:.6f}")
    return _sample(cfg, cfg.values.get("load_frame", "load/base_link"), topic, older[-1])
