"""Robot stage on small built products: workcell, FK/IK, planning, contacts, MF and reachability."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

from dspstudio.core.assembly import Labels, Part
from dspstudio.core.robot.collision import CollisionWorld
from dspstudio.core.robot.contacts import ray_cast, tool_contacts
from dspstudio.core.robot.feasibility import (
    build_worlds,
    free_directions,
    motion_arrays,
    simulate,
    simulate_part,
    withdraw_length,
    withdrawal_tool_hits,
)
from dspstudio.core.robot.ik import BatchIK
from dspstudio.core.robot.planner import densify, merge_collinear, rrt_connect, time_parameterise
from dspstudio.core.robot.settings import RobotSettings
from dspstudio.core.robot.tools import DEFAULT_TOOLS
from dspstudio.core.robot.workcell import DEFAULT_WORKCELL, load_workcell
from dspstudio.errors import DspError

FAST = RobotSettings(grasp_samples=8, max_motions_per_part=3)


def box(size, centre) -> trimesh.Trimesh:
    m = trimesh.creation.box(size)
    m.apply_translation(centre)
    return m


def part(name: str, mesh: trimesh.Trimesh, task: str = "graspable", **kw) -> Part:
    return Part(name, name, np.asarray(mesh.vertices), np.asarray(mesh.faces),
                labels=Labels(task=task, **kw))  # fmt: skip


def capped_product() -> list[Part]:
    """A base plate, a 30 mm block on it, and a cap (open at the bottom) over the block."""
    base = box([0.12, 0.12, 0.01], [0, 0, 0.005])
    block = box([0.03, 0.03, 0.03], [0, 0, 0.025])
    walls = [
        box([0.07, 0.005, 0.045], [0, 0.0325, 0.0325]),
        box([0.07, 0.005, 0.045], [0, -0.0325, 0.0325]),
        box([0.005, 0.06, 0.045], [0.0325, 0, 0.0325]),
        box([0.005, 0.06, 0.045], [-0.0325, 0, 0.0325]),
        box([0.07, 0.07, 0.005], [0, 0, 0.0575]),
    ]
    cap = trimesh.util.concatenate(walls)
    return [part("base", base, base=True), part("block", block), part("cap", cap)]


def workcell_file(tmp_path, slots: list[tuple[float, float, float]]):
    """The default workcell with its slots replaced (upright jigs at the given positions)."""
    text = DEFAULT_WORKCELL.read_text()
    text = re.sub(r"\[\[slot\]\]\n(?:(?!\n\[).*\n)*", "", text)
    for i, (x, y, roll) in enumerate(slots):
        text += (f'\n[[slot]]\nname = "T{i + 1}"\nposition = [{x}, {y}, 0.0]\nroll = {roll}\n'
                 "jig = [0.10, 0.10, 0.03]\n")  # fmt: skip
    path = tmp_path / "cell.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def wc():
    return load_workcell()


def test_default_workcell(wc) -> None:
    assert wc.arm.dof == 7 and len(wc.slots) == 7
    assert wc.arm.joint_names[0] == "panda_joint1"
    assert np.all(wc.arm.velocity > 2.0)  # from the URDF
    assert {s.kind for s in wc.arm.shapes} == {"sphere", "cylinder"}  # primitive collision model
    # S5 on its side and turned around: the product's +x end towards the robot; S6 and S7
    # stand it on its +x and its -x end
    assert [(s.roll, s.yaw, s.pitch) for s in wc.slots] == [
        (0, 0, 0), (180, 180, 0), (90, 0, 0), (-90, 0, 0), (-90, 180, 0), (0, 0, 90),
        (0, 0, -90)]  # fmt: skip
    down, up = (wc.slots[5].rotation @ [1.0, 0, 0]), (wc.slots[6].rotation @ [1.0, 0, 0])
    assert down == pytest.approx([0, 0, -1]) and up == pytest.approx([0, 0, 1])


def test_bad_workcell_file(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\n")
    with pytest.raises(DspError, match="not valid TOML"):
        load_workcell(bad)
    bad.write_text(DEFAULT_WORKCELL.read_text().replace("[[slot]]", "[[slots]]"))
    with pytest.raises(DspError, match="no \\[\\[slot\\]\\]"):
        load_workcell(bad)
    with pytest.raises(DspError, match="not found"):
        load_workcell(tmp_path / "missing.toml")


def test_numpy_fk_matches_pytorch_kinematics(wc) -> None:
    import torch

    ik = BatchIK(wc.arm)
    q = np.random.default_rng(1).uniform(wc.arm.lower, wc.arm.upper, (16, 7))
    ref = ik.chain.forward_kinematics(torch.tensor(q)).get_matrix().numpy()
    assert np.abs(wc.arm.flange(q) - ref).max() < 1e-6  # pytorch-kinematics parses in float32


def test_batched_ik_reaches_reachable_targets(wc) -> None:
    rng = np.random.default_rng(2)
    ik = BatchIK(wc.arm)
    q = rng.uniform(wc.arm.lower, wc.arm.upper, (300, 7))
    T = wc.arm.flange(q)
    sol, ok = ik.solve(T, ik.seeds(rng, 8, wc.home), wc.home)
    assert ok.mean() >= 0.92  # the benchmark measures 95 % on 2,000 targets
    err = np.linalg.norm(wc.arm.flange(sol[ok])[:, :3, 3] - T[ok, :3, 3], axis=1)
    assert err.max() < 0.0021
    assert np.all(sol[ok] >= wc.arm.lower - 1e-9) and np.all(sol[ok] <= wc.arm.upper + 1e-9)
    far = T[:4].copy()
    far[:, :3, 3] = [3.0, 0.0, 0.5]  # 3 m away: the Panda reaches 0.855 m
    assert not ik.solve(far, ik.seeds(rng, 4, wc.home))[1].any()


def test_rrt_connect_avoids_obstacle_and_time_parameterisation() -> None:
    lo, hi = -np.full(3, 2.0), np.full(3, 2.0)

    def valid(q):
        return np.linalg.norm(q) > 0.8  # a ball around the origin

    path = rrt_connect(valid, np.array([-1.5, 0, 0]), np.array([1.5, 0, 0]), lo, hi)
    assert path is not None
    assert all(valid(q) for q in densify(path, 0.01))
    vmax, amax, jmax = np.array([1.0, 0.5, 2.0]), np.array([3.0, 2.0, 4.0]), np.full(3, 50.0)
    t, pts, vel, acc = time_parameterise(path, vmax, amax, jmax, 0.02)
    assert (
        np.all(np.diff(t) > 0) and np.allclose(pts[-1], path[-1]) and np.allclose(pts[0], path[0])
    )
    dt = np.diff(t)[:, None]
    assert np.all(np.abs(np.diff(pts, axis=0) / dt) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(vel) <= vmax * (1 + 1e-6)) and np.all(np.abs(acc) <= amax * (1 + 1e-6))
    assert np.all(np.abs(np.diff(acc, axis=0) / dt) <= jmax * (1 + 1e-6))  # jerk-limited
    # phase-synchronised: every sample lies on the straight segment between two waypoints
    off = []
    for q in pts:
        d = [np.linalg.norm(np.cross(q - a, b - a)) / np.linalg.norm(b - a) if len(q) == 3 else 0
             for a, b in zip(path[:-1], path[1:], strict=True)]  # fmt: skip
        off.append(min(d))
    assert max(off) < 1e-9
    assert len(merge_collinear(densify(path, 0.01), 1e-9)) == len(path)
    assert rrt_connect(valid, np.zeros(3), np.ones(3), lo, hi) is None  # start inside the ball


def test_rrt_connect_repeats_a_query_whatever_ran_before() -> None:
    lo, hi = -np.full(3, 2.0), np.full(3, 2.0)

    def valid(q):
        return np.linalg.norm(q) > 0.8

    a, b = np.array([-1.5, 0, 0]), np.array([1.5, 0.2, 0])
    first = rrt_connect(valid, a, b, lo, hi, key=(7, 1))
    others = [rrt_connect(valid, b, a, lo, hi, key=(k,)) for k in range(3)]
    again = rrt_connect(valid, a, b, lo, hi, key=(7, 1))
    assert np.array_equal(first, again)  # the same query, after other planning in this process
    assert not all(np.array_equal(first[::-1], o) for o in others)  # the key seeds the query


def test_ray_cast_and_contacts(wc) -> None:
    b = box([0.04, 0.02, 0.01], [0, 0, 0])
    tri = np.asarray(b.vertices)[np.asarray(b.faces)]
    t, f = ray_cast(np.array([[0, 0, 1.0], [1.0, 1.0, 1.0]]), np.array([[0, 0, -1.0]] * 2), tri)
    assert t[0] == pytest.approx(0.995) and f[0] >= 0 and f[1] == -1
    p = part("bar", b)
    c = tool_contacts(p, DEFAULT_TOOLS["E2"], np.random.default_rng(0), FAST)
    assert len(c) > 0
    # fingers close along a face normal, across a width the stroke takes
    x = c.T[:, :3, 0]
    assert np.allclose(np.abs(x).max(axis=1), 1.0)
    assert np.all(c.opening <= DEFAULT_TOOLS["E2"].stroke)
    plate = part("plate", box([0.1, 0.08, 0.004], [0, 0, 0]), "plate")
    cup = tool_contacts(plate, DEFAULT_TOOLS["E7"], np.random.default_rng(0), FAST)
    assert len(cup) > 0 and np.allclose(np.abs(cup.T[:, 2, 2]), 1.0)  # cup along the normal
    screw = trimesh.util.concatenate(
        [box([0.004, 0.004, 0.02], [0, 0, -0.01]), box([0.007, 0.007, 0.004], [0, 0, 0.002])]
    )
    w = tool_contacts(part("s", screw, "screw"), DEFAULT_TOOLS["E5"], np.random.default_rng(0))
    assert np.allclose(w.T[:, :3, 2], [0, 0, -1], atol=1e-6)  # down the screw axis
    assert np.allclose(w.T[:, 2, 3], 0.004 - FAST.wrench_engagement, atol=1e-4)


def test_free_directions() -> None:
    IF = np.zeros((6, 3, 3), np.uint8)
    IF[4, :, 1] = 1  # part 1 clears everything upwards
    IF[0, 0, 1] = 1
    allowed = np.ones(6, bool)
    assert free_directions(IF, 1, allowed)[0] == 4
    allowed[4] = False
    assert 4 not in free_directions(IF, 1, allowed)
    assert free_directions(None, 1, np.ones(6, bool)) == [4, 5]


def test_blocked_contacts_give_mf_zero_and_neighbour_first(tmp_path) -> None:
    from dspstudio.core.relations import part_geometry, relations
    from dspstudio.core.sequence import MotionTable, PlanInput, evaluate_one

    parts = capped_product()
    wc = load_workcell(workcell_file(tmp_path, [(0.45, 0.0, 0.0)]))
    rel = relations([part_geometry(p.vertices, p.faces) for p in parts], workers=1)
    worlds = build_worlds(wc, parts)
    ik = BatchIK(wc.arm, FAST)
    res = [
        simulate_part(k, parts, rel.IF, wc, worlds, ik, np.random.default_rng(k), FAST)
        for k in (1, 2)
    ]
    block, cap = res
    assert block.motions and cap.motions
    assert all(m.mf[2] == 0 for m in block.motions)  # every block motion runs into the cap
    assert any(m.mf[1] == 1 and m.mf[0] == 1 for m in cap.motions)  # the cap comes off clean
    a = motion_arrays(res, 3, 7)
    table = MotionTable(a["motion_part"], a["mf"].astype(bool), a["motion_length"],
                        a["motion_direction"])  # fmt: skip
    inp = PlanInput(
        ids=np.arange(3), names=[p.name for p in parts], if_=rel.IF, cs=rel.CS, ct=rel.CT,
        com=np.array([p.vertices.mean(axis=0) for p in parts]), tasks=["graspable"] * 3,
        tools=["E1", "E2", "E1"], value=np.zeros(3, bool), flexible=np.zeros(3, bool), root=0,
        motion=table,
    )  # fmt: skip
    assert evaluate_one(inp, [2, 1, 0])[1]  # cap first, then the block: feasible
    assert not evaluate_one(inp, [1, 2, 0])[1]  # the block cannot go while the cap is on


def test_slot_out_of_reach_yields_no_motion(tmp_path) -> None:
    parts = [part("base", box([0.1, 0.1, 0.01], [0, 0, 0.005]), base=True),
             part("block", box([0.03, 0.03, 0.03], [0, 0, 0.025]))]  # fmt: skip
    wc = load_workcell(workcell_file(tmp_path, [(0.45, 0.0, 0.0), (1.8, 0.0, 0.0)]))
    worlds = build_worlds(wc, parts)
    r = simulate_part(1, parts, None, wc, worlds, BatchIK(wc.arm, FAST),
                      np.random.default_rng(0), FAST)  # fmt: skip
    assert r.motions and all(m.slot == 0 for m in r.motions)
    assert all(np.all(np.diff(m.times) > 0) for m in r.motions)
    far = workcell_file(tmp_path, [(1.8, 0.0, 0.0)])
    out = simulate(parts, None, str(far), FAST)
    assert out[1].motions == [] and "reachable" in out[1].reason
    assert out[0].motions == [] or out[0].tool != "human"


@pytest.mark.slow
def test_worker_processes_give_the_same_motions(tmp_path) -> None:
    from dspstudio.core.parallel import run_chunks

    parts = capped_product()
    cell = str(workcell_file(tmp_path, [(0.45, 0.0, 0.0)]))

    def runner(fn, chunks, shared, progress):
        return run_chunks(fn, chunks, shared=shared, workers=2, progress=progress)

    here = motion_arrays(simulate(parts, None, cell, FAST, root=0), 3, 7)
    pool = motion_arrays(simulate(parts, None, cell, FAST, runner=runner, root=0), 3, 7)
    assert len(here["motion_part"]) > 0
    for key, value in here.items():
        assert np.array_equal(value, pool[key]), key


def _segment(m, parts, wc, removed=(), name="seg"):
    from dspstudio.core.robot.verify import Segment

    return Segment(name, "motion", m.points, m.times, m.velocities, m.accelerations,
                   m.tool, m.slot, m.part, set(removed),
                   tuple(m.phases), m.contact, m.opening)  # fmt: skip


def test_self_collision_rejected_by_planner_and_verifier(wc) -> None:
    from dspstudio.core.robot.collision import CollisionWorld
    from dspstudio.core.robot.verify import Segment, verify

    w = CollisionWorld(wc, [(np.eye(3) * 0.01, np.array([[0, 1, 2]]))], np.eye(4))
    w.set_tool(wc.tools["E1"], 0.05)
    assert wc.self_pairs() and ("panda_link0", "panda_link1") not in wc.self_pairs()  # SRDF
    assert w.valid(wc.home)
    rng = np.random.default_rng(0)
    folded = None
    for q in rng.uniform(wc.arm.lower, wc.arm.upper, (400, 7)):
        w.place(q)
        if w.self_collides() == "arm" and not w._any(w.fixed_mgr):
            folded = q
            break
    assert folded is not None and not w.valid(folded)
    assert rrt_connect(w.valid, wc.home, folded, wc.arm.lower, wc.arm.upper) is None
    path = np.stack([wc.home, folded])
    t, pts, v, a = time_parameterise(path, wc.vmax * 0.5, wc.amax * 0.3, wc.jmax * 0.1, 0.05)
    seg = Segment("fold", "motion", pts, t, v, a, "E1", opening=0.05)
    out = verify([seg], wc, [])
    assert out == []  # without parts the verifier checks limits only
    parts = capped_product()
    out = verify([seg], wc, parts)
    assert any("self-collision" in line for line in out), out
    # limits: the jerk-limited timing passes, a plain finite-jerk-free ramp does not
    from dspstudio.core.robot.verify import limit_violations

    assert limit_violations(seg, wc) == []
    step = Segment("ramp", "motion", pts[[0, -1]], np.array([0.0, 0.01]), np.zeros((0, 7)),
                   np.zeros((0, 7)), "E1")  # fmt: skip
    assert any("velocity" in line for line in limit_violations(step, wc))


def test_carried_part_through_a_remaining_part_is_rejected(tmp_path) -> None:
    from dspstudio.core.relations import part_geometry, relations
    from dspstudio.core.robot.verify import limit_violations, verify

    parts = capped_product()
    wc = load_workcell(workcell_file(tmp_path, [(0.45, 0.0, 0.0)]))
    rel = relations([part_geometry(p.vertices, p.faces) for p in parts], workers=1)
    worlds = build_worlds(wc, parts)
    ik = BatchIK(wc.arm, FAST)
    block = simulate_part(1, parts, rel.IF, wc, worlds, ik, np.random.default_rng(1), FAST)
    cap = simulate_part(2, parts, rel.IF, wc, worlds, ik, np.random.default_rng(2), FAST)
    assert block.motions and cap.motions
    for r in (block, cap):
        for m in r.motions:
            m.tool = r.tool
    mb = block.motions[0]
    assert mb.mf[2] == 0  # the block (carried, or the tool) runs into the cap
    assert all(limit_violations(_segment(m, parts, wc), wc) == []
               for r in (block, cap) for m in r.motions)  # fmt: skip
    out = verify([_segment(mb, parts, wc, name="block")], wc, parts)
    assert any("cap" in line for line in out), out
    clean = [m for m in cap.motions if m.mf.all()]
    assert clean
    assert verify([_segment(clean[0], parts, wc, name="cap")], wc, parts) == []
    # the block after the cap is gone: clear
    assert verify([_segment(mb, parts, wc, removed={2}, name="block")], wc, parts) == []


def rod_through_frames() -> list[tuple[np.ndarray, np.ndarray]]:
    """A 200 mm rod along x (x 0 to 0.2, 10 mm square) through two 10 mm thick frames (x 0.02
    to 0.03 and 0.15 to 0.16) whose square holes it fills, touching every wall, and a block
    that touches nothing."""
    rod = box([0.2, 0.01, 0.01], [0.1, 0, 0.05])

    def frame(x: float) -> trimesh.Trimesh:
        return trimesh.util.concatenate([
            box([0.01, 0.06, 0.025], [x, 0, 0.0675]), box([0.01, 0.06, 0.025], [x, 0, 0.0325]),
            box([0.01, 0.025, 0.01], [x, 0.0175, 0.05]),
            box([0.01, 0.025, 0.01], [x, -0.0175, 0.05]),
        ])  # fmt: skip

    loose = box([0.02, 0.02, 0.02], [0.1, 0.2, 0.05])
    return [(np.asarray(m.vertices), np.asarray(m.faces))
            for m in (rod, frame(0.025), frame(0.155), loose)]  # fmt: skip


def test_a_rod_is_withdrawn_until_it_has_left_its_holes(wc) -> None:
    w = CollisionWorld(wc, rod_through_frames(), np.eye(4))
    s = RobotSettings()
    # along -x it slides in the first frame until its +x end has passed x 0.02: 180 mm
    assert w.slide_length(0, np.array([-1.0, 0, 0])) == pytest.approx(0.18)
    assert withdraw_length(w, 0, 1, s) == pytest.approx(0.18 + s.withdraw_clear)
    # along +x until its -x end has passed the second frame (x 0.16): 160 mm
    assert withdraw_length(w, 0, 0, s) == pytest.approx(0.16 + s.withdraw_clear)
    # a part that touches nothing, and one whose slide is shorter: the plain withdrawal
    assert w.slide_length(3, np.array([0, 0, 1.0])) == 0.0
    assert withdraw_length(w, 3, 4, s) == s.withdraw
    assert withdraw_length(w, 1, 0, s) == s.withdraw  # the frame leaves the rod after 10 mm
    # never beyond the longest withdrawal
    short = RobotSettings(withdraw=0.05, withdraw_max=0.1)
    assert withdraw_length(w, 0, 1, short) == pytest.approx(0.1)


def test_a_withdrawal_runs_along_the_parts_that_hold_the_part_only(wc) -> None:
    """With the interference matrices, only the touching parts that stay (free along the
    withdrawal) and block the part both ways across it size the withdrawal."""
    s = RobotSettings()
    w = CollisionWorld(wc, rod_through_frames(), np.eye(4))
    IF = np.ones((6, 4, 4), np.uint8)
    IF[2:, 1, 0] = IF[2:, 2, 0] = 0  # the frames' holes hold the rod across x
    assert withdraw_length(w, 0, 1, s, IF) == pytest.approx(0.18 + s.withdraw_clear)
    # were the first frame in the way along -x, it would be gone first: the rod slides 50 mm
    # along the second only, less than the plain withdrawal
    IF[1, 1, 0] = 0
    assert withdraw_length(w, 0, 1, s, IF) == s.withdraw
    # a block on a 300 mm plate (0.1 mm into it), withdrawn sideways along it: by extents it
    # slides the plate's length, but the plate only holds it from below, so it may lift off
    plate = box([0.3, 0.1, 0.01], [0.15, 0, 0.005])
    block = box([0.02, 0.02, 0.02], [0.01, 0, 0.0199])
    w = CollisionWorld(wc, [(np.asarray(m.vertices), np.asarray(m.faces))
                            for m in (block, plate)], np.eye(4))  # fmt: skip
    assert withdraw_length(w, 0, 0, s) == s.withdraw_max
    IF = np.ones((6, 2, 2), np.uint8)
    IF[5, 1, 0] = IF[4, 0, 1] = 0  # the plate blocks the block along -z only
    assert withdraw_length(w, 0, 0, s, IF) == s.withdraw


def test_path_hits_culls_change_no_answer(wc) -> None:
    """path_hits skips fcl at states whose bounding spheres are apart: the same hits and the
    same workcell / self-collision verdict as checking every state in full (valid, part_hits),
    bare, with a tool, and carrying a part (the rod, skipped as a motion skips its own part),
    on paths between random joint vectors and from home into the product."""
    slot = wc.slots[0]
    parts = rod_through_frames()
    bbox = np.array([np.min([v.min(axis=0) for v, _ in parts], axis=0),
                     np.max([v.max(axis=0) for v, _ in parts], axis=0)])  # fmt: skip
    w = CollisionWorld(wc, parts, slot.product_pose(bbox))
    rng = np.random.default_rng(3)
    tcp = np.eye(4)
    tcp[:3, 3] = [0.1, 0, 0.05]
    # a flange pose over the product's centre, pointing down, 5 to 15 cm above it
    ik, s = BatchIK(wc.arm, RobotSettings()), RobotSettings()
    down = np.repeat(np.diag([1.0, -1, -1, 1])[None], 4, axis=0)
    down[:, :3, 3] = w.pose[:3, :3] @ bbox.mean(axis=0) + w.pose[:3, 3]
    down[:, 2, 3] += [0.05, 0.08, 0.11, 0.15]
    into, ok = ik.solve(down, ik.seeds(rng, s.ik_seeds, wc.home), wc.home)
    assert ok.all()
    seen = {"hits": 0, "none": 0, "clear": 0}
    for trial in range(36):
        w.set_tool(wc.tools["E3"] if trial % 3 else None, 0.02)
        w.set_carried(0 if trial % 3 == 2 else None, tcp)
        a, b = rng.uniform(wc.arm.lower, wc.arm.upper, (2, wc.arm.dof))
        if trial % 2:  # from home into the product
            a, b = wc.home, into[trial % 4]
        Q = a + np.linspace(0, 1, 150)[:, None] * (b - a)
        want_hits = set().union(*(w.part_hits(q) for q in Q)) - {0}
        clear = all(w.valid(q, check_parts=False) for q in Q)
        assert w.path_hits(Q, skip={0}) == want_hits
        assert w.path_hits(Q, skip={0}, cell=True) == (want_hits if clear else None)
        seen["hits"] += bool(want_hits)
        seen["none"] += not clear
        seen["clear"] += clear
    assert min(seen.values()) >= 3, seen


def test_overlapping_jigs_are_rejected(tmp_path) -> None:
    """Every jig is an obstacle in every slot's world: two that overlap are an error naming
    both; jigs that share a face only are fine."""
    with pytest.raises(DspError, match="slots T1 and T2 overlap"):
        load_workcell(workcell_file(tmp_path, [(0.45, 0.0, 0.0), (0.5, 0.09, 0.0)]))
    assert len(load_workcell(workcell_file(tmp_path, [(0.45, 0.0, 0.0),
                                                      (0.55, 0.0, 0.0)])).slots) == 2
    # the shipped workcell's seven jigs do not overlap (load_workcell checks it)
    assert len(load_workcell().slots) == 7


def test_a_grasp_behind_a_hole_drives_the_fingers_into_its_wall(wc) -> None:
    """E3 on the rod from above, closing across it: grasped between the frames, pulling it
    out either way runs the fingers into a frame; grasped on its end beyond a frame, pulled
    that way, the fingers meet nothing."""
    w = CollisionWorld(wc, rod_through_frames(), np.eye(4))
    tool, s = wc.tools["E3"], RobotSettings()

    def grasp(x: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]]).T  # x across, z down
        T[:3, 3] = [x, 0, 0.05]
        return T

    def met(x: float, dx: float) -> set[int]:
        return withdrawal_tool_hits(w, grasp(x), np.array([dx, 0, 0]), tool, 0.015,
                                    s.withdraw_probe) - {0}  # fmt: skip

    assert met(0.1, -0.19) == {1} and met(0.1, 0.17) == {2}
    assert met(0.19, 0.17) == set() and met(0.006, -0.19) == set()
    assert met(0.19, -0.19) == {1, 2}
