"""`dspstudio export` as a user runs it: JSON, the guide as HTML and Markdown, and every error."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dspstudio.core.demo import build_demo
from dspstudio.core.export.guide import GuideSettings
from dspstudio.core.export.render import RenderSettings
from dspstudio.pipeline import planning
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.export import export_plan, run_export_for_demo
from dspstudio.pipeline.product import import_assembly
from dspstudio.progress import Cancelled
from dspstudio.store import Store
from tests.core.test_guide import QUICK_PLAN, Sections, plan_demo


def replan(projects: Path) -> int:
    """The real analysis and a short search on the stored demo (after label changes); run id."""
    with Store.open("demo", projects) as store:
        analyze(store, workers=1)
        outcome = planning.plan(store, QUICK_PLAN)
    assert outcome.available, outcome.explanation
    return outcome.run_id


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> tuple[Path, int]:
    """One analysed and planned demo store for the module; tests get copies of it."""
    folder = tmp_path_factory.mktemp("template")
    return folder / "demo.dsp", plan_demo(folder)


@pytest.fixture
def demo(projects) -> Path:
    """The demo imported, not analysed, not planned."""
    import_assembly(build_demo(), projects_dir=projects)
    return projects


@pytest.fixture
def planned(projects, template) -> int:
    """A copy of the planned demo store in `projects`; the plan's run id."""
    shutil.copy(template[0], projects / "demo.dsp")
    return template[1]


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_export_writes_json_and_a_self_contained_html_guide(cli, demo, tmp_path):
    # the real stages: matrices, then a short search; its best plan is what gets exported
    cli("analyze", "-p", "demo", "--workers", "1")
    cli("plan", "-p", "demo", "--generations", "10", "--iterations", "1", "--population", "40")
    (planned,) = [r["run"] for r in json.loads(cli("runs", "-p", "demo", "--json").stdout)]
    out = cli("export", "-p", "demo", "--json", tmp_path / "plan.json",
              "--guide", tmp_path / "guide.html").stdout  # fmt: skip
    assert f"plan run {planned} of demo: 25 steps" in out
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["product"] == "demo" and doc["run"] == planned
    assert len(doc["sequence"]) == len(doc["steps"]) == 25
    assert len(doc["parts"]) == 30 and sum(p["ignore"] for p in doc["parts"]) == 5
    shown = json.loads(cli("show", "-p", "demo", "--json").stdout)
    assert {k: doc[k] for k in shown} == shown  # the plan part is exactly `show --json`
    parser = Sections()
    parser.feed((tmp_path / "guide.html").read_text())
    assert len(parser.sections) == 25
    assert all(len(s["images"]) == 1 and s["images"][0].startswith("data:image/png;base64,")
               for s in parser.sections)  # fmt: skip
    assert leftovers(tmp_path) == []


def test_markdown_guide_writes_its_pictures_beside_it(cli, projects, planned, tmp_path):
    guide = tmp_path / "guide.md"
    cli("export", "-p", "demo", "--run", planned, "--guide", guide)
    text = guide.read_text()
    images = sorted((tmp_path / "guide_images").iterdir())
    assert [p.name for p in images] == [f"step-{k:02d}.png" for k in range(1, 26)]
    for p in images:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"](guide_images/{p.name})" in text
    assert leftovers(tmp_path) == []
    # exporting again replaces the folder as a whole (no stale pictures survive)
    (tmp_path / "guide_images" / "step-99.png").write_bytes(b"old")
    small = GuideSettings(render=RenderSettings(width=160, height=110, supersample=1, probe=0))
    with Store.open("demo", projects) as store:
        export_plan(store, guide_path=guide, settings=small)
    assert not (tmp_path / "guide_images" / "step-99.png").exists()
    assert len(list((tmp_path / "guide_images").iterdir())) == 25


def test_export_errors_are_one_clear_line(cli, demo, tmp_path):
    r = cli("export", "-p", "demo", ok=False)
    assert r.exit_code == 1 and "nothing to export" in r.output and "--guide" in r.output
    r = cli("export", "-p", "demo", "--json", tmp_path / "p.json", ok=False)
    assert r.exit_code == 1 and "dspstudio plan -p demo" in r.output
    r = cli("export", "-p", "demo", "--guide", tmp_path / "guide.pdf", ok=False)
    assert r.exit_code == 1 and "FILE.html" in r.output and "FILE.md" in r.output
    r = cli("export", "-p", "demo", "--json", tmp_path / "missing" / "p.json", ok=False)
    assert r.exit_code == 1 and "dspstudio plan -p demo" in r.output
    assert not (tmp_path / "missing").exists()  # a failed export creates no folder
    (tmp_path / "file").write_text("x")
    r = cli("export", "-p", "demo", "--json", tmp_path / "file" / "p.json", ok=False)
    assert r.exit_code == 1 and "is a file, not a folder" in r.output
    (tmp_path / "file").unlink()
    r = cli("export", "-p", "demo", "--json", tmp_path / "a", "--mcap", tmp_path / "a", ok=False)
    assert r.exit_code == 1 and "two outputs" in r.output
    r = cli("export", "-p", "nosuch", "--json", tmp_path / "p.json", ok=False)
    assert r.exit_code == 1 and "unknown product" in r.output
    assert "Traceback" not in r.output
    assert list(tmp_path.glob("*.json")) == [] and leftovers(tmp_path) == []


def test_export_creates_the_folders_it_writes_into(cli, planned, tmp_path):
    target = tmp_path / "out" / "line 3"
    cli("export", "-p", "demo", "--json", target / "plan.json", "--guide", target / "g.md")
    assert (target / "plan.json").is_file() and (target / "g.md").is_file()
    assert len(list((target / "g_images").iterdir())) == 25


def test_an_unknown_run_is_named(cli, planned, tmp_path):
    r = cli("export", "-p", "demo", "--run", planned + 7, "--json", tmp_path / "p.json", ok=False)
    assert r.exit_code == 1 and f"no plan run {planned + 7}" in r.output
    assert f"plan runs: {planned}" in r.output and "dspstudio plan -p demo" in r.output
    assert not (tmp_path / "p.json").exists()


def test_a_cancelled_export_leaves_old_files_untouched(projects, planned, tmp_path):
    old_json, old_guide = tmp_path / "plan.json", tmp_path / "guide.html"
    old_json.write_text("old json")
    old_guide.write_text("old guide")

    def cancel_at_third_picture(done: int, total: int, message: str = "") -> None:
        if done == 3:
            raise Cancelled()

    with Store.open("demo", projects) as store, pytest.raises(Cancelled):
        export_plan(store, planned, json_path=old_json, guide_path=old_guide,
                    progress=cancel_at_third_picture)  # fmt: skip
    assert old_json.read_text() == "old json" and old_guide.read_text() == "old guide"
    assert leftovers(tmp_path) == []


def test_demo_export_stage_writes_beside_the_store(cli, projects, planned):
    lines = []
    small = GuideSettings(render=RenderSettings(width=160, height=110, supersample=1, probe=0))
    with Store.open("demo", projects) as store:
        summary = run_export_for_demo(store, echo=lines.append, settings=small)
    assert (projects / "demo-guide.html").exists() and (projects / "demo-plan.json").exists()
    assert summary.run == planned and lines[0] == summary.describe()
    assert json.loads((projects / "demo-plan.json").read_text())["run"] == planned
    # robot steps without trajectories (no simulation): the MCAP is skipped, saying why
    assert "MCAP skipped" in lines[1] and "dspstudio simulate -p demo" in lines[1]
    assert not (projects / "demo.mcap").exists()
    # with no robot step at all there is nothing to simulate: the MCAP is written
    cli("label", "-p", "demo", "*", "--task", "manual")
    replan(projects)
    with Store.open("demo", projects) as store:
        run_export_for_demo(store, echo=lines.append, settings=small)
    assert (projects / "demo.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_a_stale_plan_is_exported_with_a_warning(cli, projects, planned, tmp_path):
    cli("label", "-p", "demo", "P05_motorpulley", "--value")
    small = GuideSettings(render=RenderSettings(width=160, height=110, supersample=1, probe=0))
    with Store.open("demo", projects) as store:
        summary = export_plan(store, guide_path=tmp_path / "g.html", settings=small)
    stale = [w for w in summary.warnings if "stale" in w]
    assert stale and "dspstudio plan -p demo" in stale[0]
    assert "This plan is stale" in (tmp_path / "g.html").read_text()
    r = cli("export", "-p", "demo", "--json", tmp_path / "p.json")
    assert "warning" in r.output and "stale" in r.output
    assert json.loads((tmp_path / "p.json").read_text())["stale"] is True


def test_mcap_export_of_an_all_human_plan_carries_the_plan(cli, projects, planned, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    cli("label", "-p", "demo", "*", "--task", "manual")
    run = replan(projects)
    cli("export", "-p", "demo", "--mcap", tmp_path / "plan.mcap")
    with open(tmp_path / "plan.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        messages = [(c.topic, m) for _, c, _, m in reader.iter_decoded_messages()]
    topics = [topic for topic, _ in messages]
    assert topics[0] == "/dsp/plan" and topics.count("/dsp/plan") == 1
    assert "/dsp/trajectory" not in topics and "/display_planned_path" not in topics
    # a viewer still shows the robot at rest and the parts taken out by hand, one by one
    parts = [m for topic, m in messages if topic == "/dsp/parts"]
    counts = [sum(k.ns == "parts" and k.action == 0 for k in m.markers) for m in parts]
    assert counts[0] == 25 and counts[-1] == 0
    shown = json.loads(cli("show", "-p", "demo", "--run", run, "--json").stdout)
    assert json.loads(messages[0][1].data) == shown
    assert all(s["agent"] == "human" for s in shown["steps"])


def test_mcap_export_needs_robot_trajectories_and_writes_nothing_without(cli, planned, tmp_path):
    r = cli("export", "-p", "demo", "--json", tmp_path / "plan.json", "--mcap",
            tmp_path / "plan.mcap", ok=False)  # fmt: skip
    assert r.exit_code == 1 and "dspstudio simulate" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["projects"]
