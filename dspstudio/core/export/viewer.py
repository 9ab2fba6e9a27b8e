"""What a robot engineer watches a plan in (Foxglove's 3D panel, RViz): the robot's model, its
joint states and transforms over time, the workcell, the product's parts on their jig and in the
tool, and each robot step's planned path as MoveIt displays it.

`SceneTopics` writes these topics into the MCAP of `write_mcap` (core/export/mcap.py), along
its timeline; all in ROS 2's own types (ros_msgs.py), frames rooted at `world` (the robot base
sits at its origin, z up, as in the workcell file):

/robot_description        std_msgs/String, latched: the workcell's URDF without the arm maker's
                          hand, with the tool mount `dsp_tool` on the flange
/tf_static                tf2_msgs/TFMessage, latched: the URDF's fixed joints, world -> the
                          robot base, world -> dsp_product_slot<i> (the product on jig i)
/tf                       tf2_msgs/TFMessage: every movable joint's link, dsp_tool -> dsp_tcp
                          (the mounted tool's TCP), at every /joint_states sample
/joint_states             sensor_msgs/JointState: along every trajectory at RATE_HZ, at rest at
                          HOLD_HZ between them
/display_planned_path     moveit_msgs/DisplayTrajectory: each robot step's and tool change's path
/dsp/workcell             visualization_msgs/MarkerArray, latched: table, jigs, rack, drop bin
/dsp/tool                 visualization_msgs/MarkerArray: the mounted tool, in dsp_tcp
/dsp/parts                visualization_msgs/MarkerArray: the parts still in the product (one
                          marker each, namespace "parts", coloured by who takes them out; the
                          step's part highlighted) on their jig or carried in the tool, and the
                          step's words (namespace "step"); each message is the whole state
                          (DELETEALL first), so a viewer that jumps in time shows it right
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.export.ros_msgs import msgdef, ros2_name
from dspstudio.core.robot.tools import tool_primitives
from dspstudio.core.robot.workcell import Workcell, rpy_matrix, transform

WORLD = "world"
TOOL_FRAME = "dsp_tool"  # the tool mount: the flange turned by the workcell's flange_yaw
TCP_FRAME = "dsp_tcp"  # the mounted tool's TCP (z out of the tool), moves with the tool
SLOT_FRAME = "dsp_product_slot{}"  # the product's frame on jig i (as /dsp/contact uses it)
RATE_HZ = 30.0  # /joint_states and /tf along a trajectory
HOLD_HZ = 2.0  # ... while the arm is at rest (a human step, a pause)
RETURN_SPEED = 0.5  # of the joint velocity limits, the arm's unplanned way back to a start
PART_TRIANGLES = 8000  # triangles of all the parts in one /dsp/parts message (meshes thinned)
COLOURS = {
    "robot": (0.27, 0.51, 0.85, 1.0),
    "human": (0.93, 0.55, 0.18, 1.0),
    "base": (0.62, 0.62, 0.62, 1.0),
    "now": (1.0, 0.86, 0.1, 1.0),
}
WORKCELL_COLOUR = (0.78, 0.78, 0.74, 0.6)
TOOL_COLOUR = (0.35, 0.35, 0.38, 1.0)
# rosbag2's QoS of a latched topic (reliable, transient local, keep last 1): `ros2 bag play`
# offers it again, so a late subscriber (RViz's RobotModel) still gets the description
LATCHED_QOS = (
    "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)
LATCHED = ("/robot_description", "/tf_static", "/dsp/workcell")


@dataclass
class Joint:
    """One URDF joint: `origin` (4, 4) is the child's frame in the parent's at zero."""

    name: str
    kind: str  # revolute, continuous, prismatic, fixed
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray

    @property
    def moves(self) -> bool:
        return self.kind in ("revolute", "continuous", "prismatic")

    def at(self, q: float) -> np.ndarray:
        """(4, 4) the child's frame in the parent's at joint value q."""
        if self.kind == "prismatic":
            return self.origin @ transform(self.axis * q)
        if self.kind in ("revolute", "continuous"):
            return self.origin @ transform(R=_rotation(self.axis, q))
        return self.origin


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def urdf_origin(el) -> np.ndarray:
    """(4, 4) of a URDF element's <origin> (identity without one)."""
    o = el.find("origin")
    xyz = [0.0] * 3 if o is None else [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [0.0] * 3 if o is None else [float(v) for v in o.get("rpy", "0 0 0").split()]
    return transform(xyz, rpy_matrix(np.array(rpy)))


def description(wc: Workcell) -> tuple[str, list[Joint]]:
    """The robot_description URDF and its joints: the workcell's URDF without the links below
    the flange (the arm maker's hand: dspstudio mounts its own tools there), with the tool
    mount `dsp_tool` fixed to the flange, turned by the workcell's flange_yaw."""
    root = ET.parse(wc.arm.urdf).getroot()
    joints = root.findall("joint")
    below, grew = set(), True
    while grew:
        grew = False
        for j in joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            if (parent == wc.arm.flange_link or parent in below) and child not in below:
                below.add(child)
                grew = True
    for el in list(root):
        if el.tag == "link" and el.get("name") in below:
            root.remove(el)
        elif el.tag == "joint" and el.find("child").get("link") in below:
            root.remove(el)
        elif el.tag == "transmission":  # of the removed hand's joints; the arm's need none here
            root.remove(el)
    ET.SubElement(root, "link", name=TOOL_FRAME)
    mount = ET.SubElement(root, "joint", name=f"{TOOL_FRAME}_joint", type="fixed")
    ET.SubElement(mount, "parent", link=wc.arm.flange_link)
    ET.SubElement(mount, "child", link=TOOL_FRAME)
    ET.SubElement(mount, "origin", xyz="0 0 0", rpy=f"0 0 {np.radians(wc.flange_yaw):.12g}")
    out = []
    for j in root.findall("joint"):
        axis = j.find("axis")
        out.append(Joint(
            j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"),
            urdf_origin(j), np.array([float(v) for v in (axis.get("xyz") if axis is not None
                                                     else "1 0 0").split()]),
        ))  # fmt: skip
    return ET.tostring(root, encoding="unicode"), out


def thin_mesh(vertices: np.ndarray, faces: np.ndarray, most: int) -> tuple[np.ndarray, np.ndarray]:
    """A mesh of at most `most` triangles looking like the given one, for a viewer: vertices
    merged on the coarsest grid that keeps the shape (vertex clustering), finer grids tried
    while they stay within `most`. Its own mesh when small enough."""
    if len(faces) <= most:
        return vertices, faces
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    span = float(np.max(hi - lo)) or 1.0
    best = None
    cells = 2
    while cells <= 512:
        key = np.floor((vertices - lo) / span * cells).astype(np.int64)
        _, cluster = np.unique(key, axis=0, return_inverse=True)
        cluster = cluster.ravel()
        f = cluster[faces]
        keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        f = np.unique(np.sort(f[keep], axis=1), axis=0, return_index=True)[1]
        f = cluster[faces][keep][np.sort(f)]
        if len(f) > most:
            break
        sums = np.zeros((cluster.max() + 1, 3))
        np.add.at(sums, cluster, vertices)
        v = sums / np.bincount(cluster)[:, None]
        best = (v, f)
        cells *= 2
    if best is None:  # even two cells a side are too many: the part's box
        return _box(lo, hi)
    return best


def _box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    box = trimesh.creation.box(extents=hi - lo)
    return np.asarray(box.vertices) + (lo + hi) / 2, np.asarray(box.faces)


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _pose(T: np.ndarray) -> dict:
    x, y, z, w = _quaternion(T[:3, :3])
    return {"position": dict(zip("xyz", map(float, T[:3, 3]), strict=True)),
            "orientation": {"x": x, "y": y, "z": z, "w": w}}


def _transform(T: np.ndarray) -> dict:
    p = _pose(T)
    return {"translation": p["position"], "rotation": p["orientation"]}


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = s / 4
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    n = float(np.linalg.norm(q))
    return tuple(float(v) / n for v in q)


@dataclass
class ViewerScene:
    """What the viewer topics need beyond the plan: the workcell the motions were made in and
    the analysed parts (matrix order, ids set: the plan's part ids), meshes in the product frame,
    placed on each jig as `simulate` placed them."""

    wc: Workcell
    parts: list[Part]
    triangles: int = PART_TRIANGLES

    def product_poses(self) -> list[np.ndarray]:
        return self.wc.product_poses([p.vertices for p in self.parts])


@dataclass
class SceneTopics:
    """Writes the viewer topics into an mcap_ros2 Writer along the export's timeline."""

    writer: object
    scene: ViewerScene
    agents: dict[int, str]  # part id -> robot, human or base
    q: np.ndarray = field(init=False)
    tool: str | None = None
    at: int = 0  # ns: the last /joint_states sample written
    last: np.ndarray | None = None  # ... and its joint values

    def __post_init__(self) -> None:
        w, wc = self.writer, self.scene.wc
        self.urdf, self.joints = description(wc)
        self.moving = [j for j in self.joints if j.moves]
        self.arm_names = list(wc.arm.joint_names)
        self.q = np.asarray(wc.home, dtype=float).copy()
        self.schemas = {
            name: w.register_msgdef(ros2_name(name), msgdef(name))
            for name in ("std_msgs/String", "tf2_msgs/TFMessage", "sensor_msgs/JointState",
                         "visualization_msgs/MarkerArray", "moveit_msgs/DisplayTrajectory")
        }  # fmt: skip
        self.meshes = self._meshes()
        self.slot = 0
        self.remaining = [p.id for p in self.scene.parts]
        self.seq = 0

    # -- writing --------------------------------------------------------------------------------

    def _write(self, topic: str, kind: str, message: dict, t: int) -> None:
        schema = self.schemas[kind]
        if topic in LATCHED and topic not in self.writer._channel_ids:
            # mcap_ros2 registers a channel without metadata; a latched one carries rosbag2's
            # QoS, so the channel is registered here, as rosbag2 does, before its first message
            self.writer._channel_ids[topic] = self.writer._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema.id,
                metadata={"offered_qos_profiles": LATCHED_QOS})  # fmt: skip
        self.seq += 1
        self.writer.write_message(topic, schema, message, log_time=t, publish_time=t,
                                  sequence=self.seq)  # fmt: skip

    def start(self, t: int) -> None:
        """The latched topics, the arm at home, the product whole on its first jig."""
        self._write("/robot_description", "std_msgs/String", {"data": self.urdf}, t)
        static = [self._tf(WORLD, self.scene.wc.arm.base_link, np.eye(4), t)]
        static += [self._tf(j.parent, j.child, j.origin, t) for j in self.joints if not j.moves]
        static += [self._tf(WORLD, SLOT_FRAME.format(i), T, t)
                   for i, T in enumerate(self.scene.product_poses())]  # fmt: skip
        self._write("/tf_static", "tf2_msgs/TFMessage", {"transforms": static}, t)
        self._write("/dsp/workcell", "visualization_msgs/MarkerArray",
                    {"markers": self._workcell_markers(t)}, t)  # fmt: skip
        self._tool_markers(t)
        self._parts(t, now=None, words="")
        self._sample(t, self.q)

    def rest(self, until: int) -> None:
        """The arm at rest from the last sample to `until` (ns), sampled at HOLD_HZ."""
        step = int(1e9 / HOLD_HZ)
        t = self.at + step
        while t < until:
            self._sample(t, self.q)
            t += step
        if until > self.at:
            self._sample(until, self.q)

    def go_to(self, t: int, names, start) -> int:
        """Before a trajectory that does not start where the arm is (each motion starts at
        home and ends over the drop bin; the way back is not planned): the arm moved joint by
        joint to its start, on a cosine profile within the workcell's joint velocities, from t.
        Returns the time it takes (ns), 0 when the arm is there (README: the way back)."""
        goal = np.array([start[names.index(n)] if n in names else self.q[i]
                         for i, n in enumerate(self.arm_names)], dtype=float)  # fmt: skip
        delta = goal - self.q
        if np.max(np.abs(delta)) <= 1e-9:
            return 0
        self.rest(t)
        vmax = np.asarray(self.scene.wc.vmax if self.scene.wc.vmax is not None
                          else self.scene.wc.arm.velocity, dtype=float)  # fmt: skip
        seconds = float(np.max(np.abs(delta) * np.pi / 2 / (RETURN_SPEED * vmax)))
        start_q = self.q.copy()
        for s in [*np.arange(0.0, seconds, 1.0 / RATE_HZ), seconds]:
            q = start_q + delta * (1 - np.cos(np.pi * s / seconds)) / 2
            self._sample(t + int(round(s * 1e9)), q)
        self.q = goal
        return self.at - t

    def human_step(self, t: int, seconds_ns: int, number: int, part: int, name: str,
                   why: str | None) -> None:  # fmt: skip
        """A human step: the robot pauses, the part is highlighted and named, then gone."""
        self.rest(t)
        words = f"step {number}: a human takes out {name}" + (f" ({why})" if why else "")
        self._parts(t, now=part, words=words)
        self.rest(t + seconds_ns)
        self._remove(part)
        self._parts(t + seconds_ns, now=None, words="")

    def base_step(self, t: int, number: int, part: int, name: str) -> None:
        """The last step: the base part left on its jig; the product is taken apart."""
        self.rest(t)
        self._parts(t, now=part, words=f"step {number}: {name} is the base, left on the jig")
        self._remove(part)
        self._parts(t + 1, now=None, words="taken apart")

    def tool_change(self, t: int, names, points, times, old: str, new: str,
                    phases) -> None:  # fmt: skip
        """A tool change at the rack: `old` until phases[0], no tool, `new` from phases[1]."""
        self.rest(t)
        self._planned(t, names, points, times, f"tool change {old} -> {new}")
        switch = [(phases[0], None), (phases[1], new)]
        self._along(t, names, points, times, switch=switch)

    def robot_step(self, t: int, names, points, times, number: int, part: int, name: str,
                   tool: str, slot: int, contact: list[float] | None, grasp: float) -> None:
        """A robot step: highlighted on its jig, carried in the tool from the grasp, dropped."""
        from dspstudio.core.export.mcap import pose_matrix

        self.rest(t)
        self.slot = slot
        if self.tool != tool:
            self.tool = tool
            self._tool_markers(t)
        self._parts(t, now=part, words=f"step {number}: the robot takes out {name} with {tool}")
        self._planned(t, names, points, times, f"step {number}: {name}")
        carried = None if contact is None else np.linalg.inv(pose_matrix(contact))
        self._along(t, names, points, times, carry=(grasp, part, carried, number, name))
        self._remove(part)
        self._parts(self.at, now=None, words="")

    # -- pieces ---------------------------------------------------------------------------------

    def _along(self, t0: int, names, points, times, switch=(), carry=None) -> None:
        """/joint_states and /tf along a trajectory at RATE_HZ (its own samples' times kept at
        both ends); tool switches and the carried part at their times."""
        points, times = np.asarray(points, float), np.asarray(times, float)
        idx = [names.index(n) if n in names else None for n in self.arm_names]
        grid = np.arange(0.0, float(times[-1]), 1.0 / RATE_HZ)
        grid = np.append(grid, float(times[-1]))
        switch = list(switch)
        for s in grid:
            q = np.array([np.interp(s, times, points[:, k]) if k is not None else self.q[i]
                          for i, k in enumerate(idx)])  # fmt: skip
            t = t0 + int(round(s * 1e9))
            while switch and s >= switch[0][0] - 1e-9:
                self.tool = switch.pop(0)[1]
                self._tool_markers(t)
            if carry is not None and s >= carry[0] - 1e-9:
                grasp, part, carried, number, name = carry
                words = f"step {number}: the robot takes out {name} with {self.tool}"
                self._parts(t, now=part, words=words, carried=carried)
                carry = None
            self._sample(t, q)
        self.q = np.array([points[-1, k] if k is not None else self.q[i]
                           for i, k in enumerate(idx)])  # fmt: skip

    def _sample(self, t: int, q: np.ndarray) -> None:
        if self.last is not None and t <= self.at:  # one state per moment
            if np.array_equal(q, self.last):
                return
            t = self.at + 1
        self.at, self.last = t, np.array(q, dtype=float)
        header = {"stamp": _stamp(t), "frame_id": ""}
        values = dict(zip(self.arm_names, map(float, q), strict=True))
        self._write("/joint_states", "sensor_msgs/JointState",
                    {"header": header, "name": [j.name for j in self.moving],
                     "position": [values.get(j.name, 0.0) for j in self.moving]}, t)  # fmt: skip
        frames = [self._tf(j.parent, j.child, j.at(values.get(j.name, 0.0)), t)
                  for j in self.moving]  # fmt: skip
        tool = self.scene.wc.tools.get(self.tool) if self.tool else None
        tcp = transform((0.0, 0.0, tool.tcp_length if tool else 0.0))
        frames.append(self._tf(TOOL_FRAME, TCP_FRAME, tcp, t))
        self._write("/tf", "tf2_msgs/TFMessage", {"transforms": frames}, t)

    def _tf(self, parent: str, child: str, T: np.ndarray, t: int) -> dict:
        return {"header": {"stamp": _stamp(t), "frame_id": parent}, "child_frame_id": child,
                "transform": _transform(T)}

    def _planned(self, t: int, names, points, times, what: str) -> None:
        start = {"header": {"stamp": _stamp(t), "frame_id": WORLD},
                 "name": list(self.arm_names), "position": [float(v) for v in self.q]}
        points = np.asarray(points, float)
        traj = {
            "header": {"stamp": _stamp(t), "frame_id": self.scene.wc.arm.base_link},
            "joint_names": list(names),
            "points": [{"positions": points[i].tolist(),
                        "time_from_start": _stamp(int(round(float(times[i]) * 1e9)))}
                       for i in range(len(points))],
        }  # fmt: skip
        self._write("/display_planned_path", "moveit_msgs/DisplayTrajectory",
                    {"model_id": what, "trajectory": [{"joint_trajectory": traj}],
                     "trajectory_start": {"joint_state": start}}, t)  # fmt: skip

    def _meshes(self) -> dict[int, list[dict]]:
        """Each part's triangle corners (thinned to its share of the budget) as Points."""
        parts = self.scene.parts
        share = max(12, self.scene.triangles // max(len(parts), 1))
        out = {}
        for p in parts:
            v, f = thin_mesh(np.asarray(p.vertices, float), np.asarray(p.faces), share)
            corners = v[f].reshape(-1, 3)
            out[p.id] = [{"x": x, "y": y, "z": z} for x, y, z in corners.tolist()]
        return out

    def _remove(self, part: int) -> None:
        if part in self.remaining:
            self.remaining.remove(part)

    def _parts(self, t: int, now: int | None, words: str, carried=None) -> None:
        """The whole state of the product: DELETEALL, then every remaining part (the step's
        part highlighted, or in the TCP frame when carried), then the step's words."""
        frame = SLOT_FRAME.format(self.slot)
        markers = [{"header": {"stamp": _stamp(t), "frame_id": frame}, "ns": "parts", "id": 0,
                    "action": 3}]  # fmt: skip
        for pid in self.remaining:
            held = carried is not None and pid == now
            colour = COLOURS["now"] if pid == now else COLOURS[self.agents.get(pid, "human")]
            markers.append({
                "header": {"stamp": _stamp(t), "frame_id": TCP_FRAME if held else frame},
                "ns": "parts", "id": int(pid), "type": 11, "action": 0,
                "pose": _pose(carried if held else np.eye(4)),
                "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
                "color": dict(zip("rgba", colour, strict=True)), "frame_locked": held,
                "points": self.meshes[pid], "text": "",
            })  # fmt: skip
        if words:
            top = transform((0.0, 0.0, 0.25))
            markers.append({
                "header": {"stamp": _stamp(t), "frame_id": frame}, "ns": "step", "id": 0,
                "type": 9, "action": 0, "pose": _pose(top), "scale": {"z": 0.03},
                "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}, "text": words,
            })  # fmt: skip
        self._write("/dsp/parts", "visualization_msgs/MarkerArray", {"markers": markers}, t)

    def _workcell_markers(self, t: int) -> list[dict]:
        out = []
        for k, box in enumerate(self.scene.wc.obstacles()):
            out.append({
                "header": {"stamp": _stamp(t), "frame_id": WORLD}, "ns": "workcell", "id": k,
                "type": 1, "action": 0, "pose": _pose(transform(box.center)),
                "scale": dict(zip("xyz", map(float, box.size), strict=True)),
                "color": dict(zip("rgba", WORKCELL_COLOUR, strict=True)), "text": box.name,
            })  # fmt: skip
        return out

    def _tool_markers(self, t: int) -> None:
        """The mounted tool's primitives in the TCP frame (none: an empty flange)."""
        markers = [{"header": {"stamp": _stamp(t), "frame_id": TCP_FRAME}, "ns": "tool",
                    "id": 0, "action": 3}]  # fmt: skip
        tool = self.scene.wc.tools.get(self.tool) if self.tool else None
        for k, prim in enumerate(tool_primitives(tool) if tool else []):
            if prim.kind == "box":
                kind, scale = 1, dict(zip("xyz", map(float, prim.size), strict=True))
            else:  # cylinder (radius, length) or tube (inner, outer, length): drawn solid
                r, length = float(prim.size[-2]), float(prim.size[-1])
                kind, scale = 3, {"x": 2 * r, "y": 2 * r, "z": length}
            markers.append({
                "header": {"stamp": _stamp(t), "frame_id": TCP_FRAME}, "ns": "tool",
                "id": k + 1, "type": kind, "action": 0, "pose": _pose(prim.T), "scale": scale,
                "color": dict(zip("rgba", TOOL_COLOUR, strict=True)), "frame_locked": True,
            })  # fmt: skip
        self._write("/dsp/tool", "visualization_msgs/MarkerArray", {"markers": markers}, t)

