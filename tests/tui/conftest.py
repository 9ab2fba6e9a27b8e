"""Fixtures of the TUI tests: the demo product in a temp projects folder, app helpers."""

from __future__ import annotations

import pytest

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly

SIZE = (100, 30)


@pytest.fixture
def demo(projects):
    """The built-in demo product imported into the temp projects folder; returns its name."""
    summary = import_assembly(build_demo(), projects_dir=projects)
    return summary.name


async def wait_until(pilot, condition, timeout: float = 30.0, step: float = 0.05) -> None:
    """Let the app run until `condition()` holds (workers post their messages meanwhile)."""
    waited = 0.0
    while not condition():
        if waited > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {condition}")
        await pilot.pause(step)
        waited += step
    await pilot.pause()


def notifications(app) -> list[str]:
    """The text of every notification the app has shown (and not yet expired)."""
    return [n.message for n in app._notifications]


def sync(test):
    """Run an async Pilot test under asyncio.run (no async pytest plugin needed)."""
    import asyncio
    import functools

    @functools.wraps(test)
    def wrapper(*args, **kwargs):
        return asyncio.run(test(*args, **kwargs))

    return wrapper


PLAN_FORM = {"generations": "12", "iterations": "1", "population": "24", "seed": "3"}


@pytest.fixture(scope="session")
def planned_demo_file(tmp_path_factory):
    """A demo store analysed and planned once per session (small search), to copy from."""
    from dspstudio.core.sequence import PlanSettings
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.planning import plan
    from dspstudio.store import Store

    folder = tmp_path_factory.mktemp("planned")
    import_assembly(build_demo(), projects_dir=folder)
    with Store.open("demo", folder) as store:
        analyze(store, workers=1)
        for seed in (3, 4):
            plan(store, PlanSettings(**{k: int(v) for k, v in PLAN_FORM.items()} | {"seed": seed}))
        store.engine.dispose()
    import sqlite3

    con = sqlite3.connect(folder / "demo.dsp")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return folder / "demo.dsp"


@pytest.fixture
def planned_demo(projects, planned_demo_file):
    """The analysed and planned demo store in the temp projects folder; returns its name."""
    import shutil

    shutil.copy(planned_demo_file, projects / "demo.dsp")
    return "demo"
