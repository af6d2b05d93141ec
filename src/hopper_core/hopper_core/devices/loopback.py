"""An in-process transport wired straight to an emulated device, on a manual clock.

Deterministic and fast: a read waits by advancing the :class:`ManualClock` to the moment the
device's answer is fully on the wire (or to the timeout), so driver tests run the exact wire
timing of the emulator without sleeping.
"""

from __future__ import annotations

import heapq

from hopper_core.devices.pty_server import WireDevice
from hopper_core.errors import TransportError
from hopper_core.timebase import ManualClock
from hopper_core.transport import TransportBase


class EmulatorTransport(TransportBase):
    """:class:`~hopper_core.transport.Transport` over a :class:`WireDevice`, no OS involved."""

    def __init__(self, device: WireDevice, clock: ManualClock, baudrate: int = 1_000_000) -> None:
        self.device = device
        self.clock = clock
        self._baudrate = baudrate
        self._open = False
        self._pending: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._rx = bytearray()
        #: Set True to make every operation fail as on an unplugged adapter.
        self.unplugged = False
        self.opens = 0

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def baudrate(self) -> int:
        return self._baudrate

    def open(self) -> None:
        if self.unplugged:
            raise TransportError("emulated adapter unplugged")
        self._open = True
        self.opens += 1
        self._pending.clear()
        self._rx.clear()

    def close(self) -> None:
        self._open = False

    def _check(self) -> None:
        if self.unplugged:
            self._open = False
            raise TransportError("emulated adapter unplugged")
        if not self._open:
            raise TransportError("emulated transport not open")

    def _collect(self, until: float) -> None:
        for t, chunk in self.device.poll(until):
            self._push(t, chunk)
        while self._pending and self._pending[0][0] <= until:
            self._rx += heapq.heappop(self._pending)[2]

    def _push(self, t: float, chunk: bytes) -> None:
        self._seq += 1
        heapq.heappush(self._pending, (t, self._seq, chunk))

    def write(self, data: bytes) -> None:
        self._check()
        for t, chunk in self.device.receive(bytes(data), self.clock.monotonic()):
            self._push(t, chunk)

    def read(self, max_bytes: int, timeout_s: float) -> bytes:
        self._check()
        now = self.clock.monotonic()
        self._collect(now)
        if not self._rx:
            deadline = now + max(0.0, timeout_s)
            nxt = self._pending[0][0] if self._pending else None
            wake = min(self.device.next_wakeup(now), deadline)
            if nxt is not None:
                wake = min(wake, nxt)
            self.clock.advance(max(0.0, wake - now))
            self._collect(self.clock.monotonic())
        out = bytes(self._rx[:max_bytes])
        del self._rx[:max_bytes]
        return out

    def discard_input(self) -> None:
        self._check()
        self._collect(self.clock.monotonic())
        self._rx.clear()
