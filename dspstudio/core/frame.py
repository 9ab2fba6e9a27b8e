"""The product's own frame and each fastener's own axis, from geometry (METHOD section 3).

Directions d1..d6 are the axes of the product's frame, not of the CAD file: a file exported
turned plans the same. The frame is voted by the faces of the product weighted by area (its
flat faces dominate: plates, housings, the base), refined over the faces parallel to the
winning normals, and then named after the file's axes it lies closest to, so a product already
aligned with its file keeps exactly the file's frame (and its results, bit for bit).

A fastener (a screw or bolt) also leaves along its own axis: the axis of revolution of its
solid (the distinct axis of its second moment of volume), refined as the direction orthogonal
to its shank's side facets. An axis within `axis_snap` of a frame axis is that frame axis.

Frames are (3, 3) float rows: the frame's x, y, z axes in file coordinates, so product-frame
coordinates are `vertices @ frame.T` and a product-frame vector v is `frame.T @ v` in the file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from itertools import permutations, product

import numpy as np


@dataclass(frozen=True)
class FrameSettings:
    """Tolerances of the product frame and the fastener axes (stored with the relations).

    vote_faces : largest faces (by area) that vote for the frame's directions
    vote_angle : degrees; normals within this of a direction (either sign) count for it, and
                 its refined value is their area-weighted mean (CAD flat faces are exact)
    snap_angle : degrees; a frame within this of the file's own is the file's own, exactly
    axis_snap  : degrees; a fastener axis within this of a frame axis is that frame axis
    side_angle : degrees; facets whose normals lie within this of the plane orthogonal to a
                 fastener's rough axis are its shank's sides, which refine the axis
    grid_decimals : vertices turned onto the frame are rounded to this many decimals of a metre
                 (9: 1 nm), so the rotation's float noise cannot tip an exact contact
    """

    vote_faces: int = 20_000
    vote_angle: float = 0.05
    snap_angle: float = 1e-4
    axis_snap: float = 0.5
    side_angle: float = 10.0
    grid_decimals: int = 9

    def as_dict(self) -> dict:
        return asdict(self)


def _normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (m, 3) and areas (m,) of the faces of one mesh (zero-area faces dropped)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    p0 = v[f[:, 0]]
    a, b = v[f[:, 1]] - p0, v[f[:, 2]] - p0
    # the cross product as np.cross computes it (the same floats), without its copies
    cr = np.empty_like(a)
    cr[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    cr[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    cr[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    area = np.linalg.norm(cr, axis=1)
    keep = area > 0
    return cr[keep] / area[keep, None], 0.5 * area[keep]


def _largest(w: np.ndarray, count: int) -> np.ndarray:
    """The indices of the `count` largest of w, largest first, ties in index order: the
    first `count` of a stable argsort of -w, without sorting all of w."""
    if len(w) <= count:
        return np.argsort(-w, kind="stable")
    cut = np.partition(w, len(w) - count)[len(w) - count]  # the count-th largest
    pick = np.flatnonzero(w >= cut)  # every one above it and all its ties, in index order
    return pick[np.argsort(-w[pick], kind="stable")[:count]]


def _unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What np.unique(a, axis=0, return_index=True, return_inverse=True) gives of a float
    (n, 3) array without NaN (the first index of each distinct row, rows in lexicographic
    order, and each row's group), by a stable lexsort instead of a sort of structured rows."""
    order = np.lexsort((a[:, 2], a[:, 1], a[:, 0]))
    s = a[order]
    new = np.ones(len(a), dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    group = np.empty(len(a), dtype=np.int64)
    group[order] = np.cumsum(new) - 1
    return order[new], group


def _vote(n: np.ndarray, w: np.ndarray, cand: np.ndarray, cos_tol: float) -> np.ndarray:
    """(c,) float: area of the faces whose normals lie within the angle of each candidate."""
    out = np.zeros(len(cand))
    for a in range(0, len(cand), 64):
        out[a : a + 64] = ((np.abs(cand[a : a + 64] @ n.T) >= cos_tol) * w).sum(axis=1)
    return out


def _refine(n: np.ndarray, w: np.ndarray, c: np.ndarray, cos_tol: float) -> np.ndarray:
    """The area-weighted mean of the normals within the angle of c, signs folded onto c."""
    d = n @ c
    sel = np.abs(d) >= cos_tol
    m = ((np.sign(d[sel]) * w[sel])[:, None] * n[sel]).sum(axis=0)
    norm = np.linalg.norm(m)
    return m / norm if norm > 0 else c


def product_frame(meshes: list[tuple[np.ndarray, np.ndarray]], settings: FrameSettings | None = None
                  ) -> np.ndarray:
    """(3, 3) float rows: the product's own x, y, z axes in file coordinates.

    meshes : (vertices (n, 3) float, faces (m, 3) int) of the parts. The two directions most
    faces (by area) are normal to, orthogonal to each other, and their cross product; named
    after the file axes they lie closest to; the identity when that is within `snap_angle`.
    """
    s = settings or FrameSettings()
    parts = [_normals(v, f) for v, f in meshes if len(f)]
    if not parts:
        return np.eye(3)
    n = np.concatenate([p[0] for p in parts])
    w = np.concatenate([p[1] for p in parts])
    if len(n) > s.vote_faces:
        top = _largest(w, s.vote_faces)
        n, w = n[top], w[top]
    cos_tol = np.cos(np.radians(s.vote_angle))
    # candidates: the normals (signs folded) carrying most area, then an exact vote over them
    big = np.argmax(np.abs(n), axis=1)
    fold = n * np.sign(n[np.arange(len(n)), big])[:, None]
    first, group = _unique_rows(np.round(fold * 1e4))
    area = np.bincount(group.reshape(-1), weights=w, minlength=len(first))
    cand = fold[first[np.argsort(-area, kind="stable")[:64]]]
    score = _vote(n, w, cand, cos_tol)
    c1 = _refine(n, w, cand[int(np.argmax(score))], cos_tol)
    ortho = np.abs(cand @ c1) <= np.sin(np.radians(max(s.vote_angle, 1.0)))
    if ortho.any():
        pick = np.flatnonzero(ortho)[int(np.argmax(score[ortho]))]
        c2 = _refine(n, w, cand[pick], cos_tol)
    else:  # no flat face across the first: the widest spread of the product across it
        v = np.concatenate([np.asarray(m[0], dtype=float) for m in meshes])
        v = v - v.mean(axis=0)
        v = v - np.outer(v @ c1, c1)
        c2 = np.linalg.eigh(v.T @ v)[1][:, -1]
    c2 = c2 - (c2 @ c1) * c1
    c2 /= np.linalg.norm(c2)
    F = np.array([c1, c2, np.cross(c1, c2)])
    return _closest_to_file(F, np.radians(s.snap_angle))


def _closest_to_file(F: np.ndarray, snap: float) -> np.ndarray:
    """The rotation among F's axes (permuted, signs flipped, right-handed) nearest the file's
    frame; the identity when within `snap` radians of it."""
    best, best_tr = F, -np.inf
    for perm in permutations(range(3)):
        for signs in product((1.0, -1.0), repeat=3):
            R = np.asarray(signs)[:, None] * F[list(perm)]
            if np.linalg.det(R) < 0:
                continue
            tr = np.trace(R)
            if tr > best_tr + 1e-12:
                best, best_tr = R, tr
    angle = np.arccos(np.clip((best_tr - 1) / 2, -1.0, 1.0))
    return np.eye(3) if angle <= snap else best


def fastener_axis(vertices: np.ndarray, faces: np.ndarray, settings: FrameSettings | None = None
                  ) -> np.ndarray:
    """(3,) float unit: the axis of revolution of a fastener's solid (in the mesh's frame).

    The eigenvector of the second moment of volume whose eigenvalue is farthest from the other
    two, refined as the direction most orthogonal to the side facets around it. Its sign points
    to the wider end (the head) where there is one, else to the positive side of its largest
    component.
    """
    s = settings or FrameSettings()
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    ref = v.mean(axis=0)
    t = tri - ref
    vol6 = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    if abs(vol6.sum()) > 0:
        # second moment of each tetrahedron (ref, a, b, c): vol / 20 (sum p p^T + s s^T)
        ssum = t.sum(axis=1)
        M = np.einsum("i,ivj,ivk->jk", vol6, t, t) + np.einsum("i,ij,ik->jk", vol6, ssum, ssum)
        M /= 120.0
        com = (vol6[:, None] * ssum).sum(axis=0) / (4.0 * vol6.sum())
        M = M / (vol6.sum() / 6.0) - np.outer(com, com)
    else:
        d = v - ref
        M = d.T @ d / max(len(d), 1)
    lam, vec = np.linalg.eigh(M)
    gap = [min(abs(lam[a] - lam[b]) for b in range(3) if b != a) for a in range(3)]
    u = vec[:, int(np.argmax(gap))]
    n, w = _normals(v, f)
    side = np.abs(n @ u) <= np.sin(np.radians(s.side_angle))
    if side.sum() >= 3:
        T = (w[side, None] * n[side]).T @ n[side]
        u2 = np.linalg.eigh(T)[1][:, 0]
        if abs(u2 @ u) > np.cos(np.radians(2 * s.side_angle)):
            u = u2
    u = u / np.linalg.norm(u)
    head = _head_sign(v, u)
    if head == 0:
        head = 1 if u[int(np.argmax(np.abs(u)))] > 0 else -1
    return u * head


def _head_sign(v: np.ndarray, u: np.ndarray, share: float = 0.15, ratio: float = 1.2) -> int:
    """+1 / -1: the end along u where the part is wider (its head), 0 when neither is."""
    t = v @ u
    lo, hi = t.min(), t.max()
    radial = v - np.outer(t, u)
    centre = radial.mean(axis=0)
    r = np.linalg.norm(radial - centre, axis=1)
    cut = share * (hi - lo)
    r_lo, r_hi = r[t <= lo + cut].max(), r[t >= hi - cut].max()
    if r_hi > ratio * r_lo:
        return 1
    if r_lo > ratio * r_hi:
        return -1
    return 0


def snap_axis(u: np.ndarray, settings: FrameSettings | None = None) -> int:
    """The frame axis (0, 1, 2) within `axis_snap` of u, or -1 (an oblique axis)."""
    s = settings or FrameSettings()
    a = int(np.argmax(np.abs(u)))
    return a if abs(u[a]) >= np.cos(np.radians(s.axis_snap)) else -1


def axis_frame(u: np.ndarray) -> np.ndarray:
    """(3, 3) float rows: a right-handed frame whose z axis is the unit vector u."""
    u = np.asarray(u, dtype=float)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(helper, u)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(u, e1), u])
