"""The SROS2 graph (hopper_core.security.graph.NODE_INTERFACES) cannot drift from the code or the
profiles: each node class's source creates exactly the endpoints the table lists for it, every
profile's nodes are in the table, and the robot profile's graph is what the keystore is made of."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from hopper_bringup.nodes import NODE_CLASSES
from hopper_bringup.profile import load_profile
from hopper_core import names
from hopper_core.security import NODE_INTERFACES, Interfaces, profile_graph

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ROOT / "hopper_bringup" / "profiles"

#: Nodes of the stack not in NODE_CLASSES (started as a profile's process).
EXTRA_CLASSES = {"sim_wire": "hopper_sim.sim_wire:SimWireNode"}
#: The operator's tools: their access is a role's (hopper_core.security.policy), not a node's.
ROLE_TOOLS = {"topic_tool", "bridge"}

_KIND = {
    "create_publisher": "publishes",
    "create_lifecycle_publisher": "publishes",
    "publisher": "publishes",
    "own_publisher": "publishes",
    "_publisher": "publishes",
    "create_subscription": "subscribes",
    "subscribe": "subscribes",
    "create_service": "serves",
    "own_service": "serves",
    "create_client": "calls",
    "ActionServer": "action_servers",
    "ActionClient": "action_clients",
}


def _names_in(arg: ast.expr) -> tuple[str, ...] | None:
    """The stack names an argument is: ``names.X``, or ``names.CYCLE_SERVICES[...]`` (any of
    them); None for anything else (a wrapper's variable)."""
    if isinstance(arg, ast.Attribute) and ast.unparse(arg.value) == "names":
        value = getattr(names, arg.attr)
        return (value,) if isinstance(value, str) else None
    if isinstance(arg, ast.Subscript) and ast.unparse(arg.value) == "names.CYCLE_SERVICES":
        return tuple(names.CYCLE_SERVICES.values())
    return None


def endpoints_in(source: str) -> Iterator[tuple[str, tuple[str, ...]]]:
    """(kind, names) of every endpoint a class body creates on a stack name."""
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        fname = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        kind = _KIND.get(fname)
        if kind is None:
            continue
        for arg in node.args[:3]:
            found = _names_in(arg)
            if found is not None:
                yield kind, found
                break


def class_of(node: str) -> type:
    module, _, cls = (NODE_CLASSES.get(node) or EXTRA_CLASSES[node]).partition(":")
    return getattr(importlib.import_module(module), cls)  # type: ignore[no-any-return]


def _helpers(cls: type) -> list[type]:
    """Project classes the node's class body names (a node that leaves its publishers to a
    helper, as the cycle's CycleOutputs): their endpoints are the node's."""
    module = importlib.import_module(cls.__module__)
    source = inspect.getsource(cls)
    return [
        value
        for name, value in vars(module).items()
        if isinstance(value, type)
        and value.__module__.startswith("hopper_")
        and value not in cls.__mro__
        and re.search(rf"\b{name}\(", source)
    ]


def scanned(node: str) -> Interfaces:
    """What the node's class, its project base classes and the project classes it builds
    create, read from their source."""
    found: dict[str, set[str]] = {}
    cls = class_of(node)
    for c in [*cls.__mro__, *_helpers(cls)]:
        if not c.__module__.startswith(("hopper_",)):
            continue
        source = textwrap.dedent(inspect.getsource(c))
        for kind, ros_names in endpoints_in(source):
            found.setdefault(kind, set()).update(ros_names)
    return Interfaces(**{k: tuple(sorted(v)) for k, v in found.items()})


def _sorted(i: Interfaces) -> dict[str, tuple[str, ...]]:
    return {
        k: tuple(sorted(getattr(i, k)))
        for k in ("publishes", "subscribes", "serves", "calls", "action_servers", "action_clients")
    }


@pytest.mark.parametrize("node", sorted(NODE_INTERFACES), ids=str)
def test_the_table_is_what_the_node_creates(node: str) -> None:
    assert _sorted(scanned(node)) == _sorted(NODE_INTERFACES[node]), node


def test_every_node_of_the_stack_is_in_the_table() -> None:
    assert set(NODE_CLASSES) - ROLE_TOOLS <= set(NODE_INTERFACES)


def test_the_scan_sees_each_kind() -> None:
    src = (
        "class A:\n"
        "    def f(self):\n"
        "        self.publisher(M, names.SERVO_STATES)\n"
        "        self.create_subscription(M, names.BOARD_STATE, cb, qos.of(names.BOARD_STATE))\n"
        "        self.own_service(S, names.SERVO_SET_TORQUE, cb)\n"
        "        self.create_service(S, names.CYCLE_SERVICES[name], cb)\n"
        "        coro.ActionServer(self, Hop, names.HOP_ACTION)\n"
        "        ActionClient(self, Hop, names.HOP_ACTION)\n"
        "        self.create_client(S, names.BOARD_SET_OUTPUTS)\n"
        "        self.create_publisher(M, topic, qos.of(topic))\n"
    )
    got = list(endpoints_in(src))
    assert got == [
        ("publishes", (names.SERVO_STATES,)),
        ("subscribes", (names.BOARD_STATE,)),
        ("serves", (names.SERVO_SET_TORQUE,)),
        ("serves", tuple(names.CYCLE_SERVICES.values())),
        ("action_servers", (names.HOP_ACTION,)),
        ("action_clients", (names.HOP_ACTION,)),
        ("calls", (names.BOARD_SET_OUTPUTS,)),
    ]


@pytest.mark.parametrize("path", sorted(PROFILES.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_profile_has_its_graph(path: Path) -> None:
    profile = load_profile(path.stem)
    graph = profile_graph(
        [(n.name, n.clock_source) for n in profile.nodes],
        profile.use_sim_time,
        {n.name: profile.parameters_for(n.name) for n in profile.nodes},
    )
    assert [n.name for n in graph] == [n.name for n in profile.nodes]


def test_the_robot_graph_is_all_nodes_and_on_wall_time() -> None:
    """The robot image runs profile robot under Enforce: every participant it starts is a node
    with an enclave (no helper process), and nobody needs /clock."""
    profile = load_profile("robot")
    assert not profile.processes
    assert not profile.use_sim_time
    graph = profile_graph([(n.name, n.clock_source) for n in profile.nodes], False)
    assert not any(names.CLOCK in n.interfaces.subscribes for n in graph)


def test_the_robot_image_enables_security() -> None:
    """docker/robot.Dockerfile turns SROS2 on, enforced, with the keystore where the robot
    bundle is mounted."""
    text = (ROOT / "docker" / "robot.Dockerfile").read_text(encoding="utf-8")
    env = dict(
        line.strip().rstrip("\\").strip().split("=", 1)
        for line in text.replace("ENV ", "\n").splitlines()
        if line.strip().startswith("ROS_SECURITY_")
    )
    assert env["ROS_SECURITY_ENABLE"] == "true"
    assert env["ROS_SECURITY_STRATEGY"] == "Enforce"
    assert f'VOLUME ["{env["ROS_SECURITY_KEYSTORE"]}"]' in text
