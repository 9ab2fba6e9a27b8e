"""Exact optima on a product store: `plan --exact`, and the reference the searches are scored by."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from dspstudio.core.exact import ExactLimit, ExactResult, optimum_over, reachable_states
from dspstudio.core.exact_fronts import MAX_LABELS, all_fronts, score_front
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, OBJECTIVES, PlanSettings
from dspstudio.core.sequence import evaluate
from dspstudio.errors import DspError
from dspstudio.pipeline.plan_input import (
    PlanOutcome,
    load_plan_input,
    lock_explanation,
    locked_parts,
    plan_summary,
)
from dspstudio.pipeline.results import PlanRun, plan_runs
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store

# plan and the ablation compute the optima themselves when the reachable states are this few
AUTO_STATES = 50_000  # a plan computes its gap to the optima itself up to this many states


def plan_exact(
    store: Store,
    objective: str = "d",
    settings: PlanSettings | None = None,
    progress: Progress = null_progress,
    max_states: int | None = None,
    echo: Callable[[str], None] | None = None,
    max_labels: int | None = None,
):
    """The exact optimum of one objective ("all": of each, the exact Pareto front of every pair
    of objectives and of all four, each point with a witness sequence) over every available
    sequence, stored as a plan run; a front needing more than `max_labels` labels is skipped
    with the reason. `echo` gets the reachable-state count before the DP starts; beyond
    `max_states` a DspError (ExactLimit) names the count and the memory, and nothing is stored.
    """

    settings = settings or PlanSettings()
    if objective not in (*OBJECTIVE_KEYS, "all"):
        raise DspError(f"unknown --objective {objective!r}; use d, e, p, a or all")
    letters = "depa" if objective == "all" else objective
    ctx = load_plan_input(store, human_fallback=settings.human_fallback)
    inp = ctx.inp
    t0 = time.perf_counter()
    progress(0, inp.n, "reachable removal states, breadth first")
    st = reachable_states(inp, max_states, progress, objectives=letters)
    if echo is not None:
        echo(f"{st.count:,} reachable removal states ({st.seconds:.1f} s); dynamic programming "
             f"over them for {', '.join(OBJECTIVES[OBJECTIVE_KEYS[c]] for c in letters)}")
    results: dict[str, ExactResult] = {}
    for i, c in enumerate(letters):
        progress(i, len(letters), f"exact optimum of {OBJECTIVES[OBJECTIVE_KEYS[c]]}")
        results[c] = optimum_over(inp, st, c, settings)
    fronts, skipped, witnesses, front_seconds = {}, {}, {}, 0.0
    if objective == "all" and st.complete:
        t1 = time.perf_counter()
        found_fronts, skipped = all_fronts(inp, st, settings, max_labels or MAX_LABELS,
                                           progress)
        front_seconds = time.perf_counter() - t1
        for key, front in found_fronts.items():
            fronts[key] = front.F.tolist()
            witnesses[key] = [[int(inp.ids[k]) for k in q] for q in front.sequences]
    seconds = time.perf_counter() - t0
    progress(1, 1, "done")
    run_settings = {**settings.as_dict(), "exact": True, "objective": objective,
                    "max_states": max_states}
    common = {"exact": True, "objective": objective, "seconds": seconds, "states": st.count,
              "state_layers": st.sizes, "states_seconds": st.seconds}
    found = {c: r for c, r in results.items() if r.sequence is not None}
    if not found:
        locked = locked_parts(inp)
        explanation = (
            lock_explanation(inp, locked)
            if locked
            else [
                "no available sequence: every order leaves a step blocked, unstable or "
                "without a clear robot motion"
            ]
        )
        summary = {"available": False, "explanation": explanation, **common}
        run_id = PlanRun.save(store, run_settings, summary, {"parts": inp.ids}, ctx.input_hash)
        return PlanOutcome(run_id, False, explanation, summary)
    # the plan shown: the optimal sequence of least objective sum among those found
    seqs = np.stack([r.sequence for r in found.values()])
    F = evaluate(inp, seqs, settings).F
    best = seqs[int(np.argmin(F.sum(1)))]
    summary = plan_summary(ctx, best, settings)
    summary.update(
        common,
        optimum=results[letters[0]].value if objective != "all" else None,
        optima={OBJECTIVES[OBJECTIVE_KEYS[c]]: r.value for c, r in results.items()},
        optimal_sequences={OBJECTIVES[OBJECTIVE_KEYS[c]]: [int(inp.ids[k]) for k in r.sequence]
                           for c, r in found.items()},
        fronts=fronts,
        front_sequences=witnesses,
        fronts_seconds=front_seconds,
        fronts_skipped=skipped,
        explanation=[],
        searched=False,
    )
    run_id = PlanRun.save(store, run_settings, summary,
                          {"parts": inp.ids, "best": inp.ids[best]}, ctx.input_hash)
    return PlanOutcome(run_id, True, [], summary)


def reference(store: Store, ctx, compute: bool = True) -> dict | None:
    """The exact optima (and fronts) known for the product as it is now: from its exact runs
    of the same input, else computed here when it has at most AUTO_STATES reachable states.

    {"optima": {objective: value}, "fronts": {pair: [[x, y], ...]}, "source": str}, or None.
    """
    optima: dict[str, float] = {}
    fronts: dict[str, list] = {}
    source = None
    for run in plan_runs(store):
        if not run.exact or run.input_hash != ctx.input_hash or not run.available:
            continue
        if run.optima:
            optima.update(run.optima)
            fronts.update(run.fronts)
        elif run.optimum is not None and run.objective in OBJECTIVE_KEYS:
            optima[OBJECTIVES[OBJECTIVE_KEYS[run.objective]]] = run.optimum
        source = f"exact run {run.id}"
    if len(optima) < 4 and compute:
        inp = ctx.inp
        try:
            st = reachable_states(inp, AUTO_STATES)
        except ExactLimit:
            st = None
        if st is not None and st.complete:
            for c in "depa":
                r = optimum_over(inp, st, c)
                if r.value is not None:
                    optima[OBJECTIVES[OBJECTIVE_KEYS[c]]] = r.value
            source = f"computed over {st.count:,} reachable states"
    if not optima:
        return None
    return {"optima": optima, "fronts": fronts, "source": source}


def with_seeds(ref: dict | None, seeds) -> dict | None:
    """The reference with what a seeded search computed (optima, pairwise fronts) where the
    stored exact runs do not give it."""
    if seeds is None:
        return ref
    ref = ref or {"optima": {}, "fronts": {}, "source": None}
    optima = {**seeds.optima, **ref["optima"]}
    fronts = {**{k: F.tolist() for k, F in seeds.fronts.items()}, **(ref.get("fronts") or {})}
    source = ref["source"] or f"computed for the search's seeds over {seeds.states:,} states"
    return {"optima": optima, "fronts": fronts, "source": source}


def compare(ref: dict | None, best_F: np.ndarray, front_F: np.ndarray | None = None
            ) -> dict | None:
    """A searched plan against the exact reference: its gap per objective and, where an exact
    front is known, how the search's front scores against it.

    best_F : (4,); front_F : (n, 4) the objectives of the search's front (available sequences)
    """
    if ref is None:
        return None
    out = {
        "optima": ref["optima"],
        "gap": {name: float(best_F[i]) - ref["optima"][name]
                for i, name in enumerate(OBJECTIVES) if name in ref["optima"]},
        "source": ref["source"],
    }
    if front_F is None:
        return out
    F = np.asarray(front_F, dtype=float).reshape(-1, 4)
    if len(F):  # the best of each objective anywhere on the front
        best = {name: float(F[:, i].min()) for i, name in enumerate(OBJECTIVES)}
        out["front_best"] = best
        out["front_gap"] = {name: best[name] - ref["optima"][name]
                            for name in OBJECTIVES if name in ref["optima"]}
    if ref.get("fronts"):
        out["fronts"] = {
            key: score_front(np.asarray(pts, dtype=float).reshape(-1, len(key)),
                             F[:, [OBJECTIVE_KEYS[c] for c in key]])
            for key, pts in ref["fronts"].items()
        }
    return out


def method_gaps(ref: dict | None, mean: np.ndarray) -> dict[str, float] | None:
    """An ablation method's mean best objectives minus the exact optima (None: none known)."""
    if ref is None:
        return None
    return {name: float(mean[i]) - ref["optima"][name]
            for i, name in enumerate(OBJECTIVES) if name in ref["optima"]}
