"""Vectorised convex clipping in 2D: a triangle's projection clipped by another's, the widths
of the overlaps, and the pairs whose overlap cannot reach a width (`thin_pairs`) culled first.
"""

from __future__ import annotations

import numpy as np

from dspstudio.core.relations.geometry import PartGeometry, _corner_angles


def clip_halfplane(
    P: np.ndarray, cnt: np.ndarray, A: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Clip convex polygons by half-planes A . q + b >= 0 (Sutherland-Hodgman, one edge).

    P : (n, M, 2) float polygon vertices (first cnt valid), cnt : (n,) int,
    A : (n, 2) float, b : (n,) float. Returns (n, M', 2), (n,) int.
    """
    if len(P) == 0:
        return P, cnt
    X, Y, cnt = _clip_xy(P[..., 0], P[..., 1], cnt, A[:, 0], A[:, 1], b)
    return np.stack([X, Y], axis=2), cnt


def _clip_xy(X, Y, cnt, ax, ay, b):
    """`clip_halfplane` on the polygons' x and y (n, M) apart: (n, M') x, y and (n,) counts.

    Each vertex is kept if inside, then followed by the edge's crossing if the edge crosses;
    the polygons' left-over slots are 0.
    """
    n, M = X.shape
    rows = np.arange(n)
    valid = np.arange(M)[None, :] < cnt[:, None]
    last = np.maximum(cnt - 1, 0)

    def following(V):  # the next vertex; the last valid one wraps to the first
        W = np.roll(V, -1, axis=1)
        W[rows, last] = V[:, 0]
        return W

    s = X * ax[:, None] + Y * ay[:, None] + b[:, None]
    sn = following(s)
    ins = s >= 0
    emit = valid & ins
    cross = valid & (ins != (sn >= 0))
    t = np.divide(s, s - sn, out=np.zeros_like(s), where=cross)
    mask = np.empty((n, 2 * M), dtype=bool)
    mask[:, 0::2] = emit
    mask[:, 1::2] = cross
    r, c = np.nonzero(mask)  # row by row, in order: where each kept point comes from
    newcnt = np.bincount(r, minlength=n)
    width = max(int(newcnt.max()), 1)
    slot = r * width + (np.arange(len(r)) - (np.cumsum(newcnt) - newcnt)[r])
    out = []
    for V in (X, Y):
        src = np.empty((n, 2 * M))
        src[:, 0::2] = V
        src[:, 1::2] = V + t * (following(V) - V)
        W = np.zeros(n * width)
        W[slot] = src.reshape(-1)[r * (2 * M) + c]
        out.append(W.reshape(n, width))
    return out[0], out[1], newcnt


def clip_triangle(P: np.ndarray, cnt: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip convex polygons (n, M, 2) by triangles T (n, 3, 2) of either orientation."""
    if len(P) == 0:
        return P, cnt
    e1 = T[:, 1] - T[:, 0]
    e2 = T[:, 2] - T[:, 0]
    sgn = np.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    X, Y = np.ascontiguousarray(P[..., 0]), np.ascontiguousarray(P[..., 1])
    for a in range(3):
        p, q = T[:, a], T[:, (a + 1) % 3]
        e = q - p
        A = sgn[:, None] * np.column_stack([-e[:, 1], e[:, 0]])  # inward normal of edge
        b = -np.einsum("nk,nk->n", A, p)
        X, Y, cnt = _clip_xy(X, Y, cnt, np.ascontiguousarray(A[:, 0]),
                             np.ascontiguousarray(A[:, 1]), b)
    return np.stack([X, Y], axis=2), cnt


def polygon_width(P: np.ndarray, cnt: np.ndarray) -> np.ndarray:
    """(n,) float: 2 * area / perimeter of each polygon, about the width of a thin sliver."""
    n, M, _ = P.shape
    if n == 0 or M == 0:
        return np.zeros(n)
    X, Y = np.ascontiguousarray(P[..., 0]), np.ascontiguousarray(P[..., 1])
    idx = np.arange(M)
    valid = idx[None, :] < cnt[:, None]
    nxt = (idx[None, :] + 1) % np.maximum(cnt, 1)[:, None]
    QX, QY = np.take_along_axis(X, nxt, axis=1), np.take_along_axis(Y, nxt, axis=1)
    cr = np.where(valid, X * QY - Y * QX, 0.0)
    dx, dy = QX - X, QY - Y
    ln = np.where(valid, np.sqrt(dx * dx + dy * dy), 0.0)  # as np.linalg.norm sums them
    area = 0.5 * np.abs(cr.sum(axis=1))
    per = ln.sum(axis=1)
    w = np.divide(2 * area, per, out=np.zeros(n), where=per > 0)
    return np.where(cnt >= 3, w, 0.0)


THIN = 0.8  # a pair whose overlap is bounded below this share of a width cannot reach it


def thin_pairs(Ta: np.ndarray, Tb: np.ndarray, width: np.ndarray | float) -> np.ndarray:
    """(n,) bool: pairs of 2D triangles (n, 3, 2) whose clipped overlap (`clip_triangle`) has no
    `polygon_width` above `width`, known without clipping them. Such pairs block nothing.

    A polygon inside both triangles is no wider than their overlap along any axis, here the
    normals of their edges, nor than 2 t, t the Cheeger radius (the largest area / perimeter of
    a convex set inside it) of the parallelogram where the two triangles' narrowest strips
    cross (heights a and b at angle phi: (4 - pi sin phi) t^2 - 2 (a + b) t + a b = 0, Kawohl
    and Lachand-Robert); a pair whose bound is below THIN * width is thin.
    But `polygon_width` of a clip that collapses to about a point is the ratio of two float
    errors, which can be anything (0.6 mm seen); the analysis has always counted those, so a
    thin pair stays when the clip may be that small: when a vertex of one triangle comes within
    `reach` of the other (a polygon of diameter delta inside both lies within delta of a vertex,
    or, between the two edges at a vertex of angle theta, within delta / (2 tan(theta / 2)) of
    it), delta being the largest diameter whose computed width float errors can lift to
    `width` (`noise_diameter`).
    """
    n = len(Ta)
    width = np.broadcast_to(np.asarray(width, dtype=float), (n,))
    ext = np.full(n, np.inf)
    # coordinates column by column: xa[c] is x of Ta's corner c (contiguous, as the loops read)
    xa, ya, xb, yb = ([np.ascontiguousarray(T[:, c, j]) for c in range(3)]
                      for T, j in ((Ta, 0), (Ta, 1), (Tb, 0), (Tb, 1)))
    frames, strips = [], []
    for (x, y), (px, py) in (((xa, ya), (xb, yb)), ((xb, yb), (xa, ya))):  # T, then U
        ex = [x[(c + 1) % 3] - x[c] for c in range(3)]
        ey = [y[(c + 1) % 3] - y[c] for c in range(3)]
        cr = ex[0] * ey[1] - ey[0] * ex[1]
        sgn = np.sign(cr)
        length = [np.hypot(ex[c], ey[c]) for c in range(3)]
        bad = (sgn == 0) | (np.minimum(np.minimum(length[0], length[1]), length[2]) == 0)
        sgn = np.where(bad, 1.0, sgn)
        # the narrowest strip around T: along its longest edge, as high as T over it
        top = np.maximum(np.maximum(length[0], length[1]), length[2])
        top = np.where(bad, 1.0, top)
        first, second = length[0] == top, length[1] == top
        along = (np.where(first, ex[0], np.where(second, ex[1], ex[2])) / top,
                 np.where(first, ey[0], np.where(second, ey[1], ey[2])) / top)
        strips.append((np.abs(cr) / top, along))
        inside = []  # signed distances of U's vertices into T, edge by edge
        for c in range(3):
            ln = np.where(bad, 1.0, length[c])
            ux, uy = -sgn * ey[c] / ln, sgn * ex[c] / ln  # inward unit normal
            o = ux * x[c] + uy * y[c]
            h = ux * x[c - 1] + uy * y[c - 1] - o  # T spans [0, h] along it
            d = [ux * px[v] + uy * py[v] - o for v in range(3)]
            lo = np.minimum(np.minimum(d[0], d[1]), d[2])
            hi = np.maximum(np.maximum(d[0], d[1]), d[2])
            ext = np.minimum(ext, np.minimum(hi, h) - np.maximum(lo, 0.0))
            inside.append(d)
        frames.append((bad, length, [np.minimum(np.minimum(inside[0][v], inside[1][v]),
                                                inside[2][v]) for v in range(3)]))
    (a, (dax, day)), (b, (dbx, dby)) = strips
    sin_phi = np.abs(dax * dby - day * dbx)
    q = 4.0 - np.pi * sin_phi
    t = ((a + b) - np.sqrt(np.maximum((a + b) ** 2 - q * a * b, 0.0))) / q
    thin = np.flatnonzero(np.minimum(ext, 2.0 * t) < THIN * width)
    if not len(thin):
        return np.zeros(n, dtype=bool)
    width = width[thin]
    xa, ya, xb, yb = ([v[thin] for v in w] for w in (xa, ya, xb, yb))
    size = np.abs(xa[0])
    for v in (*xa[1:], *ya, *xb, *yb):
        size = np.maximum(size, np.abs(v))
    delta = noise_diameter(size, width)
    keep = np.zeros(len(thin), dtype=bool)  # degenerate, or a vertex within reach of the other
    # U = Tb (its corners in Ta: frames[0]), then U = Ta; U's own edge lengths from its frame
    for (x, y), (bad, _, inside), (_, length, _) in zip(((xb, yb), (xa, ya)), frames,
                                                        frames[::-1], strict=True):
        keep |= bad[thin]
        fx = [x[(c + 1) % 3] - x[c] for c in range(3)]
        fy = [y[(c + 1) % 3] - y[c] for c in range(3)]
        edge = [v[thin] for v in length]  # np.hypot(fx[c], fy[c]), computed above
        for c in range(3):  # U's vertex c: how far a collapsed overlap there may lie from it
            ax, ay, bx, by = fx[c], fy[c], -fx[c - 1], -fy[c - 1]  # the two edges at vertex c
            cr = np.abs(ax * by - ay * bx)
            dot = ax * bx + ay * by
            den = edge[c] * edge[c - 1] + dot  # cr / tan(theta / 2)
            reach = delta * (1.0 + np.divide(den, 2.0 * cr, out=np.full(len(thin), np.inf),
                                             where=cr > 0))
            keep |= inside[c][thin] >= -reach
    out = np.zeros(n, dtype=bool)
    out[thin[~keep]] = True
    return out


def noise_diameter(C, width):
    """The largest diameter of a clipped polygon whose `polygon_width` float errors could lift
    above `width`, for coordinates up to C in size (the shoelace sum's rounding, by a wide
    margin)."""
    eps = np.finfo(float).eps
    return 1000.0 * eps * C * C / width + 100.0 * eps * C


def _in_plane(part: PartGeometry) -> tuple[np.ndarray, ...]:
    """Per face, cached: (m, 4, 3) the inward unit normals of its edges in its own plane (column
    c: edge c from corner c to c + 1; u . x >= offset inside) over their offsets negated (row
    3: a corner (x, 1) times it gives u . x - offset); (m,) the most `thin_pairs` reaches from a
    corner of the face, in units of `noise_diameter`, in any projection onto a plane within 45
    degrees of its own (angles there are at least sin(45 deg) times as wide):
    1 + 2 / tan(theta_min / 2); and (m, 3, 4) its corners (x, 1)."""
    key = ("in_plane",)
    if key not in part.cache:
        e = np.roll(part.tri, -1, axis=1) - part.tri
        u = np.cross(part.normal[:, None, :], e)  # corners run counter-clockwise about it
        u /= np.linalg.norm(u, axis=2)[..., None]
        off = np.einsum("mck,mck->mc", u, part.tri)
        theta = _corner_angles(part.tri).min(axis=1)
        t = np.tan(theta / 2)
        reach = 1.0 + np.divide(2.0, t, out=np.full(len(t), np.inf), where=t > 0)
        edges = np.concatenate([u.transpose(0, 2, 1), -off[:, None, :]], axis=1)
        corners = np.concatenate([part.tri, np.ones((len(part.tri), 3, 1))], axis=2)
        part.cache[key] = (np.ascontiguousarray(edges), reach, np.ascontiguousarray(corners))
    return part.cache[key]
