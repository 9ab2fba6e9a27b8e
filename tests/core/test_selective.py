"""Selective disassembly: the shortest partial sequence freeing targets, against brute force."""

from __future__ import annotations

from itertools import permutations

import numpy as np

from dspstudio.core.selective import (
    SelectiveSettings,
    partial_objectives,
    shortest_partial,
    steps_ok,
)
from dspstudio.core.sequence import evaluate
from dspstudio.core.suggest import subset
from tests.core.test_sequence import hand_made


def _brute_force(inp, targets):
    """Every valid partial sequence freeing the targets, shortest first (tiny products)."""
    others = [k for k in range(inp.n) if k != inp.root]
    for L in range(1, inp.n):
        X = np.array([p for p in permutations(others, L) if set(targets) <= set(p)])
        if not len(X):
            continue
        X = X[steps_ok(inp, X).all(1)]
        if len(X):
            return X
    return None


def test_shortest_matches_brute_force_on_the_hand_made_product():
    inp = hand_made()
    for target in range(1, inp.n):
        res = shortest_partial(inp, [target])
        X = _brute_force(inp, [target])
        assert res.exact and res.sequence is not None
        assert len(res.sequence) == X.shape[1]
        F = partial_objectives(inp, X)
        best = F[np.lexsort((F[:, 3], F[:, 2], F[:, 1], F[:, 0], np.round(F.sum(1), 12)))[0]]
        assert np.allclose(res.F, best)
        assert steps_ok(inp, res.sequence[None])[0].all()


def test_partial_objectives_of_a_whole_sequence_are_the_full_ones():
    inp = hand_made()
    seq = np.array([[4, 3, 2, 1, 0]])
    assert np.allclose(partial_objectives(inp, seq[:, :-1]), evaluate(inp, seq).F)


def test_a_locked_target_is_named():
    inp = hand_made()
    inp.if_[:, 2, 3] = False  # the cover no longer leaves the bolt, nor the bolt the cover
    inp.if_[[1, 0, 3, 2, 5, 4], 3, 2] = False
    inp = subset(inp, np.arange(inp.n))  # derived arrays again
    res = shortest_partial(inp, [1])
    assert res.sequence is None and 1 in res.never


def test_genetic_search_above_the_state_limit_finds_a_valid_sequence():
    inp = hand_made()
    res = shortest_partial(inp, [1], SelectiveSettings(max_states=1, generations=5))
    assert not res.exact and res.sequence is not None
    assert 1 in res.sequence.tolist() and steps_ok(inp, res.sequence[None])[0].all()
    exact = shortest_partial(inp, [1])
    assert len(res.sequence) >= len(exact.sequence)
