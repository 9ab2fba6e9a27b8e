"""Every action has a key and a command-palette entry; help lists the keys; export from the TUI."""

from textual.widgets import Input, Static

from dspstudio.tui.app import DspApp
from tests.tui.conftest import SIZE, sync, wait_until


@sync
async def test_every_binding_of_every_screen_is_a_palette_command(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        for key in ("1", "2", "3", "4"):
            await pilot.press(key)
            screen = app.screen
            titles = {c.title for c in app.get_system_commands(screen)}
            for binding in (*screen.BINDINGS, *app.BINDINGS):
                assert any(t.endswith(binding.description) for t in titles), binding
            help_text = type(screen).HELP
            assert help_text and len(help_text) > 80
        # a palette command runs the screen's action: "Review: Reload" as an example
        command = next(
            c for c in app.get_system_commands(app.screen) if c.title == "Review: Reload"
        )
        app.screen.query_one("#review-head", Static).update("")
        command.callback()
        await pilot.pause()
        assert "best plan of run" in str(app.screen.query_one("#review-head", Static).render())
        await pilot.press("question_mark")
        text = app.screen.query_one("#help-text").source
        assert "| `m` |" in text and "Mark the highlighted run" in text and "`ctrl+p`" in text


@sync
async def test_export_the_guide_from_the_review_screen(projects, planned_demo, tmp_path):
    guide = tmp_path / "out" / "guide.html"
    guide.parent.mkdir()
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4", "e")
        dialog = app.screen
        assert type(dialog).__name__ == "ExportScreen"
        dialog.query_one("#export-guide", Input).value = str(guide)
        dialog.query_one("#export-guide", Input).focus()
        await pilot.press("enter")
        status = dialog.query_one("#export-status", Static)
        await wait_until(pilot, lambda: not dialog.busy, timeout=90)
        assert "exported plan run 2" in str(status.render()), str(status.render())
        await pilot.press("escape")
        assert type(app.screen).__name__ == "ReviewScreen"
    html = guide.read_text()
    assert html.count("<section") >= 25 and "<img" in html


@sync
async def test_an_action_run_from_the_command_palette(projects, demo):
    from textual.command import CommandList

    from dspstudio.store import Store

    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts")
        part_id = int(table.get_row_at(table.cursor_row)[0])
        await pilot.press("ctrl+p")
        assert type(app.screen).__name__ == "CommandPalette"
        await pilot.press(*"Parts: Value")
        commands = app.screen.query_one(CommandList)  # the matches come in a worker
        await wait_until(pilot, lambda: commands.highlighted is not None and "Parts: Value"
                         in str(commands.get_option_at_index(commands.highlighted).prompt))
        await pilot.press("enter")
        await wait_until(pilot, lambda: type(app.screen).__name__ == "PartsScreen")

        def source() -> str | None:
            with Store.open(demo) as store:
                row = next(r for r in store.part_table() if r["id"] == part_id)
            return row["label_source"].get("value")

        await wait_until(pilot, lambda: source() == "operator")  # saved by the edits' worker
