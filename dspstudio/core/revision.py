"""Design revisions: the relation matrices of a revised product from the pairs that changed.

Every entry of IF, CF, CS and CT of a pair of parts depends on those two parts' geometry (in the
product frame) and the settings alone, so a pair whose two parts hash as before keeps its
entries; only the pairs where either part changed (or is new) go through the broad and narrow
phase again. The merged matrices are identical to a full analysis.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from dspstudio.core.parallel import default_workers, run_chunks
from dspstudio.core.relations import (
    PartGeometry,
    Relations,
    RelationSettings,
    _chunk,
    assemble,
    broad_phase,
    relations,
    task_chunks,
)

INLINE_TASKS = 64  # fewer narrow-phase tests than this run in this process


def geometry_hash(g: PartGeometry) -> str:
    """SHA-256 of what the analysis reads of one part (triangles in the product frame, so its
    pose too, normals and chord errors)."""
    h = hashlib.sha256()
    for a in (g.tri, g.normal, g.corner_normal, g.chord, g.com):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(b"|")
    return h.hexdigest()


@dataclass
class Previous:
    """The matrices of an earlier analysis and the hash of each of its parts (matrix order)."""

    hashes: list[str]
    IF: np.ndarray
    CF: np.ndarray
    CS: np.ndarray
    CT: np.ndarray


@dataclass
class Reuse:
    """What an incremental analysis reused: parts unchanged, pairs reused of all pairs, the
    narrow-phase tests skipped."""

    unchanged: int
    changed: list[int]  # indices of the parts computed again (changed or new)
    pairs_reused: int
    pairs: int
    tasks_skipped: int
    tasks: int


def match(hashes: list[str], previous: Previous) -> np.ndarray:
    """(N,) int, the index of each part in `previous` with the same hash, -1 when none."""
    free: dict[str, list[int]] = {}
    for k, h in enumerate(previous.hashes):
        free.setdefault(h, []).append(k)
    return np.array([free[h].pop(0) if free.get(h) else -1 for h in hashes], dtype=np.int64)


def relations_reusing(
    geoms: list[PartGeometry],
    hashes: list[str],
    previous: Previous | None,
    settings: RelationSettings | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    progress=None,
) -> tuple[Relations, Reuse | None]:
    """The four matrices of `geoms`, computing only the pairs with a part not in `previous`
    (by hash); a full analysis (and Reuse None) when nothing can be reused."""
    s = settings or RelationSettings()
    n = len(geoms)
    old = match(hashes, previous) if previous is not None else np.full(n, -1)
    same = old >= 0
    if same.sum() < 2:
        return relations(geoms, s, workers=workers, scheduler=scheduler, progress=progress), None
    trans, contact = broad_phase(geoms, s)
    every = [*trans, *contact]
    tasks = [t for t in every if not (same[t[0]] and same[t[1]])]
    if tasks:
        w = default_workers() if workers is None else workers
        if scheduler is None and len(tasks) < INLINE_TASKS:
            w = 1  # a few pairs: starting processes would take longer (same result anywhere)
        chunks = task_chunks(geoms, tasks, max(8, 4 * w))
        parts = run_chunks(_chunk, chunks, shared=(geoms, s), workers=w, scheduler=scheduler,
                           progress=progress, message="relations")
        rel = assemble(n, [r for p in parts for r in p])
    else:
        if progress is not None:
            progress(1, 1, "relations")  # nothing changed: every pair reused
        rel = assemble(n, [])
    u = np.flatnonzero(same)
    o = old[u]
    IF, CF, CS = rel.IF.copy(), rel.CF.copy(), rel.CS.copy()
    IF[np.ix_(np.arange(IF.shape[0]), u, u)] = previous.IF[np.ix_(np.arange(IF.shape[0]), o, o)]
    CF[np.ix_(np.arange(CF.shape[0]), u, u)] = previous.CF[np.ix_(np.arange(CF.shape[0]), o, o)]
    CS[np.ix_(u, u)] = previous.CS[np.ix_(o, o)]
    CT = CS > 0
    merged = Relations(IF.astype(bool), CF.astype(bool), CS.astype(np.int64), CT,
                       rel.narrow_pairs, rel.triangle_pairs)
    m = len(u)
    reuse = Reuse(m, np.flatnonzero(~same).tolist(), m * (m - 1) // 2, n * (n - 1) // 2,
                  len(every) - len(tasks), len(every))
    return merged, reuse
