"""ArduCopter-like autopilot emulation for the SIL plant (no rclpy here).

``copter`` (the ``Copter`` state machine, assembled from ``vehicle_state``: state,
parameters and arming; ``handlers``: MAVLink input and the GUIDED message rules; ``modes``:
mode changes and runners), ``pos_control`` (the position / climb-rate controller of the
GUIDED, LAND and BRAKE modes), ``inner_loops`` (attitude and rate loops, thrust mapping),
``telemetry`` (periodic MAVLink messages) and ``mavlink_link`` (the TCP/UDP endpoint).
NED/FRD appear only in ``handlers``, ``modes`` and ``telemetry``, through
``tps_sim_bridge.mavlink.frames_ned``.
"""
