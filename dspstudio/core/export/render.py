"""Offscreen pictures of a product: a numpy z-buffer rasteriser of triangle meshes to PNG."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.relations import DIRECTION_VECTORS, DIRECTIONS

AXES = dict(zip(DIRECTIONS, DIRECTION_VECTORS))  # "+x": (1, 0, 0) ...

_TRI_BITS = 20  # triangle index bits in a z-buffer key (max_faces must stay below 2**20)
_DEPTH_BITS = 22  # quantised depth bits in a z-buffer key


@dataclass(frozen=True)
class RenderSettings:
    """Every default of the step pictures (pixels, colours as 0-255 RGB, lengths as fractions).

    `view` is the default viewing octant (camera side) and `view_bias` how far the camera leans
    from a step's withdrawal direction towards it: the camera looks back along the withdrawal
    (that side of the part is free, so the part is in sight) but from an oblique angle, so the
    arrow is not seen end-on.
    """

    width: int = 640
    height: int = 440
    supersample: int = 2  # rendered at this multiple, then averaged down (anti-aliasing)
    margin: float = 0.06  # free border, fraction of the picture
    background: tuple[int, int, int] = (255, 255, 255)
    remaining: tuple[int, int, int] = (178, 182, 188)  # the parts that stay: grey
    highlight: tuple[int, int, int] = (240, 96, 16)  # the part to remove: orange
    arrow: tuple[int, int, int] = (22, 110, 200)  # withdrawal arrow: blue
    outline: tuple[int, int, int] = (70, 72, 78)  # silhouette lines between parts
    ambient: float = 0.38
    diffuse: float = 0.62
    view: tuple[float, float, float] = (1.0, -1.0, 1.0)
    view_bias: float = 0.55
    arrow_length: float = 0.28  # fraction of the product's bounding-box diagonal
    arrow_width: float = 0.012  # shaft width, fraction of the picture width
    marker_below: float = 0.07  # a target smaller than this (fraction of the width) gets a ring
    marker_width: float = 0.006  # ring line width, fraction of the picture width
    inset: float = 0.34  # a small target also gets a magnified inset this wide (0 = none)
    inset_fill: float = 0.4  # the target's share of the inset width
    inset_zoom: float = 8.0  # largest magnification of the inset
    fallback_bias: float = 0.15  # lean of the last-resort view, nearly along the withdrawal
    probe: int = 5  # candidate views are tried at 1/probe of the size; 0 = default view only
    below: float = 0.1  # a camera this far below the horizon (z of its unit axis) looks from below
    max_faces: int = 400_000  # above this the smallest triangles are dropped (decimation)

    def __post_init__(self) -> None:
        if self.max_faces >= 2**_TRI_BITS:
            raise ValueError(f"max_faces must be below {2**_TRI_BITS}")


@dataclass
class Scene:
    """All triangles of a product, flattened once and reused for every step picture.

    triangles : (T, 3, 3) float, metres, product frame
    normals   : (T, 3) float, unit face normals
    part      : (T,) int, index into `ids` of the part each triangle belongs to
    ids       : (P,) int, part ids (store ids, or positions when parts have none)
    lo, hi    : (3,) float, bounding box of the whole product
    closed    : (T,) bool, the triangle's part is a closed, outward-wound mesh, so its faces
                turned away from the camera are hidden and can be skipped (back-face culling)
    """

    triangles: np.ndarray
    normals: np.ndarray
    part: np.ndarray
    ids: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    closed: np.ndarray

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.hi - self.lo))

    def part_box(self, part_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(3,) min and (3,) max corner of one part (the product's box if it has no faces)."""
        tri = self.triangles[self.part == self.index(part_id)].reshape(-1, 3)
        if not len(tri):
            return self.lo, self.hi
        return tri.min(axis=0), tri.max(axis=0)

    def index(self, part_id: int) -> int:
        hits = np.flatnonzero(self.ids == part_id)
        if not len(hits):
            raise KeyError(part_id)
        return int(hits[0])


def build_scene(parts: list[Part], settings: RenderSettings | None = None) -> Scene:
    """Flatten `parts` into one Scene, keeping at most `settings.max_faces` largest triangles."""
    settings = settings or RenderSettings()
    tris = [p.vertices[p.faces] for p in parts]
    closed_part = np.array([_is_closed(p) for p in parts], dtype=bool)
    counts = [len(t) for t in tris]
    triangles = np.concatenate(tris).astype(np.float64) if tris else np.zeros((0, 3, 3))
    part = np.repeat(np.arange(len(parts)), counts)
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    area = np.linalg.norm(cross, axis=1)
    keep = area > 0
    if keep.sum() > settings.max_faces:
        # decimation by area: the dropped triangles are the smallest, far below a pixel
        threshold = np.partition(area, len(area) - settings.max_faces)[-settings.max_faces]
        keep &= area >= threshold
        keep &= np.cumsum(keep) <= settings.max_faces
    triangles, cross, area, part = triangles[keep], cross[keep], area[keep], part[keep]
    ids = np.array([p.id if p.id is not None else k for k, p in enumerate(parts)], dtype=np.int64)
    flat = triangles.reshape(-1, 3)
    lo = flat.min(axis=0) if len(flat) else np.zeros(3)
    hi = flat.max(axis=0) if len(flat) else np.ones(3)
    return Scene(triangles, cross / area[:, None], part, ids, lo, hi, closed_part[part])


def _is_closed(part: Part) -> bool:
    """True when the part's mesh is watertight, consistently wound and outward (volume > 0)."""
    import trimesh

    mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def facing(scene: Scene, mask: np.ndarray, cam: np.ndarray) -> np.ndarray:
    """(T,) bool: `mask` less the back faces of closed parts, seen from camera `cam`."""
    return mask & ~(scene.closed & (scene.normals @ cam[2] < 0))


def camera_for(
    direction: np.ndarray | None,
    settings: RenderSettings,
    turn: int = 0,
    bias: float | None = None,
) -> np.ndarray:
    """(3, 3) float rows right, up, towards-camera: an oblique view back along `direction`.

    `turn` (0..7) picks one of the candidate views: the default leans towards `settings.view`,
    turns 1-3 lean the same amount to the other three sides (rotated about the direction);
    without a direction, turns 0-3 are the four upper octants and 4-7 the lower ones.
    `bias` overrides settings.view_bias (how far the camera leans off the direction).
    """
    bias = settings.view_bias if bias is None else bias
    view = np.asarray(settings.view, dtype=float)
    view /= np.linalg.norm(view)
    if direction is None:
        angle = np.pi / 2 * (turn % 4)
        c, s = np.cos(angle), np.sin(angle)
        towards = np.array([c * view[0] - s * view[1], s * view[0] + c * view[1], view[2]])
        if turn >= 4:
            towards[2] = -towards[2]
    else:
        d = np.asarray(direction, dtype=float)
        d /= np.linalg.norm(d)
        side = view - (view @ d) * d
        if np.linalg.norm(side) < 1e-9:  # withdrawal along the default view: lean sideways
            side = np.roll(d, 1)
            side -= (side @ d) * d
        side /= np.linalg.norm(side)
        angle = np.pi / 2 * (turn % 4)
        side = side * np.cos(angle) + np.cross(d, side) * np.sin(angle)
        towards = d + bias * side * np.sqrt(2.0)
        towards /= np.linalg.norm(towards)
    world_up = np.array([0.0, 0.0, 1.0])
    if abs(towards @ world_up) > 0.95:
        world_up = np.array([0.0, 1.0, 0.0])
    right = np.cross(world_up, towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    return np.stack([right, up, towards])


def _projector(
    scene: Scene, cam: np.ndarray, extra: np.ndarray | None, width: int, height: int, margin: float
):
    """A function from (..., 3) points to (..., 2) pixel coordinates that frames the product.

    The frame is the whole product's box (so pictures of one view line up) plus `extra` points.
    """
    corners = np.array(np.meshgrid(*zip(scene.lo, scene.hi), indexing="ij")).reshape(3, -1).T
    if extra is not None:
        corners = np.vstack([corners, extra])
    frame = corners @ cam[:2].T
    f_lo, f_hi = frame.min(axis=0), frame.max(axis=0)
    span = np.maximum(f_hi - f_lo, 1e-9)
    usable = np.array([width, height]) * (1 - 2 * margin)
    scale = float(np.min(usable / span))
    centre = (f_lo + f_hi) / 2

    def to_pixels(points: np.ndarray) -> np.ndarray:
        p = (points @ cam[:2].T - centre) * scale
        return np.stack([width / 2 + p[..., 0], height / 2 - p[..., 1]], axis=-1)

    return to_pixels


def best_camera(
    scene: Scene,
    tri_mask: np.ndarray,
    target: int,
    direction: np.ndarray | None,
    settings: RenderSettings,
) -> np.ndarray:
    """(3, 3) float: the candidate view (`camera_for` turns) that shows most of the target.

    Each candidate is rasterised small (1 / settings.probe of the size); ties keep the default.
    When no oblique view shows the target, a view nearly along the withdrawal direction is
    taken: that direction is free of the remaining parts, so nothing hides the part from there.
    """
    cams = [camera_for(direction, settings, t) for t in range(4 if direction is not None else 8)]
    if direction is not None:
        cams.append(camera_for(direction, settings, 0, bias=settings.fallback_bias))
    width = max(settings.width // settings.probe, 8)
    height = max(settings.height // settings.probe, 8)
    best, best_count = None, -1
    for k, cam in enumerate(cams):
        if k == 4 and best_count > 0:
            break  # the fallback only when no oblique view shows the target
        front = facing(scene, tri_mask, cam)
        tri = scene.triangles[front]
        mine = scene.ids[scene.part[front]] == target
        arrow = None if direction is None else _arrow_points(scene, target, direction, settings)
        to_pixels = _projector(scene, cam, arrow, width, height, settings.margin)
        ids = rasterize(to_pixels(tri), -(tri @ cam[2]), width, height)
        count = int(mine[ids[ids >= 0]].sum())
        if count > best_count:
            best, best_count = cam, count
    return best


def rasterize(xy: np.ndarray, depth: np.ndarray, width: int, height: int) -> np.ndarray:
    """Z-buffer: the nearest triangle at every pixel centre.

    xy    : (T, 3, 2) float, pixel coordinates (x right, y down) of each triangle's corners
    depth : (T, 3) float, distance from the camera (smaller is nearer)
    Returns (height, width) int64, triangle index or -1 for background.
    """
    n_tri = len(xy)
    out = np.full(height * width, -1, dtype=np.int64)
    if n_tri == 0:
        return out.reshape(height, width)
    x, y = xy[..., 0], xy[..., 1]
    # depth plane per triangle, z = z0 + gx (x - x0) + gy (y - y0); edge-on triangles dropped
    e1 = np.stack([x[:, 1] - x[:, 0], y[:, 1] - y[:, 0], depth[:, 1] - depth[:, 0]], axis=1)
    e2 = np.stack([x[:, 2] - x[:, 0], y[:, 2] - y[:, 0], depth[:, 2] - depth[:, 0]], axis=1)
    n = np.cross(e1, e2)
    live = np.abs(n[:, 2]) > 1e-12
    live &= (x.max(1) >= -0.5) & (x.min(1) <= width) & (y.max(1) >= -0.5) & (y.min(1) <= height)
    tri_ids = np.flatnonzero(live)
    x, y, z = x[tri_ids], y[tri_ids], depth[tri_ids]
    gx, gy = -n[tri_ids, 0] / n[tri_ids, 2], -n[tri_ids, 1] / n[tri_ids, 2]
    # rows: every pixel row whose centre lies inside a triangle's y range
    r0 = np.clip(np.ceil(y.min(1) - 0.5), 0, height).astype(np.int64)
    r1 = np.clip(np.floor(y.max(1) - 0.5), -1, height - 1).astype(np.int64)
    rows = np.maximum(r1 - r0 + 1, 0)
    t_row = np.repeat(np.arange(len(tri_ids)), rows)
    row = r0[t_row] + np.arange(len(t_row)) - np.repeat(np.cumsum(rows) - rows, rows)
    yc = row + 0.5
    # span of each row: the x-intercepts of the edges that cross it
    xl = np.full(len(t_row), np.inf)
    xr = np.full(len(t_row), -np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ya, yb, xa, xb = y[t_row, a], y[t_row, b], x[t_row, a], x[t_row, b]
        crosses = (np.minimum(ya, yb) <= yc) & (yc <= np.maximum(ya, yb)) & (ya != yb)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = xa + (yc - ya) * (xb - xa) / (yb - ya)
        xl = np.where(crosses, np.minimum(xl, xi), xl)
        xr = np.where(crosses, np.maximum(xr, xi), xr)
    ok = np.isfinite(xl)
    c0 = np.clip(np.ceil(np.where(ok, xl, 0) - 0.5), 0, width).astype(np.int64)
    c1 = np.clip(np.floor(np.where(ok, xr, -1) - 0.5), -1, width - 1).astype(np.int64)
    cols = np.maximum(c1 - c0 + 1, 0)
    # depth at each span's first pixel centre, then one step of gx per pixel along the row
    t0 = t_row
    z_start = z[t0, 0] + gx[t0] * (c0 + 0.5 - x[t0, 0]) + gy[t0] * (yc - y[t0, 0])
    start = np.cumsum(cols) - cols
    local = np.arange(int(cols.sum())) - np.repeat(start, cols)
    pixel = np.repeat(row * width + c0, cols) + local
    z_pix = np.repeat(z_start, cols) + np.repeat(gx[t0], cols) * local
    # one int64 key per covered pixel: quantised depth above triangle index; minimum wins
    lo, hi = depth[tri_ids].min(), depth[tri_ids].max()
    scale = (2**_DEPTH_BITS - 1) / max(hi - lo, 1e-12)
    q = np.clip((z_pix - lo) * scale, 0, 2**_DEPTH_BITS - 1).astype(np.int64)
    key = (q << _TRI_BITS) | np.repeat(tri_ids[t_row], cols)
    best = np.full(height * width, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(best, pixel, key)
    hit = best != np.iinfo(np.int64).max
    out[hit] = best[hit] & (2**_TRI_BITS - 1)
    return out.reshape(height, width)


@dataclass(frozen=True)
class StepView:
    """How a step picture was taken, for the words beside it.

    camera     : (3, 3) float rows right, up, towards-camera
    from_below : the camera looks up at the product (towards-camera points below the horizon)
    ringed     : the target was small, so it got a ring (and an inset when settings.inset > 0)
    """

    camera: np.ndarray
    from_below: bool
    ringed: bool


def render_step(
    scene: Scene,
    remaining: np.ndarray | list[int],
    target: int | None,
    direction: np.ndarray | str | None,
    settings: RenderSettings | None = None,
) -> np.ndarray:
    """A picture of the product at one step: `remaining` grey, `target` highlighted, an arrow.

    remaining : part ids still in the product (the target excluded or not, either works)
    target    : id of the part removed at this step (None: no highlight)
    direction : withdrawal direction, (3,) float or "+x".."-z"; None for no arrow
    Returns (height, width, 3) uint8 RGB.
    """
    return render_view(scene, remaining, target, direction, settings)[0]


def render_view(
    scene: Scene,
    remaining: np.ndarray | list[int],
    target: int | None,
    direction: np.ndarray | str | None,
    settings: RenderSettings | None = None,
) -> tuple[np.ndarray, StepView]:
    """`render_step`'s picture and how it was taken (camera, from below, ringed)."""
    settings = settings or RenderSettings()
    if isinstance(direction, str):
        direction = np.array(AXES[direction])
    s = settings.supersample
    width, height = settings.width * s, settings.height * s
    shown = set(int(i) for i in remaining)
    if target is not None:
        shown.add(int(target))
    show_part = np.isin(scene.ids, sorted(shown))
    tri_mask = show_part[scene.part]
    if target is not None and settings.probe > 0:
        cam = best_camera(scene, tri_mask, int(target), direction, settings)
    else:
        cam = camera_for(direction, settings)
    front = facing(scene, tri_mask, cam)
    tri = scene.triangles[front]
    normals = scene.normals[front]
    part = scene.part[front]
    arrow3 = None
    if target is not None and direction is not None:
        arrow3 = _arrow_points(scene, target, np.asarray(direction, dtype=float), settings)
    to_pixels = _projector(scene, cam, arrow3, width, height, settings.margin)
    xy = to_pixels(tri)
    depth = -(tri @ cam[2])
    ids = rasterize(xy, depth, width, height)

    # flat two-sided Lambert shading, light from over the viewer's left shoulder
    light = cam[2] * 0.9 + cam[1] * 0.35 - cam[0] * 0.25
    light /= np.linalg.norm(light)
    shade = settings.ambient + settings.diffuse * np.abs(normals @ light)
    is_target = scene.ids[part] == target if target is not None else np.zeros(len(part), bool)
    base = np.where(
        is_target[:, None],
        np.array(settings.highlight, dtype=np.float32),
        np.array(settings.remaining, dtype=np.float32),
    )
    # colour table: 0 = outline, 1 = background, 2.. = the shaded triangles
    table = np.empty((len(part) + 2, 3), dtype=np.float32)
    table[0], table[1] = settings.outline, settings.background
    table[2:] = np.clip(base * shade[:, None].astype(np.float32), 0, 255)
    image, owner = _paint(ids, part, table)
    box = _target_box(owner == scene.index(int(target))) if target is not None else None
    if target is not None and box is None:  # hidden from every view (a screw sunk in its hole):
        box = _hidden_box(to_pixels(scene.triangles[scene.part == scene.index(int(target))]),
                          width, height)  # ringed where it is  # fmt: skip
    small_target = box is not None and box[2] < settings.marker_below * width
    if small_target:
        _mark_small_target(image, box, settings)
    ends = None
    if arrow3 is not None:
        ends = to_pixels(arrow3)
        # the arrow starts at the part it withdraws and passes behind it: a small screw under
        # its arrow stays in sight
        mine = owner == scene.index(int(target)) if target is not None else None
        kept = image[mine] if mine is not None else None
        _draw_arrow(image, ends, settings)
        if mine is not None:
            image[mine] = kept
    if small_target and settings.inset > 0:
        _paste_inset(image, xy, depth, part, table, box, ends, settings)
    # average s x s blocks (anti-aliasing) by adding strided views: no big temporary reshapes
    small = np.zeros((settings.height, settings.width, 3), dtype=np.float32)
    for dy in range(s):
        for dx in range(s):
            small += image[dy::s, dx::s]
    small *= 1.0 / (s * s)
    view = StepView(
        camera=cam, from_below=bool(cam[2][2] < -settings.below), ringed=bool(small_target)
    )
    return np.clip(np.rint(small), 0, 255).astype(np.uint8), view


def _paint(ids: np.ndarray, part: np.ndarray, table: np.ndarray):
    """Colour a triangle-id buffer: (h, w, 3) float32 image and (h, w) int32 part owner (-1 none).

    Part outlines: a pixel whose right or lower neighbour shows another part (or background)
    takes the outline colour (table row 0); background is row 1, triangle t is row t + 2.
    """
    index = (ids + 2).astype(np.int32)
    owner = np.concatenate([[-1], part]).astype(np.int32)[ids + 1]
    edge = np.zeros(ids.shape, dtype=bool)
    edge[:, :-1] |= owner[:, :-1] != owner[:, 1:]
    edge[:-1, :] |= owner[:-1, :] != owner[1:, :]
    index[edge] = 0
    return table[index], owner


def _target_box(visible: np.ndarray) -> tuple[float, float, float] | None:
    """(row, col, size) of the centre and larger side of the visible pixels' box, or None."""
    rows = np.flatnonzero(visible.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(visible[rows.min() : rows.max() + 1].any(axis=0))
    size = float(max(rows.max() - rows.min(), cols.max() - cols.min()) + 1)
    return (rows.min() + rows.max() + 1) / 2, (cols.min() + cols.max() + 1) / 2, size


def _hidden_box(xy: np.ndarray, width: int, height: int) -> tuple[float, float, float] | None:
    """_target_box of a part none of whose pixels is seen: the box of its projection (x, y
    pixel coordinates of its triangles' corners), inside the picture, or None."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if not len(pts):
        return None
    x0, y0 = np.clip(pts.min(axis=0), 0, [width - 1, height - 1])
    x1, y1 = np.clip(pts.max(axis=0), 0, [width - 1, height - 1])
    return (y0 + y1 + 1) / 2, (x0 + x1 + 1) / 2, float(max(y1 - y0, x1 - x0) + 1)


def _mark_small_target(image: np.ndarray, box: tuple, settings: RenderSettings) -> None:
    """Paint a ring in the highlight colour around a small target (box from _target_box)."""
    cy, cx, size = box
    line = settings.marker_width * image.shape[1]
    radius = size / 2 + 3 * line + 0.02 * image.shape[1]
    reach = int(np.ceil(radius + line))
    r0, r1 = max(int(cy) - reach, 0), min(int(cy) + reach + 1, image.shape[0])
    c0, c1 = max(int(cx) - reach, 0), min(int(cx) + reach + 1, image.shape[1])
    yy, xx = np.mgrid[r0:r1, c0:c1]
    ring = np.abs(np.hypot(yy + 0.5 - cy, xx + 0.5 - cx) - radius) <= line / 2
    image[r0:r1, c0:c1][ring] = settings.highlight


def _paste_inset(
    image: np.ndarray,
    xy: np.ndarray,
    depth: np.ndarray,
    part: np.ndarray,
    table: np.ndarray,
    box: tuple,
    ends: np.ndarray | None,
    settings: RenderSettings,
) -> None:
    """A magnified view of a small target, pasted into the corner farthest from it and its arrow.

    xy, depth: (T, 3, 2) pixels and (T, 3) depths of the picture's triangles; the inset is the
    same projection scaled about the target's centre, so it shows exactly what the picture shows.
    ends: (2, 2) arrow tail and head in picture pixels, or None.
    """
    height, width = image.shape[:2]
    iw = int(settings.inset * width)
    ih = int(iw * height / width)
    cy, cx, size = box
    zoom = float(np.clip(settings.inset_fill * iw / size, 1.5, settings.inset_zoom))
    centre = np.array([cx, cy])
    local = (xy - centre) * zoom + np.array([iw / 2, ih / 2])
    ids = rasterize(local, depth, iw, ih)
    inset, _ = _paint(ids, part, table)  # no arrow: at this zoom it would leave the inset
    # the corner farthest from the target and the arrow head
    pad = int(0.015 * width)
    corners = [(pad, pad), (pad, width - iw - pad), (height - ih - pad, pad),
               (height - ih - pad, width - iw - pad)]  # fmt: skip
    avoid = [np.array([cy, cx])] + ([ends[1, ::-1]] if ends is not None else [])

    def clearance(corner: tuple[int, int]) -> float:
        mid = np.array([corner[0] + ih / 2, corner[1] + iw / 2])
        return min(float(np.linalg.norm(mid - a)) for a in avoid)

    r0, c0 = max(corners, key=clearance)
    frame = max(int(settings.marker_width * width), 1)
    image[r0 - frame : r0 + ih + frame, c0 - frame : c0 + iw + frame] = settings.highlight
    image[r0 : r0 + ih, c0 : c0 + iw] = inset


def _arrow_points(scene: Scene, target: int, d: np.ndarray, settings: RenderSettings):
    """(2, 3) float: arrow tail (just outside the part, on its exit side) and head."""
    d = d / np.linalg.norm(d)
    lo, hi = scene.part_box(target)
    centre = (lo + hi) / 2
    half = float(np.abs(d) @ (hi - lo)) / 2
    tail = centre + d * (half + 0.02 * scene.diagonal)
    return np.stack([tail, tail + d * settings.arrow_length * scene.diagonal])


def _draw_arrow(image: np.ndarray, ends: np.ndarray, settings: RenderSettings) -> None:
    """Paint a filled arrow (shaft and head, white halo) from ends[0] to ends[1] in place."""
    (x0, y0), (x1, y1) = ends
    vec = np.array([x1 - x0, y1 - y0])
    length = float(np.linalg.norm(vec))
    if length < 1.0:
        return
    u = vec / length
    v = np.array([-u[1], u[0]])
    w = settings.arrow_width * image.shape[1]
    head = min(4.0 * w, 0.45 * length)
    p0, p1 = np.array([x0, y0]), np.array([x1, y1])
    neck = p1 - u * head
    shaft = [p0 + v * w / 2, neck + v * w / 2, neck - v * w / 2, p0 - v * w / 2]
    tip = [p1, neck + v * 1.4 * w, neck - v * 1.4 * w]
    for polygon, grow, colour in (
        (shaft, 0.5 * w, (255, 255, 255)),
        (tip, 0.5 * w, (255, 255, 255)),
        (shaft, 0.0, settings.arrow),
        (tip, 0.0, settings.arrow),
    ):
        window, inside = _polygon_mask(np.array(polygon), image.shape[0], image.shape[1], grow)
        image[window][inside] = colour


def _polygon_mask(poly: np.ndarray, height: int, width: int, grow: float):
    """Pixel centres inside a convex polygon (m, 2), grown by `grow` pixels.

    Returns (window, inside): the (rows, cols) slices of the polygon's box in the picture and a
    bool mask of that box's shape.
    """
    lo = np.maximum(np.floor(poly.min(axis=0) - grow - 1).astype(int), 0)
    hi = np.minimum(np.ceil(poly.max(axis=0) + grow + 1).astype(int), [width, height])
    hi = np.maximum(hi, lo)
    window = (slice(lo[1], hi[1]), slice(lo[0], hi[0]))
    xs, ys = np.meshgrid(np.arange(lo[0], hi[0]) + 0.5, np.arange(lo[1], hi[1]) + 0.5)
    inside = np.ones(xs.shape, dtype=bool)
    centre = poly.mean(axis=0)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / max(np.linalg.norm(edge), 1e-12)
        if (centre - a) @ normal > 0:  # make the normal point outwards
            normal = -normal
        inside &= (xs - a[0]) * normal[0] + (ys - a[1]) * normal[1] <= grow
    return window, inside


def png_bytes(image: np.ndarray) -> bytes:
    """PNG file contents of an (h, w, 3) uint8 RGB image."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image, "RGB").save(buffer, format="PNG", compress_level=6)
    return buffer.getvalue()
