"""A way out of a deadlock: the fewest operator actions that make an available sequence exist.

When no order can take a product apart, a mechanic knows what to do: the belt comes off by hand
(it deforms), the set screw is loosened and leaves with its pulley, a human tilts that bracket
out, or the CAD model is wrong about one contact. Each of those is an ordinary operator edit:

  flexible  the part deforms off (no free straight withdrawal needed)
  human     a human takes the part out (task manual, and flexible: tilted or wiggled out)
  ignore    the part is not removed on its own (it leaves with its host)
  free      one entry of IF overridden: part k does leave part i along d_j
  captive   a nut of a threaded joint is held in a pocket or a slot (a T-nut): its screw turns
            out of it first, instead of waiting for the nut to come off
  base      another part is the base (fixed in the jig, removed last): the largest part by
            volume is the root by default, and a cover is often larger than the frame under it

A suggestion is only shown with a witness: an available sequence of the changed product, found
and checked by `evaluate`, so `check` confirms it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dspstudio.core.ccg import ccgi, never_removable, removable
from dspstudio.core.exact import ExactLimit, optimum_over, reachable_states
from dspstudio.core.sequence import DIRECTIONS, HUMAN_TOOL, MotionTable, PlanInput, evaluate
from dspstudio.progress import Progress, null_progress

# preference order among equally small fixes
KINDS = ("captive", "flexible", "free", "base", "human", "ignore")


@dataclass(frozen=True)
class Action:
    """One operator edit: `kind` on part index `part` (`other`, `direction` for "free")."""

    kind: str
    part: int
    other: int | None = None
    direction: int | None = None

    def parts(self) -> set[int]:
        return {self.part} if self.other is None else {self.part, self.other}


@dataclass
class Suggestion:
    """Actions that together make the product available, and a sequence that proves it.

    sequence : (N',) int, part indices of the original PlanInput, root last (parts an "ignore"
               action left out are not in it)
    """

    actions: tuple[Action, ...]
    sequence: np.ndarray

    @property
    def touched(self) -> int:
        return len(set().union(*(a.parts() for a in self.actions)))


@dataclass(frozen=True)
class SuggestSettings:
    """Limits of the search for a way out; `seed` makes the witnesses reproducible."""

    seed: int = 0
    witnesses: int = 64  # CCGI sequences tried per candidate (the witness search)
    max_actions: int = 4  # the most actions in one suggestion
    max_suggestions: int = 5
    beam: int = 3  # partial fixes extended at each step when one action is not enough
    flexible_share: float = 0.2  # of the largest part's volume, the most a bendable part has
    human_share: float = 0.5  # the most a part a human tilts out has
    ignore_share: float = 0.1  # the most a part that leaves with its host has
    bases: int = 3  # the largest parts offered as another base
    base_share: float = 0.3  # the least a base part has
    time_limit: float = 60.0  # seconds; past it the verified suggestions so far are returned


class Found(list):
    """Suggestions (or their views), best first; `stopped_early` when the time limit ended the
    search before every candidate edit set was tried (`tried` of them were); `stuck`, the
    parts (indices) the edits were to free: none when the product needs no edit."""

    def __init__(self, items=(), stopped_early: bool = False, tried: int = 0,
                 seconds: float = 0.0, stuck: list[int] | None = None) -> None:
        super().__init__(items)
        self.stopped_early, self.tried, self.seconds = stopped_early, tried, seconds
        self.stuck = stuck or []


def locked(inp: PlanInput) -> list[int]:
    """Parts that no order takes out with the root present (empty when none is locked)."""
    alive = never_removable(inp)
    alive[inp.root] = False
    return np.flatnonzero(alive).tolist()


def subset(inp: PlanInput, keep: np.ndarray) -> PlanInput:
    """The PlanInput of the parts `keep` (sorted indices) only, motions and joints remapped."""
    keep = np.asarray(keep, dtype=np.int64)
    new_index = -np.ones(inp.n, dtype=np.int64)
    new_index[keep] = np.arange(len(keep))
    joints = [
        dataclasses.replace(j, fastener=int(new_index[j.fastener]), other=int(new_index[j.other]),
                            under=int(new_index[j.under]) if j.under >= 0 else -1)
        for j in inp.joints
        if new_index[j.fastener] >= 0 and new_index[j.other] >= 0
    ]
    return PlanInput(
        ids=inp.ids[keep],
        names=[inp.names[k] for k in keep],
        if_=inp.if_[:, keep][:, :, keep],
        cs=inp.cs[np.ix_(keep, keep)],
        ct=inp.ct[np.ix_(keep, keep)],
        com=inp.com[keep],
        tasks=[inp.tasks[k] for k in keep],
        tools=[inp.tools[k] for k in keep],
        value=inp.value[keep],
        flexible=inp.flexible[keep],
        root=int(new_index[inp.root]),
        motion=None if inp.motion is None else _motion_subset(inp.motion, keep, new_index),
        joints=joints,
        axes=inp.axes[keep],
        strict=inp.strict[keep],
    )


def _motion_subset(m: MotionTable, keep: np.ndarray, new_index: np.ndarray) -> MotionTable:
    mine = np.flatnonzero(new_index[m.part] >= 0)
    return MotionTable(new_index[m.part[mine]], m.mf[np.ix_(mine, keep)], m.length[mine],
                       m.direction[mine])


Rejoint = Callable[[frozenset[int]], np.ndarray]  # captive nuts -> IF with the joints again


def apply(inp: PlanInput, actions: tuple[Action, ...],
          rejoint: Rejoint | None = None) -> tuple[PlanInput, np.ndarray]:
    """The product after `actions`, and the original indices of its parts.

    rejoint : IF with the threaded joints applied again with some nuts captive (needed by
              "captive" actions; the joints are already applied to `inp.if_`)
    """
    flexible = inp.flexible.copy()
    tasks, tools = list(inp.tasks), list(inp.tools)
    root = inp.root
    captive = frozenset(a.part for a in actions if a.kind == "captive")
    if captive and rejoint is None:
        raise ValueError("captive actions need `rejoint`")
    if_ = rejoint(captive) if captive else inp.if_.copy()
    joints = [dataclasses.replace(j, captive=True) if j.kind == "nut" and j.other in captive
              else j for j in inp.joints]
    drop = set()
    for a in actions:
        if a.kind == "flexible":
            flexible[a.part] = True
        elif a.kind == "human":
            flexible[a.part] = True
            tasks[a.part], tools[a.part] = "manual", HUMAN_TOOL
        elif a.kind == "ignore":
            drop.add(a.part)
        elif a.kind == "free":
            if_[a.direction, a.other, a.part] = True
            if_[a.direction ^ 1, a.part, a.other] = True
        elif a.kind == "base":
            root = a.part
        elif a.kind == "captive":
            pass  # in if_ above
        else:
            raise ValueError(f"unknown action kind {a.kind!r}")
    changed = dataclasses.replace(inp, flexible=flexible, tasks=tasks, tools=tools, if_=if_,
                                  root=root, joints=joints)
    keep = np.array([k for k in range(inp.n) if k not in drop], dtype=np.int64)
    if drop:
        changed = subset(changed, keep)
    return changed, keep


EXACT_STATES = 20_000  # removal states a witness visits breadth first before it walks


def witness(inp: PlanInput, rng: np.random.Generator, tries: int,
            budget: int = 5_000, exact_states: int = EXACT_STATES
            ) -> tuple[np.ndarray | None, np.ndarray]:
    """An available sequence (indices of `inp`) or None, and the parts (N,) bool the deepest
    try could not remove (how far the product is from available; all False when found).

    Every reachable removal state, breadth first, as the exact search finds them, when there
    are at most `exact_states`: the least difficult available sequence, or the proof that none
    exists (and the parts of a deepest state). Beyond it, depth-first over removal states (each
    step a part that is removable now: free withdrawal, clear motion, touching the rest),
    remembering dead states, within `budget` expansions; then CCGI samples. Whatever is found
    is confirmed by `evaluate`.
    """
    stuck = locked(inp)
    if stuck:
        left = np.zeros(inp.n, dtype=bool)
        left[stuck] = True
        return None, left
    try:
        states = reachable_states(inp, exact_states, objectives="d")
    except ExactLimit:
        states = None
    if states is not None and not states.complete:  # every state tried: none is available
        return None, states.deepest_parts(inp)
    if states is not None:
        found, left = optimum_over(inp, states, "d").sequence, np.zeros(inp.n, dtype=bool)
    else:
        found, left = _depth_first(inp, rng, budget)
    if found is not None:
        X = found[None, :]
    else:
        X = np.vstack([ccgi(inp, tries, rng, feasible=True), ccgi(inp, tries, rng)])
    ev = evaluate(inp, X)
    good = np.flatnonzero(ev.available)
    if not len(good):
        left[inp.root] = False
        return None, left
    return X[good[np.argmin(ev.F[good].sum(1))]], np.zeros(inp.n, dtype=bool)


def _depth_first(inp: PlanInput, rng: np.random.Generator,
                 budget: int) -> tuple[np.ndarray | None, np.ndarray]:
    """A sequence found depth first, or None and the parts left in the deepest state reached.
    A state is also a bit set of its parts (`live`): the key of the dead ones, and what the
    distances through the contacts are computed on."""
    n = inp.n
    dead: set[int] = set()
    alive = np.ones(n, dtype=bool)
    live = (1 << n) - 1
    order: list[int] = []
    deepest, depth = alive.copy(), 0
    neighbours = [sum(1 << int(i) for i in np.flatnonzero(row)) for row in inp._adj]
    stack = [_next_parts(inp, alive, live, rng, neighbours)]
    while stack and budget > 0:
        if len(order) > depth:  # a state deeper than any yet: its parts left
            deepest, depth = alive.copy(), len(order)
        if len(order) == n - 1:
            return np.array([*order, inp.root], dtype=np.int64), ~alive
        options = stack[-1]
        if not options:  # a dead end: remember it, step back
            dead.add(live)
            stack.pop()
            if order:
                k = order.pop()
                alive[k] = True
                live |= 1 << k
            continue
        k = options.pop()
        if live & ~(1 << k) in dead:
            continue
        alive[k] = False
        live &= ~(1 << k)
        budget -= 1
        order.append(k)
        stack.append(_next_parts(inp, alive, live, rng, neighbours))
    if len(order) == n - 1:
        return np.array([*order, inp.root], dtype=np.int64), ~alive
    return None, deepest


def _next_parts(inp: PlanInput, alive: np.ndarray, live: int, rng: np.random.Generator,
                neighbours: list[int]) -> list[int]:
    """The parts removable now, the one to try first last (popped first): farthest from the
    root through the contacts, as CCGI picks, so the rest stays connected. live, neighbours :
    the state's parts and, per part, the parts it touches, as bit sets (`_distances`)."""
    ok = removable(inp, alive[None, :], order=True, stable=True, motion=True)[0]
    options = np.flatnonzero(ok)
    if len(options) < 2:
        return options.tolist()
    dist = _distances(neighbours, live, inp.root)[options]
    key = dist + rng.random(len(options)) * 0.5  # random among equally far
    return options[np.argsort(key, kind="stable")].tolist()


def _distances(neighbours: list[int], live: int, root: int) -> np.ndarray:
    """(N,) int: `bfs_distance` of one state (N + 1 where the root does not reach), on bit
    sets: a witness asks it of one state at a time, where numpy's per-call cost dominates."""
    n = len(neighbours)
    dist = np.full(n, n + 1, dtype=np.int64)
    frontier = (1 << root) & live
    seen, d = frontier, 0
    while frontier:
        nxt, f = 0, frontier
        while f:
            low = f & -f
            k = low.bit_length() - 1
            dist[k] = d
            nxt |= neighbours[k]
            f ^= low
        frontier = nxt & live & ~seen
        seen |= frontier
        d += 1
    return dist


def could_bend(name: str) -> bool:
    """Whether a part called `name` may be flexible: a belt, a cable, a spring, an O-ring, a
    film or foam is; a part its name calls rigid (a plate, a shaft, a bearing, a motor, a
    wedge: any kind a pattern or a rigid head noun names without the flexible flag) is not; a
    name that says nothing (`Part7`, `Body1`) may be."""
    from dspstudio.core.labels import labels_from_name, match_pattern, rigid_head

    if labels_from_name(name).flexible:
        return True
    return match_pattern(name) is None and not rigid_head(name)


def candidates(inp: PlanInput, stuck: list[int], volume: np.ndarray,
               s: SuggestSettings, captive_ok: bool = False) -> list[Action]:
    """The single actions worth trying on the stuck parts and the parts that hold them.

    A main body does not bend, nor leaves with another part: flexible and ignore are offered
    for parts up to a share of the largest part's volume, human up to a larger share.
    """
    stay = set(stuck) | {inp.root}
    holders = set()
    out: list[Action] = []
    for k in stuck:
        for j in range(len(DIRECTIONS)):
            b = [i for i in stay if i != k and not inp.if_[j, i, k]]
            holders.update(b)
            if len(b) == 1:
                out.append(Action("free", k, other=b[0], direction=j))
    share = volume / max(float(volume.max()), 1e-30)
    touches = (inp.ct & ~np.eye(inp.n, dtype=bool)).any(0)
    for k in sorted(set(stuck) | (holders - {inp.root})):
        if (not inp.fixing[k] and not inp.flexible[k] and share[k] <= s.flexible_share
                and could_bend(inp.names[k])):
            out.append(Action("flexible", k))
        if not (inp.manual[k] and inp.flexible[k]) and share[k] <= s.human_share:
            out.append(Action("human", k))
        if share[k] <= s.ignore_share or not touches[k]:  # a part touching nothing floats
            out.append(Action("ignore", k))
    if captive_ok:  # a nut that holds a stuck bolt, or is stuck itself, may sit in a slot
        nuts = {j.other for j in inp.joints if j.kind == "nut" and not j.captive
                and (j.fastener in stuck or j.other in stuck)}
        out += [Action("captive", k) for k in sorted(nuts)]
    # another base: the largest parts, where one of them holds the stuck ones
    for k in np.argsort(-share, kind="stable")[: s.bases + 1]:
        if k != inp.root and k in holders | set(stuck) and share[k] >= s.base_share:
            out.append(Action("base", int(k)))
    return out


def suggest(inp: PlanInput, volume: np.ndarray | None = None,
            settings: SuggestSettings | None = None,
            rejoint: Rejoint | None = None, progress: Progress = null_progress) -> Found:
    """The smallest sets of actions that make `inp` available, fewest parts touched first.

    volume : (N,) float, the parts' volumes (all equal when not given)
    rejoint : re-applies the threaded joints with some nuts captive (no "captive" actions
              without it)

    Empty when `inp` is available as it is (nothing to unlock) or when nothing within
    `max_actions` helps. Stuck parts are the locked ones, or, when none is locked, those no
    order found could take out while touching the rest. Past `settings.time_limit` seconds no
    new edit set is tried: the suggestions verified so far come back, `stopped_early` set.
    progress(tried, to try, text) follows the search.
    """
    s = settings or SuggestSettings()
    start = time.monotonic()
    rng = np.random.default_rng(s.seed)
    stuck = locked(inp)
    if not stuck:  # no part is locked; is there an order that keeps every step touching?
        seq, left = witness(inp, rng, s.witnesses)
        if seq is not None:
            return Found()
        stuck = [k for k in np.flatnonzero(left).tolist() if k != inp.root]
        if not stuck:
            return Found()  # (no part left over by the deepest try: nothing to free)
    volume = np.ones(inp.n) if volume is None else np.asarray(volume, dtype=float)
    pool = candidates(inp, stuck, volume, s, rejoint is not None)
    found: list[Suggestion] = []

    def attempt(actions: tuple[Action, ...]) -> tuple[int, list[int]]:
        """Try `actions`: how many parts are still stuck after them, and which (indices of
        `inp`), stuck meaning locked, or left over by the deepest try at a stable order."""
        changed, keep = apply(inp, actions, rejoint)
        seq, left = witness(changed, rng, s.witnesses)
        if seq is not None:
            found.append(Suggestion(actions, keep[seq]))
        return int(left.sum()), keep[np.flatnonzero(left)].tolist()

    tried: dict[tuple[Action, ...], tuple[int, list[int]]] = {}
    out_of_time = False

    def tries(keys: list[tuple[Action, ...]], size: int) -> list[tuple[Action, ...]]:
        """Attempt each key not tried yet, until the time limit: the keys attempted."""
        nonlocal out_of_time
        done = []
        for n, key in enumerate(keys):
            if time.monotonic() - start > s.time_limit:
                out_of_time = True
                break
            progress(n, len(keys), f"sets of {size} edit(s): {n:,} of {len(keys):,} tried, "
                     f"{len(found)} verified")
            tried[key] = attempt(key)
            done.append(key)
        return done

    tries([(a,) for a in pool], 1)  # one action
    beam = _diverse(sorted(tried, key=lambda t: (tried[t][0], _rank(t))), s.beam)
    for size in range(2, s.max_actions + 1):  # the closest, extended on the parts still stuck
        if found or not beam or out_of_time:
            break
        keys: dict[tuple[Action, ...], None] = {}  # in order, once each
        for chosen in beam:
            left = [k for k in tried[chosen][1] if k != inp.root]
            for a in candidates(inp, left, volume, s, rejoint is not None):
                key = (*chosen, a)
                if a.part not in {c.part for c in chosen} and key not in tried:
                    keys[key] = None
        grown = tries(list(keys), size)
        beam = _diverse(sorted(grown, key=lambda t: (tried[t][0], _rank(t))), s.beam)
    found.sort(key=lambda x: (x.touched, len(x.actions), _rank(x.actions)))
    chosen = _diverse([x.actions for x in found], s.max_suggestions)
    return Found([next(x for x in found if x.actions == c) for c in chosen], out_of_time,
                 len(tried), time.monotonic() - start, stuck)


def _rank(actions: tuple[Action, ...]) -> list[int]:
    return sorted(KINDS.index(a.kind) for a in actions)


def _diverse(options: list[tuple[Action, ...]], limit: int) -> list[tuple[Action, ...]]:
    """The first `limit` options that differ in more than an override's direction."""
    out, seen = [], set()
    for actions in options:
        key = frozenset((a.kind, a.part, a.other) for a in actions)
        if key not in seen:
            seen.add(key)
            out.append(actions)
        if len(out) == limit:
            break
    return out
