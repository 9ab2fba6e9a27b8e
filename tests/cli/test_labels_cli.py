"""Label inference through the CLI: pattern files at import, reasons in `parts`, --permanent."""

import json

from tests.conftest import AS1, file_digest


def rows_by_name(cli, product="as1"):
    return {r["name"]: r for r in json.loads(cli("parts", "-p", product, "--json").stdout)}


def test_parts_show_the_reason_and_label_sets_permanent(cli):
    cli("import", AS1, "--name", "as1")
    rows = rows_by_name(cli)
    assert rows["bolt_1"]["label_source"]["task"] == "inferred"
    assert "hardware.toml" in rows["bolt_1"]["label_source"]["reasons"]["task"]
    assert rows["nut"]["permanent"] is False
    table = cli("parts", "-p", "as1").stdout
    assert "why" in table
    out = cli("label", "-p", "as1", "nut_1", "--permanent").stdout
    assert "permanent" in out
    rows = rows_by_name(cli)
    assert rows["nut_1"]["permanent"] and rows["nut_1"]["label_source"]["permanent"] == "operator"
    cli("label", "-p", "as1", "nut_1", "--no-permanent")
    assert not rows_by_name(cli)["nut_1"]["permanent"]


def test_import_reads_the_users_pattern_file_first(cli, tmp_path):
    mine = tmp_path / "mine.toml"
    mine.write_text("[[pattern]]\nname = 'our rods'\nregex = '^rod$'\ntask = 'manual'\n"
                    "flags = ['flexible']\n")
    cli("import", AS1, "--name", "as1", "--patterns", mine)
    rod = rows_by_name(cli)["rod"]
    assert rod["task"] == "manual" and rod["flexible"]
    assert rod["label_source"]["reasons"]["task"] == "pattern our rods (mine.toml)"


def test_a_bad_pattern_file_is_a_one_line_error_and_changes_nothing(cli, projects, tmp_path):
    cli("import", AS1, "--name", "as1")
    store = projects / "as1.dsp"
    before = file_digest(store)
    bad = tmp_path / "bad.toml"
    bad.write_text("[[pattern]]\nregex = 'x\ntask = 'screw'\n")
    result = cli("import", AS1, "--name", "as1", "--force", "--patterns", bad, ok=False)
    assert result.exit_code != 0
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "bad.toml" in lines[0] and "line 2" in lines[0], result.output
    assert file_digest(store) == before


def test_an_operator_edit_drops_the_reason_of_the_label_it_replaces(cli, projects):
    from tests.conftest import AS1

    cli("import", AS1, "--name", "as1")
    rows = {r["name"]: r for r in json.loads(cli("parts", "-p", "as1", "--json").stdout)}
    assert "task" in rows["bolt_1"]["label_source"]["reasons"]  # a pattern gave "bolt"
    cli("label", "-p", "as1", "bolt_1", "--task", "manual")
    rows = {r["name"]: r for r in json.loads(cli("parts", "-p", "as1", "--json").stdout)}
    src = rows["bolt_1"]["label_source"]
    assert src["task"] == "operator" and "task" not in src.get("reasons", {})
    assert "hardware.toml" not in cli("parts", "-p", "as1").stdout.split("bolt_1")[1].split("\n")[0]
