"""CLI command `export`: a plan to JSON, the human-worker guide (HTML / Markdown) and MCAP."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dspstudio.cli.common import (
    app,
    console,
    err_console,
    fail_on_error,
    open_store,
    product_option,
    projects_option,
)


@app.command("export")
@fail_on_error
def export_cmd(
    product: product_option,
    run: Annotated[
        int | None, typer.Option("--run", help="Plan run id (default: the latest plan).")
    ] = None,
    json_file: Annotated[
        Path | None,
        typer.Option(
            "--json", help="Write the plan, the product and its parts as JSON.", dir_okay=False
        ),
    ] = None,
    guide: Annotated[
        Path | None,
        typer.Option(
            "--guide",
            help="Write the human-worker guide: FILE.html (one page, pictures embedded, prints "
            "on A4) or FILE.md (pictures in FILE_images/ beside it).",
            dir_okay=False,
        ),
    ] = None,
    mcap: Annotated[
        Path | None,
        typer.Option(
            "--mcap", help="Write the robot steps as ROS 2 messages (MCAP).", dir_okay=False
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option(help="Write the MCAP even when it fails verification (`dspstudio verify`)."),
    ] = False,
    projects: projects_option = None,
) -> None:
    """Export a plan: JSON, the human-worker guide, MCAP (any combination, at least one).

    The MCAP is verified before it is written; one that fails is refused unless --force."""
    from dspstudio.cli.common import progress_bar
    from dspstudio.pipeline import export as ops

    with open_store(product, projects) as store:
        with progress_bar("export") as progress:
            summary = ops.export_plan(
                store,
                run,
                json_path=json_file,
                guide_path=guide,
                mcap_path=mcap,
                progress=progress,
                force=force,
            )
    for warning in summary.warnings:
        err_console.print(f"[bold yellow]warning:[/] {warning}", highlight=False, soft_wrap=True)
    for path in summary.written:
        console.print(f"wrote {path}", highlight=False, soft_wrap=True)
    console.print(
        f"plan run {summary.run} of {summary.product}: {summary.steps} steps, "
        f"{summary.seconds:.1f} s",
        highlight=False,
    )
