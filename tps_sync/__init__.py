"""Chapter 3 attitude synchronization: laws, graphs, per-agent node (to come)."""
