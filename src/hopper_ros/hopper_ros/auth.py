"""Signing and checking on a node: rosidl messages to the core's schemas, and each node's guard.

The checks are the core's (:class:`hopper_core.auth.receiver.NodeGuard`); this module converts:
a rosidl class to its schema without ``auth`` (:func:`schema_of`), an authenticator into a
message's ``auth`` field (:func:`sign_into`), and :class:`NodeAuth`, which every node of the stack
builds once from its ``auth.*`` parameters: it checks what arrives (a refusal logged once per
cause, counted in the node's diagnostics and handed to the node's event log), signs what the
node sends, reloads the key table when its file changes, and closes rclpy's parameter sets
behind the signed ``~/set_live_parameters`` service (:meth:`NodeAuth.gate_parameters`).

Interface names are the relative constants of :mod:`hopper_core.names`, never resolved names; the
namespace signed over is the node's (a client signs for the namespace it targets). The stamp is
the wall clock (never the ROS clock: under ``use_sim_time`` that is the simulator's).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Collection
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter

from hopper_core import names
from hopper_core.auth import AuthConfig, AuthError, Check, ParameterGate, Role, Signer, Struct
from hopper_core.auth.receiver import AUTH_DIR_ENV, NodeGuard
from hopper_core.cycle.machine import ErrorCode
from hopper_msgs.srv import SetLiveParameters
from hopper_ros import msgconv
from hopper_ros.durable import BackgroundWriter
from hopper_ros.parameters import declare_config

OPERATOR: tuple[Role, ...] = (Role.OPERATOR,)
NODE: tuple[Role, ...] = (Role.NODE,)
OPERATOR_OR_NODE: tuple[Role, ...] = (Role.OPERATOR, Role.NODE)


def _field_types(type_name: str) -> Any:
    return msgconv.message_class(type_name).get_fields_and_field_types()


@functools.cache
def schema_of(cls: Any) -> Struct:
    """The schema of rosidl class ``cls`` (a message, a service's Request, an action's Goal),
    every field but ``auth``."""
    pkg = cls.__module__.split(".")[0]
    schema = Struct.from_field_types(
        f"{pkg}/{cls.__name__}", cls.get_fields_and_field_types(), _field_types
    )
    return schema.without("auth") if any(n == "auth" for n, _ in schema.fields) else schema


def wall_now() -> Callable[[], float]:
    """The wall clock, s since the epoch (UTC): what signer and receiver both stamp with."""
    clock = Clock(clock_type=ClockType.SYSTEM_TIME)
    return lambda: clock.now().nanoseconds * 1e-9


def sign_into(signer: Signer, interface: str, msg: Any) -> Any:
    """Sign ``msg`` (every other field already set) for ``interface``; returns ``msg``."""
    auth = signer.sign(interface, schema_of(type(msg)), msg)
    msgconv.fill(msg.auth, auth.to_fields())
    return msg


def check(verifier: Any, interface: str, msg: Any, roles: Collection[Role]) -> Any:
    """Verify ``msg.auth`` with a core :class:`~hopper_core.auth.Verifier`; AuthError if not."""
    return verifier.verify(interface, schema_of(type(msg)), msg, msg.auth, roles)


def live_parameters_interface(node_name: str) -> str:
    """The interface name a ``~/set_live_parameters`` request is signed for (bound to a node)."""
    return f"{node_name}/{names.SET_LIVE_PARAMETERS}"


class NodeAuth:
    """One node's authorisation: see the module docstring.

    ``signs``: the node signs what it publishes (its own key, ``auth.key_file``; else the file
    the environment variable ``key_env`` names, else the development directory's). ``checks``
    False: the node only signs (teleop, the mission: no key table needed). ``on_refusal``
    (interface, error) is called for every refused request and for the first refused stream
    message of each cause, after the log line (the cycle writes it to its event log)."""

    def __init__(
        self,
        node: Any,
        signs: bool = False,
        on_refusal: Callable[[str, AuthError], None] | None = None,
        checks: bool = True,
        key_env: str = "",
    ) -> None:
        self.node = node
        self.config: AuthConfig = declare_config(node, AuthConfig, "auth.")
        self._writer = BackgroundWriter(f"{node.get_name()}-auth", node.get_logger().error)
        self.guard = NodeGuard(
            self.config,
            node.get_name(),
            node.get_namespace(),
            wall_now(),
            auth_dir=os.environ.get(AUTH_DIR_ENV, ""),
            run_write=lambda w: self._writer.submit("auth counters", w),
            signs=signs,
            checks=checks,
            key_env=os.environ.get(key_env, "") if key_env else "",
        )
        self._on_refusal = on_refusal
        self.gate: ParameterGate | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0, self._reload, clock=steady)

    @property
    def required(self) -> bool:
        return self.guard.required

    @property
    def signer(self) -> Signer | None:
        return self.guard.signer

    # ----- checking ---------------------------------------------------------------------------
    def refuse_request(
        self, interface: str, request: Any, roles: Collection[Role] = OPERATOR
    ) -> AuthError | None:
        """None if ``request`` (a service request or a goal) is signed by an accepted key for
        ``interface``; else the refusal (logged once per cause, counted)."""
        return self._refuse(self.guard.check_request, interface, request, roles, stream=False)

    def refuse_stream(
        self, interface: str, msg: Any, roles: Collection[Role] = NODE
    ) -> AuthError | None:
        """None if a stream's ``msg`` is signed by an accepted key; else the refusal."""
        return self._refuse(self.guard.check_stream, interface, msg, roles, stream=True)

    def _refuse(
        self,
        check_: Callable[..., Any],
        interface: str,
        msg: Any,
        roles: Collection[Role],
        *,
        stream: bool,
    ) -> AuthError | None:
        if not self.guard.required:
            return None
        try:
            check_(interface, schema_of(type(msg)), msg, msg.auth, roles)
            return None
        except AuthError as e:
            error = e
        except Exception as e:  # a message no schema fits: refused, never raised out
            error = AuthError(Check.MALFORMED, f"{type(e).__name__}: {e}")
            self.guard.refused[f"{interface}: {error.check.value}"] += 1
            self.guard.last_refusal = f"{interface}: {error}"
        first = self.guard.first_of_its_cause(interface, error)
        if first:
            self.node.get_logger().warning(
                f"refused on {interface}: {error} (counted from now on, logged once per cause)"
            )
        # Every refused request; of a stream the first of each cause (a flood is counted, not
        # written line by line).
        if self._on_refusal is not None and (first or not stream):
            self._on_refusal(interface, error)
        return error

    # ----- signing ----------------------------------------------------------------------------
    def sign(self, interface: str, msg: Any) -> Any:
        """Sign ``msg`` for ``interface`` with the node's key (nothing when auth is off)."""
        signer = self.guard.signer
        if signer is not None:
            sign_into(signer, interface, msg)
        return msg

    # ----- the parameter gate -----------------------------------------------------------------
    def gate_parameters(self) -> None:
        """Refuse every rclpy parameter set from now on (call after the node's last
        declaration: rclpy runs on-set callbacks for declarations too) but what a signed
        ``~/set_live_parameters`` request approves; serve that service."""
        gate = self.gate = ParameterGate()

        def on_set(params: list[Parameter]) -> SetParametersResult:
            if not self.guard.required:
                return SetParametersResult(successful=True)
            reason = gate.check({p.name: p.value for p in params})
            if reason is None:
                return SetParametersResult(successful=True)
            return SetParametersResult(successful=False, reason=reason)

        self.node.add_on_set_parameters_callback(on_set)  # rclpy runs the latest added first
        self.node.create_service(
            SetLiveParameters, f"~/{names.SET_LIVE_PARAMETERS}", self._on_set_live
        )

    def _on_set_live(self, request: Any, response: Any) -> Any:
        interface = live_parameters_interface(self.node.get_name())
        refused = self.refuse_request(interface, request, OPERATOR)
        if refused is not None:
            response.error_code, response.error_msg = int(ErrorCode.UNAUTHORIZED), str(refused)
            response.result = SetParametersResult(successful=False, reason=str(refused))
            return response
        assert self.gate is not None
        try:
            params = [Parameter.from_parameter_msg(p) for p in request.parameters]
            with self.gate.approve({p.name: p.value for p in params}):
                result = self.node.set_parameters_atomically(params)
        except Exception as e:  # undeclared, wrong type: the caller's argument
            result = SetParametersResult(successful=False, reason=f"{type(e).__name__}: {e}")
        response.result = result
        if not result.successful:
            response.error_code = int(ErrorCode.INVALID_ARGUMENT)
            response.error_msg = result.reason
        return response

    # ----- upkeep -----------------------------------------------------------------------------
    def _reload(self) -> None:
        said = self.guard.reload()
        if said is not None:
            level, text = said
            if level == "error":
                self.node.get_logger().error(text)
            else:
                self.node.get_logger().info(text)

    def diagnostic_values(self) -> tuple[str, dict[str, str]]:
        """(level, values) for the node's diagnostics (NodeGuard.diagnostics)."""
        return self.guard.diagnostics()

    def close(self) -> None:
        """The streams' counters written, the writer drained (at shutdown)."""
        try:
            self.guard.flush()
        finally:
            self._writer.drain()
