"""One decision of each part's tool (labels, overrides, workcell), stored, read by every stage."""

from __future__ import annotations

import json

from dspstudio.core.plan_settings import PlanSettings
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.pipeline.planning import check, plan
from dspstudio.pipeline.tools import KIND, load_tools
from dspstudio.store import Store
from tests.cli.test_robot import make_capped
from tests.core.test_robot import workcell_file


def test_an_edited_workcell_tool_is_the_one_simulate_plan_and_tools_use(cli, projects, tmp_path):
    make_capped(projects, cli)
    cell = workcell_file(tmp_path, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    # E2's stroke no longer takes the 30 mm block: the rules give it E1 in this workcell
    cell.write_text(cell.read_text() + "\n[tools.E2]\nstroke = 0.02\n")
    rows = json.loads(cli("tools", "-p", "capped", "--json").stdout)
    before = {r["name"]: r["tool"] for r in rows}
    assert before["block"] == "E2"
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    with Store.open("capped", projects) as store:
        ids = {r["name"]: r["id"] for r in store.part_table()}
        motion = store.load_result("motion")
        assert motion.meta["tools"][str(ids["block"])] == "E1"
        stored = store.load_result(KIND)
        assert stored.meta["tools"][str(ids["block"])] == "E1"
        assert stored.meta["rules"] == {"tools": {"E2": {"stroke": 0.02}}}
        # the plan reads the same decision: no "simulated with other tools" refusal
        ctx = load_plan_input(store)
        assert ctx.inp.tools[list(ctx.inp.ids).index(ids["block"])] == "E1"
    rows = json.loads(cli("tools", "-p", "capped", "--json").stdout)
    assert {r["name"]: r["tool"] for r in rows}["block"] == "E1"
    assert "old tool" not in cli("tools", "-p", "capped", "--json").output
    cli("plan", "-p", "capped", "--generations", "5", "--population", "12")
    shown = json.loads(cli("show", "-p", "capped", "--json").stdout)
    assert {st["name"]: st["tool"] for st in shown["steps"]}["block"] == "E1"


def test_a_human_override_is_a_human_step_without_a_robot_motion(cli, projects, tmp_path):
    make_capped(projects, cli)
    cell = workcell_file(tmp_path, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    # the cap over the block: a human takes it, so no robot motion of it is looked for
    cli("tools", "-p", "capped", "cap", "--tool", "human")
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    with Store.open("capped", projects) as store:
        ids = {r["name"]: r["id"] for r in store.part_table()}
        assert load_tools(store).tools[ids["cap"]] == "human"
        result = check(store, [ids["cap"], ids["block"], ids["base"]])
        cap = result["steps"][0]
        assert cap["agent"] == "human" and cap["ok"] and cap["reasons"] == []
        assert result["available"]
        outcome = plan(store, PlanSettings(generations=5, population=12, iterations=1))
        assert outcome.available, outcome.explanation
