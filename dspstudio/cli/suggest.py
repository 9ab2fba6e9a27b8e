"""`dspstudio suggest`: the fewest operator edits that unlock a deadlocked product."""

from __future__ import annotations

from typing import Annotated

import typer

from dspstudio.cli.common import (
    app,
    console,
    echo_json,
    err_console,
    fail_on_error,
    json_option,
    open_store,
    product_option,
    progress_bar,
    projects_option,
)


@app.command()
@fail_on_error
def suggest(
    product: product_option,
    apply: Annotated[
        int | None, typer.Option("--apply", help="Apply suggestion N (as listed) as edits.")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the witness search.", min=0)] = 0,
    time_limit: Annotated[float, typer.Option(
        "--time-limit", min=0.0, help="Seconds of search; then the suggestions verified so far.",
    )] = 60.0,
    json: json_option = False,
    projects: projects_option = None,
) -> None:
    """When no available sequence exists: the smallest sets of edits that make one exist."""
    from dspstudio.core.suggest import SuggestSettings
    from dspstudio.pipeline import suggest as ops
    from dspstudio.pipeline.planning import after_apply

    settings = SuggestSettings(seed=seed, time_limit=time_limit)
    with open_store(product, projects) as store:
        if apply is None:
            with progress_bar("suggest") as progress:
                views = ops.suggestions(store, settings, progress)
            if views.stopped_early and views:  # an empty result says so in its error
                err_console.print(
                    f"stopped early: the time limit ({time_limit:g} s) ended the search after "
                    f"{views.tried:,} edit sets; these {len(views)} are verified, others may "
                    f"exist (--time-limit)", highlight=False, soft_wrap=True)
            if json:
                echo_json([v.as_dict() for v in views])
                return
            if not views:
                why = ops.nothing_found(store, views)
                if why.startswith("an available sequence exists"):
                    console.print(f"{store.name} needs no edit: {why}", highlight=False)
                    return
                err_console.print(f"error: nothing to suggest for {store.name}: {why}",
                                  highlight=False, soft_wrap=True)
                raise typer.Exit(1)
            for v in views:
                console.print(f"[b]{v.number}.[/] " + "; ".join(a["text"] for a in v.actions),
                              highlight=False, soft_wrap=True)
                for a in v.actions:
                    console.print(f"   {a['why']}: [cyan]{a['command']}[/]", highlight=False,
                                  soft_wrap=True)
                console.print(f"   then available, e.g. {', '.join(v.names)}", highlight=False,
                              soft_wrap=True)
            console.print(f"apply one with `dspstudio suggest -p {store.name} --apply N`",
                          highlight=False)
            return
        view = ops.apply_suggestion(store, apply, settings)
        outcome = after_apply(store, view)
    if json:
        echo_json({"applied": view.as_dict(), **outcome})
        return
    console.print(f"applied suggestion {view.number}: "
                  + "; ".join(a["text"] for a in view.actions), highlight=False, soft_wrap=True)
    for line in outcome["lines"]:
        console.print(line, highlight=False, soft_wrap=True)
    if not outcome["available"] and outcome["checked"]:
        err_console.print("error: the suggestion did not make the product available",
                          highlight=False)
        raise typer.Exit(1)

