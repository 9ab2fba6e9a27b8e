"""Selective disassembly: the shortest available partial sequence that frees a set of targets.

A partial sequence s_1..s_L removes parts one by one under every constraint of METHOD section 3
(one free straight withdrawal or flexible, a clear robot motion or a human step, touching the
remaining parts), the root never among them, until every target is off; the parts left behind
stay assembled and need not come apart.

Only parts that could block a target, or block a part that blocks one, ever need to come off
(`relevant_parts`): removing any other part frees nothing and only takes contact away from the
rest. So the breadth-first search over removal states runs over those parts alone, and is exact:
its first layer holding a state without the targets gives the shortest length, and every
sequence of that length is then compared in the four objectives of the steps taken
(`partial_objectives`). Above `max_states` states a genetic search over priority lists takes over.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dspstudio.core.ccg import never_removable, removable
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import PlanInput, evaluate, robot_steps


@dataclass(frozen=True)
class SelectiveSettings:
    """Limits of the selective search, stored with each run."""

    max_states: int = 200_000  # removal states of the breadth-first search before the GA
    max_sequences: int = 50_000  # shortest sequences compared in the objectives
    generations: int = 60  # GA fallback: generations, population, seed
    population: int = 40
    seed: int = 0
    mutation_rate: float = 0.5

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class SelectiveResult:
    """What the selective search found.

    sequence : (L,) int, PlanInput indices in removal order (no root), None when none frees
               the targets
    F        : (4,) float, objectives of the steps taken (`partial_objectives`)
    exact    : the breadth-first search ran to the end (the length is the true minimum and the
               objectives the best over every sequence of that length, when `compared` did not
               hit the limit)
    states   : removal states examined; compared : shortest sequences scored
    relevant : (N,) bool, parts that may have to come off for the targets
    never    : targets no sequence frees (empty when found)
    """

    sequence: np.ndarray | None
    F: np.ndarray | None
    exact: bool
    states: int
    compared: int
    relevant: np.ndarray
    never: list[int]
    method: str


def relevant_parts(inp: PlanInput, targets: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """(N,) bool: the targets and, transitively, every part that blocks a relevant part along a
    direction (or a robot motion) the parts in `stay` (never removed) leave open."""
    n = inp.n
    rel = np.zeros(n, dtype=bool)
    rel[np.asarray(targets, dtype=np.int64)] = True
    todo = list(np.flatnonzero(rel))
    eye = np.eye(n, dtype=bool)
    while todo:
        k = todo.pop()
        block = np.zeros(n, dtype=bool)
        if not inp.flexible[k]:
            for j in range(inp.if_.shape[0]):
                b = ~inp.if_[j, :, k] & ~eye[k]
                if not (b & stay).any():  # a direction a staying part blocks never opens
                    block |= b
        if inp.motion is not None and inp.needs_motion[k]:  # others fall back to a human
            for m in np.flatnonzero(inp.motion.part == k):
                b = ~inp.motion.mf[m] & ~eye[k]
                if not (b & stay).any():
                    block |= b
        new = block & ~rel & ~stay
        rel |= new
        todo.extend(np.flatnonzero(new).tolist())
    return rel


def partial_objectives(inp: PlanInput, X: np.ndarray) -> np.ndarray:
    """(n, 4) objectives of partial sequences X (n, L) of the steps taken.

    The remaining assembly, held at the root, closes the plan as the root closes a full one:
    f_d is the worst load of a step against the parts remaining, over 12 (N - 1); f_e counts
    the tool changes and the travel along the steps and on to the root, over L and (L + 1)
    D_max; f_p scores the value parts by their positions N - t + 1 against the best possible
    for every value part of the product; f_a is the span of the human steps (root included)
    over L. A sequence that takes every part but the root scores exactly as `evaluate`.
    """
    X = np.asarray(X, dtype=np.int64)
    n_seq, L = X.shape
    N = inp.n
    Y = np.concatenate([X, np.full((n_seq, 1), inp.root, dtype=np.int64)], axis=1)
    F = np.zeros((n_seq, 4))
    # load of step t: CS[i, s_t] over i not among s_1..s_t
    cs = inp.cs.T.astype(np.int64)  # cs[k, i] = CS[i, k]
    total = cs.sum(1) - np.diag(cs)
    load = total[X].copy()
    for t in range(L):
        for u in range(t):
            load[:, t] -= cs[X[:, t], X[:, u]]
    F[:, 0] = load.max(1) / (12.0 * (N - 1))
    # who does each step: as in a full sequence (the parts remaining after step t are the same
    # whatever follows), the root by its label
    robot = np.ones((n_seq, L + 1), dtype=bool)
    if L:
        robot[:, :L] = robot_steps(inp, np.array([padded(inp, x) for x in X]))[:, :L]
    robot[:, L] = ~inp.manual[inp.root]
    tc = np.where(robot, inp.tool_code[Y], inp.human_code)
    n_tc = (tc[:, :-1] != tc[:, 1:]).sum(1)
    travel = inp.dist[Y[:, :-1], Y[:, 1:]].sum(1)
    d_max = inp.dist.max()
    F[:, 1] = 0.5 * (n_tc / L + (travel / ((L + 1) * d_max) if d_max > 0 else 0.0))
    pos = N - np.arange(L + 1)
    n_pp = int(inp.value.sum())
    if n_pp:
        F[:, 2] = 1.0 - (inp.value[Y] * pos).sum(1) / np.arange(N - n_pp + 1, N + 1).sum()
    man = ~robot
    if int(man.sum(1).max(initial=0)) >= 2:
        first = np.argmax(man, axis=1)
        last = L - np.argmax(man[:, ::-1], axis=1)
        F[:, 3] = np.where(man.sum(1) >= 2, (last - first) / L, 0.0)
    return F


def padded(inp: PlanInput, steps: np.ndarray) -> np.ndarray:
    """A full sequence whose first len(steps) steps are `steps`: the rest after, root last."""
    steps = [int(k) for k in steps]
    rest = [k for k in range(inp.n) if k not in set(steps) and k != inp.root]
    return np.array([*steps, *rest, inp.root], dtype=np.int64)


def steps_ok(inp: PlanInput, X: np.ndarray, settings: PlanSettings | None = None) -> np.ndarray:
    """(n, L) bool, each step of partial sequences X valid (order, motion and stability)."""
    X = np.asarray(X, dtype=np.int64)
    L = X.shape[1]
    ev = evaluate(inp, np.array([padded(inp, x) for x in X]), settings)
    return (ev.order_ok & ev.motion_ok & ev.stable_ok)[:, :L]


def best_index(F: np.ndarray) -> int:
    """The row with the lowest sum of objectives, ties broken by f_d, f_e, f_p, f_a."""
    return int(np.lexsort((F[:, 3], F[:, 2], F[:, 1], F[:, 0], np.round(F.sum(1), 12)))[0])


def _key(alive: np.ndarray) -> bytes:
    return np.packbits(alive).tobytes()


def shortest_partial(
    inp: PlanInput, targets: list[int] | np.ndarray, settings: SelectiveSettings | None = None
) -> SelectiveResult:
    """The shortest available partial sequence removing every target, best in the objectives
    among the shortest; breadth-first over removal states, a GA above `max_states`."""
    s = settings or SelectiveSettings()
    targets = np.unique(np.asarray(targets, dtype=np.int64))
    n = inp.n
    stay = never_removable(inp)
    never = [int(k) for k in targets if stay[k]]
    rel = relevant_parts(inp, targets, stay)
    if never:
        return SelectiveResult(None, None, True, 0, 0, rel, never, "breadth-first")
    tmask = np.zeros(n, dtype=bool)
    tmask[targets] = True
    start = np.ones(n, dtype=bool)
    layers = [(start[None, :], [])]  # per depth: alive rows, edges (src, part, dst)
    seen = {_key(start)}
    states = 1
    goal_depth = None
    while True:
        alive = layers[-1][0]
        if not (alive & tmask).any(1).all():
            goal_depth = len(layers) - 1
            break
        ok = removable(inp, alive) & rel[None, :]
        src, part = np.nonzero(ok)
        if not len(src):
            break
        nxt = alive[src].copy()
        nxt[np.arange(len(src)), part] = False
        index: dict[bytes, int] = {}
        rows, edges = [], []
        for e in range(len(src)):
            key = _key(nxt[e])
            d = index.get(key)
            if d is None:
                if key in seen:  # reached already at a smaller depth (cannot happen: each
                    continue  # step removes one part), kept for safety
                d = index[key] = len(rows)
                rows.append(nxt[e])
            edges.append((int(src[e]), int(part[e]), d))
        seen.update(index)
        states += len(rows)
        layers[-1] = (layers[-1][0], edges)
        layers.append((np.array(rows), []))
        if states > s.max_states:
            return _genetic(inp, targets, rel, s, states)
    if goal_depth is None:
        reached = np.zeros(n, dtype=bool)
        for alive, _ in layers:
            reached |= (~alive).any(0)
        left = [int(k) for k in targets if not reached[k]]
        return SelectiveResult(None, None, True, states, 0, rel, left or [int(k) for k in targets],
                               "breadth-first")
    # the states on a shortest path: those at the goal depth without targets, and back
    good = [None] * (goal_depth + 1)
    good[goal_depth] = ~(layers[goal_depth][0] & tmask).any(1)
    for d in range(goal_depth - 1, -1, -1):
        g = np.zeros(len(layers[d][0]), dtype=bool)
        for a, _, b in layers[d][1]:
            if good[d + 1][b]:
                g[a] = True
        good[d] = g
    succ = [dict() for _ in range(goal_depth)]
    for d in range(goal_depth):
        for a, k, b in layers[d][1]:
            if good[d + 1][b]:
                succ[d].setdefault(a, []).append((k, b))
    seqs: list[list[int]] = []
    stack = [(0, 0, [])]
    while stack and len(seqs) < s.max_sequences:
        d, a, path = stack.pop()
        if d == goal_depth:
            seqs.append(path)
            continue
        for k, b in reversed(succ[d].get(a, [])):
            stack.append((d + 1, b, [*path, k]))
    complete = not stack
    if goal_depth == 0:
        return SelectiveResult(np.zeros(0, dtype=np.int64), np.zeros(4), True, states, 1, rel, [],
                               "breadth-first")
    X = np.array(seqs, dtype=np.int64)
    F = partial_objectives(inp, X)
    b = best_index(F)
    method = "breadth-first over removal states"
    if not complete:
        method += f" (objectives compared over the first {len(seqs)} shortest sequences)"
    return SelectiveResult(X[b], F[b], complete, states, len(seqs), rel, [], method)


def _decode(inp: PlanInput, order: np.ndarray, tmask: np.ndarray, rel: np.ndarray) -> list[int]:
    """A priority list as a partial sequence: each step the first relevant part in `order`
    removable now, until the targets are off; then steps that are not needed are dropped."""
    alive = np.ones(inp.n, dtype=bool)
    seq: list[int] = []
    rank = np.empty(inp.n, dtype=np.int64)
    rank[order] = np.arange(len(order))
    while (alive & tmask).any():
        ok = removable(inp, alive[None, :])[0] & rel & alive
        if not ok.any():
            return []
        cand = np.flatnonzero(ok)
        # a target as soon as it can go, else the first in priority order
        t = cand[tmask[cand]]
        k = int(t[np.argmin(rank[t])]) if len(t) else int(cand[np.argmin(rank[cand])])
        seq.append(k)
        alive[k] = False
    changed = True
    while changed:  # drop a step when the rest stays valid
        changed = False
        for i in range(len(seq)):
            if tmask[seq[i]]:
                continue
            trial = seq[:i] + seq[i + 1:]
            if steps_ok(inp, np.array([trial]))[0].all():
                seq, changed = trial, True
                break
    return seq


def _genetic(inp: PlanInput, targets: np.ndarray, rel: np.ndarray, s: SelectiveSettings,
             states: int) -> SelectiveResult:
    """A genetic search over priority lists of the relevant parts (order crossover, swap
    mutation, elitist): fitness is the length, then the objectives of the steps taken."""
    rng = np.random.default_rng(s.seed)
    tmask = np.zeros(inp.n, dtype=bool)
    tmask[targets] = True
    genes = np.flatnonzero(rel)
    pop = [rng.permutation(genes) for _ in range(s.population)]
    cache: dict[tuple, tuple] = {}

    def fitness(order: np.ndarray) -> tuple:
        seq = _decode(inp, order, tmask, rel)
        if not seq:
            return (np.inf, np.inf, ()), seq
        key = tuple(seq)
        if key not in cache:
            F = partial_objectives(inp, np.array([seq]))[0]
            cache[key] = (len(seq), float(F.sum()), tuple(F))
        return cache[key], seq

    scored = [(fitness(o), o) for o in pop]
    for _ in range(s.generations):
        scored.sort(key=lambda x: x[0][0][:2])
        elite = scored[: s.population // 2]
        children = []
        while len(children) < s.population - len(elite):
            a, b = (elite[i][1] for i in rng.choice(len(elite), 2, replace=False))
            lo, hi = sorted(rng.choice(len(genes) + 1, 2, replace=False))
            middle = a[lo:hi]
            rest = [g for g in b if g not in set(middle.tolist())]
            child = np.array([*rest[:lo], *middle, *rest[lo:]], dtype=np.int64)
            if rng.random() < s.mutation_rate and len(child) > 1:
                i, j = rng.choice(len(child), 2, replace=False)
                child[[i, j]] = child[[j, i]]
            children.append(child)
        scored = elite + [(fitness(c), c) for c in children]
    scored.sort(key=lambda x: x[0][0][:2])
    (fit, seq), _ = scored[0]
    if not seq:
        return SelectiveResult(None, None, False, states, len(cache), rel,
                               [int(k) for k in targets], "genetic search (none found)")
    return SelectiveResult(np.array(seq, dtype=np.int64), np.array(fit[2]), False, states,
                           len(cache), rel, [], "genetic search over priority lists")
