"""The import report on real files: the corpus's known defects found with the right parts, no
false defects on AS1 and the demo, the report's ignores undoable and harmless to analyze + plan."""

from __future__ import annotations

import json

import pytest

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly, import_file
from dspstudio.pipeline.report import REASON, load_report, make_report
from dspstudio.store import Store
from tests.conftest import AS1, ASSEMBLIES, Cli

CORPUS = ASSEMBLIES / "corpus"
FILES = {
    "turtleneck": CORPUS / "turtleneck.step",
    "klicky": CORPUS / "klicky_probe_v1.step",
    "v0": CORPUS / "v0_adxl_mount_lis3dh.step",
    "runout": CORPUS / "runout_unklicky.step",
    "as1": AS1,
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Each file imported once (the import computes and stores the report)."""
    folder = tmp_path_factory.mktemp("report")
    warnings = {name: import_file(path, name=name, projects_dir=folder).warnings
                for name, path in FILES.items()}
    import_assembly(build_demo(), projects_dir=folder)  # the demo's report: `report --refresh`
    with Store.open("demo", folder) as store:
        make_report(store)
    return folder, warnings


def report_of(folder, name):
    with Store.open(name, folder[0]) as store:
        return load_report(store, compute=False)


def labels_of(folder, name) -> dict[str, dict]:
    with Store.open(name, folder[0]) as store:
        return {r["name"]: r for r in store.part_table()}


def kinds(report, kind):
    return [f for f in report.findings if f.kind == kind]


def by_report(row: dict) -> bool:
    """Whether the part is ignored, and the ignore came from the report."""
    source = row["label_source"]
    return (row["ignore"] and source.get("ignore") == "inferred"
            and source.get("reasons", {}).get("ignore", "").startswith(REASON))


def test_turtleneck_pin_twice_at_the_same_place(folder):
    report = report_of(folder, "turtleneck")
    dupes = kinds(report, "duplicate")
    assert sorted(f.parts for f in dupes) == [
        ["D2F_Pin_Angled^D2F-L_Left_Angled", "D2F_Pin_Angled^D2F-L_Left_Angled_3"],
        ["D2F_Pin_Angled^D2F-L_Right_Angled", "D2F_Pin_Angled^D2F-L_Right_Angled_3"],
    ]
    rows = labels_of(folder, "turtleneck")
    for side in ("Left", "Right"):  # the second copy ignored, the first kept
        assert by_report(rows[f"D2F_Pin_Angled^D2F-L_{side}_Angled_3"])
        assert not rows[f"D2F_Pin_Angled^D2F-L_{side}_Angled"]["ignore"]
    assert sum(r["ignore"] for r in rows.values()) == 2
    assert any("is a copy of" in w and "--no-ignore" in w for w in folder[1]["turtleneck"])


def test_klicky_unnamed_bodies_and_open_screw(folder):
    report = report_of(folder, "klicky")
    (unnamed,) = kinds(report, "unnamed")
    assert sorted(unnamed.parts) == ["COMPOUND", "SOLID", "SOLID_1", "SOLID_2", "SOLID_3"]
    assert unnamed.data["components"]["SOLID_1"] == "Probe v2"
    assert not unnamed.defect
    assert "M5x10 BHCS" in {p for f in kinds(report, "open_mesh") for p in f.parts}
    # the second dock mount, beside the assembled one and touching nothing of it
    (variant,) = kinds(report, "detached")
    assert "COMPOUND" in variant.parts and len(variant.parts) == 13
    assert variant.data["gap"] > 0.01


def test_v0_thread_forming_screws_in_the_mount(folder):
    """The ST2.2 screws overlap the mount by 12 % of their volume, but as a 0.2 mm shell around
    a 1.8 mm pilot hole: a thread-forming fit, listed as such, not a defect."""
    report = report_of(folder, "v0")
    (fits,) = kinds(report, "fit")
    mount = "MiniSB_adxl_mount_adafruit_LIS3DH (1)"
    screws = [f for f in fits.data["fits"] if f["parts"][1] == mount
              and f["parts"][0].startswith("DIN EN ISO 7049 - ST2.2")]
    assert len(screws) == 2
    for fit in screws:
        assert 0.10 < fit["fraction"] < 0.14
        assert fit["depth"] <= report.meta["settings"]["fit_depth"]
    assert not kinds(report, "interference")


def test_runout_variants_ignored_and_empty_components(folder):
    report = report_of(folder, "runout")
    assert sorted(p for f in kinds(report, "no_geometry") for p in f.parts) == [
        "Component51", "Component53"]
    rows = labels_of(folder, "runout")
    variants = {"Base_Collet", "Base_PC4-M6", "Top_1515", "Top_2020 (1)", "Top_1515_NoNut"}
    for name in variants:
        assert by_report(rows[name]), name
    for name in ("Base", "Top", "Pin", "Magnet (1)", "Magnet (2)"):
        assert not rows[name]["ignore"], name
    # the roller floats 0.2 mm off the base: reported, kept
    (roller,) = [f for f in kinds(report, "isolated") if f.parts == ["Roller (1)"]]
    assert not roller.actions and not rows["Roller (1)"]["ignore"]


@pytest.mark.parametrize("name", ["as1", "demo"])
def test_no_false_defects(folder, name):
    report = report_of(folder, name)
    assert report.defects == [], [f.detail for f in report.defects]
    assert not any(by_report(r) for r in labels_of(folder, name).values())


def test_undo_wins_over_refresh_and_cli(folder):
    cli = Cli(folder[0])
    out = cli("report", "-p", "runout")
    assert "undo with `dspstudio label -p runout Base_Collet --no-ignore`" in out.output
    cli("label", "-p", "runout", "Base_Collet", "--no-ignore")
    data = json.loads(cli("report", "-p", "runout", "--refresh", "--json").output)
    (finding,) = [f for f in data["findings"] if f["parts"] == ["Base_Collet"]
                  and f["kind"] == "isolated"]
    assert finding["done"] == ["not ignored: the operator's label wins for 'Base_Collet'"]
    rows = labels_of(folder, "runout")
    assert not rows["Base_Collet"]["ignore"]
    assert rows["Base_Collet"]["label_source"]["ignore"] == "operator"
    assert by_report(rows["Base_PC4-M6"])
    bad = cli("report", "-p", "nosuch", ok=False)
    assert bad.exit_code == 1 and len(bad.output.strip().splitlines()) == 1


def test_report_is_read_not_recomputed(folder):
    with Store.open("as1", folder[0]) as store:
        first = store.load_result("report")
        load_report(store)
        assert store.load_result("report").created == first.created
        make_report(store)
        assert store.load_result("report").created > first.created


@pytest.mark.parametrize("name", ["as1", "demo"])
def test_analyze_and_plan_after_the_report(folder, name):
    cli = Cli(folder[0])
    cli("analyze", "-p", name, "--workers", "1")
    out = cli("plan", "-p", name, "--generations", "10", "--iterations", "1", "--workers", "1")
    assert "no available" not in out.output
