"""Captive parts: two parts that neither straight withdrawal can separate.

When part k is blocked by part i along every direction (the six axes of the product frame and
k's own axis, if any), the identity `IF[-d, i, k] = IF[+d, k, i]` (METHOD section 2) says i is
blocked by k along every direction too (and i's own axis is checked): neither can leave while
the other is there, so no sequence of straight withdrawals ever separates them. A collet's
release sleeve held in the collet body by its collar, a barbed collet pressed into a printed
frame: a mechanic takes such a pair out as one piece, or leaves the smaller in the larger. The
analysis sets the smaller `permanent` in the larger (an inferred label the operator can undo)
and merges them into one body (`assembly.bodies`).
"""

from __future__ import annotations

import numpy as np


def captive_pairs(if_: np.ndarray, if_axis: np.ndarray, axes: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (k, i), k < i, of parts that block each other along every direction.

    if_ : (6, N, N) bool [j, i, k] (part k moving along d_j relative to part i is free);
    if_axis : (2, N, N) bool, k along its own axis + and -; axes : (N, 3), 0 where no own axis.
    """
    if_ = np.asarray(if_, dtype=bool)
    if_axis = np.asarray(if_axis, dtype=bool)
    own = np.any(np.asarray(axes) != 0, axis=1)
    n = if_.shape[1]
    free = if_.any(axis=0)  # [i, k]: k leaves i along some frame direction
    free |= if_axis.any(axis=0) & own[None, :]  # ... or along its own axis
    locked = ~free & ~free.T
    np.fill_diagonal(locked, False)
    return [(int(k), int(i)) for k, i in zip(*np.nonzero(np.triu(locked, 1)), strict=True)
            if k < n and i < n]
