"""Byte transports for the hardware links: one interface over pyserial.

A transport is built (cheap, no I/O) and then opened; it is a context manager. It moves bytes
only; framing lives in :mod:`hopper_core.protocol`. Timeouts are deadlines on the injected
monotonic :class:`~hopper_core.timebase.Clock`, never on the wall clock.

Two adapter quirks are options rather than code forks:

* ``echo=True``: adapters that loop TX back onto RX (a single-wire bus seen through a plain
  UART); the echo of every write is read back and discarded (and checked: a mismatch means a
  bus collision and raises :class:`~hopper_core.errors.TransportError`).
* ``rts_direction=True``: a bare half-duplex UART whose line driver is switched by RTS; RTS is
  asserted for the write, the write is drained, and RTS is released for the answer.

Latency (docs/hardware-io.md): a USB-serial adapter holds what it receives until its latency
timer fires (16 ms by default on FTDI chips), which costs more than the whole wire time of a
transaction. On open, :class:`SerialTransport` asks for the kernel's low-latency mode
(``ASYNC_LOW_LATENCY`` through pyserial's ``set_low_latency_mode``) and writes the FTDI
``latency_timer`` in sysfs when it may; on a pty, a socket or ``loop://`` both are "not
applicable" (no error). :meth:`SerialTransport.describe_link` says what was done; the driver
measures the latency that remains.
"""

from __future__ import annotations

import contextlib
import os
import select
from dataclasses import dataclass
from typing import Any, Protocol, Self, runtime_checkable

import serial

from hopper_core.closing import Closing
from hopper_core.errors import DeviceTimeoutError, TransportError
from hopper_core.timebase import Clock

#: Bits a UART frame of one byte takes on the wire (start + 8 data + stop).
BITS_PER_BYTE = 10


def wire_time(n_bytes: int, baud: float) -> float:
    """Seconds ``n_bytes`` take on a UART line at ``baud`` bit/s."""
    return n_bytes * BITS_PER_BYTE / baud


#: Longest wait for a full output buffer to drain (pyserial's write_timeout for URL ports).
WRITE_TIMEOUT_S = 1.0
#: Where the kernel's usb-serial drivers (ftdi_sio) publish per-port attributes.
USB_SERIAL_SYSFS = "bus/usb-serial/devices"


@runtime_checkable
class Transport(Protocol):
    """What the drivers need from a byte link."""

    @property
    def is_open(self) -> bool: ...

    @property
    def baudrate(self) -> int: ...

    def open(self) -> None: ...

    def close(self) -> None: ...

    def write(self, data: bytes) -> None:
        """Send ``data`` completely (raises TransportError when the port is gone)."""
        ...

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        """Return 1..max_bytes bytes as soon as any arrive, or b"" after ``timeout_s``."""
        ...

    def discard_input(self) -> None:
        """Drop whatever was received and not read yet."""
        ...

    def describe_link(self) -> str:
        """What was done to the link's latency at open (for the log and diagnostics)."""
        ...


@dataclass(frozen=True, slots=True)
class LinkTuning:
    """What :class:`SerialTransport` could do about the adapter's latency at open."""

    low_latency: str = "not applicable"  # "set", "not applicable (...)" or "refused (...)"
    #: The FTDI latency timer after open, ms (None: the port has no such timer).
    latency_timer_ms: int | None = None
    latency_timer_note: str = "not applicable"

    def describe(self) -> str:
        timer = (
            f"{self.latency_timer_ms} ms ({self.latency_timer_note})"
            if self.latency_timer_ms is not None
            else self.latency_timer_note
        )
        return f"low-latency mode {self.low_latency}; FTDI latency timer {timer}"


class TransportBase(Closing):
    """Context-manager plumbing and :meth:`read_exact` for concrete transports."""

    def describe_link(self) -> str:
        return "no adapter (latency tuning not applicable)"

    def open(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.open()
        return self


def read_exact(transport: Transport, n: int, clock: Clock, timeout_s: float) -> bytes:
    """Read exactly ``n`` bytes before a deadline ``timeout_s`` from now on ``clock``."""
    deadline = clock.monotonic() + timeout_s
    buf = bytearray()
    while len(buf) < n:
        remaining = deadline - clock.monotonic()
        if remaining <= 0.0:
            raise DeviceTimeoutError(
                f"read {len(buf)} of {n} bytes within {timeout_s * 1e3:.1f} ms"
            )
        buf += transport.read(n - len(buf), remaining)
    return bytes(buf)


class SerialTransport(TransportBase):
    """A pyserial port opened by path or URL (``/dev/ttyUSB0``, ``/dev/pts/3``, ``socket://h:p``).

    ``clock`` times the deadlines of :meth:`read`; pyserial's own timeout only bounds each
    blocking call inside it.
    """

    def __init__(
        self,
        url: str,
        baudrate: int,
        clock: Clock,
        *,
        echo: bool = False,
        rts_direction: bool = False,
        rts_tx_level: bool = True,
        echo_timeout_s: float = 0.05,
        spin_s: float = 0.0,
        low_latency: bool = True,
        latency_timer_ms: int = 1,
        sysfs_root: str = "/sys",
    ) -> None:
        if not url:
            raise TransportError("empty serial port path/URL")
        if baudrate <= 0:
            raise TransportError(f"baud rate must be positive, got {baudrate}")
        self.url = url
        self._baudrate = int(baudrate)
        self._clock = clock
        self.echo = echo
        self.rts_direction = rts_direction
        self.rts_tx_level = rts_tx_level
        self.echo_timeout_s = echo_timeout_s
        #: POSIX ports: poll without sleeping this long at the start of each read (0 = never).
        #: A select() wake-up through a pty costs tens of microseconds, as much as the wire
        #: time of a short packet at 1 Mbps; spinning trades CPU for that latency, bounded.
        self.spin_s = max(0.0, float(spin_s))
        #: Ask for low latency at open (ASYNC_LOW_LATENCY, FTDI latency timer).
        self.low_latency = low_latency
        if not 1 <= latency_timer_ms <= 255:
            raise TransportError(f"FTDI latency timer is 1..255 ms, got {latency_timer_ms}")
        self.latency_timer_ms = int(latency_timer_ms)
        self.sysfs_root = sysfs_root
        self.tuning = LinkTuning()
        self._port: Any = None
        self._fd: int | None = None
        self.bytes_written = 0
        self.bytes_read = 0

    @property
    def is_open(self) -> bool:
        return self._port is not None and bool(self._port.is_open)

    @property
    def baudrate(self) -> int:
        return self._baudrate

    def open(self) -> None:
        if self.is_open:
            return
        try:
            port = serial.serial_for_url(
                self.url,
                baudrate=self._baudrate,
                timeout=0.0,
                write_timeout=WRITE_TIMEOUT_S,
                do_not_open=True,
            )
            if self.rts_direction:
                port.rts = not self.rts_tx_level
            port.open()
            port.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as e:
            raise TransportError(f"cannot open {self.url!r}: {e}") from e
        self._port = port
        self._fd = _posix_fd(port)
        if self.low_latency:
            self.tuning = LinkTuning(
                _set_low_latency(port),
                *_set_latency_timer(self.url, self.sysfs_root, self.latency_timer_ms),
            )
        else:
            self.tuning = LinkTuning("not requested", None, "not requested")

    def describe_link(self) -> str:
        return self.tuning.describe()

    def close(self) -> None:
        self._fd = None
        port, self._port = self._port, None
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()

    def _require(self) -> Any:
        if not self.is_open:
            raise TransportError(f"{self.url!r} is not open")
        return self._port

    def write(self, data: bytes) -> None:
        port = self._require()
        fd = self._fd
        if fd is not None and not self.rts_direction:
            self._write_fd(fd, data)
        else:
            self._write_port(port, data)
        self.bytes_written += len(data)
        if self.echo:
            try:
                got = read_exact(self, len(data), self._clock, self.echo_timeout_s)
            except DeviceTimeoutError as e:
                raise TransportError(f"adapter echo missing on {self.url!r}: {e}") from e
            if got != data:
                raise TransportError(f"adapter echo differs (bus collision?) on {self.url!r}")

    def _write_fd(self, fd: int, data: bytes) -> None:
        """POSIX port: os.write straight away (one syscall for a whole packet, no pyserial)."""
        view = memoryview(data)
        deadline = -1.0
        try:
            while view:
                try:
                    n = os.write(fd, view)
                except BlockingIOError:
                    n = 0
                view = view[n:]
                if view:  # the output buffer is full: wait until it drains, bounded
                    now = self._clock.monotonic()
                    if deadline < 0.0:
                        deadline = now + WRITE_TIMEOUT_S
                    if now >= deadline:
                        raise TransportError(f"write to {self.url!r} timed out")
                    select.select([], [fd], [], deadline - now)
        except TransportError:
            self.close()
            raise
        except (OSError, ValueError) as e:
            self.close()
            raise TransportError(f"write to {self.url!r} failed: {e}") from e

    def _write_port(self, port: Any, data: bytes) -> None:
        try:
            if self.rts_direction:
                port.rts = self.rts_tx_level
            port.write(data)
            if self.rts_direction:
                port.flush()  # drain before releasing the line driver
                port.rts = not self.rts_tx_level
        except (serial.SerialException, OSError) as e:
            self.close()
            raise TransportError(f"write to {self.url!r} failed: {e}") from e

    def fileno(self) -> int | None:
        """The descriptor :meth:`read` reads with ``os.read`` (a POSIX port), for a caller to
        wait on with ``select``; None when closed or read through pyserial."""
        return self._fd if self.is_open else None

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        port = self._require()
        fd = self._fd
        try:
            if fd is not None:
                # POSIX port: select + os.read, no per-call termios reconfiguration
                if self.spin_s > 0.0:
                    data = self._spin_read(fd, max_bytes, min(self.spin_s, timeout_s))
                    if data is not None:
                        return data
                    timeout_s -= self.spin_s
                ready, _, _ = select.select([fd], [], [], max(0.0, timeout_s))
                if not ready:
                    return b""
                data = os.read(fd, max_bytes)
                if not data:
                    raise TransportError(f"{self.url!r}: device disconnected (EOF)")
                self.bytes_read += len(data)
                return data
            deadline = self._clock.monotonic() + max(0.0, timeout_s)
            waiting = port.in_waiting
            if not waiting:
                remaining = deadline - self._clock.monotonic()
                if remaining <= 0.0:
                    return b""
                port.timeout = remaining
                first = bytes(port.read(1))
                port.timeout = 0.0
                if not first:
                    return b""  # pyserial waited out the remaining time
                more = port.in_waiting if max_bytes > 1 else 0
                rest = bytes(port.read(min(more, max_bytes - 1))) if more else b""
                self.bytes_read += 1 + len(rest)
                return first + rest
            data = bytes(port.read(min(waiting, max_bytes)))
            self.bytes_read += len(data)
            return data
        except TransportError:
            self.close()
            raise
        except (serial.SerialException, OSError, TypeError, ValueError) as e:
            # TypeError/ValueError: pyserial/select on a vanished pty
            self.close()
            raise TransportError(f"read from {self.url!r} failed: {e}") from e

    def _spin_read(self, fd: int, max_bytes: int, spin_s: float) -> bytes | None:
        """Non-blocking reads until data arrives or ``spin_s`` passes (None: nothing yet)."""
        end = self._clock.monotonic() + spin_s
        while True:
            try:
                data = os.read(fd, max_bytes)
            except BlockingIOError:
                data = b""
            # b"" is "nothing yet" here: a raw tty with VMIN=0 reads 0 bytes when empty (a
            # hang-up shows as EIO, raised as OSError to the caller).
            if data:
                self.bytes_read += len(data)
                return data
            if self._clock.monotonic() >= end:
                return None

    def discard_input(self) -> None:
        port = self._require()
        try:
            port.reset_input_buffer()
        except (serial.SerialException, OSError) as e:
            self.close()
            raise TransportError(f"flush of {self.url!r} failed: {e}") from e


def open_transport(url: str, baudrate: int, clock: Clock, **options: Any) -> SerialTransport:
    """Build (not open) a :class:`SerialTransport`; for configuration-driven callers."""
    return SerialTransport(url, baudrate, clock, **options)


def _set_low_latency(port: Any) -> str:
    """ASYNC_LOW_LATENCY on a Linux serial device; "not applicable" on ptys, sockets, loop://."""
    setter = getattr(port, "set_low_latency_mode", None)
    if setter is None:  # URL handlers (socket://, loop://) and non-Linux ports
        return f"not applicable ({type(port).__name__})"
    try:
        setter(True)
    except (ValueError, OSError, serial.SerialException) as e:
        # pyserial wraps the ioctl's failure in a ValueError; a pty answers ENOTTY/EINVAL
        text = str(e)
        if any(k in text for k in ("Inappropriate ioctl", "Invalid argument", "Errno 25")):
            return "not applicable (not a UART: pty?)"
        return f"refused ({text})"
    return "set"


def _set_latency_timer(url: str, sysfs_root: str, want_ms: int) -> tuple[int | None, str]:
    """Write the FTDI ``latency_timer`` (sysfs) when it exists and is writable; read it back.

    Returns (timer in ms or None, note). Usually root-only: the udev rule in
    ``hopper_bringup/udev`` sets it at plug-in, so not writable here is normal.
    """
    if not url.startswith("/"):
        return None, "not applicable (not a device path)"
    name = os.path.basename(os.path.realpath(url))
    path = os.path.join(sysfs_root, USB_SERIAL_SYSFS, name, "latency_timer")
    try:
        with open(path) as f:
            current = int(f.read().strip())
    except FileNotFoundError:
        return None, f"not applicable ({name} is not a usb-serial port)"
    except (OSError, ValueError) as e:
        return None, f"unreadable ({e})"
    if current == want_ms:
        return current, "already set"
    try:
        with open(path, "w") as f:
            f.write(f"{want_ms}\n")
        with open(path) as f:
            now = int(f.read().strip())
    except (OSError, ValueError) as e:
        return current, f"not writable here ({type(e).__name__}); see the udev rule"
    return now, f"set from {current} ms"


def _posix_fd(port: Any) -> int | None:
    """The file descriptor of a POSIX serial port (device, pty), None for URL handlers."""
    if not isinstance(port, serial.Serial) or os.name != "posix":
        return None
    try:
        fd = port.fileno()
    except (AttributeError, serial.SerialException, OSError):
        return None
    return fd if isinstance(fd, int) else None
