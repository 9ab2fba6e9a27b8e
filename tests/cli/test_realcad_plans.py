"""Real CAD planned as a new user meets it (default labels), judged as a mechanic would."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import ASSEMBLIES

TURTLENECK = ASSEMBLIES / "corpus" / "turtleneck.step"
PLAN = ("--generations", "30", "--iterations", "1", "--population", "40", "--seed", "0")


@pytest.fixture
def turtleneck(cli):
    cli("import", TURTLENECK)
    return "turtleneck"


def _plan(cli, name: str) -> dict:
    return json.loads(cli("plan", "-p", name, *PLAN, "--json", ok=False).stdout)


@pytest.mark.slow
def test_turtleneck_comes_apart_in_a_mechanics_order_with_default_labels(cli, turtleneck):
    parts = {r["name"]: r for r in json.loads(cli("parts", "-p", turtleneck, "--json").stdout)}
    # the frame under the lid is the base: the lid is a cover and comes off
    assert parts["Frame"]["base"] and not parts["lid"]["base"]
    assert "cover" in parts["Frame"]["label_source"]["reasons"]["base"]
    out = cli("analyze", "-p", turtleneck).output
    # each collet's release sleeve cannot leave its body: they come out as one piece
    assert "'Plunger (1)' is captive in 'Collet Body (1)'" in " ".join(out.split())
    plan = _plan(cli, turtleneck)
    assert plan["available"], plan["explanation"]
    order = {name: t for t, name in enumerate(plan["names"])}
    lid_screws = [n for n in order if n.startswith("M3x8 SHCS")]
    assert len(lid_screws) == 4 and all(order[s] < order["lid"] for s in lid_screws)
    # each switch comes off after the two thread-forming screws through it
    for switch, screws in (("D2F_Bottom^D2F-L_Left_Angled", ("_3", "_2")),
                           ("D2F_Bottom^D2F-L_Right_Angled", ("_1", ""))):
        for tail in screws:
            assert order[f"M2x10 STS v1{tail}"] < order[switch]
    assert plan["names"][-1] == "Frame"


@pytest.mark.slow
def test_an_undone_captive_label_stays_undone(cli, turtleneck):
    cli("analyze", "-p", turtleneck)
    cli("label", "-p", turtleneck, "Plunger (1)", "--no-permanent")
    cli("analyze", "-p", turtleneck)
    parts = {r["name"]: r for r in json.loads(cli("parts", "-p", turtleneck, "--json").stdout)}
    assert not parts["Plunger (1)"]["permanent"]  # the operator's edit wins
    assert parts["Plunger (1) (1)"]["permanent"]
    plan = _plan(cli, turtleneck)
    assert not plan["available"]
    assert "Plunger (1)" in " ".join(plan["explanation"])


@pytest.mark.slow
def test_pushdevice_carriage_slides_off_its_beam_as_one_piece(cli):
    cli("import", ASSEMBLIES / "corpus" / "pushdevice.step")
    parts = {r["name"]: r for r in json.loads(cli("parts", "-p", "pushdevice", "--json").stdout)}
    # the eccentric spacers of two wheel stacks are hexagonal with a bore, but not nuts
    assert parts["Document_61"]["task"] == parts["Document_22"]["task"] == "graspable"
    out = " ".join(cli("analyze", "-p", "pushdevice").output.split())
    assert "are trapped with 'Document_51'" in out and "leave together along +y or -y" in out
    parts = {r["name"]: r for r in json.loads(cli("parts", "-p", "pushdevice", "--json").stdout)}
    wheels = ["Document_28", "Document_25", "Document_5", "Document"]
    assert all(parts[w]["permanent"] for w in wheels)  # they ride out with the carriage plate
    assert not parts["Document_11"]["permanent"]  # the lead screw is not part of it
    plan = _plan(cli, "pushdevice")
    assert plan["available"], plan["explanation"]
    order = {name: t for t, name in enumerate(plan["names"])}
    carriage = order["Document_51"]
    # it slides out along the beam once the lead screw and an end plate are out of its way
    assert plan["steps"][carriage]["direction"] in ("+y", "-y")
    assert order["Document_11"] < carriage
    assert min(order["Document_43"], order["Document_57"]) < carriage
    assert plan["names"][-1] == "Document_19"


@pytest.mark.slow
def test_a_reimport_keeps_the_captive_marks_of_unchanged_parts(cli, turtleneck):
    cli("analyze", "-p", turtleneck)
    cli("import", TURTLENECK, "--force")  # the same file again: every part unchanged
    parts = {r["name"]: r for r in json.loads(cli("parts", "-p", turtleneck, "--json").stdout)}
    assert parts["Plunger (1)"]["permanent"]
    assert parts["Plunger (1)"]["label_source"]["host"] == "Collet Body (1)"
    out = " ".join(cli("analyze", "-p", turtleneck).output.split())
    assert "is captive in" not in out  # nothing new to set: the bodies are the last ones
    assert _plan(cli, turtleneck)["available"]


@pytest.mark.slow
def test_captive_rounds_give_the_matrices_of_one_pass_over_the_merged_bodies(cli, projects,
                                                                             turtleneck):
    """The rounds that find the captive parts (the contacts of the bodies they join left to
    the next round, every other pair reused) end with the matrices that one full pass over
    the merged bodies gives."""
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.store import Store

    out = " ".join(cli("analyze", "-p", turtleneck).output.split())
    assert out.count("is captive in") == 4
    with Store.open(turtleneck, projects) as store:
        rounds = store.load_result("relations").arrays
        summary = analyze(store, full=True)  # the captive parts are set: one pass
        assert not summary.captive and summary.reuse is None
        once = store.load_result("relations").arrays
    assert set(rounds) == set(once)
    for k in rounds:
        assert np.array_equal(rounds[k], once[k]), k


@pytest.mark.slow
def test_inferred_permanent_labels_follow_their_cause_and_never_overrule_an_edit(cli,
                                                                                 turtleneck):
    def parts():
        return {r["name"]: r for r in json.loads(cli("parts", "-p", turtleneck, "--json").stdout)}

    cli("analyze", "-p", turtleneck)
    assert parts()["Collet Body (1)"]["permanent"]  # captive in its slide, as found
    # a screw made manual would be captive in its switch: said, not done, the edit stands
    cli("label", "-p", turtleneck, "M2x10 STS v1", "--task", "manual")
    out = " ".join(cli("analyze", "-p", turtleneck).output.split())
    assert "'M2x10 STS v1' would be captive in" in out and "--permanent`" in out
    assert not parts()["M2x10 STS v1"]["permanent"]
    # made a screw again: it is a screw of the plan, not a part set in its switch
    cli("label", "-p", turtleneck, "M2x10 STS v1", "--task", "screw")
    out = " ".join(cli("analyze", "-p", turtleneck).output.split())
    assert "M2x10 STS v1" not in out
    row = parts()["M2x10 STS v1"]
    assert row["task"] == "screw" and not row["permanent"]
    plan = _plan(cli, turtleneck)
    assert "M2x10 STS v1" in plan["names"]
    # a part the analysis had set in its host, then edited by the operator: the mark goes
    cli("label", "-p", turtleneck, "Collet Body (1)", "--task", "manual")
    out = " ".join(cli("analyze", "-p", turtleneck).output.split())
    assert "'Collet Body (1)' is no longer captive or trapped" in out
    assert "'Collet Body (1)' would be captive in 'Slide'" in out
    row = parts()["Collet Body (1)"]
    assert row["task"] == "manual" and not row["permanent"]
