"""CLI command for the import report: the CAD file's defects and what dspstudio did about them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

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

if TYPE_CHECKING:
    from dspstudio.pipeline.report import Report


@app.command()
@fail_on_error
def report(
    product: product_option,
    refresh: Annotated[
        bool, typer.Option("--refresh", help="Compute the report again (and its label edits).")
    ] = False,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """The import report: duplicated, loose, reference and empty parts, open meshes, deep
    interferences, unit suspicions; for each, what dspstudio did and how to undo it."""
    from dspstudio.pipeline import report as ops

    with open_store(product, projects) as store:
        result = ops.make_report(store) if refresh else ops.load_report(store)
    if json:
        echo_json(result.as_dict())
        return
    print_report(result)


def print_report(result: Report) -> None:
    from dspstudio.pipeline import report as ops

    for line in ops.report_lines(result):
        console.print(line, highlight=False, soft_wrap=True, markup=False)
