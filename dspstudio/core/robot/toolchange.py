"""Tool changes at the rack: per tool, a collision-checked, jerk-limited path from home to above
its dock; a change from tool A to tool B as one trajectory built of those paths.

A change A -> B runs home -> above dock A carrying A, leaves A (half the workcell's `change_s`),
returns home without a tool, goes above dock B without a tool, takes B (the other half) and
returns home carrying B. So it depends only on the two tools, and each tool needs one path: the
way back is the same path reversed in time (the same states, so as clear; the velocities change
sign, accelerations and jerks keep their size, so it keeps within the same limits), and a path
clear with a tool mounted is clear without it (the arm alone is less than arm and tool).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dspstudio.core.robot.collision import CollisionWorld
from dspstudio.core.robot.ik import BatchIK
from dspstudio.core.robot.planner import merge_collinear, rrt_connect
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.workcell import Workcell, yaw_matrix

CHANGE_KEY = 1_000_003  # first number of the OMPL query key of a dock path (parts use indices)
CHANGE_ARRAYS = ("change_tool", "change_offsets", "change_points", "change_times",
                 "change_velocities", "change_accelerations", "change_dwell")  # fmt: skip


@dataclass
class DockPath:
    """A timed path of the arm from home to above one tool's dock, with that tool mounted.

    points, velocities, accelerations : (P, J) float; times : (P,) float s, from 0
    """

    tool: str
    points: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def dock_poses(wc: Workcell, tool: str) -> list[np.ndarray]:
    """(4, 4) TCP world poses above a tool's dock, pointing down, at the rack's hover height:
    four turns about the vertical, the first as the drop's."""
    out = []
    for yaw in (0.0, 90.0, 180.0, -90.0):
        T = np.eye(4)
        T[:3, :3] = yaw_matrix(yaw) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = wc.rack_docks()[tool] + np.array([0.0, 0.0, wc.dock_hover])
        out.append(T)
    return out


def plan_dock_paths(
    wc: Workcell,
    tools: list[str],
    worlds: list[CollisionWorld],
    ik: BatchIK,
    s: RobotSettings = DEFAULT_SETTINGS,
) -> tuple[dict[str, DockPath], dict[str, str]]:
    """A path home -> above the dock of each tool, with that tool mounted, clear of the arm
    itself, the workcell and the whole product in every slot (`worlds`), checked again densely
    (as `dspstudio verify` does) after timing; and why a tool has none.

    Repeatable: IK seeds and OMPL are seeded from `s.seed` and the tool's place in the library.
    """
    from dspstudio.core.robot.feasibility import timed
    from dspstudio.core.robot.verify import Segment, verify_states

    paths: dict[str, DockPath] = {}
    reasons: dict[str, str] = {}
    names = list(wc.tools)
    for name in tools:
        tool = wc.tools[name]
        i = names.index(name)
        rng = np.random.default_rng([s.seed, CHANGE_KEY, i])
        for w in worlds:
            w.set_tool(tool)

        def valid(q: np.ndarray) -> bool:
            return all(w.valid(q) for w in worlds)

        ft_inv = np.linalg.inv(wc.flange_to_tcp(tool))
        targets = np.stack([T @ ft_inv for T in dock_poses(wc, name)])
        q, ok = ik.solve(targets, ik.seeds(rng, s.ik_seeds, wc.home), wc.home)
        if not ok.any():
            reasons[name] = f"the dock of {name} is out of reach of the arm"
            continue
        found = None
        for k in np.flatnonzero(ok):  # the turns about the vertical in order, the first clear
            p = rrt_connect(valid, wc.home, q[k], wc.arm.lower, wc.arm.upper, s,
                            (CHANGE_KEY, i, int(k)))  # fmt: skip
            if p is None:
                continue
            times, points, vel, acc, _ = timed([merge_collinear(p, s.merge_tolerance)], wc, s)
            seg = Segment(f"dock path of {name}", "motion", points, times, vel, acc, name)
            if all(not verify_states(seg, wc, w, s) for w in worlds):
                found = DockPath(name, points, times, vel, acc)
                break
        if found is None:
            reasons[name] = f"no collision-free path from home to the dock of {name} was found"
        else:
            paths[name] = found
    return paths, reasons


def change_arrays(paths: dict[str, DockPath], dwell: float, J: int) -> dict[str, np.ndarray]:
    """The dock paths as stored with the motions: change_tool (T,) str, change_offsets (T + 1,),
    change_points, change_velocities, change_accelerations (P, J), change_times (P,), and
    change_dwell () s, the exchange at the rack per change."""
    order = sorted(paths)
    offs = np.zeros(len(order) + 1, np.int64)
    for i, name in enumerate(order):
        offs[i + 1] = offs[i] + len(paths[name].times)

    def cat(key: str, shape: tuple) -> np.ndarray:
        got = [getattr(paths[n], key) for n in order]
        return np.concatenate(got) if got else np.zeros(shape)

    return {
        "change_tool": np.array(order, dtype="<U16"),
        "change_offsets": offs,
        "change_points": cat("points", (0, J)),
        "change_times": cat("times", (0,)),
        "change_velocities": cat("velocities", (0, J)),
        "change_accelerations": cat("accelerations", (0, J)),
        "change_dwell": np.array(float(dwell)),
    }


def _dock_path(motions: dict, tool: str) -> tuple[np.ndarray, ...] | None:
    """(points, times, velocities, accelerations) of a tool's stored dock path, or None."""
    names = [str(x) for x in motions.get("change_tool", [])]
    if tool not in names:
        return None
    k = names.index(tool)
    lo, hi = int(motions["change_offsets"][k]), int(motions["change_offsets"][k + 1])
    return tuple(np.asarray(motions[f"change_{key}"][lo:hi], dtype=float)
                 for key in ("points", "times", "velocities", "accelerations"))  # fmt: skip


def change_trajectory(motions: dict | None, old: str, new: str) -> dict | None:
    """The trajectory of a tool change old -> new from the stored dock paths, or None when one
    of them is missing: points, velocities, accelerations (P, J), times (P,) from 0, and phases
    (leave, take): the old tool is carried until `leave`, none until `take`, the new one after.
    """
    if motions is None or old == new:
        return None
    a, b = _dock_path(motions, old), _dock_path(motions, new)
    if a is None or b is None:
        return None
    dwell = float(motions.get("change_dwell", 0.0))

    def back(p):
        q, t, v, acc = p
        return q[::-1], t[-1] - t[::-1], -v[::-1], acc[::-1]

    legs = [a, "hold", back(a), b, "hold", back(b)]
    Q, T, V, A = [a[0][:1]], [np.zeros(1)], [np.zeros_like(a[0][:1])], [np.zeros_like(a[0][:1])]
    holds = []
    t0 = 0.0
    for leg in legs:
        if isinstance(leg, str):  # at rest above the dock: the exchange, half of it per dock
            t0 += dwell / 2
            holds.append(t0)
            if dwell > 0:
                Q.append(Q[-1][-1:])
                T.append(np.array([t0]))
                V.append(np.zeros_like(V[-1][-1:]))
                A.append(np.zeros_like(A[-1][-1:]))
            continue
        q, t, v, acc = leg
        Q.append(q[1:])
        T.append(t[1:] + t0)
        V.append(v[1:])
        A.append(acc[1:])
        t0 += float(t[-1])
    return {"points": np.concatenate(Q), "times": np.concatenate(T),
            "velocities": np.concatenate(V), "accelerations": np.concatenate(A),
            "phases": [holds[0], holds[1]]}  # fmt: skip


def change_seconds(motions: dict | None, old: str, new: str) -> float | None:
    """How long a tool change old -> new takes (its trajectory's duration), None when unknown."""
    got = change_trajectory(motions, old, new)
    return None if got is None else float(got["times"][-1])
