"""`dspstudio demo`: import the built-in demo product and run every stage on it."""

from __future__ import annotations

from typing import Annotated

import typer

from dspstudio.cli.common import app, console, fail_on_error, projects_option


@app.command()
@fail_on_error
def demo(
    generations: Annotated[int, typer.Option(help="Generations of the plan search.", min=1)] = 500,
    iterations: Annotated[int, typer.Option(help="Independent search iterations.", min=1)] = 10,
    seed: Annotated[int, typer.Option(help="Seed of the plan search.")] = 0,
    robot: Annotated[
        bool, typer.Option("--robot/--no-robot", help="Run the robot simulation stage.")
    ] = True,
    projects: projects_option = None,
) -> None:
    """Import the built-in demo product (a belt drive unit) and run every stage on it."""
    from dspstudio.cli.common import progress_bar
    from dspstudio.cli.planning import plan_table
    from dspstudio.core.demo import build_demo
    from dspstudio.core.plan_settings import PlanSettings
    from dspstudio.pipeline.analysis import run_analysis_for_demo
    from dspstudio.pipeline.export import run_export_for_demo
    from dspstudio.pipeline.planning import run_plan_for_demo
    from dspstudio.pipeline.product import import_assembly
    from dspstudio.pipeline.robot import run_robot_for_demo
    from dspstudio.store import Store

    def echo(renderable) -> None:
        console.print(renderable, highlight=False)

    assembly = build_demo()
    summary = import_assembly(assembly, projects_dir=projects, force=True)
    echo(f"[bold]1. import[/]   {summary.describe()}")
    labelled = sum(p.labels.source.get("task") == "name" for p in assembly.parts)
    flags = {f: sum(getattr(p.labels, f) for p in assembly.parts)
             for f in ("base", "value", "ignore", "flexible")}
    echo(f"[bold]2. labels[/]   {labelled} task labels read from part names; "
         + ", ".join(f"{n} {f}" for f, n in flags.items()))
    with Store.open(summary.path) as store:
        echo("[bold]3. analyze[/]  relation matrices IF, CF, CS, CT")
        with progress_bar("analyze") as progress:
            run_analysis_for_demo(store, progress, echo)
        if robot:
            echo("[bold]4. simulate[/] robot tools, contacts, IK, RRT-Connect, motion feasibility")
            with progress_bar("simulate") as progress:
                run_robot_for_demo(store, progress, echo)
        else:
            echo("[bold]4. simulate[/] skipped (--no-robot): every robot motion counts as clear")
        echo("[bold]5. plan[/]     NSGA-III sequence search")
        with progress_bar("plan") as progress:
            settings = PlanSettings(generations=generations, iterations=iterations, seed=seed)
            best = run_plan_for_demo(store, progress, settings)
        echo(plan_table(best))
        echo("[bold]6. export[/]   plan JSON, human-worker guide, MCAP trajectories")
        with progress_bar("export") as progress:
            run_export_for_demo(store, progress, echo)
