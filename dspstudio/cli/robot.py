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
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """Simulate the robot: contacts, IK, RRT-Connect trajectories and motion feasibility (MF).

    A part the robot cannot take out does not stop it: the plan makes it a human step, and
    `dspstudio tools -p NAME` says what the robot lacked."""
    from dspstudio.cli.common import progress_bar
    from dspstudio.pipeline import robot as ops

    settings = ops.settings_with(seed=seed)
    with open_store(product, projects) as store, progress_bar("simulate") as progress:
        summary = ops.simulate(
            store, workcell, settings, workers=workers, scheduler=scheduler, progress=progress,
        )  # fmt: skip
    if json:
        echo_json(
            {
                "product": summary.product,
                "motions": summary.motions,
                "seconds": summary.seconds,
                "unreachable": summary.unreachable,
                "robot_parts": summary.robot_parts,
                "by_tool": {t: {"with_motion": a, "parts": b}
                            for t, (a, b) in summary.by_tool().items()},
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
        typer.Option("--tool", help="E1..E7 (the robot with that tool), robot (the robot, tool "
                     "by the rules; both keep it from the human fallback) or human; an empty "
                     "string clears the override."),
    ] = None,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """Show each part's end-effector and why, with what the last simulation found for it
    (contacts sampled, free of the part itself, reachable in some slot, motions, why none), or
    override one part's tool (--tool E5)."""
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
    table = Table(title=f"{product}: end-effectors",
                  caption="contacts: sampled / free of the part itself / reachable in a slot / "
                  "motions (after `dspstudio simulate`)")
    for col in ("id", "part", "task", "tool", "why", "contacts", "robot lacks"):
        table.add_column(col)
    for r in rows:
        d = r["simulated"]
        counts = ("-" if d is None or r["tool"] == "human" else "root (stays)" if d["root"] else
                  f"{d['contacts']}/{d['kept']}/{d['reachable']}/{d['motions']}")  # fmt: skip
        lacks = d["reason"] if d is not None and not d["motions"] and not d["root"] else ""
        table.add_row(str(r["id"]), r["name"], r["task"], r["tool"], r["reason"], counts, lacks)
    console.print(table)
