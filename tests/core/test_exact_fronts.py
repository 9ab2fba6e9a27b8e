"""Exact Pareto fronts (multi-objective DP over the reachable states) against brute force."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest

from dspstudio.core.exact import ExactLimit, all_available, reachable_states
from dspstudio.core.exact_fronts import (
    all_fronts,
    exact_front,
    hypervolume,
    nondominated_rows,
    score_front,
)
from dspstudio.core.experiments import chain_input, synthetic_input
from dspstudio.core.plan_settings import OBJECTIVE_KEYS
from dspstudio.core.sequence import PlanInput, evaluate, robot_steps
from tests.core.test_exact import with_random_motion

SUBSETS = ["".join(c) for r in (1, 2, 3, 4) for c in combinations("depa", r)]


def _product(seed: int, n: int, fallback: bool) -> PlanInput:
    """A random product; with `fallback`, a motion table under which who takes some parts out
    depends on the order (the human fallback), flexible parts, no strict robot part."""
    rng = np.random.default_rng(seed)
    inp = synthetic_input(n, rng)
    if fallback:
        with_random_motion(inp, rng, per_part=1, blocked=0.15, flexible=0.25, strict=False)
    return inp


def _brute_front(inp: PlanInput, objectives: str) -> np.ndarray:
    X = all_available(inp)
    F = evaluate(inp, X).F[:, [OBJECTIVE_KEYS[c] for c in objectives]]
    return nondominated_rows(F)


@pytest.mark.parametrize("fallback", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_every_front_equals_brute_force_on_nine_parts(seed, fallback):
    # every available order of 9 parts (8! with the root last) is enumerated and scored
    inp = _product(seed, 9, fallback)
    if fallback:  # some orders give a part to the robot that others leave to a human
        X = all_available(inp)
        by_part = np.zeros((len(X), inp.n), dtype=bool)
        np.put_along_axis(by_part, X, robot_steps(inp, X), axis=1)
        assert (by_part.any(0) & ~by_part.all(0)).any()
    st = reachable_states(inp)
    for objectives in SUBSETS:
        front = exact_front(inp, st, objectives)
        want = _brute_front(inp, objectives)
        assert front.F.shape == want.shape and np.allclose(front.F, want), objectives
        # each point's witness is an available sequence that scores exactly that point
        ev = evaluate(inp, front.sequences)
        assert ev.available.all(), objectives
        cols = [OBJECTIVE_KEYS[c] for c in objectives]
        assert np.allclose(ev.F[:, cols], front.F, atol=1e-9), objectives


def test_all_fronts_equal_the_unbounded_ones():
    # the fronts bounded by earlier witnesses are the fronts computed with no bound at all
    inp = chain_input(20, np.random.default_rng(3))
    st = reachable_states(inp)
    fronts, skipped = all_fronts(inp, st)
    assert not skipped and set(fronts) == {"dp", "de", "da", "pa", "ep", "ea", "depa"}
    for objectives, front in fronts.items():
        plain = exact_front(inp, st, objectives, incumbents=np.zeros((0, inp.n)))
        assert np.allclose(front.F, plain.F), objectives


def test_a_front_beyond_its_labels_is_refused_with_its_size():
    inp = chain_input(20, np.random.default_rng(3))
    st = reachable_states(inp)
    with pytest.raises(ExactLimit, match=r"more than 50 labels .* need at least"):
        exact_front(inp, st, "depa", max_labels=50, incumbents=np.zeros((0, inp.n)))


def test_no_available_sequence_gives_an_empty_front():
    inp = _product(0, 6, False)
    inp.if_[:] = False  # nothing can leave
    for j in range(6):
        np.fill_diagonal(inp.if_[j], True)
    inp.__post_init__()
    st = reachable_states(inp)
    front = exact_front(inp, st, "depa")
    assert front.F.shape == (0, 4) and front.sequences.shape == (0, inp.n)


def test_front_scores():
    exact = np.array([[0.1, 0.5], [0.3, 0.2]])
    assert hypervolume(exact) == pytest.approx(0.2 * 0.5 + 0.7 * 0.8)
    s = score_front(exact, np.array([[0.1, 0.5], [0.4, 0.4], [0.9, 0.9]]))
    assert s["exact_points"] == 2 and s["found_points"] == 1
    assert s["hypervolume_ratio"] == pytest.approx((0.3 * 0.5 + 0.6 * 0.6) / 0.66)
    assert score_front(exact, exact)["hypervolume_ratio"] == pytest.approx(1.0)
    cube = np.array([[0.5, 0.5, 0.5, 0.5]])
    assert hypervolume(cube) == pytest.approx(0.5**4)
