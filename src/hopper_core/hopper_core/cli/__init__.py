"""Command-line tools of hopper_core (no ROS needed)."""
