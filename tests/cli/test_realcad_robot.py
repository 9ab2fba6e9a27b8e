"""The robot half on real CAD, as a new user runs it: default labels, then analyze, simulate,
plan, export --mcap and verify. A part the robot cannot take out is a human step that says
why, never a dead end; the robot's share goes to the cell as an MCAP that verifies."""

from __future__ import annotations

import json
import re

import pytest

from tests.conftest import ASSEMBLIES

CORPUS = ASSEMBLIES / "corpus"
PLAN = ("--generations", "40", "--iterations", "1", "--population", "40", "--seed", "0")


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["turtleneck", "klicky_probe_v1", "pushdevice"])
def test_a_real_product_gets_a_robot_and_human_plan_that_verifies(cli, projects, stem):
    name = stem.replace("_", "-")
    cli("import", CORPUS / f"{stem}.step", "--name", name)
    cli("analyze", "-p", name)
    out = cli("simulate", "-p", name, "--json")  # completes, whatever the robot cannot reach
    sim = json.loads(out.stdout)
    reached = sum(t["with_motion"] for t in sim["by_tool"].values())
    assert reached >= 1 and sim["motions"] > 0
    shown = json.loads(cli("plan", "-p", name, *PLAN, "--json").stdout)
    assert shown["available"] and shown["robot_simulated"], shown["explanation"]
    steps = shown["steps"][:-1]  # the root stays on its jig
    robot = [st for st in steps if st["agent"] == "robot"]
    human = [st for st in steps if st["agent"] == "human"]
    assert robot, "the robot takes no part out"
    assert shown["robot_steps"] == len(robot) and shown["human_steps"] == len(human)
    # each robot step runs along a stored motion, each human step says why it is human
    assert all("trajectory" in st and st["tool"] != "human" for st in robot)
    assert all(st["tool"] == "human" and st["why_human"] for st in human)
    assert shown["robot_seconds"] > 0 and shown["total_seconds"] == pytest.approx(
        shown["robot_seconds"] + shown["human_seconds"])
    mcap = projects / f"{name}.mcap"
    guide = projects / f"{name}-guide.md"
    cli("export", "-p", name, "--mcap", mcap, "--guide", guide)
    out = cli("verify", "--mcap", mcap, "-p", name)
    n = int(re.search(r"all (\d+) trajectories clear", out.stdout).group(1))
    changes = sum(1 for st in shown["steps"] if st.get("tool_change"))
    assert n == len(robot) + changes
    text = " ".join(guide.read_text().split())
    text = text.replace("\\_", "_").replace("\\*", "*").replace("\\|", "|")  # Markdown's
    for st in human:
        assert f"Why by hand: {st['why_human']}." in text
    assert "human time" in text.lower() and "total" in text
