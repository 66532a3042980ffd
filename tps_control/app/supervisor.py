"""Modes of the controller node and which trajectory is active (no rclpy).

Modes: IDLE (no setpoints), HOLD (hover at an anchor), TRACKING (the configured
trajectory, t = 0 at controller/start), LANDING (descent to land_z, then IDLE), ABORT
(latched, no setpoints). ``output`` says whether setpoints are published.

* IDLE -> HOLD on the first tick whose verdict is ok (before start the controller holds the
  position and heading where it first saw the vehicle), and on controller/hold.
* controller/start -> TRACKING from IDLE, HOLD, TRACKING (restart at t = 0) or ABORT;
  controller/hold -> HOLD at the current anchor; controller/land -> LANDING from the current
  anchor. Each is refused (with a message) while the verdict is not ok.
* verdict hold: setpoints withheld, the request "HOLD: <reason>" stands; the mode shown is
  HOLD. When the inputs recover, TRACKING/HOLD resume as HOLD at the anchor then seen
  (no jump back into a trajectory the vehicle has left), LANDING restarts its descent
  from there. A core error (ControllerInputError/DomainError) counts as a hold verdict.
* verdict abort: ABORT, latched until a service call succeeds (the vehicle back inside).
* LANDING -> IDLE once the descent has ended and the anchor is within land_tolerance of land_z.

The abort-request text: "NONE", "HOLD: <reason>" or "ABORT: <reason>".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tps_control import trajectories
from tps_control.app.safety import ABORT, HOLD, OK, VERDICT_OK, Verdict

IDLE_MODE, HOLD_MODE, TRACKING_MODE, LANDING_MODE, ABORT_MODE = (
    "IDLE", "HOLD", "TRACKING", "LANDING", "ABORT")
MODES = (IDLE_MODE, HOLD_MODE, TRACKING_MODE, LANDING_MODE, ABORT_MODE)
# peak of s'(u) for the degree-9 smoothstep of trajectories.Waypoints: 630/256 at u = 1/2
SMOOTHSTEP_PEAK_RATE = 630.0 / 256.0


@dataclass(frozen=True)
class Anchor:
    """Where to hold: position (m, world) and heading (rad)."""

    position: np.ndarray
    yaw: float


def landing_trajectory(anchor: Anchor, land_z: float, speed: float) -> trajectories.Waypoints:
    """Straight down from the anchor to land_z, peak speed ``speed``, then rest there."""
    start = np.asarray(anchor.position, dtype=float)
    end = np.array((start[0], start[1], land_z))
    drop = max(start[2] - land_z, 0.0)
    duration = max(SMOOTHSTEP_PEAK_RATE * drop / speed, 0.1)
    return trajectories.Waypoints([start, end if drop > 0.0 else start], [duration],
                                  yaw=anchor.yaw)


class Supervisor:
    """The mode machine; ``mission`` builds the configured trajectory (a fresh one per start)."""

    def __init__(self, mission, land_z: float, land_speed: float, land_tolerance: float):
        self.mission = mission
        self.land_z = land_z
        self.land_speed = land_speed
        self.land_tolerance = land_tolerance
        self.mode = IDLE_MODE
        self.reason = "waiting for odometry"
        self.trajectory: trajectories.Trajectory | None = None
        self.t0 = 0.0
        self.withheld: Verdict | None = None  # set while a hold verdict withholds the output
        self._resume = IDLE_MODE
        self._seen_ok = False

    # -- what the node publishes ------------------------------------------------------
    @property
    def output(self) -> bool:
        return self.withheld is None and self.mode in (HOLD_MODE, TRACKING_MODE, LANDING_MODE)

    @property
    def status(self) -> str:
        return f"{self.mode} output={'on' if self.output else 'off'}: {self.reason}"

    @property
    def status_key(self) -> tuple:
        return (self.mode, self.output, self.reason if self.withheld is None else self.withheld.key)

    @property
    def request(self) -> str:
        if self.mode == ABORT_MODE:
            return f"ABORT: {self.reason}"
        if self.withheld is not None:
            return f"HOLD: {self.withheld.reason}"
        return "NONE"

    @property
    def request_key(self) -> tuple:
        if self.mode == ABORT_MODE:
            return (ABORT, self.reason)
        return (HOLD, self.withheld.key) if self.withheld is not None else ("NONE",)

    def time(self, now: float) -> float:
        """Controller time t of the active trajectory (s)."""
        return now - self.t0

    # -- transitions -------------------------------------------------------------------
    def _enter(self, mode: str, reason: str, now: float, trajectory=None) -> None:
        self.mode, self.reason, self.withheld = mode, reason, None
        if trajectory is not None:
            self.trajectory, self.t0 = trajectory, now

    def _hold_at(self, anchor: Anchor, now: float, reason: str) -> None:
        p = np.asarray(anchor.position, dtype=float)
        hover = trajectories.Hover(position=p, yaw=anchor.yaw)
        self._enter(HOLD_MODE, f"{reason}: holding ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) "
                    f"yaw {anchor.yaw:.2f}", now, hover)

    def _land_from(self, anchor: Anchor, now: float, reason: str) -> None:
        traj = landing_trajectory(anchor, self.land_z, self.land_speed)
        self._enter(LANDING_MODE, f"{reason}: descending to z={self.land_z:.2f} in "
                    f"{traj.period:.1f} s", now, traj)

    def tick(self, now: float, verdict: Verdict, anchor) -> None:
        """Advance on one control tick; ``anchor()`` gives the current Anchor (only called
        when the verdict is ok)."""
        if verdict.action == ABORT:
            if self.mode != ABORT_MODE:
                self._enter(ABORT_MODE, verdict.reason, now)
            return
        if self.mode == ABORT_MODE:
            return
        if verdict.action == HOLD:
            if self.mode == IDLE_MODE:
                return
            if self.withheld is None:
                self._resume = self.mode
                self.mode = HOLD_MODE
            self.withheld = verdict
            self.reason = f"output withheld: {verdict.reason}"
            return
        if self.withheld is not None:
            cause = self.withheld.reason
            if self._resume == LANDING_MODE:
                self._land_from(anchor(), now, f"recovered from '{cause}'")
            else:
                self._hold_at(anchor(), now, f"recovered from '{cause}'")
            return
        if self.mode == IDLE_MODE and not self._seen_ok:
            self._seen_ok = True
            self._hold_at(anchor(), now, "first odometry")
            return
        if self.mode == LANDING_MODE and self.time(now) >= self.trajectory.period:
            a = anchor()
            if abs(a.position[2] - self.land_z) <= self.land_tolerance:
                self._enter(IDLE_MODE, f"landed at z={a.position[2]:.2f}", now)
                self.trajectory = None

    def fault(self, message: str) -> None:
        """The core refused the state (bad state / outside the law's domain): withhold."""
        self.tick(math.nan, Verdict(HOLD, "core", f"controller error: {message}"), None)

    # -- services: (success, message) ---------------------------------------------------
    def _refused(self, what: str, verdict: Verdict):
        if verdict.action != OK:
            return False, f"cannot {what}: {verdict.reason}"
        return None

    def start(self, now: float, verdict: Verdict, anchor) -> tuple[bool, str]:
        refused = self._refused("start", verdict)
        if refused:
            return refused
        self._seen_ok = True
        self._enter(TRACKING_MODE, "started the trajectory (t = 0)", now, self.mission())
        return True, self.status

    def hold(self, now: float, verdict: Verdict, anchor) -> tuple[bool, str]:
        refused = self._refused("hold", verdict)
        if refused:
            return refused
        self._seen_ok = True
        self._hold_at(anchor(), now, "hold requested")
        return True, self.status

    def land(self, now: float, verdict: Verdict, anchor) -> tuple[bool, str]:
        refused = self._refused("land", verdict)
        if refused:
            return refused
        if self.mode == IDLE_MODE:
            return False, "not flying (IDLE): nothing to land"
        self._land_from(anchor(), now, "land requested")
        return True, self.status


__all__ = ["Anchor", "MODES", "Supervisor", "VERDICT_OK", "landing_trajectory"]
