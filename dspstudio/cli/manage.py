"""CLI commands that manage product stores: delete, rename, copy; undo and redo of edits."""

from __future__ import annotations

from typing import Annotated

import typer

from dspstudio.cli.common import (
    app,
    console,
    fail_on_error,
    open_store,
    product_option,
    projects_option,
)
from dspstudio.errors import DspError

names_argument = Annotated[
    list[str] | None,
    typer.Argument(help="The product's name (or give it with -p), then the new name where one "
                   "is asked for (1 to 80 letters, digits, - _).", show_default=False),
]
name_arguments = Annotated[
    list[str] | None,
    typer.Argument(help="The product's name (or give it with -p).", show_default=False),
]
maybe_product = Annotated[
    str | None, typer.Option("--product", "-p", help="The product's name, as for every command.")
]


def _names(names: list[str] | None, product: str | None, count: int, usage: str) -> list[str]:
    """The product (positional or -p, as the other commands take it) and the new name."""
    given = ([product] if product else []) + list(names or [])
    if len(given) != count:
        raise DspError(f"give {usage}")
    return given


@app.command("delete")
@fail_on_error
def delete(
    names: name_arguments = None,
    product: maybe_product = None,
    projects: projects_option = None,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask for confirmation.")] = False,
) -> None:
    """Delete a product's store (refused while another process has it open)."""
    from dspstudio.pipeline import manage as ops

    (product,) = _names(names, product, 1, "the product to delete: `dspstudio delete NAME` or "
                        "`dspstudio delete -p NAME`")
    if not yes and not typer.confirm(f"delete {product} and all its results and runs?"):
        raise DspError("nothing deleted")
    path = ops.delete_product(product, projects)
    console.print(f"deleted {product} ({path})")


@app.command("rename")
@fail_on_error
def rename(names: names_argument = None, product: maybe_product = None,
           projects: projects_option = None) -> None:  # fmt: skip
    """Rename a product (refused while another process has it open)."""
    from dspstudio.pipeline import manage as ops

    product, new = _names(names, product, 2, "the product and its new name: `dspstudio rename "
                          "OLD NEW` or `dspstudio rename -p OLD NEW`")
    path = ops.rename_product(product, new, projects)
    console.print(f"renamed {product} to {new} ({path})")


@app.command("copy")
@fail_on_error
def copy(names: names_argument = None, product: maybe_product = None,
         projects: projects_option = None) -> None:  # fmt: skip
    """Copy a product to a new name, with its labels, results and runs (also while in use)."""
    from dspstudio.pipeline import manage as ops

    product, new = _names(names, product, 2, "the product and the copy's name: `dspstudio copy "
                          "NAME NEW` or `dspstudio copy -p NAME NEW`")
    path = ops.copy_product(product, new, projects)
    console.print(f"copied {product} to {new} ({path})")


@app.command("undo")
@fail_on_error
def undo(product: product_option, projects: projects_option = None) -> None:
    """Undo the latest label or override edit (the store keeps the history)."""
    with open_store(product, projects) as store:
        what = store.undo()
    console.print(f"undone: {what}" if what else "nothing to undo")


@app.command("redo")
@fail_on_error
def redo(product: product_option, projects: projects_option = None) -> None:
    """Redo the edit undone last (until a new edit is made)."""
    with open_store(product, projects) as store:
        what = store.redo()
    console.print(f"redone: {what}" if what else "nothing to redo")
