"""The charge / lock / release / jump cycle as a strict state machine (no ROS, no clock).

Phases, topologies and error codes mirror hopper_msgs (HopperState.PHASE_*, TOPOLOGY_*,
ErrorCode); a test keeps the numbers equal.
"""

from hopper_core.cycle.controller import (
    CycleConfig,
    CycleController,
    Operation,
    Outcome,
    ScrewTurn,
    Sensors,
)
from hopper_core.cycle.machine import (
    PHASE_TOPOLOGY,
    TRANSITIONS,
    CycleInputs,
    CycleMachine,
    ErrorCode,
    Event,
    FaultCode,
    Phase,
    Topology,
    TransitionRefusedError,
)
from hopper_core.cycle.startup import StartupGate, StartupState, StartupVerdict, waiting_for

__all__ = [
    "PHASE_TOPOLOGY",
    "TRANSITIONS",
    "CycleConfig",
    "CycleController",
    "CycleInputs",
    "CycleMachine",
    "ErrorCode",
    "Event",
    "FaultCode",
    "Operation",
    "Outcome",
    "Phase",
    "ScrewTurn",
    "Sensors",
    "StartupGate",
    "StartupState",
    "StartupVerdict",
    "Topology",
    "TransitionRefusedError",
    "waiting_for",
]
