"""The dspstudio command line: one typer app, one command per operation."""

from __future__ import annotations

import signal
import sys

_INTERRUPTED = "interrupted; the store is unchanged\n"

try:
    from dspstudio.cli import (  # noqa: F401
        analysis,
        demo,
        export,
        joints,
        manage,
        overrides,
        planning,
        products,
        report,
        robot,
        suggest,
        tui,
        verify,
    )
    from dspstudio.cli.common import app
except KeyboardInterrupt:  # Ctrl-C while the command line loads: nothing has started
    sys.stderr.write(_INTERRUPTED)
    raise SystemExit(130) from None

__all__ = ["app", "main"]


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:  # before the command started (typer builds its commands first)
        sys.stderr.write(_INTERRUPTED)
        raise SystemExit(130) from None
    except SystemExit as exc:
        # typer ends a Ctrl-C while it parses the arguments (it loads pydantic for that, before
        # the command starts) in a silent exit 130 (Exit(130) from the KeyboardInterrupt): say
        # it as every other Ctrl-C is said (the command's own end in 130 has no such cause)
        if exc.code == 130 and isinstance(getattr(exc.__context__, "__cause__", None),
                                          KeyboardInterrupt):
            sys.stderr.write(_INTERRUPTED)
        raise
    finally:
        # the command is over: a late Ctrl-C has nothing left to stop and must not trip the
        # interpreter's exit
        signal.signal(signal.SIGINT, signal.SIG_IGN)
