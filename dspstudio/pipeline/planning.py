"""Planning operations on a product store: plan, exact optima, show, check, experiments."""

from __future__ import annotations

import time
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dspstudio.advice import Action, Option, joined, say
from dspstudio.core.plan import STEP_KEYS, Plan, PlanStep, Trajectory
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import PlanInput
from dspstudio.errors import DspError
from dspstudio.pipeline.analysis import analyze, settings_from_dict
from dspstudio.pipeline.exact import compare, method_gaps, reference, with_seeds
from dspstudio.pipeline.exact import plan_exact as run_exact
from dspstudio.pipeline.plan_input import (
    PlanOutcome,
    explain_steps,
    load_plan_input,
    lock_explanation,
    locked_parts,
    never_explanation,
    objective_dict,
    plan_summary,
)
from dspstudio.pipeline.readers import load_relations, stale_stages
from dspstudio.pipeline.results import MOTION_KIND, PLAN_KIND, PlanRun, motion_of
from dspstudio.pipeline.suggest import SuggestionView, suggestions_for, unlock_lines
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Run, Store

if TYPE_CHECKING:  # the search (pymoo, networkx, scipy) loads when a plan is searched
    from dspstudio.core.experiments import MethodSummary
    from dspstudio.core.search import GenerationObserver


def validate_settings(settings: PlanSettings) -> None:
    """DspError for settings a user can get wrong."""
    from dspstudio.core.plan_settings import ALGORITHMS, INITIALISERS

    if settings.init not in INITIALISERS:
        raise DspError(f"unknown --init {settings.init!r}; use one of {', '.join(INITIALISERS)}")
    if settings.algorithm not in ALGORITHMS:
        raise DspError(
            f"unknown --algorithm {settings.algorithm!r}; use one of {', '.join(ALGORITHMS)}"
        )
    settings.objective_indices()
    if settings.generations < 1 or settings.iterations < 1 or settings.population < 4:
        raise DspError(say("use ", Option("--generations", "the generations field"), " >= 1, ",
                           Option("--iterations", "the iterations field"), " >= 1 and ",
                           Option("--population", "the population field"), " >= 4"))
    if settings.workers is not None and settings.workers < 1:
        raise DspError("--workers must be at least 1 (or 0 for all cores)")


ROW_BYTES = 256  # bytes per part of each sequence of the population (measured: 120-130)


def check_search_memory(settings: PlanSettings, n_parts: int) -> None:
    """DspError, before anything is allocated, for a population whose sequences (parents,
    offspring, the initialisers' work and the evaluation's) do not fit in the memory budget of
    the exact search (`core.exact.MEMORY_BUDGET`)."""
    from dspstudio.core.exact import MEMORY_BUDGET as SEARCH_MEMORY

    need = ROW_BYTES * settings.population * max(n_parts, 1)
    if need > SEARCH_MEMORY:
        most = SEARCH_MEMORY // (ROW_BYTES * max(n_parts, 1))
        raise DspError(say(
            Option("--population", "the population"),
            f" {settings.population:,} would need about {need / 2**30:,.1f} GiB for its "
            f"sequences of {n_parts} parts; at most {most:,} fit in "
            f"{SEARCH_MEMORY / 2**30:.0f} GiB, so lower ",
            Option("--population", "the population field"), " (100 is the default; more ",
            Option("--iterations", "iterations"), " search wider)"))


def _attempt(inp: PlanInput, locked: list[int]) -> np.ndarray:
    """A best attempt when parts are locked: every part that can go first, then the locked."""
    from dspstudio.core.ccg import removable

    alive = np.ones(inp.n, dtype=bool)
    order = []
    while True:
        ok = removable(inp, alive[None, :], order=True, stable=False, motion=True)[0]
        if not ok.any():
            break
        k = int(np.flatnonzero(ok)[0])
        order.append(k)
        alive[k] = False
    return np.array(order + locked + [inp.root], dtype=np.int64)


FALLBACK_STATES = 500_000  # removal states the fallback of a search that found nothing may visit


def _exact_witness(inp: PlanInput, settings: PlanSettings
                   ) -> tuple[np.ndarray | None, tuple[list[int], int] | None]:
    """The least difficult available sequence, by DP over every reachable removal state, when
    there are at most FALLBACK_STATES of them (pushdevice: 88,528, a tenth of a second); else
    None. When every state was visited and none is available: the proof, (the parts left in a
    deepest state reached, root excepted; the number of states), else None."""
    from dspstudio.core.exact import ExactLimit, optimum_over, reachable_states

    try:
        states = reachable_states(inp, FALLBACK_STATES, objectives="d")
    except ExactLimit:
        return None, None
    if states.complete:
        return optimum_over(inp, states, "d", settings).sequence, None
    ever = np.zeros(inp.n, dtype=bool)  # removable in some reachable state
    for t in range(len(states.keys)):
        ever |= states.removable(t).any(axis=0)
    never = [k for k in range(inp.n) if k != inp.root and not ever[k]]
    if not never:  # each part can go somewhere, but no order takes them all: the deepest state
        never = np.flatnonzero(states.deepest_parts(inp)).tolist()
    return None, (never, states.count)


def plan(
    store: Store,
    settings: PlanSettings | None = None,
    progress: Progress = null_progress,
    on_generation: GenerationObserver | None = None,
) -> PlanOutcome:
    """Run the genetic search on the stored matrices and store the run (kind "plan").

    on_generation(iteration, generation, rates (3,), means (4,)) follows the search (live chart).
    """
    from dspstudio.core.search import algorithm_name, run_search

    settings = settings or PlanSettings()
    validate_settings(settings)
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    inp = ctx.inp
    check_search_memory(settings, inp.n)
    locked = locked_parts(inp)
    if locked:

        seq = _attempt(inp, locked)
        views = suggestions_for(store, inp, rejoint=ctx.rejoint)
        explanation = lock_explanation(inp, locked) + unlock_lines(views, store.name)
        summary = plan_summary(ctx, seq, settings)
        summary.update(
            explanation=explanation, locked=[int(inp.ids[k]) for k in locked], searched=False,
            suggestions=[v.as_dict() for v in views], proven=True,
        )
        ids = inp.ids
        run_id = PlanRun.save(
            store,
            {**settings.as_dict(), "exact": False},
            summary,
            {"parts": ids, "best": ids[seq]},
            ctx.input_hash,
        )
        return PlanOutcome(run_id, False, explanation, summary)
    t0 = time.perf_counter()
    res = run_search(inp, settings, progress, on_generation)
    best, found_by, proof = res.best, "search", None
    summary = plan_summary(ctx, best, settings)
    suggestions = []
    if not summary["available"]:
        # the search found none: a depth-first walk over removal states may (it also tells
        # when none is within reach, and then the way out of the deadlock is suggested)
        from dspstudio.core.suggest import witness

        (walked, proof), found = _exact_witness(inp, settings), "DP over the removal states"
        if walked is None and proof is None:
            walked, _ = witness(inp, np.random.default_rng(settings.seed), 32)
            found = "depth-first walk over removal states"
        if walked is not None:
            best, found_by = walked, found
            summary = plan_summary(ctx, best, settings)
        else:
            views = suggestions_for(store, inp, rejoint=ctx.rejoint)
            suggestions = [v.as_dict() for v in views]
    seconds = time.perf_counter() - t0
    explanation = [] if summary["available"] else explain_steps(summary)
    if not summary["available"] and proof is not None:  # proven: no order takes them out
        explanation = never_explanation(inp, *proof)
        summary["proven"] = True  # every reachable removal state was tried: no search helps
    if suggestions:
        explanation += unlock_lines(views, store.name)
    summary.update(
        seconds=seconds,
        algorithm=algorithm_name(settings),
        best_iteration=res.best_iteration,
        explanation=explanation,
        searched=True,
        found_by=found_by,
        suggestions=suggestions,
        final_available_rate=float(res.final_available.mean()),
        search_front={"points": len(res.front_X), "evaluations": int(res.front_evaluations),
                      "complete": bool(res.front_complete),
                      "budget": settings.front_evaluations},
    )
    summary["seeded"] = seeded_summary(res.seeds, settings)
    if res.stopped is not None:  # the operator stopped it: this is the best found so far
        it, g = res.stopped
        summary["cancelled"] = {"iteration": it, "generation": g,
                                "iterations": settings.iterations,
                                "generations": settings.generations}
    if summary["available"]:  # the gap to the exact optima, when they are known or cheap

        best_F = np.array(list(summary["objectives"].values()))
        ref = with_seeds(reference(store, ctx, compute=res.seeds is None), res.seeds)
        summary["vs_exact"] = compare(ref, best_F, res.front_F)
    arrays = res.arrays()
    arrays["best"] = best
    for key in ("final_X", "iter_best", "best", "front_X"):
        arrays[key] = inp.ids[arrays[key]]
    arrays["parts"] = inp.ids
    run_id = PlanRun.save(store, {**settings.as_dict(), "exact": False}, summary, arrays,
                          ctx.input_hash)
    return PlanOutcome(run_id, summary["available"], explanation, summary)


def seeded_summary(seeds, settings: PlanSettings) -> dict:
    """What the search started from beside its initialiser: the exact sequences, or why not."""
    if seeds is not None:
        return {"used": True, "sequences": len(seeds.sequences), "states": seeds.states,
                "seconds": seeds.seconds, "fronts": sorted(seeds.fronts),
                "skipped": seeds.skipped}
    most = max(settings.exact_seed_states, settings.exact_optima_states)
    why = ("off (exact_seed_states 0)" if settings.exact_seed_states <= 0 else
           f"more than {most:,} reachable removal states, or none leaves the base part alone")
    return {"used": False, "why": why}


def plan_exact(
    store: Store,
    objective: str = "d",
    settings: PlanSettings | None = None,
    progress: Progress = null_progress,
    max_states: int | None = None,
    echo=None,
) -> PlanOutcome:
    """The exact optimum of one objective ("all": of each, and exact Pareto fronts) over every
    available sequence, by DP over the reachable removal states; stored as a plan run
    (pipeline/exact.py)."""

    return run_exact(store, objective, settings, progress, max_states, echo)


def show(store: Store, run_id: int | None = None) -> Plan:
    """The best plan of a run (the latest by default); its JSON is `dspstudio show --json`."""
    run = PlanRun.load(store, run_id)
    if not run.has_plan:
        raise DspError(f"run {run.id} found no sequence: " + joined(" ", run.explanation))
    extra = run.extra()
    extra["revision"] = run.revision  # the product revision it was planned on
    change = store.revision_change(run.revision)
    if change is not None:  # an earlier revision: its steps keep the names planned with
        extra["revision_change"] = change.as_dict()
    plan = Plan(
        run=run.id,
        sequence=run.sequence,
        names=run.names,
        objectives=run.objectives,
        available=run.available,
        feasible=run.feasible,
        stable=run.stable,
        steps=[_shown_step(st) for st in run.steps],
        explanation=run.explanation,
        stale=store.is_stale(run),
        exact=run.exact,
        robot_simulated=run.robot_simulated,
        # an alternative chosen as the plan (`choose`): the search's best sequence, else None
        search_best=run.search_best,
        extra=extra,
    )
    _add_motions(store, run.steps, plan.stale, plan)
    _add_times(store, plan)
    return plan


def _add_times(store: Store, plan: Plan) -> None:
    """The plan's human time (each human step by its part's task, the workcell's [human]
    seconds: of the simulation's workcell, else the built-in one), its steps by agent and,
    with the robot's time, the total (the robot and the worker take turns at the product):
    `human_seconds`, `robot_steps`, `human_steps`, `total_seconds` in its JSON."""
    from dspstudio.core.robot.workcell import HUMAN_SECONDS

    m = motion_of(store.load_result(MOTION_KIND))
    per_task = {**HUMAN_SECONDS, **(m.human_seconds if m is not None else {})}
    tasks = {r["id"]: r["task"] for r in store.part_table()}
    steps = plan.steps[:-1] if not plan.partial else plan.steps  # the root stays on its jig
    human = [st for st in steps if not st.robot]
    plan.extra["robot_steps"] = len(steps) - len(human)
    plan.extra["human_steps"] = len(human)
    plan.extra["human_seconds"] = float(sum(per_task.get(tasks.get(st.part, "manual"), 0.0)
                                            for st in human))  # fmt: skip
    if plan.extra.get("robot_seconds") is not None:
        plan.extra["total_seconds"] = plan.extra["robot_seconds"] + plan.extra["human_seconds"]


def _shown_step(stored: dict) -> PlanStep:
    """A stored step as shown: its motion index stays in the store (contact, slot and
    trajectory take its place)."""
    return PlanStep(**{k: stored[k] for k in STEP_KEYS},
                    why_human=stored.get("why_human"), robot_tool=stored.get("robot_tool"))


def alternatives(run: Run, limit: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct non-dominated sequences of a plan run (its front, grown by local search; of
    runs stored before it, the final populations'), best sum first (the TUI's alternatives;
    `show_sequence` and `choose` check one of them).

    returns X : (n, N) int part ids in removal order, F : (n, 4) float objectives
    """
    a = run.arrays
    if "front_X" in a and len(a["front_X"]):
        X, F = a["front_X"], a["front_F"]
    elif "final_X" in a and "nondominated" in a:
        keep = a["nondominated"].reshape(-1)
        X = a["final_X"].reshape(-1, a["final_X"].shape[-1])[keep]
        F = a["final_F"].reshape(-1, 4)[keep]
    else:
        return np.zeros((0, 0), dtype=np.int64), np.zeros((0, 4))
    X, first = np.unique(X, axis=0, return_index=True)
    F = F[first]
    order = np.lexsort((F[:, 3], F[:, 2], F[:, 1], F[:, 0], F.sum(1)))[:limit]
    return X[order], F[order]


def show_sequence(store: Store, run_id: int | None, part_ids: list[int]) -> Plan:
    """Another sequence of a plan run (one of its alternatives) as the JSON of `show`: checked
    step by step on the store's present matrices, with its robot motions."""
    run = PlanRun.load(store, run_id)
    refuse_earlier_revision(store, run, "its alternatives checked on the present parts")
    known = {f.name for f in fields(PlanSettings)}
    settings = PlanSettings(**{k: v for k, v in run.settings.items() if k in known})
    checked = check(store, part_ids, settings)
    plan = Plan(
        run=run.id,
        **{k: checked[k] for k in ("sequence", "names", "objectives", "available", "feasible",
                                   "stable", "robot_simulated")},
        steps=[_shown_step(st) for st in checked["steps"]],
        explanation=[] if checked["available"] else explain_steps(checked),
        stale=store.is_stale(run),
        exact=False,
        alternative=True,
    )  # fmt: skip
    _add_motions(store, checked["steps"], plan.stale, plan)
    return plan


CHOSEN_KEYS = ("sequence", "names", "objectives", "available", "feasible", "stable", "steps",
               "robot_simulated", "explanation")


def choose(store: Store, run_id: int | None, part_ids: list[int]) -> Plan:
    """Make another sequence (an alternative) the chosen plan of a run, for `show`, export and
    MCAP; the search's best is kept under `search_best`, and choosing it again restores it.

    Returns the plan as `show` gives it. A stale run is refused: its alternatives were scored
    on matrices that changed since.
    """
    run = PlanRun.load(store, run_id)
    if not run.has_plan:
        raise DspError(f"run {run.id} has no plan to replace")
    refuse_earlier_revision(store, run, "given another chosen sequence")
    if store.is_stale(run):
        raise DspError(f"run {run.id} is stale; plan again before choosing one of its sequences")
    known = {f.name for f in fields(PlanSettings)}
    settings = PlanSettings(**{k: v for k, v in run.settings.items() if k in known})
    summary = dict(run.summary)  # rewritten: the chosen plan's keys, the search's best kept
    best = summary.pop("search_best", None) or {k: summary[k] for k in CHOSEN_KEYS
                                                 if k in summary}  # fmt: skip
    if [int(i) for i in part_ids] == best["sequence"]:
        summary.update(best)  # back to the search's best
    else:
        checked = check(store, [int(i) for i in part_ids], settings)
        summary.update({k: checked[k] for k in CHOSEN_KEYS if k in checked})
        summary["explanation"] = [] if checked["available"] else explain_steps(checked)
        summary["search_best"] = best
    store.set_run_summary(run.id, PlanRun.check_keys(summary))
    return show(store, run.id)


def refuse_earlier_revision(store: Store, run: Run | PlanRun, what: str) -> None:
    """DspError for a run planned on an earlier revision of the product: its part ids name the
    parts of that revision, so nothing but reading it (`show`) makes sense any more."""
    change = store.revision_change(run.revision)
    if change is None:
        return
    raise DspError(
        say(f"run {run.id} was planned on {change.describe()}; its part ids may name other "
            "parts now, so it can be read (",
            Action("show", store.name, options=("--run", str(run.id))),
            f") but not {what}: analyze and plan again (", Action("analyze", store.name),
            ", then ", Action("plan", store.name), ")")
    )


def _add_motions(store: Store, stored_steps: list[dict], stale: bool, plan: Plan) -> None:
    """Contact, slot and trajectory per robot step, when the plan's steps (as stored) used
    motion data still stored and the plan is not stale;
    the tool change before each robot step whose tool differs from the previous robot step's,
    timed from the stored paths to the rack, and then the plan's robot time: `robot_seconds`
    (every robot trajectory and tool change) and `tool_change_seconds` in its JSON."""
    from dspstudio.core.plan import tool_changes
    from dspstudio.core.robot.toolchange import change_seconds

    changes = tool_changes(plan.steps)
    for i, (old, new) in changes.items():
        plan.steps[i].tool_change = {"from": old, "to": new, "seconds": None}
    steps = [st for st in stored_steps if "motion" in st]
    if not steps:
        return
    m = motion_of(store.load_result(MOTION_KIND))
    if m is None or m.input_hash != store.assembly_hash() or stale:
        return
    joints = m.joint_names
    by_part = {st["part"]: st["motion"] for st in steps}
    for st in plan.steps:
        k = by_part.get(st.part)
        if k is None:
            continue
        st.contact, st.slot = m.contact(k), m.slot(k)
        points, times = m.trajectory(k)
        st.trajectory = Trajectory(joints, points.tolist(), times.tolist())
    for i, (old, new) in changes.items():
        plan.steps[i].tool_change["seconds"] = change_seconds(m.arrays, old, new)
    robot = [st for st in plan.steps[:-1] if st.robot]
    timed = [st.tool_change["seconds"] for st in plan.steps if st.tool_change is not None]
    if robot and all(st.trajectory is not None for st in robot) and None not in timed:
        plan.extra["tool_change_seconds"] = float(sum(timed))
        plan.extra["robot_seconds"] = float(sum(st.trajectory.times[-1] for st in robot)
                                            + sum(timed))  # fmt: skip


def runs(store: Store) -> list[dict]:
    """Every stored run, oldest first, in short."""
    out = []
    for r in store.list_runs():
        p = PlanRun(r) if r.kind == PLAN_KIND else None  # the other kinds: experiments
        out.append(
            {
                "run": r.id,
                "kind": r.kind,
                "created": r.created.isoformat(),
                "stale": store.is_stale(r),
                "revision": r.revision,  # the product revision it was planned on
                "settings": r.settings,
                "available": p.available if p is not None else None,
                "objectives": (p.objectives or None) if p is not None else None,
                "seconds": p.seconds if p is not None else None,
            }
        )
    return out


def check(store: Store, part_ids: list[int], settings: PlanSettings | None = None) -> dict:
    """Step-by-step check of a sequence of part ids (every non-ignored part, root last)."""
    settings = settings or PlanSettings()
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    inp = ctx.inp
    pos = {int(i): k for k, i in enumerate(inp.ids)}
    unknown = [i for i in part_ids if i not in pos]
    if unknown:
        raise DspError(
            say(f"unknown or ignored part id(s) {unknown}; list parts ",
                Action("parts", store.name, verb="with"))
        )
    missing = sorted(set(pos) - set(part_ids))
    if missing or len(set(part_ids)) != len(part_ids):
        raise DspError(
            f"the sequence must list every non-ignored part once (missing: {missing}, "
            f"repeated: {sorted({i for i in part_ids if part_ids.count(i) > 1})})"
        )
    seq = np.array([pos[i] for i in part_ids], dtype=np.int64)
    summary = plan_summary(ctx, seq, settings)
    if not summary["available"]:  # when no order works, say how to unlock the product

        views = suggestions_for(store, inp, rejoint=ctx.rejoint)
        summary["suggestions"] = [v.as_dict() for v in views]
        locked = locked_parts(inp)
        summary["unlock"] = (lock_explanation(inp, locked) if locked and views else []) + (
            unlock_lines(views, store.name))
    return summary


def experiment_init(
    store: Store, trials: int = 1000, seed: int = 0, progress: Progress = null_progress
) -> dict[str, dict[str, float]]:
    """Feasible / stable / available rates of every initialiser; stored as an "init" run."""
    from dspstudio.core.experiments import init_rates

    if trials < 1:
        raise DspError("--trials must be at least 1")
    ctx = load_plan_input(store)
    rates = init_rates(ctx.inp, trials, np.random.default_rng(seed), progress=progress)
    store.save_run("init", {"trials": trials, "seed": seed}, {"rates": rates}, {}, ctx.input_hash)
    return rates


def experiment_ablation(
    store: Store,
    settings: PlanSettings | None = None,
    plots: Path | None = None,
    progress: Progress = null_progress,
) -> tuple[list[MethodSummary], list[Path]]:
    """The paper's comparison of methods; stored as an "ablation" run, charts with `plots`."""
    from dspstudio.core.experiments import ablation

    settings = settings or PlanSettings()
    validate_settings(settings)
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    check_search_memory(settings, ctx.inp.n)
    summaries = ablation(ctx.inp, settings, progress)

    ref = reference(store, ctx)
    for m in summaries:  # each method's gap to the exact optima, when known
        m.gap = method_gaps(ref, m.mean)
    arrays = {}
    table = []
    for i, m in enumerate(summaries):
        table.append(method_row(m))
        for key in ("rates_mean", "rates_std", "obj_mean", "obj_std"):
            arrays[f"m{i}_{key}"] = getattr(m, key)
    store.save_run("ablation", settings.as_dict(), {"methods": table}, arrays, ctx.input_hash)
    paths = []
    if plots is not None:
        from dspstudio.core.export.charts import convergence_chart, radar_chart

        plots = Path(plots)
        plots.mkdir(parents=True, exist_ok=True)
        paths.append(radar_chart(summaries, plots / "radar.png"))
        paths.append(convergence_chart(summaries, plots / "convergence.png"))
    return summaries, paths


def method_row(m: MethodSummary) -> dict:
    """One ablation method as plain data."""
    from dspstudio.core.search import algorithm_name

    return {
        "method": m.name,
        "init": m.settings.init,
        "algorithm": algorithm_name(m.settings),
        "objectives": m.settings.objectives,
        "mean": objective_dict(m.mean),
        "std": objective_dict(m.std),
        "available_rate": m.available_rate,
        "final_available_rate": m.final_available_rate,
        "sum": m.total,
        "gap": m.gap,
    }


def run_plan_for_demo(
    store: Store,
    progress: Progress = null_progress,
    settings: PlanSettings | None = None,
) -> Plan:
    """`dspstudio demo`'s planning stage: plan with defaults; the best plan as `show` gives it."""
    settings = settings or PlanSettings()
    outcome = plan(store, settings, progress)
    return show(store, outcome.run_id)


def after_apply(store: Store, view: SuggestionView) -> dict:
    """After the edits: analyse again where labels changed, then `check` the suggested sequence.

    Returns {"available", "checked", "lines"}; `checked` is False when the robot motions must be
    simulated again first (a check needs fresh motions).
    """
    lines = []
    if "analyze" in stale_stages(store):
        rel = load_relations(store, allow_stale=True)
        summary = analyze(store, settings_from_dict(rel.settings))
        lines.append("labels changed, so the matrices were computed again: " + summary.describe())
    if "simulate" in stale_stages(store):
        lines.append(say("the robot motions are stale now (labels or tools changed): ",
                         Action("simulate", store.name, verb="run"), ", then ",
                         Action("plan", store.name)))
        return {"available": False, "checked": False, "lines": lines}
    result = check(store, view.sequence)
    if result["available"]:
        lines.append(say(f"checked: {', '.join(view.names)} is available; plan it ",
                         Action("plan", store.name, verb="with")))
    else:
        failing = [r for st in result["steps"] for r in st["reasons"]]
        lines.append("the suggested sequence is not available after all: " + "; ".join(failing))
    return {"available": bool(result["available"]), "checked": True, "lines": lines}
