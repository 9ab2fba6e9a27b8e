"""A way out of a deadlock: the suggestions of `dspstudio suggest`, one key to apply one."""

from __future__ import annotations

from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import DataTable, Static

from dspstudio.errors import DspError
from dspstudio.store import Store
from dspstudio.tui.words import tui_words


class SuggestScreen(ModalScreen[bool]):
    """Lists the verified suggestions; enter applies the highlighted one (then analyses again and
    checks it). Dismissed with True when one was applied."""

    BINDINGS = [
        Binding("escape", "close", "Close"),
        Binding("y", "apply", "Apply", tooltip="Apply the highlighted suggestion; also enter"),
    ]

    def __init__(self, path: str) -> None:
        super().__init__()
        self.path = path
        self.views: list[dict] = []
        self.applied = False
        self.busy = False

    def compose(self) -> ComposeResult:
        with Vertical(id="suggest-box"):
            yield Static("looking for the fewest edits that unlock the product ...",
                         id="suggest-head")
            yield DataTable(id="suggestions", cursor_type="row", zebra_stripes=True)
            yield Static("", id="suggest-detail")
            yield Static("enter or y: apply the highlighted suggestion, escape: close",
                         id="suggest-keys")

    def on_mount(self) -> None:
        table = self.query_one("#suggestions", DataTable)
        for col in ("#", "what to do", "parts"):
            table.add_column(col, key=col)
        self.busy = True
        self.load()

    @work(thread=True, exclusive=True, group="suggest")
    def load(self) -> None:
        from dspstudio.pipeline.suggest import nothing_found, suggestions

        head = self.query_one("#suggest-head", Static)

        def progress(done: int, total: int, message: str = "") -> None:
            self.app.call_from_thread(head.update, "looking for the fewest edits that unlock "
                                      f"the product: {escape(message)}")

        try:
            with Store.open(self.path) as store:
                found = suggestions(store, progress=progress)
                views = [v.as_dict() for v in found]
                why = "" if views else nothing_found(store, found)
        except DspError as exc:
            self.app.call_from_thread(self.show_text, f"[red]{escape(tui_words(exc))}[/]")
            return
        early = (f"; stopped early: the time limit ended the search after {found.tried:,} "
                 "edit sets, others may exist" if found.stopped_early else "")
        self.app.call_from_thread(self.show, views, early, why)

    def show_text(self, text: str) -> None:
        self.busy = False
        self.query_one("#suggest-head", Static).update(text)

    def show(self, views: list[dict], early: str = "", why: str = "") -> None:
        self.busy = False
        self.views = views
        table = self.query_one("#suggestions", DataTable)
        table.clear()
        head = self.query_one("#suggest-head", Static)
        if not views:
            head.update(escape(tui_words(why)) if why else "nothing to unlock")
            return
        head.update(f"{len(views)} way(s) out, each checked (an available sequence exists "
                    f"after it); fewest parts first{early}")
        for v in views:
            parts = {a["name"] for a in v["actions"]} | {a.get("other_name") for a in
                                                         v["actions"] if a.get("other_name")}
            table.add_row(str(v["number"]), escape("; ".join(a["text"] for a in v["actions"])),
                          str(len(parts)), key=str(v["number"]))
        self.show_detail()

    @on(DataTable.RowHighlighted, "#suggestions")
    def show_detail(self) -> None:
        table = self.query_one("#suggestions", DataTable)
        if not self.views or table.cursor_row >= len(self.views):
            return
        v = self.views[table.cursor_row]
        lines = [f"{escape(a['text'])}: {escape(a['why'])}" for a in v["actions"]]
        lines.append(f"then available, e.g. {escape(', '.join(v['names']))}")
        self.query_one("#suggest-detail", Static).update("\n".join(lines))

    @on(DataTable.RowSelected, "#suggestions")
    def _selected(self) -> None:
        self.action_apply()

    def action_apply(self) -> None:
        table = self.query_one("#suggestions", DataTable)
        if self.busy or not self.views or table.cursor_row >= len(self.views):
            return
        self.busy = True
        number = self.views[table.cursor_row]["number"]
        self.query_one("#suggest-head", Static).update(
            f"applying suggestion {number}, analysing again and checking ...")
        self.apply(number)

    @work(thread=True, exclusive=True, group="suggest")
    def apply(self, number: int) -> None:
        from dspstudio.pipeline.planning import after_apply
        from dspstudio.pipeline.suggest import apply_suggestion

        try:
            with Store.open(self.path) as store:
                view = apply_suggestion(store, number)
                outcome = after_apply(store, view)
        except DspError as exc:
            self.app.call_from_thread(self.show_text, f"[red]{escape(tui_words(exc))}[/]")
            return
        self.applied = True
        text = f"applied suggestion {number}\n" + "\n".join(
            escape(tui_words(line)) for line in outcome["lines"]) + "\npress escape, then p to plan"
        self.app.call_from_thread(self.show_text, text)

    def action_close(self) -> None:
        self.dismiss(self.applied)
