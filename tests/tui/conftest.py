"""Fixtures of the TUI tests: the demo product in a temp projects folder, app helpers."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly

SIZE = (100, 30)
SETTLE_S = 0.1  # the longest Pilot lets the app settle after a key or a pause (Textual: 1 s)


@pytest.fixture(autouse=True)
def _brief_settle(request, monkeypatch):
    """Cap Pilot's settle at SETTLE_S. After every key (twice) and every `pause()` Pilot waits
    until this process is idle, for up to 1 s; while a stage runs in the app's worker thread the
    process is never idle, so each key pressed then waited 2 s for nothing in particular: 40 %
    of the suite's time. Pilot still waits for every message a key queued (its wait for the
    screen), and the tests wait for what they check (`wait_until`), not for a settle.
    Snapshot tests keep Textual's own settle: their picture is taken after it, nothing waited."""
    if "snap_compare" in request.fixturenames:
        return
    from textual import _wait, app, pilot

    idle = _wait.wait_for_idle

    async def wait_for_idle(min_sleep: float = _wait.SLEEP_GRANULARITY, max_sleep: float = 1):
        await idle(min_sleep, min(max_sleep, SETTLE_S))

    monkeypatch.setattr(app, "wait_for_idle", wait_for_idle)  # raises if Textual renames it
    monkeypatch.setattr(pilot, "wait_for_idle", wait_for_idle)


@pytest.fixture(scope="session")
def demo_file(tmp_path_factory) -> Path:
    """The built-in demo product imported, with its tools decided (what the Parts screen does
    in a worker when it first shows a product), once per session, to copy from."""
    from dspstudio.pipeline.tools import load_tools
    from dspstudio.store import Store

    folder = tmp_path_factory.mktemp("demo")
    name = import_assembly(build_demo(), projects_dir=folder).name
    with Store.open(name, folder) as store:
        load_tools(store)
        store.engine.dispose()
    return _whole(folder / f"{name}.dsp")


@pytest.fixture
def demo(projects, demo_file):
    """The imported demo product in the temp projects folder; returns its name."""
    shutil.copy(demo_file, projects / demo_file.name)
    return demo_file.stem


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


def _planned_store(folder: Path, name: str, seeds: tuple[int, ...]) -> Path:
    """Analyse the product `name` in `folder` and plan it once per seed (small search)."""
    from dspstudio.core.plan_settings import PlanSettings
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.planning import plan
    from dspstudio.store import Store

    with Store.open(name, folder) as store:
        analyze(store, workers=1)
        for seed in seeds:
            plan(store, PlanSettings(**{k: int(v) for k, v in PLAN_FORM.items()} | {"seed": seed}))
        store.engine.dispose()
    return _whole(folder / f"{name}.dsp")


def _whole(path: Path) -> Path:
    """`path` with its WAL folded in, so the file can be copied alone."""
    import sqlite3

    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return path


@pytest.fixture(scope="session")
def planned_demo_file(tmp_path_factory) -> Path:
    """A demo store analysed and planned with seeds 3 and 4, once per session, to copy from."""
    folder = tmp_path_factory.mktemp("planned")
    import_assembly(build_demo(), projects_dir=folder)
    return _planned_store(folder, "demo", (3, 4))


@pytest.fixture
def planned_demo(projects, planned_demo_file):
    """The analysed and planned demo store in the temp projects folder; returns its name."""
    shutil.copy(planned_demo_file, projects / "demo.dsp")
    return "demo"


@pytest.fixture(scope="session")
def planned_as1_file(tmp_path_factory) -> Path:
    """The shared AS1 assembly analysed and planned once per session. The snapshots use it:
    a real CAD file that does not change, unlike the demo product, which evolves."""
    from dspstudio.pipeline.product import import_file, label_parts
    from dspstudio.store import Store
    from tests.conftest import AS1

    folder = tmp_path_factory.mktemp("planned-as1")
    import_file(AS1, name="as1", projects_dir=folder)
    with Store.open("as1", folder) as store:  # operator edits: a human step, a valued part
        label_parts(store, ["rod"], task="manual")
        label_parts(store, ["l-bracket_1"], value=True)
        label_parts(store, ["plate"], base=True)
    return _planned_store(folder, "as1", (3,))


@pytest.fixture
def planned_as1(projects, planned_as1_file):
    """The analysed and planned AS1 store in the temp projects folder; returns its name."""
    shutil.copy(planned_as1_file, projects / "as1.dsp")
    return "as1"


@pytest.fixture(scope="session")
def analysed_toolpost_file(tmp_path_factory) -> Path:
    """The shared ToolPost assembly imported as "tp" and analysed (not planned), once per
    session: its deadlock (the ring rides out with the body) is what the tests look at."""
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.product import import_file
    from dspstudio.store import Store
    from tests.conftest import TOOLPOST

    folder = tmp_path_factory.mktemp("analysed-toolpost")
    import_file(TOOLPOST, name="tp", projects_dir=folder)
    with Store.open("tp", folder) as store:
        analyze(store, workers=1)
        store.engine.dispose()
    return _whole(folder / "tp.dsp")


@pytest.fixture
def analysed_toolpost(projects, analysed_toolpost_file):
    """The analysed ToolPost store in the temp projects folder; returns its name."""
    shutil.copy(analysed_toolpost_file, projects / "tp.dsp")
    return "tp"
