"""Every interface that moves the robot or changes how it moves carries an Authenticator
(docs/authorisation.md, "Wiring plan" 1), and the schema the signers and checkers build fits it."""

from __future__ import annotations

from typing import Any

import pytest

from hopper_core import names
from hopper_core.auth import Struct
from hopper_msgs.action import Hop
from hopper_msgs.msg import BoardState, EnergyBudget, ServoCommands, ServoStates, TeleopCommand
from hopper_msgs.srv import (
    Abort,
    Charge,
    ClearServoErrors,
    Discharge,
    Hibernate,
    Release,
    Reset,
    SelfRight,
    SetBoardOutputs,
    SetLiveParameters,
    SetServoTorque,
    Steer,
)
from hopper_ros.auth import schema_of

#: interface name -> the signed part (a goal, a request, a stream's message).
SIGNED: dict[str, Any] = {
    names.HOP_ACTION: Hop.Goal,
    names.CYCLE_SERVICES["charge"]: Charge.Request,
    names.CYCLE_SERVICES["release"]: Release.Request,
    names.CYCLE_SERVICES["abort"]: Abort.Request,
    names.CYCLE_SERVICES["discharge"]: Discharge.Request,
    names.CYCLE_SERVICES["self_right"]: SelfRight.Request,
    names.CYCLE_SERVICES["steer"]: Steer.Request,
    names.CYCLE_SERVICES["reset"]: Reset.Request,
    names.SERVO_SET_TORQUE: SetServoTorque.Request,
    names.SERVO_CLEAR_ERRORS: ClearServoErrors.Request,
    names.BOARD_SET_OUTPUTS: SetBoardOutputs.Request,
    names.BOARD_HIBERNATE: Hibernate.Request,
    names.TELEOP: TeleopCommand,
    names.SERVO_COMMANDS: ServoCommands,
    names.SERVO_STATES: ServoStates,
    names.BOARD_STATE: BoardState,
    names.BUDGET: EnergyBudget,
    names.SET_LIVE_PARAMETERS: SetLiveParameters.Request,
}
#: Topics nothing acts on (or that cannot take a field): not signed.
UNSIGNED_TOPICS = {
    names.BATTERY,  # sensor_msgs/BatteryState: no room for a field; the cycle does not act on it
    names.SOLAR,
    names.HOPPER_STATE,
    names.TAKEOFF,
    names.PATH,
    names.ODOM,
    names.GROUND_TRUTH,
    names.DIAGNOSTICS,
    names.CLOCK,
}


@pytest.mark.parametrize("interface", sorted(SIGNED))
def test_each_signed_part_has_an_authenticator_last(interface: str) -> None:
    cls = SIGNED[interface]
    fields = cls.get_fields_and_field_types()
    assert fields.get("auth") == "hopper_msgs/Authenticator", (interface, fields)
    assert list(fields)[-1] == "auth", "the authenticator is the last field"


@pytest.mark.parametrize("interface", sorted(SIGNED))
def test_schema_of_builds_without_the_authenticator(interface: str) -> None:
    schema = schema_of(SIGNED[interface])
    assert isinstance(schema, Struct)
    assert "auth" not in {n for n, _ in schema.fields}
    assert [n for n, _ in schema.fields] == [
        n for n in SIGNED[interface].get_fields_and_field_types() if n != "auth"
    ]


def test_every_command_and_acted_on_topic_has_a_row() -> None:
    assert set(names.SERVICES) | {names.HOP_ACTION} <= set(SIGNED)
    assert set(names.TOPICS) - UNSIGNED_TOPICS <= set(SIGNED)
    assert not UNSIGNED_TOPICS & set(SIGNED)


def test_a_response_carries_no_authenticator() -> None:
    for cls in (Charge.Response, SetLiveParameters.Response, Hop.Result, Hop.Feedback):
        assert "auth" not in cls.get_fields_and_field_types()
