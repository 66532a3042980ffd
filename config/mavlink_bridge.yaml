# mavlink_bridge: one vehicle (IRIS+ of the thesis experiments) against the SIL plant's
# ArduCopter emulation; on hardware set connection.url to the telemetry radio
# (/dev/ttyUSB0, connection.baud 57600) or the companion's udpin:0.0.0.0:14550.
/**:
  ros__parameters:
    connection.url: "tcp:127.0.0.1:5760"
    connection.baud: 57600
    target_system: 1
    target_component: 1
    source_system: 255
    source_component: 191
    setpoint_path: "rates"          # rates | attitude | accel | rc
    setpoint_timeout_s: 0.25
    setpoint_max_age_s: 0.2
    vehicle_mass_kg: 1.442
    thrust.max_thrust_n: 31.0       # hover throttle ~0.46 at 1.442 kg; refine with the hover calibration
    thrust.expo: 0.65
    thrust.hover_throttle: 0.46
    thrust.battery_compensation: false
    extnav.enabled: true
    extnav.message: "vision"        # vision | odometry | both
    extnav.rate_hz: 50.0
    failsafe.mocap_timeout_s: 0.5
    failsafe.link_timeout_s: 2.0
    failsafe.brake_s: 0.0
    fence.min: [-3.0, -3.0, -0.5]
    fence.max: [3.0, 3.0, 3.0]
    guid_timeout_max_s: 3.0
    signing.key_file: ""            # a file with 64 hex digits enables MAVLink 2 signing
    takeoff_altitude_m: 1.0
