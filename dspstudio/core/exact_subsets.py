"""The subset DP of exact optima (all 2^(N-1) subsets, up to 20 parts): the reference that the
reachable-state search of core/exact.py is tested and benchmarked against."""

from __future__ import annotations

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.exact import ExactResult
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, OBJECTIVES, PlanSettings
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.errors import DspError


def _bitcount(m: np.ndarray) -> np.ndarray:
    return np.bitwise_count(m.astype(np.uint64)).astype(np.int64)


def _masks_by_size(L: int) -> list[np.ndarray]:
    """Masks over L bits grouped by popcount: list index = popcount, (C(L, k),) int64 each."""
    allm = np.arange(1 << L, dtype=np.int64)
    cnt = _bitcount(allm)
    return [allm[cnt == k] for k in range(L + 1)]


def _removal_table(inp: PlanInput, others: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """ok[s, a]: part others[a] (in mask s) can be removed, leaving mask s minus a plus the root.

    masks : (S,) int64 over len(others) bits -> (S, L) bool (False where a is not in the mask)
    """
    L = len(others)
    bit = np.int64(1) << np.arange(L, dtype=np.int64)
    root = inp.root
    ok = np.zeros((len(masks), L), dtype=bool)
    for a in range(L):
        k = others[a]
        has = (masks & bit[a]) != 0
        rest = masks & ~bit[a]  # remaining non-root parts after the removal
        # order: a direction j free of every remaining part (root included)
        order = np.zeros(len(masks), dtype=bool)
        if inp.flexible[k]:
            order[:] = True
        else:
            for j in range(6):
                if not inp.if_[j, root, k]:
                    continue
                blockers = int(np.sum(bit[~inp.if_[j, others, k]]))
                order |= (rest & blockers) == 0
        touch = int(np.sum(bit[inp.ct[others, k]]))
        stable = ((rest & touch) != 0) | bool(inp.ct[root, k])
        motion = np.ones(len(masks), dtype=bool)
        if inp.motion is not None and inp.needs_motion[k]:  # the others fall back to a human
            motion[:] = False
            mine = np.flatnonzero(inp.motion.part == k)
            bad_masks = set()
            for m in mine:
                if inp.motion.mf[m, root]:
                    bad_masks.add(int(np.sum(bit[~inp.motion.mf[m, others].astype(bool)])))
            for bm in bad_masks:
                motion |= (rest & bm) == 0
        ok[:, a] = has & order & stable & motion
    return ok


def subset_optimum(
    inp: PlanInput, objective: str, settings: PlanSettings | None = None
) -> ExactResult:
    """The minimum of one objective by DP over every subset of the non-root parts.

    2^(N-1) states (efficiency also carries the last removed part); the reference that
    `exact_optimum` is tested against. DspError above `settings.exact_max_parts`.
    """
    settings = settings or PlanSettings()
    if objective not in OBJECTIVE_KEYS:
        raise DspError(f"unknown objective {objective!r}; use d, e, p or a")
    N = inp.n
    if objective in "ea" and inp.motion is not None and (~inp.needs_motion & ~inp.manual).any():
        raise DspError(
            "the subset DP scores efficiency and allocability with each part's agent fixed; "
            "with the human fallback (who takes a part out depends on the order) use "
            "exact_optimum"
        )
    if N > settings.exact_max_parts:
        raise DspError(
            say(f"exact optimum is limited to {settings.exact_max_parts} non-ignored parts, the "
                f"product has {N}; use the genetic search (", Action("plan"),
                " without --exact) or mark parts as ignore")
        )
    others = np.array([k for k in range(N) if k != inp.root], dtype=np.int64)
    L = N - 1
    layers = _masks_by_size(L)
    bit = np.int64(1) << np.arange(L, dtype=np.int64)
    full = (1 << L) - 1
    if objective == "e":
        value, seq = _dp_efficiency(inp, others, layers, bit)
    else:
        value, seq = _dp_subset(inp, others, layers, bit, objective)
    if seq is None:
        return ExactResult(OBJECTIVES[OBJECTIVE_KEYS[objective]], None, None, full + 1)
    # the DP's own value must equal the objective's definition on its sequence
    ev = evaluate(inp, seq[None, :], settings)
    f = float(ev.F[0, OBJECTIVE_KEYS[objective]])
    if not ev.available[0] or abs(f - value) > 1e-9:
        raise AssertionError(f"exact DP disagrees with evaluate: {value} vs {f}")
    return ExactResult(OBJECTIVES[OBJECTIVE_KEYS[objective]], f, seq, full + 1)


def _step_cost(
    inp: PlanInput, others: np.ndarray, masks: np.ndarray, a: int, objective: str, bit: np.ndarray
) -> np.ndarray:
    """Cost of removing others[a] from the parts of `masks` (a in the mask, root remaining)."""
    k = others[a]
    rest = masks & ~bit[a]
    if objective == "d":
        w = inp.cs[others, k]
        load = ((rest[:, None] & bit[None, :]) != 0) @ w + inp.cs[inp.root, k]
        return load.astype(float)
    if objective == "p":
        pos = _bitcount(masks) + 1  # parts present before the removal, root included
        return np.where(inp.value[k], -pos, 0).astype(float)
    # a: the step lies after the first manual removal and a manual part is still present
    man = int(np.sum(bit[inp.manual[others]]))
    present = ((masks & man) != 0) | bool(inp.manual[inp.root])
    started = (masks & man) != man
    return (present & started).astype(float)


def _dp_subset(inp, others, layers, bit, objective):
    """Bottleneck (d) or additive (p, a) DP: best[m] = optimum to dismantle mask m down to root."""
    L = len(others)
    N = inp.n
    best = np.full(1 << L, np.inf)
    choice = np.full(1 << L, -1, dtype=np.int64)
    best[0] = 0.0
    if objective == "a" and inp.manual[inp.root] and inp.manual.sum() >= 2:
        best[0] = 1.0  # the root is the last manual part: its own step ends the span
    for k in range(1, L + 1):
        masks = layers[k]
        ok = _removal_table(inp, others, masks)
        cand = np.full((len(masks), L), np.inf)
        for a in range(L):
            sel = ok[:, a]
            if not sel.any():
                continue
            m = masks[sel]
            c = _step_cost(inp, others, m, a, objective, bit)
            nxt = best[m & ~bit[a]]
            cand[sel, a] = np.maximum(c, nxt) if objective == "d" else c + nxt
        a_best = np.argmin(cand, axis=1)
        best[masks] = cand[np.arange(len(masks)), a_best]
        choice[masks] = np.where(np.isfinite(best[masks]), a_best, -1)
    full = (1 << L) - 1
    if not np.isfinite(best[full]):
        return None, None
    seq, m = [], full
    while m:
        a = int(choice[m])
        seq.append(int(others[a]))
        m &= ~int(bit[a])
    seq.append(inp.root)
    v = best[full]
    if objective == "d":
        value = v / (12.0 * (N - 1))
    elif objective == "p":
        n_pp = int(inp.value.sum())
        r_max = sum(range(N - n_pp + 1, N + 1))
        value = 1.0 + v / r_max if n_pp else 0.0
    else:
        value = v / (N - 1) if inp.manual.sum() >= 2 else 0.0
    return float(value), np.array(seq, dtype=np.int64)


def _dp_efficiency(inp, others, layers, bit):
    """best[m, p] = least cost to dismantle mask m (plus root) when part p was removed just before.

    Cost of consecutive (p, a): [tool change] / (2 (N-1)) + distance / (2 N D_max).
    """
    L = len(others)
    N = inp.n
    d_max = inp.dist.max()
    idx = np.append(others, inp.root)  # column p in 0..L-1 = others, L = nothing yet
    tc = inp.tool_code
    pair = (tc[idx[:L], None] != tc[None, idx]).astype(float) / (2 * (N - 1))
    if d_max > 0:
        pair += inp.dist[np.ix_(idx[:L], idx)] / (2 * N * d_max)
    # pair[p, q]: p in others, q in others (0..L-1) or root (L)
    best = np.full((1 << L, L), np.inf)
    choice = np.full((1 << L, L), -1, dtype=np.int8)
    best[0, :] = pair[:, L]  # only the root is left: one last pair p -> root
    for k in range(1, L + 1):
        masks = layers[k]
        ok = _removal_table(inp, others, masks)
        b = np.full((len(masks), L), np.inf)  # [mask, p], running minimum over a
        ch = np.full((len(masks), L), -1, dtype=np.int8)
        for a in range(L):
            sel = np.flatnonzero(ok[:, a])
            if not len(sel):
                continue
            nxt = best[masks[sel] & ~bit[a], a]  # (S,)
            val = pair[:, a][None, :] + nxt[:, None]
            better = val < b[sel]
            b[sel] = np.where(better, val, b[sel])
            ch[sel] = np.where(better, a, ch[sel])
        best[masks] = b
        choice[masks] = ch
    full = (1 << L) - 1
    # the first removal has no predecessor
    first = np.full(L, np.inf)
    ok_full = _removal_table(inp, others, np.array([full], dtype=np.int64))[0]
    for a in range(L):
        if ok_full[a]:
            first[a] = best[full & ~int(bit[a]), a]
    if not np.isfinite(first).any():
        return None, None
    a = int(np.argmin(first))
    seq = [int(others[a])]
    m = full & ~int(bit[a])
    while m:
        a2 = int(choice[m, a])
        seq.append(int(others[a2]))
        m &= ~int(bit[a2])
        a = a2
    seq.append(inp.root)
    return float(first.min()), np.array(seq, dtype=np.int64)
