"""The workcell: a Panda arm from its URDF, table, soft-jig slots, tool rack, drop area (TOML)."""

from __future__ import annotations

import sys
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dspstudio.core.robot.tools import DEFAULT_TOOLS, Tool, tools_from_dict
from dspstudio.errors import DspError

DEFAULT_WORKCELL = Path(__file__).parent / "data" / "workcell.toml"
# a worker's seconds to take out one part, by task (the workcell file's [human] changes them)
HUMAN_SECONDS = {"screw": 12.0, "bolt": 15.0, "nut": 10.0, "plate": 8.0, "graspable": 6.0,
                 "manual": 20.0}
ERD_PREFIX = "example-robot-data:"


def example_robot_data_dir() -> Path:
    """Folder of the robots that the example-robot-data package installs (cmeel prefix)."""
    for base in map(Path, sys.path):
        d = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise DspError("example-robot-data is not installed; run `pip install example-robot-data`")


def resolve_srdf(spec: str, relative_to: Path | None = None) -> Path:
    """An SRDF path from "example-robot-data:NAME" (the Panda's SRDF files) or a file path."""
    if spec.startswith(ERD_PREFIX):
        name = spec[len(ERD_PREFIX) :]
        path = example_robot_data_dir() / "panda_description" / "srdf" / f"{name}.srdf"
    else:
        path = Path(spec)
        if not path.is_absolute() and relative_to is not None:
            path = relative_to / path
    if not path.is_file():
        raise DspError(f"robot SRDF {spec!r} not found; fix [robot] srdf in the workcell file")
    return path


def disabled_pairs(srdf: Path) -> dict[frozenset[str], str]:
    """The link pairs an SRDF excludes from self-collision, with the reason ("Adjacent", "Never",
    "Default"), as MoveIt reads its <disable_collisions> entries."""
    root = ET.parse(srdf).getroot()
    return {
        frozenset((d.get("link1"), d.get("link2"))): d.get("reason", "")
        for d in root.iter("disable_collisions")
    }


def resolve_urdf(spec: str, relative_to: Path | None = None) -> Path:
    """A URDF path from "example-robot-data:NAME" (the Panda's URDF files) or a file path."""
    if spec.startswith(ERD_PREFIX):
        name = spec[len(ERD_PREFIX) :]
        path = example_robot_data_dir() / "panda_description" / "urdf" / f"{name}.urdf"
    else:
        path = Path(spec)
        if not path.is_absolute() and relative_to is not None:
            path = relative_to / path
    if not path.is_file():
        raise DspError(f"robot URDF {spec!r} not found; fix [robot] urdf in the workcell file")
    return path


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of URDF roll-pitch-yaw (fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def transform(xyz=(0.0, 0.0, 0.0), R: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) homogeneous transform."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = xyz
    return T


def yaw_matrix(deg: float) -> np.ndarray:
    """(3, 3) rotation about z by `deg` degrees."""
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def _origin(el) -> np.ndarray:
    o = el.find("origin") if el is not None else None
    xyz = np.zeros(3) if o is None else np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
    rpy = np.zeros(3) if o is None else np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
    return transform(xyz, rpy_matrix(rpy))


@dataclass
class LinkShape:
    """One collision primitive of an arm link: kind "sphere" (r,), "cylinder" (r, length), "box"."""

    link: int  # index into Arm.link_names
    kind: str
    size: tuple[float, ...]
    T: np.ndarray  # (4, 4) pose in the link frame


@dataclass
class Arm:
    """A serial arm from a URDF: joint chain, limits and primitive collision model.

    origins : (J, 4, 4) fixed transform of each movable joint in its parent link
    axes    : (J, 3) joint axes (revolute)
    lower, upper, velocity : (J,) joint limits (rad, rad/s)
    tail    : (4, 4) fixed transform from the last joint's link to the flange link
    """

    urdf: str
    joint_names: list[str]
    link_names: list[str]  # link after each joint, base first: len J + 1
    origins: np.ndarray
    axes: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    tail: np.ndarray
    shapes: list[LinkShape]
    base_link: str
    flange_link: str

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        """Frames of the base link and each joint's child link for joint vectors q.

        q : (B, J) float  ->  (B, J + 1, 4, 4) float, in the robot base frame
        """
        q = np.atleast_2d(q)
        B, J = q.shape
        out = np.empty((B, J + 1, 4, 4))
        out[:, 0] = np.eye(4)
        c, s = np.cos(q), np.sin(q)
        M = np.zeros((B, 4, 4))
        M[:, 3, 3] = 1.0
        T = out[:, 0]
        for j in range(J):
            K = self._K[j]
            M[:, :3, :3] = (
                self._I3 + s[:, j, None, None] * K + (1 - c[:, j])[:, None, None] * self._KK[j]
            )
            T = (T @ self.origins[j]) @ M
            out[:, j + 1] = T
        return out

    def __post_init__(self) -> None:
        a = self.axes / np.linalg.norm(self.axes, axis=1, keepdims=True)
        self._K = np.array([[[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]] for x in a])
        self._KK = self._K @ self._K
        self._I3 = np.eye(3)

    @property
    def shoulder(self) -> np.ndarray:
        """(3,) position of the first joint's frame in the base frame."""
        return self.origins[0][:3, 3].copy()

    @property
    def reach(self) -> float:
        """An upper bound of the flange's distance from the shoulder (sum of link offsets), m."""
        return float(sum(np.linalg.norm(T[:3, 3]) for T in self.origins[1:])
                     + np.linalg.norm(self.tail[:3, 3]))  # fmt: skip

    def flange(self, q: np.ndarray) -> np.ndarray:
        """(B, 4, 4) flange poses in the base frame for q (B, J)."""
        return self.link_frames(q)[:, -1] @ self.tail

    def chain(self):
        """The pytorch-kinematics serial chain base -> flange (float64, CPU)."""
        import pytorch_kinematics as pk
        import torch

        data = Path(self.urdf).read_bytes()
        ch = pk.build_serial_chain_from_urdf(data, self.flange_link, self.base_link)
        return ch.to(dtype=torch.float64, device="cpu")


def load_arm(urdf: Path, base_link: str, flange_link: str) -> Arm:
    """Parse the joint chain base_link -> flange_link and the links' primitive collision shapes."""
    root = ET.parse(urdf).getroot()
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    chain = []
    link = flange_link
    while link != base_link:
        if link not in joints:
            raise DspError(f"link {link!r} is not below {base_link!r} in {urdf}; fix [robot]")
        chain.append(joints[link])
        link = joints[link].find("parent").get("link")
    chain.reverse()
    names, links, origins, axes, lo, hi, vel = [], [base_link], [], [], [], [], []
    pending = np.eye(4)
    for j in chain:
        T = pending @ _origin(j)
        if j.get("type") == "fixed":
            pending = T
            continue
        if j.get("type") not in ("revolute", "continuous"):
            raise DspError(f"joint {j.get('name')} of {urdf} is not revolute; use a revolute arm")
        pending = np.eye(4)
        names.append(j.get("name"))
        links.append(j.find("child").get("link"))
        origins.append(T)
        ax = j.find("axis")
        axes.append([float(v) for v in (ax.get("xyz") if ax is not None else "1 0 0").split()])
        lim = j.find("limit")
        lo.append(float(lim.get("lower", -np.pi)) if lim is not None else -np.pi)
        hi.append(float(lim.get("upper", np.pi)) if lim is not None else np.pi)
        vel.append(float(lim.get("velocity", 1.0)) if lim is not None else 1.0)
    shapes = []
    for el in root.findall("link"):
        if el.get("name") not in links:
            continue
        idx = links.index(el.get("name"))
        for col in el.findall("collision"):
            g = col.find("geometry")
            T = _origin(col)
            if (s := g.find("sphere")) is not None:
                shapes.append(LinkShape(idx, "sphere", (float(s.get("radius")),), T))
            elif (c := g.find("cylinder")) is not None:
                size = (float(c.get("radius")), float(c.get("length")))
                shapes.append(LinkShape(idx, "cylinder", size, T))
            elif (b := g.find("box")) is not None:
                size = tuple(float(v) for v in b.get("size").split())
                shapes.append(LinkShape(idx, "box", size, T))
    return Arm(
        str(urdf), names, links, np.array(origins), np.array(axes, dtype=float),
        np.array(lo), np.array(hi), np.array(vel), pending, shapes, base_link, flange_link,
    )  # fmt: skip


def roll_matrix(deg: float) -> np.ndarray:
    """(3, 3) rotation about x by `deg` degrees."""
    a = np.radians(deg)
    return np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])


def pitch_matrix(deg: float) -> np.ndarray:
    """(3, 3) rotation about y by `deg` degrees."""
    a = np.radians(deg)
    return np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])


@dataclass
class Slot:
    """A soft-jig slot: the jig block's top centre `position` (3,), block size `jig` (3,), and the
    product's placement on it: `pitch` about y (90: its +x end down, -90: up), then `roll`
    about x (0 upright, 180 upside down, 90 on its side), then `yaw` about z, in degrees."""

    name: str
    position: np.ndarray
    yaw: float
    jig: np.ndarray
    roll: float = 0.0
    pitch: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) product-frame to world rotation of this placement."""
        return yaw_matrix(self.yaw) @ roll_matrix(self.roll) @ pitch_matrix(self.pitch)

    def product_pose(self, bbox: np.ndarray) -> np.ndarray:
        """(4, 4) world pose of a product frame whose bounding box (2, 3) sits on the jig."""
        R = self.rotation
        corners = np.array([[x, y, z] for x in bbox[:, 0] for y in bbox[:, 1] for z in bbox[:, 2]])
        w = corners @ R.T
        lo, hi = w.min(axis=0), w.max(axis=0)
        bottom = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        top = self.position + np.array([0.0, 0.0, self.jig[2]])
        return transform(top - bottom, R)


@dataclass
class Box:
    """A fixed box obstacle: centre (3,) and full size (3,), world frame."""

    name: str
    center: np.ndarray
    size: np.ndarray


@dataclass
class Workcell:
    """Arm, tools, table, slots, rack and drop area; the flange-to-tool mounting rotation."""

    arm: Arm
    home: np.ndarray  # (J,)
    flange_yaw: float
    ignore_links: list[str]
    table: Box
    slots: list[Slot]
    rack: Box
    drop_tcp: np.ndarray  # (3,)
    drop_bin: Box
    tools: dict[str, Tool] = field(default_factory=lambda: dict(DEFAULT_TOOLS))
    source: str = ""
    # the arm maker's per-joint limits (J,): rad/s, rad/s^2, rad/s^3
    vmax: np.ndarray | None = None
    amax: np.ndarray | None = None
    jmax: np.ndarray | None = None
    # link pairs never checked against each other (the SRDF's); the mounted tool counts as
    # `hand_link`, the link the robot's own hand is
    disabled: dict[frozenset[str], str] = field(default_factory=dict)
    hand_link: str = "panda_hand"
    # tool changes: seconds the exchange at the rack takes (leaving one tool in its dock and
    # taking the next, the last stretch into and out of the docks included), and the height of
    # the TCP above a dock where the planned path to and from that dock ends
    change_s: float = 4.0
    dock_hover: float = 0.05
    # seconds a worker takes to take out one part, by its task (a human step of a part that is
    # no manual part takes its own task's time: a screw the robot could not reach is unscrewed)
    human_s: dict[str, float] = field(default_factory=lambda: dict(HUMAN_SECONDS))

    def self_pairs(self) -> list[tuple[str, str]]:
        """The link pairs of the arm and its tool (as `hand_link`) checked for self-collision."""
        links = [*self.arm.link_names, self.hand_link]
        return [
            (a, b)
            for i, a in enumerate(links)
            for b in links[i + 1 :]
            if frozenset((a, b)) not in self.disabled
        ]

    def carried_links(self) -> list[str]:
        """Arm links a carried part is checked against: all but those adjacent to the hand."""
        return [
            n for n in self.arm.link_names
            if self.disabled.get(frozenset((n, self.hand_link))) != "Adjacent"
        ]  # fmt: skip

    def rack_docks(self) -> dict[str, np.ndarray]:
        """(3,) TCP-above-slot point per tool of the rack: the slots spread along the rack's
        longer side on its top, in the order of the tool library."""
        names = list(self.tools)
        c, size = self.rack.center, self.rack.size
        axis = 0 if size[0] >= size[1] else 1
        out = {}
        for i, name in enumerate(names):
            p = c.copy()
            p[axis] += size[axis] * ((i + 0.5) / len(names) - 0.5)
            p[2] = c[2] + size[2] / 2
            out[name] = p
        return out

    def flange_to_tcp(self, tool: Tool) -> np.ndarray:
        """(4, 4) TCP pose of `tool` in the flange frame."""
        return transform((0.0, 0.0, 0.0), yaw_matrix(self.flange_yaw)) @ transform(
            (0.0, 0.0, tool.tcp_length)
        )

    def product_poses(self, vertices: list[np.ndarray]) -> list[np.ndarray]:
        """(4, 4) world pose of the product frame on each slot's jig, for the product whose
        parts have these vertices (its bounding box sits on the jig)."""
        allv = np.concatenate(vertices)
        bbox = np.stack([allv.min(axis=0), allv.max(axis=0)])
        return [slot.product_pose(bbox) for slot in self.slots]

    def obstacles(self) -> list[Box]:
        """Fixed boxes of the workcell: table, every jig block, rack, drop bin."""
        jigs = [
            Box(f"jig {s.name}", s.position + np.array([0, 0, s.jig[2] / 2]), s.jig)
            for s in self.slots
        ]
        return [self.table, *jigs, self.rack, self.drop_bin]

    def as_dict(self) -> dict:
        """A JSON-ready summary stored with the results."""
        return {
            "source": self.source,
            "urdf": Path(self.arm.urdf).name,
            "joint_names": self.arm.joint_names,
            "home": self.home.tolist(),
            "slots": [
                {"name": s.name, "position": s.position.tolist(), "yaw": s.yaw, "roll": s.roll,
                 "pitch": s.pitch}
                for s in self.slots
            ],
            "drop_tcp": self.drop_tcp.tolist(),
            "limits": {
                "velocity": self.vmax.tolist(),
                "acceleration": self.amax.tolist(),
                "jerk": self.jmax.tolist(),
            },
            "self_pairs": [list(p) for p in self.self_pairs()],
            "rack": {"change_s": self.change_s, "hover": self.dock_hover},
            "human": dict(self.human_s),
        }


def _vec(d: dict, key: str, n: int, where: str) -> np.ndarray:
    try:
        v = np.asarray(d[key], dtype=float)
    except KeyError:
        raise DspError(f"workcell file: [{where}] needs `{key}`; add it") from None
    if v.shape != (n,):
        raise DspError(f"workcell file: [{where}] {key} must have {n} numbers")
    return v


def overlapping_jigs(slots: list[Slot]) -> tuple[str, str] | None:
    """The names of the first two slots whose jig blocks overlap (a shared face is no
    overlap), or None."""
    boxes = [(s.position - s.jig * [0.5, 0.5, 0], s.position + s.jig * [0.5, 0.5, 1])
             for s in slots]  # fmt: skip
    for i, (lo, hi) in enumerate(boxes):
        for j in range(i + 1, len(slots)):
            if np.all(np.minimum(hi, boxes[j][1]) - np.maximum(lo, boxes[j][0]) > 1e-9):
                return slots[i].name, slots[j].name
    return None


def load_workcell(path: str | Path | None = None) -> Workcell:
    """Read a workcell TOML file (None: the default one shipped with dspstudio)."""
    path = DEFAULT_WORKCELL if path is None else Path(path)
    try:
        d = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise DspError(f"workcell file {path} not found; give an existing TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise DspError(f"workcell file {path} is not valid TOML ({e}); fix it") from None
    r = d.get("robot", {})
    arm = load_arm(
        resolve_urdf(r.get("urdf", ERD_PREFIX + "panda_collision"), path.parent),
        r.get("base_link", "panda_link0"),
        r.get("flange_link", "panda_link8"),
    )
    home = _vec(r, "home", arm.dof, "robot")
    if np.any(home < arm.lower) or np.any(home > arm.upper):
        raise DspError("workcell file: [robot] home is outside the joint limits; fix it")
    slots = [
        Slot(
            s.get("name", f"S{i + 1}"),
            _vec(s, "position", 3, "slot"),
            float(s.get("yaw", 0.0)),
            _vec(s, "jig", 3, "slot"),
            float(s.get("roll", 0.0)),
            float(s.get("pitch", 0.0)),
        )
        for i, s in enumerate(d.get("slot", []))
    ]
    if not slots:
        raise DspError("workcell file has no [[slot]]; add at least one jig slot")
    overlapping = overlapping_jigs(slots)
    if overlapping:
        a, b = overlapping
        raise DspError(f"workcell file: the jig blocks of slots {a} and {b} overlap (every jig "
                       "is an obstacle in every slot); move one of them apart")
    t, rk, dr = d.get("table", {}), d.get("rack", {}), d.get("drop", {})
    lim = r.get("limits", {})
    vmax = _vec(lim, "velocity", arm.dof, "robot.limits") if "velocity" in lim else arm.velocity
    amax = _vec(lim, "acceleration", arm.dof, "robot.limits")
    jmax = _vec(lim, "jerk", arm.dof, "robot.limits")
    if np.any(vmax <= 0) or np.any(amax <= 0) or np.any(jmax <= 0):
        raise DspError("workcell file: [robot.limits] must be positive; fix them")
    change_s, hover = float(rk.get("change_s", 4.0)), float(rk.get("hover", 0.05))
    if change_s < 0 or hover < 0:
        raise DspError("workcell file: [rack] change_s and hover must not be negative; fix them")
    human = dict(HUMAN_SECONDS)
    for task, v in d.get("human", {}).items():
        if task not in HUMAN_SECONDS:
            raise DspError(f"workcell file: [human] {task} is no task; use "
                           f"{', '.join(HUMAN_SECONDS)}")
        if not isinstance(v, int | float) or isinstance(v, bool) or v < 0:
            raise DspError(f"workcell file: [human] {task} must be seconds, not negative; fix it")
        human[task] = float(v)
    srdf = r.get("srdf", ERD_PREFIX + "panda")
    disabled = disabled_pairs(resolve_srdf(srdf, path.parent)) if srdf else {}
    disabled |= {frozenset(p): "Workcell" for p in r.get("disable_collisions", [])}
    return Workcell(
        arm=arm,
        home=home,
        flange_yaw=float(r.get("flange_yaw", -45.0)),
        ignore_links=list(r.get("ignore_links", [arm.base_link])),
        table=Box("table", _vec(t, "center", 3, "table"), _vec(t, "size", 3, "table")),
        slots=slots,
        rack=Box("tool rack", _vec(rk, "center", 3, "rack"), _vec(rk, "size", 3, "rack")),
        drop_tcp=_vec(dr, "tcp", 3, "drop"),
        drop_bin=Box(
            "drop bin", _vec(dr, "bin_center", 3, "drop"), _vec(dr, "bin_size", 3, "drop")
        ),
        tools=tools_from_dict(d.get("tools", {})),
        source=str(path),
        vmax=vmax,
        amax=amax,
        jmax=jmax,
        disabled=disabled,
        hand_link=r.get("hand_link", "panda_hand"),
        change_s=change_s,
        dock_hover=hover,
        human_s=human,
    )
