"""Interference-free (IF): whether part k translating along an axis direction meets part i,
exactly over the whole sweep (the face pairs whose projections overlap, the depths at the
clipped polygon's vertices, overlaps already there that grow).
"""

from __future__ import annotations

import numpy as np

from dspstudio.core.relations.boxes import _pair_chunks, _sweep_pairs
from dspstudio.core.relations.clipping import clip_triangle, polygon_width, thin_pairs
from dspstudio.core.relations.geometry import (
    PartGeometry,
    RelationSettings,
    _barycentric,
    pair_tolerance,
)


def blocked_translation(
    k: PartGeometry, i: PartGeometry, axis: int, sign: int, settings: RelationSettings
) -> tuple[bool, int]:
    """Whether i blocks k translating along sign * e_axis over the whole sweep.

    Returns (blocked, number of triangle pairs clipped in the narrow phase).
    """
    s = settings
    uv = [a for a in range(3) if a != axis]
    tk, dk, lo_k2, hi_k2, ck = _facing(k, axis, sign, s.normal_eps)  # forward faces of k
    ti, di, lo_i2, hi_i2, ci = _facing(i, axis, -sign, s.normal_eps)  # backward faces of i
    if len(tk) == 0 or len(ti) == 0:
        return False, 0
    di = -di  # depth along the motion (the faces were taken looking the other way)
    # broad phase on faces: inside the other part's projected box, and depth window
    sel_k = np.all((lo_k2 <= i.hi[uv]) & (hi_k2 >= i.lo[uv]), axis=1)
    sel_i = np.all((lo_i2 <= k.hi[uv]) & (hi_i2 >= k.lo[uv]), axis=1)
    sel_i &= di.max(axis=1) > dk.min() - s.overlap_depth
    fk, gi = np.nonzero(sel_k)[0], np.nonzero(sel_i)[0]
    if len(fk) == 0 or len(gi) == 0:
        return False, 0
    # depth window per face: carried as a third box coordinate (i's max vs k's min)
    lo_a = np.column_stack([lo_k2[fk], dk[fk].min(axis=1) - s.overlap_depth])
    hi_a = np.column_stack([hi_k2[fk], np.full(len(fk), np.inf)])
    lo_b = np.column_stack([lo_i2[gi], np.full(len(gi), -np.inf)])
    hi_b = np.column_stack([hi_i2[gi], di[gi].max(axis=1)])
    # leaf pairs likeliest to block first (i's faces farthest ahead of k's), then face pairs
    # in that order, in growing batches: a blocked sweep usually ends in the first small batch.
    # Where all of i lies ahead of all of k (a part further along a row), any pair whose
    # overlap is wide blocks: those come first (a facet seen edge-on overlaps too thinly)
    apart = di[gi].min() > dk[fk].max()
    tested = 0
    for ia, ib in _pair_chunks(lo_a, hi_a, lo_b, hi_b, s.chunk_pairs, rank=2):
        if apart:  # every face pair that overlaps widely enough blocks: the widest first
            wide = np.minimum(*(np.minimum(hi_a[ia, c], hi_b[ib, c])
                                - np.maximum(lo_a[ia, c], lo_b[ib, c]) for c in range(2)))
            order = np.argsort(-wide, kind="stable")
        else:  # the farthest ahead first
            ahead = di[gi[ib]].max(axis=1) - dk[fk[ia]].min(axis=1)
            order = np.argsort(-ahead, kind="stable")
        A = fk[ia[order]]
        B = gi[ib[order]]
        for a, b in _batches(A, B, s.chunk_pairs):
            # an overlap no wider than the two facets' chord errors is tessellation, not material
            tol = np.maximum(s.lateral_tol, pair_tolerance(ck[a], ci[b]))
            Ta2, Tb2 = tk[a][:, :, uv], ti[b][:, :, uv]
            wide = ~thin_pairs(Ta2, Tb2, tol)
            if not wide.any():
                continue
            a, b, tol, Ta2, Tb2 = a[wide], b[wide], tol[wide], Ta2[wide], Tb2[wide]
            tested += len(a)
            Ta, Tb = tk[a], ti[b]
            P, cnt = clip_triangle(Ta2, np.full(len(a), 3), Tb2)
            w = polygon_width(P, cnt)
            ok = w > tol
            if not ok.any():
                continue
            P, cnt, Ta, Tb, w = P[ok], cnt[ok], Ta[ok], Tb[ok], w[ok]
            depth_a = _plane_depth(Ta, _tri_normals(Ta), P, axis, uv) * sign
            depth_b = _plane_depth(Tb, _tri_normals(Tb), P, axis, uv) * sign
            valid = np.arange(P.shape[1])[None, :] < cnt[:, None]
            diff = np.where(valid, depth_b - depth_a, -np.inf)
            top = diff.max(axis=1)
            if (top > -s.depth_eps).any():
                return True, tested  # i's face ahead of (or touching) k's face: a collision ahead
            near = (top > -s.overlap_depth) & (w > s.overlap_width)
            if near.any() and _overlap_grows(
                k, i, axis, sign, uv, P[near], cnt[near], diff[near], depth_a[near],
                depth_b[near], s,
            ):
                return True, tested
    return False, tested


def _overlap_grows(k, i, axis, sign, uv, P, cnt, diff, depth_a, depth_b, s) -> bool:
    """Whether a shallow overlap (i's face entered behind k's front face) grows along the motion.

    It does where, between i's face (depth c) and k's face (depth b > c) on the line along the
    motion, no other face of k or i lies: k's stretch then starts before c and i's stretch ends
    after b, so moving k pushes it deeper into i (a screw pressed sideways into its thread). A
    face between means k's stretch started after c, or i's ended before b (thin parts stacked
    on each other, a screw sliding out of its tapped hole), and nothing grows. Tested at points
    just inside each overlap polygon: its centroid and its vertices pulled a tenth towards it.
    """
    M = P.shape[1]
    valid = np.arange(M)[None, :] < cnt[:, None]
    w = valid / np.maximum(cnt, 1)[:, None]
    cen = (P * w[..., None]).sum(axis=1)  # (n, 2)
    cen_depth = ((depth_a * w).sum(axis=1), (depth_b * w).sum(axis=1))
    pts = [cen]
    lo, hi = [cen_depth[1]], [cen_depth[0]]  # the open depth interval (c, b) to keep clear
    ok = [(cen_depth[1] - cen_depth[0]) > -s.overlap_depth]
    for v in range(M):
        pv = 0.9 * P[:, v] + 0.1 * cen
        da = 0.9 * depth_a[:, v] + 0.1 * cen_depth[0]
        db = 0.9 * depth_b[:, v] + 0.1 * cen_depth[1]
        pts.append(pv)
        lo.append(db)
        hi.append(da)
        ok.append(valid[:, v] & (db - da > -s.overlap_depth))
    pts, lo, hi, ok = (
        np.concatenate(pts),
        np.concatenate(lo),
        np.concatenate(hi),
        np.concatenate(ok),
    )
    pts, lo, hi = pts[ok], lo[ok], hi[ok]
    if len(pts) == 0:
        return False
    clear = np.ones(len(pts), dtype=bool)
    for part in (k, i):
        clear &= ~_face_between(part, axis, sign, uv, pts, lo, hi, s)
        if not clear.any():
            return False
    return bool(clear.any())


def _face_between(part, axis, sign, uv, pts, lo, hi, s) -> np.ndarray:
    """(p,) bool: a face of `part` crosses the line through pts (p, 2) at a depth in (lo, hi)."""
    n = part.normal[:, axis]
    f = np.nonzero(np.abs(n) > s.normal_eps)[0]
    T = part.tri[f][:, :, uv]
    tlo, thi = T.min(axis=1), T.max(axis=1)
    box_lo, box_hi = pts.min(axis=0), pts.max(axis=0)
    f = f[np.all((tlo <= box_hi) & (thi >= box_lo), axis=1)]
    out = np.zeros(len(pts), dtype=bool)
    if len(f) == 0:
        return out
    T = part.tri[f]
    N = _tri_normals(T)
    T2 = T[:, :, uv]
    # only the (point, face) pairs where the point lies in the face's box can have it inside
    # (the cull above, point by point); grown by far more than the barycentric's rounding, as
    # a point a few ulps out may come out inside
    lo_f, hi_f = T2.min(axis=1), T2.max(axis=1)
    size = max(np.abs(T2).max(), np.abs(pts).max())
    grow = (1e-6 * (hi_f - lo_f).max(axis=1) + 1000.0 * np.finfo(float).eps * size)[:, None]
    ip, jf = _sweep_pairs(pts, pts, lo_f - grow, hi_f + grow, s.chunk_pairs)
    for c in range(0, len(ip), s.chunk_pairs):
        p, j = ip[c : c + s.chunk_pairs], jf[c : c + s.chunk_pairs]
        q = pts[p][:, None, :]
        inside = np.all(_barycentric(T2[j], q)[:, 0] >= 0, axis=1)
        depth = _plane_depth(T[j], N[j], q, axis, uv)[:, 0] * sign
        between = (depth > lo[p] + s.depth_eps) & (depth < hi[p] - s.depth_eps)
        out[p[inside & between]] = True
    return out


def _facing(part: PartGeometry, axis: int, sign: int, eps: float):
    """Faces of `part` looking along sign * e_axis, cached: triangles (m, 3, 3), their depths
    along it (m, 3), their boxes in the plane orthogonal to it (m, 2) lo and hi, and their
    chord errors (m,)."""
    key = ("facing", axis, sign, eps)
    if key not in part.cache:
        uv = [a for a in range(3) if a != axis]
        sel = part.normal[:, axis] * sign > eps
        t = part.tri[sel]
        part.cache[key] = (
            t,
            t[:, :, axis] * sign,
            t[:, :, uv].min(axis=1),
            t[:, :, uv].max(axis=1),
            part.chord[sel],
        )
    return part.cache[key]


def _batches(A: np.ndarray, B: np.ndarray, largest: int):
    """Consecutive slices of A and B, 1024 long first, growing 8x up to `largest`."""
    start, size = 0, 1024
    while start < len(A):
        yield A[start : start + size], B[start : start + size]
        start += size
        size = min(size * 8, largest)


def _tri_normals(T: np.ndarray) -> np.ndarray:
    """(n, 3) float: unnormalised normals of triangles (n, 3, 3)."""
    return np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])


def _plane_depth(T: np.ndarray, N: np.ndarray, P: np.ndarray, axis: int, uv: list[int]):
    """Coordinate `axis` of each triangle's plane at the 2D points P (n, M, 2) -> (n, M)."""
    off = np.einsum("nk,nk->n", N, T[:, 0])
    return (off[:, None] - N[:, None, uv[0]] * P[..., 0] - N[:, None, uv[1]] * P[..., 1]) / N[
        :, None, axis
    ]
