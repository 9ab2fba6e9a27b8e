"""The built-in demo product: a belt drive unit generated in code with exact, known geometry.

Every part is a stack of extruded polygons-with-holes along one axis (z here), so holes, bores,
blind tapped holes, flanges and steps are exact and watertight without mesh booleans. All
circles come from one function (`ring`) with one number of sections, so a screw and the hole it
sits in share their vertices: touching faces are coincident, not merely close.

Layout (millimetres while building, metres in the Assembly; z up, base plate top at z = 10):

* base plate 220 x 100 x 10; two side panels standing on it along the edges y = 0 and y = 100,
  each an L: a foot 6 thick (a strip with two screw tabs) and a wall 8 thick on it, each held by
  two M4 screws from above through the tabs into the tapped base plate;
* a pancake motor (42 x 42 body on a 68 x 46 x 4 flange) at (50, 50) standing on the plate,
  held by four M3 screws from above through the flange into the tapped base plate; its shaft
  points up and carries the motor pulley (on a spacer);
* a bearing housing at (160, 50) held by four M4 screws from above into the tapped base plate;
  the output shaft stands in its bore on the plate; the output pulley sits on a washer on the
  housing and with the web at the top of its hub on the shaft's end, held by an M3 screw
  through the web (and a washer) into the shaft's tapped end;
* a flat belt around both pulley grooves (its inner surface shares the groove vertices);
* an idler roller on a spacer tube, on an M6 shoulder bolt from below through the plate, with a
  washer and a hex nut on top; the idler touches the belt's outer face along a line.

Every fastened part is clamped by its fastener's head (or nut), even with the ignored washers
left out of the analysis: the head overlaps the part's material seen along the fastener's axis,
so the part can only leave after its fasteners.

Threads are modelled as CAD does without thread geometry: the M3 motor screws, the M4 panel and
housing screws and the M3 shaft screw reach 0.3 mm radially into their tapped holes (the tapped
hole radius is the thread radius minus 0.3 mm). Nothing else interpenetrates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely.geometry as sg
import trimesh
from shapely.geometry.polygon import orient

from dspstudio.core.assembly import Assembly, Part


@dataclass(frozen=True)
class DemoSettings:
    """Construction constants of the demo product (millimetres)."""

    sections: int = (
        24  # polygon sides of every circle (a multiple of 4: vertices at 0/90/180/270 deg)
    )
    thread_overlap: float = 0.3  # radial overlap of a screw in its tapped hole
    scale: float = 1e-3  # millimetres -> metres


DEMO = DemoSettings()


def ring(cx: float, cy: float, r: float, n: int = DEMO.sections) -> np.ndarray:
    """(n, 2) float: a regular n-gon of circumradius r, vertex k at angle 2 pi k / n.

    Every circle of the demo comes from here, so equal (cx, cy, r, n) give identical floats.
    """
    a = 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """(4, 2) float: an axis-aligned rectangle, counter-clockwise."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def region(outer: np.ndarray, holes: list[np.ndarray] = ()) -> sg.Polygon:
    """A shapely polygon from an outer ring (m, 2) and hole rings, oriented (outer CCW)."""
    return orient(sg.Polygon(outer, [h for h in holes]), 1.0)


def _polys(geom) -> list[sg.Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, sg.Polygon):
        return [orient(geom, 1.0)]
    return [orient(g, 1.0) for g in getattr(geom, "geoms", []) if isinstance(g, sg.Polygon)]


def _cap(poly: sg.Polygon, z: float, up: bool) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated planar face at height z; normal +z if up else -z."""
    v2, f = trimesh.creation.triangulate_polygon(poly, engine="earcut")
    v2 = np.asarray(v2, dtype=float)
    f = np.asarray(f, dtype=np.int64)
    e1 = v2[f[:, 1]] - v2[f[:, 0]]
    e2 = v2[f[:, 2]] - v2[f[:, 0]]
    ccw = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > 0
    flip = ccw != up
    f[flip] = f[flip][:, ::-1]
    return np.column_stack([v2, np.full(len(v2), z)]), f


def _walls(poly: sg.Polygon, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Side walls of every ring of an oriented polygon between z0 and z1 (outward normals)."""
    vs, fs, base = [], [], 0
    for ring_ in [poly.exterior, *poly.interiors]:
        p = np.asarray(ring_.coords, dtype=float)[:-1]
        q = np.roll(p, -1, axis=0)
        m = len(p)
        v = np.concatenate(
            [
                np.column_stack([p, np.full(m, z0)]),
                np.column_stack([q, np.full(m, z0)]),
                np.column_stack([q, np.full(m, z1)]),
                np.column_stack([p, np.full(m, z1)]),
            ]
        )
        i = np.arange(m)
        f = np.concatenate(
            [np.column_stack([i, m + i, 2 * m + i]), np.column_stack([i, 2 * m + i, 3 * m + i])]
        )
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def stack(layers: list[tuple[sg.Polygon, float, float]]) -> trimesh.Trimesh:
    """A watertight solid from contiguous layers (polygon, z0, z1), z increasing.

    Layer i spans z0..z1 with cross-section polygon i; layer i+1 must start where layer i ends.
    Step faces between layers are the polygon differences. Returns a mesh in the build units.
    """
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    polys = [orient(p, 1.0) for p, _, _ in layers]
    for (_, z0, z1), op in zip(layers, polys, strict=True):
        pieces.append(_walls(op, z0, z1))
    pieces.append(_cap(polys[0], layers[0][1], up=False))
    pieces.append(_cap(polys[-1], layers[-1][2], up=True))
    for k in range(1, len(layers)):
        z = layers[k][1]
        if layers[k - 1][2] != z:
            raise ValueError("stack layers must be contiguous")
        for g in _polys(polys[k - 1].difference(polys[k])):
            pieces.append(_cap(g, z, up=True))
        for g in _polys(polys[k].difference(polys[k - 1])):
            pieces.append(_cap(g, z, up=False))
    vs, fs, base = [], [], 0
    for v, f in pieces:
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    mesh = trimesh.Trimesh(np.concatenate(vs), np.concatenate(fs), process=False)
    mesh.merge_vertices()
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight or mesh.volume <= 0:
        raise ValueError("stack produced a mesh that is not a closed, outward solid")
    return mesh


def _disc(cx: float, cy: float, r: float, holes: list[np.ndarray] = ()) -> sg.Polygon:
    return region(ring(cx, cy, r), holes)


def _screw(
    cx: float, cy: float, r: float, head_r: float, z_head: tuple[float, float], z_tip: float
) -> trimesh.Trimesh:
    """A socket-head screw along z: head between z_head, shank of radius r to z_tip."""
    h0, h1 = z_head
    head = _disc(cx, cy, head_r)
    shank = _disc(cx, cy, r)
    if z_tip > h1:  # head below, pointing up
        return stack([(head, h0, h1), (shank, h1, z_tip)])
    return stack([(shank, z_tip, h0), (head, h0, h1)])  # head above, pointing down


def _ring_part(cx: float, cy: float, r_in: float, r_out: float, z0: float, z1: float):
    return stack([(_disc(cx, cy, r_out, [ring(cx, cy, r_in)]), z0, z1)])


def _belt_ring(c1: tuple[float, float], c2: tuple[float, float], r: float) -> np.ndarray:
    """(m, 2) stadium around two equal circles: the left half of circle 1, the right half of 2.

    The half circles are the very vertices of `ring(c, r)`, so the belt shares them with the
    pulley groove; the straight runs join the vertices at 90 and 270 degrees.
    """
    n = DEMO.sections
    a = ring(c1[0], c1[1], r)
    b = ring(c2[0], c2[1], r)
    q = n // 4
    left = a[q : 3 * q + 1]  # 90 .. 270 degrees on circle 1
    right = np.concatenate([b[3 * q :], b[: q + 1]])  # 270 .. 450 degrees on circle 2
    return np.concatenate([left, right])


def _pulley(
    cx: float, cy: float, bore: float, z0: float, web_bore: float | None = None
) -> trimesh.Trimesh:
    """Flange r19 (2) + groove r15 (10) + flange r19 (2) + hub r8 (6), bore through.

    With web_bore the top 2 mm of the hub is a web with that smaller bore: the pulley sits on
    the end of its shaft and a screw through the web into the shaft's end clamps it.
    """
    b = [ring(cx, cy, bore)]
    layers = [
        (_disc(cx, cy, 19.0, b), z0, z0 + 2),
        (_disc(cx, cy, 15.0, b), z0 + 2, z0 + 12),
        (_disc(cx, cy, 19.0, b), z0 + 12, z0 + 14),
    ]
    if web_bore is None:
        layers.append((_disc(cx, cy, 8.0, b), z0 + 14, z0 + 20))
    else:
        layers.append((_disc(cx, cy, 8.0, b), z0 + 14, z0 + 18))
        layers.append((_disc(cx, cy, 8.0, [ring(cx, cy, web_bore)]), z0 + 18, z0 + 20))
    return stack(layers)


def _panel_foot(y_edge: float, inward: float) -> np.ndarray:
    """(12, 2) float: the foot of a side panel seen from above.

    A strip x 10..210 from the plate edge y_edge 12 mm inward (the wall stands on it, 1 mm in
    from its ends and the edge) with two screw tabs, x 20..40 and 180..200, reaching 24 mm
    inward; inward is +1 or -1. No vertex is collinear with its neighbours, so the step faces
    stay watertight.
    """
    xs = (10.0, 210.0, 210.0, 200.0, 200.0, 180.0, 180.0, 40.0, 40.0, 20.0, 20.0, 10.0)
    ds = (0.0, 0.0, 12.0, 12.0, 24.0, 24.0, 12.0, 12.0, 24.0, 24.0, 12.0, 12.0)
    return np.column_stack([xs, [y_edge + inward * d for d in ds]])


def demo_meshes() -> dict[str, trimesh.Trimesh]:
    """Name -> mesh (millimetres) of every demo part, in part order."""
    ov = DEMO.thread_overlap
    m: dict[str, trimesh.Trimesh] = {}

    motor_xy = [(50 + sx * 28.0, 50 + sy * 15.5) for sy in (-1, 1) for sx in (-1, 1)]
    panel_xy = [(30.0, 17.0), (190.0, 17.0), (30.0, 83.0), (190.0, 83.0)]
    house_xy = [(160 + sx * 14.0, 50 + sy * 14.0) for sy in (-1, 1) for sx in (-1, 1)]
    r3, r4, r6 = 1.5, 2.0, 3.0  # thread radii M3, M4, M6

    plate_holes = (
        [ring(x, y, r3 - ov) for x, y in motor_xy]  # M3 tapped
        + [ring(x, y, r4 - ov) for x, y in panel_xy]  # M4 tapped
        + [ring(x, y, r4 - ov) for x, y in house_xy]  # M4 tapped
        + [ring(105.0, 75.0, r6)]  # M6 idler bolt
    )
    m["P01_baseplate_base"] = stack([(region(rect(0, 0, 220, 100), plate_holes), 0.0, 10.0)])

    for name, outline, wall, xy in (
        ("P02_sidepanel_plate", _panel_foot(0.0, 1.0), rect(11, 1, 209, 9), panel_xy[:2]),
        ("P03_sidepanel_plate", _panel_foot(100.0, -1.0), rect(11, 91, 209, 99), panel_xy[2:]),
    ):
        clearance = [ring(x, y, r4) for x, y in xy]
        m[name] = stack([(region(outline, clearance), 10.0, 16.0), (region(wall), 16.0, 80.0)])

    m["P04_motor_manual_value"] = stack(
        [
            (region(rect(16, 27, 84, 73), [ring(x, y, r3) for x, y in motor_xy]), 10.0, 14.0),
            (region(rect(29, 29, 71, 71)), 14.0, 37.0),
            (_disc(50, 50, 11.0), 37.0, 39.0),
            (_disc(50, 50, 2.5), 39.0, 70.0),
        ]
    )
    m["P05_motorpulley"] = _pulley(50, 50, 2.5, 41.0)
    m["P06_belt_manual_flexible"] = stack(
        [
            (
                region(
                    _belt_ring((50, 50), (160, 50), 17.0), [_belt_ring((50, 50), (160, 50), 15.0)]
                ),
                43.0,
                53.0,
            )
        ]
    )
    flange = region(
        rect(140, 30, 180, 70), [ring(x, y, r4) for x, y in house_xy] + [ring(160, 50, 4.0)]
    )
    m["P07_bearinghousing"] = stack(
        [(flange, 10.0, 18.0), (_disc(160, 50, 12.0, [ring(160, 50, 4.0)]), 18.0, 40.0)]
    )
    m["P08_shaft"] = stack(
        [
            (_disc(160, 50, 4.0), 10.0, 49.0),
            (_disc(160, 50, 4.0, [ring(160, 50, r3 - ov)]), 49.0, 59.0),
        ]
    )
    m["P09_outputpulley"] = _pulley(160, 50, 4.0, 41.0, web_bore=r3)
    m["P10_idler"] = _ring_part(105, 75, r6, 8.0, 43.0, 53.0)
    m["P11_idlerpin_bolt"] = _screw(105, 75, r6, 5.0, (-4.0, 0.0), 62.0)
    hexagon = ring(105, 75, 5.0 / np.cos(np.pi / 6), 6)  # 10 mm across flats
    m["P12_nut"] = stack([(region(hexagon, [ring(105, 75, r6)]), 54.0, 59.0)])
    for k, (x, y) in enumerate(motor_xy):
        m[f"P{13 + k}_screw_M3"] = _screw(x, y, r3, 2.75, (14.0, 17.0), 3.0)
    for k, (x, y) in enumerate(panel_xy):
        m[f"P{17 + k}_screw_M4"] = _screw(x, y, r4, 3.5, (16.0, 20.0), 2.0)
    for k, (x, y) in enumerate(house_xy):
        m[f"P{21 + k}_screw_M4"] = _screw(x, y, r4, 3.5, (18.0, 22.0), 2.0)
    m["P25_screw_M3"] = _screw(160, 50, r3, 2.75, (62.0, 65.0), 51.0)
    m["P26_spacer_ignore"] = _ring_part(50, 50, 2.5, 5.0, 39.0, 41.0)
    m["P27_washer_ignore"] = _ring_part(160, 50, 4.0, 7.0, 40.0, 41.0)
    m["P28_spacer_ignore"] = _ring_part(105, 75, r6, 5.0, 10.0, 43.0)
    m["P29_washer_ignore"] = _ring_part(105, 75, r6, 6.0, 53.0, 54.0)
    m["P30_washer_ignore"] = _ring_part(160, 50, r3, 6.0, 61.0, 62.0)
    return m


# Pairs whose solids overlap by design (threads in tapped holes), by name prefix.
DESIGNED_OVERLAPS: tuple[tuple[str, str], ...] = (
    *((f"P{13 + k}", "P01") for k in range(12)),
    ("P25", "P08"),
)


def build_demo() -> Assembly:
    """The demo belt drive unit: 30 parts (25 not ignored), vertices in metres, product frame."""
    parts = []
    for name, mesh in demo_meshes().items():
        parts.append(
            Part(
                name=name,
                path=f"demo/{name}",
                vertices=np.asarray(mesh.vertices, dtype=np.float64) * DEMO.scale,
                faces=np.asarray(mesh.faces, dtype=np.int64),
            )
        )
    return Assembly(name="demo", parts=parts, source="built-in demo (dspstudio.core.demo)")
