"""Selective plans through the CLI: plan --target, show, check --partial, export, refusals."""

from __future__ import annotations

import json

import numpy as np

from tests.cli.test_planning import ids_of, make_product
from tests.core.test_sequence import hand_made_matrices


def test_selective_plan_show_check_export(cli, projects, tmp_path):
    store = make_product(projects)
    ids = ids_of(store)
    r = cli("plan", "-p", "five", "--selective", "--json")  # the value part: bracket
    plan = json.loads(r.stdout)
    assert plan["partial"] and plan["available"] and plan["targets"] == [ids["bracket"]]
    assert plan["sequence"][-1] == ids["bracket"] and ids["base"] in plan["left"]
    assert set(plan["sequence"]).isdisjoint(plan["left"])
    shown = json.loads(cli("show", "-p", "five", "--json").stdout)
    assert shown["left"] == plan["left"] and shown["exact_search"]
    assert "parts left assembled" in cli("show", "-p", "five").stdout
    seq = ",".join(map(str, plan["sequence"]))
    checked = json.loads(cli("check", "-p", "five", "--partial", "--sequence", seq, "--target",
                             "bracket", "--json").stdout)
    assert checked["available"] and checked["objectives"] == plan["objectives"]
    r = cli("check", "-p", "five", "--partial", "--sequence", str(ids["bracket"]), ok=False)
    assert r.exit_code == 1 and "blocked" in r.output
    cli("export", "-p", "five", "--json", tmp_path / "p.json", "--guide", tmp_path / "g.md")
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["partial"] and doc["left"] == plan["left"]
    guide = (tmp_path / "g.md").read_text()
    assert "Selective plan" in guide and "The product is now apart" not in guide
    runs = cli("runs", "-p", "five").stdout
    assert "selective" in runs


def test_targets_by_glob_and_refusals(cli, projects):
    make_product(projects)
    plan = json.loads(cli("plan", "-p", "five", "--target", "cov*", "--json").stdout)
    assert plan["target_names"] == ["cover"]
    r = cli("plan", "-p", "five", "--target", "base", ok=False)
    assert r.exit_code != 0 and "root" in r.output
    r = cli("plan", "-p", "five", "--target", "nothing*", ok=False)
    assert r.exit_code != 0 and "unknown part" in r.output


def test_unfreeable_target_is_explained_with_suggestions(cli, projects):
    store = make_product(projects, relations=False)
    IF, CS, CT = hand_made_matrices()
    IF[:, 2, 3] = False  # cover and bolt lock each other (and the bracket under them)
    IF[[1, 0, 3, 2, 5, 4], 3, 2] = False
    ids = np.array([r["id"] for r in store.part_table()])
    store.save_result("relations", {"parts": ids, "if": IF, "cf": np.ones((12, 5, 5), bool),
                                    "cs": CS, "ct": CT}, {}, store.assembly_hash())
    r = cli("plan", "-p", "five", "--target", "bracket", ok=False)
    assert r.exit_code == 1
    assert "no partial sequence frees bracket" in r.output
    assert "dspstudio suggest -p five --apply 1" in r.output
    run = store.load_run(kind="plan")
    assert run.summary["partial"] and not run.summary["available"]
