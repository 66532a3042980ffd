"""Periodic telemetry of the emulated ArduCopter, as (MESSAGE_NAME, fields) pairs.

What ArduPilot does (verified in its source): HEARTBEAT 1 Hz with type QUADROTOR,
autopilot ARDUPILOTMEGA, custom_mode = the mode number and base_mode = CUSTOM_MODE_ENABLED
| STABILIZE_ENABLED | MANUAL_INPUT_ENABLED (| GUIDED_ENABLED while the horizontal position
controller runs | SAFETY_ARMED when armed) (GCS_MAVLINK_Copter::base_mode), system_status
STANDBY when landed else ACTIVE (vehicle_system_status); stream groups
(GCS_MAVLink stream tables): EXT_STAT has SYS_STATUS, POSITION has LOCAL_POSITION_NED,
EXTRA1 has ATTITUDE, EXTRA3 has BATTERY_STATUS, each 1 Hz by default (SRn_* = 1) and set by
REQUEST_DATA_STREAM; any message's rate by MAV_CMD_SET_MESSAGE_INTERVAL (interval in us,
-1 = off, 0 = default). ATTITUDE_QUATERNION is in no stream group: it is sent only when
requested (default interval here: off, unless configured).
Values: attitude, rates, position and velocity in NED/FRD from the autopilot's estimate.
"""
from __future__ import annotations

import math

import numpy as np
from tps_sim_bridge.mavlink.dialect import mavlink

from tps_sim_bridge.mavlink import frames_ned as fn

# the modes whose position controller can run (base_mode GUIDED_ENABLED while it does)
POS_CONTROL_MODES = (mavlink.COPTER_MODE_GUIDED, mavlink.COPTER_MODE_LAND, mavlink.COPTER_MODE_BRAKE)
DEFAULT_RATES_HZ = {"HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "ATTITUDE": 1.0, "ATTITUDE_QUATERNION": 0.0,
                    "LOCAL_POSITION_NED": 1.0, "BATTERY_STATUS": 1.0}
MSG_IDS = {name: getattr(mavlink, "MAVLINK_MSG_ID_" + name) for name in DEFAULT_RATES_HZ}
STREAMS = {mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS",),
           mavlink.MAV_DATA_STREAM_POSITION: ("LOCAL_POSITION_NED",),
           mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
           mavlink.MAV_DATA_STREAM_EXTRA3: ("BATTERY_STATUS",)}
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY)
MAVLINK_VERSION = 3   # HEARTBEAT.mavlink_version: common.xml's <version>; pymavlink has no name for it
UINT16_MAX, INT16_MAX = 65535, 32767   # BATTERY_STATUS "not sent" markers (cells, temperature)


class Telemetry:
    def __init__(self, rates_hz: dict | None = None):
        self.defaults = dict(DEFAULT_RATES_HZ)
        for k, v in (rates_hz or {}).items():
            if k not in self.defaults:
                raise ValueError(f"telemetry rate for unknown message {k!r}; known: {sorted(self.defaults)}")
            if not (math.isfinite(v) and 0.0 <= v <= 500.0):
                raise ValueError(f"telemetry rate {k} must be in [0, 500] Hz, got {v}")
            self.defaults[k] = float(v)
        self.rates = dict(self.defaults)
        self._next = {k: 0.0 for k in self.rates}

    # -- rate control ------------------------------------------------------------------
    def request_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> None:
        groups = STREAMS.values() if stream_id == mavlink.MAV_DATA_STREAM_ALL else [STREAMS.get(stream_id, ())]
        for names in groups:
            for n in names:
                self.rates[n] = float(rate_hz) if start else 0.0

    def set_message_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL; False for a message this emulation does not send."""
        names = [n for n, i in MSG_IDS.items() if i == int(msg_id)]
        if not names:
            return False
        n = names[0]
        if interval_us < 0:
            self.rates[n] = 0.0
        elif interval_us == 0:
            self.rates[n] = self.defaults[n]
        else:
            self.rates[n] = 1e6 / float(interval_us)
        return True

    def due(self, t: float) -> list[str]:
        out = []
        for n, r in self.rates.items():
            if r > 0.0 and t >= self._next[n]:
                out.append(n)
                self._next[n] = max(self._next[n] + 1.0 / r, t)
        return out

    # -- message contents --------------------------------------------------------------
    @staticmethod
    def build(name: str, t: float, copter, battery: tuple[float, float, float, float]) -> tuple[str, dict]:
        """Fields of message ``name`` now. battery = (voltage V, current A, consumed mAh,
        remaining %)."""
        est = copter.estimate
        ms = int(t * 1000) & 0xFFFFFFFF
        if name == "HEARTBEAT":
            base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                    | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
            if copter.mode in POS_CONTROL_MODES and copter.pos.active_xy and copter.armed:
                base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            if copter.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            status = mavlink.MAV_STATE_STANDBY if copter.land_complete else mavlink.MAV_STATE_ACTIVE
            return name, dict(type=mavlink.MAV_TYPE_QUADROTOR, autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                              base_mode=base, custom_mode=copter.mode, system_status=status,
                              mavlink_version=MAVLINK_VERSION)
        if name == "SYS_STATUS":
            v, i, _, rem = battery
            return name, dict(onboard_control_sensors_present=SENSORS, onboard_control_sensors_enabled=SENSORS,
                              onboard_control_sensors_health=SENSORS, load=0,
                              voltage_battery=int(v * 1000), current_battery=int(i * 100),
                              battery_remaining=int(rem), drop_rate_comm=0, errors_comm=0, errors_count1=0,
                              errors_count2=0, errors_count3=0, errors_count4=0)
        if name == "BATTERY_STATUS":
            v, i, used, rem = battery
            cells = [int(v * 1000)] + [UINT16_MAX] * 9
            return name, dict(id=0, battery_function=mavlink.MAV_BATTERY_FUNCTION_ALL,
                              type=mavlink.MAV_BATTERY_TYPE_LIPO, temperature=INT16_MAX, voltages=cells,
                              current_battery=int(i * 100), current_consumed=int(used), energy_consumed=-1,
                              battery_remaining=int(rem))
        R = fn.rot_enu_flu_to_ned_frd(est.R) if est is not None else np.eye(3)
        w = fn.flu_to_frd(est.omega) if est is not None else np.zeros(3)
        if name == "ATTITUDE":
            roll, pitch, yaw = fn.euler_zyx(R)
            return name, dict(time_boot_ms=ms, roll=roll, pitch=pitch, yaw=yaw,
                              rollspeed=w[0], pitchspeed=w[1], yawspeed=w[2])
        if name == "ATTITUDE_QUATERNION":
            from tps_control.geometry import rot_to_quat
            q1, q2, q3, q4 = fn.to_wxyz(rot_to_quat(R))
            return name, dict(time_boot_ms=ms, q1=q1, q2=q2, q3=q3, q4=q4, rollspeed=w[0],
                              pitchspeed=w[1], yawspeed=w[2], repr_offset_q=[0.0, 0.0, 0.0, 0.0])
        if name == "LOCAL_POSITION_NED":
            p = fn.enu_to_ned(est.p) if est is not None else np.zeros(3)
            v = fn.enu_to_ned(est.v) if est is not None else np.zeros(3)
            return name, dict(time_boot_ms=ms, x=p[0], y=p[1], z=p[2], vx=v[0], vy=v[1], vz=v[2])
        raise ValueError(f"no telemetry message {name!r}")
