"""The bridge's failsafe ladder as a pure state machine with injected time (no rclpy).

States: ``DISARMED`` -> (armed) ``ACTIVE`` (setpoints forwarded) <-> ``SETPOINT_STALE``
(no accepted setpoint for ``setpoint_timeout_s``: forwarding stops and the node sends a
position hold at the mocap position, ``setpoints.hold_position_target``, repeated while stale,
which ArduPilot's GUIDED position controller holds; were all lost, GUID_TIMEOUT levels)
-> ``BRAKE`` (optional, ``brake_s``) -> ``LAND``.
LAND is entered on mocap tracking lost (the ``tracking_lost`` flag or no odometry for
``mocap_timeout_s``), on a controller ``ABORT: ...`` request or on leaving the geofence
box, and is latched until the vehicle reports disarmed. A ``HOLD: ...`` request is only
logged: the controller then withholds setpoints and the stale rung applies. The link is a
separate flag (``LINK_LOST`` / ``LINK_OK``): a silent link is reported and the bridge keeps
sending (heartbeats, retries); ArduPilot's own GCS failsafe acts on its side.

Every change is a :class:`Transition` (time, kind, from, to, reason) returned by
:meth:`Ladder.update`; the node logs and publishes each one. The ``command`` a transition
carries (``BRAKE`` or ``LAND``) is the flight mode the bridge must request.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

DISARMED, ACTIVE, STALE, BRAKE, LAND = "DISARMED", "ACTIVE", "SETPOINT_STALE", "BRAKE", "LAND"
LINK_OK, LINK_LOST = "LINK_OK", "LINK_LOST"


@dataclass(frozen=True)
class LadderConfig:
    setpoint_timeout_s: float = 0.25
    mocap_timeout_s: float = 0.5
    link_timeout_s: float = 2.0
    brake_s: float = 0.0                       # 0: straight to LAND
    fence_min: Optional[Sequence[float]] = None  # ENU box, m; None: no fence
    fence_max: Optional[Sequence[float]] = None


@dataclass(frozen=True)
class Transition:
    t: float
    kind: str          # "flight" or "link"
    frm: str
    to: str
    reason: str
    command: Optional[str] = None

    def __str__(self) -> str:
        cmd = f" -> command {self.command}" if self.command else ""
        return f"{self.kind}: {self.frm} -> {self.to} ({self.reason}){cmd}"


@dataclass
class Inputs:
    """What the node last saw; times on the node clock (s)."""
    armed: bool = False
    last_setpoint_t: Optional[float] = None
    last_mocap_t: Optional[float] = None
    tracking_lost: Optional[bool] = None
    abort_request: str = "NONE"
    position_enu: Optional[Sequence[float]] = None
    last_heartbeat_t: Optional[float] = None


@dataclass
class Ladder:
    cfg: LadderConfig
    state: str = DISARMED
    link: str = LINK_LOST
    history: list = field(default_factory=list)
    _brake_since: Optional[float] = None
    _last_request: str = "NONE"

    @property
    def forwarding(self) -> bool:
        return self.state == ACTIVE

    def _go(self, t, to, reason, out, command=None):
        tr = Transition(t, "flight", self.state, to, reason, command)
        self.state = to
        out.append(tr)

    def _land_reason(self, now: float, x: Inputs) -> Optional[str]:
        if x.tracking_lost:
            return "mocap tracking lost"
        if x.last_mocap_t is None or now - x.last_mocap_t > self.cfg.mocap_timeout_s:
            age = "none" if x.last_mocap_t is None else f"{now - x.last_mocap_t:.3f} s"
            return f"no mocap odometry for {self.cfg.mocap_timeout_s} s (age {age})"
        if x.abort_request.startswith("ABORT"):
            return f"controller request '{x.abort_request}'"
        if self.cfg.fence_min is not None and x.position_enu is not None:
            p = x.position_enu
            lo, hi = self.cfg.fence_min, self.cfg.fence_max
            for i, axis in enumerate("xyz"):
                if not lo[i] <= p[i] <= hi[i] or not math.isfinite(p[i]):
                    return f"geofence breach: {axis} = {p[i]:.3f} m outside [{lo[i]}, {hi[i]}]"
        return None

    def update(self, now: float, x: Inputs) -> list[Transition]:
        out: list[Transition] = []
        self._update(now, x, out)
        self.history.extend(out)
        return out

    def _update(self, now: float, x: Inputs, out: list) -> None:
        # link flag
        hb_ok = x.last_heartbeat_t is not None and now - x.last_heartbeat_t <= self.cfg.link_timeout_s
        if hb_ok and self.link == LINK_LOST:
            out.append(Transition(now, "link", LINK_LOST, LINK_OK, "heartbeat received"))
            self.link = LINK_OK
        elif not hb_ok and self.link == LINK_OK:
            out.append(Transition(now, "link", LINK_OK, LINK_LOST,
                                  f"no heartbeat for {self.cfg.link_timeout_s} s; still trying"))
            self.link = LINK_LOST
        if x.abort_request != self._last_request:
            if x.abort_request.startswith("HOLD"):
                out.append(Transition(now, "request", self._last_request, x.abort_request,
                                      "controller hold: setpoints withheld, stale rung applies"))
            self._last_request = x.abort_request
        # flight ladder
        if not x.armed:
            if self.state != DISARMED:
                self._go(now, DISARMED, "vehicle disarmed", out)
            self._brake_since = None
            return
        if self.state == DISARMED:
            self._go(now, ACTIVE, "vehicle armed", out)
        if self.state in (ACTIVE, STALE):
            reason = self._land_reason(now, x)
            if reason is not None:
                if self.cfg.brake_s > 0:
                    self._brake_since = now
                    self._go(now, BRAKE, reason, out, command="BRAKE")
                else:
                    self._go(now, LAND, reason, out, command="LAND")
                return
            fresh = (x.last_setpoint_t is not None
                     and now - x.last_setpoint_t <= self.cfg.setpoint_timeout_s)
            if self.state == ACTIVE and not fresh:
                self._go(now, STALE, f"no setpoint for {self.cfg.setpoint_timeout_s} s: "
                         "forwarding stopped, the bridge sends a position hold", out)
            elif self.state == STALE and fresh:
                self._go(now, ACTIVE, "setpoints resumed", out)
        elif self.state == BRAKE and now - self._brake_since >= self.cfg.brake_s:
            self._go(now, LAND, f"braked for {self.cfg.brake_s} s", out, command="LAND")
