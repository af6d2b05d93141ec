"""Serve a wire-level device on a pseudo-terminal, in real time.

The host opens the slave side (the printed path, or a stable symlink to it, as udev's
``/dev/serial/by-id`` would give) like any serial port; the server owns the master side,
feeds what the host writes into the device and writes the device's answers when their wire
time has come. :meth:`PtyServer.disconnect` and :meth:`PtyServer.reconnect` emulate unplugging
the adapter and plugging it back (a new pty behind the same symlink).

This is a real-time edge: it takes a clock with ``sleep`` (``hopper_core.cli.realtime``).
"""

from __future__ import annotations

import contextlib
import heapq
import os
import select
import threading
import tty
from collections.abc import Iterator
from typing import Protocol

#: Below this many seconds to the next answer the server spins instead of sleeping.
SPIN_S = 0.0015


class RealtimeClock(Protocol):
    def monotonic(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class WireDevice(Protocol):
    """A device as the pty server sees it (times in seconds on the server's clock)."""

    def receive(self, data: bytes, t: float) -> list[tuple[float, bytes]]: ...

    def poll(self, t: float) -> list[tuple[float, bytes]]:
        """Spontaneous output due by ``t`` (periodic reports); advances internal time."""
        ...

    def next_wakeup(self, t: float) -> float:
        """When the device next wants :meth:`poll` (inf when never)."""
        ...


class PtyServer:
    """Owns a pty pair and runs ``device`` behind it, in a thread or in the foreground."""

    def __init__(self, device: WireDevice, clock: RealtimeClock, link: str | None = None) -> None:
        self.device = device
        self.clock = clock
        self.link = link
        self.lock = threading.RLock()  # hold it to touch the device from another thread
        self._master = -1
        self._slave = -1
        self._slave_path = ""
        self._pending: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = os.pipe()
        self.connected = False
        self._create()

    # ----- pty lifecycle ------------------------------------------------------------------
    def _create(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._slave_path = os.ttyname(slave)
        if self.link:
            tmp = f"{self.link}.tmp{os.getpid()}"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self._slave_path, tmp)
            os.replace(tmp, self.link)
        self.connected = True

    @property
    def path(self) -> str:
        """What a host opens: the stable symlink if any, else the pty slave."""
        return self.link or self._slave_path

    @property
    def slave_path(self) -> str:
        return self._slave_path

    def disconnect(self) -> None:
        """Unplug: the pty vanishes (host I/O fails), the symlink goes away."""
        with self.lock:
            if not self.connected:
                return
            self.connected = False
            if self.link:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.link)
            for fd in (self._master, self._slave):
                with contextlib.suppress(OSError):
                    os.close(fd)
            self._master = self._slave = -1
            self._pending.clear()
        self._wake()

    def reconnect(self) -> None:
        """Plug back in: a fresh pty behind the same symlink."""
        with self.lock:
            if self.connected:
                return
            self._create()
        self._wake()

    # ----- serving --------------------------------------------------------------------------
    def start(self) -> PtyServer:
        self._thread = threading.Thread(target=self.serve_forever, name="pty-server", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        self.disconnect()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._wake_r = self._wake_w = -1

    def __enter__(self) -> PtyServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def locked(self) -> Iterator[WireDevice]:
        with self.lock:
            yield self.device

    def _wake(self) -> None:
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    def serve_forever(self) -> None:
        while not self._stop.is_set():
            self.serve_once()

    def serve_once(self, max_wait: float = 0.05) -> None:
        now = self.clock.monotonic()
        with self.lock:
            due = min(self.device.next_wakeup(now), self._pending[0][0] if self._pending else 1e30)
            master = self._master
        wait = min(max(due - now, 0.0), max_wait)
        if wait > SPIN_S:
            fds = [self._wake_r] + ([master] if master >= 0 else [])
            ready, _, _ = select.select(fds, [], [], wait - SPIN_S / 2)
            if self._wake_r in ready:
                with contextlib.suppress(OSError):
                    os.read(self._wake_r, 64)
        elif master >= 0:
            select.select([master], [], [], 0.0)
        self._read_host()
        self._flush_due()

    def _read_host(self) -> None:
        with self.lock:
            if self._master < 0:
                return
            try:
                data = os.read(self._master, 4096)
            except BlockingIOError:
                data = b""
            except OSError:
                data = b""  # no slave open right now (EIO): nothing to read
            now = self.clock.monotonic()
            answers = self.device.receive(data, now) if data else []
            answers += self.device.poll(now)
            for t, chunk in answers:
                self._seq += 1
                heapq.heappush(self._pending, (t, self._seq, chunk))

    def _flush_due(self) -> None:
        while True:
            with self.lock:
                if not self._pending:
                    return
                t = self._pending[0][0]
            now = self.clock.monotonic()
            if t - now > SPIN_S:
                return
            while self.clock.monotonic() < t:
                pass  # sub-millisecond wait: sleep() would overshoot by more than the wire time
            with self.lock:
                if not self._pending:
                    return
                _, _, chunk = heapq.heappop(self._pending)
                if self._master >= 0 and chunk:
                    with contextlib.suppress(OSError):
                        os.write(self._master, chunk)
