"""Tool changes: which steps change tools, the change's trajectory from the dock paths, and the
verifier mounting the old tool, none, then the new one along a change."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.plan import PlanStep, tool_changes
from dspstudio.core.robot.feasibility import build_worlds, timed
from dspstudio.core.robot.ik import BatchIK
from dspstudio.core.robot.toolchange import (
    DockPath,
    change_arrays,
    change_seconds,
    change_trajectory,
    dock_poses,
)
from dspstudio.core.robot.verify import Segment, limit_violations, verify_states
from dspstudio.core.robot.workcell import load_workcell
from tests.core.test_robot import capped_product


def test_a_change_is_where_a_robot_step_takes_another_tool_than_the_robot_step_before():
    def step(tool: str, agent: str = "robot") -> PlanStep:
        return PlanStep(0, "p", agent, tool)

    steps = [step("human", "human"), step("E4"), step("E4"), step("human", "human"),
             step("E2"), step("E1"), step("E1")]  # fmt: skip
    # the first robot step's tool is mounted to begin with; human steps leave it mounted; the
    # last step (the root, which stays on its jig) is no motion
    assert tool_changes(steps) == {4: ("E4", "E2"), 5: ("E2", "E1")}
    assert tool_changes(steps[:2] + [step("E7")]) == {}


def test_a_change_runs_both_dock_paths_there_and_back_and_keeps_the_limits():
    wc = load_workcell()
    home = wc.home
    paths = {}
    for k, name in enumerate(("E1", "E4")):
        goal = home + np.array([0.4 + 0.2 * k, -0.1, 0.0, 0.2, 0.0, 0.1, 0.3])
        t, q, v, a, _ = timed([np.stack([home, (home + goal) / 2, goal])], wc)
        paths[name] = DockPath(name, q, t, v, a)
    motions = change_arrays(paths, 4.0, wc.arm.dof)
    ch = change_trajectory(motions, "E4", "E1")
    T = 2 * paths["E4"].duration + 2 * paths["E1"].duration + 4.0
    assert change_seconds(motions, "E4", "E1") == ch["times"][-1] == pytest.approx(T)
    assert change_trajectory(motions, "E4", "E4") is None  # no change
    assert change_trajectory(motions, "E4", "E2") is None  # no path for E2: none known
    leave, take = ch["phases"]
    # above E4's dock after the first half of the dwell; above E1's after the second
    assert leave == pytest.approx(paths["E4"].duration + 2.0)
    assert take == pytest.approx(leave + paths["E4"].duration + paths["E1"].duration + 2.0)
    q, t = ch["points"], ch["times"]
    assert np.all(np.diff(t) > 0) and np.allclose(q[0], home) and np.allclose(q[-1], home)
    assert np.allclose(q[t == leave], paths["E4"].points[-1])
    assert np.allclose(q[t == take], paths["E1"].points[-1])
    # the way back is the way there reversed: the same states, velocities of the other sign
    back = (t > leave) & (t <= leave + paths["E4"].duration + 1e-9)
    assert np.allclose(q[back], paths["E4"].points[::-1][1:])
    assert np.allclose(ch["velocities"][back], -paths["E4"].velocities[::-1][1:])
    seg = Segment("change", "tool change", q, t, ch["velocities"], ch["accelerations"], "E1",
                  from_tool="E4", phases=(leave, take))  # fmt: skip
    assert limit_violations(seg, wc) == []


def test_the_verifier_mounts_the_old_tool_then_none_then_the_new_one():
    """The arm held still with E1's TCP 2 cm into the rack above its dock: with E1 mounted the
    tool touches the rack; once E1 is left (the bare flange is 16 cm higher) nothing does."""
    wc = load_workcell()
    world = build_worlds(wc, capped_product())[0]
    tool = wc.tools["E1"]
    into = dock_poses(wc, "E1")[0]
    into[2, 3] -= wc.dock_hover + 0.02
    ik = BatchIK(wc.arm)
    q, ok = ik.solve((into @ np.linalg.inv(wc.flange_to_tcp(tool)))[None],
                     ik.seeds(np.random.default_rng(0), 8, wc.home), wc.home)  # fmt: skip
    assert ok[0]
    Q, t = np.repeat(q, 3, axis=0), np.array([0.0, 1.0, 2.0])
    zero = np.zeros_like(Q)

    def change(leave: float, take: float) -> Segment:
        return Segment("change", "tool change", Q, t, zero, zero, "E4", from_tool="E1",
                       phases=(leave, take))  # fmt: skip

    carried = verify_states(change(1.5, 5.0), wc, world)  # E1 still on at 0 and 1 s
    assert len(carried) == 1 and carried[0].startswith("change at 0.000 s: touches the workcell")
    assert verify_states(change(0.0, 5.0), wc, world) == []  # left at once: the flange is clear
    # as a motion carrying E1 the whole time: flagged as well
    motion = Segment("m", "motion", Q, t, zero, zero, "E1")
    assert verify_states(motion, wc, world)[0].endswith("touches the workcell")
