"""Motion-capture ingestion core (no rclpy): frames, checks, velocity filters, per-body
tracking, link statistics, and the source adapters (Qualisys via qtm-rt, libmotioncapture).
The node ``tps_sim_bridge.mocap_ingest_node`` is the ROS shell around it."""
