"""The import report in the TUI: `d` on the Parts screen opens it, `r` computes it again."""

import copy

import numpy as np
import trimesh
from textual.widgets import Static

from dspstudio.core.assembly import Part
from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly
from dspstudio.pipeline.report import make_report
from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.screens.report import ReportScreen
from tests.tui.conftest import SIZE, sync, wait_until


def flawed_demo(projects) -> str:
    """The demo with a part twice at the same place and an `Origin Cube` touching nothing."""
    assembly = build_demo()
    twin = copy.deepcopy(assembly.parts[5])
    twin.name, twin.path = twin.name + "_copy", twin.path + "_copy"
    cube = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    assembly.parts += [twin, Part("Origin Cube", "Origin Cube", np.asarray(cube.vertices),
                                  np.asarray(cube.faces, dtype=np.int64))]
    assembly.parts[-1].vertices = assembly.parts[-1].vertices - [0.0, 0.0, 0.5]
    import_assembly(assembly, projects_dir=projects)
    with Store.open(assembly.name, projects) as store:
        report = make_report(store)
    assert {f.kind for f in report.defects} == {"duplicate", "reference"}, report.findings
    return assembly.name


@sync
async def test_report_view_shows_defects_and_recomputes(projects):
    name = flawed_demo(projects)
    app = DspApp()
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("enter")
        assert app.current_mode == "parts"
        await pilot.press("d")
        await wait_until(pilot, lambda: isinstance(app.screen, ReportScreen)
                         and app.screen.lines)
        text = "\n".join(app.screen.lines)
        assert "is a copy of" in text and "'Origin Cube' is a reference body" in text
        assert f"dspstudio label -p {name} 'Origin Cube' --no-ignore" in text
        app.screen.lines = []
        await pilot.press("r")
        await wait_until(pilot, lambda: app.screen.lines)
        assert str(app.screen.query_one("#report-text", Static).render()).startswith(name)
        await pilot.press("escape")
        assert not isinstance(app.screen, ReportScreen)
