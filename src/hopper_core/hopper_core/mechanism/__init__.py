"""The geared six-bar of the hopper: geometry, constraints and the poses of every phase."""

from hopper_core.mechanism.linkage import (
    FLAT_FOOT_ANGLE,
    NQ,
    PHASES,
    Linkage,
    Phase,
    PhaseInfo,
    charge_path,
    locked_pose,
    retract_pose,
    takeoff_pose,
)

__all__ = [
    "FLAT_FOOT_ANGLE",
    "NQ",
    "PHASES",
    "Linkage",
    "Phase",
    "PhaseInfo",
    "charge_path",
    "locked_pose",
    "retract_pose",
    "takeoff_pose",
]
