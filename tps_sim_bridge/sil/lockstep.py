"""Lock-step between the SIL plant and the node chain (no rclpy, no sockets).

In real time the nodes' own delays (DDS, scheduling, a busy machine) decide when a setpoint
reaches the emulated autopilot, so a flight's result depends on the machine's load. In
lock-step the plant makes that delay a fixed, stated number, as PX4's lockstep and
ArduPilot's JSON interface do between simulator and autopilot:

* every mocap frame the plant publishes with all of its bodies is *expected*: the chain
  (mocap_ingest -> tps_controller -> mavlink_bridge) answers it with a setpoint whose
  ``time_boot_ms`` is the frame's capture stamp in ms (mod 2^32), and the bridge's external
  navigation (VISION_POSITION_ESTIMATE / ODOMETRY) carries the stamp in us;
* a setpoint for the frame captured at t_k is applied at the first autopilot tick at or
  after ``t_k + delay_s`` -- held if it came earlier, applied at once if it came late;
* while setpoints flow (*engaged*: the last expected frame got its setpoint) the plant does
  not step past ``t_k + delay_s`` of the oldest frame still without its setpoint; otherwise
  (take-off, landing, holds: only external navigation answers, at its own lower rate) not
  past ``t_k + lead_s``. An answer resolves every expected frame up to its stamp; external
  navigation counts as one only while not engaged (it precedes the frame's setpoint);
* the node waits at most ``timeout_s`` of wall time for an answer; then it calls
  :meth:`give_up` (counted), which suspends lock-step until the next answer arrives, so a
  chain that stopped answering costs one wait, not one per frame. Before the first answer
  (the nodes are still starting) the plant is free. The node never runs the plant faster
  than its real_time_factor either, so a released wait does not hand out a burst of frames.

Stamps are float sim seconds; tags compare as whole ms / us of them.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class LockStepConfig:
    delay_s: float = 0.010     # capture -> setpoint applied (s of sim time)
    lead_s: float = 0.050      # how far past an unanswered frame the plant may run when not engaged
    timeout_s: float = 0.5     # wall seconds the node waits for an answer

    def __post_init__(self):
        for name in ("delay_s", "lead_s", "timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"lock_step.{name} must be > 0, got {v!r}")


def ms_tag(t: float) -> int:
    """A stamp (s) as the ms tag a setpoint carries in time_boot_ms (mod 2^32)."""
    return int(math.floor(t * 1000.0 + 0.5)) & 0xFFFFFFFF


def _us(t: float) -> int:
    return int(math.floor(t * 1e6 + 0.5))


class LockStep:
    def __init__(self, cfg: LockStepConfig):
        self.cfg = cfg
        self.pending: deque = deque()     # expected frames not yet answered (capture stamps)
        self.recent: deque = deque(maxlen=64)   # (ms tag, stamp) of frames published
        self.active = False               # an answer has come (the chain is up), no give-up since
        self.engaged = False              # the setpoint stream answers every frame
        self.counts = {"frames": 0, "setpoints": 0, "late": 0, "timeouts": 0, "nav": 0}
        self.last_setpoint = self.last_navigation = math.nan   # frame stamps last answered

    # -- what the plant publishes --------------------------------------------------------
    def sample_out(self, stamp: float) -> None:
        """The vehicle's sample of the frame captured at ``stamp`` went out: answers may name it
        (its other bodies may follow a step later, or not at all)."""
        self.recent.append((ms_tag(stamp), stamp))

    def published(self, stamp: float) -> None:
        """Every body of the frame captured at ``stamp`` went out: it is expected."""
        self.pending.append(stamp)
        self.counts["frames"] += 1

    # -- what comes back ------------------------------------------------------------------
    def _answered(self, stamp: float) -> None:
        while self.pending and self.pending[0] <= stamp + 1e-9:
            self.pending.popleft()
        self.active = True

    def setpoint(self, time_boot_ms: int, now: float):
        """A setpoint arrived at sim time ``now``. Returns the sim time to apply it at, or
        None when its tag is no recent frame's (it is then applied at once)."""
        stamp = next((s for ms, s in reversed(self.recent) if ms == time_boot_ms), None)
        if stamp is None:
            return None
        self._answered(stamp)
        self.last_setpoint = stamp
        self.engaged = True
        self.counts["setpoints"] += 1
        due = stamp + self.cfg.delay_s
        if due < now - 1e-9:
            self.counts["late"] += 1
        return due

    def due(self, time_boot_ms: int):
        """The sim time an answer to the frame tagged ``time_boot_ms`` is applied at (capture +
        delay_s), or None when the tag is no recent frame's; resolves nothing (a frame that
        needs two answers -- a manipulator's setpoint and joint torque -- is resolved by the
        later one through :meth:`setpoint`)."""
        stamp = next((s for ms, s in reversed(self.recent) if ms == time_boot_ms), None)
        return None if stamp is None else stamp + self.cfg.delay_s

    def navigation(self, time_us: int) -> None:
        """External navigation with the capture stamp ``time_us`` arrived. While engaged it
        answers nothing (it comes before that frame's setpoint, which is the one waited for);
        otherwise it is the answer."""
        stamp = next((s for _, s in reversed(self.recent) if _us(s) == time_us), None)
        if stamp is not None:
            self.last_navigation = stamp
            self.counts["nav"] += 1
            if not self.engaged:
                self._answered(stamp)

    # -- what the plant may do ----------------------------------------------------------------
    def limit(self) -> float:
        """The sim time the plant may step to (inf when nothing holds it)."""
        if not self.active or not self.pending:
            return math.inf
        return self.pending[0] + (self.cfg.delay_s if self.engaged else self.cfg.lead_s)

    def give_up(self) -> None:
        """No answer within timeout_s: forget the unanswered frames, free the plant until the
        chain answers again."""
        self.counts["timeouts"] += 1
        self.pending.clear()
        self.active = self.engaged = False
