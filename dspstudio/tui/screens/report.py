"""The import report view: the open product's CAD defects and what dspstudio did about them."""

from __future__ import annotations

from pathlib import Path

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Label, Static

from dspstudio.errors import DspError
from dspstudio.store import Store


class ReportScreen(ModalScreen[None]):
    """The stored import report of a product (`r` computes it again, with its label edits)."""

    DEFAULT_CSS = """
    ReportScreen { align: center middle; }
    #report-box { width: 90%; height: 85%; border: thick $accent; background: $surface;
                  padding: 0 1; }
    #report-keys { color: $text-muted; margin-top: 1; }
    """

    BINDINGS = [
        Binding("escape", "dismiss", "Close", tooltip="Close the report"),
        Binding("r", "refresh", "Refresh", tooltip="Compute the report again (and its ignores)"),
    ]

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = Path(path)
        self.lines: list[str] = []

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="report-box"):
            yield Label("Import report", classes="section-title")
            yield Static("reading the report ...", id="report-text")
            yield Static("escape close, r compute again; undo an ignore with `i` on the Parts "
                         "screen", id="report-keys")

    def on_mount(self) -> None:
        self.load(refresh=False)

    def action_refresh(self) -> None:
        self.query_one("#report-text", Static).update("computing the report ...")
        self.load(refresh=True)

    def action_dismiss(self) -> None:
        self.dismiss(None)

    @work(thread=True, exclusive=True)
    def load(self, refresh: bool) -> None:
        from dspstudio.pipeline.report import load_report, make_report, report_lines

        try:
            # a connection of its own, so the other screens see the report's label edits
            with Store.open(self.path) as store:
                report = make_report(store) if refresh else load_report(store)
            lines = report_lines(report)
        except DspError as exc:
            lines = [f"error: {exc}"]
        self.app.call_from_thread(self.show, lines)

    def show(self, lines: list[str]) -> None:
        self.lines = lines
        text = "\n".join(escape(x) for x in lines)
        self.query_one("#report-text", Static).update(text)
