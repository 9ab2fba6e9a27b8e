"""Snapshots (pytest-textual-snapshot) of the parts table and the review screen."""

from textual.widgets import DataTable

from dspstudio.tui.app import DspApp
from tests.tui.conftest import wait_until

SNAP_SIZE = (130, 40)


def test_parts_table_snapshot(projects, planned_as1, snap_compare):
    async def run_before(pilot):
        app = pilot.app
        await pilot.press("enter")
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: "…" not in {str(c) for c in table.get_column("tool")})
        await pilot.press("down", "down", "down")
        app.clear_notifications()
        await pilot.pause()

    assert snap_compare(DspApp(), terminal_size=SNAP_SIZE, run_before=run_before)


def test_review_screen_snapshot(projects, planned_as1, snap_compare):
    async def run_before(pilot):
        app = pilot.app
        await pilot.press("4")
        await wait_until(pilot, lambda: app.screen.query_one("#steps", DataTable).row_count > 0)
        app.clear_notifications()
        await pilot.pause()

    assert snap_compare(DspApp(product=planned_as1), terminal_size=SNAP_SIZE, run_before=run_before)
