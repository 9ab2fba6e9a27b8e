"""`dspstudio demo`: import the built-in demo product and run every stage on it."""

from __future__ import annotations

from dspstudio.cli.common import app, console, fail_on_error, projects_option
from dspstudio.pipeline.product import import_assembly


@app.command()
@fail_on_error
def demo(projects: projects_option = None) -> None:
    """Import the built-in demo product (a belt drive unit) and run every stage on it."""
    from dspstudio.core.demo import build_demo

    assembly = build_demo()
    summary = import_assembly(assembly, projects_dir=projects, force=True)
    console.print(f"[bold]1. import[/]  {summary.describe()}", highlight=False)
    labelled = [p for p in assembly.parts if p.labels.source.get("task") == "name"]
    flags = {f: [p.name for p in assembly.parts if getattr(p.labels, f)]
             for f in ("base", "value", "ignore", "flexible")}
    console.print(f"[bold]2. labels[/]  {len(labelled)} task labels read from names; "
                  + "; ".join(f"{f}: {len(v)}" for f, v in flags.items()), highlight=False)
