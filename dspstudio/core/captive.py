"""Captive parts: two parts that neither straight withdrawal can separate.

When part k is blocked by part i along every direction (the six axes of the product frame and
k's own axis, if any), the identity `IF[-d, i, k] = IF[+d, k, i]` (METHOD section 2) says i is
blocked by k along every direction too (and i's own axis is checked): neither can leave while
the other is there, so no sequence of straight withdrawals ever separates them. A collet's
release sleeve held in the collet body by its collar, a barbed collet pressed into a printed
frame: a mechanic takes such a pair out as one piece, or leaves the smaller in the larger. The
analysis sets the smaller `permanent` in the larger (an inferred label the operator can undo)
and merges them into one body (`assembly.bodies`). Parts that lock each other in a larger
group may still leave together as one piece (`trapped_groups`): they are set in the group's
largest part the same way.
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


def trapped_groups(inp, volume: np.ndarray) -> list[tuple[list[int], int, list[str]]]:
    """Groups of parts that no straight withdrawal takes out one by one but that leave together
    as one piece: a carriage whose wheels run in the channel of its beam, its nuts under the
    channel's roof, slides out of the beam's end once the end plate is off.

    The parts still locked once every removable part is out (`suggest.locked`, the root there)
    are split into groups that touch (CT). A group leaves as a rigid unit along d when every
    part of it is free along d from every part outside it: a rigid translation sweeps the union
    of its parts' sweeps, so the pairwise IF (joints applied) is exact for it. Returns
    (group, host = its largest part, free directions) per such group of two or more parts,
    matrix indices. inp : PlanInput; volume : (N,) float.
    """
    from dspstudio.core.sequence import DIRECTIONS
    from dspstudio.core.suggest import locked

    stuck = locked(inp)
    alive = set(stuck) | {int(inp.root)}
    todo, out = sorted(stuck), []
    while todo:
        group = {todo.pop(0)}
        stack = list(group)
        while stack:
            x = stack.pop()
            near = [y for y in todo if inp.ct[x, y] or inp.ct[y, x]]
            todo = [y for y in todo if y not in near]
            group.update(near)
            stack += near
        g, rest = sorted(group), sorted(alive - group)
        if_ = np.asarray(inp.if_, dtype=bool)
        free = [DIRECTIONS[j] for j in range(6) if if_[j][np.ix_(rest, g)].all()]
        if free and len(g) > 1:
            host = max(g, key=lambda k: (volume[k], inp.names[k]))
            out.append((g, host, free))
    return out
