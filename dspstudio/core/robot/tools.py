"""The end-effector library E1-E7 (real dimensions, collision primitives) and the tool rules."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.sequence import HUMAN_TOOL as HUMAN  # the tool name of a manual step
from dspstudio.core.sequence import ROBOT_TOOL as ROBOT  # noqa: F401  ("the robot must")
from dspstudio.errors import DspError

TOOL_NAMES = ("E1", "E2", "E3", "E4", "E5", "E6", "E7")



@dataclass(frozen=True)
class Tool:
    """One end-effector; lengths in metres.

    The TCP frame: z is the approach direction (out of the tool, into the part), the origin is the
    point that meets the part (between the finger pads, at the wrench tip, at the cup face); the
    flange sits at z = -tcp_length. Gripper fingers close along x.
    """

    name: str
    kind: str  # "gripper" | "hex" | "socket" | "suction"
    description: str
    tcp_length: float  # flange to TCP
    body_size: tuple[float, float, float]  # box of the tool body behind the fingers / bit, x y z
    stroke: float = 0.0  # gripper: largest opening
    finger_length: float = 0.0
    finger_width: float = 0.0  # along y
    finger_thickness: float = 0.0  # along x
    key_size: float = 0.0  # hex key or socket across-flats
    thread: float = 0.0  # nominal thread diameter the wrench serves (M3 -> 0.003)
    bit_length: float = 0.0  # hex bit or socket length
    bit_diameter: float = 0.0  # socket outside diameter (hex: across corners of the key)
    cup_diameter: float = 0.0
    cup_height: float = 0.0

    @property
    def is_gripper(self) -> bool:
        return self.kind == "gripper"

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class Primitive:
    """A collision primitive in the TCP frame.

    kind    : "box" (size = full x y z), "cylinder" (radius, length; axis z) or "tube"
              (inner radius, outer radius, length; axis z)
    T       : (4, 4) float, primitive centre pose in the TCP frame
    engages : True for the piece that is meant to touch its own part (bit, socket, cup, pads)
    """

    kind: str
    size: tuple[float, ...]
    T: np.ndarray
    engages: bool = False


def _at(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


DEFAULT_TOOLS: dict[str, Tool] = {
    "E1": Tool(
        "E1",
        "gripper",
        "two-finger gripper, 85 mm stroke",
        0.163,
        (0.09, 0.06, 0.11),
        stroke=0.085,
        finger_length=0.045,
        finger_width=0.022,
        finger_thickness=0.010,
    ),
    "E2": Tool(
        "E2",
        "gripper",
        "two-finger gripper, 50 mm stroke",
        0.115,
        (0.07, 0.045, 0.08),
        stroke=0.050,
        finger_length=0.030,
        finger_width=0.016,
        finger_thickness=0.008,
    ),
    "E3": Tool(
        "E3",
        "gripper",
        "two-finger gripper, 50 mm stroke, long fingers",
        0.165,
        (0.07, 0.045, 0.08),
        stroke=0.050,
        finger_length=0.080,
        finger_width=0.014,
        finger_thickness=0.008,
    ),
    # wrenches: a slim driver with an 80 mm extension bit reaches heads seated among parts
    "E4": Tool(
        "E4",
        "hex",
        "M3 hex wrench (2.5 mm key, 80 mm bit)",
        0.170,
        (0.03, 0.03, 0.09),
        key_size=0.0025,
        thread=0.003,
        bit_length=0.080,
        bit_diameter=0.0029,
    ),
    "E5": Tool(
        "E5",
        "hex",
        "M4 hex wrench (3 mm key, 80 mm bit)",
        0.170,
        (0.03, 0.03, 0.09),
        key_size=0.003,
        thread=0.004,
        bit_length=0.080,
        bit_diameter=0.0035,
    ),
    "E6": Tool(
        "E6",
        "socket",
        "M6 socket wrench (10 mm, on a 70 mm extension)",
        0.160,
        (0.035, 0.035, 0.09),
        key_size=0.010,
        thread=0.006,
        bit_length=0.070,
        bit_diameter=0.016,
    ),
    "E7": Tool(
        "E7",
        "suction",
        "suction cup, 30 mm",
        0.110,
        (0.04, 0.04, 0.06),
        cup_diameter=0.030,
        cup_height=0.020,
    ),
}


def tool_primitives(tool: Tool, opening: float | None = None) -> list[Primitive]:
    """Collision primitives of `tool` in its TCP frame; grippers open to `opening` (m; stroke)."""
    bx, by, _ = tool.body_size
    if tool.is_gripper:
        w = tool.stroke if opening is None else min(opening, tool.stroke)
        tip = 0.0  # fingertips end at the TCP: a flat part is gripped without touching its seat
        fl = tool.finger_length
        zc = tip - fl / 2
        fingers = [
            Primitive(
                "box",
                (tool.finger_thickness, tool.finger_width, fl),
                _at(s * (w / 2 + tool.finger_thickness / 2), 0.0, zc),
            )
            for s in (-1.0, 1.0)
        ]
        palm_len = tool.tcp_length - (fl - tip)
        body = Primitive(
            "box",
            (max(bx, w + 2 * tool.finger_thickness), by, palm_len),
            _at(0.0, 0.0, -(fl - tip) - palm_len / 2),
        )
        return fingers + [body]
    if tool.kind in ("hex", "socket"):
        if tool.kind == "socket":  # a deep socket: hollow, the bolt's end goes into its bore
            bore = tool.key_size / np.cos(np.pi / 6) / 2
            size: tuple[float, ...] = (bore, tool.bit_diameter / 2, tool.bit_length)
            bit = Primitive("tube", size, _at(0.0, 0.0, -tool.bit_length / 2), engages=True)
        else:
            size = (tool.bit_diameter / 2, tool.bit_length)
            bit = Primitive("cylinder", size, _at(0.0, 0.0, -tool.bit_length / 2), engages=True)
        rest = tool.tcp_length - tool.bit_length
        body = Primitive("box", (bx, by, rest), _at(0.0, 0.0, -tool.bit_length - rest / 2))
        return [bit, body]
    cup = Primitive(
        "cylinder",
        (tool.cup_diameter / 2, tool.cup_height),
        _at(0.0, 0.0, -tool.cup_height / 2),
        engages=True,
    )
    rest = tool.tcp_length - tool.cup_height
    body = Primitive("box", (bx, by, rest), _at(0.0, 0.0, -tool.cup_height - rest / 2))
    return [cup, body]


@dataclass
class Shape:
    """A fastener's geometry as the tool rules and wrench contacts need it (metres).

    axes    : (3, 3) float, rows = oriented-box axes, sorted by extent ascending
    extents : (3,) float, oriented-box extents, ascending
    center  : (3,) float, oriented-box centre
    """

    axes: np.ndarray
    extents: np.ndarray
    center: np.ndarray
    thread: float = 0.0  # screw / bolt thread diameter (0 when not measured)
    head: float = 0.0  # screw / bolt head diameter
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))  # screw axis, head -> tip
    head_point: np.ndarray = field(default_factory=lambda: np.zeros(3))  # top of the head


def oriented_box(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Oriented bounding box of (n, 3) points: axes (3, 3) rows, extents (3,), centre (3,).

    Axes are sorted by extent, smallest first.
    """
    import trimesh

    to_origin, ext = trimesh.bounds.oriented_bounds(vertices)
    T = np.linalg.inv(to_origin)
    axes = T[:3, :3].T
    order = np.argsort(ext)
    return axes[order], np.asarray(ext)[order], T[:3, 3].copy()


def _radial_profile(part: Part, axis: np.ndarray, center: np.ndarray, fracs: np.ndarray):
    """Max distance from the axis line of plane sections at axial fractions (0 = axis start)."""
    import trimesh

    mesh = part.mesh
    t = (part.vertices - center) @ axis
    lo, hi = t.min(), t.max()
    radii = []
    for f in fracs:
        origin = center + axis * (lo + f * (hi - lo))
        lines = trimesh.intersections.mesh_plane(mesh, axis, origin)
        if len(lines) == 0:
            radii.append(0.0)
            continue
        pts = lines.reshape(-1, 3) - origin
        radial = pts - np.outer(pts @ axis, axis)
        radii.append(float(np.linalg.norm(radial, axis=1).max()))
    return np.array(radii), lo, hi


def screw_geometry(part: Part, settings: RobotSettings = DEFAULT_SETTINGS) -> Shape:
    """Oriented box plus thread and head diameter, axis (head -> tip) and head point of a fastener.

    The screw axis is the box axis whose two cross extents are the most alike (round in section);
    the head is the end with the larger section; the thread is the median section radius over
    `settings.thread_sections` of the shank, measured from the head.
    """
    axes, ext, center = oriented_box(part.vertices)
    ratios = []
    for a in range(3):
        e = np.delete(ext, a)
        ratios.append(e.min() / max(e.max(), 1e-12))
    a = int(np.argmax(np.array(ratios) + 1e-3 * ext / ext.max()))
    axis = axes[a] / np.linalg.norm(axes[a])
    ends, lo, hi = _radial_profile(part, axis, center, np.array([0.03, 0.97]))
    if ends[1] > ends[0]:  # head at the far end: flip so the axis runs head -> tip
        axis = -axis
        lo, hi = -hi, -lo
    fr = np.asarray(settings.thread_sections)
    r, lo, hi = _radial_profile(part, axis, center, fr)
    head, _, _ = _radial_profile(part, axis, center, np.array([0.03]))
    shape = Shape(axes, ext, center)
    shape.axis = axis
    shape.thread = 2.0 * float(np.median(r[r > 0])) if np.any(r > 0) else float(ext[0])
    shape.head = 2.0 * float(head[0])
    shape.head_point = center + axis * lo
    return shape


def flat_patches(
    part: Part, settings: RobotSettings = DEFAULT_SETTINGS, k: int = 1
) -> list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]]:
    """The k largest planar patches of a part, largest first.

    Each: (area m^2, smallest in-plane extent m, outward normal (3,), centre (3,), triangles
    (t, 3, 3)). Faces are grouped by normal and plane offset within the settings' tolerances.
    """
    v, f = part.vertices, part.faces
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-14
    if not np.any(ok):
        return []
    n = cross[ok] / area2[ok, None]
    tri, area = tri[ok], area2[ok] / 2
    d = np.einsum("ij,ij->i", n, tri[:, 0])
    qn = np.round(n / settings.flat_normal_tol).astype(np.int64)
    qd = np.round(d / settings.flat_offset_tol).astype(np.int64)
    keys = np.concatenate([qn, qd[:, None]], axis=1)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.ravel()
    sums = np.bincount(inv, weights=area)
    out = []
    angles = np.linspace(0, np.pi, 12, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    used = np.zeros(len(tri), dtype=bool)
    for g in np.argsort(-sums)[: 2 * k + 2]:
        seed = (inv == g) & ~used
        if not seed.any():
            continue
        # the plane of the group, and every face on it: a plane whose normal or offset lies on
        # a rounding boundary falls into two groups, which are one patch
        normal = (n[seed] * area[seed, None]).sum(axis=0)
        normal /= np.linalg.norm(normal)
        offset = float((d[seed] * area[seed]).sum() / area[seed].sum())
        sel = (~used & (1.0 - n @ normal < settings.flat_normal_tol)
               & (np.abs(tri.reshape(-1, 3) @ normal - offset).reshape(-1, 3).max(axis=1)
                  < settings.flat_offset_tol))  # fmt: skip
        sel |= seed
        used |= sel
        pts = tri[sel].reshape(-1, 3)
        u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(normal, u)
        # the smallest extent over a few in-plane directions approximates the patch's width
        proj = (pts @ np.stack([u, w], axis=1)) @ dirs.T
        span = float((proj.max(axis=0) - proj.min(axis=0)).min())
        centre = (tri[sel].mean(axis=1) * area[sel, None]).sum(axis=0) / area[sel].sum()
        out.append((float(area[sel].sum()), span, normal, centre, tri[sel]))
    out.sort(key=lambda p: -p[0])
    return out[:k]


def flat_patch(
    part: Part, settings: RobotSettings = DEFAULT_SETTINGS
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Largest planar patch: (area m^2, smallest in-plane extent m, normal (3,), centre (3,))."""
    p = flat_patches(part, settings, 1)
    if not p:
        return 0.0, 0.0, np.zeros(3), np.zeros(3)
    return p[0][:4]


@dataclass
class ToolChoice:
    """A part's tool ("E1".."E7" or "human") and a short human-readable reason."""

    tool: str
    reason: str


def _mm(x: float) -> str:
    return f"{x * 1000:.1f} mm"


def _gripper_for(width: float, longest: float, tools: dict[str, Tool], s: RobotSettings):
    """The smallest gripper whose stroke takes `width`; long fingers for long parts."""
    need = width + s.grip_clearance
    e2, e3, e1 = tools["E2"], tools["E3"], tools["E1"]
    if need <= e2.stroke:
        if longest >= s.long_part_ratio * e2.finger_length * 2:
            return "E3", (
                f"width {_mm(width)} fits the {_mm(e3.stroke)} stroke; long part "
                f"({_mm(longest)}) needs the long fingers"
            )
        return "E2", f"width {_mm(width)} fits the {_mm(e2.stroke)} stroke"
    if need <= e1.stroke:
        return "E1", f"width {_mm(width)} needs the {_mm(e1.stroke)} stroke"
    return None, f"width {_mm(width)} exceeds every gripper stroke"


def _seated_grip(what: str, width: float, tools: dict[str, Tool], s: RobotSettings) -> ToolChoice:
    """A fastener no wrench fits is gripped at its head (or flats) with the long fingers, which
    keep the gripper's body clear of the parts around the seat; E1 when E3's stroke is short."""
    e3, e1 = tools["E3"], tools["E1"]
    if width + s.grip_clearance <= e3.stroke:
        return ToolChoice("E3", f"{what}: gripped ({_mm(width)}) with the long fingers")
    if width + s.grip_clearance <= e1.stroke:
        return ToolChoice("E1", f"{what}: gripped ({_mm(width)}) with the {_mm(e1.stroke)} stroke")
    return ToolChoice("E1", f"{what} and {_mm(width)} exceeds every gripper stroke: no tool fits")


def _suction_for(part: Part, tools: dict[str, Tool], s: RobotSettings):
    area, span, _, _ = flat_patch(part, s)
    cup = tools["E7"].cup_diameter
    if span >= cup and area >= np.pi * cup**2 / 4:
        return (
            "E7",
            f"flat patch {area * 1e4:.1f} cm^2, {_mm(span)} wide, takes the {_mm(cup)} cup",
        )
    return (
        None,
        f"no flat patch wide enough for the {_mm(cup)} cup (widest {_mm(span)})",
    )


def assign_tool(
    part: Part,
    tools: dict[str, Tool] | None = None,
    settings: RobotSettings = DEFAULT_SETTINGS,
) -> ToolChoice:
    """The tool of a part by METHOD section 6; an operator override (`part.labels.tool`) wins.

    screw / bolt: thread diameter -> the smallest wrench E4 (M3), E5 (M4), E6 (M6) that serves it,
    a gripper on the head when the thread is larger; nut: the E6 socket when its across-flats
    matches, else a gripper; plate: suction when a flat patch takes the cup, else a gripper;
    graspable: a gripper by width (long fingers for long parts), else suction; manual: "human".
    """
    tools = DEFAULT_TOOLS if tools is None else tools
    lab = part.labels
    must = bool(lab.tool) and lab.tool.strip().lower() == ROBOT  # tool by the rules below
    if lab.tool and not must:
        name = lab.tool.strip().upper() if lab.tool.strip().lower() != HUMAN else HUMAN
        if name != HUMAN and name not in tools:
            raise DspError(
                f"part {part.name!r} has tool override {lab.tool!r}, which is not a tool; "
                f"use one of {', '.join(tools)}, 'robot' or 'human'"
            )
        return ToolChoice(name, "operator override")
    if lab.task == "manual" and not must:
        return ToolChoice(HUMAN, "task label 'manual': a human worker takes it out")
    _, ext, _ = oriented_box(part.vertices)
    width, longest = float(ext[0]), float(ext[2])
    if lab.task in ("screw", "bolt"):
        g = screw_geometry(part, settings)
        for name in ("E4", "E5", "E6"):
            t = tools[name]
            if g.thread <= t.thread + settings.thread_fit:
                return ToolChoice(name, f"{lab.task} thread {_mm(g.thread)} -> {t.description}")
        cross = float(np.delete(g.extents, np.argmax(np.abs(g.axes @ g.axis))).min())
        return _seated_grip(f"thread {_mm(g.thread)} larger than M6", cross, tools, settings)
    if lab.task == "nut":
        af = float(ext[1])  # the thin axis is the nut axis; the smaller cross extent = flats
        sock = tools["E6"]
        if abs(af - sock.key_size) <= settings.socket_fit:
            return ToolChoice("E6", f"nut {_mm(af)} across flats -> {sock.description}")
        return _seated_grip(f"nut {_mm(af)} across flats has no socket", af, tools, settings)
    if lab.task == "plate":
        name, why = _suction_for(part, tools, settings)
        if name:
            return ToolChoice(name, f"plate: {why}")
        gname, gwhy = _gripper_for(width, longest, tools, settings)
        return ToolChoice(gname or "E1", f"plate, {why}; {gwhy}")
    name, why = _gripper_for(width, longest, tools, settings)
    if name:
        return ToolChoice(name, why)
    sname, swhy = _suction_for(part, tools, settings)
    if sname:
        return ToolChoice(sname, f"{why}; {swhy}")
    return ToolChoice("E1", f"{why}; {swhy}: no tool fits")


def tools_from_dict(d: dict) -> dict[str, Tool]:
    """The default library with fields replaced from `d` ({"E1": {"stroke": 0.09}, ...})."""
    out = dict(DEFAULT_TOOLS)
    for name, fields_ in d.items():
        if name not in out:
            raise DspError(f"unknown tool {name!r} in the workcell file; use one of E1..E7")
        try:
            out[name] = replace(
                out[name],
                **{k: tuple(v) if isinstance(v, list) else v for k, v in fields_.items()},
            )
        except TypeError as e:
            raise DspError(f"tool {name} in the workcell file: {e}; fix the field name") from None
    return out
