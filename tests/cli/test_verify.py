"""`dspstudio verify` and the verification `export --mcap` runs, on a real simulated and planned
store: a clean export, motions made too fast, and files that are no dspstudio MCAP."""

from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from dspstudio.core.export.mcap import read_segments
from dspstudio.store import Store
from tests.cli.test_robot import make_capped
from tests.conftest import Cli
from tests.core.test_robot import workcell_file


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """The capped product analysed, simulated in its own two-slot workcell and planned (once for
    the module); tests get copies of its store. The workcell file stays where it was."""
    return capped_template(tmp_path_factory.mktemp("capped"))


def capped_template(folder: Path) -> Path:
    """`folder` with the capped store analysed, simulated (cell.toml beside it) and planned:
    the cap with E1, then the block with E2."""
    cli = Cli(folder)
    make_capped(folder, cli).close()
    cell = workcell_file(folder, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    con = sqlite3.connect(folder / "capped.dsp")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return folder


@pytest.fixture
def capped(projects, template) -> Path:
    shutil.copy(template / "capped.dsp", projects / "capped.dsp")
    return projects


@pytest.mark.slow
def test_an_exported_plan_verifies_clear(cli, capped, template, tmp_path) -> None:
    path = tmp_path / "capped.mcap"
    out = cli("export", "-p", "capped", "--mcap", path)
    assert f"wrote {path}" in out.stdout and "warning" not in out.output
    r = cli("verify", "--mcap", path)
    assert r.stdout.splitlines() == ["all 3 trajectories clear"]  # 2 motions, 1 tool change
    # the product and the workcell given explicitly: the same
    r = cli("verify", "--mcap", path, "-p", "capped", "--workcell", template / "cell.toml")
    assert r.stdout.splitlines() == ["all 3 trajectories clear"]
    # what the file says each trajectory does, as the store has it
    segments, product, head = read_segments(path)
    assert product == "capped" and head["workcell"] == str(template / "cell.toml")
    assert [s.kind for s in segments] == ["motion", "tool change", "motion"]
    segments = [s for s in segments if s.kind == "motion"]
    with Store.open("capped", capped) as store:
        ids = {r["name"]: r["id"] for r in store.part_table()}
        m = store.load_result("motion").arrays
    assert [s.part for s in segments] == [ids["cap"], ids["block"]]  # the cap comes off first
    assert segments[0].removed == set() and segments[1].removed == {ids["cap"]}
    assert [s.tool for s in segments] == ["E1", "E2"]
    for s in segments:
        assert s.kind == "motion" and s.contact is not None and s.opening > 0
        assert 0 < s.phases[0] < s.phases[1] < s.times[-1]
        assert s.velocities.shape == s.accelerations.shape == s.points.shape
    # velocities and accelerations are the stored ones, not differences of the positions
    offs = m["traj_offsets"]
    for s in segments:
        (k,) = [k for k in range(len(offs) - 1) if offs[k + 1] - offs[k] == len(s.times)
                and np.array_equal(m["traj_points"][offs[k]:offs[k + 1]], s.points)]  # fmt: skip
        assert np.array_equal(m["traj_accelerations"][offs[k] : offs[k + 1]], s.accelerations)
        assert np.allclose(m["motion_phases"][k], s.phases)


@pytest.mark.slow
def test_a_tool_change_is_planned_shown_timed_exported_and_verified(cli, capped, tmp_path):
    """The cap comes off with E1, the block with E2: the robot changes tools at the rack between
    them; `show` times the change and counts it in the plan's robot time, the MCAP carries it
    as its own trajectory, with the tool each part of it carries, and `verify` passes it."""
    plan = json.loads(cli("show", "-p", "capped", "--json").stdout)
    cap, block, base = plan["steps"]
    assert (cap["name"], cap["tool"], block["name"], block["tool"]) == ("cap", "E1", "block", "E2")
    assert "tool_change" not in cap and "tool_change" not in base  # E1 is mounted to begin with
    change = block["tool_change"]
    assert (change["from"], change["to"]) == ("E1", "E2") and change["seconds"] > 4.0  # + dwell
    motions = cap["trajectory"]["times"][-1] + block["trajectory"]["times"][-1]
    assert plan["tool_change_seconds"] == pytest.approx(change["seconds"])
    assert plan["robot_seconds"] == pytest.approx(motions + change["seconds"])
    text = cli("show", "-p", "capped").stdout
    assert f"tool change, {change['seconds']:.1f} s" in text and "E1 -> E2" in text
    assert f"robot time {plan['robot_seconds']:.1f} s" in text
    path = tmp_path / "capped.mcap"
    cli("export", "-p", "capped", "--mcap", path)
    segments, _, _ = read_segments(path)
    (seg,) = [s for s in segments if s.kind == "tool change"]
    assert seg.name == "step 2 (tool change E1 -> E2)" and segments[1] is seg
    assert (seg.from_tool, seg.tool, seg.part, seg.contact) == ("E1", "E2", None, None)
    assert seg.removed == {cap["part"]}
    # home -> above E1's dock, E1 left, home, above E2's dock, E2 taken, home: at rest at home
    # at both ends, the dwell at the rack between the leaving and the taking
    assert 0 < seg.phases[0] < seg.phases[1] < seg.times[-1]
    assert seg.times[-1] == pytest.approx(change["seconds"], abs=1e-6)
    assert np.allclose(seg.points[0], seg.points[-1]) and np.all(np.diff(seg.times) > 0)
    assert np.allclose(seg.velocities[[0, -1]], 0) and seg.velocities.shape == seg.points.shape
    with Store.open("capped", capped) as store:
        m = store.load_result("motion")
    assert np.allclose(seg.points[0], m.meta["workcell"]["home"])
    assert m.meta["tool_changes"]["tools"] == ["E1", "E2"]
    assert m.meta["tool_changes"]["dwell_s"] == 4.0 and not m.meta["tool_changes"]["reasons"]
    assert list(m.arrays["change_tool"]) == ["E1", "E2"]
    dock = m.meta["tool_changes"]["dock_seconds"]
    assert change["seconds"] == pytest.approx(2 * dock["E1"] + 2 * dock["E2"] + 4.0)
    assert cli("verify", "--mcap", path).stdout.splitlines() == ["all 3 trajectories clear"]
    # the guide: the change before the block's step, and the robot time in its head
    cli("export", "-p", "capped", "--guide", tmp_path / "guide.md")
    guide = (tmp_path / "guide.md").read_text()
    line = f"*Tool change E1 -> E2 at the rack, {change['seconds']:.1f} s, before step 2"
    assert guide.index("## Step 1: cap") < guide.index(line) < guide.index("## Step 2: block")
    assert f"Robot time {plan['robot_seconds']:.1f} s" in guide


@pytest.mark.slow
def test_consecutive_robot_steps_with_one_tool_need_no_tool_change(cli, capped, tmp_path):
    cli("tools", "-p", "capped", "block", "--tool", "E1")  # the cap's gripper takes both
    cell = Path(stored_workcell(capped))
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    plan = json.loads(cli("show", "-p", "capped", "--json").stdout)
    assert [st["tool"] for st in plan["steps"][:2]] == ["E1", "E1"]
    assert not any("tool_change" in st for st in plan["steps"])
    assert plan["tool_change_seconds"] == 0.0
    assert plan["robot_seconds"] == pytest.approx(
        sum(st["trajectory"]["times"][-1] for st in plan["steps"][:2]))
    assert "tool change" not in cli("show", "-p", "capped").stdout
    with Store.open("capped", capped) as store:
        m = store.load_result("motion")
    assert m.meta["tool_changes"]["tools"] == ["E1"] and len(m.arrays["change_tool"]) == 0
    path = tmp_path / "one-tool.mcap"
    cli("export", "-p", "capped", "--mcap", path)
    segments, _, _ = read_segments(path)
    assert [s.kind for s in segments] == ["motion", "motion"]


@pytest.mark.slow
def test_a_rack_out_of_reach_is_said_and_its_tool_change_is_not_exported(cli, capped, tmp_path):
    cell = Path(stored_workcell(capped)).read_text()
    far = tmp_path / "far-rack.toml"
    far.write_text(cell.replace("center = [-0.30, 0.50, 0.15]", "center = [-1.5, 1.5, 0.15]"))
    out = cli("simulate", "-p", "capped", "--workers", "1", "--workcell", far).stdout
    assert "move the rack" in " ".join(out.split())
    out = json.loads(cli("simulate", "-p", "capped", "--workers", "1", "--workcell", far,
                         "--json").stdout)  # fmt: skip
    assert out["rack_tools"] == [] and out["rack_reasons"] == {
        "E1": "the dock of E1 is out of reach of the arm",
        "E2": "the dock of E2 is out of reach of the arm"}
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    plan = json.loads(cli("show", "-p", "capped", "--json").stdout)
    change = plan["steps"][1]["tool_change"]
    assert (change["from"], change["to"], change["seconds"]) == ("E1", "E2", None)
    assert "robot_seconds" not in plan  # not all of the robot's time is known
    r = cli("export", "-p", "capped", "--mcap", tmp_path / "x.mcap", ok=False)
    assert r.exit_code == 1 and "needs a tool change E1 -> E2" in r.output
    assert not (tmp_path / "x.mcap").exists()


def stored_workcell(projects: Path) -> str:
    """The workcell file the stored motions of `capped` were made in."""
    with Store.open("capped", projects) as store:
        return store.load_result("motion").meta["workcell"]["source"]


@pytest.mark.slow
def test_motions_too_fast_are_refused_unless_forced(cli, capped, tmp_path) -> None:
    with Store.open("capped", capped) as store:
        m = store.load_result("motion")
        arrays = dict(m.arrays)
        # every trajectory run in a fifth of its time: the same path, five times as fast
        arrays["traj_times"] = m.arrays["traj_times"] * 0.2
        arrays["traj_velocities"] = m.arrays["traj_velocities"] * 5
        arrays["motion_phases"] = m.arrays["motion_phases"] * 0.2
        store.save_result("motion", arrays, m.meta, m.input_hash)
    path = tmp_path / "fast.mcap"
    r = cli("export", "-p", "capped", "--mcap", path, "--json", tmp_path / "plan.json", ok=False)
    assert r.exit_code == 1
    (line,) = r.output.strip().splitlines()
    assert "not written, it fails verification" in line and "velocity" in line
    assert "beyond the limit" in line and "--force" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["projects"]  # neither file, no temp
    r = cli("export", "-p", "capped", "--mcap", path, "--force")
    assert path.exists() and "fails verification (written with --force)" in r.output
    r = cli("verify", "--mcap", path, ok=False)
    assert r.exit_code == 1
    lines = r.stdout.splitlines()
    assert lines and all("beyond the limit" in x for x in lines)
    assert any(x.startswith("step 1 (cap): ") and " velocity " in x for x in lines)
    assert any(x.startswith("step 2 (block): ") for x in lines)


def test_files_that_are_no_dspstudio_mcap_are_one_line_errors(cli, projects, tmp_path) -> None:
    from mcap_ros2.writer import Writer

    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    r = cli("verify", "--mcap", text, ok=False)
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1
    assert "is not an MCAP file" in r.output and "export it again" in r.output
    # a real MCAP of another tool (or an older dspstudio): what is missing, and what to do
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.write_message("/dsp/plan", schema, {"data": "{}"}, log_time=1, publish_time=1)
        w.finish()
    r = cli("verify", "--mcap", other, ok=False)
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1
    assert "no dspstudio segment record" in r.output and "export it again" in r.output
    r = cli("verify", "--mcap", tmp_path / "none.mcap", ok=False)
    assert r.exit_code == 1 and "not found" in r.output


@pytest.mark.slow
def test_as1_with_its_robot_exports_trajectories_that_verify(cli, projects, tmp_path) -> None:
    """AS1 end to end with every part the robot's: simulate, plan, export --mcap (verified
    before it writes), verify. Each nut comes off before the bolt or rod it is on, the nut
    seated flush on l-bracket_1 included (gripped along the rod from its free end); each tool
    change is its own segment; no exported sample is beyond a limit."""
    from dspstudio.core.robot.verify import limit_violations
    from dspstudio.core.robot.workcell import load_workcell
    from tests.conftest import AS1

    cli("import", AS1, "--name", "as1")
    cli("analyze", "-p", "as1", "--workers", "1")
    out = json.loads(cli("simulate", "-p", "as1", "--workers", "2", "--json").stdout)
    assert out["unreachable"] == []
    cli("plan", "-p", "as1", "--generations", "10", "--population", "20")
    plan = json.loads(cli("show", "-p", "as1", "--json").stdout)
    assert plan["available"] and all(st["ok"] for st in plan["steps"])
    at = {st["name"]: i for i, st in enumerate(plan["steps"])}
    joints = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    assert {(j["fastener_name"], j["other_name"]) for j in joints} >= {("rod", "nut")}
    for j in joints:  # what a mechanic does: the nut off, then its bolt (or rod)
        assert at[j["other_name"]] < at[j["fastener_name"]], j
    nut = plan["steps"][at["nut"]]
    assert nut["agent"] == "robot" and len(nut["trajectory"]["times"]) > 1
    path = tmp_path / "as1.mcap"
    out = cli("export", "-p", "as1", "--mcap", path)
    assert f"wrote {path}" in out.stdout and "warning" not in out.output
    segments, product, _ = read_segments(path)
    assert product == "as1"
    assert cli("verify", "--mcap", path).stdout.splitlines() == [
        f"all {len(segments)} trajectories clear"]  # fmt: skip
    changes = [st["tool_change"] for st in plan["steps"] if st.get("tool_change")]
    kinds = [s.kind for s in segments]
    assert kinds.count("tool change") == len(changes) > 0
    robot = [st for st in plan["steps"] if st.get("trajectory")]
    assert kinds.count("motion") == len(robot)
    assert plan["robot_seconds"] == pytest.approx(
        sum(st["trajectory"]["times"][-1] for st in robot) + plan["tool_change_seconds"])
    wc = load_workcell()
    for s in segments:
        assert limit_violations(s, wc) == []
        assert np.all(np.abs(s.velocities) <= wc.vmax)
        assert np.all(np.abs(s.accelerations) <= wc.amax)
        assert np.all(s.points >= wc.arm.lower) and np.all(s.points <= wc.arm.upper)


@pytest.mark.slow
def test_a_damaged_mcap_is_reported_as_damaged_never_as_a_robot_fault(cli, capped, tmp_path):
    """Seeded byte flips of an exported file: each copy either verifies as the original did
    (the flip hit bytes no reader looks at) or is reported, in one line, as damaged, naming
    what; never a traceback, never a robot fault made of garbage numbers."""
    import random

    path = tmp_path / "capped.mcap"
    cli("export", "-p", "capped", "--mcap", path)
    data = path.read_bytes()
    clear = cli("verify", "--mcap", path).stdout.splitlines()
    damaged = 0
    cases = [(seed, 8) for seed in range(1, 9)] + [(seed, 1) for seed in range(20, 36)]
    for seed, n in cases:
        rng = random.Random(seed)
        b = bytearray(data)
        for _ in range(n):
            at = rng.randrange(8, len(b) - 8)
            b[at] ^= 1 << rng.randrange(8)
        bad = tmp_path / f"bad{seed}.mcap"
        bad.write_bytes(bytes(b))
        r = cli("verify", "--mcap", bad, "-p", "capped", ok=False)
        assert "Traceback" not in r.output, (seed, r.output)
        if r.exit_code == 0:
            assert r.stdout.splitlines() == clear, seed
            continue
        lines = r.output.strip().splitlines()
        assert r.exit_code == 1 and len(lines) == 1, (seed, r.output)
        assert "damaged" in lines[0] and "export it again" in lines[0], (seed, lines[0])
        damaged += 1
    assert damaged >= len(cases) // 2  # most flips land in bytes that matter


@pytest.mark.parametrize("address", ["garbage", "http://x y", "tcp://localhost:abc",
                                     "tcp://:8786", "tcp://host:70000"])
def test_a_malformed_scheduler_address_is_a_one_line_error(cli, projects, address):
    for command in ("analyze", "simulate"):
        r = cli(command, "-p", "nothing", "--scheduler", address, ok=False)
        assert r.exit_code != 0 and "Traceback" not in r.output
        said = " ".join(r.output.split())
        assert "not a Dask scheduler address" in said and "tcp://HOST:PORT" in said, said
