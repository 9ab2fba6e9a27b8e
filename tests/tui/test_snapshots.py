"""Snapshots (pytest-textual-snapshot) of Parts, Runs and Review at 80x24 and 120x40 on AS1."""

import pytest
from textual.widgets import DataTable

from dspstudio.tui.app import DspApp
from tests.tui.conftest import wait_until

SIZES = {"80x24": (80, 24), "120x40": (120, 40)}


@pytest.mark.parametrize("size", SIZES)
def test_parts_snapshot(projects, planned_as1, snap_compare, size):
    async def run_before(pilot):
        app = pilot.app
        await pilot.press("enter")
        await wait_until(pilot, lambda: app.current_mode == "parts" and app.screen.query("#parts"))
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: "…" not in {str(c) for c in table.get_column("tool")})
        await app.workers.wait_for_complete()  # the tool column settles (widths, late rows)
        tool = table.columns[next(k for k in table.columns if k.value == "tool")]
        await wait_until(pilot, lambda: tool.content_width
                         >= max(len(str(c)) for c in table.get_column("tool")))
        await pilot.press("down", "down", "down")
        await wait_until(pilot, lambda: table.cursor_row == 3)
        await app.workers.wait_for_complete()  # the detail pane of the row looked at is filled
        # the table applies new column widths when it is next idle: the picture after that
        await wait_until(pilot, lambda: not table._require_update_dimensions)
        app.clear_notifications()
        await pilot.pause()
        await pilot.pause()

    assert snap_compare(DspApp(), terminal_size=SIZES[size], run_before=run_before)


def pin_times(path) -> None:
    """Give the stored results and runs one fixed time, so the snapshot does not show today."""
    import sqlite3

    con = sqlite3.connect(path)
    with con:
        con.execute("UPDATE results SET created = '2025-01-02 03:04:05.000000'")
        con.execute("UPDATE runs SET created = '2025-01-02 03:04:05.000000'")
    con.close()


@pytest.mark.parametrize("size", SIZES)
def test_runs_snapshot(projects, planned_as1, snap_compare, size):
    pin_times(projects / f"{planned_as1}.dsp")

    async def run_before(pilot):
        app = pilot.app
        await pilot.press("3")
        await wait_until(pilot, lambda: len(app.screen.query_one("#plan-init")._options) > 2)
        await wait_until(pilot, lambda: app.screen.result_lines)
        app.clear_notifications()
        await pilot.pause()

    assert snap_compare(
        DspApp(product=planned_as1), terminal_size=SIZES[size], run_before=run_before
    )


@pytest.mark.parametrize("size", SIZES)
def test_review_snapshot(projects, planned_as1, snap_compare, size):
    async def run_before(pilot):
        app = pilot.app
        await pilot.press("4")
        await wait_until(pilot, lambda: app.screen.query_one("#steps", DataTable).row_count > 0)
        app.clear_notifications()
        await pilot.pause()

    assert snap_compare(
        DspApp(product=planned_as1), terminal_size=SIZES[size], run_before=run_before
    )
