"""`dspstudio tui`: the operator's terminal UI."""

from __future__ import annotations

from typing import Annotated

import typer

from dspstudio.cli.common import app, fail_on_error, projects_option


@app.command()
@fail_on_error
def tui(
    product: Annotated[
        str | None,
        typer.Option("--product", "-p", help="Open this product (name or .dsp path) at launch."),
    ] = None,
    projects: projects_option = None,
) -> None:
    """Open the terminal UI: products, parts and labels, runs, review (keyboard only)."""
    from dspstudio.tui.app import run_app

    code = run_app(product=product, projects_dir=projects)
    if code:
        raise typer.Exit(code)
