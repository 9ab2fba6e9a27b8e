"""The dspstudio command line: one typer app, one command per operation."""

from __future__ import annotations

from dspstudio.cli import (  # noqa: F401
    analysis,
    demo,
    export,
    overrides,
    planning,
    products,
    robot,
    tui,
)
from dspstudio.cli.common import app

__all__ = ["app", "main"]


def main() -> None:
    app()
