"""The paper's experiments: initialiser success rates and ablations; synthetic products for them."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dspstudio.core.ccg import initialise
from dspstudio.core.plan_settings import INITIALISERS, OBJECTIVES, PlanSettings
from dspstudio.core.search import SearchResult, run_search
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.progress import Progress, null_progress

SYNTHETIC_TOOLS = {
    "screw": "E4",
    "bolt": "E5",
    "nut": "E6",
    "plate": "E7",
    "graspable": "E1",
    "manual": "human",
}


def synthetic_input(n_parts: int, rng: np.random.Generator, bolt_share: float = 0.3) -> PlanInput:
    """A product of boxes from a random guillotine partition of a block, with bolts between them.

    Boxes: IF from box sweeps, CT from shared faces, CS = 3 per face contact. Each bolt joins two
    touching boxes (one on top of the other along some axis) and can only leave along that axis
    out of the top box, which makes the top box wait for it. Some boxes are manual or
    valuable; the largest is the root. For tests and benchmarks that need products of any size.
    """
    n_bolts = int(round(bolt_share * n_parts)) if n_parts >= 4 else 0
    nb = n_parts - n_bolts
    lo = [np.zeros(3)]
    hi = [np.array([0.4, 0.3, 0.2])]
    while len(lo) < nb:
        vol = np.array([np.prod(h - lw) for lw, h in zip(lo, hi)])
        b = int(rng.choice(len(lo), p=vol / vol.sum()))
        ext = hi[b] - lo[b]
        ax = int(rng.choice(3, p=ext / ext.sum()))
        cut = lo[b][ax] + ext[ax] * rng.uniform(0.3, 0.7)
        h2 = hi[b].copy()
        h2[ax] = cut
        l2 = lo[b].copy()
        l2[ax] = cut
        lo.append(l2)
        hi.append(hi[b].copy())
        hi[b] = h2
    lo_a, hi_a = np.array(lo), np.array(hi)
    N = n_parts
    eps = 1e-9
    if_ = np.ones((6, N, N), dtype=bool)
    ct = np.zeros((N, N), dtype=bool)
    cs = np.zeros((N, N), dtype=np.int64)
    stacked = []  # (top, bottom, axis): top lies on the + side of bottom along axis
    for ax in range(3):
        o = [a for a in range(3) if a != ax]
        # projections overlap with positive area on the plane perpendicular to ax: [i, k]
        ov = np.ones((nb, nb), dtype=bool)
        for a in o:
            ov &= (
                np.minimum(hi_a[:, None, a], hi_a[None, :, a])
                - np.maximum(lo_a[:, None, a], lo_a[None, :, a])
            ) > eps
        ahead = lo_a[:, None, ax] >= hi_a[None, :, ax] - eps  # i lies on the + side of k
        behind = hi_a[:, None, ax] <= lo_a[None, :, ax] + eps
        if_[2 * ax, :nb, :nb] &= ~(ov & ahead)
        if_[2 * ax + 1, :nb, :nb] &= ~(ov & behind)
        on_top = ov & (np.abs(lo_a[:, None, ax] - hi_a[None, :, ax]) < eps)
        ct[:nb, :nb] |= on_top | on_top.T
        stacked += [(int(i), int(k), ax) for i, k in zip(*np.nonzero(on_top))]
    cs[:nb, :nb] = np.where(ct[:nb, :nb], 3, 0)
    com = np.zeros((N, 3))
    com[:nb] = (lo_a + hi_a) / 2
    vol = np.prod(hi_a - lo_a, axis=1)
    root = int(np.argmax(vol))
    for b in range(nb, N):
        top, bottom, ax = stacked[int(rng.integers(len(stacked)))]
        for i in (top, bottom):
            free = np.zeros(6, dtype=bool)
            free[2 * ax] = True  # the bolt leaves along +ax relative to both boxes
            if_[:, i, b] = free
            if_[:, b, i] = free[[1, 0, 3, 2, 5, 4]]  # IF[-d, k, i] = IF[+d, i, k]
            ct[i, b] = ct[b, i] = True
            cs[i, b] = cs[b, i] = 10
        c = (lo_a[top] + hi_a[top]) / 2
        c[ax] = lo_a[top][ax]
        com[b] = c
    for j in range(6):
        np.fill_diagonal(if_[j], True)
    np.fill_diagonal(ct, False)
    np.fill_diagonal(cs, 0)
    tasks = ["graspable"] * N
    for b in range(nb, N):
        tasks[b] = ("bolt", "screw")[b % 2]
    for k in range(nb):
        u = rng.random()
        tasks[k] = "manual" if u < 0.15 else ("plate" if u < 0.4 else "graspable")
    tasks[root] = "plate"
    value = np.zeros(N, dtype=bool)
    value[:nb] = rng.random(nb) < 0.2
    value[root] = False
    return PlanInput(
        ids=np.arange(1, N + 1),
        names=[f"P{k + 1}_{tasks[k]}" for k in range(N)],
        if_=if_,
        cs=cs,
        ct=ct,
        com=com,
        tasks=tasks,
        tools=[SYNTHETIC_TOOLS[t] for t in tasks],
        value=value,
        flexible=np.zeros(N, dtype=bool),
        root=root,
    )


def chain_input(n_parts: int, rng: np.random.Generator, overlap: float = 0.85) -> PlanInput:
    """A chain-like product: a root link in the middle, two arms of links along x, and bolts
    clamping about every other joint (n_parts in all, a third of them bolts).

    At an overlapping joint the outer link lies over the inner one (the inner cannot leave
    while it is there; the outer leaves along +z); at the others the two links sit side by side
    (free along +-z and +-y of each other). A bolt leaves along +z and holds both its links to
    -z. For benchmarks of the exact search beyond the subset DP's reach.
    """
    n_bolts = n_parts // 3
    n_links = n_parts - n_bolts
    arm = (n_links - 1) // 2
    order = list(range(arm, 0, -1)) + [0] + list(range(arm + 1, n_links))  # x order
    x = {k: float(i) * 0.05 for i, k in enumerate(order)}
    joints = [(0 if d == 1 else d - 1, d) for d in range(1, arm + 1)]
    joints += [(0 if d == arm + 1 else d - 1, d) for d in range(arm + 1, n_links)]
    N = n_parts
    if_ = np.ones((6, N, N), dtype=bool)
    ct = np.zeros((N, N), dtype=bool)
    cs = np.zeros((N, N), dtype=np.int64)
    only = lambda *js: np.isin(np.arange(6), js)  # noqa: E731
    for inner, outer in joints:
        ct[inner, outer] = ct[outer, inner] = True
        cs[inner, outer] = cs[outer, inner] = 3
        if rng.random() < overlap:
            if_[:, outer, inner] = False  # the inner link waits for the outer one
            if_[:, inner, outer] = only(4)  # the outer leaves along +z
        else:
            if_[:, outer, inner] = only(2, 3, 4, 5)
            if_[:, inner, outer] = only(2, 3, 4, 5)
    bolted = rng.choice(len(joints), size=n_bolts, replace=False)
    com = np.zeros((N, 3))
    for k in range(n_links):
        com[k] = (x[k], 0.0, 0.01)
    for b, j in zip(range(n_links, N), bolted):
        inner, outer = joints[j]
        for i in (inner, outer):
            if_[:, i, b] = only(4)
            if_[:, b, i] = only(5)
            ct[i, b] = ct[b, i] = True
            cs[i, b] = cs[b, i] = 10
        com[b] = ((x[inner] + x[outer]) / 2, 0.0, 0.02)
    for j in range(6):
        np.fill_diagonal(if_[j], True)
    tasks = ["graspable"] * N
    for k in range(1, n_links):
        u = rng.random()
        tasks[k] = "manual" if u < 0.15 else ("plate" if u < 0.4 else "graspable")
    for b in range(n_links, N):
        tasks[b] = ("bolt", "screw")[b % 2]
    tasks[0] = "plate"
    value = np.zeros(N, dtype=bool)
    value[1:n_links] = rng.random(n_links - 1) < 0.2
    return PlanInput(
        ids=np.arange(1, N + 1),
        names=[f"C{k + 1}_{tasks[k]}" for k in range(N)],
        if_=if_, cs=cs, ct=ct, com=com, tasks=tasks,
        tools=[SYNTHETIC_TOOLS[t] for t in tasks],
        value=value, flexible=np.zeros(N, dtype=bool), root=0,
    )


def interlocked_input(n_parts: int, pairs: int, rng: np.random.Generator
                      ) -> tuple[PlanInput, np.ndarray]:
    """A product that needs `pairs` operator edits before any order takes it apart, and its
    parts' volumes (cm³): a base frame; `pairs` drive belts, each hooked around its pulley so
    that neither leaves before the other (a mechanic flexes the belt off); and covers sitting
    in recesses of the base, each held by four screws turned into the base (the covers leave
    along +z once their screws are out), up to `n_parts` in all (a spacer or two fill it up).
    For benchmarks and tests of `suggest` at a real product's size.
    """
    N = n_parts
    if_ = np.ones((6, N, N), dtype=bool)
    ct = np.zeros((N, N), dtype=bool)
    cs = np.zeros((N, N), dtype=np.int64)

    def block(k: int, i: int, dirs, strength: int = 3) -> None:
        """Part k cannot move along dirs while i is there (METHOD's identity sets i's side)."""
        for j in dirs:
            if_[j, i, k] = if_[j ^ 1, k, i] = False
        ct[i, k] = ct[k, i] = True
        cs[i, k] = cs[k, i] = max(cs[i, k], strength)

    names, tasks, volume = ["Base Frame"], ["plate"], [400.0]
    com = [(0.0, 0.0, 0.0)]
    for p in range(pairs):  # belt k, pulley k + 1
        k = len(names)
        names += [f"GT2 Drive Belt {p + 1}", f"Idler Pulley {p + 1}"]
        tasks += ["graspable", "graspable"]
        volume += [2.0, 6.0]
        com += [(0.1 * p, -0.1, 0.03), (0.1 * p, -0.1, 0.02)]
        block(k, k + 1, range(6))  # hooked: neither leaves while the other is there
        block(k + 1, k, range(6))
        block(k, 0, (5,))
        block(k + 1, 0, (5,))
    cover = 0
    while len(names) + 5 <= N:
        c = len(names)
        cover += 1
        x, y = float(rng.uniform(-0.2, 0.2)), float(rng.uniform(0.0, 0.2))
        names.append(f"Access Cover {cover}")
        tasks.append("plate")
        volume.append(float(rng.uniform(8.0, 20.0)))
        com.append((x, y, 0.01))
        block(c, 0, (0, 1, 2, 3, 5))  # in its recess of the base
        for s in range(4):
            k = len(names)
            names.append(f"M3x8 SHCS {4 * (cover - 1) + s + 1}")
            tasks.append("screw")
            volume.append(0.1)
            com.append((x + 0.01 * (s - 1.5), y, 0.015))
            block(c, k, (4,), 10)  # the screw's head holds the cover down
            block(k, c, (0, 1, 2, 3), 10)  # through the cover's hole
            block(k, 0, (0, 1, 2, 3, 5), 10)  # threaded into the base: out along +z
    while len(names) < N:
        k = len(names)
        names.append(f"Spacer {k}")
        tasks.append("graspable")
        volume.append(0.5)
        com.append((0.0, 0.3, 0.01))
        block(k, 0, (0, 1, 2, 3, 5))
    for j in range(6):
        np.fill_diagonal(if_[j], True)
    inp = PlanInput(
        ids=np.arange(1, N + 1), names=names, if_=if_, cs=cs, ct=ct,
        com=np.array(com, dtype=float), tasks=tasks,
        tools=[SYNTHETIC_TOOLS[t] for t in tasks],
        value=np.zeros(N, dtype=bool), flexible=np.zeros(N, dtype=bool), root=0,
    )
    return inp, np.array(volume)


def with_robot_cell(inp: PlanInput, rng: np.random.Generator, reach: float = 0.8,
                    crowd: float = 0.25) -> PlanInput:
    """The product as a robot cell sees it: each part that is not manual gets one or two
    motions; a share `1 - reach` of them is unreachable (the part is then a human step), and
    each reachable one meets a neighbour with probability `crowd` (a part in contact), so
    while that neighbour is there the robot cannot take the part out and a human does (the
    human fallback): who does a step depends on the order, as on real products."""
    from dataclasses import replace

    from dspstudio.core.sequence import MotionTable

    part, mf = [], []
    for k in np.flatnonzero(~inp.manual):
        if k == inp.root:
            continue
        for _ in range(int(rng.integers(1, 3))):
            row = np.ones(inp.n, dtype=bool)
            if rng.random() > reach:
                continue  # this motion has no reachable contact
            near = np.flatnonzero(inp.ct[k])
            row[near[rng.random(len(near)) < crowd]] = False
            part.append(k)
            mf.append(row)
    M = len(part)
    motion = MotionTable(np.array(part, dtype=np.int64), np.array(mf, dtype=bool).reshape(M, inp.n),
                         rng.random(M), np.full(M, 4, dtype=np.int64))
    out = replace(inp, motion=motion, strict=np.zeros(inp.n, dtype=bool))
    out.__post_init__()
    return out


def init_rates(
    inp: PlanInput,
    trials: int,
    rng: np.random.Generator,
    settings: PlanSettings | None = None,
    methods: tuple[str, ...] = INITIALISERS,
    progress: Progress = null_progress,
) -> dict[str, dict[str, float]]:
    """Feasible / stable / available share of `trials` initial sequences of each initialiser."""
    settings = settings or PlanSettings()
    out = {}
    for i, m in enumerate(methods):
        progress(i, len(methods), f"initialiser {m}")
        ev = evaluate(inp, initialise(inp, m, trials, rng, settings), settings)
        out[m] = {
            "feasible": float(ev.feasible.mean()),
            "stable": float(ev.stable.mean()),
            "available": float(ev.available.mean()),
        }
    progress(len(methods), len(methods), "done")
    return out


def ablation_methods(base: PlanSettings) -> dict[str, PlanSettings]:
    """The paper's comparison: proposed; without CCGI; without NSGA-III; without each objective;
    each objective alone; all of them as the paper runs them (no exact seeds, no local search
    on the front). Beside them the proposed method seeded with the exact optima and pairwise
    fronts, where they are cheap, and its front grown by Pareto local search (the base's
    budgets, else the defaults)."""
    letters = "depa"
    paper = replace(base, exact_seed_states=0, front_evaluations=0)
    methods = {
        "proposed": replace(paper, init="ccgi", algorithm="nsga3", objectives=letters),
        "w/o CCGI": replace(paper, init="fr", algorithm="nsga3", objectives=letters),
        "w/o NSGA-III": replace(paper, init="ccgi", algorithm="nsga2", objectives=letters),
    }
    for c, name in zip(letters, OBJECTIVES):
        methods[f"w/o {name}"] = replace(paper, init="ccgi", objectives=letters.replace(c, ""))
    for c, name in zip(letters, OBJECTIVES):
        methods[f"{name} only"] = replace(paper, init="ccgi", objectives=c)
    budget = base.exact_seed_states or PlanSettings().exact_seed_states
    front = base.front_evaluations or PlanSettings().front_evaluations
    methods["proposed + exact seeds"] = replace(
        paper, init="ccgi", algorithm="nsga3", objectives=letters, exact_seed_states=budget,
        front_evaluations=front)
    return methods


@dataclass
class MethodSummary:
    """One method of an ablation: its best sequences over the iterations, and its curves.

    mean, std : (4,) over iterations of each iteration's best sequence
    rates_mean, rates_std : (T_g, 3) feasible / stable / available over iterations
    obj_mean, obj_std : (T_g, 4) population means of the objectives, over iterations
    """

    name: str
    settings: PlanSettings
    mean: np.ndarray
    std: np.ndarray
    available_rate: float  # share of iterations whose best sequence is available
    final_available_rate: float  # mean share of available sequences in final populations
    total: float  # sum of the four mean objectives
    rates_mean: np.ndarray
    rates_std: np.ndarray
    obj_mean: np.ndarray
    obj_std: np.ndarray
    gap: dict[str, float] | None = None  # mean minus the exact optimum, per objective, if known


def summarise(name: str, settings: PlanSettings, r: SearchResult) -> MethodSummary:
    """The ablation figures of one search result."""
    F = r.iter_best_F
    return MethodSummary(
        name,
        settings,
        F.mean(0),
        F.std(0),
        float(r.iter_best_available.mean()),
        float(r.final_available.mean()),
        float(F.mean(0).sum()),
        r.rates.mean(0),
        r.rates.std(0),
        r.obj_mean.mean(0),
        r.obj_mean.std(0),
    )


def ablation(
    inp: PlanInput,
    base: PlanSettings,
    progress: Progress = null_progress,
    methods: dict[str, PlanSettings] | None = None,
) -> list[MethodSummary]:
    """Run every method with the base settings' generations, iterations and seed."""
    methods = methods or ablation_methods(base)
    out = []
    n = len(methods)
    per = base.generations * base.iterations
    for i, (name, s) in enumerate(methods.items()):

        def sub(done: int, total: int, message: str, i=i, name=name) -> None:
            progress(i * per + done, n * per, f"{name}: {message}")

        out.append(summarise(name, s, run_search(inp, s, sub)))
    progress(n * per, n * per, "done")
    return out
