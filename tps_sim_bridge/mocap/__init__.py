"""Motion-capture ingestion core (no rclpy): frames, checks, velocity filters, per-body
tracking, link statistics, and the source adapters (Qualisys via qtm-rt, libmotioncapture).
The node ``tps_sim_bridge.nodes.mocap_ingest`` is the ROS shell around it."""
