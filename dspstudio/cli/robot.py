"""CLI commands of the robot stage: `simulate` (robot motions, MF) and `tools` (show, override)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from dspstudio.cli.common import (
    app,
    console,
    echo_json,
    err_console,
    fail_on_error,
    json_option,
    open_store,
    product_option,
    projects_option,
    scheduler_option,
    workers_option,
)


@app.command()
@fail_on_error
def simulate(
    product: product_option,
    workers: workers_option = None,
    scheduler: scheduler_option = None,
    workcell: Annotated[
        Path | None,
        typer.Option(
            help="Workcell TOML file (default: the Panda cell shipped with dspstudio).",
            dir_okay=False,
        ),
    ] = None,  # fmt: skip
    seed: Annotated[
        int, typer.Option(help="Seed of contact sampling, IK seeds and planning.", min=0)
    ] = 0,
    allow_unreachable: Annotated[
        bool,
        typer.Option(help="Store the motions even when a robot part has none (it stays locked)."),
    ] = False,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """Simulate the robot: contacts, IK, RRT-Connect trajectories and motion feasibility (MF)."""
    from dspstudio.cli.common import progress_bar
    from dspstudio.pipeline import robot as ops

    settings = ops.settings_with(seed=seed)
    with open_store(product, projects) as store, progress_bar("simulate") as progress:
        summary = ops.simulate(
            store, workcell, settings, workers=workers, scheduler=scheduler, progress=progress,
            allow_unreachable=allow_unreachable,
        )  # fmt: skip
    if json:
        echo_json(
            {
                "product": summary.product,
                "motions": summary.motions,
                "seconds": summary.seconds,
                "unreachable": summary.unreachable,
                "median_plan_s": summary.median_plan_s,
                "parts": summary.per_part,
                "rack_tools": summary.rack_tools,
                "rack_seconds": summary.rack_s,
                "rack_reasons": summary.rack_reasons,
            }
        )
        return
    console.print(summary.describe(), highlight=False)


@app.command()
@fail_on_error
def tools(
    product: product_option,
    part: Annotated[
        str | None, typer.Argument(help="Part id or name whose tool to override.")
    ] = None,
    tool: Annotated[
        str | None,
        typer.Option("--tool", help="E1..E7 or human; an empty string clears the override."),
    ] = None,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """Show each part's end-effector and why, or override one part's tool (--tool E5)."""
    from dspstudio.pipeline import robot as ops

    with open_store(product, projects) as store:
        if part is not None:
            if tool is None:
                raise typer.BadParameter("give --tool E1..E7 (or human) to override a part's tool")
            row = ops.set_tool(store, part, tool)
            if ops.motion_tools_stale(store):
                err_console.print(
                    f"warning: the stored robot motions used the old tool; run `dspstudio "
                    f"simulate -p {product}` again",
                    highlight=False,
                )
            if json:
                echo_json(row)
            else:
                console.print(
                    f"{row['name']} (id {row['id']}): tool {row['tool']} ({row['reason']})",
                    highlight=False,
                )
            return
        rows = ops.tool_table(store)
    if json:
        echo_json(rows)
        return
    table = Table(title=f"{product}: end-effectors")
    for col in ("id", "part", "task", "tool", "why"):
        table.add_column(col)
    for r in rows:
        table.add_row(str(r["id"]), r["name"], r["task"], r["tool"], r["reason"])
    console.print(table)
