"""Parts screen: label edits by key saved as operator edits, one base only, filter, top view."""

import numpy as np
from textual.widgets import DataTable, Input

from dspstudio.core.robot.tools import assign_tool
from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.widgets.parts.top_view import TopView, draw_top_view, layout_boxes
from tests.tui.conftest import SIZE, notifications, sync, wait_until


def by_name(name: str) -> dict:
    with Store.open(name) as store:
        return {r["name"]: r for r in store.part_table()}


def cursor_name(table: DataTable) -> str:
    return str(table.get_row_at(table.cursor_row)[1]).removeprefix("● ")


async def saved(pilot, app) -> None:
    """Let the Parts screen's worker save the edits queued by the keys pressed."""
    await wait_until(pilot, lambda: app.screen.unsaved == 0)


async def open_parts(pilot, app) -> DataTable:
    await pilot.press("enter")
    assert app.current_mode == "parts"
    table = app.screen.query_one("#parts", DataTable)
    await wait_until(pilot, lambda: "…" not in {str(c) for c in table.get_column("tool")})
    return table


@sync
async def test_keys_change_labels_and_save_them_as_operator_edits(projects, demo):
    before = by_name(demo)
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        assert table.row_count == len(before) == 30
        await pilot.press("down", "down")
        name = cursor_name(table)
        old = before[name]
        from dspstudio.core.tasks import TASKS

        other = (TASKS.index(old["task"]) + 1) % len(TASKS)
        await pilot.press("t", str(other + 1), "v", "i", "f")  # a task from the list
        await saved(pilot, app)
        after = by_name(demo)[name]
        assert after["task"] != old["task"]
        assert after["value"] != old["value"]
        assert after["ignore"] != old["ignore"]
        assert after["flexible"] != old["flexible"]
        assert {after["label_source"][k] for k in ("task", "value", "ignore", "flexible")} == {
            "operator"
        }
        row = table.get_row_at(table.cursor_row)
        assert str(row[2]) == after["task"] and row[8] == "operator"
        # the tool column follows the new task (assigned in a worker by the METHOD rules)
        with Store.open(demo) as store:
            part = next(p for p in store.load_assembly().parts if p.name == name)
        expected = assign_tool(part).tool
        await wait_until(pilot, lambda: table.get_row_at(table.cursor_row)[7] == expected)
        # the other parts are untouched
        others = {k: v for k, v in by_name(demo).items() if k != name}
        assert others == {k: v for k, v in before.items() if k != name}


@sync
async def test_marked_rows_are_edited_together(projects, demo):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        first = cursor_name(table)
        await pilot.press("space")
        second = cursor_name(table)
        await pilot.press("space", "v")
        await saved(pilot, app)
        rows = by_name(demo)
        changed = {n for n, r in rows.items() if r["label_source"].get("value") == "operator"}
        assert changed == {first, second}


@sync
async def test_b_on_another_part_moves_the_base_in_one_edit(projects, demo):
    """The base moves with one key (the old base cleared in the same edit), and one undo puts
    it back; b on the base clears it."""
    rows = by_name(demo)
    base = next(n for n, r in rows.items() if r["base"])
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        while cursor_name(table) == base:
            await pilot.press("down")
        other = cursor_name(table)
        await pilot.press("b")
        await saved(pilot, app)
        after = by_name(demo)
        assert after[other]["base"] and not after[base]["base"]
        assert after[other]["label_source"]["base"] == "operator"
        assert any(f"{other} is now the base part (was {base})" in n
                   for n in notifications(app))
        await pilot.press("u")  # one edit: one undo
        await saved(pilot, app)
        after = by_name(demo)
        assert after[base]["base"] and not after[other]["base"]
        table.move_cursor(
            row=[cursor_name_at(table, i) for i in range(table.row_count)].index(base)
        )
        await pilot.press("b")
        await saved(pilot, app)
        assert not any(r["base"] for r in by_name(demo).values())


@sync
async def test_label_keys_go_through_the_pipeline(projects, demo, monkeypatch):
    from dspstudio.pipeline import product

    rows = by_name(demo)
    base = next(n for n, r in rows.items() if r["base"])
    other = next(n for n, r in rows.items() if not r["base"])
    calls = []

    def spy(store, ids, **changes):
        calls.append((ids, changes))
        return edit_labels(store, ids, **changes)

    edit_labels = product.edit_labels
    monkeypatch.setattr(product, "edit_labels", spy)
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        names = [cursor_name_at(table, i) for i in range(table.row_count)]
        table.move_cursor(row=names.index(other))
        await pilot.press("v")
        await saved(pilot, app)
        after = by_name(demo)[other]
        assert after["value"] is not rows[other]["value"]
        assert after["label_source"]["value"] == "operator"
        assert str(table.get_row_at(table.cursor_row)[3]) == ("✓" if after["value"] else "")
    other_id = rows[other]["id"]
    assert calls == [([other_id], {"value": after["value"]})]
    assert by_name(demo)[base]["base"] is True


def cursor_name_at(table: DataTable, i: int) -> str:
    return str(table.get_row_at(i)[1]).removeprefix("● ")


@sync
async def test_filter_by_name_and_top_view_follows_the_cursor(projects, demo):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        view = app.screen.query_one(TopView)
        await pilot.press("down")
        assert view.selected == 1
        await pilot.press("slash")
        assert isinstance(app.focused, Input)
        await pilot.press(*"bolt", "enter")
        names = [cursor_name_at(table, i) for i in range(table.row_count)]
        assert names and all("bolt" in n.lower() for n in names)
        assert len(names) < 30 and app.focused is table
        ids = [r["id"] for r in app.screen.rows]
        assert view.selected == ids.index(int(table.get_row_at(table.cursor_row)[0]))
        await pilot.press("escape")
        assert table.row_count == 30
        title = app.screen.query_one("#view-title")
        before = view.render().plain
        await pilot.press("w")
        assert view.view == "front" and "+z up" in str(title.render())
        assert view.render().plain != before
        await pilot.press("w", "w")
        assert view.view == "top" and view.render().plain == before


def test_front_view_puts_z_up():
    # a flat plate (z 0..1) under a tall post (z 1..5): in the front view the post is above
    bbox = np.array([[[0, 0, 0], [4, 4, 1]], [[1, 1, 1], [2, 2, 5]]], dtype=float)
    (_, plate_top, _, plate_bottom), (_, post_top, _, post_bottom) = layout_boxes(
        bbox, 41, 21, axes=(0, 2)
    )
    assert post_top < plate_top and post_bottom <= plate_top + 1
    assert (post_bottom - post_top) > (plate_bottom - plate_top)  # 4 tall against 1
    # seen from above the post sits inside the plate
    (c0, r0, c1, r1), (d0, s0, d1, s1) = layout_boxes(bbox, 41, 21)
    assert c0 <= d0 and d1 <= c1 and r0 <= s0 and s1 <= r1


def test_top_view_draws_boxes_in_proportion_and_highlights_one():
    # two boxes side by side along x, the second twice as long in y
    bbox = np.array([[[0, 0, 0], [1, 1, 1]], [[2, 0, 0], [3, 2, 1]]], dtype=float)
    cells = layout_boxes(bbox, 31, 11)
    (c0, r0, c1, r1), (d0, s0, d1, s1) = cells
    assert c1 < d0  # left of the other
    assert (s1 - s0) > (r1 - r0)  # taller on screen
    assert r1 == s1  # both start at y = 0: the same bottom row
    text = draw_top_view(bbox, 31, 11, selected=1)
    lines = text.plain.split("\n")
    assert len(lines) == 11 and all(len(line) == 31 for line in lines)
    assert "░" in text.plain and text.plain.count("+") == 2
    assert "░" not in "".join(line[: c1 + 1] for line in lines)  # only the selected is filled


@sync
async def test_names_with_brackets_are_shown_as_typed(projects):
    from dspstudio.core.demo import build_demo
    from dspstudio.pipeline.product import import_assembly

    assembly = build_demo()
    assembly.name = "odd"
    assembly.parts[1].name = "panel [red]x[/red] [1]"
    import_assembly(assembly, projects_dir=projects)
    app = DspApp(product="odd")
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#parts", DataTable)
        await pilot.press("down")
        assert cursor_name(table) == "panel [red]x[/red] [1]"
        info = str(app.screen.query_one("#part-info").render())
        assert "panel [red]x[/red] [1]" in info


@sync
async def test_tool_override_is_picked_from_a_list_and_cleared(projects, demo):
    from dspstudio.tui.screens.confirm import PickScreen

    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        table = await open_parts(pilot, app)
        name = cursor_name(table)
        await pilot.press("o")  # the list: by rule, E1 .. E7, human; the present one highlighted
        await wait_until(pilot, lambda: isinstance(app.screen, PickScreen))
        await pilot.press("down", "enter")
        await saved(pilot, app)
        row = by_name(demo)[name]
        assert row["tool"] == "E1" and row["label_source"]["tool"] == "operator"
        assert str(table.get_row_at(table.cursor_row)[7]) == "E1"
        await pilot.press("o")
        await wait_until(pilot, lambda: isinstance(app.screen, PickScreen))
        await pilot.press("9")  # a number picks at once: human
        await saved(pilot, app)
        assert by_name(demo)[name]["tool"] == "human"
        await pilot.press("o")
        await wait_until(pilot, lambda: isinstance(app.screen, PickScreen))
        await pilot.press("escape")  # nothing changes
        await wait_until(pilot, lambda: not isinstance(app.screen, PickScreen))
        assert by_name(demo)[name]["tool"] == "human"
        await pilot.press("o")
        await wait_until(pilot, lambda: isinstance(app.screen, PickScreen))
        await pilot.press("1")
        await saved(pilot, app)
        assert by_name(demo)[name]["tool"] is None  # back to the rule
        await wait_until(pilot, lambda: table.get_row_at(table.cursor_row)[7] not in ("…", "E1"))
