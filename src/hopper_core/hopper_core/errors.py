"""The one exception hierarchy of the hopper stack.

Every error the core raises derives from :class:`HopperError` and from the builtin it is a kind
of, so callers can catch either. Nodes catch at the callback boundary and turn the error into a
state, an error code or a diagnostic; they never let it kill the process.
"""

from __future__ import annotations


class HopperError(Exception):
    """Base of every error raised by hopper_core."""


class ConfigError(HopperError, ValueError):
    """A parameter file or parameter value is missing, mistyped or out of range."""


class CommandError(HopperError, ValueError):
    """A command was refused (unknown target, out of range, NaN, wrong state)."""


class ProtocolError(HopperError, ValueError):
    """Bytes on a wire do not form a valid packet or answer."""


class ChecksumError(ProtocolError):
    """A packet arrived whole but its checksum or CRC does not match."""


class TransportError(HopperError, OSError):
    """The byte transport (serial port, pty, socket) failed or is closed."""


class DeviceTimeoutError(HopperError, TimeoutError):
    """A device did not answer within its deadline."""


class DeviceError(HopperError, RuntimeError):
    """A device answered and reported an error of its own (status error bits, NACK)."""


class StateMachineError(HopperError, RuntimeError):
    """An event is not allowed in the current state (strict state machine)."""


class DynamicsError(HopperError, ArithmeticError):
    """The dynamics could not be solved (singular system, failed projection)."""


class DivergenceError(DynamicsError):
    """The integration diverged: non-finite state or constraint residual out of bounds."""
