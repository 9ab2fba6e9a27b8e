"""The export dialog: the human-worker guide (HTML or Markdown) and the plan JSON of a run."""

from __future__ import annotations

import os
from pathlib import Path

from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label, ProgressBar, Static

from dspstudio.errors import DspError
from dspstudio.progress import Cancelled
from dspstudio.store import Store
from dspstudio.tui.messages import RunFailed, RunFinished, RunProgressed
from dspstudio.tui.words import said, tui_words


class ExportScreen(ModalScreen[str | None]):
    """Write the guide (FILE.html or FILE.md) and, optionally, the plan JSON."""

    BINDINGS = [Binding("escape", "close", "Close")]

    def __init__(
        self,
        store_path: Path,
        run_id: int | None,
        sequence: list[int] | None = None,
        title: str | None = None,
    ) -> None:
        super().__init__()
        self.store_path = Path(store_path)
        self.run_id = run_id
        self.sequence = sequence  # an alternative of the run, instead of its best plan
        self.title = title
        self.busy = False

    def compose(self) -> ComposeResult:
        stem = self.store_path.stem
        which = self.title or (
            f"the best plan of run {self.run_id}" if self.run_id else "the latest plan run"
        )
        with Vertical(id="export-box"):
            yield Label(f"Export {which} of {stem}", classes="section-title")
            yield Label("guide (FILE.html, or FILE.md with images beside it; empty: none)")
            yield Input(str(Path.cwd() / f"{stem}-guide.html"), id="export-guide")
            yield Label("plan JSON (optional)")
            yield Input("", placeholder="FILE.json", id="export-json")
            yield Label("robot trajectories as ROS 2 messages, MCAP (optional)")
            yield Input("", placeholder="FILE.mcap", id="export-mcap")
            yield ProgressBar(total=1, id="export-progress", show_eta=False)
            yield Static("enter writes the files; escape closes", id="export-status")

    @on(Input.Submitted)
    def _submitted(self) -> None:
        if self.busy:
            return
        paths = [
            os.path.expanduser(v) if v else None
            for v in (
                self.query_one(f"#export-{k}", Input).value.strip()
                for k in ("guide", "json", "mcap")
            )
        ]
        if not any(paths):
            self.query_one("#export-status", Static).update(
                "[red]give a guide, JSON or MCAP path[/]"
            )
            return
        self.busy = True
        self.query_one("#export-status", Static).update("writing ...")
        self.export(*paths)

    @work(thread=True, exclusive=True, group="export")
    def export(self, guide: str | None, json_path: str | None, mcap: str | None = None) -> None:
        """Render and write in a thread; posts plain-data messages."""
        from dspstudio.pipeline.export import export_plan

        stopping = self.app.stopping

        def progress(done: int, total: int, message: str = "") -> None:
            if stopping.is_set():
                raise Cancelled()
            self.post_message(RunProgressed("export", int(done), int(total), str(message)))

        try:
            with Store.open(self.store_path) as store:
                summary = export_plan(
                    store,
                    self.run_id,
                    json_path=json_path,
                    guide_path=guide,
                    mcap_path=mcap,
                    progress=progress,
                    sequence=self.sequence,
                )
        except DspError as exc:
            self.post_message(RunFailed("export", said(exc)))
            return
        text = escape(summary.describe()) + "".join(
            f"\n[yellow]warning: {escape(tui_words(w))}[/]" for w in summary.warnings
        )
        self.post_message(RunFinished("export", text, summary.run))

    def on_run_progressed(self, message: RunProgressed) -> None:
        self.query_one("#export-progress", ProgressBar).update(
            total=max(message.total, 1), progress=message.done
        )

    def on_run_finished(self, message: RunFinished) -> None:
        self.busy = False
        self.query_one("#export-status", Static).update(f"[green]{message.summary}[/]")
        warned = "warning:" in message.summary
        self.notify(
            message.summary.split("\n")[0] + (" (with warnings: see the dialog)" if warned else ""),
            title="exported",
            severity="warning" if warned else "information",
        )

    def on_run_failed(self, message: RunFailed) -> None:
        self.busy = False
        error = tui_words(message.error)
        self.query_one("#export-status", Static).update(f"[red]{escape(error)}[/]")

    def action_close(self) -> None:
        self.dismiss(None)
