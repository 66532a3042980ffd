"""Parameters of the ``mavlink_bridge`` node: specification and validation (no rclpy).

The node declares :data:`SPECS` (tps_shell.ros_params.declare: name -> value, None where
unset) and calls :func:`load`; every problem raises tps_shell.params.ConfigError naming the
parameter. ``REQUIRED`` entries have no default: the vehicle's mass and maximum thrust
are never assumed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from tps_shell.params import BOOL, DOUBLE, DOUBLE_ARRAY, INT, REQUIRED, STRING, ConfigError, ParamSpec, collect
from tps_sim_bridge.mavlink import preflight
from tps_sim_bridge.mavlink.failsafe import LadderConfig
from tps_sim_bridge.mavlink.setpoints import RcMapping
from tps_sim_bridge.mavlink.thrust_model import ThrustModel, ThrustModelError

SPECS = (
    ParamSpec("connection.url", STRING, "udpin:/udpout:/tcp:HOST:PORT or a /dev/ serial device",
              "tcp:127.0.0.1:5760"),
    ParamSpec("connection.baud", INT, "serial baud rate (telemetry radio: 57600)", 57600, 1200, 4000000),
    ParamSpec("target_system", INT, "autopilot MAVLink system id", 1, 1, 255),
    ParamSpec("target_component", INT, "autopilot MAVLink component id", 1, 1, 255),
    ParamSpec("source_system", INT, "our MAVLink system id (a GCS: 255)", 255, 1, 255),
    ParamSpec("source_component", INT, "our MAVLink component id (191: onboard computer)", 191, 1, 255),
    ParamSpec("setpoint_path", STRING, "rates: thrust+body rates (SET_ATTITUDE_TARGET 128); attitude: "
              "force -> attitude+thrust (SET_ATTITUDE_TARGET 7); accel: force -> acceleration "
              "(SET_POSITION_TARGET_LOCAL_NED 3135); rc: force -> RC_CHANNELS_OVERRIDE (STABILIZE)",
              "rates", choices=preflight.PATHS),
    ParamSpec("setpoint_timeout_s", DOUBLE, "no setpoint for this long: stop forwarding", 0.25, 0.01, 2.9),
    ParamSpec("setpoint_max_age_s", DOUBLE, "drop a setpoint whose stamp is older than this", 0.2, 0.001, 5.0),
    ParamSpec("vehicle_mass_kg", DOUBLE, "vehicle mass (accel path, hover calibration)", REQUIRED, 0.01, 100.0),
    ParamSpec("thrust.max_thrust_n", DOUBLE, "total thrust at full actuator, full battery (N)", REQUIRED, 0.1, 2000.0),
    ParamSpec("thrust.expo", DOUBLE, "motor thrust curve (= MOT_THST_EXPO)", 0.65, -1.0, 1.0),
    ParamSpec("thrust.hover_throttle", DOUBLE, "MOT_THST_HOVER (RC path throttle curve)", 0.35, 0.125, 0.6875),
    ParamSpec("thrust.battery_compensation", BOOL, "compensate the battery voltage in the bridge "
              "(needs MOT_BAT_VOLT_MAX = 0 on the autopilot)", False),
    ParamSpec("thrust.batt_volt_max", DOUBLE, "battery voltage of full thrust (V)", 16.8, 0.0, 100.0),
    ParamSpec("thrust.batt_volt_min", DOUBLE, "lowest compensated battery voltage (V)", 13.2, 0.0, 100.0),
    ParamSpec("rc.angle_max_deg", DOUBLE, "ANGLE_MAX / 100: lean at full roll/pitch stick", 30.0, 10.0, 80.0),
    ParamSpec("rc.yaw_rate_max_deg", DOUBLE, "PILOT_Y_RATE: yaw rate at full yaw stick (deg/s)", 90.0, 1.0, 500.0),
    ParamSpec("rc.k_yaw", DOUBLE, "heading error -> yaw rate gain (1/s)", 1.0, 0.0, 20.0),
    ParamSpec("rc.pwm_min", INT, "RCn_MIN of channels 1-4 (us)", 1100, 800, 1500),
    ParamSpec("rc.pwm_trim", INT, "RCn_TRIM of channels 1-4 (us)", 1500, 1000, 2000),
    ParamSpec("rc.pwm_max", INT, "RCn_MAX of channels 1-4 (us)", 1900, 1500, 2200),
    ParamSpec("extnav.enabled", BOOL, "forward mocap odometry to the EKF", True),
    ParamSpec("extnav.message", STRING, "vision (VISION_POSITION_ESTIMATE), odometry (ODOMETRY) or both",
              "vision", choices=("vision", "odometry", "both")),
    ParamSpec("extnav.rate_hz", DOUBLE, "external-nav send rate (Hz)", 50.0, 1.0, 400.0),
    ParamSpec("extnav.timeout_s", DOUBLE, "arming needs an external-nav message this recent", 0.5, 0.01, 10.0),
    ParamSpec("origin.latitude_deg", DOUBLE, "EKF origin sent once with SET_GPS_GLOBAL_ORIGIN", 59.3497, -90.0, 90.0),
    ParamSpec("origin.longitude_deg", DOUBLE, "EKF origin longitude", 18.0707, -180.0, 180.0),
    ParamSpec("origin.altitude_m", DOUBLE, "EKF origin altitude AMSL (m)", 30.0, -500.0, 9000.0),
    ParamSpec("failsafe.mocap_timeout_s", DOUBLE, "no odometry for this long while armed: LAND", 0.5, 0.01, 10.0),
    ParamSpec("failsafe.link_timeout_s", DOUBLE, "no heartbeat for this long: link lost (reported)", 2.0, 0.1, 60.0),
    ParamSpec("failsafe.brake_s", DOUBLE, "BRAKE this long before LAND (0: LAND at once)", 0.0, 0.0, 30.0),
    ParamSpec("fence.min", DOUBLE_ARRAY, "geofence box minimum [x, y, z] ENU (m); empty: no fence", []),
    ParamSpec("fence.max", DOUBLE_ARRAY, "geofence box maximum [x, y, z] ENU (m)", []),
    ParamSpec("guid_timeout_max_s", DOUBLE, "largest GUID_TIMEOUT accepted at arming", 3.0, 0.1, 30.0),
    ParamSpec("signing.key_file", STRING, "file with the 32-byte MAVLink 2 signing key (64 hex digits); "
              "empty: no signing", ""),
    ParamSpec("command_timeout_s", DOUBLE, "wait this long for COMMAND_ACK / PARAM_VALUE per attempt", 1.0, 0.05, 30.0),
    ParamSpec("command_retries", INT, "resends of an unanswered command", 2, 0, 10),
    ParamSpec("takeoff_altitude_m", DOUBLE, "altitude of the takeoff service (m above home)", 1.0, 0.1, 100.0),
    ParamSpec("heartbeat_rate_hz", DOUBLE, "our HEARTBEAT rate", 1.0, 0.2, 10.0),
    ParamSpec("poll_rate_hz", DOUBLE, "how often incoming MAVLink is read (Hz, wall clock)", 100.0, 10.0, 2000.0),
    ParamSpec("diagnostics_period_s", DOUBLE, "period of /diagnostics", 1.0, 0.05, 60.0),
    ParamSpec("body_frame", STRING, "child frame of mavlink/odom (default <ns>/base_link)", ""),
)


@dataclass(frozen=True)
class BridgeConfig:
    raw: dict
    path: str
    model: ThrustModel
    rc: RcMapping
    ladder: LadderConfig
    preflight: preflight.PreflightConfig
    key_file: str

    def __getitem__(self, name):
        return self.raw[name]


def load(raw: dict) -> BridgeConfig:
    v = collect(SPECS, raw)
    fmin, fmax = list(v["fence.min"]), list(v["fence.max"])
    if len(fmin) != len(fmax) or len(fmin) not in (0, 3):
        raise ConfigError("fence.min", "fence.min and fence.max: both empty or both 3 values")
    if fmin and not all(a < b for a, b in zip(fmin, fmax)):
        raise ConfigError("fence.min", f"{fmin} must be below fence.max {fmax} on every axis")
    if not v["rc.pwm_min"] < v["rc.pwm_trim"] < v["rc.pwm_max"]:
        raise ConfigError("rc.pwm_trim", "need rc.pwm_min < rc.pwm_trim < rc.pwm_max")
    try:
        model = ThrustModel(v["thrust.max_thrust_n"], v["thrust.expo"], v["thrust.hover_throttle"],
                            v["thrust.battery_compensation"], v["thrust.batt_volt_max"],
                            v["thrust.batt_volt_min"])
    except ThrustModelError as err:
        raise ConfigError("thrust." + str(err).split(" ")[0], str(err)) from None
    if v["signing.key_file"]:
        from tps_sim_bridge.mavlink.link import read_signing_key, LinkError
        try:
            read_signing_key(v["signing.key_file"])
        except LinkError as err:
            raise ConfigError("signing.key_file", str(err).split(": ", 1)[1]) from None
    rc = RcMapping(math.radians(v["rc.angle_max_deg"]), math.radians(v["rc.yaw_rate_max_deg"]),
                   v["rc.k_yaw"], v["rc.pwm_min"], v["rc.pwm_trim"], v["rc.pwm_max"])
    ladder = LadderConfig(v["setpoint_timeout_s"], v["failsafe.mocap_timeout_s"],
                          v["failsafe.link_timeout_s"], v["failsafe.brake_s"],
                          tuple(fmin) or None, tuple(fmax) or None)
    pre = preflight.PreflightConfig(v["setpoint_path"], v["setpoint_timeout_s"], v["guid_timeout_max_s"],
                                    v["extnav.enabled"], v["extnav.message"] != "vision",
                                    v["thrust.battery_compensation"], v["thrust.expo"],
                                    v["rc.angle_max_deg"], v["rc.yaw_rate_max_deg"])
    return BridgeConfig(v, v["setpoint_path"], model, rc, ladder, pre, v["signing.key_file"])
