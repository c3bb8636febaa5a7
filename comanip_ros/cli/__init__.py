"""Command-line shells: ``comanip demo``, ``comanip analyze`` (works without ROS)."""
