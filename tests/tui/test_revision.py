"""Design revisions in the TUI: the Products screen's diff (v), and an earlier revision's plan
still readable on Review and Runs, flagged with its revision."""

from textual.widgets import DataTable, Static

from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from tests.cli.test_revision import _as1_revised
from tests.tui.conftest import SIZE, notifications, sync, wait_until


def _revise(projects, name: str) -> None:
    """Re-import AS1 with bolt_1 moved and the rod removed (revision 2)."""
    from dspstudio.pipeline.product import import_assembly

    with Store.open(name, projects) as store:
        import_assembly(_as1_revised(store), projects_dir=projects, force=True)
        assert store.revision() == 2


@sync
async def test_products_v_shows_the_diff_of_the_highlighted_product(projects, planned_as1):
    _revise(projects, planned_as1)
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        assert app.current_mode == "products"
        await pilot.press("v")
        dialog = app.screen
        assert type(dialog).__name__ == "RevisionDiffScreen"
        await wait_until(pilot, lambda: dialog.result is not None)
        text = "\n".join(dialog.lines)
        assert "as1 is at revision 2" in text
        assert "1 removed, 1 changed" in text
        assert "removed: rod" in text and "changed: bolt_1" in text
        assert "its steps on changed or removed parts: rod, bolt_1" in text
        assert "planned on revision 1" in text and "dspstudio analyze -p as1" in text
        assert "removed: rod" in str(dialog.query_one("#revision-text", Static).render())
        await pilot.press("escape")
        assert type(app.screen).__name__ == "ProductsScreen"
        assert app.store is None  # looking opened nothing


@sync
async def test_an_earlier_revisions_plan_reads_on_review_and_runs(projects, planned_as1):
    with Store.open(planned_as1, projects) as store:
        planned = store.load_run(kind="plan")
    _revise(projects, planned_as1)
    app = DspApp(product=planned_as1)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        review = app.screen
        head = str(review.query_one("#review-head", Static).render())
        assert "REVISION 1" in head and "now at revision 2" in head
        assert "changed bolt_1; removed rod" in " ".join(head.split())
        steps = review.query_one("#steps", DataTable)
        names = [str(steps.get_row_at(i)[2]) for i in range(steps.row_count)]
        assert names == planned.summary["names"] and "rod" in names
        runs = review.query_one("#runs", DataTable)
        assert str(runs.get_row_at(0)[-1]) == "rev 1"
        await pilot.press("v")  # its picture would draw the present parts: refused
        assert type(app.screen).__name__ == "ReviewScreen"
        assert any("planned on revision 1" in n for n in notifications(app))
        await pilot.press("3")
        results = str(app.screen.query_one("#run-results", Static).render())
        assert "planned on revision 1" in " ".join(results.split())
