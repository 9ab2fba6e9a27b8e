"""Local search on removal sequences: steepest descent over segment moves, and block escapes.

The genetic search ends near an optimum but not always on it: the last few exchanges that
reach it are rare under random mutation, and some optima lie in another basin, one block move
away through much worse orders (AS1's efficiency: the manual rod nuts first, or after every
bolt with the bolts in reverse order). `polish` closes both gaps on one sequence and one
objective, deterministically (no random draws: a run stays reproducible by its seed):

1. steepest descent over the segment moves (a segment of up to `l` genes moved elsewhere,
   reversed or not; insertions first, longer segments when those are exhausted), accepting an
   available neighbour only if it is strictly better;
2. an escape: from each of the available neighbours that moves a whole run of same-tool steps
   (a tool group, manual steps included), and from the best `escape_top` other available
   neighbours, however much worse, a short descent; the best result, if better, is taken and
   step 1 starts again (`escape_rounds` times at most).

Sequences are (N,) int with the root last; the root is never moved.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from dspstudio.core.sequence import PlanInput, PlanSettings, evaluate

_BETTER = 1e-12  # a neighbour must beat the current value by this much (float noise)


def _move_count(L: int, lmax: int) -> int:
    """Segment moves of length 1..lmax over L genes, reversals included, before duplicates."""
    return sum((L - s + 1) * (L - s) * (1 if s == 1 else 2) for s in range(1, min(lmax, L) + 1))


@lru_cache(maxsize=32)
def segment_moves(L: int, lmax: int) -> np.ndarray:
    """(M, L) int position permutations: the segment [i, i + l) (1 <= l <= lmax) taken out and
    put back at another place of the rest, reversed or not; the identity and duplicates dropped,
    rows sorted (a fixed order, so ties go the same way every run)."""
    rows = []
    for s in range(1, min(lmax, L) + 1):
        for i in range(L - s + 1):
            seg = np.arange(i, i + s)
            rest = np.concatenate([np.arange(i), np.arange(i + s, L)])
            for k in range(len(rest) + 1):
                if k == i:
                    continue
                rows.append(np.concatenate([rest[:k], seg, rest[k:]]))
                if s > 1:
                    rows.append(np.concatenate([rest[:k], seg[::-1], rest[k:]]))
        if s > 1:  # a segment reversed in place
            for i in range(L - s + 1):
                p = np.arange(L)
                p[i : i + s] = p[i : i + s][::-1]
                rows.append(p)
    if not rows:
        return np.zeros((0, L), dtype=np.int64)
    P = np.unique(np.array(rows, dtype=np.int64), axis=0)
    return P[(P != np.arange(L)).any(1)]


def segment_limit(L: int, max_moves: int) -> int:
    """The longest segment whose moves over L genes stay within max_moves (at least 1)."""
    lmax = 1
    while lmax < L and _move_count(L, lmax + 1) <= max_moves:
        lmax += 1
    return lmax


def neighbours(x: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(M, N) the sequences of x (N,) under the position permutations P (M, N - 1)."""
    L = len(x) - 1
    return np.concatenate([x[:L][P], np.full((len(P), 1), x[L])], axis=1)


def tool_block_moves(x: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """(M, N) sequences with one maximal run of consecutive same-tool steps of x moved, whole and
    in order, to another place (distinct rows, sorted). tool : (N,) int code of each part's
    tool."""
    L = len(x) - 1
    t = tool[x[:L]]
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]])
    ends = np.r_[starts[1:], L]
    out = []
    for a, b in zip(starts, ends):
        seg, rest = x[a:b], np.concatenate([x[:a], x[b:L]])
        for k in range(len(rest) + 1):
            if k != a:
                out.append(np.concatenate([rest[:k], seg, rest[k:], x[L:]]))
    B = np.array(out, dtype=np.int64).reshape(-1, len(x))
    return np.unique(B, axis=0) if len(B) else B


def _values(inp: PlanInput, Y: np.ndarray, j: int, settings: PlanSettings) -> np.ndarray:
    """(M,) objective j of each row, inf where the sequence is not available."""
    ev = evaluate(inp, Y, settings)
    return np.where(ev.available, ev.F[:, j], np.inf)


def descend(
    inp: PlanInput, x: np.ndarray, j: int, settings: PlanSettings, lmax: int
) -> tuple[np.ndarray, float, int]:
    """Steepest descent of objective j from x over segment moves: insertions (l = 1) while they
    improve, then segments up to lmax. Returns (sequence, value, sequences evaluated)."""
    L = inp.n - 1
    v = float(_values(inp, x[None], j, settings)[0])
    n_eval, level = 1, 1
    if L < 2 or not np.isfinite(v):
        return x, v, n_eval
    while True:
        Y = neighbours(x, segment_moves(L, level))
        f = _values(inp, Y, j, settings)
        n_eval += len(Y)
        b = int(np.argmin(f))
        if f[b] < v - _BETTER:
            x, v, level = Y[b], float(f[b]), 1
        elif level < lmax:
            level = lmax
        else:
            return x, v, n_eval


def polish(
    inp: PlanInput, x: np.ndarray, j: int, settings: PlanSettings, escape: bool = True
) -> tuple[np.ndarray, float, int]:
    """Descent, then (with `escape`) block escapes, of objective j from the available sequence
    x (N,). Returns (sequence, value, sequences evaluated); x itself when it is not available."""
    L = inp.n - 1
    lmax = segment_limit(L, settings.polish_moves)
    x, v, n_eval = descend(inp, x, j, settings, lmax)
    if not escape or not np.isfinite(v):
        return x, v, n_eval
    short = min(lmax, 2)
    for _ in range(settings.escape_rounds):
        Y = neighbours(x, segment_moves(L, lmax))
        f = _values(inp, Y, j, settings)
        B = tool_block_moves(x, inp.tool_code)
        fb = _values(inp, B, j, settings)
        n_eval += len(Y) + len(B)
        top = np.argsort(f, kind="stable")[: settings.escape_top]
        starts = np.concatenate([B[np.isfinite(fb)], Y[top[np.isfinite(f[top])]]])
        best_x, best_v = x, v
        for y in starts:
            z, w, n = descend(inp, y, j, settings, short)
            n_eval += n
            if w < best_v - _BETTER:
                best_x, best_v = z, w
        if best_v >= v - _BETTER:
            break
        x, v, n = descend(inp, best_x, j, settings, lmax)
        n_eval += n
    return x, v, n_eval
