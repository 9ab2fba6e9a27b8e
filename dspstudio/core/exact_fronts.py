"""Exact Pareto fronts over the reachable removal states: multi-objective dynamic programming.

Label setting, backwards from the state {root}: a node is a removal state (with efficiency,
also the part removed just before it; with allocability, also the phase of the human span),
and its labels are the non-dominated costs of the rest of the removal from it, each with a
back pointer (the part removed next and the label of the child it leads to). The front of the
whole product is the labels of its first node; every point comes with a witness sequence.

Nodes and costs, per removal of part a from state s into state s - a (METHOD section 4):
  d   max(load(s, a), label)                       (minimax: the worst step)
  p   -(N - t) [a is a value part] + label         (t parts removed before)
  e   pair(l, a) + label, l the part removed just before: a tool change between whoever
      does l and whoever does a (robot tool or "human", decided per state by
      `robot_layers`), and the travel between their centres
  a   the phase of the span of the human steps: 0 before the first human step, 1 within the
      span (each step counts one), 2 after its last (only robot steps follow)
so the fronts hold with the human fallback (who takes a part out depends on the order) too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from dspstudio.core.exact import (
    ExactLimit,
    States,
    _codes,
    _load,
    _root_code,
    _size,
    robot_layers,
)
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, PlanSettings
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.progress import Progress, null_progress

MAX_LABELS = 60_000_000  # labels held over all layers (their back pointers) by default
BYTES_PER_LABEL = 48  # back pointers of every layer, values and keys of two layers
_BLOCK = 1 << 21  # candidate labels pruned at once
TOLERANCE = 1e-9  # objective values closer than this are equal

# (phase before, phase after, cost) of a robot step and of a human step
_ROBOT_STEP = ((0, 0, 0.0), (1, 1, 1.0), (2, 2, 0.0))
_HUMAN_STEP = ((0, 1, 1.0), (0, 2, 0.0), (1, 1, 1.0), (1, 2, 0.0))


@dataclass
class Front:
    """The exact Pareto front of some objectives over every available sequence.

    objectives : letters in "depa" order (e.g. "de", "depa")
    F          : (n, k) normalised objective values, sorted lexicographically
    sequences  : (n, N) int, one witness sequence per point (PlanInput order, root last)
    labels     : labels created over all layers; seconds: the DP's time
    """

    objectives: str
    F: np.ndarray
    sequences: np.ndarray
    labels: int
    seconds: float


def canonical(objectives: str) -> str:
    """The objective letters in "depa" order, each once (DspError-free: callers check)."""
    return "".join(c for c in "depa" if c in objectives)


def _runs(group: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows sorted by group and then by the first k - 1 columns (integer-valued, as labels
    hold them, packed with the group into one int64 key: one sort), and where each run of
    equal keys starts; None when they do not pack."""
    n, k = V.shape
    key = group.astype(np.int64) - int(group.min())
    span = int(key.max()) + 1
    for j in range(k - 1):
        c = V[:, j]
        lo = float(c.min())
        r = int(c.max() - lo) + 1
        if span * r >= 2**62 or not np.array_equal(c, np.round(c)):
            return None
        key = key * r + (c - lo).astype(np.int64)
        span *= r
    order = np.argsort(key)
    ks = key[order]
    starts = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    return order, starts


def nondominated(group: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Indices of the rows of V (n, k) not dominated by a row of the same group (all minimised;
    equal rows, within TOLERANCE, kept once), in no particular order."""
    n, k = V.shape
    if not n:
        return np.zeros(0, dtype=np.int64)
    runs = _runs(group, V)
    if runs is None:  # general columns: a lexicographic sort, each distinct row a run
        order = np.lexsort((*(V[:, j] for j in range(k - 1, -1, -1)), group))
        gs, Ws = group[order], V[order]
        new = np.concatenate([[True], (gs[1:] != gs[:-1]) | (Ws[1:] != Ws[:-1]).any(1)])
        rep = order[new]
    else:  # of rows equal but in the last column only the least can be non-dominated
        order, starts = runs
        last = V[order, -1]
        least = np.minimum.reduceat(last, starts)
        run = np.cumsum(np.isin(np.arange(n), starts)) - 1
        at = np.flatnonzero(last == least[run])
        first = np.concatenate([[True], run[at[1:]] != run[at[:-1]]])
        rep = order[at[first]]
    # rep: one row per run, by group then lexicographically. The least row of each group is
    # non-dominated; it removes the rows it dominates, and the least row alive is the next
    # pivot. Columns kept apart and compacted each pass: most groups are done in a few passes
    g = group[rep]
    cols = [np.ascontiguousarray(V[rep, j]) for j in range(k)]
    pos = rep
    kept = []
    while len(pos):
        head = np.ones(len(g), dtype=bool)
        head[1:] = g[1:] != g[:-1]
        kept.append(pos[head])
        if k == 1:
            break
        gid = np.cumsum(head) - 1
        heads = np.flatnonzero(head)
        alive = np.zeros(len(g), dtype=bool)  # better than the pivot in some column
        for c in cols:  # by more than rounding: sums in another order differ by 1e-12
            alive |= c < c[heads][gid] - TOLERANCE
        g, pos = g[alive], pos[alive]
        cols = [c[alive] for c in cols]
    return np.concatenate(kept)


def exact_front(
    inp: PlanInput,
    st: States,
    objectives: str,
    settings: PlanSettings | None = None,
    max_labels: int = MAX_LABELS,
    progress: Progress = null_progress,
    incumbents: np.ndarray | None = None,
) -> Front:
    """The exact Pareto front of `objectives` (letters of "depa") over the sequences through the
    reachable states `st`, each point with a witness sequence that `evaluate` confirms.

    Bounded: a label whose every completion is matched or beaten by a known available sequence
    (its rest's costs plus the least cost of any way into its node, per objective) is dropped,
    and those sequences join the front. `incumbents` (m, N) are such sequences; by default each
    objective's exact optimum. ExactLimit (a DspError naming the count and the memory) when
    more than `max_labels` labels would be held.
    """
    t0 = time.perf_counter()
    obj = canonical(objectives)
    N, k = inp.n, len(obj)
    if not st.complete:
        return Front(obj, np.zeros((0, k)), np.zeros((0, N), dtype=np.int64), 0, 0.0)
    with_e, with_a = "e" in obj, "a" in obj
    NL = N + 1 if with_e else 1  # the part removed just before (N: none yet)
    P = 3 if with_a else 1
    robot = robot_layers(inp, st) if (with_e or with_a) else None
    codes = _codes(inp, robot) if with_e else None
    d_max = inp.dist.max()
    travel = inp.dist / (2 * N * d_max) if d_max > 0 else np.zeros((N, N))
    change = 1.0 / (2 * (N - 1))
    value = np.asarray(inp.value, dtype=bool)
    # label columns: the integer-valued objectives first, efficiency (a float) last
    inner = "".join(c for c in obj if c != "e") + ("e" if with_e else "")
    col = {c: j for j, c in enumerate(inner)}
    U, U_seq = _incumbents(inp, st, inner, incumbents, settings)
    lower = _prefix_bounds(inp, st)

    # layer N - 1: only the root is left, its own step ends the plan
    last = st.removable(N - 2) if N >= 2 else np.zeros((1, N), dtype=bool)
    lasts = np.flatnonzero(last.any(0)) if with_e else np.array([0])
    lk, lv = [], []
    for ph in range(P):
        if with_a:  # a human root closes an open span; a robot root cannot
            ok = (ph != 2) if inp.manual[inp.root] else (ph != 1)
            if not ok:
                continue
        v = np.zeros((len(lasts), k))
        if with_e:
            code_l = codes[-1][0, lasts]
            v[:, col["e"]] = (code_l != _root_code(inp)) * change + travel[lasts, inp.root]
        lk.append(lasts * P + ph)
        lv.append(v)
    lk = np.concatenate(lk)
    lv = np.concatenate(lv)
    o = np.argsort(lk, kind="stable")
    lk, lv = lk[o], lv[o]
    pointers: list[tuple[np.ndarray, np.ndarray]] = [None] * (N - 1)  # type: ignore[list-item]
    total = len(lk)

    # the phase changes of a step (with allocability), by who does it
    trans = ([(True, *x) for x in _ROBOT_STEP] + [(False, *x) for x in _HUMAN_STEP]
             if with_a else [(True, 0, 0, 0.0)])
    t_ph2 = np.array([x[2] for x in trans])
    t_cost = np.array([x[3] for x in trans])
    for t in range(N - 2, -1, -1):
        progress(N - 2 - t, N - 1, f"exact Pareto front {obj}: {total:,} labels")
        K = st.keys[t]
        # edges: (state, part removed, child state) with what does not depend on the node
        s_idx, a_idx, child, load, rob = _edges(inp, st, t)
        pcost = -(N - t) * value[a_idx].astype(float)
        code_a = np.where(rob, inp.tool_code[a_idx], inp.human_code) if with_e else None
        e_lo = np.searchsorted(s_idx, np.arange(len(K)), side="left")
        e_hi = np.searchsorted(s_idx, np.arange(len(K)), side="right")
        # nodes of layer t: (state, part removed into it, phase), those some prefix reaches
        if with_e and t > 0:
            n_s, n_l = np.nonzero(np.isfinite(lower[t]["e"]))
        else:
            n_s, n_l = np.arange(len(K)), np.full(len(K), N if with_e else 0)
        n_s, n_l = np.repeat(n_s, P), np.repeat(n_l, P)
        n_ph = np.tile(np.arange(P), len(n_s) // P)
        if with_a:
            reached = np.isfinite(lower[t]["a"][n_s, n_ph])
            n_s, n_l, n_ph = n_s[reached], n_l[reached], n_ph[reached]
        nkey = (n_s * NL + n_l) * P + n_ph  # ascending
        # arcs: node x edge of its state x phase after (by the step's agent)
        per = e_hi[n_s] - e_lo[n_s]
        ni = np.repeat(np.arange(len(n_s)), per)
        ej = np.repeat(e_lo[n_s] - np.cumsum(per) + per, per) + np.arange(len(ni))
        if with_a:
            arcs = []
            for i, (robot_step, ph, _, _) in enumerate(trans):
                ok = (rob[ej] == robot_step) & (n_ph[ni] == ph)
                arcs.append((ni[ok], ej[ok], np.full(int(ok.sum()), i, dtype=np.int8)))
            arc_node = np.concatenate([x[0] for x in arcs])
            o = np.argsort(arc_node, kind="stable")
            arc_node = arc_node[o]
            arc_edge = np.concatenate([x[1] for x in arcs])[o]
            arc_t = np.concatenate([x[2] for x in arcs])[o]
        else:
            arc_node, arc_edge, arc_t = ni, ej, np.zeros(len(ni), dtype=np.int8)
        ckey = (child[arc_edge] * NL + (a_idx[arc_edge] if with_e else 0)) * P + t_ph2[arc_t]
        lo = np.searchsorted(lk, ckey, side="left")
        cnt = np.searchsorted(lk, ckey, side="right") - lo
        # the pair cost of each arc (l -> a), with efficiency
        if with_e:
            nl = n_l[arc_node]
            has = nl < N
            between = np.zeros(len(arc_node))
            e_sel = arc_edge[has]
            code_l = codes[t][n_s[arc_node[has]], nl[has]]
            between[has] = ((code_l != code_a[e_sel]) * change
                            + travel[nl[has], a_idx[e_sel]])  # fmt: skip
        # candidates in blocks of whole nodes
        csum = np.cumsum(cnt)
        n_cand = int(csum[-1]) if len(csum) else 0
        new_k, new_v, new_a, new_c = [], [], [], []
        start = 0
        while start < len(arc_node):
            base = int(csum[start - 1]) if start else 0
            stop = int(np.searchsorted(csum, base + _BLOCK, side="right"))
            stop = max(stop, start + 1)
            if stop < len(arc_node):  # end on a node boundary
                stop = int(np.searchsorted(arc_node, arc_node[stop - 1], side="right"))
            sl_ = slice(start, stop)
            c = cnt[sl_]
            m = int(c.sum())
            if m:
                pi = np.repeat(np.arange(start, stop), c)
                li = np.repeat(lo[sl_] - np.cumsum(c) + c, c) + np.arange(m)
                ed = arc_edge[pi]
                V = lv[li]
                if "d" in obj:
                    V[:, col["d"]] = np.maximum(load[ed], V[:, col["d"]])
                if "p" in obj:
                    V[:, col["p"]] += pcost[ed]
                if with_e:
                    V[:, col["e"]] += between[pi]
                if with_a:
                    V[:, col["a"]] += t_cost[arc_t[pi]]
                V = np.round(V, 12)
                gk = arc_node[pi]
                keep = nondominated(gk, V)
                an = arc_node[pi[keep]]
                new_k.append(nkey[an])
                new_v.append(V[keep])
                new_a.append(a_idx[ed[keep]].astype(np.int16))
                new_c.append(li[keep])
            start = stop
        if new_k:
            lk, lv = np.concatenate(new_k), np.concatenate(new_v)
            pa, pc = np.concatenate(new_a), np.concatenate(new_c)
        else:
            lk, lv = np.zeros(0, dtype=np.int64), np.zeros((0, k))
            pa, pc = np.zeros(0, dtype=np.int16), np.zeros(0, dtype=np.int64)
        o = np.argsort(lk, kind="stable")
        lk, lv, pa, pc = lk[o], lv[o], pa[o], pc[o]
        if len(U) and len(lk):  # drop what a known sequence matches whatever the way in
            live = ~_matched(U, _bound(inp, inner, lower[t], lk, lv, NL, P))
            lk, lv, pa, pc = lk[live], lv[live], pa[live], pc[live]
        pointers[t] = (pa, pc)
        total += len(lk)
        if total > max_labels:
            raise ExactLimit(
                f"the exact {obj} Pareto front needs more than {max_labels:,} labels "
                f"({total:,} after {N - 1 - t} of {N - 1} removals, {n_cand:,} candidates in "
                f"the last), which would need at least {_size(total * BYTES_PER_LABEL)}",
                st.count, False, total * BYTES_PER_LABEL)
        if not len(lk):
            break
    # the first node: the whole product, nothing removed before, no human step yet (phase 0)
    start = np.flatnonzero(lk % P == 0)
    F = np.concatenate([_scaled(inp, inner, lv[start]), U])
    keep = nondominated(np.zeros(len(F), dtype=np.int64), F)
    seqs = np.empty((len(keep), N), dtype=np.int64)
    for r, i in enumerate(keep):
        if i >= len(start):  # a known sequence no label beats
            seqs[r] = U_seq[i - len(start)]
            continue
        seq, li = [], int(start[i])
        for t in range(N - 1):
            pa, pc = pointers[t]
            seq.append(int(pa[li]))
            li = int(pc[li])
        seqs[r] = [*seq, inp.root]
    F = F[keep][:, [col[c] for c in obj]]
    o = np.lexsort([F[:, j] for j in range(k - 1, -1, -1)])
    F, seqs = F[o], seqs[o]
    _confirm(inp, obj, F, seqs, settings)
    return Front(obj, F, seqs, total, time.perf_counter() - t0)


def _scaled(inp: PlanInput, inner: str, V: np.ndarray) -> np.ndarray:
    """Label costs (n, k), columns `inner`, as normalised objective values (rounded to 1e-12)."""
    N = inp.n
    F = V.copy()
    n_pp = int(np.sum(inp.value))
    for j, c in enumerate(inner):
        if c == "d":
            F[:, j] = V[:, j] / (12.0 * (N - 1))
        elif c == "p":  # as _normalise
            F[:, j] = 1.0 + V[:, j] / sum(range(N - n_pp + 1, N + 1)) if n_pp else 0.0
        elif c == "a":  # the span over the N - 1 steps (0 with fewer than two human steps)
            F[:, j] = V[:, j] / (N - 1)
    return np.round(F, 12)


def _incumbents(inp: PlanInput, st: States, inner: str, seqs: np.ndarray | None,
                settings: PlanSettings | None) -> tuple[np.ndarray, np.ndarray]:
    """The known available sequences (each objective's exact optimum by default) and their
    objective values (columns `inner`), the non-dominated ones."""
    if seqs is None:
        from dspstudio.core.exact import optimum_over

        found = [optimum_over(inp, st, c, settings).sequence for c in inner]
        seqs = np.array([q for q in found if q is not None], dtype=np.int64).reshape(-1, inp.n)
    seqs = np.asarray(seqs, dtype=np.int64).reshape(-1, inp.n)
    ev = evaluate(inp, seqs, settings)
    seqs = seqs[ev.available]
    U = np.round(ev.F[ev.available][:, [OBJECTIVE_KEYS[c] for c in inner]], 12)
    keep = nondominated(np.zeros(len(U), dtype=np.int64), U)
    return U[keep], seqs[keep]


def _edges(inp: PlanInput, st: States, t: int) -> tuple[np.ndarray, ...]:
    """The removals of layer t, by state: (state, part, child state in layer t + 1, the load
    CS of the part against the rest, whether the robot does it), computed once per `st`."""
    key = ("edges", t)
    if key not in st._cache:
        K = st.keys[t]
        s_idx, a_idx = np.nonzero(st.removable(t))  # by state
        child = np.empty(len(s_idx), dtype=np.int64)
        load = np.empty(len(s_idx))
        W = K.shape[1]
        for a in np.unique(a_idx):
            sel = a_idx == a
            m = np.zeros(W, dtype=np.uint64)
            m[a // 64] = np.uint64(1) << np.uint64(a % 64)
            child[sel] = st.index(t + 1, K[s_idx[sel]] & ~m)
            load[sel] = _load(inp, K[s_idx[sel]], int(a))
        rob = robot_layers(inp, st)[t + 1][child, a_idx]
        st._cache[key] = (s_idx, a_idx, child, load, rob)
    return st._cache[key]


def _prefix_bounds(inp: PlanInput, st: States) -> list[dict[str, np.ndarray]]:
    """Per layer, the least cost of any removal prefix into each state, per objective (forward
    DP): "d" and "p" per state (S_t,), "e" per state and last part (S_t, N), "a" per state and
    phase of the human span (S_t, 3); inf where no prefix leads. Computed once per `st`."""
    if "lower" in st._cache:
        return st._cache["lower"]
    N = inp.n
    value = np.asarray(inp.value, dtype=bool)
    codes = _codes(inp, robot_layers(inp, st))
    d_max = inp.dist.max()
    travel = inp.dist / (2 * N * d_max) if d_max > 0 else np.zeros((N, N))
    change = 1.0 / (2 * (N - 1))
    # nothing before the first step: no pair cost into it, no human step yet
    out = [{"d": np.zeros(1), "p": np.zeros(1), "e": np.zeros((1, N)),
            "a": np.array([[0.0, np.inf, np.inf]])}]
    for t in range(len(st.keys) - 1):
        s_idx, a_idx, child, load, rob = _edges(inp, st, t)
        S2 = len(st.keys[t + 1])
        now = out[t]
        nxt = {"d": np.full(S2, np.inf), "p": np.full(S2, np.inf),
               "e": np.full((S2, N), np.inf), "a": np.full((S2, 3), np.inf)}
        np.minimum.at(nxt["d"], child, np.maximum(now["d"][s_idx], load))
        np.minimum.at(nxt["p"], child, now["p"][s_idx] - (N - t) * value[a_idx])
        if t == 0:
            e = np.zeros(len(s_idx))
        else:
            code_a = codes[t + 1][child, a_idx]
            pair = (codes[t][s_idx] != code_a[:, None]) * change + travel[:, a_idx].T
            e = (now["e"][s_idx] + pair).min(1)
        np.minimum.at(nxt["e"], (child, a_idx), e)
        for table, who in ((_ROBOT_STEP, rob), (_HUMAN_STEP, ~rob)):
            for ph, ph2, cost in table:
                np.minimum.at(nxt["a"][:, ph2], child[who], now["a"][s_idx[who], ph] + cost)
        out.append(nxt)
    st._cache["lower"] = out
    return out


def _bound(inp: PlanInput, inner: str, lower: dict[str, np.ndarray], lk: np.ndarray,
           lv: np.ndarray, NL: int, P: int) -> np.ndarray:
    """The least normalised objectives of any sequence through each label: its node's least
    prefix cost combined with the label's cost of the rest."""
    s = lk // (NL * P)
    B = lv.copy()
    for j, c in enumerate(inner):
        if c == "d":
            B[:, j] = np.maximum(lower["d"][s], lv[:, j])
        elif c == "p":
            B[:, j] = lower["p"][s] + lv[:, j]
        elif c == "e":
            last = (lk // P) % NL
            lo = np.zeros(len(lk))
            has = last < inp.n
            lo[has] = lower["e"][s[has], last[has]]
            B[:, j] = lo + lv[:, j]
        elif c == "a":
            B[:, j] = lower["a"][s, lk % P] + lv[:, j]
    return _scaled(inp, inner, B)


def _matched(U: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(n,) bool: some row of U (m, k) is at most B's row (n, k) in every column (within
    1e-12). U's rows are grouped by all but two columns, and within a group the least of the
    last column over the rows up to a value of the other is a staircase: one binary search a
    row of B per group, not m comparisons."""
    n, k = B.shape
    out = np.zeros(n, dtype=bool)
    if not len(U) or not n:
        return out
    B = B + 1e-12
    if k == 1:
        return B[:, 0] >= U[:, 0].min()
    distinct = [len(np.unique(U[:, j])) for j in range(k)]
    x, y = sorted(np.argsort(distinct, kind="stable")[-2:])
    rest = [j for j in range(k) if j not in (x, y)]
    keys = np.unique(U[:, rest], axis=0) if rest else np.zeros((1, 0))
    for key in keys:
        sub = U[(U[:, rest] == key).all(1)] if rest else U
        o = np.argsort(sub[:, x], kind="stable")
        xs, stair = sub[o, x], np.minimum.accumulate(sub[o, y])
        ok = ~out
        for j, v in zip(rest, key, strict=True):
            ok &= B[:, j] >= v
        rows = np.flatnonzero(ok)
        i = np.searchsorted(xs, B[rows, x], side="right") - 1
        hit = i >= 0
        hit[hit] = stair[i[hit]] <= B[rows[hit], y]
        out[rows[hit]] = True
    return out


def _confirm(inp: PlanInput, obj: str, F: np.ndarray, seqs: np.ndarray,
             settings: PlanSettings | None) -> None:
    """Each witness sequence is available and scores its point (the DP agrees with `evaluate`)."""
    if not len(seqs):
        return
    ev = evaluate(inp, seqs, settings)
    cols = [OBJECTIVE_KEYS[c] for c in obj]
    bad = ~ev.available | (np.abs(ev.F[:, cols] - F) > 1e-9).any(1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise AssertionError(f"exact front {obj} disagrees with evaluate: {F[i]} vs "
                             f"{ev.F[i, cols]} (available {bool(ev.available[i])})")


PAIRS = ("dp", "de", "da", "pa", "ep", "ea")  # the cheap ones first: their witnesses bound the rest


def all_fronts(
    inp: PlanInput,
    st: States,
    settings: PlanSettings | None = None,
    max_labels: int = MAX_LABELS,
    progress: Progress = null_progress,
    fronts: tuple[str, ...] = (*PAIRS, "depa"),
) -> tuple[dict[str, Front], dict[str, str]]:
    """The exact fronts of `fronts` (each pair of objectives, then all four), each bounded by
    the witness sequences of the optima and of the fronts before it. Returns the fronts and,
    for those beyond `max_labels`, why they were skipped."""
    from dspstudio.core.exact import optimum_over

    known = [r.sequence for c in "depa"
             if (r := optimum_over(inp, st, c, settings)).sequence is not None]
    out: dict[str, Front] = {}
    skipped: dict[str, str] = {}
    for i, obj in enumerate(fronts):
        progress(i, len(fronts), f"exact Pareto front {obj}")
        seeds = np.concatenate([np.asarray(known, dtype=np.int64).reshape(-1, inp.n),
                                *(f.sequences for f in out.values())])
        try:
            out[obj] = exact_front(inp, st, obj, settings, max_labels, incumbents=seeds)
        except ExactLimit as exc:
            skipped[obj] = str(exc)
    progress(len(fronts), len(fronts), "exact Pareto fronts done")
    return out, skipped


def pareto_front(inp: PlanInput, st: States, pair: str) -> np.ndarray:
    """The exact Pareto front of two objectives (e.g. "dp"): (n, 2) normalised values, sorted
    by the first."""
    return exact_front(inp, st, pair).F


# -- how a searched front compares with the exact one ----------------------------------------


def nondominated_rows(F: np.ndarray) -> np.ndarray:
    """(n, k) -> the non-dominated rows (duplicates once), sorted lexicographically."""
    F = np.round(np.asarray(F, dtype=float), 12)
    G = F[nondominated(np.zeros(len(F), dtype=np.int64), F)] if len(F) else F
    return G[np.lexsort([G[:, j] for j in range(G.shape[1] - 1, -1, -1)])] if len(G) else G


def hypervolume(F: np.ndarray) -> float:
    """The volume the points F (n, k) dominate (minimised) up to the reference point 1 in every
    objective (each objective lies in [0, 1]); pymoo's exact computation."""
    from pymoo.indicators.hv import HV

    F = np.asarray(F, dtype=float)
    if not len(F):
        return 0.0
    F = F[(F < 1.0).all(1)]
    return float(HV(ref_point=np.ones(F.shape[1]))(F)) if len(F) else 0.0


def score_front(exact: np.ndarray, found: np.ndarray, tol: float = 1e-9) -> dict:
    """How a searched front (n, k) compares with the exact one (m, k): the hypervolume ratio
    (reference point 1 in every objective) and how many exact Pareto points it holds."""
    exact = np.asarray(exact, dtype=float)
    found = nondominated_rows(np.asarray(found, dtype=float).reshape(-1, exact.shape[1]))
    hv_exact = hypervolume(exact)
    hits = sum(bool(len(found)) and bool((np.abs(found - p).max(1) <= tol).any()) for p in exact)
    return {
        "exact_points": len(exact),
        "found_points": int(hits),
        "hypervolume_ratio": hypervolume(found) / hv_exact if hv_exact > 0 else 1.0,
    }


@dataclass
class SearchSeeds:
    """Exact sequences a search starts from: each objective's optimum and the points of the
    exact pairwise fronts (a sequence each), with the values they give."""

    sequences: np.ndarray  # (M, N) int, PlanInput order, root last
    optima: dict[str, float]  # objective name -> exact optimum
    fronts: dict[str, np.ndarray]  # pair -> (n, 2) exact front
    skipped: dict[str, str]  # pair -> why its front was not computed
    states: int
    seconds: float


def search_seeds(inp: PlanInput, settings: PlanSettings) -> SearchSeeds | None:
    """The exact seeds of a search within the settings' budget, or None beyond it or without a
    sequence: each objective's optimum and the pairwise fronts' points up to
    `exact_seed_states` reachable states (`exact_seed_labels` labels a front), the optima alone
    up to `exact_optima_states` (DP is a few seconds where the fronts would take a minute)."""
    from dspstudio.core.exact import optimum_over, reachable_states
    from dspstudio.core.plan_settings import OBJECTIVES

    if settings.exact_seed_states <= 0:
        return None
    t0 = time.perf_counter()
    try:
        st = reachable_states(inp, max(settings.exact_seed_states, settings.exact_optima_states))
    except ExactLimit:
        return None
    if not st.complete:
        return None
    optima, seqs = {}, []
    for c in "depa":
        r = optimum_over(inp, st, c, settings)
        if r.sequence is not None:
            optima[OBJECTIVES[OBJECTIVE_KEYS[c]]] = float(r.value)
            seqs.append(r.sequence)
    if st.count <= settings.exact_seed_states:
        fronts, skipped = all_fronts(inp, st, settings, settings.exact_seed_labels, fronts=PAIRS)
    else:
        fronts = {}
        skipped = dict.fromkeys(PAIRS, f"{st.count:,} reachable removal states, more than "
                                       f"exact_seed_states {settings.exact_seed_states:,}")
    seqs = np.concatenate([np.array(seqs, dtype=np.int64).reshape(-1, inp.n),
                           *(f.sequences for f in fronts.values())])
    _, first = np.unique(seqs, axis=0, return_index=True)
    return SearchSeeds(seqs[np.sort(first)], optima, {k: f.F for k, f in fronts.items()},
                       skipped, st.count, time.perf_counter() - t0)
