"""Swap mutation, and the chain that applies our mutations in turn with their own rates."""

from __future__ import annotations

import numpy as np
from pymoo.core.mutation import Mutation


def swap(X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Swap two random genes of every row, the last gene (root) kept.

    X : (n, N) int -> (n, N) int
    """
    X = X.copy()
    n, N = X.shape
    L = N - 1
    if L < 2:
        return X
    rows = np.arange(n)
    i = rng.integers(0, L, n)
    j = (i + rng.integers(1, L, n)) % L  # j != i
    X[rows, i], X[rows, j] = X[rows, j], X[rows, i]
    return X


class SwapMutation(Mutation):
    """pymoo mutation: `swap` on each individual with probability `prob`."""

    def __init__(self, prob: float = 0.3, **kwargs) -> None:
        super().__init__(prob=prob, **kwargs)

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        return swap(np.asarray(X, dtype=np.int64), random_state)


class ChainedMutation(Mutation):
    """Applies several mutations in turn, each to each individual with its own `prob`."""

    def __init__(self, mutations: list[Mutation], **kwargs) -> None:
        super().__init__(prob=1.0, **kwargs)
        self.mutations = mutations

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        X = np.asarray(X, dtype=np.int64).copy()
        for m in self.mutations:
            sel = random_state.random(len(X)) < float(m.prob.value)
            if sel.any():
                X[sel] = m._do(problem, X[sel], random_state=random_state)
        return X
