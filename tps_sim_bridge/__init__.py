"""The edges of tps_lab: mocap ingestion, MAVLink bridge, SIL plant, bags, reports, SITL runner.

Also home of ``tps_ping`` (:mod:`tps_sim_bridge.nodes.ping`), the diagnostic node that
checks a ROS-from-PyPI stack and DDS discovery between two processes or machines.
"""
