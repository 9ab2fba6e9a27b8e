"""MCAP export of a plan: ROS 2 (CDR) trajectories, contact poses and the plan JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dspstudio.core.plan import Plan, PlanStep
from dspstudio.errors import DspError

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


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _step_motion(step: PlanStep, motions: dict | None) -> tuple[list[str], np.ndarray, np.ndarray,
                                                              list[float], int] | None:  # fmt: skip
    """(joint names, points (P, J), times (P,), contact (7,), slot) of a robot step, or None."""
    names = []
    if step.trajectory is not None:
        tr = step.trajectory
        names = list(tr.joint_names)
        pts = np.asarray(tr.points, dtype=float)
        times = np.asarray(tr.times, dtype=float)
        contact = list(step.contact or [])
        slot = step.slot or 0
    elif motions is not None and step.motion is not None:
        k = step.motion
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
    return names, pts, times, contact, slot


def write_mcap(path: str | Path, plan: Plan, motions: dict | None = None) -> int:
    """Write one MCAP file of a plan; returns the number of robot steps written.

    plan    : as `show` gives it; its robot steps carry a contact (xyz + wxyz in the product
              frame), a slot and a trajectory
    motions : stored motion arrays (result "motion", plus "joint_names") for robot steps that
              carry only a motion index
    Topics: /dsp/plan (std_msgs/msg/String, the plan JSON), then per robot step, in plan order,
    /dsp/contact (geometry_msgs/msg/PoseStamped) and /dsp/trajectory
    (trajectory_msgs/msg/JointTrajectory); log times increase along the plan.
    """
    from mcap_ros2.writer import Writer

    steps = plan.steps
    # the root stays on its jig at the last step: no robot motion takes it out
    robot = [st for st in steps[:-1] if st.robot]
    for st in robot:
        if _step_motion(st, motions) is None:
            raise DspError(
                f"robot step {st.name!r} has no trajectory; run "
                "`dspstudio simulate` and then `dspstudio plan` again before exporting MCAP"
            )
    with open(path, "wb") as f:
        w = Writer(f)
        s_plan = w.register_msgdef("std_msgs/msg/String", STRING)
        s_pose = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
        s_traj = w.register_msgdef("trajectory_msgs/msg/JointTrajectory", JOINT_TRAJECTORY)
        t = START_NS
        w.write_message("/dsp/plan", s_plan, {"data": json.dumps(plan.to_json())}, log_time=t,
                        publish_time=t, sequence=0)  # fmt: skip
        seq = 0
        for i, st in enumerate(steps):
            t += GAP_NS
            robot_step = st.robot and i < len(steps) - 1
            got = _step_motion(st, motions) if robot_step else None
            if got is None:
                t += HUMAN_STEP_NS
                continue
            names, pts, times, contact, slot = got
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
            vel = np.gradient(pts, times, axis=0) if len(times) > 1 else np.zeros_like(pts)
            points = [
                {
                    "positions": pts[i].tolist(),
                    "velocities": vel[i].tolist(),
                    "accelerations": [],
                    "effort": [],
                    "time_from_start": _stamp(int(round(times[i] * 1e9))),
                }
                for i in range(len(times))
            ]
            traj = {
                "header": {"stamp": _stamp(t), "frame_id": "panda_link0"},
                "joint_names": names,
                "points": points,
            }
            w.write_message("/dsp/trajectory", s_traj, traj, log_time=t + 1, publish_time=t + 1,
                            sequence=seq)  # fmt: skip
            t += int(round(float(times[-1]) * 1e9)) if len(times) else 0
        w.finish()
    return len(robot)
