"""A fastener turns out through its thread (METHOD section 2, fits; section 3, threaded joints).

Real CAD models a screw's thread as solid overlap: the shank is 0.2 to 0.6 mm wider than the
tapped hole it sits in, and often wider than the clearance hole of a part it clamps (an M2.2
thread-forming screw through the 2.0 mm hole of a micro-switch). Moving the screw head first,
the stretch of shank below such a part enters its hole and the penetration grows, so the plain
sweep says the part blocks the screw. A mechanic turns the screw out: its thread cuts or
follows the hole. So along its axis, head first, a screw or bolt is tested with its thread
taken off (`thread_core`: the shank pulled in to its core radius) against every part that
blocks the full solid; where the core passes, the part does not block it. The head is kept, so
a part over the head still blocks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dspstudio.core.frame import FrameSettings, axis_frame, fastener_axis, snap_axis
from dspstudio.core.joints import OWN, JointSettings, head_side
from dspstudio.core.relations import (
    PartGeometry,
    RelationSettings,
    blocked_translation,
    part_geometry,
    rotate_geometry,
)
from dspstudio.core.tasks import THREADED_TASKS


@dataclass(frozen=True)
class ThreadSettings:
    """How much of a shank is thread.

    share     : the thread's depth as a share of the shank's radius (ISO metric: 0.6134 pitch,
                about 0.14 r; thread-forming screws deeper)
    fit_depth : never more than this (metres; the deepest threaded fit, as in the report)
    """

    share: float = 0.25
    fit_depth: float = 6e-4

    def as_dict(self) -> dict:
        return asdict(self)


def thread_core(vertices: np.ndarray, u: np.ndarray, settings: ThreadSettings | None = None
                ) -> np.ndarray:
    """(n, 3) float: the fastener's vertices with its shank pulled in to its core radius.

    vertices : (n, 3) float; u : (3,) unit axis pointing to the head. The shank radius is the
    largest distance from the axis over the half of the length away from the head; every vertex
    no farther out than it is moved in to at most the core radius (shank radius less the
    thread's depth), so the head keeps its size.
    """
    s = settings or ThreadSettings()
    v = np.asarray(vertices, dtype=float)
    u = np.asarray(u, dtype=float)
    t = v @ u
    radial = v - np.outer(t, u)
    centre = (radial.min(axis=0) + radial.max(axis=0)) / 2
    d = radial - centre
    r = np.linalg.norm(d, axis=1)
    lo, hi = t.min(), t.max()
    shank = t < (lo + hi) / 2
    if not shank.any():
        return v.copy()
    r_shank = r[shank].max()
    r_core = r_shank - min(s.share * r_shank, s.fit_depth)
    move = (r <= r_shank * (1 + 1e-9)) & (r > r_core)
    out = v.copy()
    out[move] = v[move] - d[move] * (1 - r_core / r[move])[:, None]
    return out


def thread_free(
    geoms: list[PartGeometry],
    vertices: list[np.ndarray],
    faces: list[np.ndarray],
    tasks: list[str],
    if_: np.ndarray,
    if_axis: np.ndarray,
    axes: np.ndarray,
    settings: RelationSettings | None = None,
    threads: ThreadSettings | None = None,
    frame: FrameSettings | None = None,
    fastener_axes: list | None = None,
    known: dict | None = None,
    tests: dict | None = None,
) -> np.ndarray:
    """(M, 3) int: the entries (row, i, k) where screw or bolt k, moving head first along its
    axis, is blocked by part i only through its thread; rows 0-5 are IF's directions, 6 is k's
    own oblique axis, + (`if_axis[0]`: the axis points to the head).

    geoms, vertices, faces, tasks : per part (product frame); if_ : (6, N, N) bool [j, i, k];
    if_axis : (2, N, N) bool; axes : (N, 3) float, own oblique axes (0 where none).
    fastener_axes : per part, `fastener_axis` of its mesh with `frame` (None where not a
    fastener), computed here where not given.
    known : (k, i) -> whether k's thread core passes part i, for tests made before on the same
    k (mesh, axes[k], settings) and the same geometry of i: taken, not made again.
    tests : filled with (k, i) -> passes of every test this call made or took.
    """
    s = settings or RelationSettings()
    js = JointSettings()
    known = known or {}
    out: list[tuple[int, int, int]] = []
    for k, task in enumerate(tasks):
        if task not in THREADED_TASKS or len(faces[k]) == 0:
            continue
        oblique = bool(np.any(axes[k]))
        if oblique:
            u = np.asarray(axes[k], dtype=float)
        elif fastener_axes is not None:
            u = np.asarray(fastener_axes[k], dtype=float)
        else:
            u = fastener_axis(vertices[k], faces[k], frame)
        if head_side(vertices[k], OWN, js, u) <= 0:
            u = -u
            if head_side(vertices[k], OWN, js, u) <= 0:
                continue  # no head: a rod turns either way, its joint says which
        if oblique:
            row, R = 6, axis_frame(u)
            blocked = ~np.asarray(if_axis[0, :, k], dtype=bool)
        else:
            a = snap_axis(u, frame)
            if a < 0:
                continue
            sign = 1 if u[a] > 0 else -1
            row, R = 2 * a + (0 if sign > 0 else 1), None
            blocked = ~np.asarray(if_[row, :, k], dtype=bool)
        blocked[k] = False
        core = None
        for i in np.flatnonzero(blocked).tolist():
            passes = known.get((k, i))
            if passes is None:
                if core is None:
                    core = part_geometry(thread_core(vertices[k], u, threads), faces[k], s)
                if R is None:
                    passes = not blocked_translation(core, geoms[i], row // 2, sign, s)[0]
                else:
                    passes = not blocked_translation(rotate_geometry(core, R),
                                                     rotate_geometry(geoms[i], R), 2, +1, s)[0]
            if tests is not None:
                tests[(k, i)] = passes
            if passes:
                out.append((row, i, k))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def with_threads(if_: np.ndarray, if_axis: np.ndarray, threads: np.ndarray, dtype=bool
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Copies of IF (6, N, N) and IF along the own axes (2, N, N), as `dtype`, with the entries
    of `threads` ((M, 3) rows (row, i, k), `thread_free`) free; a row below 6 frees the opposite
    entry too (METHOD: IF[-d, k, i] = IF[+d, i, k])."""
    if_ = np.array(if_, dtype=dtype)
    if_axis = np.array(if_axis, dtype=dtype)
    for row, i, k in np.asarray(threads, dtype=np.int64).reshape(-1, 3):
        if row < 6:
            if_[row, i, k] = if_[row ^ 1, k, i] = 1
        else:
            if_axis[row - 6, i, k] = 1
    return if_, if_axis
