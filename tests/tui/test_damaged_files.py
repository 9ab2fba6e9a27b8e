"""Damaged STEP files through the TUI import form: an error shown, or warnings; the app lives on."""

import pytest
from textual.widgets import DataTable, Input, Static

from dspstudio.tui.app import DspApp
from tests.cli.test_damaged_files import FULL, mutants, names_what_is_missing
from tests.tui.conftest import SIZE, sync, wait_until

# from the CLI fuzz test's seeded set: a reader crash, parts dropped, a damaged file read whole
PICKED = (7, 29, 12)


def notices(app, severity: str) -> list[str]:
    return [n.message for n in app._notifications if n.severity == severity]


async def import_in_form(projects, path, original, what) -> str:
    """Import `path` through the products screen's form; asserts on what is shown, returns the
    outcome's kind: crash or error (refused), fewer (parts dropped and named) or read."""
    app = DspApp()
    label = f"{path.name} ({original.name}, {what})"
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("n")
        app.screen.query_one("#import-path", Input).value = str(path)
        await pilot.press("enter")
        status = app.screen.query_one("#import-status", Static)
        await wait_until(pilot, lambda: app.current_mode == "parts" or notices(app, "error"),
                         timeout=60)
        if app.current_mode == "products":  # refused: one line in the form and a notice
            error = str(status.render())
            assert "\n" not in error.strip() and "cannot read" in error, label
            assert not (projects / f"{path.stem}.dsp").exists(), label
            outcome = "crash" if "crashed (signal" in error else "error"
        else:
            parts = app.screen.query_one("#parts", DataTable).row_count
            warned = notices(app, "warning")
            if parts < FULL[original]:
                assert any(names_what_is_missing(w) for w in warned), (label, warned)
                outcome = "fewer"
            else:
                assert any("is damaged" in w for w in warned), (label, warned)
                outcome = "read"
    assert app.return_code in (None, 0), label  # the app ran on and quit normally
    return outcome


@pytest.mark.usefixtures("step_cache")  # every file read by the reader, as in a first import
@sync
async def test_damaged_step_files_through_the_import_form(projects, tmp_path):
    chosen = [m for k, m in enumerate(mutants(tmp_path, max(PICKED) + 1)) if k in PICKED]
    outcomes = [await import_in_form(projects, *mutant) for mutant in chosen]
    assert outcomes == ["crash", "read", "fewer"], outcomes
