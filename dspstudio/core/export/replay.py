"""An exported MCAP played back without a viewer: the scene at a moment, read from the file
alone (the robot's links from /robot_description's collision shapes placed by /tf_static and
/tf, the workcell, the mounted tool and the parts from their MarkerArrays), and a picture of it
drawn with the guide's rasteriser. For a person to check by eye what Foxglove or RViz will show.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dspstudio.core.export.mcap import pose_matrix
from dspstudio.core.export.render import png_bytes, rasterize
from dspstudio.core.export.viewer import WORLD, urdf_origin

ROBOT_COLOUR = (0.86, 0.86, 0.88)
LIGHT = np.array([0.35, -0.45, 0.82])


@dataclass
class Played:
    """Every message of the viewer topics of one file, decoded, in log-time order."""

    urdf: str
    static: dict[str, tuple[str, np.ndarray]]  # child frame -> (parent, (4, 4))
    tf: list[tuple[float, dict[str, tuple[str, np.ndarray]]]]
    parts: list[tuple[float, list]]  # (time s, markers)
    tools: list[tuple[float, list]]
    workcell: list
    joint_states: list[tuple[float, list[str], list[float]]] = field(default_factory=list)

    @property
    def span(self) -> tuple[float, float]:
        return self.tf[0][0], self.tf[-1][0]

    def frames_at(self, t: float) -> dict[str, np.ndarray]:
        """World pose (4, 4) of every frame at time t (the latest /tf at or before it)."""
        times = [s for s, _ in self.tf]
        k = max(0, int(np.searchsorted(times, t, side="right")) - 1)
        edges = {**self.static, **self.tf[k][1]}
        out = {WORLD: np.eye(4)}

        def pose(frame: str, depth: int = 0) -> np.ndarray | None:
            if frame in out:
                return out[frame]
            if frame not in edges or depth > 64:
                return None
            parent, T = edges[frame]
            above = pose(parent, depth + 1)
            if above is None:
                return None
            out[frame] = above @ T
            return out[frame]

        for frame in edges:
            pose(frame)
        return out

    def latest(self, stream: list[tuple[float, list]], t: float) -> list:
        before = [m for s, m in stream if s <= t + 1e-9]
        return before[-1] if before else []


def _matrix(tr) -> np.ndarray:
    """(4, 4) of a geometry_msgs Transform."""
    t, q = tr.translation, tr.rotation
    return pose_matrix([t.x, t.y, t.z, q.w, q.x, q.y, q.z])


def _pose_matrix(p) -> np.ndarray:
    """(4, 4) of a geometry_msgs Pose."""
    t, q = p.position, p.orientation
    return pose_matrix([t.x, t.y, t.z, q.w, q.x, q.y, q.z])


def play(path: str | Path) -> Played:
    """Decode the viewer topics of an exported MCAP."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics = ["/robot_description", "/tf_static", "/tf", "/dsp/parts", "/dsp/tool",
              "/dsp/workcell", "/joint_states"]  # fmt: skip
    urdf, static, tf, parts, tools, workcell, states = "", {}, [], [], [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=topics,
                                                                     log_time_order=True):
            t = message.log_time * 1e-9
            topic = channel.topic
            if topic == "/robot_description":
                urdf = msg.data
            elif topic in ("/tf_static", "/tf"):
                edges = {x.child_frame_id: (x.header.frame_id, _matrix(x.transform))
                         for x in msg.transforms}  # fmt: skip
                if topic == "/tf_static":
                    static.update(edges)
                else:
                    tf.append((t, edges))
            elif topic == "/dsp/parts":
                parts.append((t, list(msg.markers)))
            elif topic == "/dsp/tool":
                tools.append((t, list(msg.markers)))
            elif topic == "/dsp/workcell":
                workcell = list(msg.markers)
            else:
                states.append((t, list(msg.name), list(msg.position)))
    if not urdf or not tf:
        from dspstudio.errors import DspError

        raise DspError(f"{path} has no robot to show (no /robot_description or /tf): it was "
                       "exported by an earlier dspstudio; export it again")
    return Played(urdf, static, tf, parts, tools, workcell, states)


def _solid(kind: str, size, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (F, 3, 3) and normals (F, 3) of a primitive posed at T (world)."""
    import trimesh

    if kind == "box":
        mesh = trimesh.creation.box(extents=size)
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=1, radius=size[0])
    else:  # cylinder: radius, length
        mesh = trimesh.creation.cylinder(radius=size[0], height=size[1], sections=16)
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    return _posed(tri, T)


def _posed(tri: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    world = tri @ T[:3, :3].T + T[:3, 3]
    n = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return world, n


def _robot_shapes(urdf: str):
    """(link, kind, size, origin) of every collision shape of the URDF's links."""
    root = ET.fromstring(urdf)
    out = []
    for link in root.findall("link"):
        for col in link.findall("collision"):
            g = col.find("geometry")
            if g is None:
                continue
            T = urdf_origin(col)
            if (s := g.find("sphere")) is not None:
                out.append((link.get("name"), "sphere", (float(s.get("radius")),), T))
            elif (c := g.find("cylinder")) is not None:
                out.append((link.get("name"), "cylinder",
                            (float(c.get("radius")), float(c.get("length"))), T))  # fmt: skip
            elif (b := g.find("box")) is not None:
                out.append((link.get("name"), "box",
                            tuple(float(v) for v in b.get("size").split()), T))  # fmt: skip
    return out


def scene_at(played: Played, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles (F, 3, 3), normals (F, 3) and colours (F, 3) of the scene at time t (s)."""
    frames = played.frames_at(t)
    tris, normals, colours = [], [], []

    def add(tri, n, colour) -> None:
        tris.append(tri)
        normals.append(n)
        colours.append(np.tile(np.asarray(colour[:3], float), (len(tri), 1)))

    for link, kind, size, T in _robot_shapes(played.urdf):
        if link in frames:
            add(*_solid(kind, size, frames[link] @ T), ROBOT_COLOUR)
    markers = (played.workcell + played.latest(played.tools, t)
               + played.latest(played.parts, t))  # fmt: skip
    for m in markers:
        frame = frames.get(m.header.frame_id)
        if frame is None or m.action != 0:
            continue
        T = frame @ _pose_matrix(m.pose)
        colour = (m.color.r, m.color.g, m.color.b)
        if m.type == 11 and m.points:
            p = np.array([[q.x, q.y, q.z] for q in m.points]).reshape(-1, 3, 3)
            add(*_posed(p, T), colour)
        elif m.type == 1:
            add(*_solid("box", (m.scale.x, m.scale.y, m.scale.z), T), colour)
        elif m.type == 3:
            add(*_solid("cylinder", (m.scale.x / 2, m.scale.z), T), colour)
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(tris), np.concatenate(normals), np.concatenate(colours)


def picture(played: Played, t: float, width: int = 640, height: int = 480) -> np.ndarray:
    """(h, w, 3) uint8 picture of the scene at time t, seen from the front right, above."""
    tri, normals, colours = scene_at(played, t)
    towards = np.array([1.6, -1.1, 1.0])
    towards /= np.linalg.norm(towards)
    right = np.cross([0.0, 0.0, 1.0], towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    cam = np.stack([right, up, towards])
    # frame the robot's reach around the table: the same framing at every moment
    box = np.array([[-0.2, -0.55, 0.0], [0.85, 0.55, 0.75]])
    corners = np.array(np.meshgrid(*zip(*box), indexing="ij")).reshape(3, -1).T @ cam[:2].T
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    scale = float(np.min(np.array([width, height]) * 0.92 / (hi - lo)))
    centre = (lo + hi) / 2
    xy = (tri @ cam[:2].T - centre) * scale
    xy = np.stack([width / 2 + xy[..., 0], height / 2 - xy[..., 1]], axis=-1)
    ids = rasterize(xy, -(tri @ cam[2]), width, height)
    shade = 0.35 + 0.65 * np.abs(normals @ (LIGHT / np.linalg.norm(LIGHT)))
    lit = np.clip(colours * shade[:, None], 0, 1)
    table = np.vstack([[0.97, 0.97, 0.97], lit])
    return np.rint(table[ids + 1] * 255).astype(np.uint8)


def moments(played: Played, count: int = 3) -> list[float]:
    """`count` moments spread over the plan, each just after the robot took a part (the tool
    carrying it); moments of /dsp/parts changes when the robot carries fewer parts."""
    from dspstudio.core.export.viewer import TCP_FRAME

    carried = [s for s, markers in played.parts
               if any(m.header.frame_id == TCP_FRAME and m.action == 0 for m in markers)]
    changes = carried if len(carried) >= count else [s for s, _ in played.parts]
    if len(changes) < count:
        start, end = played.span
        return list(np.linspace(start, end, count))
    picks = np.linspace(0, len(changes) - 1, count)
    return [changes[int(round(k))] + 0.4 for k in picks]


def write_pictures(path: str | Path, folder: str | Path, count: int = 3) -> list[Path]:
    """PNG pictures of an MCAP at `count` moments of its plan, into `folder`; their paths."""
    played = play(path)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k, t in enumerate(moments(played, count)):
        target = folder / f"{Path(path).stem}-{k + 1}-{t:.1f}s.png"
        target.write_bytes(png_bytes(picture(played, t)))
        out.append(target)
    return out
