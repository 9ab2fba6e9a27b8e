"""Fixtures of the TUI tests: the demo product in a temp projects folder, app helpers."""

from __future__ import annotations

import pytest

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly

SIZE = (140, 44)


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
