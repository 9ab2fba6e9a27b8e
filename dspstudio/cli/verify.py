"""CLI command `verify`: an exported MCAP read back and every trajectory re-checked densely."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dspstudio.cli.common import app, console, fail_on_error, projects_option


@app.command()
@fail_on_error
def verify(
    mcap: Annotated[
        Path,
        typer.Option("--mcap", help="The exported MCAP file to verify.", dir_okay=False),
    ],
    workcell: Annotated[
        Path | None,
        typer.Option(
            help="Workcell TOML file (default: the one the motions were made in, as the file "
            "records it).",
            dir_okay=False,
        ),
    ] = None,
    product: Annotated[
        str | None,
        typer.Option(
            "--product", "-p", help="Product to take the parts from (default: the file's)."
        ),
    ] = None,
    pictures: Annotated[
        Path | None,
        typer.Option(help="Also draw the file's scene (robot, tool, parts) at three moments of "
                     "the plan into this folder as PNG, from the MCAP alone.", file_okay=False),
    ] = None,
    projects: projects_option = None,
) -> None:
    """Re-check every trajectory of an exported MCAP: collisions (self, carried part, remaining
    parts, workcell), joint limits and that /joint_states follows them; one line per
    violation, exit 1 when there is any."""
    from dspstudio.pipeline.verify import verify_file

    result = verify_file(mcap, projects, product, workcell)
    for line in result.lines():
        console.print(line, highlight=False, soft_wrap=True, markup=False)
    if pictures is not None:
        from dspstudio.core.export.replay import write_pictures

        for path in write_pictures(mcap, pictures):
            console.print(f"wrote {path}", highlight=False, soft_wrap=True, markup=False)
    if not result.clear:
        raise typer.Exit(1)
