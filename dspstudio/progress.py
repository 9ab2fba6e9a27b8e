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
    """The user stopped the operation; nothing was stored. A search stopped with `keep_best`
    (the operator's cancel, not the app closing) keeps the best plan so far as a run."""

    def __init__(self, message: str = "cancelled; the store is unchanged",
                 keep_best: bool = False) -> None:
        super().__init__(message)
        self.keep_best = keep_best


def null_progress(done: int, total: int, message: str = "") -> None:
    """A Progress that reports nowhere."""
