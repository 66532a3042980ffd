"""Shared test helpers: processes, ROS harnesses, spinning, bags, fake peers."""
