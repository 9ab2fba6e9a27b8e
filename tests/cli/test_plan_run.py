"""The typed plan run (pipeline/results.py PlanRun): its keys in one place."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from dspstudio.pipeline.results import PlanRun, plan_runs
from dspstudio.store import Store

ROOT = Path(__file__).resolve().parents[2]


def test_a_plan_run_with_a_key_the_class_does_not_know_is_refused(projects):
    from dspstudio.core.assembly import Assembly
    from dspstudio.pipeline.product import import_assembly
    from tests.core.test_robot import capped_product

    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)
    with Store.open("capped", projects) as store:
        with pytest.raises(ValueError, match="unknown plan run keys \\['colour'\\]"):
            PlanRun.save(store, {}, {"available": True, "colour": "red"}, {}, "h")
        assert plan_runs(store) == []  # nothing stored
        run_id = PlanRun.save(store, {"exact": False}, {"available": False, "proven": True},
                              {"parts": np.arange(3)}, "h")
        run = PlanRun.load(store, run_id)
    # a run without a plan reads as one, with every field's default
    assert (run.id, run.available, run.proven, run.has_plan) == (run_id, False, True, False)
    assert (run.sequence, run.objectives, run.steps, run.seconds) == ([], {}, [], None)
    assert run.extra() == {} and not run.exact and run.search_front == {}


def test_no_reader_indexes_a_plan_summary_by_string():
    # the summary dict is read in PlanRun alone (and rewritten by `choose`, its one writer
    # that keeps the rest of it)
    hits = []
    for path in (ROOT / "dspstudio").rglob("*.py"):
        if path.name == "results.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            if re.search(r"\.summary(\[|\.get\()", line):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert hits == []


def test_the_pipeline_advises_commands_as_data():
    # a message that tells the user what to run builds it with advice.say(Action(...)), so
    # the TUI says it as keys: no string literal of the pipeline, the core or the store
    # spells a command line (docstrings and comments may)
    import ast

    hits = []
    files = [*(ROOT / "dspstudio" / "pipeline").rglob("*.py"),
             *(ROOT / "dspstudio" / "core").rglob("*.py"), ROOT / "dspstudio" / "store.py"]
    for path in files:
        tree = ast.parse(path.read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
                and n.body and isinstance(n.body[0], ast.Expr)
                and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and "`dspstudio " in node.value and id(node) not in docs):
                hits.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value[:60]}")
    assert hits == []
