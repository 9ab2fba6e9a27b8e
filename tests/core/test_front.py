"""Pareto local search on a search's final front (core/front.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dspstudio.core.exact import reachable_states
from dspstudio.core.exact_fronts import exact_front, hypervolume, nondominated_rows
from dspstudio.core.experiments import chain_input, synthetic_input
from dspstudio.core.front import pareto_local_search
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.search import run_search
from dspstudio.core.sequence import evaluate
from tests.core.test_exact import with_random_motion

# a short search that leaves the front unfinished, so the local search has work to do
SHORT = PlanSettings(generations=4, iterations=1, population=12, workers=1, exact_seed_states=0)


def _product(seed: int, n: int):
    rng = np.random.default_rng(seed)
    inp = synthetic_input(n, rng)
    with_random_motion(inp, rng, per_part=1, blocked=0.15, flexible=0.25, strict=False)
    return inp


def _weakly_dominated(P: np.ndarray, by: np.ndarray) -> np.ndarray:
    return (by[None, :, :] <= P[:, None, :] + 1e-12).all(2).any(1)


@pytest.mark.parametrize("seed", range(3))
def test_the_front_is_the_brute_force_front_on_nine_parts(seed):
    inp = _product(seed, 9)
    exact = exact_front(inp, reachable_states(inp), "depa").F
    short = run_search(inp, replace(SHORT, seed=seed, front_evaluations=0))
    r = run_search(inp, replace(SHORT, seed=seed))
    # the short search alone misses points; its front grown by local search has every one
    assert len(nondominated_rows(short.front_F)) < len(exact)
    assert r.front_complete
    assert np.allclose(nondominated_rows(r.front_F), exact)
    # every member is an available sequence that scores what the front says
    ev = evaluate(inp, r.front_X)
    assert ev.available.all() and np.allclose(ev.F, r.front_F)
    assert len({x.tobytes() for x in r.front_X}) == len(r.front_X)


def test_the_front_keeps_what_the_search_found_and_the_plan_is_its_best():
    inp = chain_input(24, np.random.default_rng(3))
    settings = replace(SHORT, generations=30, population=40, seed=2)
    r = run_search(inp, settings)
    found = r.final_F.reshape(-1, 4)[r.final_available.reshape(-1)]
    assert _weakly_dominated(found, r.front_F).all()  # no point of the populations is lost
    assert hypervolume(r.front_F) > hypervolume(found)
    for i in range(len(r.front_F)):  # no member dominates another
        others = np.delete(r.front_F, i, axis=0)
        assert not ((others <= r.front_F[i]).all(1) & (others < r.front_F[i]).any(1)).any()
    # the plan is the front's best by the search's rule (lowest sum), at least the iterations'
    assert r.best_F.sum() <= r.iter_best_F[r.iter_best_available].sum(1).min() + 1e-12
    assert any(np.array_equal(r.best, x) for x in r.front_X)


def test_the_budget_bounds_the_local_search_and_says_so():
    inp = chain_input(24, np.random.default_rng(3))
    settings = replace(SHORT, generations=10, population=20, seed=1)
    free = run_search(inp, settings)
    assert free.front_complete and free.front_evaluations > 2_000
    small = run_search(inp, replace(settings, front_evaluations=2_000))
    assert not small.front_complete and 0 < small.front_evaluations <= 2_000
    off = run_search(inp, replace(settings, front_evaluations=0))
    assert off.front_evaluations == 0
    # each evaluation can only add to what the front dominates
    assert hypervolume(off.front_F) <= hypervolume(small.front_F) <= hypervolume(free.front_F)


def test_same_seed_same_front_on_one_or_two_processes():
    inp = chain_input(21, np.random.default_rng(5))
    settings = replace(SHORT, generations=8, iterations=2, population=16, seed=4)
    one = run_search(inp, settings)
    two = run_search(inp, replace(settings, workers=2))
    assert np.array_equal(one.front_X, two.front_X) and np.array_equal(one.front_F, two.front_F)
    assert np.array_equal(one.best, two.best)


def test_no_available_sequence_leaves_an_empty_front():
    inp = _product(0, 6)
    X = np.array([np.roll(np.arange(inp.n), 1)])  # the root first: never available
    front = pareto_local_search(inp, X, evaluate(inp, X).F, np.zeros(1, dtype=bool),
                                PlanSettings())
    assert front.X.shape == (0, inp.n) and front.complete


def test_a_stopped_search_keeps_its_best_so_far_and_a_closing_app_keeps_nothing():
    from dspstudio.progress import Cancelled

    inp = chain_input(21, np.random.default_rng(5))
    settings = replace(SHORT, generations=50, iterations=3, population=16, seed=4)

    def stop_at(generation: int, keep: bool):
        def progress(done, total, message=""):
            if done >= generation:  # done counts generations over the iterations
                raise Cancelled(keep_best=keep)
        return progress

    r = run_search(inp, settings, progress=stop_at(57, keep=True))
    assert r.stopped == (2, 7)  # iteration 2, generation 7: 50 + 7 generations done
    assert r.final_F.shape[0] == 2 and r.best_available and r.front_evaluations == 0
    assert any(np.array_equal(r.best, x) for x in r.front_X)
    with pytest.raises(Cancelled):
        run_search(inp, settings, progress=stop_at(57, keep=False))
