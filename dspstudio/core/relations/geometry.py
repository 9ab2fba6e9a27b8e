"""Meshes prepared for the relation analysis: the settings, a part's triangles with their
normals, boxes and per-face tolerances (chord errors of tessellated curved surfaces), corner
normals of smooth surfaces; the six axis directions and the twelve small moves.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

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
