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
from dspstudio.pipeline import manage as ops

name_argument = Annotated[str, typer.Argument(help="The product's name.")]
new_argument = Annotated[str, typer.Argument(help="The new name (1 to 80 letters, digits, - _).")]


@app.command("delete")
@fail_on_error
def delete(
    product: name_argument,
    projects: projects_option = None,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask for confirmation.")] = False,
) -> None:
    """Delete a product's store (refused while another process has it open)."""
    if not yes and not typer.confirm(f"delete {product} and all its results and runs?"):
        raise DspError("nothing deleted")
    path = ops.delete_product(product, projects)
    console.print(f"deleted {product} ({path})")


@app.command("rename")
@fail_on_error
def rename(product: name_argument, new: new_argument, projects: projects_option = None) -> None:
    """Rename a product (refused while another process has it open)."""
    path = ops.rename_product(product, new, projects)
    console.print(f"renamed {product} to {new} ({path})")


@app.command("copy")
@fail_on_error
def copy(product: name_argument, new: new_argument, projects: projects_option = None) -> None:
    """Copy a product to a new name, with its labels, results and runs (also while in use)."""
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
