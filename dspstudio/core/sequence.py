"""Disassembly sequences: constraints and the four objectives, vectorised over a population."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.joints import held_by
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.relations import DIRECTIONS
from dspstudio.core.tasks import FIXING_TASKS
from dspstudio.errors import DspError

AXIS_DIRECTIONS = ("axis+", "axis-")  # IF rows 6 and 7: along the part's own axis (`axes`)
HUMAN_TOOL = "human"
# the operator's "the robot must take this part out" (the tool by the rules): a tool override
ROBOT_TOOL = "robot"


def robot_required(tool_override: str | None) -> bool:
    """Whether an operator's tool override gives the part to the robot for good (no human
    fallback): the label `robot`, or a robot tool the operator named."""
    v = (tool_override or "").strip().lower()
    return bool(v) and v != HUMAN_TOOL


@dataclass(frozen=True)
class MotionTable:
    """Robot motions of every part, as the search needs them.

    part   : (M,) int, index of the moving part in PlanInput order
    mf     : (M, N) bool, 1 = motion m does not collide with part i
    length : (M,) float, trajectory length (shorter is preferred)
    direction : (M,) int, withdrawal direction index of the motion
    """

    part: np.ndarray
    mf: np.ndarray
    length: np.ndarray
    direction: np.ndarray

    def with_withdrawal(self, if_: np.ndarray, flexible: np.ndarray) -> MotionTable:
        """The table with each motion also blocked by the parts its part's withdrawal hits.

        A motion carries its part out along `direction`; METHOD section 6 takes it out along a
        free withdrawal direction, so motion m of part k is clear of part i only where
        `IF[direction[m], i, k] = 1` too (a flexible part needs no free direction).

        if_      : (6, N, N) 0/1, `[j][i][k]` = part k moving along d_j clears part i
        flexible : (N,) bool
        """
        if len(self.part) == 0:
            return self
        carried = np.asarray(if_, dtype=bool)[self.direction, :, self.part]  # (M, N)
        carried[np.arange(len(self.part)), self.part] = True  # a part never blocks itself
        carried |= np.asarray(flexible, dtype=bool)[self.part][:, None]
        return MotionTable(self.part, self.mf & carried, self.length, self.direction)


@dataclass
class PlanInput:
    """Everything the search reads about one product, in matrix order (no store).

    ids   : (N,) int, store ids of the parts
    if_   : (6, N, N) bool, IF[j, i, k] = part k can leave part i along direction j; or
            (8, N, N) with rows 6, 7 along each part's own axis (+, -): a fastener's oblique
            axis (METHOD section 3), blocked for parts without one
    cs    : (N, N) int, constraint degree CS[i, k]
    ct    : (N, N) bool, contact
    com   : (N, 3) float, centres of mass, metres
    tools, tasks : N strings each; manual parts have tool "human", and a part with tool
            "human" (an operator override) is a human step like a manual one
    value, flexible : (N,) bool flags
    root  : index of the root (base) part
    motion : robot motions, or None when robot simulation has not run (all feasible)
    joints : threaded joints (core.joints.Joint), already applied to if_; kept to explain steps
    axes  : (N, 3) float, each part's own axis (product frame) for rows 6, 7; 0 where none
    strict : (N,) bool, parts the robot must take out (the operator's `robot` label, or every
            part with `--no-human-fallback`): without a clear motion their step is infeasible.
            Any other part that is not manual is a robot step where one of its motions is clear
            of the parts still there, else a human step (the human fallback), decided per step
    """

    ids: np.ndarray
    names: list[str]
    if_: np.ndarray
    cs: np.ndarray
    ct: np.ndarray
    com: np.ndarray
    tasks: list[str]
    tools: list[str]
    value: np.ndarray
    flexible: np.ndarray
    root: int
    motion: MotionTable | None = None
    joints: list = field(default_factory=list)
    axes: np.ndarray | None = None
    strict: np.ndarray | None = None
    # derived
    manual: np.ndarray = field(init=False)
    needs_motion: np.ndarray = field(init=False)
    human_code: int = field(init=False)
    fixing: np.ndarray = field(init=False)
    tool_code: np.ndarray = field(init=False)
    dist: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.ids)
        if n < 2:
            raise DspError(f"a plan needs at least two parts, the product has {n}; add parts")
        self.if_ = np.asarray(self.if_, dtype=bool)
        self.cs = np.asarray(self.cs, dtype=np.int64)
        self.ct = np.asarray(self.ct, dtype=bool)
        self.com = np.asarray(self.com, dtype=float).reshape(n, 3)
        self.value = np.asarray(self.value, dtype=bool)
        self.flexible = np.asarray(self.flexible, dtype=bool)
        if (
            self.if_.shape not in ((6, n, n), (8, n, n))
            or self.cs.shape != (n, n)
            or self.ct.shape != (n, n)
        ):
            raise DspError(say("relation matrices do not match the parts; ",
                               Action("analyze", verb="run")))
        self.axes = (
            np.zeros((n, 3)) if self.axes is None else np.asarray(self.axes, float).reshape(n, 3)
        )
        # a human step: the manual task, or a tool override of "human" (no robot motion needed)
        self.manual = np.array(
            [t == "manual" or tool == HUMAN_TOOL for t, tool in zip(self.tasks, self.tools)],
            dtype=bool,
        )
        self.fixing = np.array([t in FIXING_TASKS for t in self.tasks], dtype=bool)
        self.strict = (np.zeros(n, dtype=bool) if self.strict is None
                       else np.asarray(self.strict, dtype=bool).reshape(n))  # fmt: skip
        # a step is infeasible without a clear motion only for these parts
        self.needs_motion = self.strict & ~self.manual
        names, self.tool_code = np.unique(np.asarray(self.tools, dtype=object),
                                          return_inverse=True)  # fmt: skip
        self.tool_code = self.tool_code.astype(np.int64)
        # the tool code of a human step (a manual part's, or a fallback's)
        hits = np.flatnonzero(names == HUMAN_TOOL)
        self.human_code = int(hits[0]) if len(hits) else len(names)
        # to the nanometre: a turned copy of the product, whose centres carry the rotation's
        # rounding, then scores every sequence alike and its exact fronts break ties alike
        self.dist = np.round(
            np.linalg.norm(self.com[:, None, :] - self.com[None, :, :], axis=-1), 9)
        # derived float32 forms for the initialisers (diagonals cleared: a part never blocks
        # or holds itself)
        eye = np.eye(n, dtype=bool)
        self._adj = (self.ct | self.ct.T) & ~eye
        self._touch_f = (self.ct & ~eye).astype(np.float32)
        self._block_noself = ((~self.if_) & ~eye[None]).transpose(2, 0, 1).astype(np.float32)
        # the same as one (N, N * J) matrix: the alive parts that block each part along each
        # direction are one BLAS product for any batch (an einsum paid its path every call)
        self._block_flat = np.ascontiguousarray(self._block_noself.reshape(n * len(self.if_), n).T)
        # motion index per part, for the motion check: own[k, m] = motion m moves part k
        if self.motion is not None:
            m = self.motion
            part = np.asarray(m.part, dtype=np.int64)
            own = np.zeros((n, len(part)), dtype=bool)
            own[part, np.arange(len(part))] = True
            self._own = own
            bad = ~np.asarray(m.mf, dtype=bool)
            self._mbad = bad.astype(np.float32)
            bad_noself = bad.copy()
            bad_noself[np.arange(len(part)), part] = False
            self._mbad_noself = bad_noself.astype(np.float32)
            self._mbad_bits = pack_bits(bad_noself)  # (M, W)
        # bit masks over parts for the population evaluation (W words of 64 parts):
        # _block_bits[k, j] = parts that block k along j, _touch_bits[k] = parts touching k,
        # _cs_bits[b, k] = parts i with bit b of CS[i, k] set
        self._onehot = pack_bits(eye)
        self._block_bits = pack_bits(((~self.if_) & ~eye[None]).transpose(2, 0, 1))
        self._touch_bits = pack_bits((self.ct & ~eye).T)
        cs = np.where(eye, 0, self.cs).T
        planes = max(1, int(cs.max()).bit_length())
        self._cs_bits = np.stack([pack_bits(((cs >> b) & 1).astype(bool)) for b in range(planes)])
        # the same masks word by word (contiguous per word: the evaluation loops over the few
        # words instead of reducing over a last axis of 1 or 2)
        self._words = [
            (
                np.ascontiguousarray(self._onehot[:, w]),
                np.ascontiguousarray(self._block_bits[..., w].T),  # (rows, N)
                np.ascontiguousarray(self._touch_bits[:, w]),
                np.ascontiguousarray(self._cs_bits[..., w]),
            )
            for w in range(self._onehot.shape[1])
        ]

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def directions(self) -> tuple[str, ...]:
        """Names of the IF rows: the frame's six, then "axis+", "axis-" when there."""
        return DIRECTIONS + AXIS_DIRECTIONS[: len(self.if_) - 6]

    def direction_label(self, d: str, k: int) -> str:
        """A direction name for people: an own axis with its vector (product frame)."""
        if d in AXIS_DIRECTIONS:
            x, y, z = self.axes[k] * (1 if d == "axis+" else -1)
            return f"{d} ({x:+.2f}, {y:+.2f}, {z:+.2f})"
        return d

    def rows_of(self, k: int) -> list[int]:
        """The IF rows that are directions of part k: the six, and its own axis' if it has one."""
        own = len(self.if_) > 6 and bool(np.any(self.axes[k]))
        return list(range(len(self.if_) if own else 6))


def pack_bits(a: np.ndarray) -> np.ndarray:
    """Pack the last axis into 64-bit words: (..., N) bool -> (..., ceil(N / 64)) uint64."""
    a = np.asarray(a, dtype=bool)
    N = a.shape[-1]
    W = (N + 63) // 64
    pad = np.zeros((*a.shape[:-1], W * 64), dtype=bool)
    pad[..., :N] = a
    b = np.packbits(pad.reshape(*a.shape[:-1], W, 8, 8), axis=-1, bitorder="little")
    return b.reshape(*a.shape[:-1], W, 8).view(np.uint64)[..., 0]


@dataclass
class Evaluation:
    """Constraints and objectives of a population of n sequences of N parts.

    F         : (n, 4) float, f_d, f_e, f_p, f_a (all 1 when not available)
    order_ok  : (n, N) bool, step t has a free straight withdrawal (or is flexible, or is last)
    motion_ok : (n, N) bool, step t is manual or has a clear robot motion
    stable_ok : (n, N) bool, the part at step t touches the remaining parts
    direction : (n, N) int, preferred free direction index per step, -1 when none
    feasible, stable, available : (n,) bool
    cv        : (n,) int, number of failing steps (0 when available)
    robot     : (n, N) bool, the robot's steps (the others are a human's)
    """

    F: np.ndarray
    order_ok: np.ndarray
    motion_ok: np.ndarray
    stable_ok: np.ndarray
    direction: np.ndarray
    feasible: np.ndarray
    stable: np.ndarray
    available: np.ndarray
    cv: np.ndarray
    robot: np.ndarray


def _direction_rank(settings: PlanSettings, rows: int = 6) -> np.ndarray:
    """(rows,) int, the preferred order of the direction indices; a part's own axis (rows 6, 7)
    comes after the frame's six."""
    rank = [DIRECTIONS.index(d) for d in settings.direction_order]
    return np.array(rank + list(range(6, rows)), dtype=np.int64)


@lru_cache(maxsize=8)
def _first_free(rank: tuple[int, ...]) -> np.ndarray:
    """(2 ** len(rank),) int: for a mask of free directions (bit b = rank[b]), the direction
    index of its lowest set bit, -1 for none."""
    out = np.full(1 << len(rank), -1, dtype=np.int64)
    for mask in range(1, len(out)):
        out[mask] = rank[(mask & -mask).bit_length() - 1]
    return out


def evaluate(inp: PlanInput, X: np.ndarray, settings: PlanSettings | None = None) -> Evaluation:
    """Check and score a whole population in vectorised blocks.

    X : (n, N) int, each row a permutation of range(N), removal order, root expected last.
    """
    settings = settings or PlanSettings()
    X = np.asarray(X, dtype=np.int64)
    if X.ndim != 2 or X.shape[1] != inp.n:
        raise ValueError(f"X must be (n, {inp.n}), got {X.shape}")
    parts = [
        _evaluate_block(inp, X[a : a + settings.eval_chunk], settings)
        for a in range(0, len(X), settings.eval_chunk)
    ]
    if not parts:
        parts = [_evaluate_block(inp, X, settings)]
    return Evaluation(
        *[np.concatenate([getattr(p, f) for p in parts]) for f in Evaluation.__dataclass_fields__]
    )


def _remaining(inp: PlanInput, X: np.ndarray) -> list[np.ndarray]:
    """Per 64-part word, rem[s, t]: bit mask of the parts still there after step t of row s
    removed X[s, t] (n, N) uint64 each."""
    n_seq, N = X.shape
    rems = []
    for onehot, _, _, _ in inp._words:
        rem = np.zeros((n_seq, N), dtype=np.uint64)
        rem[:, :-1] = np.bitwise_or.accumulate(onehot[X][:, :0:-1], axis=1)[:, ::-1]
        rems.append(rem)
    return rems


def _motion_clear(inp: PlanInput, X: np.ndarray, rems: list[np.ndarray]) -> np.ndarray:
    """(n, N) bool, whether some robot motion of the part at step t misses every part still
    there after it (all True without motion data)."""
    n_seq, N = X.shape
    if inp.motion is None:
        return np.ones((n_seq, N), dtype=bool)
    flat = np.stack(rems, axis=-1).reshape(n_seq * N, 1, -1)
    clear = ((flat & inp._mbad_bits[None]) == 0).all(-1) & inp._own[X.reshape(-1)]
    return clear.any(-1).reshape(n_seq, N)


def _robot_of(inp: PlanInput, X: np.ndarray, clear: np.ndarray) -> np.ndarray:
    """(n, N) bool, the robot's steps: not manual and a clear motion (without motion data every
    part that is not manual); the last step (the root, which stays) by its label alone."""
    robot = clear & ~inp.manual[X]
    robot[:, -1] = ~inp.manual[X[:, -1]]
    return robot


def robot_steps(inp: PlanInput, X: np.ndarray) -> np.ndarray:
    """(n, N) bool, which steps of the sequences X (n, N) the robot does (the others a human)."""
    X = np.asarray(X, dtype=np.int64)
    return _robot_of(inp, X, _motion_clear(inp, X, _remaining(inp, X)))


def _evaluate_block(inp: PlanInput, X: np.ndarray, settings: PlanSettings) -> Evaluation:
    n_seq, N = X.shape
    last = np.zeros(N, dtype=bool)
    last[-1] = True
    # word by word (64 parts each): rem[s, t], bit mask of the parts still there after step t
    # removed X[s, t]; k = X[s, t] is held where one of the parts it touches remains, and its
    # difficulty load is the sum of CS[i, k] over the remaining i, bit plane by bit plane
    held = np.zeros((n_seq, N), dtype=bool)
    load = np.zeros((n_seq, N), dtype=np.int64)
    rems = _remaining(inp, X)
    for rem, (_, _, touch, cs) in zip(rems, inp._words, strict=True):
        held |= (rem & touch[X]) != 0
        for b, plane in enumerate(cs):
            load += np.bitwise_count(rem & plane[X]).astype(np.int64) << b

    # order: a direction j with none of k's blockers along j remaining; bit b of `free` is
    # the b-th direction of the preferred order, the lowest set bit the preferred free one
    rank = _direction_rank(settings, len(inp.if_))
    free = np.zeros((n_seq, N), dtype=np.uint8)
    for b, j in enumerate(rank):
        hit = rems[0] & inp._words[0][1][j][X]
        for rem, (_, block, _, _) in zip(rems[1:], inp._words[1:], strict=True):
            hit |= rem & block[j][X]
        free |= (hit == 0).view(np.uint8) << b
    has_free = free != 0
    direction = _first_free(tuple(rank))[free]
    order_ok = has_free | inp.flexible[X] | last

    # stability: the part touches at least one remaining part
    stable_ok = held | last

    # motion: a motion of the part that collides with no remaining part makes it a robot step;
    # without one it is a human step, infeasible only for a part the robot must take out
    clear = _motion_clear(inp, X, rems)
    robot = _robot_of(inp, X, clear)
    motion_ok = clear | ~inp.needs_motion[X] | last

    root_last = X[:, -1] == inp.root
    feasible = order_ok.all(1) & motion_ok.all(1) & root_last
    stable = stable_ok.all(1) & root_last
    available = feasible & stable
    cv = ((~order_ok) | (~motion_ok) | (~stable_ok)).sum(1) + (~root_last)

    F = _objectives(inp, X, load[:, :-1].max(1), robot=robot)
    F[~available] = 1.0
    return Evaluation(
        F,
        order_ok,
        motion_ok,
        stable_ok,
        direction,
        feasible,
        stable,
        available,
        cv.astype(np.int64),
        robot,
    )


def _objectives(
    inp: PlanInput, X: np.ndarray, worst: np.ndarray, only: int | None = None,
    robot: np.ndarray | None = None,
) -> np.ndarray:
    """(n, 4) objectives of sequences, before the availability override; with `only`, that
    column alone (the others 0).

    worst : (n,) int, the largest sum of CS[i, s_t] over the parts i remaining at step t, over
    the steps before the last
    robot : (n, N) bool, the robot's steps (`robot_steps`, computed when None): a human step
    counts as the tool "human" for the tool changes and as manual for allocability
    """
    n_seq, N = X.shape
    F = np.zeros((n_seq, 4))
    if robot is None and only in (None, 1, 3):
        robot = robot_steps(inp, X)
    if only in (None, 0):
        # difficulty: worst constraint degree of a removal against the remaining parts
        F[:, 0] = worst / (12.0 * (N - 1))
    if only in (None, 1):
        # efficiency: tool changes and travel between consecutive centres of mass
        tc = np.where(robot, inp.tool_code[X], inp.human_code)
        n_tc = (tc[:, :-1] != tc[:, 1:]).sum(1)
        travel = inp.dist[X[:, :-1], X[:, 1:]].sum(1)
        d_max = inp.dist.max()
        travel_term = travel / (N * d_max) if d_max > 0 else np.zeros(n_seq)
        F[:, 1] = 0.5 * (n_tc / (N - 1) + travel_term)
    # prioritization: value parts early (high position, pos = N - t)
    n_pp = int(inp.value.sum())
    if only in (None, 2) and n_pp:
        pos = N - np.arange(N)
        r = (inp.value[X] * pos).sum(1)
        r_max = pos[:n_pp].sum()
        F[:, 2] = 1.0 - r / r_max
    # allocability: span of the human steps' positions (manual parts and fallbacks)
    if only in (None, 3):
        man = ~robot
        first = np.argmax(man, axis=1)
        lastm = N - 1 - np.argmax(man[:, ::-1], axis=1)
        F[:, 3] = np.where(man.sum(1) >= 2, (lastm - first) / (N - 1), 0.0)
    return F


def evaluate_one(inp: PlanInput, seq: list[int]) -> tuple[np.ndarray, bool, bool]:
    """A plain per-sequence loop over steps: (F (4,), feasible, stable). The reference oracle.

    Written independently of `evaluate` (sets and loops), for tests and the throughput baseline.
    """
    N = inp.n
    seq = [int(k) for k in seq]
    feasible = seq[-1] == inp.root
    stable = seq[-1] == inp.root
    worst = 0
    agents = []  # the tool of each step: a robot tool, or "human"
    for t in range(N - 1):
        k = seq[t]
        remaining = seq[t + 1 :]
        if not inp.flexible[k]:
            if not any(all(inp.if_[j, i, k] for i in remaining) for j in range(len(inp.if_))):
                feasible = False
        robot = not inp.manual[k]
        if inp.motion is not None and not inp.manual[k]:
            mine = [m for m in range(len(inp.motion.part)) if inp.motion.part[m] == k]
            robot = any(all(inp.motion.mf[m, i] for i in remaining) for m in mine)
            if not robot and inp.strict[k]:
                feasible = False
        agents.append(inp.tools[k] if robot else HUMAN_TOOL)
        if sum(int(inp.ct[i, k]) for i in remaining) == 0:
            stable = False
        worst = max(worst, sum(int(inp.cs[i, k]) for i in remaining))
    agents.append(HUMAN_TOOL if inp.manual[seq[-1]] else inp.tools[seq[-1]])
    if not (feasible and stable):
        return np.ones(4), feasible, stable
    f = np.zeros(4)
    f[0] = worst / (12 * (N - 1))
    changes = sum(agents[t] != agents[t + 1] for t in range(N - 1))
    travel = sum(float(np.linalg.norm(inp.com[seq[t]] - inp.com[seq[t + 1]])) for t in range(N - 1))
    d_max = max(float(np.linalg.norm(inp.com[a] - inp.com[b])) for a in range(N) for b in range(N))
    f[1] = (changes / (N - 1) + (travel / (N * d_max) if d_max > 0 else 0.0)) / 2
    values = [t for t in range(N) if inp.value[seq[t]]]
    if values:
        r = sum(N - t for t in values)
        r_max = sum(range(N - len(values) + 1, N + 1))
        f[2] = 1 - r / r_max
    manual = [N - t for t in range(N) if agents[t] == HUMAN_TOOL]
    if len(manual) >= 2:
        f[3] = (max(manual) - min(manual)) / (N - 1)
    return f, feasible, stable


@dataclass
class StepCheck:
    """Why one removal step passes or fails (explanation for people)."""

    step: int
    part: int  # index in PlanInput order
    free: list[str]  # free withdrawal directions
    blockers: dict[str, list[int]]  # direction -> indices of remaining parts that block it
    order_ok: bool
    stable_ok: bool
    motion_ok: bool
    motion: int | None  # index of the shortest clear motion, None when none / no motion data
    held: list[tuple[int, str]] = field(default_factory=list)  # (part, "nut"/"washer"/"screw")
    direction: str | None = None  # the preferred free withdrawal (settings' direction order)
    robot: bool = True  # the robot takes the part out (else a human)
    # a human step of a part with robot motions, none clear: the remaining parts the least
    # blocked of its motions meets (what the robot lacked in this state)
    motion_blockers: list[int] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.order_ok and self.stable_ok and self.motion_ok

    def reasons(self, inp: PlanInput) -> list[str]:
        """One line per failed condition, naming the parts involved."""
        out = []
        name = inp.names[self.part]
        for other, kind in self.held if not self.order_ok else []:
            held = {"nut": "is held by", "screw": "is screwed to"}.get(kind, "sits under")
            verb = "out" if kind == "screw" else "off"
            out.append(
                f"{name} {held} {inp.names[other]} (threaded joint): take {inp.names[other]} "
                f"{verb} first"
            )
        if not self.order_ok and not self.held:
            parts = [
                f"{inp.direction_label(d, self.part)} by {', '.join(inp.names[i] for i in ids)}"
                for d, ids in self.blockers.items()
            ]
            out.append(f"{name} is blocked in every direction: " + "; ".join(parts))
        if not self.stable_ok:
            out.append(
                f"{name} touches none of the remaining parts (the rest would be disconnected)"
            )
        if not self.motion_ok:
            why = (f" (each meets {', '.join(inp.names[i] for i in self.motion_blockers)})"
                   if self.motion_blockers else " (it has no robot motion)")  # fmt: skip
            out.append(f"{name} must be taken out by the robot, but no robot motion of it is "
                       f"clear of the remaining parts{why}")
        return out


def check_sequence(
    inp: PlanInput, seq: list[int] | np.ndarray, settings: PlanSettings | None = None
) -> list[StepCheck]:
    """Step-by-step check of one sequence (indices in PlanInput order); root step included."""
    settings = settings or PlanSettings()
    seq = np.asarray(seq, dtype=np.int64)
    if sorted(seq.tolist()) != list(range(inp.n)):
        raise DspError("the sequence must list every non-ignored part exactly once")
    if seq[-1] != inp.root:
        raise DspError(f"the root part {inp.names[inp.root]} must come last in the sequence")
    ev = evaluate(inp, seq[None, :], settings)
    steps = []
    for t, k in enumerate(seq.tolist()):
        remaining = seq[t + 1 :]
        blockers = {}
        names = [inp.directions[j] for j in inp.rows_of(k)]
        for j, d in zip(inp.rows_of(k), names, strict=True):
            b = remaining[~inp.if_[j, remaining, k]]
            if len(b):
                blockers[d] = b.tolist()
        free = [d for d in names if d not in blockers]
        motion, motion_blockers = None, []
        if inp.motion is not None and not inp.manual[k] and t < inp.n - 1:
            mine = np.flatnonzero(inp.motion.part == k)
            hit = ~inp.motion.mf[np.ix_(mine, remaining)].astype(bool)
            clear = mine[~hit.any(1)] if len(mine) else mine
            if len(clear):
                motion = int(clear[np.argmin(inp.motion.length[clear])])
            elif len(mine):
                motion_blockers = remaining[hit[int(np.argmin(hit.sum(1)))]].tolist()
        held = held_by(inp.joints, k, remaining, inp.manual) if inp.joints else []
        best = int(ev.direction[0, t])
        steps.append(
            StepCheck(
                t,
                k,
                free,
                blockers,
                bool(ev.order_ok[0, t]),
                bool(ev.stable_ok[0, t]),
                bool(ev.motion_ok[0, t]),
                motion,
                held,
                inp.directions[best] if best >= 0 else None,
                bool(ev.robot[0, t]),
                motion_blockers,
            )
        )
    return steps
