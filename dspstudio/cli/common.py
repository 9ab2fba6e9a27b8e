"""What every CLI command shares: the typer app, the store options, error handling.

The command line starts light: `dspstudio --help` and a short command such as `parts` load only
what they use. Each command imports its pipeline (and the store, numpy, sqlalchemy, pymoo...)
when it runs, inside `fail_on_error`, so a Ctrl-C while they load is the same one line and exit
130; tests/cli/test_startup.py checks that the heavy libraries stay out.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console

from dspstudio.errors import DspError

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

    from dspstudio.store import Store

class _Commands(typer.core.TyperGroup):
    """The command group: a pair of opposite flags given together (`--free --blocked`,
    `--value --no-value`) is refused, not decided silently by the last one; a flag shows no
    `<bool>` type in the help (it takes no value)."""

    def parse_args(self, ctx, args):
        _plain_flags(self, ctx)
        return super().parse_args(ctx, args)

    def resolve_command(self, ctx, args):
        name, cmd, rest = super().resolve_command(ctx, args)
        if cmd is not None:
            _plain_flags(cmd, ctx)
            _refuse_opposites(cmd, ctx, rest)
        return name, cmd, rest


def _plain_flags(cmd, ctx) -> None:
    for param in [*cmd.params, cmd.get_help_option(ctx)]:
        if getattr(param, "is_flag", False):
            param.metavar = ""


def _refuse_opposites(cmd, ctx, args: list[str]) -> None:
    given = set(args[:args.index("--")] if "--" in args else args)
    for param in cmd.params:
        if getattr(param, "is_flag", False) and param.secondary_opts:
            on = [o for o in param.opts if o in given]
            off = [o for o in param.secondary_opts if o in given]
            if on and off:
                err_console.print(f"[bold red]error:[/] {on[0]} and {off[0]} contradict each "
                                  "other: give one of them", highlight=False, soft_wrap=True)
                raise typer.Exit(2)


app = typer.Typer(
    cls=_Commands,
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
workers_option = Annotated[
    int | None,
    typer.Option(help="Local worker processes (default: all cores; 1 runs inline).", min=1),
]
def _scheduler(address: str | None) -> str | None:
    """The --scheduler option checked before anything runs (its format; whether it answers is
    known when the work is sent)."""
    if address is None:
        return None
    from dspstudio.core.parallel import check_scheduler
    from dspstudio.errors import DspError

    try:
        return check_scheduler(address)
    except DspError as e:  # the one line of every user error (fail_on_error's)
        err_console.print(f"[bold red]error:[/] {e}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None


scheduler_option = Annotated[
    str | None,
    typer.Option(help="Dask scheduler address tcp://HOST:PORT to run the work on a cluster.",
                 callback=_scheduler),
]


def open_store(product: str, projects: Path | None) -> Store:
    """Open a product's store, or fail with a message naming the product."""
    from dspstudio.store import Store

    return Store.open(product, projects)


_saves = [0]  # transactions this process committed that wrote something


def _wrote(session: Session, _flush_context) -> None:
    session.info["wrote"] = True


def _wrote_by_statement(state) -> None:
    # an upsert or a bulk delete (Session.execute of an insert, update or delete) flushes nothing
    if state.is_insert or state.is_update or state.is_delete:
        state.session.info["wrote"] = True


def _committed(session: Session) -> None:
    if session.info.pop("wrote", False):
        _saves[0] += 1


@functools.cache
def _count_saves() -> None:
    """Count the commits that wrote something, from the first command on (loads sqlalchemy)."""
    from sqlalchemy import event
    from sqlalchemy.orm import Session

    event.listen(Session, "after_flush", _wrote)
    event.listen(Session, "do_orm_execute", _wrote_by_statement)
    event.listen(Session, "after_commit", _committed)


INTERRUPTED = "interrupted; the store is unchanged"
INTERRUPTED_AFTER_SAVE = "interrupted after the result was saved; the store holds the new result"


def fail_on_error(command: Callable) -> Callable:
    """Turn DspError into one line on stderr and exit 1; Ctrl-C into one line and exit 130.

    The Ctrl-C line says whether the command had already saved its result (a Ctrl-C that lands
    after the commit, e.g. while the summary prints): it is then kept, and the exit is still 130,
    so a script chaining commands stops as the user asked.
    """

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        saves = _saves[0]
        try:
            _count_saves()
            return command(*args, **kwargs)
        except DspError as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            said = INTERRUPTED if _saves[0] == saves else INTERRUPTED_AFTER_SAVE
            err_console.print(said, highlight=False)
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
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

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
