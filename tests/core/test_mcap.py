"""MCAP export read back with the mcap-ros2-support decoder (not our own reader)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from dspstudio.core.export.mcap import write_mcap
from dspstudio.core.plan import Plan
from dspstudio.errors import DspError

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _traj(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 0.1, n))
    times[0] = 0.0
    return {"joint_names": JOINTS, "points": rng.normal(size=(n, 7)).tolist(),
            "times": times.tolist()}  # fmt: skip


def _plan() -> Plan:
    steps = [
        {"part": 3, "name": "screw", "agent": "robot", "tool": "E5", "slot": 1,
         "contact": [0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0], "trajectory": _traj(40, 1)},
        {"part": 4, "name": "motor", "agent": "human", "tool": "human"},
        {"part": 5, "name": "panel", "agent": "robot", "tool": "E1", "motion": 1},
        {"part": 6, "name": "cover", "agent": "robot", "tool": "E7", "slot": 0,
         "contact": [0.0, 0.0, 0.05, 0.0, 1.0, 0.0, 0.0], "trajectory": _traj(25, 2)},
        {"part": 1, "name": "base", "agent": "robot", "tool": "E1"},  # the root: no motion
    ]  # fmt: skip
    return Plan.from_json({"run": 1, "steps": steps, "objectives": {"difficulty": 0.1}})


def _motions() -> dict:
    t = _traj(31, 3)
    pts = np.vstack([np.zeros((5, 7)), np.asarray(t["points"])])
    times = np.concatenate([np.linspace(0, 1, 5), np.asarray(t["times"])])
    return {
        "traj_offsets": np.array([0, 5, 36]),
        "traj_points": pts,
        "traj_times": times,
        "motion_contact": np.array([[0, 0, 0, 1, 0, 0, 0], [0.01, 0.02, 0.03, 0, 0, 1, 0]], float),
        "motion_slot": np.array([0, 2]),
        "joint_names": JOINTS,
    }


def _read(path) -> list[tuple[str, str, object, int]]:
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.append((channel.topic, schema.name, decoded, message.log_time))
    return out


def test_mcap_round_trip(tmp_path) -> None:
    path = tmp_path / "plan.mcap"
    plan = _plan()
    assert write_mcap(path, plan, _motions()) == 3
    msgs = _read(path)
    times = [m[3] for m in msgs]
    assert times == sorted(times) and len(set(times)) == len(times)  # strictly increasing
    topics = [m[0] for m in msgs]
    assert topics[0] == "/dsp/plan"
    assert json.loads(msgs[0][2].data)["steps"][0]["name"] == "screw"
    trajs = [m for m in msgs if m[0] == "/dsp/trajectory"]
    poses = [m for m in msgs if m[0] == "/dsp/contact"]
    assert [m[1] for m in trajs] == ["trajectory_msgs/msg/JointTrajectory"] * 3
    assert [m[1] for m in poses] == ["geometry_msgs/msg/PoseStamped"] * 3
    # every robot step, in plan order, with its joint names and all its points
    assert [len(m[2].points) for m in trajs] == [40, 31, 25]
    for m in trajs:
        assert list(m[2].joint_names) == JOINTS
        t = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in m[2].points]
        assert all(b > a for a, b in zip(t[:-1], t[1:], strict=True))
    first = trajs[0][2].points[3]
    assert np.allclose(first.positions, plan.steps[0].trajectory.points[3])
    p0 = poses[0][2].pose
    assert (p0.position.x, p0.position.y, p0.position.z) == (0.1, 0.2, 0.3)
    assert (p0.orientation.w, p0.orientation.x) == (1.0, 0.0)
    assert poses[1][2].pose.orientation.y == 1.0  # taken from the stored motion 1 (wxyz)
    assert poses[1][2].header.frame_id == "dsp_product_slot2"


def test_mcap_refuses_robot_step_without_trajectory(tmp_path) -> None:
    plan = _plan()
    with pytest.raises(DspError, match="panel"):
        write_mcap(tmp_path / "x.mcap", plan)  # step "panel" needs the stored motions


def test_segments_read_back_as_written(tmp_path) -> None:
    from dspstudio.core.export.mcap import pose_matrix, read_segments
    from dspstudio.core.robot.feasibility import quat_wxyz

    path = tmp_path / "plan.mcap"
    plan = _plan()
    motions = _motions()
    motions["traj_velocities"] = np.full((36, 7), 0.5)
    motions["traj_accelerations"] = np.full((36, 7), -0.25)
    motions["motion_phases"] = np.array([[0.2, 0.4], [0.3, 0.9]])
    motions["motion_opening"] = np.array([0.0, 0.04])
    write_mcap(path, plan, motions, product="bench", workcell="/cells/a.toml")
    segments, product, head = read_segments(path)
    assert product == "bench" and head["workcell"] == "/cells/a.toml" and head["run"] == "1"
    assert [s.name for s in segments] == ["step 1 (screw)", "step 3 (panel)", "step 4 (cover)"]
    assert [s.part for s in segments] == [3, 5, 6]
    assert [s.removed for s in segments] == [set(), {3, 4}, {3, 4, 5}]  # human steps too
    assert [(s.tool, s.slot) for s in segments] == [("E5", 1), ("E1", 2), ("E7", 0)]
    screw, panel, cover = segments
    # a step with its own trajectory and no stored motion: velocities as differences, no
    # accelerations, no grasp time (so no carried part to check)
    assert np.allclose(screw.points, plan.steps[0].trajectory.points)
    assert np.allclose(screw.times, plan.steps[0].trajectory.times, atol=1e-9)
    assert np.allclose(screw.velocities, np.gradient(screw.points, screw.times, axis=0))
    assert screw.accelerations.shape == (0, 7) and screw.contact is None
    # the stored motion 1: its velocities, accelerations, grasp times, opening and contact
    assert np.all(panel.velocities == 0.5) and np.all(panel.accelerations == -0.25)
    assert panel.phases == (0.3, 0.9) and panel.opening == 0.04
    T = panel.contact
    assert np.allclose(T[:3, 3], [0.01, 0.02, 0.03]) and np.allclose(
        T[:3, :3] @ T[:3, :3].T, np.eye(3)
    )
    assert np.allclose(quat_wxyz(T[:3, :3]), [0, 0, 1, 0])
    R = pose_matrix([0, 0, 0, np.cos(0.3), 0, 0, np.sin(0.3)])[:3, :3]  # 0.6 rad about z
    assert np.allclose(R[:2, :2], [[np.cos(0.6), -np.sin(0.6)], [np.sin(0.6), np.cos(0.6)]])
