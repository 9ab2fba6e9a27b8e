"""`dspstudio suggest` on ToolPost (the shared file that deadlocks): plan and check say why it is
locked and how to unlock it; applying a suggestion makes it available, as check confirms; bad
input is a one-line error with the store unchanged."""

from __future__ import annotations

import json

import pytest

from dspstudio.store import Store
from tests.conftest import TOOLPOST


def edits(projects, name: str) -> tuple:
    """Every operator-visible input of a plan: labels, tool and matrix overrides, results."""
    with Store.open(name, projects) as store:
        results = {k: store.load_result(k).created for k in store.info()["results"]}
        return (store.part_table(), [o.as_dict() for o in store.list_overrides()],
                store.plan_hash(), results.get("relations"))


@pytest.fixture(scope="module")
def toolpost_store(tmp_path_factory):
    """ToolPost imported and analysed once; each test copies the store file."""
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.product import import_file

    folder = tmp_path_factory.mktemp("tp")
    import_file(TOOLPOST, name="tp", projects_dir=folder)
    with Store.open("tp", folder) as store:
        analyze(store, workers=1)
    return folder / "tp.dsp"


@pytest.fixture
def tp(projects, toolpost_store):
    (projects / "tp.dsp").write_bytes(toolpost_store.read_bytes())
    return "tp"


def test_plan_says_why_toolpost_is_locked_and_how_to_unlock_it(cli, tp):
    out = cli("plan", "-p", tp, "--generations", "5", "--iterations", "1", ok=False)
    assert out.exit_code == 1
    assert "no order can take out wedge" in out.output and "to unlock it" in out.output
    assert f"dspstudio suggest -p {tp} --apply 1" in out.output
    ids = [r["id"] for r in json.loads(cli("parts", "-p", tp, "--json").output)
           if not r["permanent"]]  # the ring rides out with the body
    root = next(r["id"] for r in json.loads(cli("parts", "-p", tp, "--json").output)
                if r["name"] == "block")
    order = [i for i in ids if i != root] + [root]
    checked = cli("check", "-p", tp, "--sequence", ",".join(map(str, order)), ok=False)
    assert checked.exit_code == 1 and "to unlock it" in checked.output


def test_applying_a_suggestion_makes_toolpost_available(cli, projects, tp):
    listed = json.loads(cli("suggest", "-p", tp, "--json").output)
    assert listed and listed[0]["number"] == 1
    assert all(len(s["actions"]) <= 4 for s in listed)
    touched = [len({a["part"] for a in s["actions"]} | {a.get("other") for a in s["actions"]
                                                        if a.get("other")}) for s in listed]
    assert touched == sorted(touched)
    for number in range(1, len(listed) + 1):
        (projects / "try.dsp").write_bytes((projects / f"{tp}.dsp").read_bytes())
        out = cli("suggest", "-p", "try", "--apply", str(number))
        assert f"applied suggestion {number}" in out.output and "is available" in out.output
        sequence = ",".join(map(str, listed[number - 1]["sequence"]))
        checked = json.loads(cli("check", "-p", "try", "--sequence", sequence, "--json").output)
        assert checked["available"]  # check confirms what the suggestion claimed
        plan = cli("plan", "-p", "try", "--generations", "30", "--iterations", "1")
        assert "run 1 stored" in plan.output


@pytest.mark.parametrize("args, message", [
    (["--apply", "99"], "there is no suggestion 99"),
    (["--apply", "0"], "there is no suggestion 0"),
])
def test_a_suggestion_that_does_not_exist_changes_nothing(cli, projects, tp, args, message):
    before = edits(projects, tp)
    result = cli("suggest", "-p", tp, *args, ok=False)
    assert result.exit_code == 1 and result.output.startswith("error: ")
    assert message in result.output and "Traceback" not in result.output
    assert edits(projects, tp) == before


def test_apply_on_stale_matrices_is_refused(cli, projects, tp):
    cli("label", "-p", tp, "wedge", "--value")  # the matrices are stale now
    before = edits(projects, tp)
    result = cli("suggest", "-p", tp, "--apply", "1", ok=False)
    assert result.exit_code == 1 and "stale" in result.output
    assert "dspstudio analyze" in result.output
    assert edits(projects, tp) == before


def test_a_product_without_locked_parts_needs_nothing(cli, projects):
    from dspstudio.core.demo import build_demo
    from dspstudio.pipeline.product import import_assembly

    import_assembly(build_demo(), projects_dir=projects)
    cli("analyze", "-p", "demo", "--workers", "1")
    assert "needs no edit" in cli("suggest", "-p", "demo").output
    result = cli("suggest", "-p", "demo", "--apply", "1", ok=False)
    assert result.exit_code == 1 and "nothing to suggest" in result.output


def test_no_suggestion_makes_a_rigid_part_flexible(cli, tp):
    """A flexible part is a belt, a cable, a spring, an O-ring, a film: ToolPost's wedge, its
    block, its screws are rigid, so no suggestion bends them (a human takes one out instead)."""
    from dspstudio.core.suggest import could_bend

    listed = json.loads(cli("suggest", "-p", tp, "--json").output)
    assert listed
    names = {r["id"]: r["name"] for r in json.loads(cli("parts", "-p", tp, "--json").output)}
    bent = [names[a["part"]] for s in listed for a in s["actions"] if a["kind"] == "flexible"]
    assert "wedge" not in bent and all(could_bend(n) for n in bent), bent
    assert not could_bend("wedge") and not could_bend("Servo MG90S")
    assert not could_bend("Machined Plate") and not could_bend("Motor Shaft 5mm")
    assert could_bend("GT2 Belt") and could_bend("O-Ring 10x2") and could_bend("Part7")


@pytest.mark.slow
def test_a_suggestion_with_overrides_on_screws_is_applied_as_it_was_verified(cli, projects):
    # sb_sw_x_carriage_cw2 with default labels: suggestion 1 frees two screws from their
    # carriage along +x (facet overlaps) and gives Part40 to a human. The overrides must win
    # over the screws' thread rule after the re-analysis, as they did when it was verified
    from tests.conftest import ASSEMBLIES

    cli("import", ASSEMBLIES / "corpus" / "sb_sw_x_carriage_cw2.stp", "--name", "sb")
    cli("analyze", "-p", "sb")
    listed = json.loads(cli("suggest", "-p", "sb", "--json").output)
    assert any(a["kind"] == "free" for a in listed[0]["actions"])
    out = " ".join(cli("suggest", "-p", "sb", "--apply", "1").output.split())
    assert "applied suggestion 1" in out and "not available after all" not in out
    plan = json.loads(cli("plan", "-p", "sb", "--generations", "30", "--iterations", "1",
                          "--json").stdout)  # fmt: skip
    assert plan["available"], plan.get("explanation")


def test_a_time_limit_too_short_says_so_and_how_to_allow_more(cli, projects, tp):
    before = edits(projects, tp)
    out = cli("suggest", "-p", tp, "--time-limit", "0", ok=False)  # stops before the first try
    assert out.exit_code == 1 and "before the time limit" in out.output
    assert f"dspstudio suggest -p {tp} --time-limit SECONDS" in out.output
    assert edits(projects, tp) == before
    assert cli("suggest", "-p", tp, "--time-limit", "60").output.startswith("\n1. ")
    bad = cli("suggest", "-p", tp, "--time-limit", "-1", ok=False)
    assert bad.exit_code == 2 and "--time-limit" in bad.output


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["runout_unklicky", "sb_sw_x_carriage_cw2"])
def test_every_suggestion_of_a_corpus_product_applies_as_verified_and_plans(cli, stem):
    """Each corpus product that needs an edit with default labels: every suggestion listed,
    applied to a copy of the analysed product, leaves it available, and a plan finds it."""
    from tests.conftest import ASSEMBLIES

    source = next((ASSEMBLIES / "corpus").glob(f"{stem}.*"))
    name = stem.split("_")[0]
    cli("import", source, "--name", name)
    cli("analyze", "-p", name)
    listed = json.loads(cli("suggest", "-p", name, "--json").output)
    assert listed, f"{stem} needs no edit any more: drop it from this test"
    from dspstudio.core.suggest import could_bend

    names = {r["id"]: r["name"] for r in json.loads(cli("parts", "-p", name, "--json").output)}
    bent = [names[a["part"]] for s in listed for a in s["actions"] if a["kind"] == "flexible"]
    assert all(could_bend(n) for n in bent), bent  # never a rigid body made flexible
    for s in listed:
        copy = f"{name}-{s['number']}"
        cli("copy", name, copy)
        out = " ".join(cli("suggest", "-p", copy, "--apply", str(s["number"])).output.split())
        assert "is available" in out and "not available after all" not in out, out
        plan = json.loads(cli("plan", "-p", copy, "--generations", "30", "--iterations", "1",
                              "--json").stdout)  # fmt: skip
        assert plan["available"], (s["number"], plan["explanation"])
