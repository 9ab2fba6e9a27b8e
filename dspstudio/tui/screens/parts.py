"""The parts screen: the parts table with label edits by key, a filter and a top view."""

from __future__ import annotations

import threading
import traceback
from collections import deque

import numpy as np
from rich.markup import escape
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Header, Input, Label, Static

from dspstudio.core.robot.tools import DEFAULT_TOOLS, HUMAN, TOOL_NAMES
from dspstudio.core.tasks import TASKS
from dspstudio.errors import DspError
from dspstudio.store import Store
from dspstudio.tui.messages import EditNoted, LabelsSaved, ToolsAssigned
from dspstudio.tui.widgets.common import KeyBar, RowTable
from dspstudio.tui.widgets.parts.top_view import VIEWS, TopView

COLUMNS = ("id", "name", "task", "value", "base", "ignore", "flex", "tool", "source", "perm")
# short headers, so the table fits 80 columns; the legend is in the help (?) and below the table
HEADERS = {"value": "val", "ignore": "ign", "source": "from"}
LEGEND = "val value, ign ignore, flex flexible, perm permanent; from: where labels came from"


def tool_words(tool: str) -> str:
    """A tool in words: "E3 two-finger gripper, long fingers", "human worker"."""
    if tool == HUMAN:
        return "human worker"
    t = DEFAULT_TOOLS.get(tool)
    return f"{tool} {t.description}" if t else tool


def source_word(sources: dict) -> str:
    """One word for where a part's labels came from: operator if any edit, else the task's."""
    if "operator" in sources.values():
        return "operator"
    return sources.get("task", "default")


def mark(flag: bool) -> str:
    return "✓" if flag else ""


class PartsScreen(Screen):
    """The open product's parts and their labels."""

    TITLE = "Parts"
    AUTO_FOCUS = "#parts"
    HELP = (
        "The parts of the open product. Keys change the labels of the marked rows (`space` marks "
        "a row), or of the highlighted row when none is marked; each edit is saved at once as an "
        "operator edit, which wins over the name and inference. Only one part can be base. "
        "`o` cycles the tool override (bold in the table; the robot simulation must then run "
        "again). Type in the filter (`/`) to show only parts whose name contains the text. The "
        "view shows the product from above (`w` switches to the front and the side) with the "
        "highlighted part filled. Columns: val value (remove early), ign ignore (left out), flex "
        "flexible, perm permanent, from where the labels came from (name, inferred, operator, "
        "default). Tools: E1 gripper 85 mm, E2 gripper 50 mm, E3 gripper with long fingers, "
        "E4-E6 hex and socket wrenches (M3, M4, M6), E7 suction cup, human a worker. `home` and "
        "`end` go to the first and the last part. `u` undoes the latest label or override "
        "edit (also those made on the blocks screen or with the CLI: the store keeps the "
        "history), `y` redoes it."
    )
    BINDINGS = [
        Binding("t", "cycle_task", "Task", tooltip="Pick the task label from a list"),
        Binding("v", "toggle('value')", "Value", tooltip="Toggle value (remove early)"),
        Binding("b", "toggle_base", "Base", tooltip="Make the part the base (root), or clear it"),
        Binding("i", "toggle('ignore')", "Ignore", tooltip="Toggle ignore (left out of the plan)"),
        Binding("f", "toggle('flexible')", "Flexible", tooltip="Toggle flexible (deformable)"),
        Binding("p", "toggle('permanent')", "Permanent",
                tooltip="Toggle permanent (set in its host for good: an insert, a rivet)"),
        Binding(
            "o",
            "cycle_tool",
            "Tool",
            tooltip="Pick the tool override from a list: by rule, E1 .. E7, human",
        ),
        Binding("space", "mark", "Mark", tooltip="Mark the row for a label edit of several"),
        Binding("w", "next_view", "View", tooltip="Switch the view: top, front, side"),
        Binding("x", "blocks", "Blocks",
                tooltip="What blocks the part, per direction; override an entry there"),
        Binding("j", "joints", "Joints",
                tooltip="The threaded joints: mark a nut captive, remove a wrong joint"),
        Binding("slash", "filter", "Filter", key_display="/", tooltip="Filter parts by name"),
        Binding("u", "undo", "Undo", tooltip="Undo the latest label or override edit"),
        Binding("y", "redo", "Redo", tooltip="Redo the edit undone last"),
        Binding("d", "report", "Defects", show=False,
                tooltip="The import report: the CAD file's defects and what was done about them"),
        Binding(
            "escape",
            "clear_filter",
            "Clear filter",
            show=False,
            tooltip="Clear the filter and the marks",
        ),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict] = []
        self.tools: dict[int, str] = {}
        self.marked: set[int] = set()
        self.tool_inputs: dict[int, tuple] = {}
        self.tool_reasons: dict[int, str] = {}
        self.robot_found: dict[int, str] = {}  # what the last simulation found per part
        self.ready = False  # composed and mounted: store changes may reload it
        self.loaded_path = None
        # edits (labels, undo, redo) are saved in order by one worker at a time: `queued` holds
        # them, `unsaved` counts those not yet back, `pending` the label changes they make
        self.queued: deque[tuple] = deque()
        self.queue_lock = threading.Lock()
        self.saving = False  # a worker is draining the queue
        self.unsaved = 0
        self.pending: dict[int, dict] = {}

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="parts-body"):
            with Vertical(id="parts-left"):
                yield Input(placeholder="filter by name (/)", id="parts-filter")
                yield RowTable(id="parts", cursor_type="row", zebra_stripes=True)
                yield Static(LEGEND, id="parts-legend")
            with Vertical(id="parts-right"):
                yield Label(VIEWS["top"][2], id="view-title", classes="section-title")
                yield TopView(id="top-view")
                yield Static("", id="part-info")
        yield KeyBar()

    def on_mount(self) -> None:
        table = self.query_one("#parts", DataTable)
        for key in COLUMNS:
            table.add_column(HEADERS.get(key, key), key=key)
        self.ready = True
        self.reload()

    def on_screen_resume(self) -> None:
        self.store_changed()
        ids = getattr(self.app, "jump_to_parts", None)
        if ids:  # Review's j: the parts an explanation names, marked, the first highlighted
            self.app.jump_to_parts = None
            self.show_parts(ids)

    def show_parts(self, ids: list[int]) -> None:
        """Mark these parts (a label edit then applies to all of them) and highlight the first."""
        field = self.query_one("#parts-filter", Input)
        if field.value:
            field.value = ""  # a filter could hide them
        self.marked = {i for i in ids if any(r["id"] == i for r in self.rows)}
        self.fill_table()
        table = self.query_one("#parts", DataTable)
        keys = [int(k.value) for k in table.rows]
        if ids and ids[0] in keys:
            table.move_cursor(row=keys.index(ids[0]))
        table.focus()
        self.notify(f"{len(self.marked)} part(s) named there are marked; escape clears the marks",
                    timeout=4)  # fmt: skip

    def store_changed(self) -> None:
        """Another process (the CLI, another TUI) or a worker wrote to the store."""
        if not self.ready or self.unsaved:
            return  # not composed yet: on_mount loads; edits being saved bring the table back
        try:
            self.reload()
        except DspError as exc:
            self.notify(str(exc), title="cannot read the product", severity="error", timeout=10)

    @property
    def store(self) -> Store | None:
        return self.app.store

    # -- data --------------------------------------------------------------------------------------

    def reload(self) -> None:
        """Read the part table (no meshes) and show it; tools follow from a worker."""
        store = self.store
        table = self.query_one("#parts", DataTable)
        if store is None:
            self.rows = []
            table.clear()
            self.query_one("#part-info", Static).update(
                "no product open: press 1 for the products screen"
            )
            self.query_one(TopView).set_parts(np.zeros((0, 2, 3)), np.zeros(0, bool))
            return
        rows = store.part_table()
        if store.path == self.loaded_path and rows == self.rows and table.row_count:
            return  # nothing changed while the screen was away
        if store.path != self.loaded_path:
            self.tools, self.marked, self.tool_inputs = {}, set(), {}
            self.loaded_path = store.path
        self.rows = rows
        self.query_one(TopView).set_parts(
            np.array([r["bbox"] for r in self.rows], dtype=float).reshape(-1, 2, 3),
            np.array([r["ignore"] for r in self.rows], dtype=bool),
        )
        self.fill_table()
        self.call_after_refresh(self.refresh_tools)  # after the first paint: it loads meshes

    def refresh_tools(self) -> None:
        """Assign tools again (in a worker) when a task or override changed since last time."""
        inputs = {r["id"]: (r["task"], r["tool"]) for r in self.rows}
        changed = [i for i, v in inputs.items() if self.tool_inputs.get(i) != v]
        if changed and self.store is not None:
            self.tool_inputs = inputs
            self.assign_tools(str(self.store.path), changed)

    def visible_rows(self) -> list[dict]:
        text = self.query_one("#parts-filter", Input).value.strip().lower()
        return [r for r in self.rows if text in r["name"].lower()]

    def cells(self, r: dict) -> tuple:
        tool = Text(r["tool"], style="bold") if r["tool"] else self.tools.get(r["id"], "…")
        name = Text(("● " if r["id"] in self.marked else "") + r["name"])
        task = Text(r["task"], style="magenta" if r["task"] == "manual" else "")
        return (
            str(r["id"]),
            name,
            task,
            mark(r["value"]),
            mark(r["base"]),
            mark(r["ignore"]),
            mark(r["flexible"]),
            tool,
            source_word(r["label_source"]),
            mark(r.get("permanent", False)),
        )

    def fill_table(self) -> None:
        table = self.query_one("#parts", DataTable)
        keep = self.current_id()
        table.clear()
        rows = self.visible_rows()
        for r in rows:
            table.add_row(*self.cells(r), key=str(r["id"]))
        ids = [r["id"] for r in rows]
        if keep in ids:
            table.move_cursor(row=ids.index(keep))
        self.show_selected()

    def update_rows(self, changed: list[dict]) -> None:
        """Put changed rows (from the store) into the table in place."""
        by_id = {r["id"]: r for r in changed}
        self.rows = [by_id.get(r["id"], r) for r in self.rows]
        table = self.query_one("#parts", DataTable)
        shown = {r["id"] for r in self.visible_rows()}
        for r in changed:
            if r["id"] in shown:
                for key, value in zip(COLUMNS, self.cells(r)):
                    table.update_cell(str(r["id"]), key, value, update_width=True)
        self.query_one(TopView).set_parts(
            np.array([r["bbox"] for r in self.rows], dtype=float).reshape(-1, 2, 3),
            np.array([r["ignore"] for r in self.rows], dtype=bool),
        )
        self.show_selected()

    def current_id(self) -> int | None:
        table = self.query_one("#parts", DataTable)
        if table.row_count == 0:
            return None
        return int(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)

    def targets(self) -> list[int]:
        """The marked parts, else the highlighted one."""
        if self.marked:
            return sorted(self.marked)
        current = self.current_id()
        return [] if current is None else [current]

    def show_selected(self) -> None:
        current = self.current_id()
        index = next((k for k, r in enumerate(self.rows) if r["id"] == current), None)
        self.query_one(TopView).selected = index
        info = self.query_one("#part-info", Static)
        if index is None:
            info.update("")
            return
        r = self.rows[index]
        lo, hi = np.array(r["bbox"])
        size = " x ".join(f"{1000 * s:.1f}" for s in hi - lo)
        source = r["label_source"]
        reasons = source.get("reasons", {})
        said = []  # only the labels that did not come by default, each with where from
        for k, v in source.items():
            if k == "reasons" or v == "default":
                continue
            what = f"task {r['task']}" if k == "task" else (k if r.get(k) else f"not {k}")
            if k == "tool":
                what = f"tool {r['tool']}" if r["tool"] else "tool by rule"
            how = {"operator": "your edit", "name": "from the name", "inferred": "guessed"}
            said.append(f"{what} ({how.get(v, v)}"
                        + (f": {reasons[k]})" if v == "inferred" and k in reasons else ")"))
        tool = r["tool"] or self.tools.get(r["id"])
        why_tool = self.tool_reasons.get(r["id"], "")
        info.update(
            f"[b]{escape(r['name'])}[/] (id {r['id']}), {size} mm, "
            f"{1e6 * r['volume']:.2f} cm³\n"
            + (f"tool {escape(tool_words(tool))}" if tool else "tool …")
            + (f": {escape(why_tool)}" if why_tool and not r["tool"] else "")
            + (f"\nrobot: {escape(self.robot_found[r['id']])}"
               if r["id"] in self.robot_found else "")
            + "\nlabels: " + (escape("; ".join(said)) if said else "all by default")
        )

    @on(DataTable.RowHighlighted, "#parts")
    def _highlighted(self) -> None:
        self.show_selected()

    @work(thread=True, exclusive=True, group="tools")
    def assign_tools(self, path: str, ids: list[int]) -> None:
        """The tools of the parts as the pipeline decided them (deciding again, which needs the
        meshes, when labels changed): in a thread."""
        from dspstudio.pipeline.robot import robot_found
        from dspstudio.pipeline.tools import load_tools

        try:
            with Store.open(path) as store:
                rows = store.part_table()  # before deciding: a later edit is then never masked
                assignment = load_tools(store)
                found = robot_found(store, assignment)
        except DspError as exc:  # a tool override that is no tool, a vanished store
            self.log.warning(f"tools not decided: {exc}")
            return
        inputs = {r["id"]: (r["task"], r["tool"]) for r in rows}
        self.post_message(ToolsAssigned(path, assignment.tools, inputs, assignment.reasons,
                                        found))

    def on_tools_assigned(self, message: ToolsAssigned) -> None:
        if self.store is None or str(self.store.path) != message.path:
            return
        rows = {r["id"]: r for r in self.rows}
        # a result computed from labels that changed again since is dropped (a newer one comes)
        fresh = {
            i: tool
            for i, tool in message.tools.items()
            if i in rows and (rows[i]["task"], rows[i]["tool"]) == message.inputs.get(i)
        }
        self.tools.update(fresh)
        self.tool_reasons.update({i: message.reasons.get(i, "") for i in fresh})
        self.robot_found.update({i: message.found[i] for i in fresh if i in message.found})
        self.update_rows([rows[i] for i in fresh])

    # -- edits -------------------------------------------------------------------------------------

    def labels_of(self, part_id: int) -> dict:
        """A part's row with the label changes still being saved: the next key edits from it."""
        row = next(r for r in self.rows if r["id"] == part_id)
        return {**row, **self.pending.get(part_id, {})}

    def edit(self, ids: list[int], note: str, **changes) -> None:
        """Save label changes as operator edits, through the pipeline (`edit_labels`, which the
        CLI's `label` uses too), in a worker; `note` is said once saved, a refusal is shown."""
        if self.store is None or not ids:
            self.app.require_store()
            return
        for i in ids:
            self.pending[i] = {**self.pending.get(i, {}),
                               **{k: (v or None) if k == "tool" else v
                                  for k, v in changes.items() if v is not None}}
        self.queue("labels", (ids, changes, note))

    def queue(self, kind: str, what: tuple) -> None:
        """Queue an edit of the open store; the worker saving the queue starts if none runs."""
        with self.queue_lock:
            self.queued.append((str(self.store.path), kind, what))
            start, self.saving = not self.saving, True
        self.unsaved += 1
        if start:
            self.save_edits()

    @work(thread=True, group="labels")
    def save_edits(self) -> None:
        """Write the queued edits in order, each in its own transaction, then read the part
        table: in a thread, so the screen never waits for the store's lock."""
        stores: dict[str, Store] = {}
        count, path = 0, None
        try:
            while True:
                with self.queue_lock:
                    item = self.queued.popleft() if self.queued else None
                if item is None:
                    rows = _part_table(stores, path)
                    with self.queue_lock:
                        if self.queued:
                            continue  # queued while the table was read
                        self.saving = False
                    self.post_message(LabelsSaved(str(path), rows, count))
                    return
                path, kind, what = item
                count += 1
                self.post_message(_save_edit(stores, path, kind, what, self.log.error))
        finally:
            for store in stores.values():
                store.close()

    def on_labels_saved(self, message: LabelsSaved) -> None:
        self.unsaved -= message.count
        if not self.unsaved:
            self.pending.clear()
        if self.store is None or str(self.store.path) != message.path or message.rows is None:
            return
        if [r["id"] for r in message.rows] == [r["id"] for r in self.rows]:
            self.update_rows([r for r, old in zip(message.rows, self.rows) if r != old])
        else:
            self.rows = []
            self.reload()
        self.refresh_tools()

    def on_edit_noted(self, message: EditNoted) -> None:
        self.notify(message.text, title=message.title, severity=message.severity,
                    timeout=message.timeout)  # fmt: skip

    def action_undo(self) -> None:
        self._history_step(undo=True)

    def action_redo(self) -> None:
        self._history_step(undo=False)

    def _history_step(self, undo: bool) -> None:
        if self.app.require_store() is not None:
            self.queue("undo" if undo else "redo", ())

    def action_cycle_task(self) -> None:
        """The task from a list (one edit, whatever the distance from the present task)."""
        from dspstudio.tui.screens.confirm import PickScreen

        ids = self.targets()
        if not ids:
            return
        row = self.labels_of(ids[0])

        def picked(k: int | None) -> None:
            if k is not None and TASKS[k] != row["task"]:
                self.edit(ids, f"task {TASKS[k]} on {len(ids)} part(s)", task=TASKS[k])

        self.app.push_screen(PickScreen(_pick_title("task", row["name"], ids), list(TASKS),
                                        TASKS.index(row["task"])), picked)

    def action_toggle(self, flag: str) -> None:
        ids = self.targets()
        if not ids:
            return
        value = not self.labels_of(ids[0])[flag]
        self.edit(ids, f"{flag} {'on' if value else 'off'} for {len(ids)} part(s)",
                  **{flag: value})  # fmt: skip

    def action_cycle_tool(self) -> None:
        """The tool override from a list: by rule, E1 .. E7, human (what the last simulation
        found with each tool it tried on the part said beside it)."""
        from dspstudio.tui.screens.confirm import PickScreen

        ids = self.targets()
        if not ids:
            return
        row = self.labels_of(ids[0])
        choices = (None, *TOOL_NAMES, HUMAN)
        current = row["tool"] if row["tool"] in choices else None
        # what the last simulation found for the part with the tool it has now
        used = row["tool"] or self.tools.get(ids[0])
        found = {used: self.robot_found[ids[0]]} if ids[0] in self.robot_found else {}
        rule = self.tools.get(ids[0]) if not row["tool"] else None
        labels = [(f"by rule{f' ({rule})' if rule else ''}" if c is None else c)
                  + (f"  - simulated: {found[c]}" if c in found else "") for c in choices]

        def picked(k: int | None) -> None:
            if k is None:
                return
            tool = choices[k]
            what = f"tool override {tool}" if tool else "tool by rule"
            self.edit(ids, f"{what} on {len(ids)} part(s)", tool=tool or "")  # "" clears it

        self.app.push_screen(PickScreen(_pick_title("tool", row["name"], ids), labels,
                                        choices.index(current)), picked)

    def action_toggle_base(self) -> None:
        """Make the highlighted part the base, or clear it; a second base is refused by the
        pipeline, with the CLI's words."""
        current = self.current_id()
        if current is None:
            self.app.require_store()
            return
        row = self.labels_of(current)
        was = [r for r in self.rows if self.labels_of(r["id"])["base"] and r["id"] != current]
        if not row["base"] and was:  # the base moves here, in one edit
            for r in was:
                self.pending[r["id"]] = {**self.pending.get(r["id"], {}), "base": False}
            self.pending[current] = {**self.pending.get(current, {}), "base": True}
            self.queue("base", (current, f"{row['name']} is now the base part (was "
                                          f"{', '.join(r['name'] for r in was)})"))
            return
        state = "is now the base part" if not row["base"] else "is no longer base"
        self.edit([current], f"{row['name']} {state}", base=not row["base"])

    def action_mark(self) -> None:
        current = self.current_id()
        if current is None:
            return
        self.marked ^= {current}
        row = next(r for r in self.rows if r["id"] == current)
        self.query_one("#parts", DataTable).update_cell(str(current), "name", self.cells(row)[1])
        table = self.query_one("#parts", DataTable)
        table.move_cursor(row=min(table.cursor_row + 1, table.row_count - 1))

    def action_joints(self) -> None:
        from dspstudio.tui.screens.joints import JointsScreen

        if self.store is None:
            self.app.require_store()
            return
        self.app.push_screen(JointsScreen(str(self.store.path)))

    def action_blocks(self) -> None:
        from dspstudio.tui.screens.blocks import BlocksScreen

        current = self.current_id()
        if self.store is None or current is None:
            self.app.require_store()
            return
        self.app.push_screen(BlocksScreen(str(self.store.path), current))

    def action_next_view(self) -> None:
        caption = self.query_one(TopView).next_view()
        self.query_one("#view-title", Label).update(caption)

    def action_report(self) -> None:
        from dspstudio.tui.screens.report import ReportScreen

        if self.app.store is not None:
            self.app.push_screen(ReportScreen(self.app.store.path))

    def action_filter(self) -> None:
        self.query_one("#parts-filter", Input).focus()

    def action_clear_filter(self) -> None:
        field = self.query_one("#parts-filter", Input)
        self.marked = set()
        if field.value:
            field.value = ""
        else:
            self.fill_table()
        self.query_one("#parts", DataTable).focus()

    @on(Input.Changed, "#parts-filter")
    def _filter_changed(self) -> None:
        self.fill_table()

    @on(Input.Submitted, "#parts-filter")
    def _filter_submitted(self) -> None:
        self.query_one("#parts", DataTable).focus()


def _part_table(stores: dict[str, Store], path: str | None) -> list[dict] | None:
    """The part table of the store at `path` after the edits (None when it cannot be read)."""
    try:
        return stores[path].part_table() if path in stores else None
    except Exception:  # a vanished store: the screen keeps its table and reloads on change
        return None


def _pick_title(what: str, name: str, ids: list[int]) -> str:
    """ "task of cover and 2 more": the question of a pick-list for the marked parts."""
    return f"{what} of {name}" + (f" and {len(ids) - 1} more" if len(ids) > 1 else "")


def _save_edit(stores: dict[str, Store], path: str, kind: str, what: tuple, log) -> EditNoted:
    """Save one queued edit on the worker's own connection; what to tell the operator (`log`
    takes the traceback of a bug)."""
    from dspstudio.pipeline.product import edit_labels, move_base

    if kind == "labels":
        ids, changes, note = what
        refused = f"{'base' if 'base' in changes else 'label'} not changed"
    elif kind == "base":
        refused = "base not moved"
    else:
        refused = "not undone" if kind == "undo" else "not redone"
    try:
        if path not in stores:
            stores[path] = Store.open(path)
        store = stores[path]
        if kind == "labels":
            edit_labels(store, ids, **changes)
            return EditNoted(note, timeout=2)
        if kind == "base":
            move_base(store, what[0])
            return EditNoted(what[1], timeout=3)
        done = store.undo() if kind == "undo" else store.redo()
    except DspError as exc:
        return EditNoted(str(exc), title=refused, severity="error", timeout=10)
    except Exception as exc:  # a bug must not take the operator's session down
        log(traceback.format_exc())
        return EditNoted(f"{type(exc).__name__}: {exc} (a bug; please report it with the "
                         "product file)", title=refused, severity="error", timeout=10)
    if done is None:
        return EditNoted(f"nothing to {kind}", severity="warning", timeout=5)
    return EditNoted(f"{'undone' if kind == 'undo' else 'redone'}: {done}")
