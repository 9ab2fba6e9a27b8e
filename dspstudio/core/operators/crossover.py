"""Order crossover (OX) over whole populations of sequences, the last gene (root) kept."""

from __future__ import annotations

import numpy as np
from pymoo.core.crossover import Crossover


def ox(a: np.ndarray, b: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Order crossover of row pairs: the child keeps a[start:end] in place and fills the other
    positions with the remaining genes in b's order.

    a, b : (n, L) int permutations of the same genes; start, end : (n,) int, 0 <= start < end <= L
    -> (n, L) int
    """
    n, L = a.shape
    rows = np.arange(n)[:, None]
    pos = np.arange(L)[None, :]
    in_seg = (pos >= start[:, None]) & (pos < end[:, None])  # by position in a
    gene_in_seg = np.zeros((n, int(max(a.max(), b.max())) + 1), dtype=bool)
    gene_in_seg[rows, a] = in_seg
    b_keep = ~gene_in_seg[rows, b]
    fill = b[rows, np.argsort(~b_keep, axis=1, kind="stable")]  # b's outside genes first
    slots = np.argsort(in_seg, axis=1, kind="stable")  # a's outside positions first
    child = a.copy()
    k = L - (end - start)
    take = pos < k[:, None]
    r = np.broadcast_to(rows, (n, L))
    child[r[take], slots[take]] = fill[take]
    return child


def ox_pairs(X: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two children per mating. X : (2, n, N) int, root last -> two (n, N) int arrays."""
    a, b = X[0], X[1]
    n, N = a.shape
    L = N - 1
    if L < 2:
        return a.copy(), b.copy()
    cut = np.sort(np.stack([rng.integers(0, L, n), rng.integers(0, L, n)], 1), axis=1)
    start, end = cut[:, 0], cut[:, 1] + 1
    c1, c2 = a.copy(), b.copy()
    c1[:, :L] = ox(a[:, :L], b[:, :L], start, end)
    c2[:, :L] = ox(b[:, :L], a[:, :L], start, end)
    return c1, c2


class OrderCrossover(Crossover):
    """pymoo crossover: OX on the first N-1 genes, with probability `prob` per mating."""

    def __init__(self, prob: float = 0.9, **kwargs) -> None:
        super().__init__(2, 2, prob=prob, **kwargs)

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        c1, c2 = ox_pairs(np.asarray(X, dtype=np.int64), random_state)
        return np.stack([c1, c2])
