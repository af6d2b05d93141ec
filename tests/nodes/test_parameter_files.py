"""Every key of every parameter YAML is a declared parameter of that node, of the right type.

ROS 2 silently ignores parameters for a node name that does not match, or that the node never
declares: this test is the only thing standing between a typo and a robot running on defaults.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import pytest
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter

from hopper_bringup.nodes import NODE_CLASSES, node_class
from hopper_bringup.profile import (
    WILDCARD,
    flatten_parameters,
    load_parameter_file,
    load_profile,
    node_name_of,
)
from hopper_ros.parameters import declared_from

CONFIG = Path(__file__).resolve().parents[2] / "hopper_bringup" / "config"
PROFILES = CONFIG.parent / "profiles"
# Keys a node does not declare but rclpy does for every node.
BUILTIN = {"use_sim_time", "start_type_description_service"}
# Construction must not touch hardware: lifecycle nodes are built unconfigured. The robot's
# key files (robot.yaml) are not on this machine: the test run's development keys instead.
_AUTH = Path(os.environ["HOPPER_AUTH_DIR"])
SAFE_OVERRIDES = {
    "autostart": False,
    "auth.key_table": str(_AUTH / "table.yaml"),
    "auth.key_file": str(_AUTH / "node.yaml"),
    "auth.counter_dir": str(_AUTH / "counters"),
}


def sections() -> list[tuple[str, str, dict[str, Any]]]:
    found = []
    for path in sorted(CONFIG.glob("*.yaml")):
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or not all(
            isinstance(v, dict) and "ros__parameters" in v for v in data.values()
        ):
            continue  # not a ROS parameter file (e.g. a calibration table read by a node)
        for key, section in data.items():
            assert key.startswith(WILDCARD), (
                f"{path.name}: key {key!r} should be {WILDCARD}{node_name_of(key)}: a plain name "
                "is silently ignored by a node in a namespace"
            )
            found.append(
                (path.name, node_name_of(key), flatten_parameters(section["ros__parameters"]))
            )
    return found


def test_there_are_parameter_files() -> None:
    assert sections(), f"no ROS parameter files in {CONFIG}"


@pytest.mark.parametrize(("file_name", "node_name", "params"), sections())
def test_yaml_keys_are_declared_parameters(
    ros_context: Context, file_name: str, node_name: str, params: dict[str, Any]
) -> None:
    load_parameter_file(CONFIG / file_name)
    assert node_name in NODE_CLASSES, (
        f"{file_name}: section {node_name!r} names no node of the stack"
    )
    cls = node_class(node_name)
    overrides = {**params, **{k: v for k, v in SAFE_OVERRIDES.items()}}
    node = cls(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
    )
    try:
        undeclared = [k for k in params if k not in BUILTIN and not node.has_parameter(k)]
        assert not undeclared, f"{file_name}: {node_name} does not declare {undeclared}"
        for key, value in params.items():
            if key in SAFE_OVERRIDES:
                continue  # declared (checked above), deliberately overridden for the test
            got = node.get_parameter(key).value
            if isinstance(value, float):
                assert got == pytest.approx(value)
            elif isinstance(value, list):
                assert list(got) == value, f"{key}: {got!r} != {value!r}"
            else:
                assert got == value, f"{key}: {got!r} != {value!r}"
    finally:
        node.destroy_node()


@pytest.mark.parametrize("node_name", sorted(NODE_CLASSES))
def test_every_parameter_is_declared_from_a_config_field(
    ros_context: Context, node_name: str
) -> None:
    """No node declares a parameter by hand: each comes from a ``param`` field of a config
    dataclass (its unit, range and text written once), and no two fields share a name."""
    cls = node_class(node_name)
    overrides = [Parameter(k, value=v) for k, v in SAFE_OVERRIDES.items()]
    node = cls(context=ros_context, parameter_overrides=overrides)
    try:
        origin = declared_from(node)
        names = {name for name in node._parameters if name not in BUILTIN}
        by_hand = sorted(names - set(origin))
        assert not by_hand, f"{node_name} declares {by_hand} outside a config dataclass"
        for name, field_name in origin.items():
            d = node.describe_parameter(name)
            assert d.description, f"{node_name}.{name} ({field_name}) has no description"
            if d.type in (Parameter.Type.DOUBLE.value, Parameter.Type.INTEGER.value):
                ranged = bool(d.floating_point_range or d.integer_range)
                unbounded = ("[" not in d.description) and not ranged
                assert ranged or unbounded, f"{name}: a range in the text but not the descriptor"
        # Not live = read-only while the node runs: a set is refused with the reason, never
        # silently accepted and ignored (a live one is validated by live_updates).
        fixed = [n for n in sorted(origin) if node.describe_parameter(n).read_only]
        for name in fixed:
            current = node.get_parameter(name).value
            (result,) = node.set_parameters([Parameter(name, value=current)])
            assert not result.successful and result.reason, (name, result)
    finally:
        node.destroy_node()


def _setting(profile: Any, node: str, config: Any, name: str) -> float:
    """A node's parameter in a profile: its files and overrides, else the config's default."""
    overrides = dict(profile.parameters)
    value = overrides.get(f"{node}.{name}", profile.parameters_for(node).get(name))
    if value is None:
        value = {f.name: f.default for f in dataclasses.fields(config)}[name]
    return float(value)


def _profiles_with_a_monitor() -> list[str]:
    names = sorted(p.stem for p in PROFILES.glob("*.yaml"))
    return [n for n in names if any(s.name == "monitor" for s in load_profile(n).nodes)]


def test_every_profile_runs_a_monitor() -> None:
    assert _profiles_with_a_monitor() == sorted(p.stem for p in PROFILES.glob("*.yaml"))


@pytest.mark.parametrize("name", _profiles_with_a_monitor())
def test_the_monitor_expects_no_more_than_each_publisher_keeps(name: str) -> None:
    """The monitor warns below half the rate it expects: the expectation is the least rate the
    profile's publisher of each stream keeps (a driver at rest polls slower), or a robot at rest
    would be reported slow all day."""
    from hopper_control.board_link import BoardLinkNodeConfig
    from hopper_control.monitor import MonitorConfig
    from hopper_control.servo_driver import ServoDriverNodeConfig
    from hopper_sim.sim_node import SimNodeConfig

    profile = load_profile(name)
    nodes = {n.name for n in profile.nodes}
    floors: dict[str, list[float]] = {"servo_rate_hz": [], "board_rate_hz": []}
    if "servo_driver" in nodes:
        floors["servo_rate_hz"].append(
            min(
                _setting(profile, "servo_driver", ServoDriverNodeConfig, "rest_rate_hz"),
                _setting(profile, "servo_driver", ServoDriverNodeConfig, "poll_rate_hz"),
            )
        )
    if "board_link" in nodes:
        floors["board_rate_hz"].append(
            _setting(profile, "board_link", BoardLinkNodeConfig, "publish_rate_hz")
        )
    if "sim_node" in nodes:
        for key, rates in floors.items():
            rates.append(_setting(profile, "sim_node", SimNodeConfig, key))
    for key, rates in floors.items():
        assert rates, f"profile {name}: nothing publishes the stream of monitor.{key}"
        expected = _setting(profile, "monitor", MonitorConfig, key)
        assert expected <= min(rates), (
            f"profile {name}: monitor.{key} = {expected} Hz, but its publisher keeps {min(rates)}"
        )
