"""Contacts and the twelve small moves (CF, CS, CT): face pairs with opposing normals within
the clearance, their contact polygons, and the moves that push one surface into the other.
"""

from __future__ import annotations

import numpy as np

from dspstudio.core.relations.boxes import _pair_chunks
from dspstudio.core.relations.clipping import (
    _in_plane,
    clip_halfplane,
    clip_triangle,
    noise_diameter,
    polygon_width,
    thin_pairs,
)
from dspstudio.core.relations.geometry import (
    PartGeometry,
    RelationSettings,
    _barycentric,
    pair_tolerance,
)


def _move_rates(points: np.ndarray, n: np.ndarray, part: PartGeometry, delta: float) -> np.ndarray:
    """(p, 12) float: displacement . n of each point under each of the 12 moves of `part`.

    points : (p, 3) float, n : (p, 3) float unit normals (outward of the moving part).
    Translations move every point by delta; rotations turn about the axis through the centre of
    mass by delta / rmax, so the farthest point moves by delta.
    """
    rate = np.empty((len(points), 12))
    w = np.cross(points - part.com, n)  # (a x r) . n = a . (r x n)
    for a in range(3):
        rate[:, 2 * a] = delta * n[:, a]
        rate[:, 2 * a + 1] = -delta * n[:, a]
        th = delta / part.rmax[a] if part.rmax[a] > 0 else 0.0
        rate[:, 6 + 2 * a] = th * w[:, a]
        rate[:, 7 + 2 * a] = -th * w[:, a]
    return rate


def contact_moves(
    k: PartGeometry, i: PartGeometry, settings: RelationSettings
) -> tuple[bool, np.ndarray, np.ndarray, int]:
    """Contacts between k and i and which of the 12 small moves they block.

    Returns (touching, blocked_k (12,) bool: moves of k blocked by i, blocked_i (12,) bool: moves
    of i blocked by k, triangle pairs clipped).
    """
    s = settings
    none = np.zeros(12, dtype=bool)
    m = max(s.clearance, s.overlap_depth)  # faces of a modelled overlap lie up to its depth apart
    if np.any(k.lo > i.hi + m) or np.any(i.lo > k.hi + m):
        return False, none, none.copy(), 0
    delta = noise_diameter(max(np.abs(k.tri).max(), np.abs(i.tri).max()), s.lateral_tol)
    touching = False
    blk_k, blk_i = none.copy(), none.copy()
    tested = 0
    frame_e1, frame_e2, frame_E, frame_T = _face_frames(k)
    # a chunk at a time, from the box cull to the clip (arrays that stay in the caches)
    for A, B in _face_pair_chunks(k, i, s, delta, min(s.chunk_pairs, CONTACT_CHUNK)):
        a, b = _near_pairs(k, i, A, B, s, delta)
        if not len(a):
            continue
        Tf = frame_T[a]
        Tg = np.einsum("nvk,nkd->nvd", i.tri[b], frame_E[a])
        wide = ~thin_pairs(Tf, Tg, s.lateral_tol)
        if not wide.any():
            continue
        a, b, Tf, Tg = a[wide], b[wide], Tf[wide], Tg[wide]
        tested += len(a)
        P, cnt = clip_triangle(Tf, np.full(len(a), 3), Tg)
        ok = polygon_width(P, cnt) > s.lateral_tol
        if not ok.any():
            continue
        a, b, Tf, Tg, P, cnt = a[ok], b[ok], Tf[ok], Tg[ok], P[ok], cnt[ok]
        nf, ng, e1, e2 = k.normal[a], i.normal[b], frame_e1[a], frame_e2[a]
        # gap(q) = alpha . q + beta: height of i's plane above k's face along nf
        hf = np.einsum("nk,nk->n", nf, k.tri[a, 0])
        ngnf = np.einsum("nk,nk->n", ng, nf)
        alpha = -np.column_stack([(ng * e1).sum(1), (ng * e2).sum(1)]) / ngnf[:, None]
        beta = np.einsum("nk,nk->n", ng, i.tri[b, 0]) / ngnf - hf
        for lo_gap, hi_gap, use_gap in (
            (-s.overlap_depth, 0.0, False),  # overlap already there: only growth counts
            (0.0, s.clearance, True),  # a gap below the clearance: the move must close it
        ):
            Q, qc = clip_halfplane(P, cnt, -alpha, hi_gap - beta)
            Q, qc = clip_halfplane(Q, qc, alpha, beta - lo_gap)
            okq = polygon_width(Q, qc) > s.lateral_tol
            if not okq.any():
                continue
            touching = True
            Q, qc = Q[okq], qc[okq]
            sub = (nf[okq], ng[okq], e1[okq], e2[okq], hf[okq], alpha[okq], beta[okq])
            f_n, g_n, u1, u2, h, al, be = sub
            Mq = Q.shape[1]
            valid = (np.arange(Mq)[None, :] < qc[:, None]).reshape(-1)
            pts = (
                Q[..., :1] * u1[:, None, :]
                + Q[..., 1:] * u2[:, None, :]
                + (h[:, None, None] * f_n[:, None, :])
            ).reshape(-1, 3)
            raw = (np.einsum("nmk,nk->nm", Q, al) + be[:, None]).reshape(-1)[valid]
            gap = raw if use_gap else np.zeros_like(raw)
            pts = pts[valid]
            # i's surface point over the same spot lies `raw` further along k's normal
            pts_i = pts + raw[:, None] * np.repeat(f_n, Mq, axis=0)[valid]
            fa, fb = a[okq], b[okq]
            # facets of two tessellated curved surfaces may push into each other by their
            # chord errors (a twisted facet's normal leans along the axis), up to a share of
            # the move
            slack = np.minimum(
                pair_tolerance(k.chord[fa], i.chord[fb]), s.chord_share * s.clearance
            )
            slack = np.repeat(slack, Mq)[valid][:, None]
            for part, face, T2, p3, blk in (
                (k, fa, Tf[okq], pts, blk_k),
                (i, fb, Tg[okq], pts_i, blk_i),
            ):
                bc = _barycentric(T2, Q)
                nrm = np.einsum("nmc,ncd->nmd", bc, part.corner_normal[face]).reshape(-1, 3)[valid]
                nrm /= np.linalg.norm(nrm, axis=1)[:, None]
                rate = _move_rates(p3, nrm, part, s.clearance)
                blk |= (rate - gap[:, None] - slack > s.move_tol).any(axis=0)
    return touching, blk_k, blk_i, tested


CONTACT_CHUNK = 1 << 16  # face pairs `contact_moves` takes through its culls at a time


def _face_frames(part: PartGeometry) -> tuple[np.ndarray, ...]:
    """Per face, cached: two unit axes e1, e2 (m, 3) of its plane, both (m, 3, 2), and its
    corners in them (m, 3, 2): the 2D frame `contact_moves` clips a pair in, k's face's."""
    key = ("frames",)
    if key not in part.cache:
        nf = part.normal
        helper = np.where(np.abs(nf[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        e1 = np.cross(nf, helper)
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        e2 = np.cross(nf, e1)
        E = np.stack([e1, e2], axis=2)  # (m, 3, 2)
        part.cache[key] = (e1, e2, E, np.einsum("nvk,nkd->nvd", part.tri, E))
    return part.cache[key]


def _face_pairs(
    k: PartGeometry, i: PartGeometry, s: RelationSettings, delta: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (A, B) of faces of k and i whose boxes meet (k's swept over the contact slab, both
    grown by their reach in their planes, `_near_pairs`) and whose normals oppose within the
    contact angle: `_face_pair_chunks` in one piece."""
    chunks = list(_face_pair_chunks(k, i, s, delta, s.chunk_pairs))
    empty = np.zeros(0, np.int64)
    return (np.concatenate([empty, *(c[0] for c in chunks)]),
            np.concatenate([empty, *(c[1] for c in chunks)]))


def _face_pair_chunks(k: PartGeometry, i: PartGeometry, s: RelationSettings, delta: float,
                      chunk: int):
    """The pairs of `_face_pairs`, in chunks of at most `chunk` candidates."""
    m = max(s.clearance, s.overlap_depth)
    reach_k, reach_i = _in_plane(k)[1], _in_plane(i)[1]
    # k's faces swept over the slab [-overlap_depth, clearance] along their normals (with a
    # margin of float noise): i's face must reach into that prism. `_near_pairs` keeps a pair
    # f, g beyond k's edges by up to delta (reach_k[f] + reach_i[g]) (as far as `thin_pairs`
    # keeps a pair whose clip may collapse to a point), so each side's boxes are grown by its
    # share: two boxes meet wherever i's face comes that close to k's prism. At most by `span`,
    # which already covers both parts (an infinite reach keeps all of the other part's faces)
    span = (np.maximum(k.hi, i.hi) - np.minimum(k.lo, i.lo)).max() + m
    grow_k = np.minimum(delta * reach_k, span)[:, None]
    grow_i = np.minimum(delta * reach_i, span)[:, None]
    lo_k, hi_k = _slab_box(k, s)
    lo_k, hi_k = lo_k - grow_k, hi_k + grow_k
    lo_i, hi_i = i.tri.min(axis=1) - grow_i, i.tri.max(axis=1) + grow_i
    # the faces whose boxes meet the other side's boxes at all
    fk = np.flatnonzero(np.all((lo_k <= hi_i.max(axis=0)) & (hi_k >= lo_i.min(axis=0)), axis=1))
    gi = np.flatnonzero(np.all((lo_i <= hi_k.max(axis=0)) & (hi_i >= lo_k.min(axis=0)), axis=1))
    # only faces whose normals may oppose within the contact angle: leaf pairs whose normal
    # cones cannot are dropped before their faces are paired
    wide = np.pi - np.radians(s.contact_angle)
    cosmax = -np.cos(np.radians(s.contact_angle))
    for ca, cb in _pair_chunks(lo_k[fk], hi_k[fk], lo_i[gi], hi_i[gi], chunk,
                               normals=(k.normal[fk], i.normal[gi], wide)):
        A, B = fk[ca], gi[cb]
        keep = np.einsum("nk,nk->n", k.normal[A], i.normal[B]) < cosmax
        yield A[keep], B[keep]


def _near_pairs(
    k: PartGeometry, i: PartGeometry, A: np.ndarray, B: np.ndarray, s: RelationSettings,
    delta: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (A, B) of faces of k and i that may touch: i's face within reach of k's in its
    plane (`thin_pairs`) and reaching the slab above it."""
    edges, reach_k, _ = _in_plane(k)
    _, reach_i, corners = _in_plane(i)
    # i's face seen in the plane of k's: beyond one of k's edges by more than either face's
    # reach, the pair is apart for `thin_pairs` too, without projecting it (d[n, v, c]: i's
    # corner v against k's edge c)
    d = corners[B] @ edges[A]
    top = np.maximum(np.maximum(d[:, 0], d[:, 1]), d[:, 2])  # (n, 3): the most over corners
    apart = top < -(delta * (reach_k[A] + reach_i[B]))[:, None]
    keep = ~(apart[:, 0] | apart[:, 1] | apart[:, 2])
    A, B = A[keep], B[keep]
    # i's face must reach the slab [-overlap_depth, clearance] above k's face plane: the
    # heights computed as the clip's gap is bounded by the same limits (a face exactly at the
    # clearance stays or goes as it always did)
    h = (
        np.einsum("nvk,nk->nv", i.tri[B], k.normal[A])
        - np.einsum("nk,nk->n", k.tri[A, 0], k.normal[A])[:, None]
    )
    keep = (h.max(axis=1) >= -s.overlap_depth) & (h.min(axis=1) <= s.clearance)
    return A[keep], B[keep]


def _slab_box(part: PartGeometry, s: RelationSettings) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (m, 3) lo and hi of each face swept from -overlap_depth to clearance along its
    normal, grown by depth_eps (cached): where a face of another part must reach to touch it."""
    key = ("slab", s.overlap_depth, s.clearance, s.depth_eps)
    if key not in part.cache:
        a, b = -s.overlap_depth * part.normal, s.clearance * part.normal
        part.cache[key] = (part.tri.min(axis=1) + np.minimum(a, b) - s.depth_eps,
                           part.tri.max(axis=1) + np.maximum(a, b) + s.depth_eps)
    return part.cache[key]
