"""Mocap sources that run their own thread and hand :class:`~.base.SourceFrame` batches to a
callback. The ``topic`` source is the node's own PoseStamped subscriptions (no module here)."""
