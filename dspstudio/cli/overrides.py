"""CLI commands for what blocks a part and the operator's overrides of the matrices."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from dspstudio.cli.common import (
    app,
    console,
    echo_json,
    fail_on_error,
    json_option,
    open_store,
    product_option,
    projects_option,
)
from dspstudio.errors import DspError


@app.command()
@fail_on_error
def override(
    part: Annotated[str, typer.Argument(help="The moving part: id or name.")],
    product: product_option,
    other: Annotated[
        str | None, typer.Option("--from", help="The part it moves relative to: id or name.")
    ] = None,
    direction: Annotated[
        str | None, typer.Option("--dir", help="Direction: +x, -x, +y, -y, +z or -z.")
    ] = None,
    free: Annotated[
        bool | None,
        typer.Option("--free/--blocked", help="The part can (or cannot) leave along --dir."),
    ] = None,
    reason: Annotated[str, typer.Option(help="Why (kept with the override).")] = "",
    clear: Annotated[
        bool, typer.Option("--clear", help="Delete the part's overrides (those of --from/--dir).")
    ] = False,
    projects: projects_option = None,
) -> None:
    """Override one entry of the interference-free matrix: PART along --dir from --from."""
    from dspstudio.pipeline import overrides as ops

    with open_store(product, projects) as store:
        if clear:
            if free is not None:
                raise DspError("give either --clear or --free/--blocked, not both")
            n = ops.clear_overrides(store, part, other, direction)
            console.print(f"cleared {n} override(s) of {part}; plans are stale until the next "
                          f"`dspstudio plan -p {store.name}`", highlight=False)
            return
        if other is None or direction is None or free is None:
            raise DspError("an override needs --from OTHER, --dir DIRECTION and --free or "
                           "--blocked (or --clear to delete)")
        o = ops.set_override(store, part, other, direction, free, reason)
    state = "free" if o.free else "blocked"
    console.print(f"override {o.id}: {o.part} along {o.direction} from {o.other} is {state}"
                  f"{f' ({o.reason})' if o.reason else ''}; plan again to use it",
                  highlight=False, soft_wrap=True)


@app.command("overrides")
@fail_on_error
def list_overrides(
    product: product_option, json: json_option = False, projects: projects_option = None
) -> None:
    """List the operator's overrides of the matrices (inactive once a part's geometry changed)."""
    with open_store(product, projects) as store:
        rows = [o.as_dict() for o in store.list_overrides()]
    if json:
        echo_json(rows)
        return
    if not rows:
        console.print(f"no overrides in {product}; add one with `dspstudio override -p {product} "
                      "PART --from OTHER --dir +z --free`", highlight=False)
        return
    table = Table("id", "part", "dir", "from", "is", "reason", "since", "active")
    for r in rows:
        table.add_row(str(r["id"]), r["part"], r["direction"], r["other"],
                      "free" if r["free"] else "blocked", r["reason"] or "-",
                      r["created"][:16].replace("T", " "), "yes" if r["active"] else "no")
    console.print(table)


@app.command("blocks")
@fail_on_error
def blocks(
    part: Annotated[str, typer.Argument(help="The part: id or name.")],
    product: product_option,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """What blocks a part: per direction, the parts in its way (overrides marked)."""
    from dspstudio.pipeline import overrides as ops

    with open_store(product, projects) as store:
        b = ops.blocks(store, part)
    if json:
        echo_json(b.as_dict())
        return
    table = Table("dir", "blocked by", title=f"{b.name}: free along "
                  f"{', '.join(b.free_directions) or 'no direction'}")
    for d, blockers in b.directions.items():
        cells = []
        for x in blockers:
            if x.override is None:
                cells.append(x.name)
            else:
                state = "free" if x.free else "blocked"
                cells.append(f"{x.name} [override: {state}]")
        table.add_row(d, ", ".join(cells) or "-")
    console.print(table)
    if b.stale:
        console.print(f"(the matrices are stale: run `dspstudio analyze -p {product}`)")
