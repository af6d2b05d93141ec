"""Every ROS name of the stack, once: topics, services, the action (relative, so a namespace per
robot works: ``--namespace hopper1`` gives ``/hopper1/hopper/hop``).

Plain strings, so the core (the start-up gate, the request rules) and every node, tool, test and
benchmark import the same ones; ``hopper_ros.qos`` gives each topic its QoS. A test
(tests/test_names.py) fails when a name is written as a literal anywhere else in production code.
"""

from __future__ import annotations

from typing import Final

# ----- topics -------------------------------------------------------------------------------------
SERVO_STATES: Final = "servo/states"  # hopper_msgs/ServoStates: servo driver or sim -> all
SERVO_COMMANDS: Final = "servo/commands"  # hopper_msgs/ServoCommands: cycle -> servo driver or sim
BOARD_STATE: Final = "board/state"  # hopper_msgs/BoardState: board link or sim -> all
BATTERY: Final = "power/battery"  # sensor_msgs/BatteryState: power monitor
SOLAR: Final = "power/solar"  # hopper_msgs/SolarState: power monitor
BUDGET: Final = "power/budget"  # hopper_msgs/EnergyBudget: power monitor -> cycle
HOPPER_STATE: Final = "hopper/state"  # hopper_msgs/HopperState: cycle
TAKEOFF: Final = "hopper/takeoff"  # hopper_msgs/TakeoffReport: cycle (predicted), sim (simulated)
PATH: Final = "hopper/path"  # nav_msgs/Path: cycle, latched
ODOM: Final = "odom"  # nav_msgs/Odometry: cycle
GROUND_TRUTH: Final = "sim/ground_truth"  # nav_msgs/Odometry: the simulated world's pose
TELEOP: Final = "teleop/command"  # hopper_msgs/TeleopCommand: teleop -> cycle
DIAGNOSTICS: Final = "diagnostics"  # diagnostic_msgs/DiagnosticArray: every node
CLOCK: Final = "/clock"  # rosgraph_msgs/Clock: the topic-face sim (absolute, as ROS has it)

# ----- the cycle's action and services ---------------------------------------------------------
#: Every cycle interface sits under this prefix.
CYCLE_PREFIX: Final = "hopper/"
HOP_ACTION: Final = CYCLE_PREFIX + "hop"
#: Service name of each cycle request (the types are in hopper_msgs/srv).
CYCLE_SERVICES: Final[dict[str, str]] = {
    name: CYCLE_PREFIX + name
    for name in ("charge", "release", "abort", "discharge", "self_right", "steer", "reset")
}

# ----- the hardware nodes' services ------------------------------------------------------------
SERVO_SET_TORQUE: Final = "servo/set_torque"
SERVO_CLEAR_ERRORS: Final = "servo/clear_errors"
BOARD_SET_OUTPUTS: Final = "board/set_outputs"
#: hopper_msgs/Hibernate: the planner -> board link (cut the companion and servos, wake by light
#: or time).
BOARD_HIBERNATE: Final = "board/hibernate"

#: hopper_msgs/SetLiveParameters, served by every node of the stack under its own name
#: (``~/set_live_parameters``): the one way a live parameter changes (docs/authorisation.md).
SET_LIVE_PARAMETERS: Final = "set_live_parameters"

#: Every topic, for the recorder, the bridge and the tests (the clock is recorded as well).
TOPICS: Final = (
    SERVO_STATES,
    SERVO_COMMANDS,
    BOARD_STATE,
    BATTERY,
    SOLAR,
    BUDGET,
    HOPPER_STATE,
    TAKEOFF,
    PATH,
    ODOM,
    GROUND_TRUTH,
    TELEOP,
    DIAGNOSTICS,
    CLOCK,
)
SERVICES: Final = (
    *CYCLE_SERVICES.values(),
    SERVO_SET_TORQUE,
    SERVO_CLEAR_ERRORS,
    BOARD_SET_OUTPUTS,
    BOARD_HIBERNATE,
)
