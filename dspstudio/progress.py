"""Progress reporting and cancellation for long operations.

A long operation takes `progress: Progress` and calls `progress(done, total, message)` now and
then. A caller cancels by raising `Cancelled` from inside its callback; the operation lets it
propagate and its store transaction rolls back, so the store is left as it was.
"""

from __future__ import annotations

from collections.abc import Callable

from dspstudio.errors import DspError

Progress = Callable[[int, int, str], None]


class Cancelled(DspError):
    """The user stopped the operation; nothing was stored."""

    def __init__(self, message: str = "cancelled; the store is unchanged") -> None:
        super().__init__(message)


def null_progress(done: int, total: int, message: str = "") -> None:
    """A Progress that reports nowhere."""
