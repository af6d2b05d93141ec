"""The simulated robot, stepped in time.

:mod:`hopper_core.world.standin` is the foundation's stand-in: servos as rate-limited actuators
and a board with steady power readings, enough for the ROS graph to run end to end on the
simulator. The full world (takeoff DAE, flight and landing, the emulated devices, solar panel
and battery) plugs in behind the same interface.
"""

from hopper_core.world.standin import (
    AdcSample,
    BoardReading,
    ServoReading,
    ServoSetpoint,
    ServoSpec,
    StandInWorld,
)

__all__ = [
    "AdcSample",
    "BoardReading",
    "ServoReading",
    "ServoSetpoint",
    "ServoSpec",
    "StandInWorld",
]
