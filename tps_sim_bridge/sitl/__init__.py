"""SITL runner pieces without rclpy: scenario files, processes, mission, criteria, results."""
