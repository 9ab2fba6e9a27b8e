"""The threaded joints of the open product: which fastener holds which part, and the operator's
edits (a adds one the geometry missed, c marks a nut captive or not, r removes a joint the
geometry suggested wrongly)."""

from __future__ import annotations

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import DataTable, Static

from dspstudio.errors import DspError
from dspstudio.store import Store

KIND_WORDS = {"nut": "nut on it", "hole": "screwed into", "washer": "washer under"}


class JointsScreen(ModalScreen[None]):
    """Every joint found by `analyze` (and added by the operator); edits are kept across
    analyses and mark plans stale."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close"),
        Binding("c", "captive", "Captive",
                tooltip="Mark the highlighted joint's nut captive (held in a pocket), or not"),
        Binding("r", "remove", "Remove", tooltip="Remove the highlighted joint"),
        Binding("a", "add", "Add",
                tooltip="Add a joint: the fastener and the part it holds, by id or name"),
    ]

    def __init__(self, path: str) -> None:
        super().__init__()
        self.path = path
        self.joints: list[dict] = []

    def compose(self) -> ComposeResult:
        with Vertical(id="joints-box"):
            yield Static("", id="joints-head")
            yield DataTable(id="joints", cursor_type="row", zebra_stripes=True)
            yield Static("a: add a joint, c: nut captive or not, r: remove the joint, "
                         "escape: close", id="joints-keys")

    def on_mount(self) -> None:
        table = self.query_one("#joints", DataTable)
        for col in ("fastener", "joint", "part", "leaves along", "captive", "from"):
            table.add_column(col, key=col)
        self.edit(None)

    @work(thread=True, exclusive=True, group="joints")
    def edit(self, change: tuple[str, str | None, str] | None) -> None:
        from dspstudio.pipeline.joints import edit_joint, list_joints

        try:
            with Store.open(self.path) as store:
                if change is not None:
                    edit_joint(store, *change)
                joints = list_joints(store)
        except DspError as exc:
            self.app.call_from_thread(self.show_error, str(exc))
            return
        self.app.call_from_thread(self.show, joints)

    def show_error(self, text: str) -> None:
        self.query_one("#joints-head", Static).update(f"[red]{escape(text)}[/]")

    def show(self, joints: list[dict]) -> None:
        self.joints = joints
        table = self.query_one("#joints", DataTable)
        keep = table.cursor_row
        table.clear()
        for j in joints:
            table.add_row(escape(j["fastener_name"]), KIND_WORDS.get(j["kind"], j["kind"]),
                          escape(j["other_name"]), j.get("direction") or "-",
                          "yes" if j.get("captive") else "",
                          "operator" if j.get("source") == "operator" else "geometry")
        self.query_one("#joints-head", Static).update(
            f"{len(joints)} threaded joint(s): a bolt waits for its nut, a screw turns out head "
            "first" if joints else "no threaded joints (analyze first, or add one with a)")
        if joints:
            table.move_cursor(row=min(keep, len(joints) - 1))

    def highlighted(self) -> dict | None:
        table = self.query_one("#joints", DataTable)
        if not self.joints or table.cursor_row >= len(self.joints):
            return None
        return self.joints[table.cursor_row]

    def action_captive(self) -> None:
        j = self.highlighted()
        if j is None:
            return
        if j["kind"] != "nut":
            self.notify("only the nut of a bolt-and-nut joint can be captive", severity="warning")
            return
        self.edit(("not-captive" if j.get("captive") else "captive", None, str(j["other"])))

    def action_remove(self) -> None:
        j = self.highlighted()
        if j is not None:
            self.edit(("remove", str(j["fastener"]), str(j["other"])))

    def action_add(self) -> None:
        from dspstudio.tui.screens.confirm import TextScreen

        self.app.push_screen(
            TextScreen("Add a threaded joint: the fastener (a bolt or a screw), then the part it "
                       "holds (its nut, or the part it is screwed into), by id or name, "
                       "separated by a comma", hint="e.g. bolt_5, nut_7"),
            self._joint_typed)

    def _joint_typed(self, text: str | None) -> None:
        if text is None:
            return
        words = [w.strip() for w in text.split(",") if w.strip()]
        if len(words) != 2:
            self.notify("give two parts, the fastener and the part it holds, separated by a "
                        "comma", severity="error")
            return
        self.edit(("add", words[0], words[1]))

    def action_dismiss(self) -> None:
        self.dismiss(None)
