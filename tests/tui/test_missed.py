"""Issue 12's "what operators missed", each driven with its keys (real stores, no mocks)."""

import re

from textual.widgets import DataTable, Static

from dspstudio.pipeline.planning import show
from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.screens.diff import RunDiffScreen, step_diff
from tests.tui.conftest import notifications, sync, wait_until

WIDE = (120, 40)


def head(app) -> str:
    return str(app.screen.query_one("#review-head", Static).render())


async def open_review(pilot, app, title: str) -> None:
    """Go to the Review screen (4) and wait for the plan called `title` there."""
    await pilot.press("4")
    await wait_until(pilot, lambda: title in head(app))


@sync
async def test_k_keeps_the_alternative_shown_as_the_runs_plan_and_k_restores(
    projects, planned_demo
):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await open_review(pilot, app, "best plan of run 2")
        screen = app.screen
        runs = screen.query_one("#runs", DataTable)
        runs.focus()
        runs.move_cursor(row=0)
        await pilot.press("enter")  # run 1: three alternatives
        await wait_until(pilot, lambda: "best plan of run 1" in head(app))
        with Store.open(planned_demo, projects) as store:
            best = show(store, 1).sequence
        k = next(i for i, x in enumerate(screen.alt_X.tolist()) if x != best)
        alts = screen.query_one("#alternatives", DataTable)
        alts.focus()
        alts.move_cursor(row=k)
        await pilot.press("enter")
        await wait_until(pilot, lambda: f"alternative {k + 1}" in head(app))
        chosen = screen.alt_X[k].tolist()
        await pilot.press("k")
        await wait_until(pilot, lambda: "chosen plan of run 1" in head(app))
        assert any("is now its plan" in n for n in notifications(app))
        with Store.open(planned_demo, projects) as store:
            plan = show(store, 1)  # show, export and MCAP read this
            assert plan.sequence == chosen and plan.search_best == best
        await pilot.press("k")  # on the chosen plan: back to the search's best
        await wait_until(pilot, lambda: "best plan of run 1" in head(app))
        with Store.open(planned_demo, projects) as store:
            assert show(store, 1).sequence == best


def test_step_diff_marks_moved_and_changed_steps():
    a = [{"part": 1, "name": "a", "agent": "robot", "tool": "E1", "direction": "+z"},
         {"part": 2, "name": "b", "agent": "human", "tool": "human", "direction": None}]
    b = [{"part": 1, "name": "a", "agent": "robot", "tool": "E2", "direction": "+z"},
         {"part": 3, "name": "c", "agent": "human", "tool": "human", "direction": None},
         {"part": 2, "name": "b", "agent": "human", "tool": "human", "direction": None}]
    rows = step_diff(a, b)
    assert [r["differs"] for r in rows] == [["tool"], ["part"], ["step"]]
    assert step_diff(a, a)[0]["differs"] == [] and rows[2]["a"] is None


@sync
async def test_d_shows_two_runs_step_by_step_side_by_side(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await open_review(pilot, app, "best plan of run 2")
        runs = app.screen.query_one("#runs", DataTable)
        runs.focus()
        runs.move_cursor(row=0)
        await pilot.press("m", "down", "m", "d")
        # the dialog's table, once mounted and filled (a busy machine composes it later)
        await wait_until(pilot, lambda: isinstance(app.screen, RunDiffScreen)
                         and any(t.row_count for t in app.screen.query("#diff")))
        with Store.open(planned_demo, projects) as store:
            sa, sb = (show(store, r).sequence for r in (1, 2))
        table = app.screen.query_one("#diff", DataTable)
        assert table.row_count == len(sa)
        marks = [str(c) for c in table.get_column("mark")]
        assert [m == "≠" for m in marks] == [x != y for x, y in zip(sa, sb)]
        text = str(app.screen.query_one("#diff-head", Static).render())
        assert f"{marks.count('≠')} of {len(sa)} steps differ" in text
        if "≠" in marks:
            await pilot.press("n")
            assert marks[table.cursor_row] == "≠"
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, RunDiffScreen))


@sync
async def test_products_copy_rename_delete_with_confirmation(projects, demo):
    from textual.widgets import Input

    from dspstudio.store import list_products
    from dspstudio.tui.screens.confirm import ConfirmScreen, NameScreen
    from tests.cli.test_manage import held

    app = DspApp(product=demo)  # the product is open in this app: it lets go of it itself
    async with app.run_test(size=WIDE) as pilot:
        await pilot.press("1")
        table = app.screen.query_one("#products", DataTable)
        await pilot.press("c")
        assert isinstance(app.screen, NameScreen)
        assert app.screen.query_one("#confirm-name", Input).value == "demo-copy"
        await pilot.press("enter")
        await wait_until(pilot, lambda: table.row_count == 2)
        assert list_products(projects) == ["demo", "demo-copy"]
        assert app.store is not None and app.store.name == "demo"  # still open
        # the highlight is on the copy just made; the open product is renamed from its own row
        assert table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value == "demo-copy"
        table.move_cursor(row=0)
        await pilot.press("e")
        field = app.screen.query_one("#confirm-name", Input)
        field.value = "belt drive"  # not a valid name: said, not done
        await pilot.press("enter")
        assert isinstance(app.screen, NameScreen)
        field.value = "belt"
        await pilot.press("enter")
        await wait_until(pilot, lambda: "belt" in list_products(projects))
        assert list_products(projects) == ["belt", "demo-copy"]
        assert app.store is not None and app.store.name == "belt"  # reopened under its new name
        table.move_cursor(row=1)  # demo-copy
        await pilot.press("d")
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("n")  # no: nothing happens
        assert list_products(projects) == ["belt", "demo-copy"]
        child = held(projects / "demo-copy.dsp")
        try:
            table.move_cursor(row=1)  # the product looked at stays highlighted after a dialog
            await pilot.press("d")
            await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
            await pilot.press("y")  # open in another process: refused, said why
            await wait_until(pilot, lambda: any("another process" in n
                                                for n in notifications(app)))  # fmt: skip
            assert list_products(projects) == ["belt", "demo-copy"]
        finally:
            child.communicate("")
        await pilot.pause()
        table.move_cursor(row=0)  # belt
        await pilot.press("d")  # the open product itself: the app lets go of it first
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen))
        await pilot.press("y")
        await wait_until(pilot, lambda: list_products(projects) == ["demo-copy"])
        assert table.row_count == 1 and app.store is None


@sync
async def test_u_undoes_and_y_redoes_label_and_override_edits(projects, planned_as1):
    from dspstudio.tui.screens.blocks import BlocksScreen

    app = DspApp(product=planned_as1)
    async with app.run_test(size=WIDE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: table.row_count > 0)
        names = [str(table.get_row_at(k)[1]) for k in range(table.row_count)]
        table.move_cursor(row=names.index("bolt_5"))
        await pilot.pause()

        def row():
            return next(r for r in app.store.part_table() if r["name"] == "bolt_5")

        before = row()
        await pilot.press("v")
        await wait_until(pilot, lambda: row()["value"] != before["value"])
        await pilot.press("x")  # an override on the blocks screen is in the same history
        await wait_until(pilot, lambda: isinstance(app.screen, BlocksScreen))
        blockers = app.screen.query_one("#blockers", DataTable)
        await wait_until(pilot, lambda: blockers.row_count > 0)
        await pilot.press("o")
        await wait_until(pilot, lambda: len(app.store.list_overrides()) == 1)
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, BlocksScreen))
        await pilot.press("u")
        await wait_until(pilot, lambda: app.store.list_overrides() == [])
        await pilot.press("u")
        await wait_until(pilot, lambda: row() == before)
        assert any(re.search(r"undone: labels of [^:]+: value", n) for n in notifications(app))
        await pilot.press("y")
        await wait_until(pilot, lambda: row()["value"] != before["value"])
        await pilot.press("u")
        await wait_until(pilot, lambda: row() == before)


@sync
async def test_j_jumps_from_an_explanation_to_the_parts_it_names(projects, planned_demo):
    from dspstudio.pipeline.planning import choose
    from dspstudio.tui.screens.suggest import SuggestScreen

    with Store.open(planned_demo, projects) as store:
        best = show(store, 2).sequence
        plan = choose(store, 2, best[-2::-1] + best[-1:])  # backwards: not available
        assert not plan.available
        names = {r["id"]: r["name"] for r in store.part_table()}
    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await open_review(pilot, app, "chosen plan of run 2")
        steps = app.screen.query_one("#steps", DataTable)
        k = next(i for i, st in enumerate(plan.steps) if st.reasons)
        steps.move_cursor(row=k)
        await pilot.press("j")
        await wait_until(pilot, lambda: app.current_mode == "parts")
        parts = app.screen
        await wait_until(pilot, lambda: parts.marked)
        reason = " ".join(plan.steps[k].reasons)
        assert all(names[i] in reason for i in parts.marked)
        assert parts.current_id() in parts.marked
        await pilot.press("4", "u")  # the deadlock suggestions, from Review too
        await wait_until(pilot, lambda: isinstance(app.screen, SuggestScreen))


def test_a_picture_in_half_blocks_and_in_ascii():
    import numpy as np

    from dspstudio.tui.widgets.review.picture import ascii_art, half_blocks

    image = np.full((4, 6, 3), 255, np.uint8)
    image[0:2, 0:2] = (240, 96, 16)  # the part to remove
    image[2:4, 4:6] = (178, 182, 188)  # a part that stays
    image[0:2, 5] = (22, 110, 200)  # the arrow
    art = ascii_art(image, (240, 96, 16), (22, 110, 200)).splitlines()
    assert art[0].startswith("@@") and art[0].endswith(">") and art[1].strip()[0] in "=+*:-"
    text = half_blocks(image)
    assert text.plain.splitlines() == ["▀" * 6] * 2


@sync
async def test_v_draws_the_highlighted_step_in_the_terminal(projects, planned_demo, monkeypatch):
    from dspstudio.tui.screens.picture import ASCII_ENV, StepPictureScreen

    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await open_review(pilot, app, "best plan of run 2")
        steps = app.screen.query_one("#steps", DataTable)
        steps.focus()
        steps.move_cursor(row=2)
        await pilot.press("v")
        await wait_until(pilot, lambda: isinstance(app.screen, StepPictureScreen))
        screen = app.screen
        first = screen.ascii  # the headless test terminal has no true colour: ASCII
        await wait_until(pilot, lambda: screen.shown == (2, first))
        picture = screen.query_one("#picture", Static)
        drawn = {first: str(picture.render())}
        await pilot.press("a")  # the other view
        await wait_until(pilot, lambda: screen.shown == (2, not first))
        drawn[not first] = str(picture.render())
        assert "@" in drawn[True] and "▀" not in drawn[True]  # the part to remove
        assert "▀" in drawn[False]
        if not screen.ascii:
            await pilot.press("a")
        await pilot.press("down")
        await wait_until(pilot, lambda: screen.shown == (3, True))
        assert "step 4 of" in str(screen.query_one("#picture-head", Static).render())
        await pilot.press("escape")
        assert not isinstance(app.screen, StepPictureScreen)
    monkeypatch.setenv(ASCII_ENV, "1")  # a colour terminal can ask for the ASCII view
    assert StepPictureScreen("x", {"steps": []}, 0).ascii


@sync
async def test_a_review_step_goes_to_a_human_and_back_opens_its_blocks_and_its_part(
        projects, planned_demo):
    """On the highlighted step of the best plan: h gives its part to a human (tool human: the
    plan goes stale), h again gives it back to the robot; x shows what blocks it; j, on a step
    without a problem, jumps to its part on the Parts screen."""
    from dspstudio.tui.screens.blocks import BlocksScreen

    with Store.open(planned_demo, projects) as store:
        plan = show(store, 2)
    k = next(i for i, st in enumerate(plan.steps[:-1]) if st.robot)
    step = plan.steps[k]

    def tool_of() -> str | None:
        with Store.open(planned_demo, projects) as store:
            return next(r["tool"] for r in store.part_table() if r["id"] == step.part)

    app = DspApp(product=planned_demo)
    async with app.run_test(size=WIDE) as pilot:
        await open_review(pilot, app, "best plan of run 2")
        steps = app.screen.query_one("#steps", DataTable)
        steps.focus()
        steps.move_cursor(row=k)
        await pilot.press("h")
        await wait_until(pilot, lambda: tool_of() == "human")
        await wait_until(pilot, lambda: any("a human takes it out now" in n
                                            for n in notifications(app)))
        with Store.open(planned_demo, projects) as store:
            assert store.is_stale(store.load_run(2))  # plan again to see it as a human step
        steps = app.screen.query_one("#steps", DataTable)  # the review may have refreshed
        steps.move_cursor(row=k)
        await pilot.press("h")
        await wait_until(pilot, lambda: not tool_of())
        await pilot.press("x")
        await wait_until(pilot, lambda: isinstance(app.screen, BlocksScreen))
        assert app.screen.part == str(step.part)
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, BlocksScreen))
        app.screen.query_one("#steps", DataTable).move_cursor(row=k)
        await pilot.press("j")
        await wait_until(pilot, lambda: app.current_mode == "parts")
        await wait_until(pilot, lambda: app.screen.current_id() == step.part)
