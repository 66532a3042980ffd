"""COMMAND_LONG bookkeeping: which command waits for which COMMAND_ACK (no rclpy).

A service answers only after the autopilot's COMMAND_ACK for its command (or after
``timeout_s`` with retries, then "no COMMAND_ACK"). STATUSTEXT lines that arrive while a
command is pending are attached to its answer: ArduPilot sends the reason for a refusal
(e.g. "PreArm: ...", "Arm: ...") as STATUSTEXT just before the failed ACK.

Command numbers, results and ArduCopter's custom modes come from pymavlink
(tps_sim_bridge.mavlink.dialect); AP_Arming ``handle_command_component_arm_disarm``: param2 = 21196 forces arming checks off
or disarms in flight -- the motor kill of the emergency stop).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from tps_sim_bridge.mavlink.dialect import COPTER_MODES, enum_name, mavlink

MAV_CMD_COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
MAV_CMD_NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
FORCE_MAGIC = 21196   # AP_Arming's magic param2 (not a MAVLink enum)
MODE_NAMES = {v: k for k, v in COPTER_MODES.items()}
ACCEPTED, IN_PROGRESS = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple  # seven floats
    description: str


def arm() -> Command:
    return Command(MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0), "arm")


def disarm() -> Command:
    return Command(MAV_CMD_COMPONENT_ARM_DISARM, (0, 0, 0, 0, 0, 0, 0), "disarm")


def emergency_stop() -> Command:
    return Command(MAV_CMD_COMPONENT_ARM_DISARM, (0, FORCE_MAGIC, 0, 0, 0, 0, 0),
                   "emergency stop (forced disarm: motors off)")


def set_mode(name: str) -> Command:
    if name not in COPTER_MODES:
        raise ValueError(f"mode {name!r}: one of {sorted(COPTER_MODES)}")
    return Command(MAV_CMD_DO_SET_MODE, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_MODES[name],
                                         0, 0, 0, 0, 0), f"set mode {name}")


def takeoff(altitude_m: float) -> Command:
    if not 0 < altitude_m <= 100:
        raise ValueError(f"takeoff altitude {altitude_m!r} m: must be in (0, 100]")
    return Command(MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, float(altitude_m)),
                   f"take off to {altitude_m} m")


@dataclass
class Pending:
    cmd: Command
    token: Any
    deadline: float
    next_send: float
    attempts: int
    texts: list = field(default_factory=list)


@dataclass(frozen=True)
class Outcome:
    token: Any
    success: bool
    message: str


class CommandTracker:
    """One pending command per MAV_CMD number (a second one is refused until the first
    answers). ``tick`` says what to (re)send and which commands timed out."""

    def __init__(self, timeout_s: float = 1.0, retries: int = 2):
        self.timeout_s, self.retries = timeout_s, retries
        self.pending: dict[int, Pending] = {}

    def start(self, cmd: Command, token: Any, now: float) -> Optional[str]:
        """Register; returns an error text if the same command is already pending."""
        if cmd.command in self.pending:
            return f"{self.pending[cmd.command].cmd.description} still waiting for COMMAND_ACK"
        self.pending[cmd.command] = Pending(cmd, token, now + self.timeout_s, now, 0)
        return None

    def to_send(self, now: float) -> list[tuple[Command, int]]:
        """(command, confirmation) to put on the wire now (first send and retries)."""
        out = []
        for p in self.pending.values():
            if now >= p.next_send and p.attempts <= self.retries:
                out.append((p.cmd, p.attempts))
                p.attempts += 1
                p.next_send = now + self.timeout_s
                p.deadline = now + self.timeout_s
        return out

    def on_statustext(self, text: str) -> None:
        for p in self.pending.values():
            p.texts.append(text)

    def on_ack(self, command: int, result: int, now: float) -> Optional[Outcome]:
        p = self.pending.get(command)
        if p is None:
            return None
        if result == IN_PROGRESS:
            p.deadline = p.next_send = now + self.timeout_s * (self.retries + 1)
            return None
        del self.pending[command]
        name = enum_name("MAV_RESULT", result)
        detail = f"; autopilot: {' | '.join(p.texts)}" if p.texts else ""
        if result == ACCEPTED:
            return Outcome(p.token, True, f"{p.cmd.description}: ACCEPTED{detail}")
        return Outcome(p.token, False, f"{p.cmd.description}: {name}{detail}")

    def expired(self, now: float) -> list[Outcome]:
        out = []
        for num, p in list(self.pending.items()):
            if p.attempts > self.retries and now >= p.deadline:
                del self.pending[num]
                detail = f"; autopilot: {' | '.join(p.texts)}" if p.texts else ""
                out.append(Outcome(p.token, False, f"{p.cmd.description}: no COMMAND_ACK after "
                                   f"{p.attempts} attempts{detail}"))
        return out
