"""The robot CLI on real stores: tools (show, override), simulate (motions, refusals), MCAP."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from dspstudio.core.assembly import Assembly
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store
from tests.core.test_robot import capped_product, workcell_file

MOTION_ARRAYS = {
    "parts", "motion_part", "mf", "motion_slot", "motion_contact", "motion_direction",
    "motion_length", "motion_phases", "motion_opening", "motion_tool", "traj_offsets",
    "traj_points",
    "traj_times", "traj_velocities", "traj_accelerations",
    # the paths to the tool rack (empty when the robot parts use one tool)
    "change_tool", "change_offsets", "change_points", "change_times", "change_velocities",
    "change_accelerations", "change_dwell",
}  # fmt: skip


def make_capped(projects, cli, analyze: bool = True) -> Store:
    parts = capped_product()
    for p in parts:
        p.labels.source = {"task": "operator"}
        p.path = f"/{p.name}"
    import_assembly(Assembly(name="capped", parts=parts), projects_dir=projects)
    if analyze:
        cli("analyze", "-p", "capped", "--workers", "1")
    return Store.open("capped", projects)


def test_tools_show_and_override(cli, projects) -> None:
    make_capped(projects, cli, analyze=False)
    rows = json.loads(cli("tools", "-p", "capped", "--json").stdout)
    by = {r["name"]: r for r in rows}
    assert by["block"]["tool"] == "E2" and "width 30.0 mm" in by["block"]["reason"]
    assert "block" in cli("tools", "-p", "capped").stdout
    out = cli("tools", "-p", "capped", "block", "--tool", "e5")
    assert "E5" in out.stdout and "operator override" in out.stdout
    rows = json.loads(cli("tools", "-p", "capped", "--json").stdout)
    assert {r["name"]: r["tool"] for r in rows}["block"] == "E5"
    assert {r["name"]: r["override"] for r in rows}["block"] == "E5"
    bad = cli("tools", "-p", "capped", "block", "--tool", "E9", ok=False)
    assert bad.exit_code == 1 and "unknown tool" in bad.output
    bad = cli("tools", "-p", "capped", "nothing", "--tool", "E1", ok=False)
    assert bad.exit_code == 1 and "unknown part 'nothing'" in bad.output
    cli("tools", "-p", "capped", "block", "--tool", "")  # clears the override
    rows = json.loads(cli("tools", "-p", "capped", "--json").stdout)
    assert {r["name"]: r["tool"] for r in rows}["block"] == "E2"


def test_simulate_refusals(cli, projects, tmp_path) -> None:
    make_capped(projects, cli, analyze=False)
    out = cli("simulate", "-p", "capped", "--workers", "1", ok=False)
    assert out.exit_code == 1 and "analyze" in out.output
    cli("analyze", "-p", "capped", "--workers", "1")
    out = cli("simulate", "-p", "capped", "--workcell", tmp_path / "none.toml", ok=False)
    assert out.exit_code == 1 and "not found" in out.output
    assert Store.open("capped", projects).load_result("motion") is None  # nothing stored


def test_a_part_the_robot_cannot_reach_is_a_human_step(cli, projects, tmp_path) -> None:
    # the only slot is out of the arm's reach: simulate does not stop, it records what the
    # robot lacked per part, and the plan gives those parts to a human, saying why
    make_capped(projects, cli)
    far = workcell_file(tmp_path, [(1.9, 0.0, 0.0)])
    out = cli("simulate", "-p", "capped", "--workers", "1", "--workcell", far)
    said = " ".join(out.stdout.split())  # as printed, without the terminal's line breaks
    assert "0 of 2 robot parts got a robot motion" in said
    assert "a human takes out the 2 without one: block, cap" in said
    assert "'base'" not in out.output  # the root stays on its jig: it needs no motion
    m = Store.open("capped", projects).load_result("motion")
    assert len(m.arrays["motion_part"]) == 0
    rows = {r["name"]: r for r in json.loads(cli("tools", "-p", "capped", "--json").stdout)}
    found = rows["block"]["simulated"]
    assert found["contacts"] > 0 and found["reachable"] == 0 and found["motions"] == 0
    assert "joint limits reach none" in found["reason"]
    assert "robot lacks" in cli("tools", "-p", "capped").stdout
    shown = json.loads(cli("plan", "-p", "capped", "--generations", "5", "--iterations", "1",
                           "--json").stdout)
    assert shown["available"] and shown["robot_simulated"]
    block = next(st for st in shown["steps"] if st["name"] == "block")
    assert block["agent"] == "human" and block["tool"] == "human"
    assert block["robot_tool"] == "E2" and "cannot take it out" in block["why_human"]
    assert shown["robot_steps"] == 0 and shown["human_steps"] == 2
    assert shown["human_seconds"] > 0
    # the method's original rule: without the fallback no plan exists
    out = cli("plan", "-p", "capped", "--generations", "5", "--iterations", "1",
              "--no-human-fallback", ok=False)
    assert out.exit_code == 1 and "NOT available" in out.output
    # the operator's robot label keeps the strict rule for that part alone
    cli("label", "-p", "capped", "block", "--robot")
    out = cli("plan", "-p", "capped", "--generations", "5", "--iterations", "1", ok=False)
    assert out.exit_code == 1 and "must be taken out by the robot" in out.output


def test_simulate_stores_motions_and_mcap(cli, projects, tmp_path) -> None:
    from dspstudio.pipeline.export import load_plan
    from dspstudio.pipeline.robot import export_mcap

    make_capped(projects, cli)
    cell = workcell_file(tmp_path, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    out = cli("simulate", "-p", "capped", "--workers", "2", "--workcell", cell, "--json")
    summary = json.loads(out.stdout)
    assert summary["unreachable"] == [] and summary["motions"] > 0
    store = Store.open("capped", projects)
    m = store.load_result("motion")
    assert set(m.arrays) == MOTION_ARRAYS and not store.is_stale(m)
    a = m.arrays
    M, N = len(a["motion_part"]), len(a["parts"])
    assert a["mf"].shape == (M, N) and a["mf"].dtype == np.uint8
    assert a["motion_contact"].shape == (M, 7) and a["traj_offsets"][-1] == len(a["traj_times"])
    assert a["traj_points"].shape == (len(a["traj_times"]), 7)
    assert m.meta["joint_names"][0] == "panda_joint1" and m.meta["unreachable"] == []
    ids = {r["name"]: r["id"] for r in store.part_table()}
    block = list(a["parts"]).index(ids["block"])
    cap = list(a["parts"]).index(ids["cap"])
    assert np.all(a["mf"][a["motion_part"] == block, cap] == 0)  # the cap is in the way
    out = cli("tools", "-p", "capped", "cap", "--tool", "E3")
    assert "the stored robot motions used the old tool" in out.output
    cli("tools", "-p", "capped", "cap", "--tool", "")
    assert "old tool" not in cli("tools", "-p", "capped", "cap", "--tool", "").output
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    plan = load_plan(store, None)
    names = [st.name for st in plan.steps]
    assert names.index("cap") < names.index("block")  # the neighbour comes off first
    path = tmp_path / "capped.mcap"
    export_mcap(store, plan, path)
    with open(path, "rb") as f:
        topics = [
            (c.topic, len(d.points) if c.topic == "/dsp/trajectory" else 0)
            for _, c, _, d in make_reader(f, decoder_factories=[DecoderFactory()])
            .iter_decoded_messages()
        ]  # fmt: skip
    robot_steps = [st for st in plan.steps[:-1] if st.robot]
    changes = [st for st in robot_steps if st.tool_change]  # the cap's E1, then the block's E2
    assert [(c["from"], c["to"]) for c in (st.tool_change for st in changes)] == [("E1", "E2")]
    trajs = [n for t, n in topics if t == "/dsp/trajectory"]
    assert len(trajs) == len(robot_steps) + 1 and all(n > 1 for n in trajs)


def test_cancel_leaves_the_store_unchanged(cli, projects) -> None:
    from dspstudio.pipeline.robot import simulate
    from dspstudio.progress import Cancelled

    store = make_capped(projects, cli)
    seen = []

    def progress(done: int, total: int, message: str = "") -> None:
        seen.append(done)
        if done >= 1:
            raise Cancelled()

    with pytest.raises(Cancelled):
        simulate(store, workers=1, progress=progress)
    assert seen and store.load_result("motion") is None


def test_negative_seed_is_a_usage_error(cli, projects) -> None:
    make_capped(projects, cli)
    out = cli("simulate", "-p", "capped", "--seed", "-1", ok=False)
    assert out.exit_code == 2 and "--seed" in out.output
    assert isinstance(out.exception, SystemExit)  # a usage error, no traceback


@pytest.mark.slow
def test_same_seed_simulate_stores_identical_arrays_with_any_workers(cli, projects) -> None:
    """AS1 with one robot part whose motions need RRT-Connect around its neighbours (bolt_2), the
    others by hand: inline, on 2 workers (forked after the inline run planned) and inline again,
    the same seed stores the same motion arrays, bit for bit."""
    from tests.conftest import AS1

    cli("import", AS1, "--name", "as1")
    names = [r["name"] for r in Store.open("as1", projects).part_table()]
    cli("label", "-p", "as1", *[n for n in names if n != "bolt_2"],
        "--task", "manual")  # fmt: skip
    cli("analyze", "-p", "as1", "--workers", "1")
    runs = []
    for workers in ("1", "2", "1"):
        cli("simulate", "-p", "as1", "--workers", workers, "--seed", "3")
        runs.append(Store.open("as1", projects).load_result("motion").arrays)
    assert set(runs[0]) == MOTION_ARRAYS and len(runs[0]["motion_part"]) > 0
    for run in runs[1:]:
        for key, value in runs[0].items():
            assert value.dtype == run[key].dtype and np.array_equal(value, run[key]), key
