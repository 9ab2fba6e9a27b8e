"""Contacts of a tool on a part: antipodal finger pairs, suction patches, wrench on the axis."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.tools import Tool, flat_patches, oriented_box, screw_geometry


@dataclass
class Contacts:
    """Candidate TCP poses of one tool on one part, in the product frame.

    T       : (C, 4, 4) float, TCP poses (z = approach into the part)
    opening : (C,) float, gripper opening before closing (0 for other tools), m
    """

    T: np.ndarray
    opening: np.ndarray

    def __len__(self) -> int:
        return len(self.T)

    def subset(self, keep: np.ndarray) -> Contacts:
        return Contacts(self.T[keep], self.opening[keep])


def ray_cast(origins: np.ndarray, dirs: np.ndarray, tri: np.ndarray, eps: float = 1e-9,
             last: bool = False):  # fmt: skip
    """First (or with `last`, the farthest) hit of rays on triangles (Moller-Trumbore, all pairs).

    origins, dirs : (R, 3) float; tri : (F, 3, 3) float
    returns t (R,) float (inf where nothing is hit) and face (R,) int (-1 where nothing is hit)
    """
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    p = np.cross(dirs[:, None, :], e2[None])  # (R, F, 3)
    det = np.einsum("fk,rfk->rf", e1, p)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origins[:, None, :] - tri[None, :, 0]
    u = np.einsum("rfk,rfk->rf", s, p) * inv
    q = np.cross(s, e1[None])
    v = np.einsum("rk,rfk->rf", dirs, q) * inv
    t = np.einsum("fk,rfk->rf", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)
    if last:
        face = np.argmax(np.where(hit, t, -np.inf), axis=1)
        t = np.where(hit, t, np.inf)
    else:
        t = np.where(hit, t, np.inf)
        face = np.argmin(t, axis=1)
    best = t[np.arange(len(t)), face]
    return best, np.where(np.isfinite(best), face, -1)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (m, 3) and areas (m,) of triangles."""
    tri = vertices[faces]
    c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a = np.linalg.norm(c, axis=1)
    return c / np.maximum(a, 1e-18)[:, None], a / 2


def sample_surface(part: Part, count: int, rng: np.random.Generator):
    """Area-weighted random surface points (count, 3) and their face normals (count, 3)."""
    n, area = face_normals(part.vertices, part.faces)
    f = rng.choice(len(area), size=count, p=area / area.sum())
    r = rng.random((count, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    tri = part.vertices[part.faces[f]]
    pts = tri[:, 0] + r[:, :1] * (tri[:, 1] - tri[:, 0]) + r[:, 1:] * (tri[:, 2] - tri[:, 0])
    return pts, n[f]


def frames_from_z(z: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Rotation matrices (k, 3, 3) with columns x, y, z; x is x_hint made orthogonal to z."""
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    x = x_hint - (x_hint * z).sum(axis=1, keepdims=True) * z
    bad = np.linalg.norm(x, axis=1) < 1e-6
    alt = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    x[bad] = alt[bad] - (alt[bad] * z[bad]).sum(axis=1, keepdims=True) * z[bad]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=2)


def _poses(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (len(R), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


def _about(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def gripper_contacts(part: Part, tool: Tool, rng: np.random.Generator,
                     s: RobotSettings = DEFAULT_SETTINGS) -> Contacts:  # fmt: skip
    """Antipodal finger pairs within the stroke, approached from above, below and the sides."""
    n_f, _ = face_normals(part.vertices, part.faces)
    tri = part.vertices[part.faces]
    pts, nrm = sample_surface(part, 2 * s.grasp_samples, rng)
    # closing axes: the surface normal, and the nearest oriented-box axis where it lies within
    # the friction cone (square grips on round or faceted parts keep the fingers compact)
    axes, _, _ = oriented_box(part.vertices)
    dots = nrm @ axes.T
    j = np.argmax(np.abs(dots), axis=1)
    snap = axes[j] * np.sign(dots[np.arange(len(j)), j])[:, None]
    cone = np.cos(np.radians(s.friction_cone))
    use = (nrm * snap).sum(axis=1) >= cone
    pts = np.concatenate([pts, pts[use]])
    dirs = np.concatenate([nrm, snap[use]])
    need = np.concatenate([np.full(len(nrm), s.antipodal_cos), np.full(int(use.sum()), cone)])
    # across the whole part (the ray's last exit) first, then across the nearest wall
    t2, f2 = ray_cast(pts - 1e-6 * dirs, -dirs, tri, last=True)
    t1, f1 = ray_cast(pts - 1e-6 * dirs, -dirs, tri)

    def usable(t, f):
        nq = n_f[np.maximum(f, 0)]
        ok = (f >= 0) & ((nq * dirs).sum(axis=1) <= -need)
        return ok & (t + s.grip_clearance <= tool.stroke) & (t > 1e-4)

    whole = np.flatnonzero(usable(t2, f2))
    wall = np.flatnonzero(usable(t1, f1) & (t1 < t2 - 1e-4))
    half = (s.grasp_samples + 1) // 2
    # half of them the widest whole-part grips (across a cap), the rest at random
    a = rng.permutation(whole)
    wide = a[np.argsort(-np.round(t2[a], 3), kind="stable")][: (half + 1) // 2]
    a = np.concatenate([wide, a[~np.isin(a, wide)]])[:half].astype(int)
    b = rng.permutation(wall)[: s.grasp_samples - len(a)]
    pts = np.concatenate([pts[a], pts[b]])
    nrm = np.concatenate([dirs[a], dirs[b]])
    t = np.concatenate([t2[a], t1[b]])
    if len(pts) == 0:
        return Contacts(np.zeros((0, 4, 4)), np.zeros(0))
    centre = pts - nrm * t[:, None] / 2
    x = nrm  # fingers close along the surface normal
    down = np.array([0.0, 0.0, -1.0])
    z0 = down - (x @ down)[:, None] * x
    flat = np.linalg.norm(z0, axis=1) < 0.3  # closing axis vertical: approach sideways
    z0[flat] = np.cross(x[flat], [1.0, 0.0, 0.0]) + 1e-3
    z0 = z0 - (z0 * x).sum(axis=1, keepdims=True) * x
    z0 /= np.linalg.norm(z0, axis=1, keepdims=True)
    k = max(1, s.grasp_approaches)
    # from above, from below (above once the product is upside down), from both sides, tilted
    tilts = np.radians([0.0, 180.0, 90.0, -90.0, 45.0, -45.0, 135.0, -135.0])[:k]
    Ts, opening = [], []
    for a in tilts:
        z = np.stack([_about(xi, a) @ zi for xi, zi in zip(x, z0, strict=True)])
        R = np.stack([x, np.cross(z, x), z], axis=2)
        Ts.append(_poses(R, centre))
        opening.append(np.minimum(t + s.grip_clearance, tool.stroke))
    return Contacts(np.concatenate(Ts), np.concatenate(opening))


def _inside_triangles(P: np.ndarray, T2: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """(n,) bool: whether each 2-D point of P (n, 2) lies in some triangle of T2 (t, 3, 2)."""
    out = np.zeros(len(P), dtype=bool)
    a, b, c = T2[:, 0], T2[:, 1], T2[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = np.abs(det) > 1e-14
    a, b, c, det = a[keep], b[keep], c[keep], det[keep]
    step = max(1, 2_000_000 // max(1, len(a)))
    for i in range(0, len(P), step):
        p = P[i : i + step, None, :]
        l1 = ((b[:, 0] - p[..., 0]) * (c[:, 1] - p[..., 1])
              - (b[:, 1] - p[..., 1]) * (c[:, 0] - p[..., 0])) / det  # fmt: skip
        l2 = ((c[:, 0] - p[..., 0]) * (a[:, 1] - p[..., 1])
              - (c[:, 1] - p[..., 1]) * (a[:, 0] - p[..., 0])) / det  # fmt: skip
        out[i : i + step] = ((l1 >= -eps) & (l2 >= -eps) & (1 - l1 - l2 >= -eps)).any(axis=1)
    return out


def _boundary_segments(T2: np.ndarray) -> np.ndarray:
    """(b, 2, 2) the edges of 2-D triangles T2 (t, 3, 2) that belong to one triangle only: the
    outline of the patch and of its holes."""
    E = np.concatenate([T2[:, [0, 1]], T2[:, [1, 2]], T2[:, [2, 0]]])  # (3t, 2, 2)
    key = np.round(E / 1e-8).astype(np.int64).reshape(-1, 4)
    flip = (key[:, 0] > key[:, 2]) | ((key[:, 0] == key[:, 2]) & (key[:, 1] > key[:, 3]))
    key[flip] = key[flip][:, [2, 3, 0, 1]]
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return E[count[inv.ravel()] == 1]


def _segment_distance(P: np.ndarray, S: np.ndarray) -> np.ndarray:
    """(n,) the distance of each point of P (n, 2) to the nearest segment of S (b, 2, 2)."""
    if not len(S):
        return np.full(len(P), np.inf)
    a, d = S[:, 0], S[:, 1] - S[:, 0]
    L = np.maximum((d * d).sum(1), 1e-30)
    out = np.full(len(P), np.inf)
    step = max(1, 2_000_000 // len(S))
    for i in range(0, len(P), step):
        p = P[i : i + step, None, :]
        t = np.clip(((p - a) * d).sum(-1) / L, 0.0, 1.0)
        q = a + t[..., None] * d
        out[i : i + step] = np.sqrt(((p - q) ** 2).sum(-1)).min(axis=1)
    return out


def suction_contacts(part: Part, tool: Tool, rng: np.random.Generator,
                     s: RobotSettings = DEFAULT_SETTINGS) -> Contacts:  # fmt: skip
    """Cup centres on the largest flat patches where the whole cup lies on the patch: its centre
    on the patch and no edge of the patch (its outline, or a hole's) within the cup's radius,
    so a hole, a counterbore or a boss under the cup, or the face's edge, chamfer or fillet,
    leaves it off. Centres are tried on a grid over each patch (a narrow plate's face takes the
    cup only along its middle); the best centred and then the most spread out are kept."""
    r = tool.cup_diameter / 2
    Ts = []
    for _area, span, normal, _centre, ptri in flat_patches(part, s, 4):
        if span < tool.cup_diameter:
            continue
        u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(normal, u)
        uw = np.stack([u, w], axis=1)
        T2 = ptri @ uw  # (t, 3, 2)
        lo, hi = T2.reshape(-1, 2).min(axis=0) + r, T2.reshape(-1, 2).max(axis=0) - r
        if np.any(hi < lo):
            continue
        step = max(5e-4, float(np.max(hi - lo)) / 24)
        gu = np.arange(lo[0], hi[0] + step / 2, step)
        gw = np.arange(lo[1], hi[1] + step / 2, step)
        C = np.stack(np.meshgrid(gu, gw, indexing="ij"), axis=-1).reshape(-1, 2)
        clearance = _segment_distance(C, _boundary_segments(T2)) - r
        fits = (clearance >= 0) & _inside_triangles(C, T2)
        if not fits.any():
            continue
        good = C[fits]
        # the best centred first (farthest from the patch's edges), then farthest-point picks
        # for spread
        chosen = [int(np.argmax(clearance[fits]))]
        dist = np.linalg.norm(good - good[chosen[0]], axis=1)
        while len(chosen) < min(s.suction_samples, len(good)):
            nxt = int(np.argmax(dist))
            if dist[nxt] <= 0:
                break
            chosen.append(nxt)
            dist = np.minimum(dist, np.linalg.norm(good - good[nxt], axis=1))
        offset = float(ptri.reshape(-1, 3).mean(axis=0) @ normal)
        P = good[chosen] @ uw.T + offset * normal
        R = frames_from_z(np.tile(-normal, (len(P), 1)), np.tile([1.0, 0, 0], (len(P), 1)))
        Ts.append(_poses(R, P + s.contact_margin * normal))
    if not Ts:
        return Contacts(np.zeros((0, 4, 4)), np.zeros(0))
    T = np.concatenate(Ts)
    return Contacts(T, np.zeros(len(T)))


def wrench_contacts(part: Part, tool: Tool, s: RobotSettings = DEFAULT_SETTINGS,
                    out: np.ndarray | None = None) -> Contacts:
    """The wrench on the screw axis at the head (screws, bolts) or on the nut axis (both faces).

    out : (3,) unit vector, the way the fastener turns out (its threaded joint's, as `analyze`
          found it: a screw's head side, the side a nut leaves by); the wrench then sits on the
          face it points to, coaxial with it, instead of on the shape's guess of the axis."""
    if out is not None:
        out = np.asarray(out, float) / np.linalg.norm(out)
        v = part.vertices
        _, ext, centre = oriented_box(v)
        t = (v - centre) @ out
        # the axis line: the mid-point across the axis of the part's extent
        across = v - np.outer(t, out)
        mid = (across.min(axis=0) + across.max(axis=0)) / 2
        mid -= (mid @ out) * out
        p = mid + out * float(t.max() + centre @ out)
        depth = (min(s.wrench_engagement, float(np.ptp(t)) / 2) if part.labels.task == "nut"
                 else s.wrench_engagement)  # fmt: skip
        starts = [(p, -out)]
    elif part.labels.task == "nut":
        axes, ext, centre = oriented_box(part.vertices)
        ax = axes[0] / np.linalg.norm(axes[0])
        starts = [(centre - ax * ext[0] / 2, ax), (centre + ax * ext[0] / 2, -ax)]
        depth = min(s.wrench_engagement, ext[0] / 2)
    else:
        g = screw_geometry(part, s)
        starts = [(g.head_point, g.axis)]
        depth = s.wrench_engagement
    Ts = []
    for p, ax in starts:
        R0 = frames_from_z(ax[None], np.array([[1.0, 0.0, 0.0]]))[0]
        for a in np.linspace(0, np.pi / 3, s.wrench_samples, endpoint=False):
            R = R0 @ _about(np.array([0.0, 0.0, 1.0]), a)
            Ts.append(_poses(R[None], (p + ax * depth)[None])[0])
    T = np.stack(Ts)
    return Contacts(T, np.zeros(len(T)))


def fastener_grips(part: Part, tool: Tool, s: RobotSettings = DEFAULT_SETTINGS) -> Contacts:
    """A gripper on a fastener no wrench fits: across the head (screw, bolt) or the flats (nut),
    closing square to the axis at several turns about it, approached along the axis, with the
    fingertips at mid-head so the fingers stay clear of the seat."""
    v = part.vertices
    if part.labels.task == "nut":
        axes, ext, centre = oriented_box(v)
        ax = axes[0] / np.linalg.norm(axes[0])
        starts = [(centre, ax), (centre, -ax)]
    else:
        g = screw_geometry(part, s)
        t = (v - g.head_point) @ g.axis
        radial = np.linalg.norm((v - g.head_point) - np.outer(t, g.axis), axis=1)
        in_head = radial > 0.55 * g.thread
        h = float(t[in_head].max()) if np.any(in_head) else float(t.max()) / 4
        starts = [(g.head_point + g.axis * h / 2, g.axis)]
    Ts, opening = [], []
    for centre, ax in starts:
        R0 = frames_from_z(ax[None], np.array([[1.0, 0.0, 0.0]]))[0]
        for a in np.linspace(0, np.pi, 2 * s.wrench_samples, endpoint=False):
            R = R0 @ _about(np.array([0.0, 0.0, 1.0]), a)
            width = float(np.ptp(v @ R[:, 0]))
            if width + s.grip_clearance <= tool.stroke:
                Ts.append(_poses(R[None], centre[None])[0])
                opening.append(width + s.grip_clearance)
    if not Ts:
        return Contacts(np.zeros((0, 4, 4)), np.zeros(0))
    return Contacts(np.stack(Ts), np.array(opening))


def tool_contacts(part: Part, tool: Tool, rng: np.random.Generator,
                  s: RobotSettings = DEFAULT_SETTINGS,
                  out: np.ndarray | None = None) -> Contacts:  # fmt: skip
    """Candidate contacts of `tool` on `part` by the tool's kind (before the own-part check);
    `out`, a fastener's way out along its joint's axis (see `wrench_contacts`)."""
    if tool.is_gripper and part.labels.task in ("screw", "bolt", "nut"):
        heads = fastener_grips(part, tool, s)
        more = gripper_contacts(part, tool, rng, s)
        return Contacts(
            np.concatenate([heads.T, more.T]), np.concatenate([heads.opening, more.opening])
        )
    if tool.is_gripper:
        return gripper_contacts(part, tool, rng, s)
    if tool.kind == "suction":
        return suction_contacts(part, tool, rng, s)
    return wrench_contacts(part, tool, s, out)
