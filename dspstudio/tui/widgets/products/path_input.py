"""The import path field: completion of file and folder names, and validation of the path."""

from __future__ import annotations

import os
from pathlib import Path

from textual.suggester import Suggester
from textual.validation import ValidationResult, Validator

from dspstudio.tui.settings import DEFAULTS


def complete_path(value: str, limit: int = DEFAULTS.path_suggestions) -> str | None:
    """The first existing path that extends `value` (folders end with /), or None.

    CAD files and folders are offered; other files are skipped. `~` is kept as typed.
    """
    from dspstudio.core.cad import SUPPORTED

    if not value:
        return None
    expanded = os.path.expanduser(value)
    folder, stem = os.path.split(expanded)
    try:
        entries = sorted(os.scandir(folder or "."), key=lambda e: e.name)[:limit]
    except OSError:
        return None
    for entry in entries:
        if not entry.name.startswith(stem) or entry.name == stem and not entry.is_dir():
            continue
        if entry.name.startswith(".") and not stem.startswith("."):
            continue
        is_dir = entry.is_dir()
        if not is_dir and Path(entry.name).suffix.lower() not in SUPPORTED:
            continue
        completed = entry.name + ("/" if is_dir else "")
        if completed == stem:
            continue
        return value[: len(value) - len(stem)] + completed
    return None


def check_cad_path(value: str) -> str | None:
    """Why `value` cannot be imported (one line), or None when it looks importable."""
    from dspstudio.core.cad import MESH_SUFFIXES, SUPPORTED

    if not value.strip():
        return "type the path of a CAD file or a folder of OBJ/STL files"
    path = Path(os.path.expanduser(value.strip()))
    if not path.exists():
        return f"no such file or folder: {path}"
    if path.is_dir():
        if not any(p.suffix.lower() in MESH_SUFFIXES for p in path.iterdir()):
            return f"{path} holds no OBJ or STL files"
        return None
    if path.suffix.lower() not in SUPPORTED:
        return f"{path.name} is not a CAD file dspstudio reads; use {', '.join(SUPPORTED)}"
    if not os.access(path, os.R_OK):
        return f"{path} cannot be read (permissions)"
    return None


class PathSuggester(Suggester):
    """Suggests the completion of a path typed so far (accept it with the right arrow key)."""

    def __init__(self) -> None:
        super().__init__(use_cache=False, case_sensitive=True)

    async def get_suggestion(self, value: str) -> str | None:
        return complete_path(value)


class CadPathValidator(Validator):
    """A path is valid when it is an existing CAD file or a folder of OBJ/STL files."""

    def validate(self, value: str) -> ValidationResult:
        problem = check_cad_path(value)
        return self.failure(problem) if problem else self.success()
