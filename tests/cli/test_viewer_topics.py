"""The MCAP a robot engineer watches in Foxglove or RViz: every topic decodes with ROS 2's
types, times run forward, the parts leave one by one, the tool frame of /tf is the forward
kinematics of /joint_states, the path MoveIt displays is the trajectory, and the file's scene
can be drawn from the file alone. On the capped product (cap, block, base; a tool change)."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from collections import defaultdict

import numpy as np
import pytest

from dspstudio.core.export.replay import play, scene_at
from dspstudio.core.export.viewer import TCP_FRAME, TOOL_FRAME
from dspstudio.core.robot.workcell import load_workcell, transform, yaw_matrix
from tests.cli.test_verify import capped_template


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The capped product's plan exported to MCAP (verified by the export), and its folder."""
    from tests.conftest import Cli

    folder = capped_template(tmp_path_factory.mktemp("viewer"))
    path = folder / "capped.mcap"
    Cli(folder)("export", "-p", "capped", "--mcap", path)
    return path, folder


def decoded(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            out[channel.topic].append((message.log_time, msg, schema.name, channel.metadata))
    return out, summary


@pytest.mark.slow
def test_every_topic_decodes_as_ros2_and_runs_forward_in_time(exported):
    path, _ = exported
    topics, summary = decoded(path)
    kinds = {t: m[0][2] for t, m in topics.items()}
    assert kinds == {
        "/dsp/plan": "std_msgs/msg/String", "/robot_description": "std_msgs/msg/String",
        "/tf_static": "tf2_msgs/msg/TFMessage", "/tf": "tf2_msgs/msg/TFMessage",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/dsp/workcell": "visualization_msgs/msg/MarkerArray",
        "/dsp/tool": "visualization_msgs/msg/MarkerArray",
        "/dsp/parts": "visualization_msgs/msg/MarkerArray",
        "/display_planned_path": "moveit_msgs/msg/DisplayTrajectory",
        "/dsp/contact": "geometry_msgs/msg/PoseStamped",
        "/dsp/trajectory": "trajectory_msgs/msg/JointTrajectory",
        "/dspstudio/segments": "std_msgs/msg/String",
    }  # fmt: skip
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
    assert all(c.message_encoding == "cdr" for c in summary.channels.values())
    for topic, messages in topics.items():
        times = [t for t, *_ in messages]
        assert times == sorted(times), topic
    states = [t for t, *_ in topics["/joint_states"]]
    assert len(set(states)) == len(states)  # one state per moment
    # the latched topics carry rosbag2's transient-local QoS, for `ros2 bag play` and RViz
    for topic in ("/robot_description", "/tf_static", "/dsp/workcell"):
        assert "durability: 1" in topics[topic][0][3]["offered_qos_profiles"]
        assert len(topics[topic]) == 1
    # header stamps are the log times (a viewer places messages by their stamps)
    for t, msg, *_ in topics["/joint_states"]:
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t


@pytest.mark.slow
def test_the_robot_model_is_the_arm_with_the_tool_mount_and_joint_states_move_it(exported):
    path, folder = exported
    topics, _ = decoded(path)
    urdf = ET.fromstring(topics["/robot_description"][0][1].data)
    links = {el.get("name") for el in urdf.findall("link")}
    moving = {j.get("name") for j in urdf.findall("joint") if j.get("type") != "fixed"}
    assert TOOL_FRAME in links and "panda_hand" not in links  # dspstudio's tools, not Franka's
    assert moving == {f"panda_joint{i}" for i in range(1, 8)}
    for _, msg, *_ in topics["/joint_states"]:
        assert set(msg.name) == moving and len(msg.position) == len(msg.name)
    static = {x.child_frame_id for x in topics["/tf_static"][0][1].transforms}
    assert {"panda_link0", "panda_link8", TOOL_FRAME, "dsp_product_slot0",
            "dsp_product_slot1"} <= static
    # MoveIt's path of each robot step and tool change is the /dsp trajectory itself
    paths = [m for _, m, *_ in topics["/display_planned_path"]]
    trajectories = [m for _, m, *_ in topics["/dsp/trajectory"]]
    assert len(paths) == len(trajectories) == 3
    for shown, tr in zip(paths, trajectories, strict=True):
        jt = shown.trajectory[0].joint_trajectory
        assert [p.positions for p in jt.points] == [p.positions for p in tr.points]
        assert list(shown.trajectory_start.joint_state.name) == list(tr.joint_names)


@pytest.mark.slow
def test_tf_of_the_tool_is_the_forward_kinematics_of_the_joint_states(exported):
    path, folder = exported
    wc = load_workcell(folder / "cell.toml")
    played = play(path)
    topics, _ = decoded(path)
    mount = transform(R=yaw_matrix(wc.flange_yaw))
    tcps = {round(t.tcp_length, 9) for t in wc.tools.values()} | {0.0}
    states = topics["/joint_states"]
    picked = states[:: max(1, len(states) // 60)]
    for t, msg, *_ in picked:
        frames = played.frames_at(t * 1e-9)
        q = np.array([msg.position[list(msg.name).index(n)] for n in wc.arm.joint_names])
        want = wc.arm.flange(q[None])[0] @ mount
        assert np.abs(frames[TOOL_FRAME][:3, 3] - want[:3, 3]).max() < 1e-4  # 0.1 mm
        assert np.abs(frames[TOOL_FRAME][:3, :3] - want[:3, :3]).max() < 1e-6
        offset = np.linalg.inv(frames[TOOL_FRAME]) @ frames[TCP_FRAME]
        assert round(float(offset[2, 3]), 9) in tcps and np.allclose(offset[:3, :3], np.eye(3))


@pytest.mark.slow
def test_the_parts_leave_one_by_one_and_the_carried_one_rides_in_the_tool(exported):
    path, _ = exported
    topics, _ = decoded(path)
    counts, carried, words = [], [], []
    for _, msg, *_ in topics["/dsp/parts"]:
        assert msg.markers[0].action == 3  # each message is the whole state
        parts = [m for m in msg.markers if m.ns == "parts" and m.action == 0]
        counts.append(len(parts))
        carried += [m.id for m in parts if m.header.frame_id == TCP_FRAME]
        words += [m.text for m in msg.markers if m.ns == "step"]
        for m in parts:
            assert m.type == 11 and len(m.points) % 3 == 0 and len(m.points) >= 36
    changes = [b - a for a, b in zip(counts, counts[1:], strict=False) if b != a]
    assert counts[0] == 3 and counts[-1] == 0 and changes == [-1, -1, -1]
    assert len(set(carried)) == 2  # the cap and the block, each carried from its grasp
    assert any("the robot takes out cap" in w for w in words)
    assert any("is the base, left on the jig" in w for w in words)


@pytest.mark.slow
def test_the_scene_is_drawn_from_the_file_alone(exported, tmp_path):
    from tests.conftest import Cli

    path, folder = exported
    copy = tmp_path / "elsewhere.mcap"
    shutil.copy(path, copy)  # no store beside it: the picture needs the file only
    played = play(copy)
    start, end = played.span
    tri, normals, colours = scene_at(played, (start + end) / 2)
    assert len(tri) > 1000 and tri.shape[1:] == (3, 3)
    out = Cli(folder)("verify", "--mcap", path, "--pictures", tmp_path / "pictures").stdout
    assert out.startswith("all 3 trajectories clear")  # and /joint_states follows them
    pictures = sorted((tmp_path / "pictures").glob("*.png"))
    assert len(pictures) == 3 and all(f"wrote {p}" in " ".join(out.split()) for p in pictures)
    from PIL import Image

    for p in pictures:
        image = np.asarray(Image.open(p))
        assert image.shape == (480, 640, 3) and len(np.unique(image.reshape(-1, 3), axis=0)) > 20
