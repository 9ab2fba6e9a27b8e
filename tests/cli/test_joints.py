"""Threaded joints on AS1, as a user meets them: `joints`, its edits, `check` and `plan`."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from dspstudio.core.joints import Joint, apply_joints
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.search import run_search
from dspstudio.core.sequence import evaluate
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.store import Store
from tests.conftest import AS1


@pytest.fixture(scope="module")
def as1_store(tmp_path_factory):
    from typer.testing import CliRunner

    from dspstudio.cli import app

    projects = tmp_path_factory.mktemp("projects")
    run = CliRunner()
    env = {"DSP_PROJECTS": str(projects)}
    for args in (["import", AS1, "--name", "as1"], ["analyze", "-p", "as1", "--workers", "1"]):
        res = run.invoke(app, [str(a) for a in args], env=env)
        assert res.exit_code == 0, res.output
    return projects


@pytest.fixture
def cli(as1_store, monkeypatch):
    from tests.conftest import Cli

    monkeypatch.setenv("DSP_PROJECTS", str(as1_store))
    return Cli(as1_store)


def _ids(cli) -> dict[str, int]:
    return {p["name"]: p["id"] for p in json.loads(cli("parts", "-p", "as1", "--json").stdout)}


def test_as1_has_one_joint_per_nut(cli):
    data = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    nuts = sorted(j["other_name"] for j in data)
    assert nuts == sorted(["nut", "nut_1", *(f"nut_{k}" for k in range(2, 8))])
    assert all(j["kind"] == "nut" and j["source"] == "detected" for j in data)
    on_rod = sorted(j["other_name"] for j in data if j["fastener_name"] == "rod")
    assert on_rod == ["nut", "nut_1"]
    on_bolts = [j for j in data if j["fastener_name"].startswith("bolt")]
    assert len({j["fastener_name"] for j in on_bolts}) == 6
    # bolts point their heads up (+z) and their nuts come off downwards; the rod's nuts outwards
    assert all(j["head"] == "+z" and j["direction"] == "-z" for j in on_bolts)
    assert sorted(j["direction"] for j in data if j["fastener_name"] == "rod") == ["+x", "-x"]
    assert "8 joints" in cli("joints", "-p", "as1").stdout


def _bolt_first(ids: dict[str, int], bolt: str, nut: str) -> list[int]:
    """A sequence that takes `bolt` out before `nut`, everything else in a workable order."""
    order = ["nut", "nut_1", "rod", bolt]
    order += [f"nut_{k}" for k in range(2, 8) if f"nut_{k}" != nut] + [nut]
    order += [f"bolt{s}" for s in ("", "_1", "_2", "_3", "_4", "_5") if f"bolt{s}" != bolt]
    order += ["l-bracket_1", "l-bracket", "plate"]
    return [ids[n] for n in order]


def test_check_says_which_nut_holds_a_bolt(cli):
    ids = _ids(cli)
    joints = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    nut = next(j["other_name"] for j in joints if j["fastener_name"] == "bolt_2")
    seq = ",".join(map(str, _bolt_first(ids, "bolt_2", nut)))
    res = cli("check", "-p", "as1", "--sequence", seq, "--json", ok=False)
    data = json.loads(res.stdout)
    assert not data["available"]
    reasons = [r for st in data["steps"] for r in st["reasons"]]
    assert f"bolt_2 is held by {nut} (threaded joint): take {nut} off first" in reasons


def test_every_plan_takes_each_nut_before_its_bolt(as1_store):
    with Store.open("as1", as1_store) as store:
        inp = load_plan_input(store).inp
    pairs = [(j.fastener, j.other) for j in inp.joints if j.kind == "nut"]
    assert len(pairs) == 8
    found = 0
    for seed in range(10):
        s = replace(PlanSettings(), generations=15, iterations=1, population=24, seed=seed)
        res = run_search(inp, s)
        X = np.vstack([res.best[None, :], res.final_X.reshape(-1, inp.n)])
        ev = evaluate(inp, X, s)
        found += bool(ev.available[0])
        for row in X[ev.available]:
            pos = {int(p): t for t, p in enumerate(row)}
            assert all(pos[n] < pos[b] for b, n in pairs), (seed, row)
    assert found >= 8  # small runs: most seeds find an available plan


def test_edits_captive_remove_add_survive_analyze(cli):
    ids = _ids(cli)
    joints = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    nut = next(j["other_name"] for j in joints if j["fastener_name"] == "bolt_2")
    seq = ",".join(map(str, _bolt_first(ids, "bolt_2", nut)))
    # a captive nut (held in a pocket) lets its bolt turn out first
    cli("joints", "-p", "as1", "--captive", nut)
    data = json.loads(cli("check", "-p", "as1", "--sequence", seq, "--json", ok=False).stdout)
    reasons = [r for st in data["steps"] for r in st["reasons"]]
    assert not any("bolt_2 is held" in r for r in reasons)
    # removing a joint and adding it back, by name or id; the edits survive a new analysis
    cli("joints", "-p", "as1", "--remove", "bolt", "nut_2")
    cli("analyze", "-p", "as1", "--workers", "1")
    after = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    assert len(after) == 7 and not any(j["other_name"] == "nut_2" for j in after)
    assert any(j["other_name"] == nut and j["captive"] for j in after)
    cli("joints", "-p", "as1", "--add", str(ids["bolt"]), "nut_2", "--json")
    back = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    added = [j for j in back if j["other_name"] == "nut_2"]
    assert len(added) == 1 and added[0]["source"] == "operator"
    assert added[0]["direction"] == "-z" and added[0]["head"] == "+z"
    # errors a user can make: one line, what to do
    res = cli("joints", "-p", "as1", "--captive", "plate", ok=False)
    assert res.exit_code != 0 and "nut of no joint" in res.output
    cli("joints", "-p", "as1", "--not-captive", nut)


def test_apply_joints_semantics():
    # parts: 0 bolt (head +z), 1 nut below, 2 plate; a washer joint 3 under the nut
    if_ = np.ones((6, 4, 4), dtype=bool)
    manual = np.zeros(4, dtype=bool)
    nut = Joint("nut", 0, 1, 2, +1, -1)
    washer = Joint("washer", 0, 3, 2, +1, -1, under=1)
    out = apply_joints(if_, [nut, washer], manual)
    assert not out[:, 1, 0].any()  # the bolt waits for its nut
    assert out[:, 0, 1].tolist() == [False] * 5 + [True]  # the nut leaves -z only
    assert not out[:, 1, 3].any()  # the washer waits for the nut on it
    assert out[:, 0, 3].tolist() == [False] * 5 + [True]
    assert out[:, 2, 0].all()  # nothing said about the plate
    captive = apply_joints(if_, [replace(nut, captive=True)], manual)
    assert captive[:, 1, 0].tolist() == [False, False, False, False, True, False]
    manual[0] = True
    assert apply_joints(if_, [nut], manual)[4, 1, 0]  # a manual step: the human holds the nut


def test_a_part_screwed_into_waits_for_its_screw():
    # parts: 0 screw (head -z), 1 lid it is screwed into from below, 2 frame it passes through
    if_ = np.ones((6, 3, 3), dtype=bool)
    hole = Joint("hole", 0, 1, 2, -1, -1)
    out = apply_joints(if_, [hole], np.zeros(3, dtype=bool))
    assert out[:, 1, 0].tolist() == [False] * 5 + [True]  # the screw turns out head first
    assert not out[:, 0, 1].any()  # the lid lifts off only once its screw is out
    assert out[:, 2, 1].all() and out[:, 2, 0].all()  # nothing said about the frame


def test_a_joint_edit_makes_earlier_plans_stale(cli, as1_store):
    cli("plan", "-p", "as1", "--generations", "5", "--iterations", "1", "--population", "20",
        ok=False)
    with Store.open("as1", as1_store) as store:
        run = store.load_run(kind="plan")
        assert not store.is_stale(run)
    joints = json.loads(cli("joints", "-p", "as1", "--json").stdout)
    cli("joints", "-p", "as1", "--captive", joints[0]["other_name"])
    with Store.open("as1", as1_store) as store:
        assert store.is_stale(store.load_run(run.id))  # the plan did not know the edit
    cli("joints", "-p", "as1", "--not-captive", joints[0]["other_name"])
