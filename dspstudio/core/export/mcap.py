"""MCAP export of a plan: ROS 2 (CDR) trajectories, contact poses and the plan JSON; and the
reader that rebuilds each trajectory's Segment from such a file, for the verifier."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.plan import Plan, PlanStep
from dspstudio.errors import DspError

if TYPE_CHECKING:
    from dspstudio.core.export.viewer import ViewerScene
    from dspstudio.core.robot.verify import Segment

SEP = "=" * 80 + "\n"
TIME = "int32 sec\nuint32 nanosec\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"

JOINT_TRAJECTORY = (
    "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points\n"
    + SEP + "MSG: std_msgs/Header\n" + HEADER
    + SEP + "MSG: builtin_interfaces/Time\n" + TIME
    + SEP + "MSG: trajectory_msgs/JointTrajectoryPoint\n"
    "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\n"
    "builtin_interfaces/Duration time_from_start\n"
    + SEP + "MSG: builtin_interfaces/Duration\n" + TIME
)  # fmt: skip
POSE_STAMPED = (
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
    + SEP + "MSG: std_msgs/Header\n" + HEADER
    + SEP + "MSG: builtin_interfaces/Time\n" + TIME
    + SEP + "MSG: geometry_msgs/Pose\n"
    "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    + SEP + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
    + SEP + "MSG: geometry_msgs/Quaternion\n"
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
)  # fmt: skip
STRING = "string data\n"

START_NS = 1_000_000_000  # the plan starts 1 s after the epoch: stamps are relative, repeatable
GAP_NS = 500_000_000  # pause between two steps (a tool change or a human step)
HUMAN_STEP_NS = 5_000_000_000  # time a human step takes in the exported timeline
SEGMENT_TOPIC = "/dspstudio/segments"  # one JSON String per trajectory: what the verifier needs
SEGMENT_FORMAT = "dspstudio-segments/1"  # the metadata record "dspstudio" names it

EXPORT_MCAP = Action("export", options=("-p", "PRODUCT", "--mcap", "FILE"))  # written again


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _motion_index(step: PlanStep, motions: dict | None) -> int | None:
    """The stored motion a robot step uses: its own index, else the one whose part, slot,
    contact and trajectory the step shows (`show` keeps the index in the store)."""
    if motions is None:
        return None
    if step.motion is not None:
        return step.motion
    if step.trajectory is None or "motion_part" not in motions or "parts" not in motions:
        return None
    ids = np.asarray(motions["parts"])[np.asarray(motions["motion_part"], dtype=np.int64)]
    pts = np.asarray(step.trajectory.points, dtype=float)
    offs = motions["traj_offsets"]
    for k in np.flatnonzero(ids == step.part):
        lo, hi = int(offs[k]), int(offs[k + 1])
        if (int(motions["motion_slot"][k]) == (step.slot or 0)
                and np.array_equal(motions["motion_contact"][k], step.contact or [])
                and np.array_equal(motions["traj_points"][lo:hi], pts)):  # fmt: skip
            return int(k)
    return None


def _step_motion(step: PlanStep, motions: dict | None) -> dict | None:
    """A robot step's motion, or None: joint names, points (P, J), times (P,), contact (7,),
    slot; velocities and accelerations (P, J), phases (2,) and opening when the stored motion
    is known (else None)."""
    names = []
    k = _motion_index(step, motions)
    if step.trajectory is not None:
        tr = step.trajectory
        names = list(tr.joint_names)
        pts = np.asarray(tr.points, dtype=float)
        times = np.asarray(tr.times, dtype=float)
        contact = list(step.contact or [])
        slot = step.slot or 0
    elif k is not None:
        lo, hi = int(motions["traj_offsets"][k]), int(motions["traj_offsets"][k + 1])
        names = list(motions.get("joint_names", []))
        pts = np.asarray(motions["traj_points"][lo:hi], dtype=float)
        times = np.asarray(motions["traj_times"][lo:hi], dtype=float)
        contact = [float(x) for x in motions["motion_contact"][k]]
        slot = int(motions["motion_slot"][k])
    else:
        return None
    if not names:
        names = [f"joint{i + 1}" for i in range(pts.shape[1] if pts.ndim == 2 else 0)]
    out = {"names": names, "points": pts, "times": times, "contact": contact, "slot": slot,
           "velocities": None, "accelerations": None, "phases": None, "opening": 0.0}  # fmt: skip
    if k is not None:
        lo, hi = int(motions["traj_offsets"][k]), int(motions["traj_offsets"][k + 1])
        for key in ("velocities", "accelerations"):
            if f"traj_{key}" in motions:
                out[key] = np.asarray(motions[f"traj_{key}"][lo:hi], dtype=float)
        if "motion_phases" in motions:
            out["phases"] = [float(x) for x in motions["motion_phases"][k]]
        if "motion_opening" in motions:
            out["opening"] = float(motions["motion_opening"][k])
    return out


def write_mcap(path: str | Path, plan: Plan, motions: dict | None = None, product: str = "",
               workcell: str = "", scene: ViewerScene | None = None) -> int:  # fmt: skip
    """Write one MCAP file of a plan; returns the number of robot steps written.

    plan     : as `show` gives it; its robot steps carry a contact (xyz + wxyz in the product
               frame), a slot and a trajectory
    motions  : stored motion arrays (result "motion", plus "joint_names") for robot steps that
               carry only a motion index, and for every robot step's velocities,
               accelerations, grasp and withdrawal times and gripper opening
    product, workcell : the product's name and the workcell file the motions were made in,
               kept in the metadata record "dspstudio" for `dspstudio verify`
    Topics: /dsp/plan (std_msgs/msg/String, the plan JSON), then per robot step, in plan order,
    /dsp/contact (geometry_msgs/msg/PoseStamped), /dsp/trajectory
    (trajectory_msgs/msg/JointTrajectory) and /dspstudio/segments (std_msgs/msg/String, JSON:
    the step's part, the parts removed before it, tool, slot, contact, grasp and withdrawal
    times, opening); log times increase along the plan. A robot step with a `tool_change` (as
    `show` gives it) is preceded by that change at the rack as its own /dsp/trajectory and
    segment record (kind "tool change", part null, `from_tool` and `tool`, phases: when the old
    tool is left and the new one taken), with no /dsp/contact. Existing readers of the /dsp topics
    need not know the segment topic.
    scene    : the workcell and the analysed parts: with it the file also carries what Foxglove
               and RViz show (the robot's model, /joint_states, /tf, the parts, MoveIt's
               /display_planned_path: core/export/viewer.py), along the same timeline
    """
    from mcap_ros2.writer import Writer

    from dspstudio.core.robot.toolchange import change_trajectory

    steps = plan.steps
    # the root stays on its jig at the last step: no robot motion takes it out
    robot = [st for st in steps[:-1] if st.robot]
    changes = {}  # plan step index -> the tool change before it (the trajectory)
    for st in robot:
        if _step_motion(st, motions) is None:
            raise DspError(
                say(f"robot step {st.name!r} has no trajectory; ", Action("simulate", verb="run"),
                    " and then ", Action("plan", then="again"), " before exporting MCAP")
            )
        if st.tool_change is not None:
            old, new = st.tool_change["from"], st.tool_change["to"]
            got = change_trajectory(motions, old, new)
            if got is None:
                raise DspError(
                    say(f"robot step {st.name!r} needs a tool change {old} -> {new}, and the "
                        "stored motions have no path to the rack for it; ",
                        Action("simulate", verb="run", then="again"),
                        " (it says why a dock is out of reach: move the rack in the workcell "
                        "file) before exporting MCAP")
                )
            changes[steps.index(st)] = got
    with open(path, "wb") as f:
        w = Writer(f)
        s_plan = w.register_msgdef("std_msgs/msg/String", STRING)
        s_pose = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
        s_traj = w.register_msgdef("trajectory_msgs/msg/JointTrajectory", JOINT_TRAJECTORY)
        t = START_NS
        w.write_message("/dsp/plan", s_plan, {"data": json.dumps(plan.to_json())}, log_time=t,
                        publish_time=t, sequence=0)  # fmt: skip
        w.add_metadata("dspstudio", {"format": SEGMENT_FORMAT, "product": product,
                                     "workcell": workcell, "run": str(plan.run)})  # fmt: skip
        seq = 0
        viewer = None
        if scene is not None:
            from dspstudio.core.export.viewer import SceneTopics

            last = len(steps) - 1
            agents = {int(st.part): "base" if k == last else ("robot" if st.robot else "human")
                      for k, st in enumerate(steps)}  # fmt: skip
            viewer = SceneTopics(w, scene, agents)
            viewer.start(t)

        def trajectory(names, pts, times, vel, acc, t) -> dict:
            if vel is None:
                vel = np.gradient(pts, times, axis=0) if len(times) > 1 else np.zeros_like(pts)
            points = [
                {
                    "positions": pts[i].tolist(),
                    "velocities": vel[i].tolist(),
                    "accelerations": [] if acc is None else acc[i].tolist(),
                    "effort": [],
                    "time_from_start": _stamp(int(round(times[i] * 1e9))),
                }
                for i in range(len(times))
            ]
            return {"header": {"stamp": _stamp(t), "frame_id": "panda_link0"},
                    "joint_names": names, "points": points}  # fmt: skip

        for i, st in enumerate(steps):
            t += GAP_NS
            robot_step = st.robot and i < len(steps) - 1
            got = _step_motion(st, motions) if robot_step else None
            if got is None:
                if viewer is not None and i == len(steps) - 1:
                    viewer.base_step(t, i + 1, int(st.part), st.name)
                elif viewer is not None:
                    viewer.human_step(t, HUMAN_STEP_NS, i + 1, int(st.part), st.name,
                                      st.why_human)  # fmt: skip
                t += HUMAN_STEP_NS
                continue
            if i in changes:  # the tool change at the rack before this step: its own segment
                ch = changes[i]
                if viewer is not None:
                    t += viewer.go_to(t, got["names"], ch["points"][0]) + GAP_NS
                seq += 1
                w.write_message("/dsp/trajectory", s_traj,
                                trajectory(got["names"], ch["points"], ch["times"],
                                           ch["velocities"], ch["accelerations"], t),
                                log_time=t + 1, publish_time=t + 1, sequence=seq)  # fmt: skip
                old, new = st.tool_change["from"], st.tool_change["to"]
                seg = {
                    "step": i + 1, "kind": "tool change", "part": None,
                    "name": f"tool change {old} -> {new}",
                    "removed": [int(x.part) for x in steps[:i]], "tool": new, "from_tool": old,
                    "slot": int(got["slot"]), "phases": ch["phases"],
                }  # fmt: skip
                w.write_message(SEGMENT_TOPIC, s_plan, {"data": json.dumps(seg)}, log_time=t + 2,
                                publish_time=t + 2, sequence=seq)  # fmt: skip
                if viewer is not None:
                    viewer.tool_change(t, got["names"], ch["points"], ch["times"], old, new,
                                       ch["phases"])  # fmt: skip
                t += int(round(float(ch["times"][-1]) * 1e9)) + GAP_NS
            names, pts, times = got["names"], got["points"], got["times"]
            contact, slot = got["contact"], got["slot"]
            if viewer is not None and len(pts):
                t += viewer.go_to(t, names, pts[0]) + GAP_NS
            frame = f"dsp_product_slot{slot}"
            c = (list(contact) + [0.0] * 7)[:7] if contact else [0, 0, 0, 1, 0, 0, 0]
            pose = {
                "header": {"stamp": _stamp(t), "frame_id": frame},
                "pose": {
                    "position": {"x": c[0], "y": c[1], "z": c[2]},
                    "orientation": {"w": c[3], "x": c[4], "y": c[5], "z": c[6]},
                },
            }
            seq += 1
            w.write_message("/dsp/contact", s_pose, pose, log_time=t, publish_time=t,
                            sequence=seq)  # fmt: skip
            traj = trajectory(names, pts, times, got["velocities"], got["accelerations"], t)
            w.write_message("/dsp/trajectory", s_traj, traj, log_time=t + 1, publish_time=t + 1,
                            sequence=seq)  # fmt: skip
            seg = {
                "step": i + 1, "kind": "motion", "part": int(st.part), "name": st.name,
                "removed": [int(x.part) for x in steps[:i]], "tool": st.tool or "",
                "slot": int(slot), "contact": c, "phases": got["phases"],
                "opening": got["opening"],
            }  # fmt: skip
            w.write_message(SEGMENT_TOPIC, s_plan, {"data": json.dumps(seg)}, log_time=t + 2,
                            publish_time=t + 2, sequence=seq)  # fmt: skip
            if viewer is not None and len(times):
                grasp = got["phases"][0] if got["phases"] else 0.0
                viewer.robot_step(t, names, pts, times, i + 1, int(st.part), st.name,
                                  st.tool or "", int(slot), contact or None, grasp)  # fmt: skip
            t += int(round(float(times[-1]) * 1e9)) if len(times) else 0
        if viewer is not None:
            viewer.rest(t)
        w.finish()
    seal_data_section(Path(path))
    return len(robot)


FOOTER_BYTES = 29  # the MCAP footer record: opcode, length, summary start and offset, CRC


def seal_data_section(path: Path) -> None:
    """Write the data section's CRC into the file's DataEnd record, as the MCAP format defines
    it (the CRC-32 of every byte before that record), which the ROS 2 writer leaves 0: then a
    byte flipped outside the chunks (a metadata record, a message index) is told as damage
    too, not only one inside a chunk."""
    import struct
    import zlib

    data = bytearray(path.read_bytes())
    footer = len(data) - 8 - FOOTER_BYTES
    start = struct.unpack("<Q", data[footer + 9 : footer + 17])[0]
    end = start - 13 if start else footer - 13  # DataEnd: opcode, length, crc
    if data[end] != 0x0F or struct.unpack("<Q", data[end + 1 : end + 9])[0] != 4:
        return  # not laid out as the writer lays it out: leave it unsealed
    data[end + 9 : end + 13] = struct.pack("<I", zlib.crc32(bytes(data[:end])))
    with open(path, "r+b") as f:
        f.seek(end + 9)
        f.write(data[end + 9 : end + 13])


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def pose_matrix(c: list[float]) -> np.ndarray:
    """(4, 4) pose of xyz + quaternion wxyz (the contact as exported)."""
    x, y, z, qw, qx, qy, qz = (float(v) for v in c)
    n = qw * qw + qx * qx + qy * qy + qz * qz
    s = 2.0 / n if n > 0 else 0.0
    T = np.eye(4)
    T[:3, :3] = [
        [1 - s * (qy * qy + qz * qz), s * (qx * qy - qz * qw), s * (qx * qz + qy * qw)],
        [s * (qx * qy + qz * qw), 1 - s * (qx * qx + qz * qz), s * (qy * qz - qx * qw)],
        [s * (qx * qz - qy * qw), s * (qy * qz + qx * qw), 1 - s * (qx * qx + qy * qy)],
    ]
    T[:3, 3] = (x, y, z)
    return T


def damage(data: bytes) -> str | None:
    """What is damaged in the bytes of an MCAP file, None when nothing is: the closing magic,
    the footer, the summary section against the footer's CRC, every record of the data section
    and every chunk against its CRC (what the format carries to tell damage; a byte no check
    covers, such as one in a chunk's start time, goes unnoticed, and means nothing read)."""
    import io
    import struct
    import zlib

    from mcap.stream_reader import StreamReader
    from mcap.writer import MCAP0_MAGIC

    if len(data) < 2 * len(MCAP0_MAGIC) + FOOTER_BYTES or data[-8:] != MCAP0_MAGIC:
        return "it does not end with the MCAP magic: truncated or overwritten at its end"
    at = len(data) - 8 - FOOTER_BYTES  # where the footer starts
    footer = data[at:-8]
    if footer[0] != 0x02 or struct.unpack("<Q", footer[1:9])[0] != 20:
        return f"its footer (byte {at}) is not an MCAP footer"
    start, _offsets, crc = struct.unpack("<QQI", footer[9:])
    if start and not 8 <= start < at:
        return f"its footer points the summary to byte {start}, outside the file"
    if crc and start and zlib.crc32(data[start : len(data) - 12]) != crc:  # up to the CRC
        return f"the summary section (bytes {start}-{at}) fails its CRC"
    try:
        for _ in StreamReader(io.BytesIO(data), validate_crcs=True).records:
            pass
    except Exception as e:  # noqa: BLE001  (any failure to parse is damage)
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        return f"its data section does not read back: {why}"
    return None


def read_segments(path: str | Path) -> tuple[list[Segment], str, dict]:
    """The trajectories of an MCAP written by `write_mcap`, as the verifier's Segments.

    Returns (segments in plan order, the product's name, the metadata record "dspstudio":
    format, product, workcell, run). A segment's `part` and `removed` are part ids here (the
    store's), not matrix indices; its contact is None when the file does not say when the part
    is grasped (the carried part is then not checked). DspError, one line, for a file that is
    missing, not MCAP, or without the segment record of this version.
    """
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from dspstudio.core.robot.verify import Segment

    path = Path(path)
    again = say("export it again with this version (", EXPORT_MCAP, ")")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DspError(f"MCAP file {path} not found; give an exported .mcap file") from None
    except IsADirectoryError:
        raise DspError(f"{path} is a folder; give an exported .mcap file") from None
    from mcap.writer import MCAP0_MAGIC

    if data[:8] == MCAP0_MAGIC:
        why = damage(data)
        if why:
            raise DspError(say(f"{path} is damaged: {why}; export it again (", EXPORT_MCAP, ")"))
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            topics = ["/dsp/trajectory", SEGMENT_TOPIC]
            msgs = [(c.topic, d) for _, c, _, d in reader.iter_decoded_messages(topics=topics)]
    except FileNotFoundError:
        raise DspError(f"MCAP file {path} not found; give an exported .mcap file") from None
    except IsADirectoryError:
        raise DspError(f"{path} is a folder; give an exported .mcap file") from None
    except InvalidMagic:
        raise DspError(f"{path} is not an MCAP file (no MCAP header); " + again) from None
    except (McapError, EOFError, ValueError, KeyError, IndexError) as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise DspError(f"{path} is not a readable MCAP file ({why}); " + again) from None
    except Exception as e:  # noqa: BLE001  (a decoder's struct.error, zstd's error: damage)
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise DspError(say(f"{path} is damaged: its messages do not decode ({why}); export it "
                           "again (", EXPORT_MCAP, ")")) from None
    head = meta.get("dspstudio", {})
    if head.get("format") != SEGMENT_FORMAT:
        raise DspError(f"{path} has no dspstudio segment record ({SEGMENT_FORMAT}, topic "
                       f"{SEGMENT_TOPIC}): it was written by another tool or an older "
                       "dspstudio; " + again)  # fmt: skip
    trajs = [d for t, d in msgs if t == "/dsp/trajectory"]
    try:
        info = [json.loads(d.data) for t, d in msgs if t == SEGMENT_TOPIC]
    except ValueError as e:
        raise DspError(f"{path} has a damaged segment record ({e}); " + again) from None
    if len(trajs) != len(info):
        raise DspError(f"{path} has {len(trajs)} trajectories but {len(info)} segment records "
                       f"on {SEGMENT_TOPIC}; " + again)  # fmt: skip
    out = []
    for tr, g in zip(trajs, info, strict=True):
        P = len(tr.points)
        J = len(tr.joint_names) or (len(tr.points[0].positions) if P else 0)
        q = np.array([p.positions for p in tr.points], dtype=float).reshape(P, J)
        t = np.array([_seconds(p.time_from_start) for p in tr.points])
        # velocities and accelerations as written; (0, J) where absent (derived then)
        va = []
        for rows in ([p.velocities for p in tr.points], [p.accelerations for p in tr.points]):
            full = P and all(len(r) == J for r in rows)
            va.append(np.array([list(r) for r in rows], dtype=float) if full else np.zeros((0, J)))
        phases = g.get("phases")
        part = g.get("part")
        out.append(Segment(
            name=f"step {g.get('step', len(out) + 1)} ({g.get('name', part)})",
            kind=str(g.get("kind", "motion")), points=q, times=t,
            velocities=va[0], accelerations=va[1],
            tool=str(g.get("tool") or ""), slot=int(g.get("slot", 0)),
            part=None if part is None else int(part),
            removed={int(i) for i in g.get("removed", [])},
            phases=(0.0, 0.0) if phases is None else (float(phases[0]), float(phases[1])),
            contact=None if phases is None or part is None else pose_matrix(g["contact"]),
            opening=float(g.get("opening", 0.0)), from_tool=str(g.get("from_tool") or ""),
        ))  # fmt: skip
    return out, head.get("product", ""), head


JOINT_STATE_TOLERANCE = 1e-6  # rad: /joint_states samples against their trajectory


def joint_state_faults(path: str | Path) -> list[str]:
    """Where /joint_states does not follow the trajectories of /dsp/trajectory: a sample in a
    trajectory's time span (from its header's stamp) away from the trajectory, interpolated
    at that time, by more than JOINT_STATE_TOLERANCE in any joint, or a trajectory with no
    sample at its end. [] for a file without /joint_states (one of an earlier version)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    trajectories, states = [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=["/dsp/trajectory", "/joint_states"]):
            if channel.topic == "/dsp/trajectory":
                trajectories.append(msg)
            else:
                states.append((_seconds(msg.header.stamp), list(msg.name), list(msg.position)))
    if not states:
        return []
    at = np.array([s[0] for s in states])
    out = []
    for k, tr in enumerate(trajectories):
        t0 = _seconds(tr.header.stamp)
        times = np.array([_seconds(p.time_from_start) for p in tr.points])
        points = np.array([p.positions for p in tr.points], dtype=float)
        if len(times) == 0:
            continue
        inside = np.flatnonzero((at >= t0 - 1e-9) & (at <= t0 + times[-1] + 1e-9))
        if not len(inside) or abs(at[inside[-1]] - (t0 + times[-1])) > 1e-6:
            out.append(f"trajectory {k + 1}: /joint_states has no sample at its end "
                       f"({t0 + times[-1]:.3f} s)")
            continue
        for i in inside:
            _, names, pos = states[i]
            want = [np.interp(at[i] - t0, times, points[:, j]) for j in range(points.shape[1])]
            got = [pos[names.index(n)] if n in names else np.nan for n in tr.joint_names]
            off = np.abs(np.array(got) - np.array(want))
            if not np.all(off <= JOINT_STATE_TOLERANCE):
                j = int(np.nanargmax(np.where(np.isnan(off), np.inf, off)))
                out.append(f"trajectory {k + 1}: /joint_states at {at[i]:.3f} s is "
                           f"{off[j]:.3g} rad off {tr.joint_names[j]}")
                break
    return out
