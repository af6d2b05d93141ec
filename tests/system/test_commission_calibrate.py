"""``hopper commission calibrate`` against the simulated robot on the wire face (real time,
ptys, no ROS graph), then ``preflight`` with the file it wrote, a stale one and none.

The world is given a mechanism the tool's table does not describe: a screw lead twice the
packaged table's (so half its stroke) and a pawl that trips at 0.47 rad (the table's trip pose
is 0.8, the world's default 0.6). Calibrate must find both. About 45 s: the sim's start
(~5 s), calibrate (~30 s: three strokes of the screw at its full speed, the slow edges, 85
pawl steps of a tick, the righting arm's range), three preflights.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
import yaml
from conftest import Spawn
from rclpy.context import Context
from rclpy.parameter import Parameter

from hopper_bringup.launcher import ros_args
from hopper_bringup.nodes import node_class
from hopper_bringup.profile import SERVO_TABLE_PARAM, ProfileError, load_profile
from hopper_core.commission.calibrate import TICK_RAD, CalibrateSettings
from hopper_core.commission.calibration import (
    PAWL_TRIP_MARGIN_RAD,
    Calibration,
    load_calibration,
    save_calibration,
    utc_text,
)
from hopper_core.devices.board import REPORT_PERIOD
from hopper_core.params import load_params, nut_stroke_m
from hopper_core.protocol import control_table as ct
from hopper_core.robot import ServoRole, default_table_path, load_servo_table
from hopper_core.world.hopper import END_STOP_TOLERANCE

#: The pawl angle the world trips at (the truth it is given), rad.
WORLD_TRIP_RAD = 0.47


def _commission(*argv: str) -> tuple[int, dict[str, object]]:
    cmd = [sys.executable, "-m", "hopper_tools.commission", *argv, "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=150, check=False)
    assert done.stdout, done.stderr[-3000:]
    return done.returncode, json.loads(done.stdout)


def _rows(data: dict[str, object]) -> dict[str, dict[str, str]]:
    rows = data["rows"]
    assert isinstance(rows, list)
    return {r["item"]: r for r in rows}


def test_calibrate_recovers_the_worlds_mechanism_and_preflight_checks_its_file(
    spawn: Spawn, tmp_path: Path
) -> None:
    # The world's table: the packaged one with the screw's lead doubled.
    doc = yaml.safe_load(default_table_path().read_text())
    (screw,) = [s for s in doc["servos"] if s["role"] == "screw"]
    screw["lead_m"] *= 2.0
    world_table_path = tmp_path / "world-servos.yaml"
    world_table_path.write_text(yaml.safe_dump(doc))
    world_table = load_servo_table(world_table_path)
    servo, board = tmp_path / "servo", tmp_path / "board"
    sim = spawn(
        [
            sys.executable,
            "-m",
            "hopper_core.cli.simwire",
            "--servo-link",
            str(servo),
            "--board-link",
            str(board),
            "--servo-table",
            str(world_table_path),
            "--set",
            f"pawl_trip_rad={WORLD_TRIP_RAD}",
        ],
        ready_line="ready servo=",
    )
    out = tmp_path / "calibration.yaml"
    ports = ("--port", str(servo), "--board-port", str(board))
    code, data = _commission("calibrate", *ports, "--yes", "--output", str(out))
    assert code == 0, data
    cal = load_calibration(out)
    assert data["file"] == str(out)

    # The stroke: between the switches, which close END_STOP_TOLERANCE of the stroke before
    # each end stop. Tolerance: each edge lies within half a board report period of the middle
    # of the two reports around it, at the slow speed (both edges: one period), plus the screw
    # speed reading's half unit over the time between the edges at full speed.
    st = CalibrateSettings()
    world_stroke = world_table.screw_stroke_rad(nut_stroke_m(load_params()))
    between_switches = world_stroke * (1.0 - 2.0 * END_STOP_TOLERANCE)
    fast = world_table.by_role(ServoRole.SCREW).max_speed
    tol = st.screw_slow_rad_s * REPORT_PERIOD + 0.5 * ct.RAD_S_PER_SPEED_UNIT * (
        world_stroke / fast
    )
    assert abs(cal.screw_stroke_rad - between_switches) <= tol, (cal, between_switches, tol)
    # ... and not the tool's table's stroke (twice as long): it was measured.
    tool_stroke = load_servo_table().screw_stroke_rad(nut_stroke_m(load_params()))
    assert abs(cal.screw_stroke_rad - tool_stroke) > 10.0
    # The pawl: the world trips at WORLD_TRIP_RAD; engaged was read below it and free at or
    # above it, each reading within half a tick of the servo's angle; the two are a sweep step
    # apart (a tick more when the servo fell behind within its compliance margin).
    assert cal.pawl_engage_rad < WORLD_TRIP_RAD + 0.5 * TICK_RAD
    assert cal.pawl_free_rad > WORLD_TRIP_RAD - 0.5 * TICK_RAD
    assert cal.pawl_free_rad - cal.pawl_engage_rad <= st.pawl_step_rad + TICK_RAD + 1e-9
    # The righting arm is free over its table range on the wire face; the steering zero is the
    # emulated servo's raw angle at rest (the wire face has no steering mark: read-back only).
    arm = world_table.by_role(ServoRole.RIGHTING)
    assert (cal.righting_min_rad, cal.righting_max_rad) == (arm.min_angle, arm.max_angle)
    assert abs(cal.steering_zero_rad) <= TICK_RAD
    assert cal.sources["screw_stroke_rad"] == "measured"
    assert cal.tool_version.startswith("hopper ")

    # Preflight: go with the fresh file (the servos checked against the calibrated table).
    pre = ("preflight", *ports, "--no-others")
    code, data = _commission(*pre, "--calibration", str(out))
    rows = _rows(data)
    assert code == 0, data
    assert rows["calibration file"]["verdict"] == "go"
    assert rows["start phase"]["verdict"] == "go"
    assert "LOCKED" in rows["start phase"]["detail"]  # the linkage held at charge 0
    # A stale file: no-go, its row named.
    stale = tmp_path / "stale.yaml"
    old = datetime.now(UTC) - timedelta(days=100)
    save_calibration(dataclasses.replace(cal, date_utc=utc_text(old)), stale)
    code, data = _commission(*pre, "--calibration", str(stale))
    rows = _rows(data)
    assert code == 8 and rows["calibration file"]["verdict"] == "no-go", data
    assert "days old" in rows["calibration file"]["detail"]
    assert "calibration file" in str(data["error_msg"])
    # No file: no-go, named.
    code, data = _commission(*pre, "--calibration", str(tmp_path / "none.yaml"))
    rows = _rows(data)
    assert code == 8 and rows["calibration file"]["verdict"] == "no-go", data
    assert "no calibration file" in rows["calibration file"]["detail"]

    # The spring was never released: the world played no jump.
    sim.send_signal(signal.SIGINT)
    text, _ = sim.communicate(timeout=10)
    summary = re.search(r"summary: .* (\d+) jump\(s\)", text)
    assert summary is not None and summary.group(1) == "0", text


_AUTH = Path(os.environ.get("HOPPER_AUTH_DIR", "/nonexistent"))


def test_the_robot_profile_loads_the_calibration_into_its_nodes(
    ros_context: Context, tmp_path: Path
) -> None:
    """The robot profile with a ``calibration`` key: every node that reads a servo table reads
    the calibrated one, and the cycle's stroke and trip pose and the driver's servos are the
    file's values (the nodes built in-process, unconfigured: no hardware is opened)."""
    cal = Calibration(
        screw_stroke_rad=31.5,
        pawl_engage_rad=0.52,
        pawl_free_rad=0.53,
        steering_zero_rad=0.03,
        righting_min_rad=-2.4,
        righting_max_rad=2.4,
        date_utc=utc_text(datetime.now(UTC)),
        tool_version="hopper test",
    )
    cal_path = save_calibration(cal, tmp_path / "calibration.yaml")
    prof_path = tmp_path / "robot-calibrated.yaml"
    prof_path.write_text(yaml.safe_dump({"extends": "robot", "calibration": str(cal_path)}))
    profile = load_profile(str(prof_path))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    overrides = profile.overrides(run_dir)
    table_path = overrides[SERVO_TABLE_PARAM]
    readers = {}
    for spec in profile.nodes:
        # As the launcher gives them: the process's --ros-args, the composed node's overrides.
        assert f"{SERVO_TABLE_PARAM}:={table_path}" in ros_args(profile, spec, "", overrides)
        params = profile.parameters_for(spec.name)
        for key, value in overrides.items():
            node_name, _, name = key.rpartition(".")
            if node_name in ("", spec.name):
                params[name] = value
        # Built unconfigured, and writing no state into the home directory (nor reading the
        # robot's keys from it: the test run's development keys).
        params |= {"autostart": False, "state_file": "", "event_log": ""}
        params |= {
            "auth.key_table": str(_AUTH / "table.yaml"),
            "auth.key_file": str(_AUTH / "node.yaml"),
            "auth.counter_dir": str(_AUTH / "counters"),
        }
        node = node_class(spec.name)(
            context=ros_context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        try:
            if node.has_parameter(SERVO_TABLE_PARAM):
                readers[spec.name] = node.get_parameter(SERVO_TABLE_PARAM).value
            if spec.name == "cycle":
                ctl = node.supervisor.ctl.config
                assert ctl.stroke_screw_rad == pytest.approx(cal.screw_stroke_rad, rel=1e-12)
                assert ctl.pawl_trip_rad == pytest.approx(
                    cal.pawl_free_rad + PAWL_TRIP_MARGIN_RAD, abs=1e-12
                )
        finally:
            node.destroy_node()
    assert {"servo_driver", "monitor", "cycle"} <= set(readers), readers
    assert set(readers.values()) == {table_path}
    table = load_servo_table(table_path)
    assert table.by_role(ServoRole.STEERING).offset == cal.steering_zero_rad
    arm = table.by_role(ServoRole.RIGHTING)
    assert (arm.min_angle, arm.max_angle) == (cal.righting_min_rad, cal.righting_max_rad)
    # A profile naming a file that is not there does not start.
    prof_path.write_text(
        yaml.safe_dump({"extends": "robot", "calibration": str(tmp_path / "none.yaml")})
    )
    with pytest.raises(ProfileError, match="no calibration file"):
        load_profile(str(prof_path)).overrides(run_dir)
