"""A flight bag as numpy arrays (no rclpy): what flight_report plots and measures.

Recognised by type and name (docs/interfaces.md); whatever is absent is simply not in
the result and listed in ``Flight.lacks``:

* ``<ns>/odom`` nav_msgs/Odometry -> :class:`Odom` per namespace (``load`` is the load);
* ``<ns>/setpoint/force`` | ``thrust_rates`` | ``thrust_torque`` -> :class:`Setpoints`;
* ``<ns>/controller/state`` Float64MultiArray (columns named by its layout label);
* ``<ns>/controller/status``, ``<ns>/controller/abort`` and other String topics whose name
  says status / failsafe / bridge -> :class:`Events`; std_msgs/Bool ``tracking_lost``
  topics -> events at their changes.

Times: ``stamp`` = the message's header stamp (s, measurement time), ``log`` = when the
recorder received it (s, the recorder's clock). Both are kept; neither replaces the other.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from tps_shell import stamps
from tps_control.geometry import quat_to_rot

from tps_sim_bridge.bags import io
from tps_sim_bridge.bags.shadow import setpoint_vector

SETPOINT_KINDS = {"setpoint/force": "force", "setpoint/thrust_rates": "thrust_rates",
                  "setpoint/thrust_torque": "torque"}
EVENT_WORDS = ("status", "failsafe", "bridge", "abort")


@dataclass
class Odom:
    stamp: np.ndarray  # (N,) s
    log: np.ndarray  # (N,) s
    p: np.ndarray  # (N, 3) world ENU, m
    R: np.ndarray  # (N, 3, 3) body-to-world
    v_body: np.ndarray  # (N, 3) m/s, child frame
    w_body: np.ndarray  # (N, 3) rad/s, child frame


@dataclass
class Setpoints:
    kind: str  # force | thrust_rates | torque
    stamp: np.ndarray  # (N,) s: the odometry stamp the controller used
    log: np.ndarray
    values: np.ndarray  # (N, 4) as in docs/interfaces.md (force: f_x f_y f_z psi*; ...)


@dataclass
class State:
    labels: list
    log: np.ndarray
    rows: np.ndarray  # (N, len(labels))

    def col(self, name: str) -> np.ndarray | None:
        return self.rows[:, self.labels.index(name)] if name in self.labels else None


@dataclass
class Events:
    topic: str
    log: np.ndarray
    text: list


@dataclass
class Flight:
    path: Path
    topics: dict
    odom: dict = field(default_factory=dict)  # ns -> Odom
    setpoints: dict = field(default_factory=dict)  # ns -> Setpoints
    state: dict = field(default_factory=dict)  # ns -> State
    events: list = field(default_factory=list)  # [Events]
    sync: dict = field(default_factory=dict)  # ns -> (stamp (N,) s, R n_bar (N, 3)) of <ns>/sync/attitude
    counts: dict | None = None  # bag_record's received/written/lost per topic
    t0: float = 0.0  # time origin of the plots (s): the first odometry stamp, else first log
    lacks: list = field(default_factory=list)


def _ns_of(topic: str, suffix: str) -> str:
    return topic[: -len(suffix) - 1] or "/"


def load(path, progress=None) -> Flight:
    """Read the bag at ``path``; ``progress(done, total)`` is called every few thousand records."""
    topics = io.topics(path)
    fl = Flight(Path(path), topics)
    odom_raw, sp_raw, st_raw, ev_raw, sync_raw = {}, {}, {}, {}, {}
    total = sum(n for _, n in topics.values())
    for k, rec in enumerate(io.read(path)):
        if progress is not None and k % 2000 == 0:
            progress(k, total)
        log = rec.log_ns * 1e-9
        t = rec.topic
        if rec.msgtype == "nav_msgs/msg/Odometry" and t.endswith("/odom"):
            m = rec.decode()
            q, p, v = m.pose.pose.orientation, m.pose.pose.position, m.twist.twist.linear
            w = m.twist.twist.angular
            odom_raw.setdefault(_ns_of(t, "odom"), []).append(
                (stamps.to_ns(m.header.stamp) * 1e-9, log, p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                 v.x, v.y, v.z, w.x, w.y, w.z))
        elif rec.msgtype == "geometry_msgs/msg/PoseStamped" and t.endswith("/sync/attitude"):
            m = rec.decode()    # sync_agent: position re-purposed as the direction R n_bar
            p = m.pose.position
            sync_raw.setdefault(_ns_of(t, "sync/attitude"), []).append(
                (stamps.to_ns(m.header.stamp) * 1e-9, p.x, p.y, p.z))
        elif any(t.endswith("/" + s) for s in SETPOINT_KINDS):
            suffix = next(s for s in SETPOINT_KINDS if t.endswith("/" + s))
            m = rec.decode()
            kind = SETPOINT_KINDS[suffix]
            sp_raw.setdefault((_ns_of(t, suffix), kind), []).append(
                (stamps.to_ns(m.header.stamp) * 1e-9, log, *setpoint_vector(kind, m)))
        elif rec.msgtype == "std_msgs/msg/Float64MultiArray" and t.endswith("/controller/state"):
            m = rec.decode()
            ns = _ns_of(t, "controller/state")
            labels = m.layout.dim[0].label.split(",") if len(m.layout.dim) else []
            st_raw.setdefault(ns, (labels, []))[1].append((log, *map(float, m.data)))
        elif rec.msgtype == "std_msgs/msg/String" and any(w in t for w in EVENT_WORDS):
            ev_raw.setdefault(t, []).append((log, rec.decode().data))
        elif rec.msgtype == "std_msgs/msg/Bool" and t.endswith("tracking_lost"):
            lst = ev_raw.setdefault(t, [])
            val = bool(rec.decode().data)
            if not lst or lst[-1][1] != f"tracking_lost={val}":
                lst.append((log, f"tracking_lost={val}"))
    if progress is not None:
        progress(total, total)
    for ns, rows in odom_raw.items():
        a = np.array(rows)
        qn = np.linalg.norm(a[:, 5:9], axis=1)
        good = np.isfinite(a).all(axis=1) & (np.abs(qn - 1.0) < 1e-3)
        if not good.all():
            print(f"flight_report: {ns}/odom: {int((~good).sum())} messages with NaN or a "
                  "non-unit quaternion ignored", file=sys.stderr)
        a, qn = a[good], qn[good]
        a = a[np.argsort(a[:, 0], kind="stable")]  # by stamp (receive order may differ)
        qn = np.linalg.norm(a[:, 5:9], axis=1)
        R = np.array([quat_to_rot(x / n) for x, n in zip(a[:, 5:9], qn)]).reshape(-1, 3, 3)
        fl.odom[ns] = Odom(a[:, 0], a[:, 1], a[:, 2:5], R, a[:, 9:12], a[:, 12:15])
    for ns, rows in sync_raw.items():
        a = np.array(sorted(rows))
        a = a[np.isfinite(a).all(axis=1)]
        fl.sync[ns] = (a[:, 0], a[:, 1:4])
    for (ns, kind), rows in sp_raw.items():
        a = np.array(rows)
        fl.setpoints[ns] = Setpoints(kind, a[:, 0], a[:, 1], a[:, 2:6])
    for ns, (labels, rows) in st_raw.items():
        width = len(labels) + 1
        good = [r for r in rows if len(r) == width]
        if len(good) < len(rows):
            print(f"flight_report: {ns}/controller/state: {len(rows) - len(good)} rows do not "
                  f"match the layout {labels}; ignored", file=sys.stderr)
        if good:
            a = np.array(good)
            fl.state[ns] = State(labels, a[:, 0], a[:, 1:])
    fl.events = [Events(t, np.array([x[0] for x in v]), [x[1] for x in v])
                 for t, v in sorted(ev_raw.items())]
    meta = Path(path) / "metadata.yaml"
    info = yaml.safe_load(meta.read_text()).get("rosbag2_bagfile_information", {})
    custom = info.get("custom_data") or {}
    if "tps_lab.counts" in custom:
        fl.counts = json.loads(custom["tps_lab.counts"])
    firsts = [o.stamp[0] for o in fl.odom.values()]
    start = info.get("starting_time", {}).get("nanoseconds_since_epoch", 0) * 1e-9
    fl.t0 = min(firsts) if firsts else start
    if not fl.odom:
        fl.lacks.append("odometry (<ns>/odom)")
    if not fl.setpoints:
        fl.lacks.append("setpoints (<ns>/setpoint/...)")
    if not fl.state:
        fl.lacks.append("controller/state (reference, error, saturation)")
    if "/load" not in fl.odom:
        fl.lacks.append("load odometry (/load/odom): no cable angles")
    if fl.counts is None:
        fl.lacks.append("bag_record counts (custom_data tps_lab.counts): recorder losses unknown")
    return fl
