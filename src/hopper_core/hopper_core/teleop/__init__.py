"""Operator input to teleop commands: key bindings, heading and charge, the deadman (no ROS)."""

from hopper_core.teleop.keys import KEY_BINDINGS, TeleopOutput, TeleopState

__all__ = ["KEY_BINDINGS", "TeleopOutput", "TeleopState"]
