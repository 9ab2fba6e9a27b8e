"""Shared fixtures: the real CAD files of ../shared/assemblies and a CLI runner on a temp store."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
ASSEMBLIES = Path(os.environ.get("DSP_SHARED", ROOT.parent / "shared")) / "assemblies"
AS1 = ASSEMBLIES / "as1-oc-214.stp"
TOOLPOST = ASSEMBLIES / "ToolPost.stp"


@pytest.fixture
def projects(tmp_path, monkeypatch) -> Path:
    """An empty projects folder, made the default through $DSP_PROJECTS."""
    folder = tmp_path / "projects"
    folder.mkdir()
    monkeypatch.setenv("DSP_PROJECTS", str(folder))
    return folder


class Cli:
    """Runs the real `dspstudio` typer app in-process, as a user would from the shell."""

    def __init__(self, projects: Path) -> None:
        from dspstudio.cli import app

        self.app = app
        self.projects = projects
        self.runner = CliRunner()

    def __call__(self, *args: str, ok: bool = True):
        result = self.runner.invoke(self.app, [str(a) for a in args],
                                    env={"DSP_PROJECTS": str(self.projects)})
        if ok and result.exit_code != 0:
            raise AssertionError(
                f"dspstudio {' '.join(map(str, args))} exited {result.exit_code}:\n"
                f"{result.output}\n{result.exception!r}"
            )
        return result


@pytest.fixture
def cli(projects) -> Cli:
    return Cli(projects)


def file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="session")
def shared_step_cache(tmp_path_factory) -> Path:
    """One tessellation cache for the session: the shared STEP files are read by OpenCASCADE
    once, as a user's re-imports are (a damaged copy has other bytes, so it is always read)."""
    return tmp_path_factory.mktemp("step-cache-shared")


@pytest.fixture(autouse=True)
def _step_cache_env(shared_step_cache, monkeypatch) -> None:
    monkeypatch.setenv("DSP_STEP_CACHE", str(shared_step_cache))


@pytest.fixture
def step_cache(tmp_path_factory, monkeypatch) -> Path:
    """A tessellation cache of this test's own: for tests of the cache itself, and of the reader
    on an unchanged file (its timeout), which must run the reader."""
    folder = tmp_path_factory.mktemp("step-cache")
    monkeypatch.setenv("DSP_STEP_CACHE", str(folder))
    return folder
