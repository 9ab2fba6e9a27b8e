"""The dspstudio command line: one typer app, one command per operation."""

from __future__ import annotations

from dspstudio.cli import analysis, planning, products, robot  # noqa: F401  (register commands)
from dspstudio.cli import demo as _demo  # noqa: F401
from dspstudio.cli.common import app

__all__ = ["app", "main"]


def main() -> None:
    app()
