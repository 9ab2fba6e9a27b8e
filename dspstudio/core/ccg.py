"""Contact-and-connection graph and the initialisers of sequence search (CCGI, RI, FR, SR, SFR)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from dspstudio.core.plan_settings import INITIALISERS, PlanSettings
from dspstudio.core.sequence import PlanInput
from dspstudio.errors import DspError

if TYPE_CHECKING:
    import networkx as nx

def ccg(inp: PlanInput) -> nx.Graph:
    """The contact-and-connection graph: a node per part, an edge wherever CT = 1.

    Node attribute `fixing` (screw, bolt or nut); edge attribute `connection` (at a fixing node).
    """
    import networkx as nx  # only here: `show` and `check` load this module, not the graph

    g = nx.Graph()
    for k in range(inp.n):
        g.add_node(k, name=inp.names[k], fixing=bool(inp.fixing[k]))
    a, b = np.nonzero(np.triu(_adjacency(inp), 1))
    for i, k in zip(a.tolist(), b.tolist()):
        g.add_edge(i, k, connection=bool(inp.fixing[i] or inp.fixing[k]))
    return g


def _adjacency(inp: PlanInput) -> np.ndarray:
    """(N, N) bool, symmetric contact without the diagonal."""
    adj = inp.ct | inp.ct.T
    np.fill_diagonal(adj, False)
    return adj


def bfs_distance(adj: np.ndarray, alive: np.ndarray, root: int) -> np.ndarray:
    """Breadth-first distance from the root inside each row's alive set.

    adj : (N, N) bool; alive : (n, N) bool -> (n, N) int, -1 where unreachable or not alive.
    """
    n, N = alive.shape
    dist = np.full((n, N), -1, dtype=np.int64)
    frontier = np.zeros((n, N), dtype=bool)
    frontier[:, root] = alive[:, root]
    seen = frontier.copy()
    adj_f = adj.astype(np.float32)
    d = 0
    while frontier.any():
        dist[frontier] = d
        nxt = (frontier.astype(np.float32) @ adj_f > 0) & alive & ~seen
        seen |= nxt
        frontier = nxt
        d += 1
    return dist


def _random_pick(mask: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A uniformly random True column per row of (n, N) bool: (choice (n,), any (n,))."""
    keys = np.where(mask, rng.random(mask.shape), -1.0)
    return np.argmax(keys, axis=1), mask.any(axis=1)


def removable(
    inp: PlanInput, alive: np.ndarray, order: bool = True, stable: bool = True, motion: bool = True
) -> np.ndarray:
    """Which alive parts could be removed next from each row's alive set.

    alive : (n, N) bool (the root must be alive) -> (n, N) bool, only the conditions asked for
    (order-feasible, touches the rest, clear robot motion) against the alive parts minus itself.
    """
    ok = alive.copy()
    ok[:, inp.root] = False
    af = alive.astype(np.float32)
    if order:
        free = (af @ inp._block_flat).reshape(len(af), inp.n, -1) == 0  # [s, v, j]
        ok &= free.any(-1) | inp.flexible[None, :]
    if stable:
        ok &= (af @ inp._touch_f) > 0
    if motion and inp.motion is not None:
        hits = af @ inp._mbad_noself.T  # (n, M)
        clear = (hits == 0).astype(np.float32) @ inp._own.T.astype(np.float32) > 0
        ok &= clear | ~inp.needs_motion[None, :]  # the others fall back to a human
    return ok


def never_removable(inp: PlanInput) -> np.ndarray:
    """(N,) bool, parts no order takes out with the root present (the root included): every
    removable part taken out, round after round, until none is."""
    alive = np.ones(inp.n, dtype=bool)
    while True:
        ok = removable(inp, alive[None, :], order=True, stable=False, motion=True)[0]
        if not ok.any():
            break
        alive &= ~ok
    return alive


def _connected_without(inp: PlanInput, alive: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n,) bool, whether alive minus part v[s] stays connected in each row."""
    a = alive.copy()
    a[np.arange(len(v)), v] = False
    dist = bfs_distance(inp._adj, a, inp.root)
    return ((dist >= 0) | ~a).all(axis=1)


def ccgi(inp: PlanInput, n: int, rng: np.random.Generator, feasible: bool = False) -> np.ndarray:
    """CCG initialisation (METHOD section 5), n sequences at once: (n, N) int, root last.

    With `feasible`, step 3 only picks parts removable now (order-feasible, touching the rest,
    clear robot motion, the rest staying connected); rows where none is left use plain CCGI.
    """
    N = inp.n
    alive = np.ones((n, N), dtype=bool)
    X = np.empty((n, N), dtype=np.int64)
    X[:, -1] = inp.root
    rows = np.arange(n)
    adj = inp._adj
    for t in range(N - 1):
        dist = bfs_distance(adj, alive, inp.root)
        # unreachable parts count as farthest: nothing holds them to the root
        dist = np.where(alive & (dist < 0), N + 1, dist)
        dist[:, inp.root] = -1
        cand = alive.copy()
        cand[:, inp.root] = False
        if feasible:
            ok = removable(inp, alive)
            fallback = ~ok.any(1)
            cand = np.where(fallback[:, None], cand, ok)
        v = _pick_farthest(cand, dist, rng)
        if feasible:
            # reject parts whose removal would split the rest, row by row, a few times
            for _ in range(N):
                bad = ~fallback & ~_connected_without(inp, alive, v)
                if not bad.any():
                    break
                cand[rows[bad], v[bad]] = False
                empty = bad & ~cand.any(1)
                if empty.any():
                    plain = alive[empty]
                    plain[:, inp.root] = False
                    cand[empty] = plain
                    fallback |= empty
                v = np.where(bad, _pick_farthest(cand, dist, rng), v)
        # step 4: a fixing neighbour that also connects v to another part goes first
        deg = alive.astype(np.int64) @ adj.astype(np.int64)  # alive neighbours per part
        nb = adj[v] & alive & inp.fixing[None, :] & (deg >= 2)
        nb[:, inp.root] = False
        if feasible:
            nb &= np.where(fallback[:, None], True, cand)
        u, has_u = _random_pick(nb, rng)
        swap = ~inp.fixing[v] & has_u
        if feasible and swap.any():
            # the fixing neighbour must also leave the rest connected (a pin that carries v
            # would leave v floating); else v itself goes, which was checked above
            check = swap & ~fallback
            if check.any():
                swap[check] = _connected_without(inp, alive[check], u[check])
        take = np.where(swap, u, v)
        X[:, t] = take
        alive[rows, take] = False
    return X


def _pick_farthest(cand: np.ndarray, dist: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(n,) a random candidate among those at the largest distance in each row."""
    d = np.where(cand, dist, -2)
    far = cand & (d == d.max(axis=1, keepdims=True))
    v, _ = _random_pick(far, rng)
    return v


def random_init(inp: PlanInput, n: int, rng: np.random.Generator) -> np.ndarray:
    """RI: (n, N) random permutations with the root last."""
    others = np.array([k for k in range(inp.n) if k != inp.root], dtype=np.int64)
    keys = rng.random((n, len(others)))
    X = others[np.argsort(keys, axis=1)]
    return np.concatenate([X, np.full((n, 1), inp.root, dtype=np.int64)], axis=1)


def rearrange(
    inp: PlanInput, X: np.ndarray, order: bool, stable: bool, passes: int = 3
) -> np.ndarray:
    """FR / SR / SFR: sweep front to back; where the part at step t breaks the condition, move
    the first later part that meets it to step t. X : (n, N) int, root last -> (n, N) int.
    """
    X = X.copy()
    n, N = X.shape
    rows = np.arange(n)
    for _ in range(passes):
        alive = np.ones((n, N), dtype=bool)
        changed = False
        for t in range(N - 1):
            ok = removable(inp, alive, order=order, stable=stable, motion=False)
            ok_seq = ok[rows[:, None], X[:, t : N - 1]]  # candidates in sequence order
            good = ok_seq.any(1)
            first = np.argmax(ok_seq, axis=1)
            move = good & (first > 0)
            if move.any():
                changed = True
                for s in np.flatnonzero(move):
                    seg = X[s, t : t + first[s] + 1].copy()
                    X[s, t : t + first[s] + 1] = np.roll(seg, 1)
            alive[rows, X[:, t]] = False
        if not changed:
            break
    return X


def initialise(
    inp: PlanInput,
    method: str,
    n: int,
    rng: np.random.Generator,
    settings: PlanSettings | None = None,
    seeds: np.ndarray | None = None,
) -> np.ndarray:
    """n initial sequences by one of INITIALISERS: (n, N) int, root last; the first rows
    replaced by `seeds` (at most half of them), the generator's draws unchanged."""
    X = _initialise(inp, method, n, rng, settings)
    if seeds is not None and len(seeds):
        m = min(len(seeds), n // 2)
        X = X.copy()
        X[:m] = np.asarray(seeds)[:m]
    return X


def _initialise(
    inp: PlanInput,
    method: str,
    n: int,
    rng: np.random.Generator,
    settings: PlanSettings | None = None,
) -> np.ndarray:
    settings = settings or PlanSettings()
    passes = settings.init_max_passes
    methods: dict[str, Callable[[], np.ndarray]] = {
        "ccgi": lambda: ccgi(inp, n, rng),
        "ccgi-feasible": lambda: ccgi(inp, n, rng, feasible=True),
        "ri": lambda: random_init(inp, n, rng),
        "fr": lambda: rearrange(inp, random_init(inp, n, rng), True, False, passes),
        "sr": lambda: rearrange(inp, random_init(inp, n, rng), False, True, passes),
        "sfr": lambda: rearrange(inp, random_init(inp, n, rng), True, True, passes),
    }
    if method not in methods:
        raise DspError(f"unknown initialiser {method!r}; use one of {', '.join(INITIALISERS)}")
    return methods[method]()
