"""What every CLI command shares: the typer app, the store options, error handling."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from dspstudio.errors import DspError
from dspstudio.store import Store

app = typer.Typer(
    name="dspstudio",
    help="Plan how a product is taken apart by a robot and a human together.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)

projects_option = Annotated[
    Path | None,
    typer.Option(
        "--projects",
        envvar="DSP_PROJECTS",
        help="Folder of product stores (default: ./projects, or $DSP_PROJECTS).",
        show_default=False,
    ),
]
product_option = Annotated[
    str, typer.Option("--product", "-p", help="Product name (or a path to its .dsp file).")
]
json_option = Annotated[bool, typer.Option("--json", help="Print JSON for machines.")]


def open_store(product: str, projects: Path | None) -> Store:
    """Open a product's store, or fail with a message naming the product."""
    return Store.open(product, projects)


def fail_on_error(command: Callable) -> Callable:
    """Turn DspError into one line on stderr and exit 1; Ctrl-C into exit 130, store unchanged."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except DspError as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            err_console.print("interrupted; the store is unchanged", highlight=False)
            raise typer.Exit(130) from None

    return wrapper


def echo_json(data) -> None:
    """Print JSON to stdout, plain (no colour or wrapping), for machines."""
    import json

    sys.stdout.write(json.dumps(data, indent=2) + "\n")
    sys.stdout.flush()


@contextmanager
def progress_bar(label: str) -> Iterator:
    """A rich progress bar on stderr, as a Progress callback."""
    with Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("", total=None)

        def callback(done: int, total: int, message: str = "") -> None:
            bar.update(task, completed=done, total=total, description=message)

        yield callback
