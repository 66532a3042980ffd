"""ArduCopter-like autopilot emulation for the SIL plant (no rclpy here).

``copter`` (modes, arming, parameters, GUIDED rules), ``pos_control`` (the position /
climb-rate controller of the GUIDED, LAND and BRAKE modes), ``inner_loops`` (attitude and
rate loops, thrust mapping), ``telemetry`` (periodic MAVLink messages) and
``mavlink_link`` (the TCP/UDP endpoint). NED/FRD appear only in ``copter``/``telemetry``,
through ``tps_sim_bridge.mavlink.frames_ned``.
"""
