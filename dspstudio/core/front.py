"""Pareto local search on a search's front: the non-dominated sequences it ended with (and the
exact seeds it started from), grown by their neighbours until no neighbour is new to the front
or a budget is spent.

NSGA-III keeps a population of `population` sequences; a many-objective front can hold more
points than that (292 on a generated 36-part product against a population of 100), and those
between the reference directions are rarely met by mutation. Pareto local search (Paquete and
Stuetzle) closes that gap: every sequence of the front has its neighbours evaluated (insertions
first, then moves of two-part segments, reversed or not, then each run of same-tool steps moved
whole), a neighbour that no front member dominates joins the front and drops the members it
dominates, and the search goes on from the new members. It is deterministic (sorted fronts,
fixed move order: the run's seed decides the search, this adds no draws) and bounded by
`settings.front_evaluations` sequences.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dspstudio.core.exact_fronts import nondominated
from dspstudio.core.local import neighbours, segment_moves, tool_block_moves
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.progress import Cancelled, Progress, null_progress

# the neighbourhoods, explored in this order: segment moves of up to 1 and 2 genes, then each
# run of same-tool steps moved whole (a tool group: the moves that change efficiency most)
LEVELS: tuple[int | str, ...] = (1, 2, "blocks")
_BATCH = 200_000  # neighbours evaluated (and merged into the front) at a time


@dataclass
class Front:
    """The non-dominated available sequences found: X (n, N) int in PlanInput order, F (n, 4)
    their objectives (non-dominated in the searched ones, each value once), sorted by F."""

    X: np.ndarray
    F: np.ndarray
    evaluations: int  # neighbours evaluated by the local search
    complete: bool  # every member's neighbourhoods were explored within the budget
    stopped: bool = False  # the operator stopped it (a Cancelled from its progress)


@lru_cache(maxsize=16)
def level_moves(L: int, level: int) -> np.ndarray:
    """The position permutations of neighbourhood `level` over L genes: the segment moves of
    length up to `level` that no lower level holds."""
    P = segment_moves(L, level)
    if level == LEVELS[0]:
        return P
    lower = {row.tobytes() for row in segment_moves(L, level - 1)}
    return P[[row.tobytes() not in lower for row in P]]


def front_of(X: np.ndarray, F: np.ndarray, obj: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The rows of (X, F) non-dominated in the objectives `obj`, equal objective rows once,
    sorted by F then X (a fixed order whatever order they came in)."""
    if not len(X):
        return X, F
    order = np.lexsort([*(X[:, j] for j in range(X.shape[1] - 1, -1, -1)),
                        *(F[:, j] for j in range(3, -1, -1))])
    X, F = X[order], F[order]  # of equal rows the first (least X) is the one kept
    keep = np.sort(nondominated(np.zeros(len(F), dtype=np.int64), np.round(F[:, obj], 12)))
    return X[keep], F[keep]


def _dominated_by(A: np.ndarray, B: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(len(B),) bool: rows of B weakly dominated by some row of A (all minimised)."""
    out = np.zeros(len(B), dtype=bool)
    for a in range(0, len(B), chunk):
        b = B[a : a + chunk]
        out[a : a + chunk] = (A[None, :, :] <= b[:, None, :] + 1e-12).all(2).any(1)
    return out


def neighbourhood(inp: PlanInput, x: np.ndarray, level: int | str) -> np.ndarray:
    """(M, N) the neighbours of x in neighbourhood `level`: segment moves of up to `level`
    genes not in a lower level, or ("blocks") each run of same-tool steps moved whole."""
    if level == "blocks":
        return tool_block_moves(x, inp.tool_code)
    return neighbours(x, level_moves(inp.n - 1, level))


def pareto_local_search(
    inp: PlanInput, X: np.ndarray, F: np.ndarray, available: np.ndarray,
    settings: PlanSettings, progress: Progress = null_progress,
) -> Front:
    """The front of the available rows of X (n, N) with objectives F (n, 4), grown by Pareto
    local search within `settings.front_evaluations` neighbours (0: the front as it is).
    `progress` hears of each batch; a Cancelled it raises ends the search with the front so
    far (`stopped`)."""
    obj = settings.objective_indices()
    X, F = front_of(np.asarray(X, dtype=np.int64)[available], np.asarray(F)[available], obj)
    budget, spent = settings.front_evaluations, 0
    if budget <= 0:  # the front as it is
        return Front(X, F, 0, not len(X))
    explored: list[set[bytes]] = [set() for _ in LEVELS]
    while len(X):
        # the lowest neighbourhood with members not explored in it yet
        todos = [[i for i in range(len(X)) if X[i].tobytes() not in done] for done in explored]
        at = next((k for k, todo in enumerate(todos) if todo), None)
        if at is None:
            return Front(X, F, spent, True)  # every neighbourhood of every member explored
        todo, done = todos[at], explored[at]
        batch, size = [], 0
        for n, i in enumerate(todo):
            Y = neighbourhood(inp, X[i], LEVELS[at])
            if spent + size + len(Y) > budget:
                if not batch:
                    return Front(X, F, spent, False)
                break
            batch.append((i, Y))
            size += len(Y)
            if size >= _BATCH and n + 1 < len(todo):
                break  # evaluated and merged before the next members' neighbours
        done.update(X[i].tobytes() for i, _ in batch)
        spent += size
        if not size:
            continue
        try:
            progress(spent, budget, f"local search on the front: {len(X)} sequences, "
                                    f"{spent:,} neighbours")
        except Cancelled as stop:
            if not stop.keep_best:
                raise
            return Front(X, F, spent, False, stopped=True)
        Y = np.unique(np.concatenate([y for _, y in batch]), axis=0)
        ev = evaluate(inp, Y, settings)
        Y, YF = Y[ev.available], ev.F[ev.available]
        new = ~_dominated_by(F[:, obj], YF[:, obj])
        if new.any():  # the front changed: its unexplored members are listed again
            X, F = front_of(np.concatenate([X, Y[new]]), np.concatenate([F, YF[new]]), obj)
    return Front(X, F, spent, True)
