"""pymavlink's MAVLink 2 ardupilotmega dialect: every MAVLink number tps_lab uses comes from here.

``MAVLINK20`` is set before pymavlink is imported (mavutil picks the wire version then).
``mavlink`` is the dialect module (message classes, ``MAV_*`` enums, type-mask bits);
``COPTER_MODES`` maps ArduCopter flight-mode names to their numbers (pymavlink's
``mode_mapping_acm``); :func:`enum_name` names an enum value for logs.
"""
from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
COPTER_MODES = {name: number for number, name in mavutil.mode_mapping_acm.items()}


def enum_name(enum: str, value: int, prefix: str | None = None) -> str:
    """'MAV_RESULT', 4 -> 'FAILED' (the enum's prefix dropped); unknown values as 'MAV_RESULT 42'."""
    entry = mavlink.enums.get(enum, {}).get(value)
    if entry is None:
        return f"{enum} {value}"
    prefix = enum + "_" if prefix is None else prefix
    return entry.name[len(prefix):] if entry.name.startswith(prefix) else entry.name
