"""What blocks a part: its six directions and the parts in the way of each; the operator overrides
one entry (enter) when the model is wrong about a contact."""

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


class BlocksScreen(ModalScreen[None]):
    """Per direction, the parts that keep one part in place; enter overrides the highlighted one."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close"),
        Binding("o", "toggle_override", "Override",
                tooltip="Mark the highlighted entry free (or clear its override); also enter"),
    ]

    def __init__(self, path: str, part_id: int) -> None:
        super().__init__()
        self.path, self.part = path, str(part_id)  # an id: names may hold glob characters
        self.rows: list[dict] = []

    def compose(self) -> ComposeResult:
        with Vertical(id="blocks-box"):
            yield Static("", id="blocks-head")
            yield DataTable(id="blockers", cursor_type="row", zebra_stripes=True)
            yield Static("enter or o: override the highlighted entry (free / clear), escape: close",
                         id="blocks-keys")

    def on_mount(self) -> None:
        table = self.query_one("#blockers", DataTable)
        for col in ("dir", "blocked by", "computed", "now", "override"):
            table.add_column(col, key=col)
        self.load()

    @work(thread=True, exclusive=True, group="blocks")
    def load(self) -> None:
        from dspstudio.pipeline.overrides import blocks

        try:
            with Store.open(self.path) as store:
                b = blocks(store, self.part)
        except DspError as exc:
            self.app.call_from_thread(self.show_error, str(exc))
            return
        self.app.call_from_thread(self.show, b.as_dict())

    def show_error(self, text: str) -> None:
        self.query_one("#blocks-head", Static).update(f"[red]{escape(text)}[/]")

    def show(self, b: dict) -> None:
        free = ", ".join(b["free_directions"]) or "no direction"
        stale = "  [red](matrices stale: press a on the runs screen)[/]" if b["stale"] else ""
        self.query_one("#blocks-head", Static).update(
            f"[b]{escape(b['name'])}[/] can leave along: {free}{stale}")
        table = self.query_one("#blockers", DataTable)
        keep = table.cursor_row
        table.clear()
        self.rows = []
        for d, blockers in b["directions"].items():
            if not blockers:
                table.add_row(d, "-", "", "free", "")
                self.rows.append({"direction": d})
            for x in blockers:
                o = x["override"]
                table.add_row(d, escape(x["name"]), "free" if x["computed_free"] else "blocked",
                              "free" if x["free"] else "blocked",
                              escape(o["reason"] or "override") if o else "")
                self.rows.append({"direction": d, **x})
        if self.rows:
            table.move_cursor(row=min(keep, len(self.rows) - 1))

    def action_toggle_override(self) -> None:
        table = self.query_one("#blockers", DataTable)
        if not self.rows or table.cursor_row >= len(self.rows):
            return
        row = self.rows[table.cursor_row]
        if "name" in row:
            self.toggle(row)

    @work(thread=True, exclusive=True, group="blocks")
    def toggle(self, row: dict) -> None:
        from dspstudio.pipeline.overrides import blocks, clear_overrides, set_override

        try:
            with Store.open(self.path) as store:
                if row["override"]:
                    o = row["override"]
                    clear_overrides(store, o["part"], o["other"], o["direction"])
                else:
                    set_override(store, self.part, str(row["id"]), row["direction"], True,
                                 "set in the TUI")
                b = blocks(store, self.part)
        except DspError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="error", timeout=10)
            return
        self.app.call_from_thread(self.show, b.as_dict())

    @on(DataTable.RowSelected, "#blockers")
    def _selected(self) -> None:
        self.action_toggle_override()

    def action_dismiss(self) -> None:
        self.dismiss(None)
