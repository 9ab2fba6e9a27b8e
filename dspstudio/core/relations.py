"""Relation matrices of an assembly (METHOD section 2): IF, CF, CS and CT from triangle meshes.

Interference-free (IF), exact over the whole sweep. Part k translating along d collides with
part i when a face of k looking forward (normal . d > 0) sees, in the projection onto the plane
orthogonal to d, a face of i looking backward (normal . d < 0) that lies ahead of it. Both faces
are planar, so over the overlap of their projections (a convex polygon, clipped exactly) the
depth difference is linear and its extremes are at the polygon's vertices. A face pair blocks when
the overlap has a width above `lateral_tol` (touching edges and sliding faces do not block) and
the face of i is ahead of the face of k (or touches it). A face of i entered behind k's front
face (an overlap already in the assembled state, up to `overlap_depth` deep) blocks only where
the overlap grows: where no other face of either part lies between the two along the motion
(a screw pressed sideways into its thread), not where one does (stacked thin parts, a screw
sliding out of its tapped hole). No sampled steps: a thin part cannot be jumped over.

Tolerances follow the meshes: each face carries the chord error of the curved surface it
tessellates (`chord_errors`, from the angles between neighbouring facets and their widths), and
an overlap between two facets no wider than their summed errors is tessellation, not material
(a 24-gon boss in a 26-gon hole overlaps it by the chord error along its facets, and more
where an exporter twisted the tessellation). Flat faces away from curved ones are exact.

Constraint-free (CF), 12 small moves of size `clearance`. Contacts are face pairs with opposing
normals whose projections onto the plane of k's face overlap where the gap between them is
within [-overlap_depth, clearance]. A move blocks when at a vertex of such a contact polygon the
move pushes k's surface into i's (less the gap where there is one) by more than `move_tol`.
The surface normal there is interpolated from the corners of the facet over smooth (curved)
surfaces and is the facet normal on flat ones, so a tessellated cylinder turns in its tessellated
hole as the true one does, while a plate tipping on a plate is blocked.

Indexing everywhere: `M[j, i, k]` = part k moving relative to part i.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from dspstudio.core.parallel import default_workers, run_chunks
from dspstudio.progress import Progress

DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")  # the axes of the product's frame: IF rows
DIRECTION_VECTORS = np.array(  # (6, 3) float, the unit vector of each of DIRECTIONS
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
MOVES = (*DIRECTIONS, "+rx", "-rx", "+ry", "-ry", "+rz", "-rz")


@dataclass(frozen=True)
class RelationSettings:
    """Tolerances and defaults of the relation analysis (lengths in metres); stored with results.

    clearance     : delta of the CF moves (METHOD: 0.1 mm)
    overlap_depth : an overlap shallower than this along a motion is part of the assembled state
                    (threads modelled into tapped holes, press fits: 0.2 to 0.6 mm in real CAD)
    lateral_tol   : projected overlaps thinner than this are edges, not areas (float noise of CAD)
    overlap_width : a modelled overlap narrower than this across the motion is tessellation (a
                    polygonal pin poking out of its polygonal hole by the chord error), not a
                    thread or press fit, and does not block
    move_tol      : a CF move blocks where it pushes k's surface into i's by more than this
    crease_angle  : degrees; faces meeting at a smaller angle are facets of one curved surface,
                    whose normal is interpolated across them (so a tessellated cylinder turns
                    freely in its hole, as the true one does); larger angles are real edges
    contact_angle : degrees; faces whose normals oppose within this angle can be in contact
    normal_eps    : faces with |normal . d| below this are parallel to d (they cannot block it)
    depth_eps     : depths closer than this are equal (coplanar faces touch; float noise of CAD)
    vertex_merge  : vertices that round to one point of this grid are one corner (split meshes)
    chunk_pairs   : triangle pairs handled in one vectorised batch (memory bound)
    mesh_tolerance: tolerances follow each mesh's own chord error (below); False gives the fixed
                    tolerances alone (the analysis before per-mesh errors, kept for comparison)
    chord_angle   : degrees; faces meeting at a smaller angle are facets of one curved surface
                    for the chord error (above the crease angle: a coarse 12-gon tessellated with
                    a twist meets at up to 45 degrees; a hexagon's 60 degree edges are real)
    chord_share   : a CF move may push one tessellated curved surface into another by their
                    chord errors, but by at most this share of the clearance (a pin tipping or
                    moving sideways in its bore pushes by more and still blocks)
    """

    clearance: float = 1e-4
    overlap_depth: float = 1e-3
    lateral_tol: float = 1e-5
    overlap_width: float = 5e-5
    move_tol: float = 1e-6
    crease_angle: float = 40.0
    contact_angle: float = 45.0
    normal_eps: float = 1e-3
    depth_eps: float = 1e-9
    vertex_merge: float = 1e-9
    chunk_pairs: int = 200_000
    mesh_tolerance: bool = True
    chord_angle: float = 50.0
    chord_share: float = 0.2

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class PartGeometry:
    """What the analysis needs of one part.

    tri    : (m, 3, 3) float, triangles in the product frame (metres)
    normal : (m, 3) float, unit outward normals
    lo, hi : (3,) float, bounding box
    com    : (3,) float, centre of mass
    rmax   : (3,) float, largest distance of a vertex from the axis through com parallel to x/y/z
    corner_normal : (m, 3, 3) float, the surface normal at each corner of each face, averaged over
                    the faces around the vertex that meet it within the crease angle
    chord  : (m,) float, each face's chord error: how far it may lie from the curved surface it
             tessellates, or from the curved edge that bounds it (see `chord_errors`); 0 on flat
             faces away from curved surfaces
    """

    tri: np.ndarray
    normal: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    com: np.ndarray
    rmax: np.ndarray
    corner_normal: np.ndarray
    chord: np.ndarray
    cache: dict = field(default_factory=dict, repr=False, compare=False)


def part_geometry(
    vertices: np.ndarray, faces: np.ndarray, settings: RelationSettings | None = None
) -> PartGeometry:
    """Triangles, normals, box, centre of mass, rotation radii and chord errors of one mesh.

    vertices : (n, 3) float, faces : (m, 3) int. Zero-area faces are dropped.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    cr = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cr, axis=1)
    keep = area2 > 0
    f, tri, cr, area2 = f[keep], tri[keep], cr[keep], area2[keep]
    normal = cr / area2[:, None]
    s = settings or RelationSettings()
    # corners meet by position, not by index: meshes with split vertices still share normals
    _, same = np.unique(np.round(v / s.vertex_merge), axis=0, return_inverse=True)
    corners = same.reshape(-1)[f]
    corner = corner_normals(corners, normal, _corner_angles(tri), s.crease_angle)
    chord = np.zeros(len(tri))
    if s.mesh_tolerance:
        # a face is as far off as the worst curved surface at its corners: a flat face bounded
        # by a tessellated circle (a plate around its hole) is off by that circle's error
        at_vertex = np.zeros(int(corners.max()) + 1 if len(corners) else 0)
        own = chord_errors(tri, normal, corners, s.chord_angle)
        np.maximum.at(at_vertex, corners.reshape(-1), np.repeat(own, 3))
        chord = at_vertex[corners].max(axis=1)
    # centre of mass of the solid: signed tetrahedra against the centroid of the vertices
    ref = v.mean(axis=0)
    t = tri - ref
    vol6 = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    vol = vol6.sum()
    if abs(vol) > 0:
        com = ref + (vol6[:, None] * t.sum(axis=1)).sum(axis=0) / (4.0 * vol)
    else:
        com = ref
    d = v - com
    rmax = np.array(
        [
            np.sqrt((d[:, 1] ** 2 + d[:, 2] ** 2).max()),
            np.sqrt((d[:, 0] ** 2 + d[:, 2] ** 2).max()),
            np.sqrt((d[:, 0] ** 2 + d[:, 1] ** 2).max()),
        ]
    )
    return PartGeometry(tri, normal, v.min(axis=0), v.max(axis=0), com, rmax, corner, chord)


def chord_errors(
    tri: np.ndarray, normal: np.ndarray, corners: np.ndarray, chord_angle: float
) -> np.ndarray:
    """(m,) float: the chord error of each face of a tessellated surface, from its own mesh.

    Two faces meeting along an edge at an angle theta below `chord_angle` are facets of one
    curved surface; seen across the edge they are chords of an arc that turns by theta, so the
    narrower of the two (height h over the edge) lies inside the arc by its sagitta
    r (1 - cos(theta / 2)) = (h / 2) tan(theta / 4). A face's error is the largest of its edges';
    faces between flat neighbours get 0. A regular n-gon prism of circumradius r gives
    r (1 - cos(pi / n)) on its side faces; a long flat face tangent to an arc gets the arc's.

    tri : (m, 3, 3) float, normal : (m, 3) float unit, corners : (m, 3) int vertex ids (merged
    by position).
    """
    m = len(tri)
    out = np.zeros(m)
    if m == 0:
        return out
    a, b = corners, np.roll(corners, -1, axis=1)  # edge c runs from corner c to corner c + 1
    key = np.sort(np.stack([a, b], axis=2).reshape(-1, 2), axis=1)
    length = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2).reshape(-1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    height = np.divide(np.repeat(area2, 3), length, out=np.zeros(3 * m), where=length > 0)
    face = np.repeat(np.arange(m), 3)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    pair = np.nonzero((ks[1:] == ks[:-1]).all(axis=1))[0]  # consecutive equal edges: neighbours
    e0, e1 = order[pair], order[pair + 1]
    f0, f1 = face[e0], face[e1]
    cosang = np.clip(np.einsum("ij,ij->i", normal[f0], normal[f1]), -1.0, 1.0)
    theta = np.arccos(cosang)
    curved = (theta > 0) & (theta < np.radians(chord_angle))
    sag = np.where(curved, 0.5 * np.minimum(height[e0], height[e1]) * np.tan(theta / 4), 0.0)
    np.maximum.at(out, f0, sag)
    np.maximum.at(out, f1, sag)
    return out


def pair_tolerance(chord_a: np.ndarray, chord_b: np.ndarray) -> np.ndarray:
    """(n,) float: how far two facets may overlap by tessellation alone: the sum of their chord
    errors where both tessellate curved surfaces, else 0 (a flat face is exact, so an overlap
    with it is real)."""
    return np.where(np.minimum(chord_a, chord_b) > 0, chord_a + chord_b, 0.0)


def _corner_angles(tri: np.ndarray) -> np.ndarray:
    """(m, 3) float: the angle of each triangle (m, 3, 3) at each of its corners."""
    out = np.empty(tri.shape[:2])
    for c in range(3):
        a = tri[:, (c + 1) % 3] - tri[:, c]
        b = tri[:, (c + 2) % 3] - tri[:, c]
        cosang = np.einsum("ij,ij->i", a, b) / (
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        )
        out[:, c] = np.arccos(np.clip(cosang, -1.0, 1.0))
    return out


FAN_DEGREE = 48  # faces at one vertex beyond which its normals are grouped (a fan's centre)


def corner_normals(
    faces: np.ndarray, normal: np.ndarray, angle: np.ndarray, crease_angle: float
) -> np.ndarray:
    """(m, 3, 3) float: per face corner, the mean normal of the faces at that vertex whose normals
    are within crease_angle degrees of this face's normal, weighted by their angles there.

    Every pair of faces at a vertex is compared, except at vertices of more than FAN_DEGREE
    faces (the centre of a finely tessellated circle: 1,250 faces, 1.5 million pairs), where
    faces of equal normals (to 1e-9) are compared once as a group: linear, not quadratic.

    faces : (m, 3) int, normal : (m, 3) float unit, angle : (m, 3) float corner angles.
    """
    m = len(faces)
    cv = faces.reshape(-1)
    cf = np.repeat(np.arange(m), 3)
    order = np.argsort(cv, kind="stable")
    sv, sf = cv[order], cf[order]
    start = np.r_[0, np.nonzero(np.diff(sv))[0] + 1]
    size = np.diff(np.r_[start, len(sv)])
    wa = angle.reshape(-1)[order]
    cos_min = np.cos(np.radians(crease_angle))
    acc = np.zeros((len(sv), 3))
    fan = size > FAN_DEGREE
    small = np.repeat(~fan, size)  # corners at ordinary vertices: every pair, as always
    gs = np.repeat(start[~fan], size[~fan])
    gz = np.repeat(size[~fan], size[~fan])
    at = np.flatnonzero(small)
    own = np.repeat(at, gz)
    offs = np.arange(len(own)) - np.repeat(np.cumsum(gz) - gz, gz)
    other = np.repeat(gs, gz) + offs
    fo, fx = sf[own], sf[other]
    cosang = np.einsum("ij,ij->i", normal[fo], normal[fx])
    w = np.where(cosang >= cos_min, wa[other], 0.0)
    contrib = w[:, None] * normal[fx]
    for c in range(3):  # np.add.at(acc, own, contrib), in the same order, column by column
        acc[:, c] = np.bincount(own, weights=contrib[:, c], minlength=len(acc))
    for a, n in zip(start[fan], size[fan], strict=True):  # a few fan centres per mesh
        idx = np.arange(a, a + n)
        nf = normal[sf[idx]]
        _, first, inv = np.unique(np.round(nf * 1e9), axis=0, return_index=True,
                                  return_inverse=True)
        inv = inv.reshape(-1)
        grouped = np.zeros((len(first), 3))
        np.add.at(grouped, inv, wa[idx][:, None] * nf)
        rep = nf[first]
        near = (rep @ rep.T) >= cos_min
        acc[idx] = (near.astype(float) @ grouped)[inv]
    length = np.linalg.norm(acc, axis=1)
    has = length > 0  # a corner of degenerate faces only gets no normal (a zero vector)
    acc[has] /= length[has, None]
    out = np.empty((3 * m, 3))
    out[order] = acc
    return out.reshape(m, 3, 3)


def _barycentric(T: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(n, M, 3) barycentric coordinates of 2D points Q (n, M, 2) in triangles T (n, 3, 2)."""
    a, b, c = T[:, None, 0], T[:, None, 1], T[:, None, 2]
    v0, v1, v2 = b - a, c - a, Q - a
    den = v0[..., 0] * v1[..., 1] - v1[..., 0] * v0[..., 1]
    den = np.where(den == 0, 1.0, den)
    l1 = (v2[..., 0] * v1[..., 1] - v1[..., 0] * v2[..., 1]) / den
    l2 = (v0[..., 0] * v2[..., 1] - v2[..., 0] * v0[..., 1]) / den
    return np.stack([1 - l1 - l2, l1, l2], axis=-1)


# ----------------------------------------------------------------------------------------------
# vectorised convex clipping in 2D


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


# ----------------------------------------------------------------------------------------------
# interference-free: one ordered pair, one axis direction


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


# ----------------------------------------------------------------------------------------------
# contacts and the 12 small moves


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


# ----------------------------------------------------------------------------------------------
# the whole analysis, split in tasks that a pool or a cluster can run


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


def tolerances(geoms: list[PartGeometry]) -> dict[str, np.ndarray]:
    """The tolerances the analysis derived from the meshes (metres).

    chord_error    : (N,) float, each part's largest face chord error
    pair_tolerance : (N, N) float, the most two parts' facets may overlap by tessellation alone
                     (`pair_tolerance` of their largest errors; each face pair uses its own)
    """
    chord = np.array([float(g.chord.max()) if len(g.chord) else 0.0 for g in geoms])
    pair = pair_tolerance(chord[:, None], chord[None, :])
    np.fill_diagonal(pair, 0.0)
    return {"chord_error": chord, "pair_tolerance": pair}


# ----------------------------------------------------------------------------------------------
# a part's own axis (a fastener's): the same sweeps and moves in a frame whose z is that axis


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
