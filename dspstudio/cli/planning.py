"""CLI commands of sequence planning: plan, show, runs, check, experiment init / ablation."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich import box
from rich.table import Table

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
from dspstudio.core.plan_settings import ALGORITHMS, INITIALISERS, PlanSettings
from dspstudio.errors import DspError

if TYPE_CHECKING:
    from dspstudio.core.plan import Plan
    from dspstudio.pipeline.results import PlanRun

experiment_app = typer.Typer(
    help="The paper's experiments: initialisers and ablations.", no_args_is_help=True
)
app.add_typer(experiment_app, name="experiment")

_D = PlanSettings  # the defaults, read off the class (an instance checks its directions: numpy)
INIT_HELP = "; ".join(f"{n}: {w}" for n, w in INITIALISERS.items()) + "."
ALGORITHM_HELP = "; ".join(f"{n}: {w}" for n, w in ALGORITHMS.items()) + "."


def _settings(generations, iterations, population, seed, init, algorithm, objectives, workers,
              human_fallback=True, front_evaluations=_D.front_evaluations):
    return PlanSettings(
        human_fallback=human_fallback,
        front_evaluations=front_evaluations,
        generations=generations,
        iterations=iterations,
        population=population,
        seed=seed,
        init=init,
        algorithm=algorithm,
        objectives=objectives.replace(",", ""),
        workers=workers,
    )


def _print_exact(run: PlanRun) -> None:
    """The exact optima and fronts of an exact run, or a search's gap to them."""
    if run.exact and run.objective == "all":
        console.print("exact optima: " + "  ".join(
            f"{k[:4]} {v:.4f}" for k, v in run.optima.items()), highlight=False)
        for key, pts in run.fronts.items():
            if len(key) > 2:
                console.print(f"exact Pareto front of all four objectives ({key}): {len(pts)} "
                              "points (`--json`: each with its sequence)", highlight=False)
                continue
            console.print(f"exact Pareto front {key}: {len(pts)} points "
                          + " ".join(f"({x:.3f}, {y:.3f})" for x, y in pts[:8])
                          + (" ..." if len(pts) > 8 else ""), highlight=False)
        for pair, why in run.fronts_skipped.items():
            console.print(f"exact Pareto front {pair} skipped: {why}", highlight=False)
        if run.fronts:
            console.print(f"exact Pareto fronts in {run.fronts_seconds:.1f} s", highlight=False)
    seeded = run.seeded
    if seeded.get("used"):
        what = ("each objective's optimum and the pairwise Pareto fronts" if seeded.get("fronts")
                else "each objective's optimum; the fronts are beyond exact_seed_states")
        console.print(f"the search started from {seeded['sequences']} exact sequences ({what}, "
                      f"over {seeded['states']:,} reachable removal states, "
                      f"{seeded['seconds']:.1f} s)", highlight=False)
    front = run.search_front
    if front.get("evaluations"):
        console.print(
            f"the search's front: {front['points']} sequences, grown by local search over "
            f"{front['evaluations']:,} neighbours" + ("" if front["complete"] else
            f" (stopped at --front-evaluations {front['budget']:,})"), highlight=False)
    v = run.vs_exact
    if v:
        console.print("gap to the exact optimum: " + "  ".join(
            f"{k[:4]} {g:+.4f}" for k, g in v["gap"].items()) + f" ({v['source']})",
            highlight=False)
        if v.get("front_best"):
            gaps = v.get("front_gap") or {}
            console.print("best in the front: " + "  ".join(
                f"{k[:4]} {b:.4f}" + (f" ({gaps[k]:+.4f})" if k in gaps else "")
                for k, b in v["front_best"].items()), highlight=False)
        for pair, sc in (v.get("fronts") or {}).items():
            console.print(f"front {pair}: hypervolume {100 * sc['hypervolume_ratio']:.2f} % of "
                          f"the exact, {sc['found_points']} of {sc['exact_points']} exact Pareto "
                          "points found", highlight=False)


def _print_explanation(lines: list) -> None:
    for line in lines:
        err_console.print(line, highlight=False, soft_wrap=True)


Gen = Annotated[int, typer.Option(help="Generations per iteration (T_g).")]
Iters = Annotated[int, typer.Option(help="Independent iterations (T_i), each with its own seed.")]
Pop = Annotated[int, typer.Option(help="Population size.")]
Seed = Annotated[int, typer.Option(help="Seed; the same seed repeats a run exactly.", min=0)]
Workers = Annotated[
    int | None,
    typer.Option(help="Processes for the iterations (default 1; 0 = all cores); same result."),
]


@app.command("plan")
@fail_on_error
def plan_cmd(
    product: product_option,
    generations: Gen = _D.generations,
    iterations: Iters = _D.iterations,
    population: Pop = _D.population,
    seed: Seed = _D.seed,
    init: Annotated[str, typer.Option(help=INIT_HELP)] = _D.init,
    algorithm: Annotated[str, typer.Option(help=ALGORITHM_HELP)] = _D.algorithm,
    objectives: Annotated[str, typer.Option(help="Objectives searched, e.g. d,e,p,a.")] = "d,e,p,a",
    exact: Annotated[
        bool, typer.Option(help="Exact optimum by DP over the reachable removal states.")
    ] = False,
    objective: Annotated[
        str, typer.Option(help="With --exact: d, e, p, a, or all (the four and Pareto fronts).")
    ] = "d",
    max_states: Annotated[
        int | None,
        typer.Option(help="With --exact: refuse beyond this many reachable states (default: "
                     "what fits in 8 GiB).", min=1),
    ] = None,
    target: Annotated[
        list[str] | None,
        typer.Option(help="Selective plan: the fewest removals that free PART (an id, a name "
                     "or a glob; repeat it for several)."),
    ] = None,
    selective: Annotated[
        bool, typer.Option(help="Selective plan for the parts labelled value (see --target).")
    ] = False,
    human_fallback: Annotated[
        bool,
        typer.Option("--human-fallback/--no-human-fallback",
                     help="A part the robot cannot take out in a state is a human step there "
                     "(default); --no-human-fallback: every part that is not manual needs a "
                     "clear robot motion (the method's original rule, for the ablation)."),
    ] = True,
    front_evaluations: Annotated[
        int,
        typer.Option(help="Most neighbour sequences the Pareto local search on the search's "
                     "final front evaluates (0: none; about 20 s for 2,000,000 at 36 parts).",
                     min=0),
    ] = _D.front_evaluations,
    workers: Workers = 1,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Search the best removal sequence on the stored matrices and store the run."""
    from dspstudio.pipeline import planning as ops

    settings = _settings(
        generations, iterations, population, seed, init, algorithm, objectives, workers or None,
        human_fallback, front_evaluations,
    )
    with open_store(product, projects) as store:
        with progress_bar("plan") as progress:
            if target or selective:
                from dspstudio.pipeline.selective import plan_selective

                outcome = plan_selective(store, target or None, settings, progress=progress)
            elif exact:
                outcome = ops.plan_exact(
                    store, objective, settings, progress, max_states,
                    echo=lambda line: err_console.print(line, highlight=False),
                )
            else:
                outcome = ops.plan(store, settings, progress)
        shown = ops.show(store, outcome.run_id) if outcome.run.has_plan else None
        result = shown.to_json() if shown is not None else None
    if json:
        echo_json(
            result
            or {"run": outcome.run_id, "available": False, "explanation": outcome.explanation}
        )
    elif shown is not None:
        console.print(plan_table(shown))
        run = outcome.run
        extra = f"exact optimum {run.optimum:.4f} " if run.optimum is not None else ""
        if run.exact:
            extra += f"over {run.states:,} reachable removal states "
        _print_exact(run)
        if run.partial:
            extra = f"{len(run.sequence)} removals ({run.found_by}, {run.states} removal states) "
        console.print(
            f"run {outcome.run_id} stored; {extra}{run.seconds or 0.0:.1f} s", highlight=False
        )
        if result.get("robot_simulated") is False and any(
                st["agent"] == "robot" for st in result["steps"][:-1]):
            err_console.print(
                f"note: planned without robot motions: the robot steps are not checked for "
                f"reach or collisions and have no trajectory; run `dspstudio simulate -p "
                f"{product}`, then plan again", highlight=False, soft_wrap=True)
    if not outcome.available:
        _print_explanation(outcome.explanation)
        raise typer.Exit(1)


@app.command("show")
@fail_on_error
def show_cmd(
    product: product_option,
    run: Annotated[int | None, typer.Option(help="Run id (default: the latest plan).")] = None,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Print the best plan of a run."""
    from dspstudio.pipeline import planning as ops

    with open_store(product, projects) as store:
        shown = ops.show(store, run)
    result = shown.to_json()
    if json:
        echo_json(result)
        return
    change = result.get("revision_change")
    if change:  # planned on an earlier revision: its steps by the names planned with
        console.print(revision_flag(result["run"], change, product), highlight=False)
    console.print(plan_table(shown))
    if result["stale"] and not change:
        err_console.print("note: the product changed since this run; plan again")
    _print_explanation(result["explanation"])


@app.command("runs")
@fail_on_error
def runs_cmd(
    product: product_option, projects: projects_option = None, json: json_option = False
) -> None:
    """List the stored runs of a product."""
    from dspstudio.pipeline import planning as ops

    with open_store(product, projects) as store:
        rows = ops.runs(store)
        now = store.revision()
    if json:
        echo_json(rows)
        return
    if not rows:
        console.print(f"no runs yet; run `dspstudio plan -p {product}`")
        return
    revised = now > 1 or any(r.get("revision", 1) != now for r in rows)
    t = Table("run", "kind", "created", "settings", "available", "objectives", "s", "stale",
              *(["rev"] if revised else []))  # the revision, once the product has several
    for r in rows:
        st = r["settings"]
        brief = (
            f"exact {st.get('objective')}"
            if st.get("exact")
            else f"selective {','.join(map(str, st.get('targets', [])))}"
            if st.get("selective")
            else f"{st.get('algorithm', '')} {st.get('init', '')} {st.get('objectives', '')} "
            f"{st.get('generations', '')}x{st.get('iterations', '')}"
        )
        obj = r["objectives"]
        t.add_row(
            str(r["run"]),
            r["kind"],
            r["created"][:19],
            brief.strip(),
            "-" if r["available"] is None else str(r["available"]),
            " ".join(f"{v:.3f}" for v in obj.values()) if obj else "-",
            f"{r['seconds']:.1f}" if r["seconds"] is not None else "-",
            "yes" if r["stale"] else "",
            *([str(r.get("revision", 1)) + ("" if r.get("revision", 1) == now else " (old)")]
              if revised else []),
        )
    console.print(t)
    earlier = sorted({r["revision"] for r in rows if r.get("revision", 1) != now})
    if earlier:
        console.print(
            f"rev: the product revision each run was planned on; {product} is now at revision "
            f"{now}. Runs of revision {', '.join(map(str, earlier))} stay readable with "
            f"`dspstudio show -p {product} --run N` (the part names they were planned with)",
            highlight=False,
        )


@app.command("check")
@fail_on_error
def check_cmd(
    product: product_option,
    sequence: Annotated[str, typer.Option(help="Part ids in removal order, root last: 3,1,2")],
    partial: Annotated[
        bool, typer.Option(help="A partial sequence: the parts not listed stay assembled.")
    ] = False,
    target: Annotated[
        list[str] | None, typer.Option(help="With --partial: a part the sequence must free.")
    ] = None,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Check one sequence step by step and say why a step fails."""
    from dspstudio.pipeline import planning as ops

    try:
        ids = [int(x) for x in sequence.replace(" ", "").split(",") if x]
    except ValueError:
        raise DspError(
            f"--sequence must be part ids separated by commas, got {sequence!r}"
        ) from None
    with open_store(product, projects) as store:
        if partial or target:
            from dspstudio.pipeline.selective import check_partial

            result = check_partial(store, ids, target or None)
        else:
            result = ops.check(store, ids)
    if json:
        echo_json(result)
    else:
        from dspstudio.core.plan import Plan

        console.print(plan_table(Plan.from_json(result)))
        for i, st in enumerate(result["steps"], start=1):
            for r in st["reasons"]:
                err_console.print(f"step {i}: {r}", highlight=False, soft_wrap=True)
        _print_explanation(result.get("unlock", []) + result.get("explanation", []))
    if not result["available"]:
        raise typer.Exit(1)


@app.command("choose")
@fail_on_error
def choose_cmd(
    product: product_option,
    sequence: Annotated[str, typer.Option(help="Part ids in removal order, root last: 3,1,2")],
    run: Annotated[int | None, typer.Option(help="Run id (default: the latest plan).")] = None,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Make a sequence (an alternative) the run's plan for show, export and MCAP; the search's
    best sequence chosen again restores it."""
    from dspstudio.pipeline import planning as ops

    ids = _sequence_ids(sequence)
    with open_store(product, projects) as store:
        chosen = ops.choose(store, run, ids)
    result = chosen.to_json()
    if json:
        echo_json(result)
        return
    console.print(plan_table(chosen))
    back = result["search_best"] is None
    console.print(f"run {result['run']}: " + ("the search's best is its plan again" if back else
                  "this sequence is now its plan (the search's best is kept)"))  # fmt: skip


def _sequence_ids(sequence: str) -> list[int]:
    try:
        return [int(x) for x in sequence.replace(" ", "").split(",") if x]
    except ValueError:
        raise DspError(
            f"--sequence must be part ids separated by commas, got {sequence!r}"
        ) from None


@experiment_app.command("init")
@fail_on_error
def experiment_init_cmd(
    product: product_option,
    trials: Annotated[int, typer.Option(help="Initial sequences per initialiser.")] = 1000,
    seed: Seed = 0,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """Feasible, stable and available rates of every initialiser."""
    from dspstudio.pipeline import planning as ops

    with open_store(product, projects) as store, progress_bar("init") as progress:
        rates = ops.experiment_init(store, trials, seed, progress)
    if json:
        echo_json(rates)
        return
    t = Table(
        "initialiser",
        "feasible %",
        "stable %",
        "available %",
        title=f"{trials} initial sequences each",
    )
    for m, r in rates.items():
        t.add_row(m, *(f"{100 * r[k]:.1f}" for k in ("feasible", "stable", "available")))
    console.print(t)


@experiment_app.command("ablation")
@fail_on_error
def experiment_ablation_cmd(
    product: product_option,
    generations: Gen = _D.generations,
    iterations: Iters = _D.iterations,
    population: Pop = _D.population,
    seed: Seed = _D.seed,
    plots: Annotated[Path | None, typer.Option(help="Folder for PNG charts.")] = None,
    workers: Workers = 1,
    projects: projects_option = None,
    json: json_option = False,
) -> None:
    """The paper's comparison: proposed, w/o CCGI, w/o NSGA-III, w/o and only each objective."""
    from dspstudio.pipeline import planning as ops

    settings = PlanSettings(
        generations=generations, iterations=iterations, population=population, seed=seed
    )
    with open_store(product, projects) as store, progress_bar("ablation") as progress:
        summaries, paths = ops.experiment_ablation(store, settings, plots, progress)
    rows = [ops.method_row(m) for m in summaries]
    if json:
        echo_json({"methods": rows, "plots": [str(p) for p in paths]})
        return
    t = Table(
        title=f"mean ± std of the best sequences, {generations} generations x {iterations} "
        "iterations",
        box=box.SIMPLE,
        pad_edge=False,
    )
    t.add_column("method", ratio=1)
    for col in ("f_d", "f_e", "f_p", "f_a", "avail%", "sum"):
        t.add_column(col, no_wrap=True)
    for r in rows:
        cells = [f"{r['mean'][k]:.3f}±{r['std'][k]:.2f}" for k in r["mean"]]
        t.add_row(r["method"], *cells, f"{100 * r['available_rate']:.0f}", f"{r['sum']:.3f}")
    console.print(t)
    gaps = [r for r in rows if r.get("gap")]
    if gaps:
        g = Table(title="gap of the mean best to the exact optimum", box=box.SIMPLE,
                  pad_edge=False)
        g.add_column("method", ratio=1)
        for k in gaps[0]["gap"]:
            g.add_column(f"Δ{k[:4]}", no_wrap=True)
        for r in gaps:
            g.add_row(r["method"], *(f"{v:+.4f}" for v in r["gap"].values()))
        console.print(g)
    for p in paths:
        console.print(f"wrote {p}", highlight=False)


def revision_flag(run: int, change: dict, product: str) -> str:
    """The line over an earlier revision's plan: its revision, the present one, what changed."""
    words = [f"{w} {', '.join(change[w])}" for w in ("changed", "removed", "added") if change[w]]
    return (f"run {run}: revision {change['since']} (the product is now at revision "
            f"{change['now']}): parts changed since: {'; '.join(words) or 'none'}. Its steps "
            f"name the parts as planned; plan again for revision {change['now']}: "
            f"`dspstudio analyze -p {product}`, then `dspstudio plan -p {product}`")


def plan_table(plan: Plan):
    """The plan as a rich Table: step, part, agent, tool, direction, and a note: the step's
    problem, or why a human step is human; a tool change at the rack on its own row."""
    from dspstudio.core.plan import plan_time_text

    run = plan.run
    title = (
        (f"plan (run {run}): " if run is not None else "sequence: ")
        + ("available" if plan.available else "NOT available")
        + "  "
        + "  ".join(f"{k[:4]} {v:.3f}" for k, v in plan.objectives.items())
    )
    caption = None
    if plan.partial:
        title = "partial " + title
        frees = ", ".join(plan.target_names)
        caption = ((f"frees {frees}; " if frees else "")
                   + f"{len(plan.extra.get('left', []))} parts left assembled: "
                   f"{', '.join(plan.left_names)}")
    times = plan_time_text(plan.extra)
    if times:
        caption = ((caption + "; ") if caption else "") + times
    t = Table(title=title, caption=caption)
    change = plan.extra.get("revision_change")  # an earlier revision's ids: of its parts
    ids = f"id (rev {change['since']})" if change else "id"
    for col in ("step", ids, "part", "agent", "tool", "direction", "note"):
        t.add_column(col)
    for i, st in enumerate(plan.steps, start=1):
        tc = st.tool_change
        if tc:  # the change at the rack before the step, on its own row
            secs = f", {tc['seconds']:.1f} s" if tc.get("seconds") is not None else ""
            t.add_row("", "", f"tool change{secs}", "robot",
                      f"{tc['from']} -> {tc['to']}", "-", "", style="dim")  # fmt: skip
        t.add_row(
            str(i),
            str(st.part),
            st.name,
            st.agent,
            st.tool,
            st.direction or "-",
            "; ".join(st.reasons or ([st.why_human] if st.why_human else [])),
        )
    return t
