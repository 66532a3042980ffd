"""Core of the ``mavlink_bridge`` node (no rclpy): thrust model, setpoint encoding, preflight
checks, failsafe ladder, external navigation, command/ACK bookkeeping and the pymavlink link."""
