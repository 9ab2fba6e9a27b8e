"""CLI commands for products and parts: import, products, parts, label."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich import box
from rich.markup import escape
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
)
from dspstudio.core.tasks import TASKS
from dspstudio.errors import DspError


@app.command("import")
@fail_on_error
def import_(
    file: Annotated[
        Path, typer.Argument(help="STEP, GLB/GLTF, OBJ/STL file, or a folder of OBJ/STL files.")
    ],
    name: Annotated[str | None, typer.Option(help="Product name (default: file name).")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing product of that name.")] = False,
    units: Annotated[
        str | None, typer.Option(help="Units of OBJ/STL coordinates: m, mm, cm, in (default mm).")
    ] = None,
    patterns: Annotated[
        list[Path] | None,
        typer.Option(help="Your label pattern file (TOML, as dspstudio/core/data/hardware.toml), "
                          "read before the built-in one; repeat for several."),
    ] = None,
    projects: projects_option = None,
) -> None:
    """Import a product's assembly into its store (projects/<name>.dsp)."""
    from dspstudio.pipeline import product as ops

    summary = ops.import_file(file, name=name, projects_dir=projects, force=force, units=units,
                              patterns=patterns or ())
    console.print(summary.describe(), highlight=False, soft_wrap=True)
    for warning in summary.warnings:
        err_console.print(f"[yellow]warning:[/] {escape(warning)}", highlight=False,
                          soft_wrap=True)


@app.command()
@fail_on_error
def products(projects: projects_option = None, json: json_option = False) -> None:
    """List the stored products."""
    from dspstudio.store import Store, default_projects_dir, list_products

    directory = projects or default_projects_dir()
    rows = []
    for name in list_products(directory):
        try:
            with Store.open(name, directory) as store:
                rows.append(store.info())
        except DspError as exc:
            rows.append({"name": name, "path": str(directory / f"{name}.dsp"), "error": str(exc)})
    if json:
        echo_json(rows)
        return
    if not rows:
        console.print(f"no products in {directory}; import one with `dspstudio import FILE`")
        return
    table = Table("name", "parts", "results", "runs", "source", title=f"products in {directory}")
    for r in rows:
        if "error" in r:
            table.add_row(r["name"], "-", "-", "-", f"[red]{r['error']}[/]")
        else:
            table.add_row(r["name"], str(r["parts"]), ", ".join(r["results"]) or "-",
                          str(r["runs"]), r["source"])
    console.print(table)


def part_json(row: dict) -> dict:
    return {k: row[k] for k in ("id", "name", "task", "value", "base", "ignore", "flexible",
                                "permanent", "label_source", "volume", "com", "bbox")} | {
        "tool": row["tool"]}


FLAG_NAMES = ("value", "base", "ignore", "flexible", "permanent")


def source_summary(sources: dict) -> str:
    """One word for a part's label sources: operator if any edit, else the task's source."""
    if "operator" in sources.values():
        return "operator"
    return sources.get("task", "default")


def task_reason(sources: dict) -> str:
    """The rule or pattern that gave the task, when it was inferred ("" otherwise)."""
    if sources.get("task") != "inferred":
        return ""
    return sources.get("reasons", {}).get("task", "")


@app.command()
@fail_on_error
def parts(product: product_option, projects: projects_option = None,
          json: json_option = False) -> None:
    """List a product's parts with their labels and mass properties."""
    with open_store(product, projects) as store:
        rows = store.part_table()
    if json:
        echo_json([part_json(r) for r in rows])
        return
    table = Table(title=f"{product}: {len(rows)} parts", box=box.SIMPLE_HEAD, pad_edge=False)
    for column in ("id", "name", "task", "flags", "source", "cm³", "com mm"):
        table.add_column(column, no_wrap=True, min_width={"name": 12, "task": 9}.get(column))
    # the reason is the first column to give way on a narrow terminal (`--json` has it whole)
    table.add_column("why", no_wrap=True, overflow="ellipsis",
                     max_width=max(12, min(48, console.width - 78)))
    for r in rows:
        flags = ",".join(f for f in FLAG_NAMES if r.get(f))
        com = " ".join(f"{c * 1000:.0f}" for c in r["com"])
        table.add_row(str(r["id"]), r["name"], r["task"], flags, source_summary(r["label_source"]),
                      f"{r['volume'] * 1e6:.2f}", com, task_reason(r["label_source"]))
    console.print(table)


@app.command()
@fail_on_error
def label(
    product: product_option,
    part: Annotated[list[str], typer.Argument(help="Part ids or names; globs like 'bolt*'.")],
    task: Annotated[
        str | None, typer.Option(help=f"Task label: {', '.join(TASKS)}.")
    ] = None,
    value: Annotated[bool | None, typer.Option("--value/--no-value", help="Priority.")] = None,
    base: Annotated[
        bool | None, typer.Option("--base/--no-base", help="Root part, removed last.")
    ] = None,
    ignore: Annotated[
        bool | None, typer.Option("--ignore/--no-ignore", help="Leave out of the plan.")
    ] = None,
    flexible: Annotated[
        bool | None, typer.Option("--flexible/--no-flexible", help="Deformable part.")
    ] = None,
    permanent: Annotated[
        bool | None,
        typer.Option("--permanent/--no-permanent",
                     help="Set in its host for good (rivet, insert, glued magnet): left in it."),
    ] = None,
    robot: Annotated[
        bool | None,
        typer.Option("--robot/--no-robot",
                     help="The robot must take it out (tool by the rules): no human fallback "
                     "for it (its tool override `robot`; --no-robot clears the override)."),
    ] = None,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Change part labels (saved as operator edits, which win over names and inference)."""
    from dspstudio.pipeline import product as ops

    tool = None if robot is None else ("robot" if robot else "")
    with open_store(product, projects) as store:
        rows = ops.label_parts(store, part, task=task, value=value, base=base, ignore=ignore,
                               flexible=flexible, permanent=permanent, tool=tool)
    if json:
        echo_json([part_json(r) for r in rows])
        return
    for r in rows:
        flags = [f for f in FLAG_NAMES if r.get(f)]
        flags += [f"tool {r['tool']}"] if r.get("tool") else []
        console.print(f"{r['id']} {r['name']}: task {r['task']}"
                      + (f", {', '.join(flags)}" if flags else ""), highlight=False)
