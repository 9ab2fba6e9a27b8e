"""The product CLI as a user runs it: import, parts, label, products, and every bad input."""

import json

import pytest

from dspstudio.store import SCHEMA_VERSION, Store
from tests.conftest import AS1, TOOLPOST, file_digest


def parts_json(cli, product="as1"):
    return json.loads(cli("parts", "-p", product, "--json").stdout)


def by_name(rows):
    return {r["name"]: r for r in rows}


def test_import_both_shared_files(cli, projects):
    out = cli("import", AS1, "--name", "as1").stdout
    assert "18 parts" in out
    cli("import", TOOLPOST)
    assert (projects / "as1.dsp").exists() and (projects / "ToolPost.dsp").exists()
    rows = parts_json(cli)
    assert len(rows) == 18
    assert set(rows[0]) >= {"id", "name", "task", "value", "base", "ignore", "flexible",
                            "label_source", "volume", "com", "bbox"}
    assert all(r["volume"] > 0 for r in rows)
    tasks = {r["name"]: r["task"] for r in rows}
    assert sorted(n for n, t in tasks.items() if t == "bolt") == sorted(
        n for n in tasks if n.startswith("bolt"))
    assert sum(t == "bolt" for t in tasks.values()) == 6
    assert sum(t == "nut" for t in tasks.values()) == 8
    assert tasks["plate"] == "plate"
    assert len(parts_json(cli, "ToolPost")) == 8
    listing = json.loads(cli("products", "--json").stdout)
    assert {p["name"]: p["parts"] for p in listing} == {"as1": 18, "ToolPost": 8}


def test_projects_option_moves_the_store(cli, tmp_path):
    other = tmp_path / "elsewhere"
    cli("import", AS1, "--name", "as1", "--projects", other)
    assert (other / "as1.dsp").exists()
    assert len(json.loads(cli("parts", "-p", "as1", "--projects", other, "--json").stdout)) == 18


def test_label_edits_by_glob_and_survive_forced_reimport(cli):
    cli("import", AS1, "--name", "as1")
    out = cli("label", "-p", "as1", "bolt*", "--task", "screw", "--value").stdout
    assert out.count("task screw") == 6
    cli("label", "-p", "as1", "plate", "--base")
    cli("label", "-p", "as1", "rod", "--ignore", "--flexible")
    rows = by_name(parts_json(cli))
    assert rows["bolt_3"]["task"] == "screw" and rows["bolt_3"]["value"]
    assert rows["bolt_3"]["label_source"]["task"] == "operator"
    refused = cli("import", AS1, "--name", "as1", ok=False)
    assert refused.exit_code != 0 and "--force" in refused.output
    out = cli("import", AS1, "--name", "as1", "--force").stdout
    assert "kept" in out
    rows = by_name(parts_json(cli))
    assert all(rows[n]["task"] == "screw" and rows[n]["value"] for n in rows if "bolt" in n)
    assert rows["plate"]["base"] and rows["rod"]["ignore"] and rows["rod"]["flexible"]
    assert rows["nut"]["task"] == "nut" and rows["nut"]["label_source"]["task"] == "inferred"


def test_label_by_id(cli):
    cli("import", AS1, "--name", "as1")
    rod = by_name(parts_json(cli))["rod"]["id"]
    cli("label", "-p", "as1", str(rod), "--task", "manual")
    assert by_name(parts_json(cli))["rod"]["task"] == "manual"
    cli("label", "-p", "as1", str(rod), "--no-value")


def assert_clean_failure(result, *words):
    assert result.exit_code != 0
    assert "Traceback" not in result.output
    lines = [line for line in result.output.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in result.output, result.output


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda d: d / "missing.stp", ["file not found"]),
        (lambda d: (d / "notes.txt").write_text("x") and d / "notes.txt", ["not a CAD file"]),
        (lambda d: (d / "fake.stp").write_text("hello") and d / "fake.stp", ["not a STEP file"]),
        (lambda d: (d / "cut.stp").write_bytes(AS1.read_bytes()[:150_000]) and d / "cut.stp",
         ["truncated"]),
        (lambda d: (d / "empty.stp").write_text(
            "ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n"
        ) and d / "empty.stp", ["no solids"]),
    ],
    ids=["missing", "not-cad", "not-step", "truncated", "no-solids"],
)
def test_bad_files_fail_cleanly_and_store_unchanged(cli, projects, tmp_path, make, words):
    cli("import", AS1, "--name", "as1")
    digest = file_digest(projects / "as1.dsp")
    bad = make(tmp_path)
    assert_clean_failure(cli("import", bad, "--name", "as1", "--force", ok=False), *words)
    assert file_digest(projects / "as1.dsp") == digest
    assert_clean_failure(cli("import", bad, ok=False), *words)
    assert sorted(p.name for p in projects.iterdir()) == ["as1.dsp"]


@pytest.mark.parametrize(
    "args, words",
    [
        (["parts", "-p", "nope"], ["unknown product", "nope"]),
        (["label", "-p", "as1", "gear*", "--task", "nut"], ["unknown part", "gear*"]),
        (["label", "-p", "as1", "rod", "--task", "hammer"], ["unknown task label", "hammer"]),
        (["label", "-p", "as1", "rod", "--base"], ["already the base part", "plate"]),
        (["label", "-p", "as1", "bolt*", "--base"], ["only one part can be base"]),
        (["label", "-p", "as1", "rod"], ["no label change"]),
    ],
    ids=["unknown-product", "unknown-part", "unknown-task", "second-base", "many-bases",
         "no-change"],
)
def test_bad_label_input_fails_cleanly_and_store_unchanged(cli, projects, args, words):
    cli("import", AS1, "--name", "as1")
    cli("label", "-p", "as1", "plate", "--base")
    before = parts_json(cli)
    digest = file_digest(projects / "as1.dsp")
    assert_clean_failure(cli(*args, ok=False), *words)
    assert parts_json(cli) == before
    assert file_digest(projects / "as1.dsp") == digest


def test_a_file_that_is_not_a_store(cli, projects):
    (projects / "junk.dsp").write_text("not a database")
    assert_clean_failure(cli("parts", "-p", "junk", ok=False), "not a dspstudio store")
    import sqlite3

    con = sqlite3.connect(projects / "other.dsp")
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    digest = file_digest(projects / "other.dsp")
    assert_clean_failure(cli("parts", "-p", "other", ok=False), "not a dspstudio store")
    assert file_digest(projects / "other.dsp") == digest
    listing = cli("products").stdout
    assert "not a dspstudio store" in listing


def test_store_file_is_sqlite_with_schema_version(cli, projects):
    cli("import", AS1, "--name", "as1")
    with Store.open("as1", projects) as store:
        assert store.info()["parts"] == 18
        version = store.engine.connect().exec_driver_sql(
            "SELECT version FROM schema_version").scalar()
        assert version == SCHEMA_VERSION
