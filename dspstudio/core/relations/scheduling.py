"""The whole analysis split in tasks that a pool or a cluster can run: the broad phase (which
pairs can meet at all), the tasks per ordered pair, their chunks, and the matrices assembled
from the results.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dspstudio.core.parallel import default_workers, run_chunks
from dspstudio.core.relations.contacts import contact_moves
from dspstudio.core.relations.geometry import PartGeometry, RelationSettings
from dspstudio.core.relations.sweeps import blocked_translation
from dspstudio.progress import Progress


def broad_phase(
    geoms: list[PartGeometry], settings: RelationSettings
) -> tuple[list[tuple[int, int, int]], list[tuple[int, int]]]:
    """Tasks that need the narrow phase, from part boxes.

    Returns translation tasks (k, i, axis) for the +x/+y/+z sweeps of k against i (the minus
    directions follow from IF[-d, i, k] = IF[+d, k, i]), k < i, and contact tasks (k, i), k < i.
    A translation task exists when the boxes overlap in the projection along the axis by more
    than lateral_tol (parts that do not are free of each other along it); a contact task when the
    boxes, grown by the clearance and the overlap depth, meet.
    """
    s = settings
    lo = np.array([g.lo for g in geoms]).reshape(-1, 3)
    hi = np.array([g.hi for g in geoms]).reshape(-1, 3)
    n = len(geoms)
    ov = np.minimum(hi[:, None, :], hi[None, :, :]) - np.maximum(lo[:, None, :], lo[None, :, :])
    off = ~np.eye(n, dtype=bool)
    trans: list[tuple[int, int, int]] = []
    for axis in range(3):
        uv = [a for a in range(3) if a != axis]
        proj = np.all(ov[:, :, uv] > s.lateral_tol, axis=2)
        kk, ii = np.nonzero(np.triu(proj & off, 1))
        trans.extend((int(a), int(b), axis) for a, b in zip(kk, ii, strict=True))
    m = max(s.clearance, s.overlap_depth)
    near = np.all(ov > -m, axis=2) & off
    kk, ii = np.nonzero(np.triu(near, 1))
    contact = [(int(a), int(b)) for a, b in zip(kk, ii, strict=True)]
    return trans, contact


def run_tasks(
    geoms: list[PartGeometry], tasks: list[tuple], settings: RelationSettings
) -> list[tuple]:
    """Narrow phase of a chunk of tasks; picklable results (task, flags..., tested).

    A translation task (k, i, axis) gives (task, blocked +axis, blocked -axis, tested): the sweep
    of k along +axis against i, and of k along -axis (the same as i along +axis against k).
    A contact task (k, i) gives (task, touching, blocked_k, blocked_i, tested).
    """
    out = []
    for t in tasks:
        if len(t) == 3:
            k, i, axis = t
            bp, np_ = blocked_translation(geoms[k], geoms[i], axis, +1, settings)
            bm, nm = blocked_translation(geoms[k], geoms[i], axis, -1, settings)
            out.append((t, bp, bm, np_ + nm))
        else:
            k, i = t
            touching, bk, bi, n = contact_moves(geoms[k], geoms[i], settings)
            out.append((t, touching, bk, bi, n))
    return out


@dataclass
class Relations:
    """The four matrices and what it took to compute them.

    IF : (6, N, N) bool, CF : (12, N, N) bool, CS : (N, N) int64, CT : (N, N) bool,
    all indexed [j, i, k] = part k moving relative to part i.
    """

    IF: np.ndarray
    CF: np.ndarray
    CS: np.ndarray
    CT: np.ndarray
    narrow_pairs: int
    triangle_pairs: int


def assemble(n: int, results: list[tuple]) -> Relations:
    """Matrices from task results (any order). Pairs without a task are free and apart."""
    IF = np.ones((6, n, n), dtype=bool)
    blocked_cf = np.zeros((12, n, n), dtype=bool)
    touch = np.zeros((n, n), dtype=bool)
    narrow, tris = 0, 0
    for r in results:
        t = r[0]
        narrow += 1
        tris += r[-1]
        if len(t) == 3:
            k, i, axis = t
            if r[1]:
                IF[2 * axis, i, k] = False
                IF[2 * axis + 1, k, i] = False
            if r[2]:
                IF[2 * axis + 1, i, k] = False
                IF[2 * axis, k, i] = False
        else:
            k, i = t
            if r[1]:
                touch[i, k] = touch[k, i] = True
                blocked_cf[:, i, k] |= r[2]
                blocked_cf[:, k, i] |= r[3]
    idx = np.arange(n)
    IF[:, idx, idx] = True
    CF = ~blocked_cf
    CS = np.where(touch, 12 - CF.sum(axis=0), 0).astype(np.int64)
    CS = np.maximum(CS, CS.T)
    CT = CS > 0
    return Relations(IF, CF, CS, CT, narrow, tris)


def _chunk(shared: tuple[list[PartGeometry], RelationSettings], tasks: list[tuple]) -> list:
    geoms, settings = shared
    return run_tasks(geoms, tasks, settings)


def task_chunks(geoms: list[PartGeometry], tasks: list[tuple], n_chunks: int) -> list[list[tuple]]:
    """Tasks dealt round-robin by estimated cost (face counts), so chunks weigh about the same."""
    cost = [len(geoms[t[0]].tri) * len(geoms[t[1]].tri) for t in tasks]
    order = sorted(range(len(tasks)), key=lambda j: (-cost[j], j))
    n = max(1, min(n_chunks, len(tasks)))
    return [[tasks[j] for j in order[c::n]] for c in range(n) if order[c::n]]


def relations(
    geoms: list[PartGeometry],
    settings: RelationSettings | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
) -> Relations:
    """All four matrices of parts `geoms`.

    workers : local processes (1 = inline here, None = all cores); scheduler : a Dask scheduler
    address ("tcp://HOST:PORT") to run the same chunks on a cluster. Results do not depend on
    where the chunks ran.
    """
    s = settings or RelationSettings()
    trans, contact = broad_phase(geoms, s)
    tasks = [*trans, *contact]
    n = default_workers() if workers is None else workers
    chunks = task_chunks(geoms, tasks, max(8, 16 * n))  # small: short tails, as `analyze`
    parts = run_chunks(
        _chunk,
        chunks,
        shared=(geoms, s),
        workers=n,
        scheduler=scheduler,
        progress=progress,
        message="relations",
    )
    return assemble(len(geoms), [r for p in parts for r in p])
