"""`dspstudio demo`: the built-in product, imported with its labels, through every stage."""

import json

import pytest


def test_demo_runs_every_stage_on_the_labelled_belt_drive(cli, projects):
    out = cli("demo", "--generations", "30", "--iterations", "2", "--no-robot").stdout
    assert "imported demo" in out
    rows = {r["name"]: r for r in json.loads(cli("parts", "-p", "demo", "--json").stdout)}
    assert len(rows) >= 25
    belt = next(r for n, r in rows.items() if "belt" in n)
    assert belt["task"] == "manual" and belt["flexible"]
    motor = next(r for n, r in rows.items() if n.split("_")[1] == "motor")
    assert motor["task"] == "manual" and motor["value"]
    spacers_washers = [r for n, r in rows.items() if "spacer" in n or "washer" in n]
    assert spacers_washers and all(r["ignore"] for r in spacers_washers)
    (base,) = [r for r in rows.values() if r["base"]]
    assert "baseplate" in base["name"]
    screws = [r for n, r in rows.items() if "screw" in n]
    assert len(screws) >= 4 and all(r["task"] == "screw" for r in screws)
    assert any(r["task"] == "nut" for r in rows.values())

    # Every stage ran and left its result: matrices, a plan whose best sequence is available,
    # and the exported files.
    matrices = json.loads(cli("matrices", "-p", "demo", "--json").stdout)
    active = [r["id"] for r in rows.values() if not r["ignore"]]
    assert sorted(matrices["parts"]) == sorted(active)
    plan = json.loads(cli("show", "-p", "demo", "--json").stdout)
    assert plan["available"] and plan["sequence"][-1] == base["id"]
    assert sorted(plan["sequence"]) == sorted(active)
    assert "P06_belt_manual_flexible" in out  # the plan table
    assert (projects / "demo-guide.html").exists() and (projects / "demo-plan.json").exists()

    # A second run replaces the product instead of failing.
    again = cli("demo", "--generations", "5", "--iterations", "1", "--no-robot").stdout
    assert "re-imported demo" in again


@pytest.mark.slow
def test_the_demo_with_its_robot_exports_trajectories_that_verify(cli, projects):
    from dspstudio.core.export.mcap import read_segments

    cli("demo", "--generations", "20", "--iterations", "1")
    mcap = projects / "demo.mcap"
    assert mcap.exists()  # export --mcap verified it before writing it
    out = cli("verify", "--mcap", mcap).stdout
    segments, product, _ = read_segments(mcap)
    assert product == "demo" and f"all {len(segments)} trajectories clear" in out
    plan = json.loads(cli("show", "-p", "demo", "--json").stdout)
    changes = [st["tool_change"] for st in plan["steps"] if st.get("tool_change")]
    kinds = [seg.kind for seg in segments]
    # every tool change at the rack is its own segment, timed, and counted in the robot time
    assert kinds.count("tool change") == len(changes) > 0
    assert all(c["seconds"] > 0 for c in changes)
    assert plan["robot_seconds"] >= plan["tool_change_seconds"] == pytest.approx(
        sum(c["seconds"] for c in changes))
