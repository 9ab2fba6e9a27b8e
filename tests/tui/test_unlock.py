"""The TUI's way out of a deadlock on ToolPost: `x` shows what blocks a part and overrides an
entry, `u` on the runs screen lists the verified suggestions and applies one."""

from __future__ import annotations

from textual.widgets import DataTable, Static

from dspstudio.pipeline.planning import check
from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.screens.blocks import BlocksScreen
from dspstudio.tui.screens.suggest import SuggestScreen
from tests.tui.conftest import SIZE, sync, wait_until


@sync
async def test_x_shows_what_blocks_a_part_and_o_overrides_an_entry(projects, analysed_toolpost):
    name = analysed_toolpost
    app = DspApp(product=name)
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: table.row_count == 8)
        while str(table.get_row_at(table.cursor_row)[1]) != "body":
            await pilot.press("down")
        await pilot.press("x")
        await wait_until(pilot, lambda: isinstance(app.screen, BlocksScreen))
        blocks = app.screen
        await wait_until(pilot, lambda: blocks.rows)
        head = str(blocks.query_one("#blocks-head", Static).render())
        assert "body" in head and "no direction" in head
        # the ring is trapped on the body (it rides out with it): override the wedge's block
        target = next(i for i, r in enumerate(blocks.rows)
                      if r.get("name") == "wedge" and not r.get("free"))
        direction = blocks.rows[target]["direction"]
        grid = blocks.query_one("#blockers", DataTable)
        grid.move_cursor(row=target)
        await pilot.press("o")
        with Store.open(name, projects) as store:
            await wait_until(pilot, lambda: store.list_overrides())
            (o,) = store.list_overrides()
        assert (o.part, o.other, o.direction, o.free) == ("body", "wedge", direction, True)
        await wait_until(pilot, lambda: blocks.rows[target].get("free"))  # shown as free now
        assert str(grid.get_row_at(target)[3]) == "free" and str(grid.get_row_at(target)[4])
        await pilot.press("o")  # again: the override is cleared
        with Store.open(name, projects) as store:
            await wait_until(pilot, lambda: not store.list_overrides())
        await pilot.press("escape")
        assert not isinstance(app.screen, BlocksScreen)


@sync
async def test_u_lists_the_suggestions_and_enter_applies_one(projects, analysed_toolpost):
    name = analysed_toolpost
    app = DspApp(product=name)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        await wait_until(pilot, lambda: app.current_mode == "runs")
        await pilot.pause()
        await pilot.press("u")
        await wait_until(pilot, lambda: isinstance(app.screen, SuggestScreen))
        screen = app.screen
        await wait_until(pilot, lambda: screen.views, timeout=60)
        first = screen.views[0]
        grid = screen.query_one("#suggestions", DataTable)
        assert grid.row_count == len(screen.views)
        grid.focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: screen.applied, timeout=60)
        await wait_until(pilot, lambda: not screen.busy)
        assert "is available" in str(screen.query_one("#suggest-head", Static).render())
        await pilot.press("escape")
    with Store.open(name, projects) as store:
        assert check(store, first["sequence"])["available"]


@sync
async def test_j_lists_the_joints_and_edits_them(projects, planned_as1):
    from dspstudio.pipeline.joints import list_joints
    from dspstudio.tui.screens.joints import JointsScreen

    app = DspApp(product=planned_as1)  # analysed: the joints come with the matrices
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await wait_until(pilot, lambda: table.row_count == 18)
        await pilot.press("j")
        await wait_until(pilot, lambda: isinstance(app.screen, JointsScreen))
        screen = app.screen
        await wait_until(pilot, lambda: len(screen.joints) == 8)  # one per nut of AS1
        first = screen.joints[0]
        assert first["kind"] == "nut" and not first["captive"]
        await pilot.press("c")
        await wait_until(pilot, lambda: screen.joints and screen.joints[0]["captive"])
        await pilot.press("r")
        await wait_until(pilot, lambda: len(screen.joints) == 7)
        # a added back, typed by name: the operator's joint
        from textual.widgets import Input

        from dspstudio.tui.screens.confirm import TextScreen

        await pilot.press("a")
        await wait_until(pilot, lambda: isinstance(app.screen, TextScreen))
        app.screen.query_one("#confirm-line", Input).value = (
            f"{first['fastener_name']}, {first['other_name']}")
        await pilot.press("enter")
        await wait_until(pilot, lambda: len(screen.joints) == 8)
        added = next(j for j in screen.joints if j["fastener_name"] == first["fastener_name"]
                     and j["other_name"] == first["other_name"])
        assert added["source"] == "operator"
        await pilot.press("a")  # one part only: said, nothing added
        await wait_until(pilot, lambda: isinstance(app.screen, TextScreen))
        app.screen.query_one("#confirm-line", Input).value = "rod"
        await pilot.press("enter")
        await wait_until(pilot, lambda: any("give two parts" in m.text for m in app.messages))
        assert len(screen.joints) == 8
        await pilot.press("escape")
    with Store.open(planned_as1, projects) as store:
        joints = list_joints(store)
    assert len(joints) == 8


@sync
async def test_a_proven_deadlock_is_not_advised_a_longer_search(projects, analysed_toolpost):
    # ToolPost's plan: no order exists, which the plan proved; the review says so and points to
    # the edits that unlock it, not to more generations
    from dspstudio.core.plan_settings import PlanSettings
    from dspstudio.pipeline.planning import plan

    with Store.open(analysed_toolpost, projects) as store:
        outcome = plan(store, PlanSettings(generations=5, iterations=1, population=20))
    assert not outcome.available and outcome.summary["proven"]
    app = DspApp(product=analysed_toolpost)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        title = app.screen.query_one("#alternatives-title")
        await wait_until(pilot, lambda: "Alternatives" in str(title.render()))
        text = str(title.render())
        assert "no order exists" in text and "u shows the edits" in text
        assert "more generations" not in text
