"""Products screen: listing, opening, importing a shared CAD file by typed path, bad paths."""

from pathlib import Path

from textual.widgets import DataTable, Input, Static

from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.widgets.products.path_input import check_cad_path, complete_path
from tests.conftest import AS1
from tests.tui.conftest import SIZE, notifications, sync, wait_until


def test_path_completion_and_validation(tmp_path):
    (tmp_path / "gear.STEP").write_text("x")
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "a.stl").write_text("x")
    assert complete_path(f"{tmp_path}/ge") == f"{tmp_path}/gear.STEP"
    assert complete_path(f"{tmp_path}/me") == f"{tmp_path}/meshes/"
    assert complete_path(f"{tmp_path}/no") is None  # notes.txt is not a CAD file
    assert check_cad_path(f"{tmp_path}/gear.STEP") is None
    assert check_cad_path(str(tmp_path / "meshes")) is None
    assert "not a CAD file" in check_cad_path(f"{tmp_path}/notes.txt")
    assert "no such file" in check_cad_path(f"{tmp_path}/missing.stp")
    assert "no OBJ or STL" in check_cad_path(str(tmp_path))


@sync
async def test_import_shared_assembly_by_typed_path_with_completion(projects):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        assert app.current_mode == "products"
        await pilot.press("n")
        field = app.screen.query_one("#import-path", Input)
        assert app.focused is field
        # type the folder and the start of the name, accept the completion with the right arrow
        field.value = f"{AS1.parent}/{AS1.name[:3]}"
        await wait_until(pilot, lambda: field._suggestion)
        await pilot.press("right")
        assert field.value == str(AS1)
        await pilot.press("enter")
        await wait_until(pilot, lambda: app.current_mode == "parts", timeout=60)
        assert app.store is not None and app.store.name == AS1.stem
        table = app.screen.query_one("#parts", DataTable)
        assert table.row_count == 18
    assert (projects / f"{AS1.stem}.dsp").exists()


@sync
async def test_bad_path_and_existing_product_are_shown_not_raised(projects, demo):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#products", DataTable)
        assert table.row_count == 1
        await pilot.press("n")
        field = app.screen.query_one("#import-path", Input)
        field.value = str(projects / "missing.stp")
        await pilot.press("enter")
        status = app.screen.query_one("#import-status", Static)
        assert "no such file" in str(status.render())
        # importing over an existing product without "replace" is refused with the reason
        with Store.open(demo) as store:
            source = store.info()["source"]
        assert app.current_mode == "products"
        app.screen.query_one("#import-name", Input).value = demo
        field.value = str(AS1)
        await pilot.press("enter")
        await wait_until(pilot, lambda: "already exists" in str(status.render()), timeout=60)
        assert any("already exists" in n for n in notifications(app))
        with Store.open(demo) as store:
            assert store.info()["source"] == source and store.info()["parts"] == 30


@sync
async def test_open_product_with_enter_and_switch_screens(projects, demo):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("enter")
        assert app.current_mode == "parts" and app.store.name == demo
        for key, mode in (("3", "runs"), ("4", "review"), ("1", "products"), ("2", "parts")):
            await pilot.press(key)
            assert app.current_mode == mode
            if mode == "products":  # the open product is marked
                table = app.screen.query_one("#products", DataTable)
                assert str(table.get_row_at(0)[0]) == f"● {demo}"
        await pilot.press("question_mark")
        assert type(app.screen).__name__ == "HelpScreen"
        await pilot.press("escape")
        assert app.current_mode == "parts" and type(app.screen).__name__ == "PartsScreen"


@sync
async def test_unknown_product_at_launch_is_a_notification(projects):
    app = DspApp(product="nope")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert app.current_mode == "products"
        assert any("unknown product 'nope'" in n for n in notifications(app))


@sync
async def test_directory_browser_fills_the_import_path(projects):
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        field = app.screen.query_one("#import-path", Input)
        field.value = str(AS1.parent) + "/"
        await pilot.press("o")
        await wait_until(pilot, lambda: type(app.screen).__name__ == "BrowseScreen")
        browser = app.screen
        tree = browser.query_one("#browse-tree")
        await wait_until(pilot, lambda: len(tree.root.children) > 0)
        names = [node.data.path.name for node in tree.root.children]
        assert AS1.name in names and all(not n.startswith(".") for n in names)
        assert all(
            n.lower().endswith((".stp", ".step", ".glb", ".gltf", ".obj", ".stl"))
            or (AS1.parent / n).is_dir()
            for n in names
        )
        tree.move_cursor(tree.root.children[names.index(AS1.name)])
        await pilot.press("enter")
        await wait_until(pilot, lambda: type(app.screen).__name__ == "ProductsScreen")
        # the browser walks real folders: compare resolved paths (../shared may be a link)
        assert Path(field.value).resolve() == AS1.resolve() and app.focused is field


@sync
async def test_a_damaged_store_is_listed_with_its_problem_and_not_opened(projects):
    (projects / "broken.dsp").write_bytes(b"not a database at all")
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        table = app.screen.query_one("#products", DataTable)
        assert table.row_count == 1
        assert "not a dspstudio store" in str(table.get_row_at(0)[4])
        await pilot.press("enter")
        assert app.current_mode == "products" and app.store is None
        assert any("not a dspstudio store" in n for n in notifications(app))
        await pilot.press("2", "t", "b")  # no product: the keys tell what to do, nothing breaks
        assert any("no product open" in n for n in notifications(app))


@sync
async def test_the_highlight_stays_on_the_product_looked_at_after_a_dialog(projects, demo):
    # the open product is the demo; after a copy the highlight is on the copy, and after a
    # dialog cancelled with escape it stays where it was: the next key acts on that product
    from dspstudio.tui.screens.confirm import NameScreen

    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("1")
        table = app.screen.query_one("#products", DataTable)
        await wait_until(pilot, lambda: table.row_count == 1)

        def highlighted() -> str:
            return table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value

        await pilot.press("c")
        await wait_until(pilot, lambda: isinstance(app.screen, NameScreen))
        await pilot.press("enter")  # the proposed name, demo-copy
        await wait_until(pilot, lambda: table.row_count == 2)
        assert highlighted() == f"{demo}-copy"
        await pilot.press("e")  # rename: the dialog is about the copy, cancelled
        await wait_until(pilot, lambda: isinstance(app.screen, NameScreen))
        assert f"{demo}-copy" in str(app.screen.query_one("Static").render())
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, NameScreen))
        app.screen.refresh_products()  # as the screen does when it comes back
        await pilot.pause()
        assert highlighted() == f"{demo}-copy" and app.store.name == demo


@sync
async def test_import_warnings_are_one_toast_and_listed_below_the_form(projects):
    """runout_unklicky imports with ten warnings: one toast says the first and how many more,
    the form's status lists them all, in the TUI's words (keys, not CLI commands)."""
    from tests.conftest import ASSEMBLIES

    source = ASSEMBLIES / "corpus" / "runout_unklicky.step"
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("n")
        app.screen.query_one("#import-path", Input).value = str(source)
        await pilot.press("enter")
        await wait_until(pilot, lambda: app.current_mode == "parts", timeout=120)
        toasts = [n for n in app._notifications if "import warning" in (n.title or "")]
        assert len(toasts) == 1 and "more below the form" in toasts[0].message
        await pilot.press("1")
        await wait_until(pilot, lambda: app.current_mode == "products")
        status = str(app.screen.query_one("#import-status", Static).render())
        assert status.count("\n") >= 9 and "dspstudio report" not in status


@sync
async def test_a_long_source_path_shows_its_file_name_at_80_columns(projects, tmp_path):
    import shutil

    from dspstudio.pipeline.product import import_file
    from dspstudio.tui.screens.products import SOURCE_WIDTH

    deep = tmp_path / "customer files" / "2026" / "returns" / "line 4" / "gearbox housing rev B"
    deep.mkdir(parents=True)
    source = shutil.copy(AS1, deep / "as1-oc-214.stp")
    import_file(source, name="as1", projects_dir=projects)
    app = DspApp()
    async with app.run_test(size=(80, 24)) as pilot:
        table = app.screen.query_one("#products", DataTable)
        await wait_until(pilot, lambda: table.row_count == 1)
        shown = str(table.get_row_at(0)[4])
        assert shown.startswith("…/") and shown.endswith("/as1-oc-214.stp")
        assert len(shown) <= SOURCE_WIDTH
        width = sum(c.get_render_width(table) for c in table.columns.values())
        assert width <= table.size.width  # every column shows whole
