"""The dspstudio command line: one typer app, one command per operation."""

from __future__ import annotations

from dspstudio.cli import analysis, demo, export, planning, products, robot, tui  # noqa: F401
from dspstudio.cli.common import app

__all__ = ["app", "main"]


def main() -> None:
    app()
