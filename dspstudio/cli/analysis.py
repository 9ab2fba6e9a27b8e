"""CLI commands of the analysis stage: `analyze` (relation matrices) and `matrices` (show them)."""

from __future__ import annotations

from dataclasses import replace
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
def analyze(
    product: product_option,
    clearance: Annotated[
        str,
        typer.Option(help="Clearance delta of the CF moves: 0.1mm, 100um, or metres."),
    ] = "0.1mm",
    workers: workers_option = None,
    scheduler: scheduler_option = None,
    full: Annotated[
        bool,
        typer.Option("--full", help="Compute every pair and every body's geometry again (no "
                     "reuse of the last run; the kept geometry is written anew)."),
    ] = False,
    projects: projects_option = None,
) -> None:
    """Compute the relation matrices (IF, CF, CS, CT) and store them with the product."""
    from dspstudio.cli.common import progress_bar
    from dspstudio.core.relations import RelationSettings
    from dspstudio.pipeline import analysis as ops

    settings = replace(RelationSettings(), clearance=ops.parse_length(clearance))
    with open_store(product, projects) as store, progress_bar("analyze") as progress:
        summary = ops.analyze(
            store, settings, workers=workers, scheduler=scheduler, progress=progress, full=full
        )
    console.print(summary.describe(), highlight=False)


@app.command()
@fail_on_error
def matrices(
    product: product_option,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """Show the stored relation matrices (indexed j, i, k: part k moving relative to part i)."""
    from dspstudio.pipeline import analysis as ops

    with open_store(product, projects) as store:
        data, stale = ops.matrices_json(store)
    if stale:
        err_console.print(
            f"warning: the relation matrices of {product} are stale (geometry or labels changed); "
            f"run `dspstudio analyze -p {product}`",
            highlight=False,
        )
    if json:
        echo_json(data)
        return
    names, ct, cs = data["names"], data["ct"], data["cs"]
    table = Table(title=f"{product}: parts in contact (CS = constraint degree)")
    for col in ("part", "in contact with (CS)", "free directions"):
        table.add_column(col)
    n = len(names)
    for k in range(n):
        touching = ", ".join(f"{names[i]} ({cs[i][k]})" for i in range(n) if ct[i][k])
        free = " ".join(
            d
            for j, d in enumerate(data["directions"])
            if all(data["if"][j][i][k] for i in range(n))
        )
        table.add_row(names[k], touching or "-", free or "-")
    console.print(table)
    pairs = sum(ct[i][k] for i in range(n) for k in range(i + 1, n))
    console.print(f"{n} parts, {pairs} pairs in contact", highlight=False)


@app.command("diff")
@fail_on_error
def diff_cmd(
    product: product_option, projects: projects_option = None, json: json_option = False
) -> None:
    """Parts added, removed and changed since the last analysis, and what it means for the plan."""
    from dspstudio.pipeline.revision import diff

    with open_store(product, projects) as store:
        result = diff(store)
    if json:
        echo_json(result)
        return
    for line in result["lines"]:
        console.print(line, highlight=False, soft_wrap=True)
