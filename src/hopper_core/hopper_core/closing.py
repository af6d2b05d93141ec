"""A ``with`` block that closes what it opened: the one ``__exit__`` of the stack's resources."""

from __future__ import annotations

from types import TracebackType
from typing import Self


class Closing:
    """``with x:`` gives ``x`` and calls ``x.close()`` at the end, whatever happened. A class
    that must open first overrides :meth:`__enter__`."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
