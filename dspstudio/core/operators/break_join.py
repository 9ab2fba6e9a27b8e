"""Break-and-join mutation: split at a random point and swap the two blocks, root kept last."""

from __future__ import annotations

import numpy as np
from pymoo.core.mutation import Mutation


def break_join(X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Split every row (without its root) at a random point c and join as x[c:] + x[:c].

    X : (n, N) int -> (n, N) int
    """
    X = X.copy()
    n, N = X.shape
    L = N - 1
    if L < 2:
        return X
    c = rng.integers(1, L, n)
    idx = (np.arange(L)[None, :] + c[:, None]) % L
    X[:, :L] = X[np.arange(n)[:, None], idx]
    return X


class BreakJoinMutation(Mutation):
    """pymoo mutation: `break_join` on each individual with probability `prob`."""

    def __init__(self, prob: float = 0.2, **kwargs) -> None:
        super().__init__(prob=prob, **kwargs)

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        return break_join(np.asarray(X, dtype=np.int64), random_state)
