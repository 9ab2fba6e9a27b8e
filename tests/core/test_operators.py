"""The four genetic operators keep permutations valid with the root last."""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.core.population import Population
from pymoo.core.problem import Problem

from dspstudio.core.operators import (
    BreakJoinMutation,
    ChainedMutation,
    CutPasteMutation,
    OrderCrossover,
    SwapMutation,
    break_join,
    cut_paste,
    ox,
    swap,
)
from dspstudio.core.operators.crossover import ox_pairs


def population(n: int, N: int, rng) -> np.ndarray:
    X = np.array([rng.permutation(N - 1) for _ in range(n)])
    return np.concatenate([X, np.full((n, 1), N - 1)], axis=1)


def valid(X: np.ndarray, N: int) -> bool:
    return bool((np.sort(X, axis=1) == np.arange(N)).all() and (X[:, -1] == N - 1).all())


def test_order_crossover_worked_example():
    # receiver 1..9 keeps positions 4..7; the others come in the donor's order 9 3 8 2 1
    a = np.array([[1, 2, 3, 4, 5, 6, 7, 8, 9]]) - 1
    b = np.array([[9, 3, 7, 8, 2, 6, 5, 1, 4]]) - 1
    child = ox(a, b, np.array([3]), np.array([7])) + 1
    assert child.tolist() == [[9, 3, 8, 4, 5, 6, 7, 2, 1]]


@pytest.mark.parametrize("N", [3, 5, 12, 40])
def test_operators_keep_permutations_and_root(N):
    rng = np.random.default_rng(N)
    X = population(200, N, rng)
    for op in (swap, cut_paste, break_join):
        Y = op(X, rng)
        assert valid(Y, N), op.__name__
    c1, c2 = ox_pairs(np.stack([X[:100], X[100:]]), rng)
    assert valid(c1, N) and valid(c2, N)


def test_mutations_change_what_they_should():
    rng = np.random.default_rng(0)
    X = population(100, 10, rng)
    S = swap(X, rng)
    assert ((S != X).sum(axis=1) == 2).all()  # exactly two genes moved
    B = break_join(X, rng)
    for x, y in zip(X, B):  # a rotation of the first N-1 genes
        c = int(np.flatnonzero(x[:-1] == y[0])[0])
        assert (np.roll(x[:-1], -c) == y[:-1]).all() and c > 0
    C = cut_paste(X, rng)
    assert (C != X).any(axis=1).mean() > 0.5


def test_cut_paste_moves_one_contiguous_block():
    rng = np.random.default_rng(1)
    X = population(300, 12, rng)
    C = cut_paste(X, rng)
    for x, y in zip(X, C):
        # removing some contiguous block from x and from y leaves the same order of the rest
        ok = False
        for a in range(11):
            for b in range(a + 1, 12):
                block = x[a:b]
                rest_x = [g for g in x[:-1] if g not in block]
                rest_y = [g for g in y[:-1] if g not in block]
                pos = [int(np.flatnonzero(y == g)[0]) for g in block]
                if rest_x == rest_y and pos == list(range(pos[0], pos[0] + len(block))):
                    ok = True
                    break
            if ok:
                break
        assert ok


class _Perm(Problem):
    def __init__(self, N):
        super().__init__(n_var=N, n_obj=1, xl=0, xu=N - 1, vtype=int)


def test_pymoo_classes_run_through_pymoo():
    rng = np.random.default_rng(3)
    N = 9
    X = population(20, N, rng)
    pop = Population.new("X", X)
    problem = _Perm(N)
    parents = np.arange(20).reshape(10, 2)
    off = OrderCrossover(prob=1.0).do(problem, pop, parents, random_state=rng)
    assert valid(off.get("X"), N) and len(off) == 20
    mut = ChainedMutation([SwapMutation(0.5), CutPasteMutation(0.5), BreakJoinMutation(0.5)])
    out = mut.do(problem, Population.new("X", X), random_state=rng)
    assert valid(out.get("X"), N)
    none = ChainedMutation([SwapMutation(0.0)]).do(
        problem, Population.new("X", X), random_state=rng
    )
    assert (none.get("X") == X).all()
