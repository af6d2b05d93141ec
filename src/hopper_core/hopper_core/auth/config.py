"""What a node needs to sign and check: its key table, its own key, its counters, the window.

One config for every node of the stack (declared with ``declare_config(node, AuthConfig,
"auth.")``): the receivers read ``key_table`` and keep their counters in ``counter_dir``; the
signers (the cycle for servo/commands, the drivers and the power monitor for their streams,
teleop and the mission for what they send) read ``key_file``. Read-only while running: a node
is restarted to take a new table (or reloads it itself, :meth:`KeyStore.load`, when the file
changes). Paths may start with ``~``.
"""

from __future__ import annotations

from dataclasses import dataclass

from hopper_core.auth.verify import DEFAULT_STREAM_WINDOW_S, DEFAULT_WINDOW_S
from hopper_core.config import check, param


@dataclass(frozen=True)
class AuthConfig:
    """Authorisation settings of one node (docs/authorisation.md)."""

    required: bool = param(
        True,
        "",
        "refuse what is not signed by an accepted key (false only for the with/without benchmark)",
    )
    key_table: str = param("", "", "the robot's table of accepted keys (hopper-keys/1, mode 0600)")
    key_file: str = param("", "", "this node's own key, for what it signs (mode 0600)")
    counter_dir: str = param("", "", "directory of this node's durable counter stores")
    window_s: float = param(
        DEFAULT_WINDOW_S,
        "s",
        "largest distance of a request's or a goal's stamp from the robot's wall clock",
        0.05,
        60.0,
    )
    stream_window_s: float = param(
        DEFAULT_STREAM_WINDOW_S,
        "s",
        "largest distance of a stream message's stamp from the robot's wall clock (the robot's "
        "own nodes: a starved executor may hold their messages for seconds)",
        0.05,
        60.0,
    )
    stream_flush_s: float = param(
        1.0, "s", "a stream's accepted counters are written at most this often", 0.0, 60.0
    )

    def __post_init__(self) -> None:
        check(self)


__all__ = ["AuthConfig"]
