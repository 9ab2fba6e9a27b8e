"""One store, several processes: the TUI open while CLI jobs label, analyze and plan, two TUIs on
one product. Every edit is seen by the other side within a second, SQLite's integrity check
passes after every round, and no run is lost."""

from __future__ import annotations

import asyncio
import json
import os
import sys
import textwrap
from pathlib import Path

from textual.widgets import DataTable, Static

from dspstudio.pipeline.analysis import analyze as analyze_here
from dspstudio.store import Store, integrity_problem
from dspstudio.tui.app import DspApp
from tests.tui.conftest import SIZE, sync, wait_until
from tests.tui.test_runs import fill_plan_form

DSP = str(Path(sys.executable).with_name("dspstudio"))
VISIBLE_S = 1.0  # an edit on one side shows on the other within this


async def dsp(projects: Path, *args: str) -> str:
    """Run the real CLI in a subprocess without blocking the app's event loop."""
    proc = await asyncio.create_subprocess_exec(
        DSP, *args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
        env={**os.environ, "DSP_PROJECTS": str(projects)},
    )
    out, err = await proc.communicate()
    assert proc.returncode == 0, f"dspstudio {' '.join(args)}: {err.decode()}"
    return out.decode()


async def cli_parts(projects: Path, name: str) -> dict[str, dict]:
    return {r["name"]: r for r in json.loads(await dsp(projects, "parts", "-p", name, "--json"))}


def stored_parts(path: Path) -> dict[str, dict]:
    """The part table as the store has it, read here (the CLI reads the same rows)."""
    with Store.open(path) as store:
        return {r["name"]: r for r in store.part_table()}


def cell(table: DataTable, part_name: str, column: str) -> str:
    for key in table.rows:
        row = table.get_row(key)
        if str(row[1]) == part_name:
            return str(row[list(table.columns).index(column)])
    raise KeyError(part_name)


def assert_sound(path: Path) -> None:
    assert integrity_problem(path) is None
    with Store.open(path) as store:  # and it opens as a store
        store.part_table()


@sync
async def test_tui_and_cli_jobs_on_one_product(projects, demo):
    path = projects / f"{demo}.dsp"
    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: table.row_count == 30)
        names = [str(table.get_row_at(i)[1]) for i in range(table.row_count)]

        # the CLI labels a part: the TUI shows it within a second, no key pressed
        target = next(n for n in names[2:] if cell(table, n, "value") == "")
        await dsp(projects, "label", "-p", demo, target, "--value")
        await wait_until(pilot, lambda: cell(table, target, "value") != "", timeout=VISIBLE_S)
        assert_sound(path)

        # the TUI labels a part: a CLI process sees it at once
        await pilot.press("down")
        edited = str(table.get_row_at(table.cursor_row)[1])
        before = stored_parts(path)[edited]["flexible"]
        await pilot.press("f")
        assert (await cli_parts(projects, demo))[edited]["flexible"] is not before
        await pilot.press("f")  # back, so the demo still plans

        # a CLI analyze runs while the TUI edits labels: both land, the file stays sound
        analyze = asyncio.ensure_future(dsp(projects, "analyze", "-p", demo, "--workers", "1"))
        for _ in range(4):
            await pilot.press("v")
            await pilot.pause(0.2)
        await analyze
        assert_sound(path)
        assert stored_parts(path)[edited]["value"] == (cell(table, edited, "value") != "")
        with Store.open(path) as store:
            assert store.load_result("relations") is not None
            # the TUI and the CLI plan at once (after a fresh analysis, as the labels may have
            # changed while the one above ran): both runs are kept
            analyze_here(store, workers=1)
        await pilot.press("3")
        runs = app.screen
        fill_plan_form(runs, generations="15", population="24")
        cli_plan = asyncio.ensure_future(
            dsp(projects, "plan", "-p", demo, "--generations", "15", "--iterations", "1",
                "--population", "24", "--seed", "1")
        )
        await pilot.press("p")
        await wait_until(pilot, lambda: runs.running is None, timeout=120)
        await cli_plan
        assert "plan run" in str(runs.query_one("#run-state", Static).render())
        assert_sound(path)
        with Store.open(path) as store:
            plans = store.list_runs("plan")
        assert len(plans) == 2 and {r.settings["seed"] for r in plans} == {1, 3}

        # the review follows the newest run, also one a CLI job just stored
        await pilot.press("4")
        review = app.screen
        await wait_until(pilot, lambda: review.run is not None and review.run.id == plans[-1].id)
        await dsp(projects, "plan", "-p", demo, "--generations", "5", "--iterations", "1",
                  "--population", "20", "--seed", "2")
        await wait_until(pilot, lambda: review.run.id == plans[-1].id + 1, timeout=VISIBLE_S + 2)
        head = str(review.query_one("#review-head", Static).render())
        assert f"run {plans[-1].id + 1}" in head, head
    assert_sound(path)
    with Store.open(path) as store:
        assert [r.id for r in store.list_runs("plan")] == [1, 2, 3]


SECOND_TUI = textwrap.dedent(
    """
    import asyncio, sys
    from textual.widgets import DataTable
    from dspstudio.tui.app import DspApp

    async def main(name, part):
        app = DspApp(product=name)
        async with app.run_test(size=(100, 30)) as pilot:
            table = app.screen.query_one("#parts", DataTable)
            while table.row_count == 0:
                await pilot.pause(0.05)
            while str(table.get_row_at(table.cursor_row)[1]) != part:
                await pilot.press("down")
            await pilot.press("i")
            await pilot.pause(0.2)

    asyncio.run(main(sys.argv[1], sys.argv[2]))
    """
)


@sync
async def test_two_tuis_on_one_product(projects, demo):
    path = projects / f"{demo}.dsp"
    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: table.row_count == 30)
        part = next(str(table.get_row_at(i)[1]) for i in range(table.row_count)
                    if str(table.get_row_at(i)[5]) == "")
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-c", SECOND_TUI, demo, part,
            env={**os.environ, "DSP_PROJECTS": str(projects)},
            stderr=asyncio.subprocess.PIPE,
        )
        _, err = await proc.communicate()
        assert proc.returncode == 0, err.decode()
        # the second TUI's edit shows in the first within a second
        await wait_until(pilot, lambda: cell(table, part, "ignore") != "", timeout=VISIBLE_S)
        # and the first TUI's edits reach the second's store as well
        await pilot.press("v")
        assert_sound(path)
    with Store.open(path) as store:
        rows = {r["name"]: r for r in store.part_table()}
    assert rows[part]["ignore"] and rows[part]["label_source"]["ignore"] == "operator"
