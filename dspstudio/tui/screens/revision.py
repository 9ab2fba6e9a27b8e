"""The diff of a product (`dspstudio diff`): parts added, removed and changed since its last
analysis (a re-import of a revised file), and what that means for its latest plan."""

from __future__ import annotations

from pathlib import Path

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Label, Static

from dspstudio.advice import Advice
from dspstudio.errors import DspError
from dspstudio.store import Store
from dspstudio.tui.words import tui_words

STYLE = {"  added": "green", "  removed": "red", "  changed": "yellow",
         "  its steps on": "yellow", "  analyse and plan": "bold"}  # fmt: skip


def styled(line: str | Advice) -> str:
    """A line of the diff as markup: the parts added green, removed red, changed yellow."""
    line = tui_words(line)
    style = next((v for k, v in STYLE.items() if line.startswith(k)), None)
    return f"[{style}]{escape(line)}[/]" if style else escape(line)


class RevisionDiffScreen(ModalScreen[None]):
    """What changed in a product since its last analysis, computed in a thread."""

    DEFAULT_CSS = """
    RevisionDiffScreen { align: center middle; }
    #revision-box { width: 90%; height: 85%; border: thick $accent; background: $surface;
                    padding: 0 1; }
    #revision-keys { color: $text-muted; margin-top: 1; }
    """

    BINDINGS = [
        Binding("escape", "dismiss", "Close", tooltip="Close the diff"),
        Binding("r", "refresh", "Refresh", tooltip="Compare the product again"),
    ]

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = Path(path)
        self.result: dict | None = None
        self.lines: list[str] = []

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="revision-box"):
            yield Label(f"Changes of {self.path.stem} since its last analysis",
                        classes="section-title")
            yield Static("comparing the parts with the last analysis ...", id="revision-text")
            yield Static("escape close, r compare again; `dspstudio diff -p NAME` prints the "
                         "same", id="revision-keys")

    def on_mount(self) -> None:
        self.load()

    def action_refresh(self) -> None:
        self.query_one("#revision-text", Static).update("comparing ...")
        self.load()

    def action_dismiss(self) -> None:
        self.dismiss(None)

    @work(thread=True, exclusive=True)
    def load(self) -> None:
        """The diff on a connection of its own (it reads every part's mesh: in a thread)."""
        from dspstudio.pipeline.revision import diff

        try:
            with Store.open(self.path) as store:
                result = diff(store)
                result["revision_now"] = store.revision()
        except DspError as exc:
            result = {"lines": [f"error: {exc}"]}
        self.app.call_from_thread(self.show, result)

    def show(self, result: dict) -> None:
        self.result = result
        lines = list(result["lines"])
        if "revision_now" in result:
            lines.insert(0, f"{self.path.stem} is at revision {result['revision_now']}")
        self.lines = lines
        self.query_one("#revision-text", Static).update("\n".join(styled(x) for x in lines))
