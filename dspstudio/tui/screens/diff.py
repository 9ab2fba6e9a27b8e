"""Two plan runs step by step, side by side: the part, agent, tool and direction of each step,
with the steps that differ marked."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Static

from dspstudio.pipeline.results import PlanRun
from dspstudio.tui.widgets.common import RowTable

FIELDS = ("name", "agent", "tool", "direction")


def step_diff(a: list[dict], b: list[dict]) -> list[dict]:
    """One row per step position: both runs' steps there (None past a run's end) and what differs.

    a, b : the "steps" of two plan summaries (part, name, agent, tool, direction, ...)
    Returns [{"step": 1-based, "a": step | None, "b": step | None, "differs": [field, ...]}].
    """
    rows = []
    for k in range(max(len(a), len(b))):
        sa = a[k] if k < len(a) else None
        sb = b[k] if k < len(b) else None
        if sa is None or sb is None:
            differs = ["step"]
        elif sa["part"] != sb["part"]:
            differs = ["part"]
        else:
            differs = [f for f in FIELDS[1:] if sa.get(f) != sb.get(f)]
        rows.append({"step": k + 1, "a": sa, "b": sb, "differs": differs})
    return rows


def _cells(step: dict | None, differs: list[str]) -> list[Text]:
    if step is None:
        return [Text("-")] * len(FIELDS)
    style = "bold yellow"
    whole = "part" in differs or "step" in differs
    return [
        Text(str(step.get(f) or "-"), style=style if whole or f in differs else "")
        for f in FIELDS
    ]


class RunDiffScreen(ModalScreen[None]):
    """The steps of two plan runs side by side; a `≠` marks a step that differs."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close"),
        Binding("n", "next_difference", "Next difference",
                tooltip="Move to the next step that differs"),
    ]

    def __init__(self, a: PlanRun, b: PlanRun) -> None:
        super().__init__()
        self.a, self.b = a, b
        self.rows = step_diff(a.steps, b.steps)

    def compose(self) -> ComposeResult:
        differ = sum(bool(r["differs"]) for r in self.rows)
        with Vertical(id="diff-box"):
            yield Static(
                f"[b]run {self.a.id}[/] (left) vs [b]run {self.b.id}[/] (right): {differ} of "
                f"{len(self.rows)} steps differ, marked ≠ and in yellow. n: next difference, "
                "escape: close",
                id="diff-head",
            )
            yield RowTable(id="diff", cursor_type="row", zebra_stripes=True)

    def on_mount(self) -> None:
        table = self.query_one("#diff", RowTable)
        table.add_column("step", key="step")
        table.add_column("", key="mark")
        for side in (self.a.id, self.b.id):
            for f in FIELDS:
                label = "part" if f == "name" else f
                table.add_column(f"{label} ({side})" if f == "name" else label, key=f"{f}{side}")
        for r in self.rows:
            mark = Text("≠", style="bold yellow") if r["differs"] else Text("")
            table.add_row(str(r["step"]), mark, *_cells(r["a"], r["differs"]),
                          *_cells(r["b"], r["differs"]), key=str(r["step"]))  # fmt: skip
        table.focus()

    def action_next_difference(self) -> None:
        table = self.query_one("#diff", RowTable)
        start = table.cursor_row + 1
        for k in list(range(start, len(self.rows))) + list(range(0, start)):
            if self.rows[k]["differs"]:
                table.move_cursor(row=k)
                return
        self.notify("the two runs have the same steps")
