"""Bags (rosbags, no rclpy here except ros_shell): I/O, flight metrics, plots, shadow replay."""
