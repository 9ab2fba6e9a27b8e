"""Selective plans on a product store: free the target parts with the fewest removals."""

from __future__ import annotations

import time

import numpy as np

from dspstudio.advice import Action, Option, say
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.selective import (
    SelectiveSettings,
    padded,
    partial_objectives,
    shortest_partial,
)
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.errors import DspError
from dspstudio.pipeline.plan_input import (
    PlanContext,
    PlanOutcome,
    load_plan_input,
    lock_explanation,
    locked_parts,
    objective_dict,
    plan_steps,
)
from dspstudio.pipeline.planning import check_search_memory
from dspstudio.pipeline.product import select_parts
from dspstudio.pipeline.results import PlanRun
from dspstudio.pipeline.suggest import suggestions_for, unlock_lines
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store


def resolve_targets(store: Store, inp: PlanInput, selectors: list[str] | None) -> list[int]:
    """Indices into `inp` of the target parts: ids, names or globs, by default the parts
    labelled value; DspError for the root, an ignored part or no target at all."""

    name = store.name
    pos = {int(i): k for k, i in enumerate(inp.ids)}
    if not selectors:
        chosen = np.flatnonzero(inp.value).tolist()
        if not chosen:
            raise DspError(
                say(f"{name} has no part labelled value to free; name the targets ",
                    Option("with --target PART", "in the targets field"),
                    " (an id, a name or a glob) or label one ",
                    Action("label", name, ("PART",), ("--value",), verb="with"))
            )
        return chosen
    ids = select_parts(store, selectors)
    out = []
    for i in ids:
        if i not in pos:
            row = next(r for r in store.part_table() if r["id"] == i)
            raise DspError(
                say(f"{row['name']} is left out of the plan (ignored or set in its host for "
                    "good); clear it ",
                    Action("label", name, (row["name"],), ("--no-ignore",), verb="with"),
                    " or pick another target")
            )
        if pos[i] == inp.root:
            raise DspError(
                say(f"{inp.names[pos[i]]} is the root (the base, fixed in the jig and removed "
                    "last), so no partial plan frees it: plan the whole product (",
                    Action("plan", name), ") or make another part the base (",
                    Action("label", name, ("PART",), ("--base",)), ")")
            )
        out.append(pos[i])
    return out


def partial_summary(ctx: PlanContext, steps: np.ndarray, targets: list[int],
                    settings: PlanSettings) -> dict:
    """The plan dict of a partial sequence (indices): steps checked, objectives of the steps
    taken, the targets and the parts left assembled."""
    inp = ctx.inp
    steps = np.asarray(steps, dtype=np.int64)
    L = len(steps)
    full = padded(inp, steps)
    checked = [st.to_json() for st in plan_steps(ctx, full, settings)[:L]]
    ev = evaluate(inp, full[None, :], settings)
    feasible = bool((ev.order_ok & ev.motion_ok)[0, :L].all())
    stable = bool(ev.stable_ok[0, :L].all())
    freed = set(steps.tolist())
    missing = [k for k in targets if k not in freed]
    available = feasible and stable and not missing
    F = partial_objectives(inp, steps[None, :])[0] if L else np.zeros(4)
    if not available:
        F = np.ones(4)
    left = [int(k) for k in full[L:]]
    return {
        "sequence": [int(inp.ids[k]) for k in steps],
        "names": [inp.names[k] for k in steps],
        "objectives": objective_dict(F),
        "available": available,
        "feasible": feasible,
        "stable": stable,
        "steps": checked,
        "robot_simulated": inp.motion is not None,
        "partial": True,
        "targets": [int(inp.ids[k]) for k in targets],
        "target_names": [inp.names[k] for k in targets],
        "not_freed": [int(inp.ids[k]) for k in missing],
        "left": [int(inp.ids[k]) for k in left],
        "left_names": [inp.names[k] for k in left],
    }


def plan_selective(
    store: Store,
    targets: list[str] | None = None,
    settings: PlanSettings | None = None,
    selective: SelectiveSettings | None = None,
    progress: Progress = null_progress,
) -> PlanOutcome:
    """The shortest available partial sequence that frees every target (exact breadth-first
    search over removal states, a genetic search above its state limit), stored as a plan run."""
    settings = settings or PlanSettings()
    selective = selective or SelectiveSettings(seed=settings.seed)
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    inp = ctx.inp
    check_search_memory(settings, inp.n)
    chosen = resolve_targets(store, inp, targets)
    names = ", ".join(inp.names[k] for k in chosen)
    progress(0, 1, f"selective plan for {names}")
    t0 = time.perf_counter()
    res = shortest_partial(inp, chosen, selective)
    seconds = time.perf_counter() - t0
    progress(1, 1, "done")
    run_settings = {**settings.as_dict(), "exact": False, "selective": True,
                    "targets": [int(inp.ids[k]) for k in chosen], **{
                        f"selective_{k}": v for k, v in selective.as_dict().items()}}
    info = {"seconds": seconds, "states": res.states, "compared": res.compared,
            "exact_search": res.exact, "found_by": res.method, "searched": True}
    if res.sequence is None:
        explanation = explain_unfreed(store, inp, chosen, res.never)
        summary = {"available": False, "partial": True, "explanation": explanation,
                   "targets": run_settings["targets"],
                   "target_names": [inp.names[k] for k in chosen],
                   "not_freed": [int(inp.ids[k]) for k in res.never], **info}
        run_id = PlanRun.save(store, run_settings, summary, {"parts": inp.ids},
                              ctx.input_hash)
        return PlanOutcome(run_id, False, explanation, summary)
    summary = partial_summary(ctx, res.sequence, chosen, settings)
    summary.update(info, explanation=[])
    arrays = {"parts": inp.ids, "best": inp.ids[res.sequence]}
    run_id = PlanRun.save(store, run_settings, summary, arrays, ctx.input_hash)
    return PlanOutcome(run_id, summary["available"], [], summary)


def explain_unfreed(store: Store, inp: PlanInput, targets: list[int],
                    never: list[int]) -> list[str]:
    """Why the targets cannot be freed, and the deadlock suggestions that unlock them."""

    which = ", ".join(inp.names[k] for k in never)
    locked = locked_parts(inp)
    lines = []
    if set(never) & set(locked):
        lines.append(f"no partial sequence frees {which}: it is locked in with the parts that "
                     "never come out")
        lines += lock_explanation(inp, locked)
    else:
        lines.append(f"no partial sequence frees {which}: every order of the parts around it "
                     "leaves a step that touches none of the remaining parts, is blocked, or has "
                     "no clear robot motion")
    lines += unlock_lines(suggestions_for(store, inp), store.name)
    return lines


def check_partial(store: Store, part_ids: list[int], targets: list[str] | None = None,
                  settings: PlanSettings | None = None) -> dict:
    """Step-by-step check of a partial sequence of part ids (the root not among them); with
    targets, it is available only when it frees them all."""
    settings = settings or PlanSettings()
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    inp = ctx.inp
    pos = {int(i): k for k, i in enumerate(inp.ids)}
    unknown = [i for i in part_ids if i not in pos]
    if unknown:
        raise DspError(say(f"unknown or ignored part id(s) {unknown}; list parts ",
                           Action("parts", store.name, verb="with")))
    if len(set(part_ids)) != len(part_ids):
        raise DspError("a part is listed twice in the sequence")
    steps = np.array([pos[i] for i in part_ids], dtype=np.int64)
    if inp.root in steps.tolist():
        raise DspError(f"the root part {inp.names[inp.root]} stays in a partial sequence; leave "
                       "it out (or check a full sequence without --partial)")
    chosen = resolve_targets(store, inp, targets) if targets else []
    summary = partial_summary(ctx, steps, chosen, settings)
    if summary["not_freed"]:
        summary["explanation"] = ["the sequence does not free "
                                  + ", ".join(inp.names[pos[i]] for i in summary["not_freed"])]
    return summary
