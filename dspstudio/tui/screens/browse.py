"""A directory browser to pick the CAD file (or OBJ/STL folder) to import."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import DirectoryTree, Footer, Label


class CadTree(DirectoryTree):
    """Folders and the CAD files dspstudio reads; hidden entries left out."""

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        from dspstudio.core.cad import SUPPORTED

        return [
            p
            for p in paths
            if not p.name.startswith(".") and (p.is_dir() or p.suffix.lower() in SUPPORTED)
        ]


class BrowseScreen(ModalScreen[Path | None]):
    """Pick a file with enter, or the highlighted folder (of OBJ/STL files) with `u`."""

    BINDINGS = [
        Binding("escape", "cancel", "Cancel"),
        Binding("u", "use_folder", "Use folder", tooltip="Import the highlighted folder"),
        Binding("backspace", "up", "Parent folder", tooltip="Browse the folder above"),
    ]

    def __init__(self, start: Path) -> None:
        super().__init__()
        self.start = start if start.is_dir() else Path.cwd()

    def compose(self) -> ComposeResult:
        with Vertical(id="browse-box"):
            yield Label(f"Pick a CAD file in {self.start}", id="browse-title")
            yield CadTree(self.start, id="browse-tree")
            yield Footer(compact=True)

    def on_directory_tree_file_selected(self, event: DirectoryTree.FileSelected) -> None:
        event.stop()
        self.dismiss(Path(event.path))

    def action_use_folder(self) -> None:
        tree = self.query_one(CadTree)
        node = tree.cursor_node
        if node is not None and node.data is not None and Path(node.data.path).is_dir():
            self.dismiss(Path(node.data.path))
        else:
            self.notify("highlight a folder first", severity="warning")

    def action_up(self) -> None:
        tree = self.query_one(CadTree)
        parent = Path(tree.path).resolve().parent
        tree.path = parent
        self.query_one("#browse-title", Label).update(f"Pick a CAD file in {parent}")

    def action_cancel(self) -> None:
        self.dismiss(None)
