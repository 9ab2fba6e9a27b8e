"""A part's own axis (a fastener's): the same sweeps and moves in a frame whose z is that axis.
"""

from __future__ import annotations

import numpy as np

from dspstudio.core.relations.contacts import contact_moves
from dspstudio.core.relations.geometry import PartGeometry, RelationSettings
from dspstudio.core.relations.sweeps import blocked_translation


def rotate_geometry(g: PartGeometry, R: np.ndarray) -> PartGeometry:
    """The part in the frame of rows R (3, 3): coordinates `x @ R.T` (chord errors kept)."""
    R = np.asarray(R, dtype=float)
    tri = g.tri @ R.T
    com = R @ g.com
    v = tri.reshape(-1, 3)
    d = v - com
    rmax = np.sqrt(
        np.array(
            [
                (d[:, 1] ** 2 + d[:, 2] ** 2).max(initial=0.0),
                (d[:, 0] ** 2 + d[:, 2] ** 2).max(initial=0.0),
                (d[:, 0] ** 2 + d[:, 1] ** 2).max(initial=0.0),
            ]
        )
    )
    lo = v.min(axis=0) if len(v) else R @ g.lo
    hi = v.max(axis=0) if len(v) else R @ g.hi
    return PartGeometry(tri, g.normal @ R.T, lo, hi, com, rmax, g.corner_normal @ R.T, g.chord)


def _box_in(g: PartGeometry, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box around g's box turned into the frame R (a cheap, safe broad phase)."""
    c = np.array([[x, y, z] for x in (g.lo[0], g.hi[0]) for y in (g.lo[1], g.hi[1])
                  for z in (g.lo[2], g.hi[2])]) @ R.T
    return c.min(axis=0), c.max(axis=0)


def axis_free(
    geoms: list[PartGeometry],
    frames: dict[int, np.ndarray],
    settings: RelationSettings | None = None,
) -> np.ndarray:
    """(2, N, N) bool: `[0, i, k]` = part k moving along its own axis (+) clears part i, `[1]`
    along minus it. frames : part k -> (3, 3) rows whose z is k's axis (`frame.axis_frame`);
    parts without one are blocked by every other part."""
    s = settings or RelationSettings()
    n = len(geoms)
    out = np.zeros((2, n, n), dtype=bool)
    out[:, np.arange(n), np.arange(n)] = True
    for k, R in frames.items():
        gk = rotate_geometry(geoms[k], R)
        for i in range(n):
            if i == k:
                continue
            lo, hi = _box_in(geoms[i], R)
            ov = np.minimum(hi[:2], gk.hi[:2]) - np.maximum(lo[:2], gk.lo[:2])
            if np.any(ov <= s.lateral_tol):
                out[:, i, k] = True  # not in the way of k's sweep along its axis
                continue
            gi = rotate_geometry(geoms[i], R)
            out[0, i, k] = not blocked_translation(gk, gi, 2, +1, s)[0]
            out[1, i, k] = not blocked_translation(gk, gi, 2, -1, s)[0]
    return out


def axis_moves(
    k: PartGeometry, i: PartGeometry, R: np.ndarray, settings: RelationSettings | None = None
) -> tuple[bool, np.ndarray]:
    """(touching, free (12,) bool): the CF moves of k relative to i in the frame R (`MOVES`
    read in R's axes: +z along k's own axis)."""
    s = settings or RelationSettings()
    touching, blk_k, _, _ = contact_moves(rotate_geometry(k, R), rotate_geometry(i, R), s)
    return touching, ~blk_k
