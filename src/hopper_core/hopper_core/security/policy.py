"""SROS2 policy of a launched graph: one enclave per node and per operator role, their
permissions, and the domain's governance, as DDS Security XML (OMG DDS Security 1.1, the
"shared CA" plugins' governance and permissions documents; schemas in docs/security/xsd/).

- A node's enclave (``/hopper/<node>``) may publish and subscribe exactly its endpoints
  (:func:`hopper_core.security.graph.node_endpoints`) and nothing else (default DENY).
- The operator (``/hopper/operator``: the ``hopper`` command, teleop, the mission node run by
  hand) may call every service and action the graph serves, publish ``teleop/command``, read
  every topic and call the read-only parameter services of the stack's nodes.
- The observer (``/hopper/observer``: the bridge, ``hopper topic echo``) may only subscribe.
- Nobody may call a node's ``set_parameters``: a live parameter changes through a signed
  request (#23 item 1), never through rclpy's unsigned parameter services; the operator may
  call each node's ``~/set_live_parameters`` (the node checks its signature).
- Governance: only authenticated participants, join access control, discovery and liveliness
  encrypted, RTPS messages signed, every topic's data and metadata encrypted with read and
  write access control.

The validity dates are arguments: this module reads no clock.
"""

from __future__ import annotations

import fnmatch
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime

from hopper_core import names
from hopper_core.security.graph import (
    LIVE_PARAMETERS_SERVICE,
    PARAMETER_EVENTS,
    PARAMETER_READ_SERVICES,
    ROSOUT,
    TYPE_DESCRIPTION_SERVICE,
    Endpoints,
    GraphNode,
    dds_topic,
    infrastructure,
    node_endpoints,
    resolve,
)

#: Every enclave of the stack sits under this path (``ROS_SECURITY_ENCLAVE`` / ``--enclave``).
ENCLAVE_ROOT = "/hopper"
OPERATOR = "operator"
OBSERVER = "observer"
ROLES = (OPERATOR, OBSERVER)
#: The topics an operator publishes (everything else an operator does is a call).
OPERATOR_PUBLISHES = (names.TELEOP,)
#: Node names each role's programs run under (fnmatch patterns): their own rosout, parameter
#: and type-description services are granted under these names only.
ROLE_NODE_NAMES: dict[str, tuple[str, ...]] = {
    OPERATOR: ("hopper_cli_*", "teleop", "mission", "topic_tool"),
    OBSERVER: ("bridge", "topic_tool"),
}

SCHEMA_GOVERNANCE = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd"
SCHEMA_PERMISSIONS = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd"
_XSI = "http://www.w3.org/2001/XMLSchema-instance"


@dataclass(frozen=True)
class Enclave:
    """One identity of the keystore: its path, what it is (a node or a role), its access."""

    path: str
    kind: str  # "node" | "role"
    publish: frozenset[str]
    subscribe: frozenset[str]

    @property
    def subject(self) -> str:
        """The certificate's subject (as sros2 writes it: the enclave path as the CN)."""
        return f"CN={self.path}"

    def allows(self, action: str, dds_name: str) -> bool:
        """Whether this enclave may ``publish`` or ``subscribe`` ``dds_name`` (the rules are
        fnmatch expressions, as DDS Security matches them)."""
        rules = self.publish if action == "publish" else self.subscribe
        return any(fnmatch.fnmatchcase(dds_name, r) for r in rules)


def enclave_path(name: str, root: str = ENCLAVE_ROOT) -> str:
    return f"{root.rstrip('/')}/{name}"


def _graph_served(graph: Sequence[GraphNode]) -> tuple[set[str], set[str], set[str]]:
    topics = {t for n in graph for t in n.interfaces.publishes}
    services = {s for n in graph for s in n.interfaces.serves}
    actions = {a for n in graph for a in n.interfaces.action_servers}
    return topics, services, actions


def _role_infrastructure(role: str, namespace: str) -> Endpoints:
    e = Endpoints()
    for pattern in ROLE_NODE_NAMES[role]:
        e.update(infrastructure(pattern, namespace))
    return e


def role_endpoints(role: str, graph: Sequence[GraphNode], namespace: str = "") -> Endpoints:
    """What ``role`` may do on ``graph``: see the module docstring."""
    topics, services, actions = _graph_served(graph)
    e = _role_infrastructure(role, namespace)
    readable = {dds_topic(resolve(t, namespace)) for t in topics}
    readable |= {dds_topic(ROSOUT), dds_topic(PARAMETER_EVENTS)}
    for a in actions:  # an action's status and feedback are topics: both roles may read them
        fqn = resolve(a, namespace)
        readable |= {dds_topic(f"{fqn}/_action/status"), dds_topic(f"{fqn}/_action/feedback")}
    e.subscribe |= readable
    if role == OBSERVER:
        return e
    if role != OPERATOR:
        raise ValueError(f"no role {role!r}; the roles are {', '.join(ROLES)}")
    e.publish.update(dds_topic(resolve(t, namespace)) for t in OPERATOR_PUBLISHES)
    for s in services:
        e.call(resolve(s, namespace))
    for a in actions:
        e.action_client(resolve(a, namespace))
    for n in graph:
        for s in (*PARAMETER_READ_SERVICES, TYPE_DESCRIPTION_SERVICE, LIVE_PARAMETERS_SERVICE):
            e.call(resolve(f"~/{s}", namespace, n.name))
    return e


def enclaves(
    graph: Sequence[GraphNode], namespace: str = "", root: str = ENCLAVE_ROOT
) -> tuple[Enclave, ...]:
    """One enclave per node of ``graph`` and one per role, in that order."""
    out = []
    for n in graph:
        e = node_endpoints(n, namespace)
        out.append(
            Enclave(
                enclave_path(n.name, root), "node", frozenset(e.publish), frozenset(e.subscribe)
            )
        )
    for role in ROLES:
        e = role_endpoints(role, graph, namespace)
        out.append(
            Enclave(enclave_path(role, root), "role", frozenset(e.publish), frozenset(e.subscribe))
        )
    paths = [e.path for e in out]
    if len(set(paths)) != len(paths):
        raise ValueError(f"enclave paths must be unique: {paths}")
    return tuple(out)


# ----- XML --------------------------------------------------------------------------------------
def _root(schema: str) -> ET.Element:
    ET.register_namespace("xsi", _XSI)
    root = ET.Element("dds")
    root.set(f"{{{_XSI}}}noNamespaceSchemaLocation", schema)
    return root


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    el = ET.SubElement(parent, tag)
    if text is not None:
        el.text = text
    return el


def _domains(parent: ET.Element, domain_ids: Iterable[int]) -> None:
    ids = sorted(set(domain_ids))
    if not ids or any(not 0 <= d <= 232 for d in ids):
        raise ValueError(f"domain ids must be 0..232 and at least one: {ids}")
    domains = _sub(parent, "domains")
    for d in ids:
        _sub(domains, "id", str(d))


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def governance_xml(domain_ids: Iterable[int]) -> str:
    """The domain's governance: authentication and encryption on, discovery protected."""
    root = _root(SCHEMA_GOVERNANCE)
    rule = _sub(_sub(root, "domain_access_rules"), "domain_rule")
    _domains(rule, domain_ids)
    _sub(rule, "allow_unauthenticated_participants", "false")
    _sub(rule, "enable_join_access_control", "true")
    _sub(rule, "discovery_protection_kind", "ENCRYPT")
    _sub(rule, "liveliness_protection_kind", "ENCRYPT")
    _sub(rule, "rtps_protection_kind", "SIGN")
    topic = _sub(_sub(rule, "topic_access_rules"), "topic_rule")
    _sub(topic, "topic_expression", "*")
    _sub(topic, "enable_discovery_protection", "true")
    _sub(topic, "enable_liveliness_protection", "true")
    _sub(topic, "enable_read_access_control", "true")
    _sub(topic, "enable_write_access_control", "true")
    _sub(topic, "metadata_protection_kind", "ENCRYPT")
    _sub(topic, "data_protection_kind", "ENCRYPT")
    return _text(root)


def _stamp(t: datetime) -> str:
    if t.tzinfo is not None and t.utcoffset():
        raise ValueError(f"validity times are UTC: {t.isoformat()}")
    return t.replace(tzinfo=None, microsecond=0).isoformat()


def permissions_xml(
    enclave: Enclave, domain_ids: Iterable[int], not_before: datetime, not_after: datetime
) -> str:
    """``enclave``'s permissions document: one grant, its topics allowed, everything else denied."""
    start, end = _stamp(not_before), _stamp(not_after)
    if not start < end:  # ISO stamps of one format order as the times do
        raise ValueError("not_before must come before not_after")
    root = _root(SCHEMA_PERMISSIONS)
    grant = _sub(_sub(root, "permissions"), "grant")
    grant.set("name", enclave.path)
    _sub(grant, "subject_name", enclave.subject)
    validity = _sub(grant, "validity")
    _sub(validity, "not_before", start)
    _sub(validity, "not_after", end)
    rule = _sub(grant, "allow_rule")
    _domains(rule, domain_ids)
    for action, topics in (("publish", enclave.publish), ("subscribe", enclave.subscribe)):
        if topics:
            listed = _sub(_sub(rule, action), "topics")
            for t in sorted(topics):
                _sub(listed, "topic", t)
    _sub(grant, "default", "DENY")
    return _text(root)


def parse_permissions(text: str) -> tuple[str, frozenset[str], frozenset[str]]:
    """(subject, publish rules, subscribe rules) of a permissions document of one grant with
    allow rules only, as :func:`permissions_xml` writes it (for the tests and the script's
    check)."""
    root = ET.fromstring(text)
    grants = root.findall("./permissions/grant")
    if len(grants) != 1:
        raise ValueError(f"expected one grant, found {len(grants)}")
    grant = grants[0]
    if grant.findall("deny_rule") or grant.findtext("default") != "DENY":
        raise ValueError("expected allow rules only and default DENY")
    pub = frozenset(t.text or "" for t in grant.findall("./allow_rule/publish/topics/topic"))
    sub = frozenset(t.text or "" for t in grant.findall("./allow_rule/subscribe/topics/topic"))
    return grant.findtext("subject_name") or "", pub, sub
