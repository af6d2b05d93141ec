"""The foundation's stand-in world: servo motion, refusals, board ADC."""

from __future__ import annotations

import math

import pytest

from hopper_core.errors import CommandError, ConfigError, HopperError
from hopper_core.world import ServoSetpoint, ServoSpec, StandInWorld
from hopper_core.world.standin import MODE_JOINT, MODE_WHEEL, NO_LOAD_SPEED_RAD_S


def make_world() -> StandInWorld:
    return StandInWorld(
        [ServoSpec(1, "screw", MODE_WHEEL), ServoSpec(2, "pawl"), ServoSpec(4, "steering")]
    )


def test_joint_servo_moves_at_speed_limit_then_holds() -> None:
    world = make_world()
    world.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=1.0, speed=2.0))
    for _ in range(250):
        world.step(0.001)
    (pawl,) = [r for r in world.servos() if r.id == 2]
    assert pawl.position == pytest.approx(0.5, abs=1e-9)  # 2 rad/s for 0.25 s
    assert pawl.moving
    for _ in range(500):
        world.step(0.001)
    (pawl,) = [r for r in world.servos() if r.id == 2]
    assert pawl.position == pytest.approx(1.0, abs=1e-12)
    assert not pawl.moving


def test_wheel_servo_turns_and_is_clipped_to_no_load_speed() -> None:
    world = make_world()
    world.command(ServoSetpoint(id=1, mode=MODE_WHEEL, goal=100.0))
    world.step(0.01)
    (screw,) = [r for r in world.servos() if r.id == 1]
    assert screw.velocity == pytest.approx(NO_LOAD_SPEED_RAD_S)
    assert math.isnan(screw.position)


def test_torque_off_servo_does_not_move() -> None:
    world = make_world()
    world.command(ServoSetpoint(id=2, mode=MODE_JOINT, goal=1.0, torque_enable=False))
    world.step(0.1)
    assert [r.position for r in world.servos() if r.id == 2] == [0.0]


@pytest.mark.parametrize(
    ("setpoint", "message"),
    [
        (ServoSetpoint(id=9, mode=MODE_JOINT, goal=0.0), "unknown servo id 9"),
        (ServoSetpoint(id=2, mode=MODE_JOINT, goal=math.nan), "goal is nan"),
        (ServoSetpoint(id=2, mode=MODE_JOINT, goal=3.0), "outside"),
        (ServoSetpoint(id=2, mode=7, goal=0.0), "unknown mode"),
        (ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.0, speed=-1.0), "speed must be >= 0"),
        (ServoSetpoint(id=2, mode=MODE_JOINT, goal=0.0, torque_limit=1.5), "torque_limit"),
    ],
)
def test_bad_commands_are_refused_and_change_nothing(setpoint: ServoSetpoint, message: str) -> None:
    world = make_world()
    before = world.servos()
    with pytest.raises(CommandError, match=message) as info:
        world.command(setpoint)
    assert isinstance(info.value, HopperError) and isinstance(info.value, ValueError)
    world.step(0.01)
    assert [r.position for r in world.servos()] == [r.position for r in before]


def test_duplicate_ids_are_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unique"):
        StandInWorld([ServoSpec(1, "a"), ServoSpec(1, "b")])


def test_board_adc_quantises_to_ten_bits_within_one_count() -> None:
    world = StandInWorld([ServoSpec(1, "screw")], battery_voltage_v=7.4, solar_current_a=0.3)
    world.step(0.5)
    board = world.board()
    by_name = {s.name: s for s in board.adc}
    assert set(by_name) == {
        "solar_voltage",
        "solar_current",
        "battery_voltage",
        "battery_current",
        "battery_temperature",
        "board_temperature",
    }
    assert all(0 <= s.raw <= 1023 for s in board.adc)
    assert by_name["battery_voltage"].value == pytest.approx(7.4, abs=10.0 / 1023)
    assert by_name["battery_current"].value == pytest.approx(0.3, abs=4.0 / 1023)
    assert board.uptime_ms == 500


def test_step_refuses_non_positive_dt() -> None:
    with pytest.raises(ValueError, match="dt_s"):
        make_world().step(0.0)
