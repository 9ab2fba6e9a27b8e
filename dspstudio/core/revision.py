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


class Pending:
    """The narrow-phase tasks of `geoms` that `previous` does not answer, to run in parts (the
    sweeps first, say, and the contacts only of the pairs still wanted), and the matrices of
    the tasks run with the reused entries. Pairs whose tasks were never run read as free and
    apart."""

    def __init__(self, geoms: list[PartGeometry], hashes: list[str],
                 previous: Previous | None, settings: RelationSettings | None = None) -> None:
        self.geoms, self.settings = geoms, settings or RelationSettings()
        n = len(geoms)
        old = match(hashes, previous) if previous is not None else np.full(n, -1)
        self.same = old >= 0
        self.full = self.same.sum() < 2  # nothing to reuse: every task runs
        self.old, self.previous = old, None if self.full else previous
        trans, contact = broad_phase(geoms, self.settings)
        self.every = [*trans, *contact]
        self.tasks = [t for t in self.every
                      if self.full or not (self.same[t[0]] and self.same[t[1]])]
        self.results: list[tuple] = []

    def run(self, tasks: list[tuple], workers: int | None = 1, scheduler: str | None = None,
            progress=None) -> None:
        """Run `tasks` (some of `self.tasks`) and keep their results."""
        if not tasks:
            if progress is not None:
                progress(1, 1, "relations")  # nothing to compute: every pair reused
            return
        w = default_workers() if workers is None else workers
        if scheduler is None and len(tasks) < INLINE_TASKS and not self.full:
            w = 1  # a few pairs: starting processes would take longer (same result anywhere)
        chunks = task_chunks(self.geoms, tasks, max(8, 16 * w))  # small: short tails
        parts = run_chunks(_chunk, chunks, shared=(self.geoms, self.settings), workers=w,
                           scheduler=scheduler, progress=progress, message="relations")
        self.results += [r for p in parts for r in p]

    def relations(self) -> Relations:
        """The matrices of the tasks run, with the pairs of unchanged parts from `previous`."""
        n = len(self.geoms)
        rel = assemble(n, self.results)
        if self.previous is None:
            return rel
        u = np.flatnonzero(self.same)
        o = self.old[u]
        prev = self.previous
        IF, CF, CS = rel.IF.copy(), rel.CF.copy(), rel.CS.copy()
        IF[np.ix_(np.arange(IF.shape[0]), u, u)] = prev.IF[np.ix_(np.arange(IF.shape[0]), o, o)]
        CF[np.ix_(np.arange(CF.shape[0]), u, u)] = prev.CF[np.ix_(np.arange(CF.shape[0]), o, o)]
        CS[np.ix_(u, u)] = prev.CS[np.ix_(o, o)]
        CT = CS > 0
        return Relations(IF.astype(bool), CF.astype(bool), CS.astype(np.int64), CT,
                         rel.narrow_pairs, rel.triangle_pairs)

    def reuse(self) -> Reuse | None:
        """What was reused (None for a full analysis)."""
        if self.previous is None:
            return None
        n, m = len(self.geoms), int(self.same.sum())
        return Reuse(m, np.flatnonzero(~self.same).tolist(), m * (m - 1) // 2, n * (n - 1) // 2,
                     len(self.every) - len(self.tasks), len(self.every))
