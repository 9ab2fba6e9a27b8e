"""Issue 12's defects, each driven with the keys the operator pressed (real stores, no mocks)."""

import json

from textual.widgets import DataTable, Input, ProgressBar, Static

from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.screens.export import ExportScreen
from dspstudio.tui.widgets.common import KeyBar, fit_keys
from dspstudio.tui.words import tui_words
from tests.tui.conftest import sync, wait_until
from tests.tui.test_runs import LONG_RUN

WIDE, NARROW = (120, 40), (80, 24)


def tools_shown(table: DataTable) -> bool:
    return "…" not in {str(c) for c in table.get_column("tool")}


async def parts_at(pilot, app, name: str) -> DataTable:
    """The parts table with the cursor on part `name` (tools decided)."""
    table = app.screen.query_one("#parts", DataTable)
    await wait_until(pilot, lambda: table.row_count > 0 and tools_shown(table))
    names = [str(table.get_row_at(k)[1]) for k in range(table.row_count)]
    table.move_cursor(row=names.index(name))
    await pilot.pause()
    return table


def head(app) -> str:
    return str(app.screen.query_one("#review-head", Static).render())


@sync
async def test_1_2_human_override_is_a_human_step_and_marks_the_plan_stale(projects, planned_as1):
    app = DspApp(product=planned_as1)
    async with app.run_test(size=WIDE) as pilot:
        table = await parts_at(pilot, app, "bolt_5")
        await pilot.press("o", "9")  # from the list: by rule, E1 .. E7, human
        await wait_until(pilot, lambda: str(table.get_row_at(table.cursor_row)[7]) == "human")
        with Store.open(planned_as1) as store:
            ctx = load_plan_input(store)
            k = ctx.inp.names.index("bolt_5")
            assert ctx.inp.tools[k] == "human" and ctx.inp.manual[k]  # no robot motion needed
        await pilot.press("4")
        await wait_until(pilot, lambda: "best plan" in head(app))
        assert "STALE" in head(app) and "press" in head(app)  # a tool override is a plan input
        assert "dspstudio" not in head(app)


@sync
async def test_3_tool_column_follows_a_task_change(projects, planned_as1):
    app = DspApp(product=planned_as1)
    async with app.run_test(size=WIDE) as pilot:
        table = await parts_at(pilot, app, "l-bracket")
        assert str(table.get_row_at(table.cursor_row)[7]) != "human"
        await pilot.press("t", "6")  # manual, from the list (saved in a worker, then shown)
        await wait_until(pilot, lambda: str(table.get_row_at(table.cursor_row)[2]) == "manual")
        await wait_until(pilot, lambda: str(table.get_row_at(table.cursor_row)[7]) == "human")
        # the column grew to show it whole (it was sized for "E1")
        assert table.columns["tool"].content_width >= len("human")


@sync
async def test_4_review_follows_a_new_run_without_r(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("4")
        await wait_until(pilot, lambda: "best plan of run 2" in head(app))
        await pilot.press("3")
        for name, value in {"generations": "3", "iterations": "1", "population": "8"}.items():
            app.screen.query_one(f"#plan-{name}", Input).value = value
        await pilot.press("p")
        await wait_until(pilot, lambda: app.screen.running is None and app.screen.last_outcome)
        await pilot.press("4")
        await wait_until(pilot, lambda: "best plan of run 3" in head(app))


@sync
async def test_5_e_exports_the_alternative_shown_with_its_motion_column(
    projects, planned_demo, tmp_path
):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("4")
        await wait_until(pilot, lambda: "best plan" in head(app))
        screen = app.screen
        alts = screen.query_one("#alternatives", DataTable)
        assert alts.row_count >= 1
        alts.focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: "alternative 1" in head(app))
        expected = screen.alt_X[0].tolist()
        motions = [str(c) for c in screen.query_one("#steps", DataTable).get_column("robot motion")]
        # the demo has no robot simulation: no trajectory (a step after a change names it)
        assert motions and all(m.endswith("-") for m in motions)
        await pilot.press("e")
        await wait_until(pilot, lambda: isinstance(app.screen, ExportScreen))
        dialog = app.screen
        assert dialog.sequence == expected
        dialog.query_one("#export-guide", Input).value = ""
        dialog.query_one("#export-json", Input).value = str(tmp_path / "alt.json")
        dialog.query_one("#export-json", Input).focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: (tmp_path / "alt.json").exists() and not dialog.busy)
        doc = json.loads((tmp_path / "alt.json").read_text())
        assert doc["sequence"] == expected and doc["alternative"]
        status = str(dialog.query_one("#export-status", Static).render())
        assert "without robot simulation" in status  # 10: the dialog warns


@sync
async def test_6_enter_in_a_field_starts_the_run_and_c_cancels_it(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("3")
        field = app.screen.query_one("#plan-generations", Input)
        field.value = LONG_RUN  # still running after the key press, however loaded the machine
        field.focus()
        await pilot.press("enter")
        assert app.screen.running == "plan" and app.focused is not field
        await pilot.press("c")
        await wait_until(pilot, lambda: app.screen.running is None)
        assert field.value == LONG_RUN and "cancel" in notes(app)


def notes(app) -> str:
    return " ".join(n.message for n in app._notifications) + str(
        app.screen.query_one("#run-state", Static).render()
    )


@sync
async def test_7_escape_leaves_the_import_field_and_screen_keys_work(projects, planned_demo):
    app = DspApp()
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("n")
        assert app.focused.id == "import-path"
        await pilot.press("escape", "4")
        assert app.current_mode == "review"
        await pilot.press("1")
        assert app.focused.id == "products" and app.screen.query_one("#import-path").value == ""


@sync
async def test_8_end_and_home_jump_to_the_last_and_first_part(projects, planned_as1):
    app = DspApp(product=planned_as1)
    async with app.run_test(size=NARROW) as pilot:
        table = await parts_at(pilot, app, "nut_7")
        await pilot.press("end")
        assert table.cursor_row == table.row_count - 1
        await pilot.press("home")
        assert table.cursor_row == 0


def test_9_messages_say_keys_not_commands(projects):
    """Advice is data (dspstudio/advice.py): the message a stage raises or stores carries its
    actions, which the CLI says as commands and the TUI as keys; no text is parsed."""
    import pytest

    from dspstudio.advice import Action, Advice, say, stored
    from dspstudio.core.assembly import Assembly
    from dspstudio.errors import DspError
    from dspstudio.pipeline.product import import_assembly
    from dspstudio.pipeline.readers import load_relations
    from tests.core.test_robot import capped_product

    assembly = Assembly(name="capped", parts=capped_product())
    import_assembly(assembly, projects_dir=projects)
    with Store.open("capped", projects) as store, pytest.raises(DspError) as missing:
        load_relations(store)
    assert str(missing.value) == (
        "the relation matrices of capped are missing: run `dspstudio analyze -p capped`")
    assert tui_words(missing.value) == (
        "the relation matrices of capped are missing: press a on the Runs screen (3)")
    with pytest.raises(DspError) as exists:
        import_assembly(assembly, projects_dir=projects)
    assert "pass --force to re-import it" in str(exists.value)
    assert "tick replace to re-import it" in tui_words(exists.value)
    assert "--" not in tui_words(exists.value)
    # a plan's explanation is stored with its actions: keys after a round trip through JSON
    line = say("  1. a human takes block out: ",
               Action("suggest", "capped", options=("--apply", "1")))
    back = Advice.from_json(json.loads(json.dumps(stored(line))))
    assert str(back) == "  1. a human takes block out: `dspstudio suggest -p capped --apply 1`"
    assert tui_words(back) == "  1. a human takes block out: press u on the Review screen (4)"
    assert tui_words(say("8 defect(s); ", Action("report", "x", verb="see"))) == (
        "8 defect(s); press d on the Parts screen (2)")
    # a command the TUI has no key for keeps the CLI's words; plain text is said as it is
    assert tui_words(say("see ", Action("blocks", "x", ("PART",)))) == (
        "see `dspstudio blocks -p x PART`")
    assert tui_words("run `dspstudio analyze -p as1` again") == (
        "run `dspstudio analyze -p as1` again")


@sync
async def test_11_12_layouts_fit_80x24_and_120x40(projects, planned_as1):
    for size in (NARROW, WIDE):
        app = DspApp(product=planned_as1)
        async with app.run_test(size=size) as pilot:
            table = await parts_at(pilot, app, "nut")
            width = sum(c.get_render_width(table) for c in table.columns.values())
            assert width <= table.size.width, (size, width)  # every column shows
            bar = str(app.screen.query_one(KeyBar).render())
            assert bar.rstrip().endswith(("4 Review", "1-4 screens")), bar
            await pilot.press("4")
            steps = app.screen.query_one("#steps", DataTable)
            await wait_until(pilot, lambda t=steps: t.row_count > 0)
            assert steps.size.height >= 6, (size, steps.size)
            runs = app.screen.query_one("#runs", DataTable)
            assert sum(c.get_render_width(runs) for c in runs.columns.values()) <= runs.size.width
    assert fit_keys([("t", "Task")] * 30, 78).cell_len <= 78


@sync
async def test_13_14_progress_is_still_when_idle_and_speaks_at_once(projects, demo):
    app = DspApp(product=demo)
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("3")
        bar = app.screen.query_one("#run-progress", ProgressBar)
        assert bar.total is not None  # no pulsing bar while nothing runs
        await pilot.press("s")  # refused: the demo has no matrices yet
        await wait_until(pilot, lambda: app.screen.running is None)
        assert bar.total is not None
        message = str(app.screen.query_one("#run-message", Static).render())
        assert "robot" in message  # the stage said what it does before it refused
        assert "press a" in notes(app)


@sync
async def test_15_words_instead_of_jargon(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("4")
        await wait_until(pilot, lambda: "best plan" in head(app))
        labels = [str(c.label) for c in app.screen.query_one("#alternatives").columns.values()]
        assert "difficulty" in labels and "allocability" in labels
        assert "made without robot simulation" in head(app)  # 10
        await pilot.press("3")
        await wait_until(pilot, lambda: len(app.screen.query_one("#plan-init")._options) > 2)
        options = [str(o[0]) for o in app.screen.query_one("#plan-init")._options]
        assert any("contact graph" in o for o in options)
