"""Sequence search on pymoo: the vectorised Problem, NSGA-III / NSGA-II / GA runs, statistics."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from math import comb

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.moo.nsga3 import (
    NSGA3,
    HyperplaneNormalization,
    associate_to_niches,
    calc_niche_count,
    niching,
)
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.core.sampling import Sampling
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
from pymoo.util.ref_dirs import get_reference_directions

from dspstudio.advice import Option, say
from dspstudio.core.ccg import initialise
from dspstudio.core.exact_fronts import SearchSeeds, search_seeds
from dspstudio.core.front import pareto_local_search
from dspstudio.core.local import polish
from dspstudio.core.operators import (
    BreakJoinMutation,
    ChainedMutation,
    CutPasteMutation,
    OrderCrossover,
    SwapMutation,
)
from dspstudio.core.operators.crossover import ox_pairs
from dspstudio.core.parallel import default_workers, run_chunks
from dspstudio.core.plan_settings import ALGORITHMS, PlanSettings
from dspstudio.core.sequence import Evaluation, PlanInput, evaluate
from dspstudio.errors import DspError
from dspstudio.progress import Cancelled, Progress, null_progress

RATE_NAMES = ("feasible", "stable", "available")


class DisassemblyProblem(Problem):
    """The whole population in one call: F = the searched objectives, G = failing steps."""

    def __init__(self, inp: PlanInput, settings: PlanSettings) -> None:
        self.inp = inp
        self.settings = settings
        self.obj = settings.objective_indices()
        super().__init__(
            n_var=inp.n, n_obj=len(self.obj), n_ieq_constr=1, xl=0, xu=inp.n - 1, vtype=int
        )

    def _evaluate(self, X, out, *args, **kwargs):
        ev = evaluate(self.inp, np.asarray(X, dtype=np.int64), self.settings)
        out["F"] = ev.F[:, self.obj]
        out["G"] = ev.cv[:, None].astype(float)
        # kept on each individual (pymoo sets every key of `out`) for per-generation statistics
        out["F4"] = ev.F
        out["flags"] = np.stack([ev.feasible, ev.stable, ev.available], axis=1).astype(float)


class InitialSampling(Sampling):
    """pymoo sampling by one of our initialisers, from pymoo's seeded generator."""

    def __init__(self, inp: PlanInput, method: str, settings: PlanSettings,
                 seeds: np.ndarray | None = None) -> None:
        super().__init__()
        self.inp, self.method, self.settings, self.seeds = inp, method, settings, seeds

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        return initialise(self.inp, self.method, n_samples, random_state, self.settings,
                          self.seeds)


def _row_keys(X: np.ndarray) -> list[bytes]:
    X = np.ascontiguousarray(X, dtype=np.int64)
    return [r.tobytes() for r in X]


class ArrayMating:
    """Mixin for pymoo's genetic algorithms: selection, crossover, mutation and duplicate
    elimination on whole numpy arrays instead of per-individual objects (the per-generation
    overhead of pymoo's Population machinery dominated the run time). The tournament rules are
    pymoo's: NSGA-III compares by constraint violation, then at random; NSGA-II by violation,
    then rank, then crowding. Survival stays pymoo's."""

    tournament = "cv_random"

    def _tournament(self, pop: Population, n: int, rng: np.random.Generator) -> np.ndarray:
        cv = pop.get("CV")[:, 0]
        if self.tournament != "cv_rank_crowding":
            return cv_random_tournament(cv)(n, rng)
        P = rng.integers(0, len(pop), (n, 2))
        a, b = P[:, 0], P[:, 1]
        key = pop.get("rank").astype(float)
        second = -pop.get("crowding").astype(float)
        pick_a = np.where(
            (cv[a] > 0) | (cv[b] > 0),
            np.where(cv[a] == cv[b], rng.random(n) < 0.5, cv[a] < cv[b]),
            np.where(key[a] == key[b], second[a] < second[b], key[a] < key[b]),
        )
        return np.where(pick_a, a, b)

    def _infill(self):
        pop = self.pop
        Xoff = mate(
            pop.get("X").astype(np.int64),
            lambda n, rng: self._tournament(pop, n, rng),
            self.n_offsprings,
            self.mating.crossover,
            self.mating.mutation,
            self.problem,
            self.random_state,
        )
        if not len(Xoff):
            self.termination.force_termination = True
            return None
        return Population.new("X", Xoff)


def mate(X: np.ndarray, pick, want: int, crossover, mutation, problem, rng) -> np.ndarray:
    """Offspring of population X (n, N): parents by `pick(n, rng) -> (n,) indices`, crossover
    and mutation at their rates, rows already in X or among the offspring dropped; like pymoo's
    mating, it tries again while duplicates leave it short. Returns (<= want, N) int."""
    seen = set(_row_keys(X))
    out: list[np.ndarray] = []
    n_out = 0
    for _ in range(problem.settings.mating_retries):
        n_mat = (want - n_out + 1) // 2 + 1
        parents = pick(2 * n_mat, rng).reshape(2, n_mat)
        X2 = X[parents]  # (2, n_mat, N)
        cross = rng.random(n_mat) < float(crossover.prob.value)
        Q = X2.copy()
        if cross.any():
            Q[:, cross] = crossover._do(problem, X2[:, cross], random_state=rng)
        off = Q.reshape(-1, X.shape[1])
        off = mutation._do(problem, off, random_state=rng)
        keep = _unique_rows(off, seen)
        out.append(off[keep])
        n_out += len(keep)
        if n_out >= want:
            break
    return np.concatenate(out)[:want]


def cv_random_tournament(cv: np.ndarray):
    """pymoo NSGA-III's binary tournament as `pick`: lower violation wins, else a coin flip
    (the draws in pymoo's order: pairs, then one key per individual, then the coins)."""

    def pick(n: int, rng: np.random.Generator) -> np.ndarray:
        P = rng.integers(0, len(cv), (n, 2))
        a, b = P[:, 0], P[:, 1]
        key = rng.random(len(cv))
        pick_a = np.where(
            (cv[a] > 0) | (cv[b] > 0),
            np.where(cv[a] == cv[b], rng.random(n) < 0.5, cv[a] < cv[b]),
            np.where(key[a] == key[b], rng.random(n) < 0.5, key[a] < key[b]),
        )
        return np.where(pick_a, a, b)

    return pick


def nsga3_survival(F: np.ndarray, cv: np.ndarray, n_survive: int, ref_dirs: np.ndarray,
                   norm: HyperplaneNormalization, rng: np.random.Generator) -> np.ndarray:
    """Indices of the survivors, in pymoo's order: its ReferenceDirectionSurvival on arrays
    (feasible rows by non-dominated fronts and niching on the reference directions, then the
    infeasible ones by violation), the same draws from `rng`. F : (n, n_obj), cv : (n,)."""
    n_survive = min(n_survive, len(F))
    feas = np.where(cv <= 0)[0]
    infeas = np.where(~(cv <= 0))[0]
    infeas = infeas[np.argsort(cv[infeas])]
    survivors = np.zeros(0, dtype=np.int64)
    if len(feas):
        survivors = feas[_nsga3_feasible(F[feas], min(len(feas), n_survive), ref_dirs, norm, rng)]
    n_remaining = n_survive - len(survivors)
    if n_remaining > 0:
        survivors = np.concatenate([survivors, infeas[:n_remaining]])
    return survivors


def _nsga3_feasible(F, n_survive, ref_dirs, norm, rng) -> np.ndarray:
    fronts, _rank = NonDominatedSorting().do(F, return_rank=True, n_stop_if_ranked=n_survive)
    norm.update(F, nds=fronts[0])
    I = np.concatenate(fronts)  # noqa: E741
    F = F[I]
    starts = np.cumsum([0] + [len(f) for f in fronts])
    fronts = [np.arange(starts[i], starts[i + 1]) for i in range(len(fronts))]
    niche, dist, _ = associate_to_niches(F, ref_dirs, norm.ideal_point, norm.nadir_point)
    if len(F) <= n_survive:
        return I
    last = fronts[-1]
    if len(fronts) == 1:
        until_last = np.array([], dtype=int)
        count = np.zeros(len(ref_dirs), dtype=int)
        n_remaining = n_survive
    else:
        until_last = np.concatenate(fronts[:-1])
        count = calc_niche_count(len(ref_dirs), niche[until_last])
        n_remaining = n_survive - len(until_last)
    S = niching(np.empty(len(last)), n_remaining, count, niche[last], dist[last],
                random_state=rng)
    return I[np.concatenate((until_last, last[S])).astype(np.int64)]


class SeqNSGA3(ArrayMating, NSGA3):
    tournament = "cv_random"


class SeqNSGA2(ArrayMating, NSGA2):
    tournament = "cv_rank_crowding"


class PermutationDuplicates:
    """Duplicate elimination for integer sequences by exact row equality (hash of rows)."""

    def do(self, pop, *args, return_indices=False, to_itself=True):
        X = pop.get("X").astype(np.int64)
        seen = {k for a in args if a is not None and len(a) for k in _row_keys(a.get("X"))}
        keep = np.zeros(len(pop), dtype=bool)
        if to_itself:
            keep[_unique_rows(X, seen)] = True
        else:
            keep[:] = [key not in seen for key in _row_keys(X)]
        if return_indices:
            return pop[keep], np.flatnonzero(keep), np.flatnonzero(~keep)
        return pop[keep]


def das_dennis(n_obj: int, pop_size: int, max_partitions: int) -> np.ndarray:
    """Das-Dennis reference directions, as many partitions as fit in the population."""
    p = max(1, max_partitions)
    while p > 1 and comb(p + n_obj - 1, n_obj - 1) > pop_size:
        p -= 1
    return get_reference_directions("das-dennis", n_obj, n_partitions=p)


def mutations(settings: PlanSettings) -> ChainedMutation:
    """Swap, cut-and-paste and break-and-join in turn, each at its rate of the settings."""
    return ChainedMutation(
        [
            SwapMutation(prob=settings.mutation_rate),
            CutPasteMutation(prob=settings.cut_paste_rate),
            BreakJoinMutation(prob=settings.break_join_rate),
        ]
    )


def make_algorithm(inp: PlanInput, settings: PlanSettings, seeds: np.ndarray | None = None):
    """The pymoo algorithm of the settings: NSGA-III, NSGA-II, or GA for a single objective;
    its initial population starts with `seeds`."""
    if settings.algorithm not in ALGORITHMS:
        raise DspError(
            f"unknown algorithm {settings.algorithm!r}; use one of {', '.join(ALGORITHMS)}"
        )
    if settings.population < 4:
        raise DspError(say("population must be at least 4; ",
                           Option("pass --population 4", "give the population field 4"),
                           " or more"))
    kw = dict(
        pop_size=settings.population,
        sampling=InitialSampling(inp, settings.init, settings, seeds),
        crossover=OrderCrossover(prob=settings.crossover_rate),
        mutation=mutations(settings),
        eliminate_duplicates=PermutationDuplicates(),
    )
    n_obj = len(settings.objective_indices())
    if n_obj == 1:
        raise ValueError("a single objective runs on run_ga_iteration, not a pymoo algorithm")
    if settings.algorithm == "nsga2":
        return SeqNSGA2(**kw)
    ref = das_dennis(n_obj, settings.population, settings.das_dennis_partitions)
    return SeqNSGA3(ref_dirs=ref, **kw)


def algorithm_name(settings: PlanSettings) -> str:
    """What actually runs: "ga" for a single objective, else the settings' algorithm."""
    return "ga" if len(settings.objective_indices()) == 1 else settings.algorithm


@dataclass
class SearchResult:
    """All iterations of one search.

    rates    : (T_i, T_g, 3) float, feasible / stable / available share of each generation
    obj_mean : (T_i, T_g, 4) float, population mean of each objective (1 for unavailable)
    obj_std  : (T_i, T_g, 4) float
    final_X  : (T_i, pop, N) int, final populations (indices in PlanInput order)
    final_F  : (T_i, pop, 4) float, all four objectives of the final populations
    final_available : (T_i, pop) bool
    nondominated : (T_i, pop) bool, available and non-dominated in the searched objectives
    iter_best : (T_i, N) int, best sequence of each iteration; iter_best_F : (T_i, 4)
    iter_best_available : (T_i,) bool
    best : (N,) int, best sequence overall (of the front, when its local search found a better
        one than every iteration's best); best_F : (4,); best_iteration : int
    front_X : (n, N) int, the non-dominated available sequences of all final populations and
        the exact seeds, grown by Pareto local search (core/front.py); front_F : (n, 4)
    front_evaluations : neighbours that local search evaluated; front_complete : whether it
        explored every member's neighbourhoods within its budget
    """

    rates: np.ndarray
    obj_mean: np.ndarray
    obj_std: np.ndarray
    final_X: np.ndarray
    final_F: np.ndarray
    final_available: np.ndarray
    nondominated: np.ndarray
    iter_best: np.ndarray
    iter_best_F: np.ndarray
    iter_best_available: np.ndarray
    best: np.ndarray
    best_F: np.ndarray
    best_available: bool
    best_iteration: int
    front_X: np.ndarray
    front_F: np.ndarray
    front_evaluations: int
    front_complete: bool
    seeds: SearchSeeds | None = None  # the exact sequences it started from, if any
    # (iteration, generation), both from 1, where the operator stopped it; None: it ran through
    stopped: tuple[int, int] | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array, by name, for the store."""
        return {k: np.asarray(v) for k, v in self.__dict__.items()
                if k not in ("seeds", "stopped")}


def best_index(F: np.ndarray, available: np.ndarray, obj: list[int]) -> int:
    """Index of the best row: available first, then the lowest sum of the searched objectives,
    ties broken by f_d, f_e, f_p, f_a. F : (n, 4) float, available : (n,) bool.
    """
    total = F[:, obj].sum(1)
    keys = [F[:, 3], F[:, 2], F[:, 1], F[:, 0], np.round(total, 12), ~available]
    return int(np.lexsort(keys)[0])


@dataclass
class IterationResult:
    """One iteration: per-generation statistics and its final population (see SearchResult)."""

    rates: np.ndarray
    obj_mean: np.ndarray
    obj_std: np.ndarray
    X: np.ndarray
    F: np.ndarray
    available: np.ndarray


def run_iteration(
    inp: PlanInput,
    settings: PlanSettings,
    seed: int,
    progress: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    seeds: np.ndarray | None = None,
) -> IterationResult:
    """One independent run of T_g generations from pymoo seed `seed`; `progress(g, rates,
    means)` after generation g (1-based). The initial population starts with the sequences
    `seeds` (exact optima and front points), and the final one keeps each searched objective's
    best of them unless it found better."""
    if algorithm_name(settings) == "ga":
        res = run_ga_iteration(inp, settings, seed, progress, seeds)
    else:
        if settings.algorithm == "nsga3":
            res = run_nsga3_iteration(inp, settings, seed, progress, seeds)
        else:
            res = run_pymoo_iteration(inp, settings, seed, progress, seeds)
        res = polish_extremes(inp, settings, res)
    return keep_seeded_optima(inp, settings, res, seeds)


def keep_seeded_optima(
    inp: PlanInput, settings: PlanSettings, res: IterationResult, seeds: np.ndarray | None
) -> IterationResult:
    """The final population with, for each searched objective, a sequence at least as good as
    the best seed: where survival lost it, the seed takes the place of a dominated or
    unavailable row (the last in survival order), else of the worst in that objective."""
    if seeds is None or not len(seeds):
        return res
    ev = evaluate(inp, np.asarray(seeds, dtype=np.int64), settings)
    if not ev.available.any():
        return res
    X, F, A = res.X.copy(), res.F.copy(), res.available.copy()
    obj = settings.objective_indices()
    fixed: set[int] = set()
    for j in obj:
        s = int(np.flatnonzero(ev.available)[np.argmin(ev.F[ev.available, j])])
        have = F[A, j].min() if A.any() else np.inf
        if have <= ev.F[s, j] + 1e-12:
            fixed.add(int(np.flatnonzero(A)[np.argmin(F[A, j])]))
            continue
        spare = [k for k in np.flatnonzero(~nondominated(F, A, obj))[::-1] if k not in fixed]
        r = spare[0] if spare else int(np.argmax(F[:, j]))
        X[r], F[r], A[r] = seeds[s], ev.F[s], True
        fixed.add(r)
    return IterationResult(res.rates, res.obj_mean, res.obj_std, X, F, A)


def polish_extremes(
    inp: PlanInput, settings: PlanSettings, res: IterationResult
) -> IterationResult:
    """The final population with the best available sequence of each searched objective
    improved by descent (core/local.py), unless `settings.polish` is "none". An improved
    sequence new to the population replaces a dominated or unavailable one (the last in survival
    order), else the sequence it came from; the per-generation statistics stay the search's."""
    if settings.polish == "none" or not res.available.any():
        return res
    X, F, A = res.X.copy(), res.F.copy(), res.available.copy()
    obj = settings.objective_indices()
    seen = set(_row_keys(X))
    fixed: set[int] = set()  # rows holding a polished sequence or the best of an objective
    for j in obj:
        i = int(np.flatnonzero(A)[np.argmin(F[A, j])])
        fixed.add(i)
        y, v, _ = polish(inp, X[i], j, settings, escape=False)
        key = y.tobytes()
        if v >= F[i, j] or key in seen:
            continue
        spare = np.flatnonzero(~nondominated(F, A, obj))
        spare = [k for k in spare[::-1] if k not in fixed]
        r = spare[0] if spare else i
        ev = evaluate(inp, y[None], settings)
        X[r], F[r], A[r] = y, ev.F[0], ev.available[0]
        seen.add(key)
        fixed.add(r)
    return IterationResult(res.rates, res.obj_mean, res.obj_std, X, F, A)


def run_pymoo_iteration(
    inp: PlanInput,
    settings: PlanSettings,
    seed: int,
    progress: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    seeds: np.ndarray | None = None,
) -> IterationResult:
    """One iteration on pymoo's own loop (NSGA-II; NSGA-III before run_nsga3_iteration, kept as
    its reference in the tests and the benchmark)."""
    Tg, pop = settings.generations, settings.population
    rates, mean, std = np.zeros((Tg, 3)), np.zeros((Tg, 4)), np.zeros((Tg, 4))
    alg = make_algorithm(inp, settings, seeds)
    alg.setup(DisassemblyProblem(inp, settings), termination=("n_gen", Tg), seed=int(seed))
    g = 0
    while alg.has_next() and g < Tg:
        alg.next()
        F4, flags = alg.pop.get("F4", "flags")
        rates[g], mean[g], std[g] = flags.mean(0), F4.mean(0), F4.std(0)
        g += 1
        if progress is not None:
            try:
                progress(g, rates[g - 1], mean[g - 1])
            except Cancelled as stop:
                X = alg.pop.get("X").astype(np.int64)
                raise _cut(stop, g, rates, mean, std, X, evaluate(inp, X, settings), pop) from None
    if g < Tg:  # stopped early (no new offspring possible): the last state holds
        rates[g:], mean[g:], std[g:] = rates[g - 1], mean[g - 1], std[g - 1]
    X = alg.pop.get("X").astype(np.int64)
    ev = evaluate(inp, X, settings)
    return IterationResult(rates, mean, std, _pad(X, pop), _pad(ev.F, pop), _pad(ev.available, pop))


def run_nsga3_iteration(
    inp: PlanInput,
    settings: PlanSettings,
    seed: int,
    progress: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    seeds: np.ndarray | None = None,
) -> IterationResult:
    """NSGA-III on whole arrays: pymoo's algorithm step for step (initialisation and its
    survival as generation 1, then mating, evaluation and reference-direction survival), the
    same draws from the same seeded generator, so the same populations as SeqNSGA3 (a test
    pins it), without pymoo's per-individual objects, which cost 5 times the evaluation."""
    Tg, pop = settings.generations, settings.population
    rates, mean, std = np.zeros((Tg, 3)), np.zeros((Tg, 4)), np.zeros((Tg, 4))
    alg = make_algorithm(inp, settings)  # its operators and reference directions
    problem = DisassemblyProblem(inp, settings)
    obj = problem.obj
    rng = np.random.default_rng(int(seed))
    norm = HyperplaneNormalization(alg.ref_dirs.shape[1])
    X = np.asarray(initialise(inp, settings.init, pop, rng, settings, seeds))
    X = X[_unique_rows(X, set())]
    ev = evaluate(inp, np.asarray(X, dtype=np.int64), settings)
    cv = np.maximum(0.0, ev.cv.astype(float))
    g = 0
    while g < Tg:
        if g:
            Xoff = mate(X.astype(np.int64), cv_random_tournament(cv), alg.n_offsprings,
                        alg.mating.crossover, alg.mating.mutation, problem, rng)
            if len(Xoff):
                ev_off = evaluate(inp, Xoff, settings)
                X = np.concatenate([X, Xoff])
                ev = _merge(ev, ev_off)
                cv = np.concatenate([cv, np.maximum(0.0, ev_off.cv.astype(float))])
        keep = nsga3_survival(ev.F[:, obj], cv, pop if g else len(X), alg.ref_dirs, norm, rng)
        X, ev, cv = X[keep], _take(ev, keep), cv[keep]
        rates[g] = [ev.feasible.mean(), ev.stable.mean(), ev.available.mean()]
        mean[g], std[g] = ev.F.mean(0), ev.F.std(0)
        g += 1
        if progress is not None:
            try:
                progress(g, rates[g - 1], mean[g - 1])
            except Cancelled as stop:
                raise _cut(stop, g, rates, mean, std, X.astype(np.int64), ev, pop) from None
        if g > 1 and not len(Xoff):  # no new offspring possible: the last state holds
            break
    if g < Tg:
        rates[g:], mean[g:], std[g:] = rates[g - 1], mean[g - 1], std[g - 1]
    X = X.astype(np.int64)
    return IterationResult(rates, mean, std, _pad(X, pop), _pad(ev.F, pop), _pad(ev.available, pop))


def _unique_rows(X: np.ndarray, seen: set[bytes]) -> np.ndarray:
    """Indices of rows of X not in `seen` and not repeated (first kept); `seen` grows."""
    keep = []
    for i, key in enumerate(_row_keys(X)):
        if key not in seen:
            seen.add(key)
            keep.append(i)
    return np.array(keep, dtype=np.int64)


def run_ga_iteration(
    inp: PlanInput,
    settings: PlanSettings,
    seed: int,
    progress: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    seeds: np.ndarray | None = None,
) -> IterationResult:
    """Single-objective GA on whole arrays, with pymoo GA's rules: binary tournament by
    violation then fitness, our crossover and mutations at their rates, duplicate elimination,
    elitist survival of the best `population` of parents and offspring by (violation, fitness).

    Written on arrays because pymoo's per-individual objects cost 5 to 10 times the whole
    evaluation here, and exact single-objective optima need large populations (see the tests).
    """
    rng = np.random.default_rng(seed)
    Tg, pop = settings.generations, settings.population
    j = settings.objective_indices()[0]
    rates, mean, std = np.zeros((Tg, 3)), np.zeros((Tg, 4)), np.zeros((Tg, 4))
    seen: set[bytes] = set()
    X = initialise(inp, settings.init, pop, rng, settings, seeds)
    X = X[_unique_rows(X, seen)]
    ev = evaluate(inp, X, settings)
    mutation = mutations(settings)
    for g in range(Tg):
        n = len(X)
        key = np.lexsort([ev.F[:, j], ev.cv])  # rank by (violation, fitness)
        rank = np.empty(n, dtype=np.int64)
        rank[key] = np.arange(n)
        n_mat = (pop + 1) // 2
        P = rng.integers(0, n, (2, n_mat, 2))
        parents = np.where(rank[P[..., 0]] <= rank[P[..., 1]], P[..., 0], P[..., 1])
        X2 = X[parents]  # (2, n_mat, N)
        cross = rng.random(n_mat) < settings.crossover_rate
        c1, c2 = X2[0].copy(), X2[1].copy()
        if cross.any():
            c1[cross], c2[cross] = ox_pairs(X2[:, cross], rng)
        off = mutation._do(None, np.concatenate([c1, c2]), random_state=rng)
        off = off[_unique_rows(off, seen)]
        if len(off):
            ev_off = evaluate(inp, off, settings)
            X = np.concatenate([X, off])
            ev = _merge(ev, ev_off)
        order = np.lexsort([ev.F[:, j], ev.cv])[:pop]
        X, ev = X[order], _take(ev, order)
        if g == Tg - 1 and settings.polish != "none" and ev.available[0]:
            # the best, improved by local search (core/local.py), takes the worst one's place
            y, v, _ = polish(inp, X[0], j, settings, escape=settings.polish == "escape")
            if v < ev.F[0, j] and y.tobytes() not in seen:
                seen.add(y.tobytes())
                keep = np.arange(min(len(X), pop - 1))
                X = np.concatenate([y[None], X[keep]])
                ev = _merge(evaluate(inp, y[None], settings), _take(ev, keep))
        rates[g] = [ev.feasible.mean(), ev.stable.mean(), ev.available.mean()]
        mean[g], std[g] = ev.F.mean(0), ev.F.std(0)
        if progress is not None:
            try:
                progress(g + 1, rates[g], mean[g])
            except Cancelled as stop:
                raise _cut(stop, g + 1, rates, mean, std, X, ev, pop) from None
    return IterationResult(rates, mean, std, _pad(X, pop), _pad(ev.F, pop), _pad(ev.available, pop))


def _cut(stop: Cancelled, g: int, rates, mean, std, X: np.ndarray, ev: Evaluation,
         pop: int) -> Cancelled:
    """The operator's stop after generation g, carrying the iteration so far (`partial`: its
    population now, the statistics of the generations done, the last repeated after them)."""
    rates, mean, std = rates.copy(), mean.copy(), std.copy()
    rates[g:], mean[g:], std[g:] = rates[g - 1], mean[g - 1], std[g - 1]
    stop.partial = IterationResult(rates, mean, std, _pad(X, pop), _pad(ev.F, pop),
                                   _pad(ev.available, pop))
    stop.generation = g
    return stop


def _merge(a: Evaluation, b: Evaluation) -> Evaluation:
    return Evaluation(*[np.concatenate([getattr(a, f), getattr(b, f)]) for f in _EV_FIELDS])


def _take(a: Evaluation, idx: np.ndarray) -> Evaluation:
    return Evaluation(*[getattr(a, f)[idx] for f in _EV_FIELDS])


_EV_FIELDS = tuple(Evaluation.__dataclass_fields__)


def _iteration_chunk(shared: tuple[PlanInput, PlanSettings, np.ndarray | None], seed: int
                     ) -> IterationResult:
    inp, settings, seeds = shared
    return run_iteration(inp, settings, seed, seeds=seeds)


GenerationObserver = Callable[[int, int, np.ndarray, np.ndarray], None]


def run_search(
    inp: PlanInput,
    settings: PlanSettings,
    progress: Progress = null_progress,
    on_generation: GenerationObserver | None = None,
) -> SearchResult:
    """T_i independent iterations of T_g generations; same settings and seed, same result,
    whether the iterations run here or on `settings.workers` processes.

    on_generation(iteration, generation, rates (3,), means (4,)) follows every generation (for
    live charts; with worker processes it is called as each iteration comes back).
    """
    if settings.generations < 1 or settings.iterations < 1:
        raise DspError("generations and iterations must be at least 1")
    obj = settings.objective_indices()
    exact = search_seeds(inp, settings)
    start = exact.sequences if exact is not None else None
    seeds = np.random.default_rng(settings.seed).integers(0, 2**31 - 1, settings.iterations)
    Ti, Tg = settings.iterations, settings.generations
    total = Ti * Tg
    progress(0, total, "searching")
    workers = settings.workers if settings.workers is not None else default_workers()
    stopped = None
    if workers > 1 and Ti > 1:

        def report(done: int, _total: int, _message: str = "") -> None:
            progress(done * Tg, total, f"{done}/{Ti} iterations")

        its = run_chunks(
            _iteration_chunk,
            [int(x) for x in seeds],
            shared=(inp, settings, start),
            workers=min(workers, Ti),
            progress=report,
            message="search",
        )
        if on_generation is not None:
            for it, r in enumerate(its):
                for g in range(Tg):
                    on_generation(it, g, r.rates[g], r.obj_mean[g])
    else:
        its = []
        for it in range(Ti):

            def report_gen(g: int, rates, means, it: int = it) -> None:
                if on_generation is not None:
                    on_generation(it, g - 1, rates, means)
                progress(it * Tg + g, total, f"iteration {it + 1}/{Ti}, generation {g}/{Tg}")

            try:
                its.append(run_iteration(inp, settings, int(seeds[it]), report_gen, start))
            except Cancelled as stop:  # the operator stopped it: the best so far is kept
                partial = getattr(stop, "partial", None)
                if partial is None or not stop.keep_best:
                    raise
                its.append(partial)
                stopped = (it + 1, int(stop.generation))
                break
    fX = np.array([r.X for r in its])
    fF = np.array([r.F for r in its])
    fA = np.array([r.available for r in its])
    nd = np.array([nondominated(F, A, obj) for F, A in zip(fF, fA)])
    bidx = [best_index(F, A, obj) for F, A in zip(fF, fA)]
    ib = np.array([X[b] for X, b in zip(fX, bidx)])
    ibF = np.array([F[b] for F, b in zip(fF, bidx)])
    ibA = np.array([A[b] for A, b in zip(fA, bidx)])
    bi = best_index(ibF, ibA, obj)
    best, best_F, best_A = ib[bi], ibF[bi], bool(ibA[bi])
    if stopped is not None:  # stopped: the front as the iterations left it, no local search
        front = pareto_local_search(inp, fX.reshape(-1, inp.n), fF.reshape(-1, 4),
                                    fA.reshape(-1), replace(settings, front_evaluations=0))
    elif len(obj) > 1:  # a many-objective front: grown by Pareto local search
        progress(total, total, "local search on the front")
        X, F, A = fX.reshape(-1, inp.n), fF.reshape(-1, 4), fA.reshape(-1)
        if start is not None and len(start):  # the exact seeds are sequences it evaluated too
            ev = evaluate(inp, np.asarray(start, dtype=np.int64), settings)
            X, F, A = np.concatenate([X, start]), np.concatenate([F, ev.F]), \
                np.concatenate([A, ev.available])  # fmt: skip
        # the generations are done: the bar stays full while the front grows
        front = pareto_local_search(inp, X, F, A, settings,
                                    lambda _d, _t, text="": progress(total, total, text))
        if front.stopped:
            stopped = (Ti, Tg)
    else:  # one objective: the iterations' polished bests are its front
        front = pareto_local_search(inp, ib, ibF, ibA, replace(settings, front_evaluations=0))
    if len(front.X):
        k = best_index(np.concatenate([best_F[None], front.F]),
                       np.concatenate([[best_A], np.ones(len(front.F), dtype=bool)]), obj)
        if k:  # the local search found a better plan than every iteration's best
            best, best_F, best_A = front.X[k - 1], front.F[k - 1], True
    return SearchResult(
        np.array([r.rates for r in its]),
        np.array([r.obj_mean for r in its]),
        np.array([r.obj_std for r in its]),
        fX,
        fF,
        fA,
        nd,
        ib,
        ibF,
        ibA,
        best,
        best_F,
        best_A,
        bi,
        front.X,
        front.F,
        front.evaluations,
        front.complete,
        exact,
        stopped,
    )


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """Rows up to n by repeating the last (a final population may come short after duplicate
    elimination)."""
    if len(a) >= n:
        return a[:n]
    return np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)])


def nondominated(F: np.ndarray, available: np.ndarray, obj: list[int]) -> np.ndarray:
    """(n,) bool, available rows not dominated in the searched objectives by another one."""
    out = np.zeros(len(F), dtype=bool)
    idx = np.flatnonzero(available)
    if len(idx):
        front = NonDominatedSorting().do(F[idx][:, obj], only_non_dominated_front=True)
        out[idx[front]] = True
    return out
