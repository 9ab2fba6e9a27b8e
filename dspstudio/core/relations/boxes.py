"""The box hierarchy of the narrow phase: faces in Morton-ordered leaves of `LEAF`, leaf boxes
swept along a direction, and the face pairs whose boxes meet, in chunks.
"""

from __future__ import annotations

import numpy as np

LEAF = 16  # faces per leaf of the box hierarchy of `_pair_chunks`


# _SPREAD[D][x]: the 8 bits of x moved to every D-th bit (bit b to bit b * D), for Morton codes
_SPREAD = {D: np.array([sum(((x >> b) & 1) << (b * D) for b in range(8)) for x in range(256)],
                       dtype=np.int64) for D in (1, 2, 3)}


def _leaves(lo: np.ndarray, hi: np.ndarray, normal: np.ndarray | None = None):
    """Boxes (n, d) grouped into leaves of LEAF neighbours: a one-level box hierarchy.

    Faces are ordered by the axis their normal leans most along (with `normal` (n, 3): faces of
    one leaf face one way), by size class (a few large faces do not swell the boxes of many
    small ones), then along a Morton curve through their centres over the finite coordinates.
    Returns (faces (L, LEAF) int, -1 where a leaf is short; leaf boxes lo (L, d), hi (L, d);
    normal cones (L, 3) unit axes and (L,) radii in radians, or None without `normal`).
    """
    n, d = lo.shape
    fin = [c for c in range(d) if np.isfinite(lo[:, c]).all() and np.isfinite(hi[:, c]).all()]
    cen = 0.5 * (lo[:, fin] + hi[:, fin])
    ext = (hi[:, fin] - lo[:, fin]).max(axis=1)
    span = np.maximum(cen.max(axis=0) - cen.min(axis=0), 1e-300)
    bits = max(1, 30 // max(len(fin), 1))
    q = ((cen - cen.min(axis=0)) / span * ((1 << bits) - 1)).astype(np.int64)
    # the Morton code: bit b of coordinate c goes to bit b * D + (D - 1 - c), D coordinates
    D = len(fin)
    code = np.zeros(n, np.int64)
    for c in range(D):
        for j in range(0, bits, 8):  # a byte at a time, its bits spread by a table
            byte = (q[:, c] >> j) & 255
            code |= _SPREAD[D][byte] << (j * D + D - 1 - c)
    med = max(float(np.median(ext)), 1e-300)
    cls = np.clip(np.floor(np.log2(np.maximum(ext, 1e-300) / med) / 2), 0, 3).astype(np.int64)
    side = np.zeros(n, np.int64)
    if normal is not None:
        a = np.abs(normal).argmax(axis=1)
        side = 2 * a + (normal[np.arange(n), a] < 0)
    order = np.lexsort((code, cls, side))
    start = np.arange(0, n, LEAF)
    faces = np.full((len(start), LEAF), -1, np.int64)
    r = np.arange(n)
    faces[r // LEAF, r % LEAF] = order
    llo = np.minimum.reduceat(lo[order], start, axis=0)
    lhi = np.maximum.reduceat(hi[order], start, axis=0)
    if normal is None:
        return faces, llo, lhi, None
    axis = np.add.reduceat(normal[order], start, axis=0)
    size = np.linalg.norm(axis, axis=1)
    axis = axis / np.where(size > 0, size, 1.0)[:, None]
    cos = np.einsum("nk,nk->n", normal[order], np.repeat(axis, np.diff(np.r_[start, n]), axis=0))
    radius = np.maximum.reduceat(np.arccos(np.clip(cos, -1.0, 1.0)), start)
    radius = np.where(size > 0, radius, np.pi)
    return faces, llo, lhi, (axis, radius)


def _pair_chunks(
    lo_a: np.ndarray,
    hi_a: np.ndarray,
    lo_b: np.ndarray,
    hi_b: np.ndarray,
    chunk: int,
    normals: tuple[np.ndarray, np.ndarray, float] | None = None,
    rank: int | None = None,
):
    """Chunks (ia, ib) of the index pairs of boxes that overlap: lo/hi (n, k), coordinate 0
    finite. Every overlapping pair comes once, in some chunk.

    The boxes of each side are grouped in leaves of neighbours (`_leaves`), the leaves paired by
    `_sweep_pairs`, and the faces of paired leaves tested box against box: cost follows the
    overlaps, not the products of the face counts. normals : (normal_a, normal_b, angle), only
    pairs whose normals may be more than `angle` radians apart are wanted (leaf pairs whose
    normal cones cannot be are dropped; the caller tests the pairs). rank : a coordinate; leaf
    pairs come by their overlap across it (the narrowest of the other coordinates, by powers of
    two, widest first), then in decreasing hi_b - lo_a along it (the likeliest to block first),
    in chunks growing from 1024 candidate pairs to `chunk`.
    """
    na, nb = len(lo_a), len(lo_b)
    if na == 0 or nb == 0:
        return
    if na * nb <= 4 * LEAF * LEAF:
        yield _sweep_pairs(lo_a, hi_a, lo_b, hi_b, chunk)
        return
    ga, la, ha, ca = _leaves(lo_a, hi_a, None if normals is None else normals[0])
    gb, lb, hb, cb = _leaves(lo_b, hi_b, None if normals is None else normals[1])
    pa, pb = _sweep_pairs(la, ha, lb, hb, max(1, chunk))
    if normals is not None:
        cos = np.clip(np.einsum("nk,nk->n", ca[0][pa], cb[0][pb]), -1.0, 1.0)
        reach = np.arccos(cos) + ca[1][pa] + cb[1][pb]
        keep = reach > normals[2] - 1e-6  # a safe margin over the rounding of the cones
        pa, pb = pa[keep], pb[keep]
    if rank is not None:
        # the widest overlaps across `rank` first (a wall behind a wall blocks at once, where
        # the slivers of a fine tessellation overlap too thinly), then the farthest ahead
        wide = np.full(len(pa), np.inf)
        for c in range(la.shape[1]):
            if c != rank:
                ov = np.minimum(ha[pa, c], hb[pb, c]) - np.maximum(la[pa, c], lb[pb, c])
                wide = np.minimum(wide, ov)
        order = np.lexsort((la[pa, rank] - hb[pb, rank], -np.floor(np.log2(np.maximum(
            wide, 1e-300)))))
        pa, pb = pa[order], pb[order]
    # each leaf's boxes side by side (a short leaf's spare slots get an empty box, which meets
    # nothing: coordinate 0 is finite), tested LEAF x LEAF per leaf pair by broadcasting
    la_f, ha_f = _leaf_boxes(lo_a, hi_a, ga)
    lb_f, hb_f = _leaf_boxes(lo_b, hi_b, gb)
    start, size = 0, 1024 if rank is not None else chunk
    while start < len(pa):
        step = max(1, size // (LEAF * LEAF))
        qa, qb = pa[start : start + step], pb[start : start + step]
        start += step
        size = min(size * 8, chunk)
        ok = np.ones((len(qa), LEAF, LEAF), dtype=bool)
        for c in range(len(la_f)):
            ok &= la_f[c][qa][:, :, None] <= hb_f[c][qb][:, None, :]
            ok &= lb_f[c][qb][:, None, :] <= ha_f[c][qa][:, :, None]
        p, ja, jb = np.nonzero(ok)  # by leaf pair, then a's slot, then b's
        if len(p):
            yield ga[qa[p], ja], gb[qb[p], jb]


def _leaf_boxes(lo: np.ndarray, hi: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (d, L, LEAF) of the faces of each leaf (`_leaves`), coordinate by coordinate,
    empty (lo inf, hi -inf) in the spare slots of a short leaf."""
    d = lo.shape[1]
    lo = np.concatenate([lo, np.full((1, d), np.inf)])  # the spare slots' index -1: this row
    hi = np.concatenate([hi, np.full((1, d), -np.inf)])
    return lo.T[:, faces], hi.T[:, faces]


def _tri_pairs(
    lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray, chunk: int
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (ia, ib) of boxes that overlap (`_pair_chunks`), sorted by (ia, ib)."""
    empty = np.zeros(0, np.int64)
    parts = list(_pair_chunks(lo_a, hi_a, lo_b, hi_b, chunk))
    ia = np.concatenate([empty, *(p[0] for p in parts)])
    ib = np.concatenate([empty, *(p[1] for p in parts)])
    order = np.lexsort((ib, ia))
    return ia[order], ib[order]


def _sweep_pairs(
    lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray, chunk: int
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (ia, ib) of boxes that overlap: lo/hi (n, k), coordinate 0 finite.

    Sort and sweep on coordinate 0 (pairs where b starts within a, and where a starts within
    b), then the full test on the candidates, `chunk` at a time: cost follows the overlaps.
    """
    na, nb = len(lo_a), len(lo_b)
    empty = np.zeros(0, np.int64)
    if na == 0 or nb == 0:
        return empty, empty
    out_a, out_b = [], []
    for la, ha, lb, hb, swap in ((lo_a, hi_a, lo_b, hi_b, False), (lo_b, hi_b, lo_a, hi_a, True)):
        order = np.argsort(lb[:, 0], kind="stable")
        key = lb[order, 0]
        # b starts within [la, ha] (first pass, ties included) or strictly after la (second)
        start = np.searchsorted(key, la[:, 0], side="right" if swap else "left")
        stop = np.searchsorted(key, ha[:, 0], side="right")
        count = np.maximum(stop - start, 0)
        ends = np.cumsum(count)
        first = 0
        while first < len(la):
            base = ends[first - 1] if first else 0
            last = int(np.searchsorted(ends, base + chunk, side="right"))
            last = max(last, first + 1)
            c = count[first:last]
            ia = np.repeat(np.arange(first, last), c)
            off = np.arange(len(ia)) - np.repeat(np.cumsum(c) - c, c)
            ib = order[np.repeat(start[first:last], c) + off]
            ok = np.all((la[ia] <= hb[ib]) & (lb[ib] <= ha[ia]), axis=1)
            ia, ib = ia[ok], ib[ok]
            out_a.append(ib if swap else ia)
            out_b.append(ia if swap else ib)
            first = last
    return np.concatenate(out_a), np.concatenate(out_b)
