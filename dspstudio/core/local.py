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

from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import PlanInput, _objectives, evaluate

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
    out = np.empty((len(P), L + 1), dtype=x.dtype)
    np.take(x[:L], P, out=out[:, :L])
    out[:, L] = x[L]
    return out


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


@lru_cache(maxsize=32)
def _insertions(L: int) -> tuple[np.ndarray, np.ndarray]:
    """For each row of segment_moves(L, 1): the position i of the gene it moves and the place d
    it puts it (the row is x[:i] + x[i+1:] with x[i] inserted at d), both (M,) int."""
    P = segment_moves(L, 1)
    moved = P != np.arange(L)
    a = np.argmax(moved, axis=1)
    b = L - 1 - np.argmax(moved[:, ::-1], axis=1)
    later = P[np.arange(len(P)), b] == a  # gene a went on to b; else gene b came back to a
    return np.where(later, a, b), np.where(later, b, a)


def _popcount(a: np.ndarray) -> np.ndarray:
    """Set bits over the last axis (words) of uint64 masks, as int64."""
    return np.bitwise_count(a).astype(np.int64).sum(-1)


def insertion_values(inp: PlanInput, x: np.ndarray, j: int) -> np.ndarray:
    """`_values` of the neighbours of x (N,) under segment_moves(L, 1) (one gene moved), in its
    row order, the same numbers, without evaluating each neighbour step by step.

    Moving the part p at position i to d leaves every step outside [min(i, d), max(i, d)] as it
    is in x; a step between keeps its part, with p added to (d > i) or taken from (d < i) the
    parts remaining after it, so its checks and difficulty load follow from x's own counts
    (blockers per direction, parts touching, blockers per motion, the CS sum) and p's relation to
    it; p itself meets the parts after position d (d > i) or from d on (d < i). Windows of all
    moves of one p are running ANDs and maxima along x: O(N^2) per neighbourhood instead of
    O(N^3 / 64). The other objectives are computed on the neighbours as `evaluate` does.
    """
    N, L = inp.n, inp.n - 1
    i_of, d_of = _insertions(L)
    if x[L] != inp.root:
        return np.full(len(i_of), np.inf)
    onehot = inp._onehot  # (N, W)
    # S[u]: mask of the parts at positions >= u of x (u = 0..N); rem(t) = S[t + 1]
    S = np.zeros((N + 1, onehot.shape[1]), dtype=np.uint64)
    S[:N] = np.bitwise_or.accumulate(onehot[x][::-1], axis=0)[::-1]
    rem = S[1:]
    # x's own steps: blockers remaining per direction, touching parts remaining, load
    # every IF row: `evaluate` looks at each (PlanSettings.direction_order orders all six)
    block = inp._block_bits  # (N, D, W)
    cnt = _popcount(rem[:, None, :] & block[x])  # (N, D)
    touch = _popcount(rem & inp._touch_bits[x])  # (N,)
    load = sum(_popcount(rem & inp._cs_bits[b][x]) << b for b in range(len(inp._cs_bits)))
    flex = inp.flexible[x]
    # q = x[t] (rows) with the part at position i (columns) added to / taken from its remaining
    IFq = inp.if_[:, x][:, :, x].transpose(0, 2, 1)  # IFq[j, t, i] = IF[j, x[i], x[t]]
    free0 = (cnt == 0).T[:, :, None]  # (D, N, 1)
    ok_p = flex[:, None] | (free0 & IFq).any(0)
    ok_m = flex[:, None] | ((cnt.T[:, :, None] - ~IFq) == 0).any(0)
    ct = (inp.ct[x][:, x].T & ~np.eye(N, dtype=bool)).astype(np.int64)  # ct[t, i]: i touches t
    ok_p &= (touch[:, None] + ct) > 0
    ok_m &= (touch[:, None] - ct) > 0
    cs = np.where(np.eye(N, dtype=bool), 0, inp.cs[x][:, x].T)  # cs[t, i] = CS[x[i], x[t]]
    load_p, load_m = load[:, None] + cs, load[:, None] - cs
    # the moved part itself against S[u]
    cnt_s = _popcount(S[None, :, None, :] & block[x][:, None])  # (N, N + 1, D)
    self_ok = inp.flexible[x][:, None] | (cnt_s == 0).any(-1)
    self_ok &= _popcount(S[None] & inp._touch_bits[x][:, None]) > 0
    self_load = sum(_popcount(S[None] & inp._cs_bits[b][x][:, None]) << b
                    for b in range(len(inp._cs_bits)))
    own_ok = (cnt == 0).any(1) | flex
    own_ok &= touch > 0
    if inp.motion is not None:
        part = np.asarray(inp.motion.part, dtype=np.int64)
        pos = np.empty(N, dtype=np.int64)
        pos[x] = np.arange(N)
        tm = pos[part]  # the step of each motion's part in x
        bits = inp._mbad_bits  # (M, W): the parts each motion hits (its own part left out)
        hits = _popcount(rem[tm] & bits)  # (M,)
        bad = (inp._mbad_noself > 0)[:, x]  # bad[m, i]: motion m hits the part at position i
        mp = np.zeros((N, N), dtype=bool)
        mm = np.zeros((N, N), dtype=bool)
        np.logical_or.at(mp, tm, (hits == 0)[:, None] & ~bad)
        np.logical_or.at(mm, tm, (hits[:, None] - bad) == 0)
        mo = np.zeros(N, dtype=bool)
        np.logical_or.at(mo, tm, hits == 0)
        man = ~inp.needs_motion[x]  # the others fall back to a human step
        ok_p &= mp | man[:, None]
        ok_m &= mm | man[:, None]
        own_ok &= mo | man
        ms = np.zeros((N, N + 1), dtype=bool)
        np.logical_or.at(ms, tm, _popcount(S[None] & bits[:, None]) == 0)
        self_ok &= ms | man[:, None]
    own_ok[L] = True  # the last step (the root) needs nothing
    tt = np.arange(N)
    # running windows per moved position i (rows), along the steps t (columns)
    after = tt[None, :] > tt[:, None]  # t > i
    before = tt[None, :] < tt[:, None]  # t < i
    win_p = np.logical_and.accumulate(np.where(after, ok_p.T, True), axis=1)  # AND t in (i, d]
    top_p = np.maximum.accumulate(np.where(after, load_p.T, -1), axis=1)
    win_m = np.logical_and.accumulate(np.where(before, ok_m.T, True)[:, ::-1], axis=1)[:, ::-1]
    top_m = np.maximum.accumulate(np.where(before, load_m.T, -1)[:, ::-1], axis=1)[:, ::-1]
    # x's own steps before and after a window
    ok_pre = np.r_[True, np.logical_and.accumulate(own_ok)]  # all of steps < t
    ok_suf = np.r_[np.logical_and.accumulate(own_ok[::-1])[::-1], True]  # all of steps >= t
    lo = np.r_[load[:L], -1]  # the last step's load does not count
    pre = np.r_[-1, np.maximum.accumulate(lo)]  # max of steps < t
    suf = np.r_[np.maximum.accumulate(lo[::-1])[::-1], -1]  # max of steps >= t
    i, d = i_of, d_of
    up = d > i
    avail = np.where(
        up,
        ok_pre[i] & win_p[i, d] & self_ok[i, np.minimum(d + 1, N)] & ok_suf[np.minimum(d + 1, N)],
        ok_pre[d] & self_ok[i, d] & win_m[i, d] & ok_suf[i + 1],
    )
    worst = np.where(
        up,
        np.maximum(np.maximum(pre[i], top_p[i, d]),
                   np.maximum(self_load[i, np.minimum(d + 1, N)], suf[np.minimum(d + 1, N)])),
        np.maximum(np.maximum(pre[d], self_load[i, d]), np.maximum(top_m[i, d], suf[i + 1])),
    )
    if j == 0:  # the difficulty needs the neighbours' worst loads alone
        value = worst / (12.0 * (N - 1))
    elif j == 2:  # prioritization: the value parts' positions shift by one in the window
        n_pp = int(inp.value.sum())
        if not n_pp:
            value = np.zeros(len(i))
        else:
            v = inp.value[x].astype(np.int64)
            r_x = (v * (N - tt)).sum()
            cv = np.r_[0, np.cumsum(v)]  # value parts before position t
            r = np.where(up, r_x + cv[np.minimum(d + 1, N)] - cv[i + 1] - v[i] * (d - i),
                         r_x - (cv[i] - cv[d]) + v[i] * (i - d))
            value = 1.0 - r / (N - np.arange(N))[:n_pp].sum()
    else:
        value = _objectives(inp, neighbours(x, segment_moves(L, 1)), worst, only=j)[:, j]
    return np.where(avail, value, np.inf)


def _move_values(
    inp: PlanInput, x: np.ndarray, P: np.ndarray, level: int, j: int, settings: PlanSettings
) -> np.ndarray:
    """`_values` of x's neighbours under the segment moves P = segment_moves(L, level): by
    `insertion_values` for single genes (level 1), else evaluated."""
    if level == 1:
        return insertion_values(inp, x, j)
    return _values(inp, neighbours(x, P), j, settings)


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
        P = segment_moves(L, level)
        f = _move_values(inp, x, P, level, j, settings)
        n_eval += len(P)
        b = int(np.argmin(f))
        if f[b] < v - _BETTER:
            x, v, level = neighbours(x, P[b : b + 1])[0], float(f[b]), 1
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
        f = _move_values(inp, x, segment_moves(L, lmax), lmax, j, settings)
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
