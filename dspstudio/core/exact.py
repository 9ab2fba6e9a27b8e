"""Exact optima over the reachable removal states: a breadth-first search, then per-objective DP.

A state is the set of parts still there (the root always). From the whole product, each step
removes one part that is removable in that state under every constraint of METHOD section 3
(a free straight withdrawal or flexible, a clear robot motion or manual, touching the rest; the
threaded joints are in IF already), and the root is never removed: the states reached are the
only ones an available sequence passes through, far fewer than all subsets on real products.
States are bit keys over the parts, `(S, W)` uint64 per layer (layer t = t parts removed),
sorted, so a child is found by binary search and nothing is a Python object per state.

Recurrences, backwards from the state {root}:
  d   best[s] = min_a max(load(s, a), best[s - a])            (minimax over steps)
  p,a best[s] = min_a cost(s, a) + best[s - a]                 (additive)
  e   best[s, l] = min_a pair(l, a) + best[s - a, a]           (l = part removed just before)
The exact Pareto fronts of several objectives: core/exact_fronts.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dspstudio.advice import Action, Advice, say
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, OBJECTIVES, PlanSettings
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.errors import DspError
from dspstudio.progress import Progress, null_progress

MEMORY_BUDGET = 8 * 2**30  # bytes the default --max-states is sized for
PARETO_MAX_LABELS = 20_000_000  # candidate labels per layer beyond which a front is skipped
_CHUNK = 1 << 22  # array elements per vectorised block


class ExactLimit(DspError):
    """The reachable states (or a front's labels) are beyond the limit; nothing was computed."""

    def __init__(self, message: str | Advice, states: int, complete: bool, needed: int) -> None:
        super().__init__(message)
        self.states = states  # counted so far (the whole count when complete)
        self.complete = complete
        self.needed = needed  # bytes the search would need (at least, when not complete)


@dataclass
class ExactResult:
    """The optimum of one objective: its value and one sequence reaching it (None if none)."""

    objective: str
    value: float | None
    sequence: np.ndarray | None  # (N,) int, PlanInput order, root last
    states: int  # removal states examined


@dataclass
class States:
    """The reachable removal states, layer by layer (layer t: t parts removed).

    keys  : per layer (S_t, W) uint64, the parts still there as bits (root included), sorted
    moves : per layer (S_t, ceil(N / 8)) uint8, packed bits of the parts removable in the state
    """

    n: int
    keys: list[np.ndarray]
    moves: list[np.ndarray]
    seconds: float = 0.0
    _views: list[np.ndarray] = field(default_factory=list, repr=False)
    _robot: list[np.ndarray] | None = field(default=None, repr=False)  # `robot_layers`
    _cache: dict = field(default_factory=dict, repr=False)  # per-layer tables of the fronts

    @property
    def count(self) -> int:
        return int(sum(len(k) for k in self.keys))

    @property
    def sizes(self) -> list[int]:
        return [len(k) for k in self.keys]

    @property
    def complete(self) -> bool:
        """Whether some available sequence exists (the state {root} was reached)."""
        return len(self.keys) == self.n and len(self.keys[-1]) > 0

    def deepest_parts(self, inp: PlanInput) -> np.ndarray:
        """(N,) bool: the parts still there in a state of the deepest layer reached (the first),
        root excepted: how far the product is from taken apart when no sequence is available."""
        deepest = self.keys[-1][0]
        left = (inp._onehot & deepest).any(axis=1)
        left[inp.root] = False
        return left

    def removable(self, t: int) -> np.ndarray:
        """(S_t, N) bool, the parts removable in each state of layer t."""
        return np.unpackbits(self.moves[t], axis=1, count=self.n, bitorder="little").astype(bool)

    def index(self, t: int, K: np.ndarray) -> np.ndarray:
        """(n,) int64, positions in layer t of the keys K (n, W), which must be in it."""
        while len(self._views) < len(self.keys):
            self._views.append(_view(self.keys[len(self._views)]))
        return np.searchsorted(self._views[t], _view(K)).astype(np.int64)


def _view(K: np.ndarray) -> np.ndarray:
    """A 1-D sortable view of keys (n, W): uint64 for one word, else one void item per row."""
    K = np.ascontiguousarray(K)
    if K.shape[1] == 1:
        return K[:, 0]
    return K.view(np.dtype((np.void, 8 * K.shape[1])))[:, 0]


def _unique(K: np.ndarray) -> np.ndarray:
    """The distinct keys of K (n, W), sorted as `_view` orders them (a plain sort: np.unique
    hashes, which is many times slower on millions of keys)."""
    W = K.shape[1]
    v = np.sort(_view(K))
    keep = np.ones(len(v), dtype=bool)
    keep[1:] = v[1:] != v[:-1]
    return np.ascontiguousarray(v[keep]).view(np.uint64).reshape(-1, W)


def bytes_per_state(n: int, objectives: str = "d") -> int:
    """Memory one reachable state needs (keys, moves, choices, two layers of values, and the
    children before they are merged), for the objectives asked for."""
    w = (n + 63) // 64
    per = 8 * w + (n + 7) // 8 + 6 * 8 * w  # key, moves, children before np.unique
    per += 25 * n if "e" in objectives else 17  # choice int8 + two layers of float64 values
    return per


def default_max_states(n: int, objectives: str = "depa") -> int:
    """The most reachable states that fit in MEMORY_BUDGET for a product of n parts."""
    return MEMORY_BUDGET // bytes_per_state(n, objectives)


# -- the removal test, on bit keys -----------------------------------------------------------


@dataclass
class _Rules:
    """Per part: blocker masks of its directions (None when flexible), parts touching it, and the
    bad masks of its robot motions (None when none is needed), each (J, W) uint64."""

    block: list[np.ndarray | None]
    touch: np.ndarray  # (N, W)
    motion: list[np.ndarray | None]


def _rules(inp: PlanInput) -> _Rules:
    block, motion = [], []
    for k in range(inp.n):
        # every direction the matrices carry (inp.if_.shape[0] of them), duplicates merged
        block.append(None if inp.flexible[k] else np.unique(inp._block_bits[k], axis=0))
        if inp.motion is None or not inp.needs_motion[k]:  # the others fall back to a human
            motion.append(None)
        else:
            own = np.flatnonzero(inp._own[k])
            motion.append(np.unique(inp._mbad_bits[own], axis=0) if len(own) else
                          np.zeros((0, inp._onehot.shape[1]), dtype=np.uint64))
    return _Rules(block, inp._touch_bits, motion)


def _clear_any(K: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """(S,) bool, whether some mask of masks (J, W) shares no bit with the state's key."""
    out = np.zeros(len(K), dtype=bool)
    if not len(masks):
        return out
    if K.shape[1] == 1:  # one word: a flat pass per mask
        k = K[:, 0]
        for m in masks[:, 0]:
            out |= (k & m) == 0
        return out
    step = max(1, _CHUNK // (len(masks) * K.shape[1]))
    for a in range(0, len(K), step):
        sub = K[a : a + step]
        out[a : a + step] = ((sub[:, None, :] & masks[None]) == 0).all(-1).any(-1)
    return out


def removal_table(inp: PlanInput, K: np.ndarray, rules: _Rules | None = None) -> np.ndarray:
    """Which parts are removable in each state: K (S, W) uint64 keys -> (S, N) bool.

    The same test as `evaluate` and `ccg.removable` (order, stability and motion together).
    """
    rules = rules or _rules(inp)
    ok = np.zeros((len(K), inp.n), dtype=bool)
    for k in range(inp.n):
        if k == inp.root:
            continue
        w, b = divmod(k, 64)
        idx = np.flatnonzero((K[:, w] >> np.uint64(b)) & np.uint64(1))
        sub = K[idx]
        good = ((sub & rules.touch[k]) != 0).any(1)
        if rules.block[k] is not None:
            good[good] = _clear_any(sub[good], rules.block[k])
        if rules.motion[k] is not None:
            good[good] = _clear_any(sub[good], rules.motion[k])
        ok[idx[good], k] = True
    return ok


def _size(n: int) -> str:
    """Bytes for people: 1.5 GiB, 12.0 MiB, 3.2 KiB, 800 bytes."""
    if n >= 2**30:
        return f"{n / 2**30:.1f} GiB"
    if n >= 2**20:
        return f"{n / 2**20:.1f} MiB"
    return f"{n / 2**10:.1f} KiB" if n >= 2**10 else f"{n} bytes"


def _bit(k: int, W: int) -> np.ndarray:
    m = np.zeros(W, dtype=np.uint64)
    m[k // 64] = np.uint64(1) << np.uint64(k % 64)
    return m


def reachable_states(
    inp: PlanInput,
    max_states: int | None = None,
    progress: Progress = null_progress,
    objectives: str = "depa",
) -> States:
    """Every removal state some available prefix reaches, breadth first from the whole product.

    ExactLimit (a DspError naming the count and the memory) when there are more than
    `max_states` (default: as many as fit in MEMORY_BUDGET for `objectives`).
    """
    import time

    t0 = time.perf_counter()
    N = inp.n
    W = inp._onehot.shape[1]
    limit = max_states if max_states is not None else default_max_states(N, objectives)
    rules = _rules(inp)
    K = np.bitwise_or.reduce(inp._onehot, axis=0)[None, :].copy()
    keys, moves, count = [], [], 0
    while len(K):
        count += len(K)
        if count > limit:
            need = count * bytes_per_state(N, objectives)
            raise ExactLimit(
                say(f"more than {limit:,} reachable removal states (at least {count:,} within "
                    f"{len(keys) + 1} of {N - 1} removals), which would need at least "
                    f"{_size(need)}; raise --max-states (and memory) or use the genetic "
                    "search (", Action("plan"), " without --exact)"),
                count, False, need,
            )
        ok = removal_table(inp, K, rules)
        keys.append(K)
        moves.append(np.packbits(ok, axis=1, bitorder="little"))
        progress(len(keys), N, f"{count:,} reachable removal states after {len(keys) - 1} "
                 "removals")
        if len(keys) == N:
            break
        children = [K[ok[:, a]] & ~_bit(a, W) for a in range(N) if ok[:, a].any()]
        K = _unique(np.concatenate(children)) if children else np.zeros((0, W), np.uint64)
    return States(N, keys, moves, time.perf_counter() - t0)


# -- per-objective costs ---------------------------------------------------------------------


def _popcount(K: np.ndarray) -> np.ndarray:
    return np.bitwise_count(K).sum(1, dtype=np.int64)


def _load(inp: PlanInput, K: np.ndarray, a: int) -> np.ndarray:
    """(S,) int64, sum of CS[i, a] over the parts i still there (a itself excluded)."""
    out = np.zeros(len(K), dtype=np.int64)
    for b in range(len(inp._cs_bits)):
        out += _popcount(K & inp._cs_bits[b][a]) << b
    return out


def _step_cost(inp: PlanInput, K: np.ndarray, a: int, objective: str) -> np.ndarray:
    """Cost of removing part a from the states K (a in each), before normalisation."""
    if objective == "d":
        return _load(inp, K, a).astype(float)
    if objective == "p":
        return -_popcount(K).astype(float) if inp.value[a] else np.zeros(len(K))
    # a: the step comes after the first manual removal while a manual part is still there
    man = np.asarray(inp.manual, dtype=bool).copy()
    all_man = _pack(man)
    man[inp.root] = False
    non_root = _pack(man)
    present = ((K & all_man) != 0).any(1)
    started = ((K & non_root) != non_root).any(1)
    return (present & started).astype(float)


def _pack(mask: np.ndarray) -> np.ndarray:
    from dspstudio.core.sequence import pack_bits

    return pack_bits(mask[None, :])[0]


def _terminal(inp: PlanInput, objective: str) -> float:
    # the root is the last manual part: its own step ends the span
    return 1.0 if objective == "a" and inp.manual[inp.root] and inp.manual.sum() >= 2 else 0.0


def _normalise(inp: PlanInput, objective: str, v: float) -> float:
    N = inp.n
    if objective == "d":
        return v / (12.0 * (N - 1))
    if objective == "p":
        n_pp = int(inp.value.sum())
        return 1.0 + v / sum(range(N - n_pp + 1, N + 1)) if n_pp else 0.0
    if objective == "a":
        return v / (N - 1) if inp.manual.sum() >= 2 else 0.0
    return v


# -- who does a step: the robot where a motion of the part is clear, else a human -----------


def robot_layers(inp: PlanInput, st: States) -> list[np.ndarray]:
    """Per layer t, (S_t, N) bool: whether the robot takes part l out when its removal leaves
    the state K of that layer (not manual, and, with motion data, one of its motions misses
    every part of K): the allocation of `evaluate`, per state. Computed once for the states
    `st` (of this `inp`), whichever optima and fronts ask for it."""
    if st._robot is not None:
        return st._robot
    masks = {}  # each robot part's motions' blocker masks (none: the robot never takes it)
    if inp.motion is not None:
        for k in np.flatnonzero(~inp.manual):
            own = np.flatnonzero(inp._own[k])
            masks[k] = np.unique(inp._mbad_bits[own], axis=0) if len(own) else None
    out = []
    for K in st.keys:
        rob = np.tile(~np.asarray(inp.manual, dtype=bool), (len(K), 1))
        for k, m in masks.items():
            rob[:, k] = False if m is None else _clear_any(K, m)
        out.append(rob)
    st._robot = out
    return out


def _codes(inp: PlanInput, robot: list[np.ndarray]) -> list[np.ndarray]:
    """Per layer, (S_t, N) int: the tool code of removing part l into that state (the robot's
    tool, or the code of "human")."""
    return [np.where(r, inp.tool_code[None, :], inp.human_code) for r in robot]


def _root_code(inp: PlanInput) -> int:
    return inp.human_code if inp.manual[inp.root] else int(inp.tool_code[inp.root])


# -- single-objective DP ---------------------------------------------------------------------


def _children(st: States, t: int, a: int, sel: np.ndarray) -> np.ndarray:
    K = st.keys[t][sel] & ~_bit(a, st.keys[t].shape[1])
    return st.index(t + 1, K)


def _dp_scalar(inp: PlanInput, st: States, objective: str) -> tuple[float, np.ndarray] | None:
    N = inp.n
    nxt = np.full(len(st.keys[-1]), _terminal(inp, objective))
    choice: list[np.ndarray] = [None] * (N - 1)  # type: ignore[list-item]
    for t in range(N - 2, -1, -1):
        K, R = st.keys[t], st.removable(t)
        best = np.full(len(K), np.inf)
        ch = np.full(len(K), -1, dtype=np.int16)
        for a in range(N):
            sel = np.flatnonzero(R[:, a])
            if not len(sel):
                continue
            c = _step_cost(inp, K[sel], a, objective)
            nb = nxt[_children(st, t, a, sel)]
            v = np.maximum(c, nb) if objective == "d" else c + nb
            better = v < best[sel]
            best[sel[better]] = v[better]
            ch[sel[better]] = a
        choice[t] = ch
        nxt = best
    if not np.isfinite(nxt[0]):
        return None
    seq, i = [], 0
    for t in range(N - 1):
        a = int(choice[t][i])
        seq.append(a)
        if t < N - 2:
            i = int(_children(st, t, a, np.array([i]))[0])
    return _normalise(inp, objective, float(nxt[0])), np.array([*seq, inp.root], dtype=np.int64)


def _dp_efficiency(inp: PlanInput, st: States) -> tuple[float, np.ndarray] | None:
    """best[s, l] = min_a pair(l, a) + best[s - a, a], the tool of each step by who does it
    there (`robot_layers`): l removed into s, a from s into s - a."""
    N = inp.n
    codes = _codes(inp, robot_layers(inp, st))
    d_max = inp.dist.max()
    travel = inp.dist / (2 * N * d_max) if d_max > 0 else np.zeros((N, N))
    change = 1.0 / (2 * (N - 1))
    # only the root is left: one last pair l -> root
    nxt = (codes[-1] != _root_code(inp)) * change + travel[:, inp.root][None, :]
    choice: list[np.ndarray] = [None] * (N - 1)  # type: ignore[list-item]
    first = None
    for t in range(N - 2, -1, -1):
        K, R = st.keys[t], st.removable(t)
        if t == 0:  # the first removal has no predecessor
            first = np.full(N, np.inf)
            for a in np.flatnonzero(R[0]):
                first[a] = nxt[_children(st, 0, int(a), np.array([0]))[0], a]
            break
        best = np.full((len(K), N), np.inf)
        ch = np.full((len(K), N), -1, dtype=np.int16)
        for a in range(N):
            sel = np.flatnonzero(R[:, a])
            if not len(sel):
                continue
            child = _children(st, t, a, sel)
            code_a = codes[t + 1][child, a]
            val = ((codes[t][sel] != code_a[:, None]) * change + travel[:, a][None, :]
                   + nxt[child, a][:, None])  # fmt: skip
            cur = best[sel]
            better = val < cur
            best[sel] = np.where(better, val, cur)
            ch[sel] = np.where(better, a, ch[sel])
        choice[t] = ch
        nxt = best
    if first is None or not np.isfinite(first).any():
        return None
    a = int(np.argmin(first))
    seq, i = [a], int(_children(st, 0, a, np.array([0]))[0])
    for t in range(1, N - 1):
        a2 = int(choice[t][i, a])
        seq.append(a2)
        if t < N - 2:
            i = int(_children(st, t, a2, np.array([i]))[0])
        a = a2
    return float(first.min()), np.array([*seq, inp.root], dtype=np.int64)


def _dp_allocability(inp: PlanInput, st: States) -> tuple[float, np.ndarray] | None:
    """The span of the human steps, with who does each step decided per state: best[s, phase],
    phase 0 before the first human step, 1 within the span (each step counts), 2 after the last
    human step (only robot steps follow)."""
    N = inp.n
    robot = robot_layers(inp, st)
    inf = np.inf
    # the root's step ends the plan: a human root closes an open span, a robot root cannot
    if inp.manual[inp.root]:
        nxt = np.tile([0.0, 0.0, inf], (len(st.keys[-1]), 1))
    else:
        nxt = np.tile([0.0, inf, 0.0], (len(st.keys[-1]), 1))
    choice: list[np.ndarray] = [None] * (N - 1)  # type: ignore[list-item]
    for t in range(N - 2, -1, -1):
        K, R = st.keys[t], st.removable(t)
        best = np.full((len(K), 3), inf)
        ch = np.full((len(K), 3, 2), -1, dtype=np.int16)  # (part, next phase)
        for a in range(N):
            sel = np.flatnonzero(R[:, a])
            if not len(sel):
                continue
            child = _children(st, t, a, sel)
            rob = robot[t + 1][child, a]
            nb = nxt[child]  # (n, 3)
            # (phase, next phase, cost) of a robot step, and of a human step
            options = [(ph, ph, float(ph == 1), rob) for ph in range(3)]
            options += [(0, 1, 1.0, ~rob), (0, 2, 0.0, ~rob), (1, 1, 1.0, ~rob),
                        (1, 2, 0.0, ~rob)]
            for ph, ph2, cost, mask in options:
                v = np.where(mask, cost + nb[:, ph2], inf)
                better = v < best[sel, ph]
                rows = sel[better]
                best[rows, ph] = v[better]
                ch[rows, ph] = (a, ph2)
        choice[t] = ch
        nxt = best
    if not np.isfinite(nxt[0, 0]):
        return None
    seq, i, ph = [], 0, 0
    for t in range(N - 1):
        a, ph2 = (int(x) for x in choice[t][i, ph])
        seq.append(a)
        if t < N - 2:
            i = int(_children(st, t, a, np.array([i]))[0])
        ph = ph2
    return float(nxt[0, 0]) / (N - 1), np.array([*seq, inp.root], dtype=np.int64)


def optimum_over(
    inp: PlanInput, st: States, objective: str, settings: PlanSettings | None = None
) -> ExactResult:
    """The minimum of one objective over the sequences through the reachable states `st`."""
    if objective not in OBJECTIVE_KEYS:
        raise DspError(f"unknown objective {objective!r}; use d, e, p or a")
    name = OBJECTIVES[OBJECTIVE_KEYS[objective]]
    if not st.complete:
        return ExactResult(name, None, None, st.count)
    dp = {"e": _dp_efficiency, "a": _dp_allocability}.get(objective)
    found = dp(inp, st) if dp else _dp_scalar(inp, st, objective)
    if found is None:
        return ExactResult(name, None, None, st.count)
    value, seq = found
    # the DP's own value must equal the objective's definition on its sequence
    ev = evaluate(inp, seq[None, :], settings)
    f = float(ev.F[0, OBJECTIVE_KEYS[objective]])
    if not ev.available[0] or abs(f - value) > 1e-9:
        raise AssertionError(f"exact DP disagrees with evaluate: {value} vs {f}")
    return ExactResult(name, f, seq, st.count)


def exact_optimum(
    inp: PlanInput,
    objective: str,
    settings: PlanSettings | None = None,
    max_states: int | None = None,
    states: States | None = None,
) -> ExactResult:
    """The minimum of one objective ("d", "e", "p" or "a") over every available sequence.

    DP over the reachable removal states; ExactLimit (a DspError) beyond `max_states`.
    """
    if objective not in OBJECTIVE_KEYS:
        raise DspError(f"unknown objective {objective!r}; use d, e, p or a")
    st = states or reachable_states(inp, max_states, objectives=objective)
    return optimum_over(inp, st, objective, settings)


def all_available(inp: PlanInput, settings: PlanSettings | None = None) -> np.ndarray:
    """Every available sequence by brute force, for tiny products (N <= 9): (n, N) int."""
    from itertools import permutations

    if inp.n > 9:
        raise DspError("brute force enumeration is for products of at most 9 parts")
    others = [k for k in range(inp.n) if k != inp.root]
    X = np.array([list(p) + [inp.root] for p in permutations(others)], dtype=np.int64)
    ev = evaluate(inp, X, settings)
    return X[ev.available]
