"""The stack's ROS graph as the DDS layer sees it: each node's endpoints, and the DDS names of
each.

:data:`NODE_INTERFACES` says, for every node of the stack by its default name (the names of
``hopper_bringup.nodes.NODE_CLASSES``), what it publishes, subscribes, serves, calls and which
actions it serves or uses, in ``hopper_core.names`` constants. A launch profile picks the nodes
(:func:`profile_graph`), so the keystore script and the launcher read the same list; a test
(tests/test_sros2_graph.py) reads each node class's source and fails when a node creates an
endpoint this table does not list, or the table lists one the node does not create.

:class:`Endpoints` is one participant's access in DDS names, the names rmw_fastrtps gives the
ROS names: ``rt/<fqn>`` for a topic, ``rq/<fqn>Request`` and ``rr/<fqn>Reply`` for a service,
an action as its two topics (``_action/status``, ``_action/feedback``) and three services
(``_action/send_goal``, ``_action/get_result``, ``_action/cancel_goal``). Every rclpy node also
publishes ``/rosout`` and ``/parameter_events``, serves its parameter and type-description
services and speaks ``ros_discovery_info`` (the rmw's graph cache): :func:`node_endpoints` adds
those.

Pure: no ROS, no clock, no I/O.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from hopper_core import names

# ----- what ROS and the rmw add to every node ------------------------------------------------
ROSOUT = "/rosout"
PARAMETER_EVENTS = "/parameter_events"
#: rmw_dds_common's graph topic: a bare DDS name, no ``rt/`` prefix.
DISCOVERY_INFO = "ros_discovery_info"
#: rclpy's parameter services (``~/<name>``) that only read.
PARAMETER_READ_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
)
#: rclpy's parameter services that change a parameter: nobody is granted a call to them (#23
#: item 1: a change of a live parameter goes through a signed request instead).
PARAMETER_WRITE_SERVICES = ("set_parameters", "set_parameters_atomically")
#: The type description service every node serves since Jazzy (``~/get_type_description``).
TYPE_DESCRIPTION_SERVICE = "get_type_description"
#: The signed way to change a live parameter (hopper_ros.auth.NodeAuth serves it on each node).
LIVE_PARAMETERS_SERVICE = names.SET_LIVE_PARAMETERS
NODE_SERVICES = (
    *PARAMETER_READ_SERVICES,
    *PARAMETER_WRITE_SERVICES,
    TYPE_DESCRIPTION_SERVICE,
    LIVE_PARAMETERS_SERVICE,
)
#: The services of an action, under ``<action>/_action/``.
ACTION_SERVICES = ("send_goal", "get_result", "cancel_goal")
ACTION_TOPICS = ("status", "feedback")


@dataclass(frozen=True)
class Interfaces:
    """One node's endpoints, as ROS names (relative names resolve in the robot's namespace)."""

    publishes: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()
    calls: tuple[str, ...] = ()
    action_servers: tuple[str, ...] = ()
    action_clients: tuple[str, ...] = ()


_CYCLE_SERVICES = tuple(names.CYCLE_SERVICES.values())

#: Every node of the stack by its default name. What a node subscribes because a parameter names
#: it (the recorder's ``topics``, the sim's ``pace_topic``) is added by :func:`profile_graph`.
NODE_INTERFACES: dict[str, Interfaces] = {
    "servo_driver": Interfaces(
        publishes=(names.SERVO_STATES, names.DIAGNOSTICS),
        subscribes=(names.SERVO_COMMANDS,),
        serves=(names.SERVO_SET_TORQUE, names.SERVO_CLEAR_ERRORS),
    ),
    "board_link": Interfaces(
        publishes=(names.BOARD_STATE, names.DIAGNOSTICS),
        serves=(names.BOARD_SET_OUTPUTS, names.BOARD_HIBERNATE),
    ),
    "monitor": Interfaces(
        publishes=(names.DIAGNOSTICS,),
        subscribes=(names.SERVO_STATES, names.BOARD_STATE),
    ),
    "power_monitor": Interfaces(
        publishes=(names.BATTERY, names.SOLAR, names.BUDGET, names.DIAGNOSTICS),
        subscribes=(names.BOARD_STATE, names.HOPPER_STATE),
    ),
    "cycle": Interfaces(
        publishes=(
            names.SERVO_COMMANDS,
            names.HOPPER_STATE,
            names.TAKEOFF,
            names.DIAGNOSTICS,
            names.ODOM,
            names.PATH,
        ),
        subscribes=(names.BOARD_STATE, names.SERVO_STATES, names.TELEOP, names.BUDGET),
        serves=_CYCLE_SERVICES,
        calls=(names.BOARD_HIBERNATE,),
        action_servers=(names.HOP_ACTION,),
    ),
    "sim_node": Interfaces(
        publishes=(
            names.CLOCK,
            names.SERVO_STATES,
            names.BOARD_STATE,
            names.DIAGNOSTICS,
            names.TAKEOFF,
            names.GROUND_TRUTH,
        ),
        subscribes=(names.SERVO_COMMANDS, names.BUDGET),  # the budget: when to leap
        serves=(names.BOARD_HIBERNATE,),  # the board link's, as the board would answer
    ),
    "sim_wire": Interfaces(publishes=(names.TAKEOFF, names.GROUND_TRUTH)),
    "mission": Interfaces(
        subscribes=(names.TAKEOFF, names.BUDGET, names.HOPPER_STATE),
        action_clients=(names.HOP_ACTION,),
    ),
    "recorder": Interfaces(),
    "teleop": Interfaces(
        publishes=(names.TELEOP,),
        subscribes=(
            names.HOPPER_STATE,
            names.BATTERY,
            names.SOLAR,
            names.TAKEOFF,
            names.DIAGNOSTICS,
        ),
    ),
}


#: Subscriptions a node makes to topics its parameters name: node -> parameter (a topic name or
#: a list of them). :func:`profile_graph` adds them from the profile's merged parameters.
PARAMETER_SUBSCRIPTIONS: dict[str, str] = {"recorder": "topics", "sim_node": "pace_topic"}


@dataclass(frozen=True)
class GraphNode:
    """A node of a launched graph: its name and endpoints (with what the profile adds)."""

    name: str
    interfaces: Interfaces


def _named_topics(value: Any) -> tuple[str, ...]:
    if value is None or value == "":
        return ()
    if isinstance(value, str):
        return (value,)
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return tuple(v for v in value if v)
    raise ValueError(f"a topic parameter holds a name or a list of names, not {value!r}")


def profile_graph(
    nodes: Iterable[tuple[str, bool]],
    use_sim_time: bool,
    parameters: Mapping[str, Mapping[str, Any]] | None = None,
) -> tuple[GraphNode, ...]:
    """The graph a profile launches: ``nodes`` as ``(name, clock_source)`` in the profile's
    order, ``parameters`` each node's merged parameters (``Profile.parameters_for`` with the
    profile's overrides). A node on simulated time that is not the clock subscribes ``/clock``
    (rclpy's time source); a node of :data:`PARAMETER_SUBSCRIPTIONS` subscribes the topics its
    parameter names. A node this module does not know is a :class:`KeyError` naming it."""
    params = parameters or {}
    out = []
    for name, clock_source in nodes:
        try:
            base = NODE_INTERFACES[name]
        except KeyError:
            raise KeyError(
                f"node {name!r} has no entry in hopper_core.security.graph.NODE_INTERFACES"
            ) from None
        subs = list(base.subscribes)
        key = PARAMETER_SUBSCRIPTIONS.get(name)
        if key is not None:
            subs += [t for t in _named_topics(params.get(name, {}).get(key)) if t not in subs]
        if use_sim_time and not clock_source and names.CLOCK not in subs:
            subs.append(names.CLOCK)
        out.append(GraphNode(name, Interfaces(**{**_fields(base), "subscribes": tuple(subs)})))
    return tuple(out)


def _fields(i: Interfaces) -> dict[str, tuple[str, ...]]:
    return {
        "publishes": i.publishes,
        "subscribes": i.subscribes,
        "serves": i.serves,
        "calls": i.calls,
        "action_servers": i.action_servers,
        "action_clients": i.action_clients,
    }


# ----- DDS names --------------------------------------------------------------------------------
def resolve(name: str, namespace: str = "", node: str = "") -> str:
    """The fully qualified ROS name: absolute stays, ``~/x`` is under the node, else under the
    namespace (``servo/states`` in ``hopper1`` is ``/hopper1/servo/states``)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    if name.startswith("/"):
        return name
    if name.startswith("~/"):
        return f"{ns}/{node}/{name[2:]}"
    return f"{ns}/{name}"


def dds_topic(fqn: str) -> str:
    """The DDS topic of a ROS topic (``/servo/states`` -> ``rt/servo/states``)."""
    return "rt" + fqn


def dds_request(fqn: str) -> str:
    return f"rq{fqn}Request"


def dds_reply(fqn: str) -> str:
    return f"rr{fqn}Reply"


@dataclass
class Endpoints:
    """What one participant may publish and subscribe, as DDS topic names."""

    publish: set[str] = field(default_factory=set)
    subscribe: set[str] = field(default_factory=set)

    def serve(self, fqn: str) -> None:
        self.subscribe.add(dds_request(fqn))
        self.publish.add(dds_reply(fqn))

    def call(self, fqn: str) -> None:
        self.publish.add(dds_request(fqn))
        self.subscribe.add(dds_reply(fqn))

    def action_server(self, fqn: str) -> None:
        for s in ACTION_SERVICES:
            self.serve(f"{fqn}/_action/{s}")
        self.publish.update(dds_topic(f"{fqn}/_action/{t}") for t in ACTION_TOPICS)

    def action_client(self, fqn: str) -> None:
        for s in ACTION_SERVICES:
            self.call(f"{fqn}/_action/{s}")
        self.subscribe.update(dds_topic(f"{fqn}/_action/{t}") for t in ACTION_TOPICS)

    def update(self, other: Endpoints) -> None:
        self.publish |= other.publish
        self.subscribe |= other.subscribe


def infrastructure(node: str, namespace: str = "") -> Endpoints:
    """What every rclpy node does on its own: rosout and parameter events out, its parameter and
    type-description services served, the rmw's discovery topic both ways."""
    e = Endpoints()
    e.publish |= {dds_topic(ROSOUT), dds_topic(PARAMETER_EVENTS), DISCOVERY_INFO}
    e.subscribe.add(DISCOVERY_INFO)
    for s in NODE_SERVICES:
        e.serve(resolve(f"~/{s}", namespace, node))
    return e


def node_endpoints(node: GraphNode, namespace: str = "") -> Endpoints:
    """Every DDS topic ``node`` publishes or subscribes, its own endpoints and ROS's."""
    i = node.interfaces
    e = infrastructure(node.name, namespace)
    e.publish.update(dds_topic(resolve(t, namespace)) for t in i.publishes)
    e.subscribe.update(dds_topic(resolve(t, namespace)) for t in i.subscribes)
    for s in i.serves:
        e.serve(resolve(s, namespace))
    for s in i.calls:
        e.call(resolve(s, namespace))
    for a in i.action_servers:
        e.action_server(resolve(a, namespace))
    for a in i.action_clients:
        e.action_client(resolve(a, namespace))
    return e
