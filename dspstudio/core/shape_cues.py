"""Shape cues: what a part is when its name says nothing (`Part38`, `Document`, `=>[0:1:1:12]`).

A small elongated solid of revolution with a head is a screw, a small hexagonal prism with a bore
is a nut, a thin ring a washer or spacer, a thin flat part a plate. The cues read the part's mesh
only (metres, product frame) and its size against the whole assembly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dspstudio.core.assembly import Part


@dataclass(frozen=True)
class ShapeSettings:
    """Thresholds of the shape cues (ratios unless a unit is given).

    small       : a fastener's longest side is at most this share of the assembly's longest side
    small_abs   : ... and at most this many metres
    round_tol   : two sides are equal within this share (the cross-section of a round or hex part)
    circle      : section area / circumscribed circle area at or above this is round
    hexagon     : ... within `hex_tol` of a regular hexagon's 0.827 is hexagonal
    hex_tol     : see hexagon
    elongated   : a fastener's length is at least this times its diameter
    head        : a head's radius is at least this times the shank's
    head_at     : where along the axis (-0.5 .. 0.5) a head is looked for
    thin        : a plate's thickness is at most this share of its second side
    square      : section area / circumscribed circle area of a square, sharp (0.64) to chamfered
    nema_tol    : a motor's square side is within this share of a NEMA frame size
    plate_min   : a plate's second side is at least this many metres (room for a suction cup)
    washer      : a washer or spacer is at most this thick for its outer diameter
    """

    small: float = 0.3
    small_abs: float = 0.08
    round_tol: float = 0.08
    circle: float = 0.94
    hexagon: float = 3 * np.sqrt(3) / (2 * np.pi)
    hex_tol: float = 0.05
    elongated: float = 1.4
    head: float = 1.25
    head_at: tuple[float, ...] = (-0.48, -0.44, 0.44, 0.48)
    thin: float = 0.25
    square: tuple[float, float] = (0.6, 0.9)
    nema_tol: float = 0.015
    plate_min: float = 0.01
    washer: float = 0.5
    concentric: float = 0.02


SHAPE = ShapeSettings()


@dataclass
class ShapeFeatures:
    """Sizes (metres) and cross-section facts of one part.

    sides    : (3,) float, oriented bounding-box sides, smallest first
    axis     : "short" (a disc, ring or nut), "long" (a rod or screw) or "" (no round axis)
    outline  : section area / circumscribed circle area at mid-axis (1 round, 0.83 hexagon)
    bore     : whether the mid section has a hole
    bore_offset : distance of that hole's centre from the outline's centre / outline diameter
                  (0 for a nut or washer; an eccentric spacer's bore is off its hex)
    head     : largest end-section radius / mid-section radius (elongated parts)
    """

    sides: np.ndarray
    axis: str
    outline: float
    bore: bool
    head: float
    bore_offset: float = 0.0


def shape_features(part: Part, s: ShapeSettings = SHAPE) -> ShapeFeatures:
    """The cross-section facts of one part (see ShapeFeatures)."""
    import trimesh

    mesh = trimesh.Trimesh(part.vertices, part.faces, process=True)
    to_origin, extents = trimesh.bounds.oriented_bounds(mesh)
    order = np.argsort(extents)
    sides = np.asarray(extents)[order]
    a, b, c = sides
    hex_flats = abs(b / c - np.sqrt(3) / 2) <= s.round_tol / 2  # a hexagon across flats x corners
    if c - b <= s.round_tol * c or (hex_flats and a < b):
        axis, k = "short", order[0]
    elif b - a <= s.round_tol * b:
        axis, k = "long", order[2]
    else:
        return ShapeFeatures(sides, "", 0.0, False, 1.0)
    local = mesh.copy()
    local.apply_transform(to_origin)
    normal = np.eye(3)[k]
    length = extents[k]

    def section(t: float):
        """(outer polygon, number of holes in it) of the section at t in (-0.5, 0.5)."""
        cut = local.section(plane_origin=normal * (t * length), plane_normal=normal)
        if cut is None:
            return None, []
        planar, _ = cut.to_2D()
        polygons = [p for p in planar.polygons_closed if p is not None and p.area > 0]
        if not polygons:
            return None, []
        outer = max(polygons, key=lambda p: p.area)
        inside = [p for p in polygons if p is not outer]
        holes = [p for p in inside if outer.contains(p.representative_point())]
        return outer, holes

    def radius(t: float) -> float:
        outer, _ = section(t)
        return 0.0 if outer is None else float(np.sqrt(outer.area / np.pi))

    outer, holes = section(0.0)
    outline, bore, offset = 0.0, len(holes) > 0, 0.0
    if outer is not None:
        ring = np.asarray(outer.exterior.coords)
        centre = np.asarray(outer.centroid.coords[0])
        rad = np.linalg.norm(ring - centre, axis=1).max()
        outline = outer.area / (np.pi * rad ** 2)
        if holes:
            hole = max(holes, key=lambda p: p.area)
            offset = float(np.linalg.norm(np.asarray(hole.centroid.coords[0]) - centre) / (2 * rad))
    head = 1.0
    if axis == "long":
        mid = radius(0.0)
        if mid > 0:
            head = max(radius(t) for t in s.head_at) / mid
    return ShapeFeatures(sides, axis, float(outline), bore, float(head), offset)


NEMA_FRAMES_MM = {8: 20.0, 11: 28.2, 14: 35.2, 17: 42.3, 23: 56.4, 24: 60.0, 34: 86.0}


def shape_cue(f: ShapeFeatures, size: float, s: ShapeSettings = SHAPE) -> tuple[str, str, str]:
    """(task, flag or "", reason) the shape suggests, or ("", "", "") when it says nothing.

    size : the assembly's longest side, metres
    """
    a, b, c = f.sides
    small = c <= s.small * size and c <= s.small_abs
    square = (b, c) if f.axis == "short" else (a, b)
    squarish = s.square[0] <= f.outline <= s.square[1]  # a square section, corners cut or not
    for frame, side in NEMA_FRAMES_MM.items():
        if squarish and f.axis and all(abs(x - side / 1000) <= s.nema_tol * x for x in square):
            return "graspable", "value", f"shape: NEMA {frame} square frame, a stepper motor"
    hexagonal = abs(f.outline - s.hexagon) <= s.hex_tol
    round_ = f.outline >= s.circle
    if small and f.axis == "short" and hexagonal and f.bore and f.bore_offset <= s.concentric:
        return "nut", "", "shape: small hexagonal prism with a bore, a nut"
    if small and f.axis == "long" and round_ and not f.bore and f.head >= s.head \
            and c >= s.elongated * b:
        return "screw", "", "shape: small elongated solid of revolution with a head, a screw"
    if small and f.axis == "short" and round_ and f.bore and a <= s.washer * c:
        return "graspable", "", "shape: a ring (washer, spacer or wheel)"
    if a <= s.thin * b and b >= s.plate_min:
        return "plate", "", "shape: thin flat part, a plate"
    return "", "", ""


def shape_labels(silent: list[Part], parts: list[Part], s: ShapeSettings = SHAPE) -> None:
    """Give each part of `silent` (whose name gave no task) the labels its shape suggests.

    parts : the whole assembly, for its size. A cue sets source "inferred" with its reason.
    """
    if not silent:
        return
    lo = np.min([p.vertices.min(axis=0) for p in parts], axis=0)
    hi = np.max([p.vertices.max(axis=0) for p in parts], axis=0)
    size = float(np.max(hi - lo))
    for part in silent:
        if len(part.faces) == 0:
            continue
        task, flag, reason = shape_cue(shape_features(part, s), size, s)
        if not task:
            continue
        reasons = part.labels.source.setdefault("reasons", {})
        part.labels.task = task
        part.labels.source["task"] = "inferred"
        reasons["task"] = reason
        if flag and part.labels.source.get(flag) != "name":
            setattr(part.labels, flag, True)
            part.labels.source[flag] = "inferred"
            reasons[flag] = reason
