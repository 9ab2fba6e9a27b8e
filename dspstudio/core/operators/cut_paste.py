"""Cut-and-paste mutation: move a random segment to a random place, the root kept last."""

from __future__ import annotations

import numpy as np
from pymoo.core.mutation import Mutation


def cut_paste(X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Cut a random segment out of every row and paste it at a random place among the rest.

    X : (n, N) int -> (n, N) int
    """
    X = X.copy()
    n, N = X.shape
    L = N - 1
    if L < 2:
        return X
    rows = np.arange(n)[:, None]
    a = rng.integers(0, L, n)
    length = 1 + (rng.random(n) * (L - a)).astype(np.int64)  # 1 .. L - a
    b = a + length
    p = (rng.random(n) * (L - length + 1)).astype(np.int64)  # insert before p-th outside gene
    pos = np.arange(L)[None, :]
    inside = (pos >= a[:, None]) & (pos < b[:, None])
    rank_out = np.cumsum(~inside, axis=1) - 1  # rank among the genes outside the segment
    # outside genes get even keys, the segment the open interval just before outside rank p
    key = np.where(inside, 2 * p[:, None] - 1 + (pos - a[:, None] + 1) / (L + 1.0), 2.0 * rank_out)
    order = np.argsort(key, axis=1, kind="stable")
    X[:, :L] = X[rows, order]
    return X


class CutPasteMutation(Mutation):
    """pymoo mutation: `cut_paste` on each individual with probability `prob`."""

    def __init__(self, prob: float = 0.3, **kwargs) -> None:
        super().__init__(prob=prob, **kwargs)

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        return cut_paste(np.asarray(X, dtype=np.int64), random_state)
