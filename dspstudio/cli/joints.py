"""CLI command of the threaded joints: `joints` (list them, and the operator's edits)."""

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
def joints(
    product: product_option,
    add: Annotated[
        tuple[str, str] | None,
        typer.Option(help="Add a joint: BOLT NUT (ids or names); kept across analyze."),
    ] = None,
    remove: Annotated[
        tuple[str, str] | None,
        typer.Option(help="Remove a joint: BOLT NUT; kept across analyze."),
    ] = None,
    captive: Annotated[
        str | None,
        typer.Option(help="Mark a nut captive (held in a pocket: its bolt may leave first)."),
    ] = None,
    not_captive: Annotated[
        str | None, typer.Option("--not-captive", help="Clear a nut's captive mark.")
    ] = None,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """List the threaded joints (bolt or screw with its nut, hole or washer), or edit them."""
    from dspstudio.pipeline import joints as ops

    edits = [
        (op, ref)
        for op, ref in (
            ("add", add),
            ("remove", remove),
            ("captive", captive),
            ("not-captive", not_captive),
        )
        if ref
    ]
    if len(edits) > 1:
        raise DspError("give one of --add, --remove, --captive, --not-captive at a time")
    with open_store(product, projects) as store:
        if edits:
            op, ref = edits[0]
            pair = (ref[0], ref[1]) if isinstance(ref, tuple) else (None, ref)
            data = ops.edit_joint(store, op, *pair)
        else:
            data = ops.list_joints(store)
    if json:
        echo_json(data)
        return
    table = Table(title=f"{product}: threaded joints")
    for col in ("kind", "fastener", "on / in", "leaves", "head", "captive", "source"):
        table.add_column(col)
    for j in data:
        table.add_row(
            j["kind"],
            j["fastener_name"],
            j["other_name"],
            j["direction"],
            j["head"] or "-",
            (f"trapped in {j['pocket_name']}" if j.get("pocket_name") else "yes")
            if j["captive"] else "",
            j["source"],
        )
    console.print(table)
    console.print(f"{len(data)} joints", highlight=False)
