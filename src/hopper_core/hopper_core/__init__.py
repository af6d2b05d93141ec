"""hopper_core: everything of the hopper stack that can be tested without ROS.

Nothing in this package imports rclpy, reads the wall clock or touches a global random
generator: time sources and generators are passed in (see :mod:`hopper_core.timebase`).
"""

__version__ = "0.1.0"
