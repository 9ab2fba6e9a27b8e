"""Operator overrides of the matrices: what blocks a part, an override freeing it, kept across
re-analysis, gone when a part's geometry changes, part of the plan's hash, clean bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store


@pytest.fixture
def demo(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    cli("analyze", "-p", "demo", "--workers", "1")
    return "demo"


def single_blocker(cli) -> tuple[str, str, str]:
    """A part that cannot leave first, and a direction only one part blocks: (part, dir, other)."""
    names = json.loads(cli("matrices", "-p", "demo", "--json").output)["names"]
    for name in names:
        if name.endswith("_base"):
            continue
        b = json.loads(cli("blocks", name, "-p", "demo", "--json").output)
        if b["free_directions"]:
            continue
        for d, blockers in b["directions"].items():
            if len(blockers) == 1:
                return name, d, blockers[0]["name"]
    raise AssertionError("the demo has no part held by a single part in one direction")


def first_step(cli, part: str) -> dict:
    rows = json.loads(cli("parts", "-p", "demo", "--json").output)
    ids = {r["name"]: r["id"] for r in rows}
    root = next(r["id"] for r in rows if r["base"])
    matrix = json.loads(cli("matrices", "-p", "demo", "--json").output)["parts"]
    order = [ids[part]] + [i for i in matrix if i not in (ids[part], root)] + [root]
    out = cli("check", "-p", "demo", "--sequence", ",".join(map(str, order)), "--json", ok=False)
    return json.loads(out.output)["steps"][0]


def test_an_override_frees_a_part_in_check_and_matrices(cli, demo):
    part, d, other = single_blocker(cli)
    assert not first_step(cli, part)["ok"]
    before = json.loads(cli("matrices", "-p", "demo", "--json").output)
    out = cli("override", part, "-p", "demo", "--from", other, "--dir", d, "--free",
              "--reason", "facet overlap").output
    assert f"{part} along {d} from {other} is free (facet overlap)" in out
    after = json.loads(cli("matrices", "-p", "demo", "--json").output)
    j, i, k = before["directions"].index(d), after["names"].index(other), after["names"].index(part)
    opposite = before["directions"].index({"+": "-", "-": "+"}[d[0]] + d[1])
    assert before["if"][j][i][k] == 0 and after["if"][j][i][k] == 1
    assert after["if"][opposite][k][i] == 1  # IF[-d, k, i] = IF[+d, i, k]
    assert [(o["part"], o["other"], o["direction"], o["free"]) for o in after["overrides"]] == [
        (part, other, d, True)]
    assert first_step(cli, part)["ok"]
    b = json.loads(cli("blocks", part, "-p", "demo", "--json").output)
    assert d in b["free_directions"]
    (entry,) = b["directions"][d]
    assert entry["computed_free"] is False and entry["free"] is True and entry["override"]
    # listed, kept across a re-analysis, cleared on request
    listed = json.loads(cli("overrides", "-p", "demo", "--json").output)
    assert listed[0]["reason"] == "facet overlap" and listed[0]["active"]
    cli("analyze", "-p", "demo", "--workers", "1")
    assert first_step(cli, part)["ok"]
    assert "cleared 1 override" in cli("override", part, "-p", "demo", "--clear").output
    assert not first_step(cli, part)["ok"]


def test_overrides_make_plans_stale_and_vanish_with_changed_geometry(cli, projects, demo):
    cli("plan", "-p", "demo", "--generations", "5", "--iterations", "1", "--population", "20",
        ok=False)
    with Store.open("demo", projects) as store:
        run = store.load_run(kind="plan")
        assert not store.is_stale(run)
        names = [r["name"] for r in store.part_table() if not r["ignore"]]
    a, b = names[3], names[4]
    cli("override", a, "-p", "demo", "--from", b, "--dir", "+x", "--blocked")
    with Store.open("demo", projects) as store:
        assert store.is_stale(store.load_run(kind="plan"))  # the plan did not know it
        assert not store.is_stale(store.load_result("relations"))  # the matrices still hold
    # a re-import with the same geometry keeps it; one with a moved part drops it
    import_assembly(build_demo(), projects_dir=projects, force=True)
    with Store.open("demo", projects) as store:
        assert [o.part for o in store.list_overrides()] == [a]
    moved = build_demo()
    part = next(p for p in moved.parts if p.name == b)
    part.vertices = part.vertices + np.array([0.0, 0.0, 0.001])
    import_assembly(moved, projects_dir=projects, force=True)
    with Store.open("demo", projects) as store:
        assert store.list_overrides() == []


@pytest.mark.parametrize("args, message", [
    (["P08_shaft", "--from", "P09_outputpulley", "--dir", "+w", "--free"], "unknown direction"),
    (["P08_shaft", "--from", "P09_outputpulley", "--dir", "z", "--free"], "has no sign; give +z"),
    (["nothing", "--from", "P09_outputpulley", "--dir", "+z", "--free"], "unknown part"),
    (["P08_shaft", "--from", "P08_shaft", "--dir", "+z", "--free"], "does not block itself"),
    (["P08_shaft", "--dir", "+z", "--free"], "needs --from"),
    (["P08_shaft", "--clear"], "has no such override"),
    (["P1*", "--from", "P08_shaft", "--dir", "+z", "--free"], "matches"),
])
def test_bad_overrides_are_one_line_errors_and_change_nothing(cli, projects, demo, args, message):
    with Store.open("demo", projects) as store:
        before = store.plan_hash()
    result = cli("override", *args, "-p", "demo", ok=False)
    assert result.exit_code == 1 and result.output.startswith("error: ")
    assert message in result.output and "Traceback" not in result.output
    with Store.open("demo", projects) as store:
        assert store.plan_hash() == before and store.list_overrides() == []


@pytest.mark.parametrize("args", [
    ["override", "P08_shaft", "--from", "P09_outputpulley", "--dir", "+z", "--free", "--blocked"],
    ["label", "P08_shaft", "--value", "--no-value"],
    ["label", "P08_shaft", "--no-flexible", "--task", "plate", "--flexible"],
])
def test_opposite_flags_together_are_refused_and_change_nothing(cli, projects, demo, args):
    with Store.open("demo", projects) as store:
        before = store.plan_hash()
    result = cli(*args, "-p", "demo", ok=False)
    assert result.exit_code == 2 and "contradict each other: give one of them" in result.output
    with Store.open("demo", projects) as store:
        assert store.plan_hash() == before and store.list_overrides() == []


def test_help_gives_flags_no_value_type(cli):
    for command in (["label", "--help"], ["override", "--help"], ["--help"]):
        out = cli(*command).output
        assert "--help" in out and "<bool>" not in out, command
