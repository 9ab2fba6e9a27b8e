"""The review screen: the best plan's steps and objectives, alternatives, and run comparison."""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Header, Label, Static

from dspstudio.core.plan import Plan, PlanStep, plan_time_text
from dspstudio.core.plan_settings import OBJECTIVES
from dspstudio.errors import DspError
from dspstudio.pipeline.results import PlanRun, plan_runs
from dspstudio.store import Store
from dspstudio.tui.messages import RunFailed
from dspstudio.tui.widgets.common import KeyBar, RowTable
from dspstudio.tui.words import said, tui_words

AGENT_STYLE = {"human": "bold magenta", "robot": "bold cyan"}
SHORT = {name: name for name in OBJECTIVES}  # the objectives by their names, not 4 letters


def objectives_line(objectives: dict[str, float]) -> str:
    return "  ".join(f"{name} [b]{value:.3f}[/]" for name, value in objectives.items())


def motion_cell(step: PlanStep) -> str:
    """The robot motion of a step in short, to fit 80 columns: the tool change at the rack
    made before it ("E4>E2 9.1s"), then its jig and seconds ("jig 1 6.2s"); "-" when no motion
    is stored (`show` and the guide give them in full)."""
    change = ""
    if step.tool_change:
        secs = step.tool_change.get("seconds")
        change = (f"{step.tool_change['from']}>{step.tool_change['to']}"
                  + (f" {secs:.1f}s" if secs is not None else "") + ", ")
    if step.trajectory is None:
        return f"{change}-"
    jig = f"jig {step.slot + 1}" if isinstance(step.slot, int) else "jig ?"
    times = step.trajectory.times
    return f"{change}{jig} {times[-1]:.1f}s" if times else f"{change}{jig}"


def compare_runs(a: PlanRun, b: PlanRun) -> str:
    """Two plan runs side by side: settings that differ, objectives and their change."""
    lines = [f"[b]run {a.id}[/] vs [b]run {b.id}[/]"]
    keys = sorted(set(a.settings) | set(b.settings))
    diff = [k for k in keys if a.settings.get(k) != b.settings.get(k)]
    for k in diff:
        lines.append(f"  {k}: {a.settings.get(k)} -> {b.settings.get(k)}")
    if not diff:
        lines.append("  same settings")
    oa, ob = a.objectives, b.objectives
    for name in OBJECTIVES:
        if name in oa and name in ob:
            delta = ob[name] - oa[name]
            colour = "green" if delta < 0 else ("red" if delta > 0 else "")
            change = f"[{colour}]{delta:+.3f}[/]" if colour else "±0"
            lines.append(f"  {name}: {oa[name]:.3f} -> {ob[name]:.3f} ({change})")
    sa, sb = a.sequence, b.sequence
    if sa and sb and len(sa) == len(sb):
        differ = [i for i, (x, y) in enumerate(zip(sa, sb)) if x != y]
        lines.append(
            f"  sequences differ at {len(differ)} of {len(sa)} steps (first at step "
            f"{differ[0] + 1})"
            if differ
            else "  same sequence"
        )
    for run in (a, b):
        lines.append(
            f"  run {run.id} ({run.created:%Y-%m-%d %H:%M}): "
            f"{'available' if run.available else 'NOT available'}"
            + (f", {run.seconds:.1f} s" if run.seconds is not None else "")
        )
    return "\n".join(lines)


class ReviewScreen(Screen):
    """The plan of a run, its alternatives, and the comparison of two runs."""

    TITLE = "Review"
    AUTO_FOCUS = "#steps"
    HELP = (
        "The best plan of the latest plan run: one row per step with the agent (human or "
        "robot), the tool and the withdrawal direction, and its four objectives (all minimised). "
        "Below, the non-dominated alternatives of the run: `enter` on one shows its steps "
        "(`tab` moves between the tables). "
        "On the right the plan runs (search: algorithm, generations x iterations, p population, "
        "s seed, init): `enter` opens one, `m` marks up to two and `c` compares "
        "them, `d` shows their steps side by side with the differing steps marked. A plan "
        "computed before labels or geometry changed is flagged STALE; one planned on an earlier "
        "revision of the product (before an `import --force` of a revised file) is flagged with "
        "its revision (rev N) and the parts changed since, and stays readable: its steps name "
        "the parts it was planned with (alternatives, k, e and v need a plan of this "
        "revision). `k` keeps the alternative "
        "shown as the run's plan (for show, export and MCAP; `k` on the plan of such a run "
        "restores the search's best). `s` checks a removal order you type (part ids or names; "
        "the plan's order is filled in to edit) and shows it like an alternative. `f` plots "
        "the alternatives (the search's front) on two "
        "objectives with the run's plan marked (◆ in the list too). `e` writes the "
        "human-worker guide. `j` jumps to the "
        "Parts screen with the parts the explanation (or the highlighted step's problem) "
        "names marked (on a step without a problem, the step's own part); `h` gives the "
        "highlighted step's part to a human (tool human) or back to the robot, `x` shows what "
        "blocks it; `u` lists the verified edits that unlock a deadlock. `v` draws the "
        "highlighted step as the guide does (colour blocks, or ASCII where the terminal has "
        "no colours)."
    )
    BINDINGS = [
        Binding("r", "reload", "Reload", tooltip="Show the latest plan run again"),
        Binding("m", "mark_run", "Mark run", tooltip="Mark the highlighted run for comparison"),
        Binding("c", "compare", "Compare", tooltip="Compare the two marked runs"),
        Binding(
            "e",
            "export",
            "Export",
            tooltip="Write the plan shown (best or alternative): guide, JSON, MCAP",
        ),
        Binding("d", "diff_runs", "Diff steps",
                tooltip="The steps of the two marked runs side by side, differences marked"),
        Binding("v", "picture", "Picture",
                tooltip="The highlighted step's picture, as in the guide"),
        Binding("j", "jump_to_parts", "Jump to parts",
                tooltip="The parts the explanation or the step's problem names, on Parts"),
        Binding("u", "unlock", "Unlock",
                tooltip="When nothing is available: the fewest edits that unlock the product"),
        Binding("k", "keep_plan", "Keep as plan",
                tooltip="Make the alternative shown the run's plan (on a chosen plan: restore "
                "the search's best)"),
        Binding("h", "step_human", "Human/robot",
                tooltip="A human takes the highlighted step's part out (tool human), or the "
                "robot again; the plan goes stale"),
        Binding("x", "step_blocks", "Blocks",
                tooltip="What blocks the highlighted step's part, direction by direction"),
        Binding("f", "pareto", "Front",
                tooltip="The alternatives as a scatter of two objectives, the plan marked"),
        Binding("s", "check_sequence", "Check sequence",
                tooltip="Type a removal order (part ids or names) and check it as a plan"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.run: PlanRun | None = None
        self.alt_X = np.zeros((0, 0), dtype=np.int64)
        self.alt_F = np.zeros((0, 4))
        self.marked: list[int] = []
        self.loaded_path = None
        self.ready = False  # composed and mounted: store changes may reload it
        self.following = True  # the run shown is the newest: a newer one replaces it
        self.shown: tuple[int, list[int]] | None = None  # (k, sequence) of the alternative shown
        self.search_best: list[int] | None = None  # the search's best when an alternative is kept
        self.earlier: dict | None = None  # the run shown is of an earlier revision: what changed

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="review-body"):
            with Vertical(id="review-left"):
                yield Static("", id="review-head")
                yield RowTable(id="steps", cursor_type="row", zebra_stripes=True)
                yield Static("", id="step-note")  # shown while the step has a note
                yield Label(
                    "Non-dominated alternatives", id="alternatives-title", classes="section-title"
                )
                yield RowTable(id="alternatives", cursor_type="row", zebra_stripes=True)
            with Vertical(id="review-right"):
                yield Label("Plan runs (enter opens, m marks, c compares)", classes="section-title")
                yield RowTable(id="runs", cursor_type="row", zebra_stripes=True)
                yield Static("", id="compare")
        yield KeyBar()

    @on(DataTable.RowHighlighted, "#steps")
    def _step_highlighted(self, event: DataTable.RowHighlighted) -> None:
        """The highlighted step's whole note under the table (its column is cut at 80 columns):
        its problem, or why a human takes the part out."""
        plan = getattr(self, "plan_shown", None)
        note = self.query_one("#step-note", Static)
        row = event.cursor_row
        st = plan.steps[row] if plan is not None and 0 <= row < len(plan.steps) else None
        text = ("; ".join(st.reasons) or st.why_human or "") if st is not None else ""
        style = "red" if st is not None and st.reasons else "magenta"
        note.update(f"[{style}]step {row + 1}, {escape(st.name)}: {escape(text)}[/]" if text
                    else "")
        note.display = bool(text)  # no empty line under the table

    def on_mount(self) -> None:
        steps = self.query_one("#steps", DataTable)
        for col in ("step", "id", "part", "agent", "tool", "direction", "robot motion",
                    "note"):  # fmt: skip
            steps.add_column(col, key=col)
        alts = self.query_one("#alternatives", DataTable)
        for col in ("#", *(SHORT[n] for n in OBJECTIVES), "sum"):
            alts.add_column(col, key=col)
        runs = self.query_one("#runs", DataTable)
        for col in ("run", "search", "avail", "sum", "stale"):
            runs.add_column(col, key=col)
        self.ready = True
        self.load()

    def on_screen_resume(self) -> None:
        # the newest run while the operator followed the newest (a plan made on Runs shows)
        self.load(None if self.following or self.run is None else self.run.id)

    def action_reload(self) -> None:
        self.load()

    def store_changed(self) -> None:
        """Another process or a worker wrote to the store: follow a new run, refresh flags."""
        from dspstudio.pipeline.plan_input import PLAN_KIND

        store: Store | None = self.app.store
        if store is None or not self.ready:
            return  # not composed yet: on_mount loads
        try:
            ids = [r.id for r in store.list_runs(PLAN_KIND)]
        except DspError as exc:
            self.query_one("#review-head", Static).update(f"[red]{escape(str(exc))}[/]")
            return
        following = self.run is None or self.following
        if following and ids and (self.run is None or ids[-1] != self.run.id):
            self.load()  # the newest run, as the operator was looking at the newest
        elif self.run is not None and self.run.id not in ids:
            self.load()  # the run shown is gone (its product was re-imported)
        else:
            self.fill_runs(store)

    # -- loading -----------------------------------------------------------------------------------

    def load(self, run_id: int | None = None) -> None:
        """Show a plan run (the latest when run_id is None) and the list of runs."""
        try:
            self._load(run_id)
        except DspError as exc:  # a damaged or vanished store: say so, keep the app up
            self.query_one("#review-head", Static).update(f"[red]{escape(str(exc))}[/]")
            self.clear_plan()

    def _load(self, run_id: int | None) -> None:
        from dspstudio.pipeline.plan_input import PLAN_KIND
        from dspstudio.pipeline.planning import show

        store: Store | None = self.app.store
        if store is not None and store.path != self.loaded_path:  # another product: start over
            self.loaded_path, self.marked = store.path, []
            self.query_one("#compare", Static).update("")
            run_id = None
        head = self.query_one("#review-head", Static)
        self.fill_runs(store)
        if store is None:
            head.update("no product open: press 1 for the products screen")
            self.clear_plan()
            return
        if not store.list_runs(PLAN_KIND):
            head.update(f"{store.name} has no plan yet: press 3 for the runs screen and p to plan")
            self.clear_plan()
            return
        try:
            self.run = PlanRun.load(store, run_id)
            plan = show(store, self.run.id)
        except DspError as exc:
            head.update(f"[red]{escape(tui_words(exc))}[/]")
            self.clear_plan()
            return
        self.following = self.run.id == store.list_runs(PLAN_KIND)[-1].id
        self.shown = None
        self.earlier = plan.extra.get("revision_change")
        self.search_best = plan.search_best
        title = f"best plan of run {self.run.id}"
        if self.run.cancelled:
            title += f" (search stopped {self.run.cancelled}: the best until then)"
        if self.search_best:
            title = f"chosen plan of run {self.run.id} (an alternative; k restores the best)"
        self.show_plan(plan, title)
        self.fill_alternatives()

    def clear_plan(self) -> None:
        self.run = None
        self.earlier = None
        self.query_one("#steps", DataTable).clear()
        self.query_one("#alternatives", DataTable).clear()

    def show_plan(self, plan: Plan, title: str) -> None:
        """plan: as `show` (or `show_sequence`) gives it."""
        store = self.app.store
        stale = self.run is not None and store is not None and store.is_stale(self.run)
        state = "[green]available[/]" if plan.available else "[red]NOT available[/]"
        flag = f"\n[b red]STALE[/][red]: {self.stale_advice(store)}[/]" if stale else ""
        change = plan.extra.get("revision_change")
        if change:  # planned on an earlier revision: readable, by the names planned with
            words = [f"{w} {', '.join(change[w])}" for w in ("changed", "removed", "added")
                     if change[w]]  # fmt: skip
            flag = (f"\n[b red]REVISION {change['since']}[/][red] (the product is now at "
                    f"revision {change['now']}): parts changed since: "
                    f"{escape('; '.join(words) or 'none')}. The steps name the parts it was "
                    "planned with; to plan this revision, on the Runs screen (3) press a, "
                    "then p[/]")
        robot = any(st.robot for st in plan.steps)
        if plan.robot_simulated is False and robot:
            flag += (
                "\n[yellow]made without robot simulation: robot steps are not checked for "
                "reach or collisions (press 3, s, then p)[/]"
            )
        why = plan.explanation
        self.plan_shown = plan
        self.named_text = "\n".join(why)
        self.step_reasons = [" ".join(st.reasons) or (st.why_human or "") for st in plan.steps]
        limit = self.app.settings.review_explanation_lines
        if why:
            more = f"\n... and {len(why) - limit} more" if len(why) > limit else ""
            flag += "\n[red]" + escape("\n".join(tui_words(w) for w in why[:limit])) + more + "[/]"
        humans = sum(st.agent == "human" for st in plan.steps[:-1])  # the base stays: no step
        if plan.partial:  # a selective plan: what it frees and what stays assembled
            from dspstudio.core.export.guide import partial_text

            flag += "\n[cyan]" + escape(partial_text(plan)) + "[/]"
        robot_time = plan_time_text(plan.extra)
        robot_time = "\n" + robot_time if robot_time else ""
        self.query_one("#review-head", Static).update(
            f"[b]{title}[/] ({len(plan.steps)} steps, {humans} human): {state}\n"
            f"{objectives_line(plan.objectives)}{robot_time}{flag}"
        )
        table = self.query_one("#steps", DataTable)
        table.clear()
        for i, st in enumerate(plan.steps, start=1):
            agent = Text(st.agent, style=AGENT_STYLE.get(st.agent, ""))
            problem = (Text("; ".join(st.reasons), style="red") if st.reasons
                       else Text(st.why_human or "", style="magenta"))
            table.add_row(
                str(i),
                str(st.part),
                Text(st.name),
                agent,
                st.tool,
                st.direction or "-",
                motion_cell(st),
                problem,
            )

    def fill_alternatives(self) -> None:
        table = self.query_one("#alternatives", DataTable)
        table.clear()
        if self.run is None:
            return
        from dspstudio.pipeline.planning import alternatives

        self.alt_X, F = alternatives(self.run, self.app.settings.review_alternatives)
        self.alt_F = F
        plan = np.array([self.run.objectives.get(n, np.nan) for n in OBJECTIVES])
        label = self.query_one("#alternatives-title", Label)
        proven = self.run.proven  # no order exists: no search helps
        label.update(
            f"Alternatives: {len(F)} non-dominated (enter shows, f plots, ◆ plan)" if len(F)
            else "Alternatives: none, and no order exists: no available sequence in any "
            "reachable removal state (u shows the edits that unlock it)" if proven
            else "Alternatives: none available; plan with more generations or population"
        )
        for k, f in enumerate(F):
            mark = "◆" if np.abs(f - plan).max() <= 1e-9 else ""  # the run's plan
            table.add_row(f"{k + 1}{mark}", *(f"{v:.3f}" for v in f), f"{f.sum():.3f}",
                          key=str(k))

    def fill_runs(self, store: Store | None) -> None:

        table = self.query_one("#runs", DataTable)
        table.clear()
        if store is None:
            return
        current = store.plan_hash()  # once, not per run: it reads every part's geometry
        now = store.revision()
        for r in plan_runs(store):
            s, o = r.settings, r.objectives
            mark = "● " if r.id in self.marked else ""
            search = (
                f"exact {s.get('objective', '')}"
                if s.get("exact")
                else f"{s.get('algorithm', '')} {s.get('generations', '')}x"
                f"{s.get('iterations', '')} p{s.get('population', '')} s{s.get('seed', '')} "
                f"{s.get('init', '')}"
            )
            table.add_row(
                f"{mark}{r.id}",
                search,
                "yes" if r.available else "no",
                f"{sum(o.values()):.3f}" if o else "-",
                Text(f"rev {r.revision}", style="red") if r.revision != now
                else Text("STALE", style="red") if r.input_hash != current else "",
                key=str(r.id),
            )
        if self.run is not None and table.row_count:
            ids = [int(k.value) for k in table.rows]
            if self.run.id in ids:
                table.move_cursor(row=ids.index(self.run.id))

    # -- picking, comparing, exporting -------------------------------------------------------------

    @on(DataTable.RowSelected, "#runs")
    def _run_selected(self, event: DataTable.RowSelected) -> None:
        self.load(int(event.row_key.value))

    def refused_earlier(self, what: str) -> bool:
        """True (after telling the operator) when the run shown is of an earlier revision:
        its part ids are that revision's, so `what` cannot be done on the present parts."""
        if self.earlier is None or self.run is None:
            return False
        self.notify(f"run {self.run.id} was planned on revision {self.earlier['since']} (the "
                    f"product is now at revision {self.earlier['now']}): it can be read, not "
                    f"{what}; plan again on the Runs screen (3: a, then p)",
                    severity="warning", timeout=10)
        return True

    @on(DataTable.RowSelected, "#alternatives")
    def _alternative_selected(self, event: DataTable.RowSelected) -> None:
        k = int(event.row_key.value)
        store = self.app.store
        if store is None or k >= len(self.alt_X) or self.refused_earlier("checked for "
                                                                         "alternatives"):
            return
        self.query_one("#review-head", Static).update(f"checking alternative {k + 1} ...")
        run_id = self.run.id if self.run else None
        self.check_alternative(str(store.path), run_id, k, self.alt_X[k].tolist())

    @work(thread=True, exclusive=True, group="review")
    def check_alternative(self, path: str, run_id: int | None, k: int, ids: list[int]) -> None:
        """The steps of an alternative with their robot motions (needs the matrices and tools,
        so in a thread)."""
        from dspstudio.pipeline.planning import show_sequence

        try:
            with Store.open(path) as store:
                plan = show_sequence(store, run_id, ids)
        except DspError as exc:
            self.post_message(RunFailed("review", said(exc)))
            return
        self.app.call_from_thread(self._alternative_shown, plan, k, ids)

    def _alternative_shown(self, plan: Plan, k: int, ids: list[int]) -> None:
        if self.run is None or plan.run != self.run.id:
            return  # another run was opened meanwhile
        self.shown = (k, ids)
        self.show_plan(plan, f"{self.shown_name()} of run {self.run.id} (e exports it, k "
                             "keeps it as the plan)")

    def shown_name(self) -> str:
        """What the plan shown is, when it is not the run's plan."""
        k = self.shown[0] if self.shown is not None else 0
        return "the typed sequence" if k < 0 else f"alternative {k + 1}"

    def action_check_sequence(self) -> None:
        """A removal order typed by the operator, checked step by step as a plan (as `dspstudio
        check`), shown like an alternative: e exports it, k keeps it as the run's plan."""
        from dspstudio.tui.screens.confirm import TextScreen

        if self.run is None or not self.run.has_plan:
            self.notify("no plan run shown: plan first (3, then p)", severity="warning")
            return
        if self.refused_earlier("checked with a typed sequence"):
            return
        names = self.run.names
        self.app.push_screen(
            TextScreen("A removal order to check: part ids or names, root last, separated by "
                       "commas (the run's plan is filled in: edit it)", ", ".join(names),
                       "unknown or missing parts are named"),
            self._sequence_typed)

    def _sequence_typed(self, text: str | None) -> None:
        store = self.app.store
        if text is None or store is None or self.run is None:
            return
        rows = store.part_table()
        by_name = {r["name"]: r["id"] for r in rows}
        known = set(by_name.values())
        ids, unknown = [], []
        for word in (w.strip() for w in text.replace(";", ",").split(",")):
            if not word:
                continue
            if word.isdigit() and int(word) in known:
                ids.append(int(word))
            elif word in by_name:
                ids.append(by_name[word])
            else:
                unknown.append(word)
        if unknown:
            self.notify(f"no part {', '.join(map(repr, unknown))} in {store.name}; give ids or "
                        "names as the Parts screen lists them", severity="error")
            return
        self.query_one("#review-head", Static).update("checking the typed sequence ...")
        self.check_alternative(str(store.path), self.run.id, -1, ids)

    def on_run_failed(self, message: RunFailed) -> None:
        error = tui_words(message.error)
        self.query_one("#review-head", Static).update(f"[red]{escape(error)}[/]")
        self.notify(error, severity="error", timeout=10)

    def stale_advice(self, store: Store | None) -> str:
        """What to run again for a stale plan: the stages whose results are stale, then plan."""
        keys = []
        if store is not None:
            from dspstudio.pipeline.readers import stale_stages

            keys = [{"analyze": "a", "simulate": "s"}[s] for s in stale_stages(store)]
        keys.append("p")
        names = {"a": "a (analyze)", "s": "s (simulate)", "p": "p (plan)"}
        return (
            "labels, tools or geometry changed since this plan; on the Runs screen (3) press "
            + ", then ".join(names[k] for k in keys)
        )

    def action_mark_run(self) -> None:
        table = self.query_one("#runs", DataTable)
        if table.row_count == 0:
            self.notify("no plan runs yet", severity="warning")
            return
        run_id = int(table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value)
        if run_id in self.marked:
            self.marked.remove(run_id)
        else:
            self.marked = (self.marked + [run_id])[-2:]
        self.fill_runs(self.app.store)
        table.move_cursor(row=[int(k.value) for k in table.rows].index(run_id))

    def marked_runs(self) -> tuple | None:
        """The two runs marked with m (oldest first), or None after telling the operator why."""
        store = self.app.store
        if store is None or len(self.marked) != 2:
            self.notify("mark two plan runs with m first", severity="warning")
            return None
        try:
            return tuple(PlanRun.load(store, i) for i in sorted(self.marked))
        except DspError as exc:
            self.notify(str(exc), severity="error")
            return None

    def action_compare(self) -> None:
        runs = self.marked_runs()
        if runs is not None:
            self.query_one("#compare", Static).update(compare_runs(*runs))

    def action_picture(self) -> None:
        from dspstudio.tui.screens.picture import StepPictureScreen

        store = self.app.store
        plan = getattr(self, "plan_shown", None)
        if store is None or plan is None or self.run is None or not plan.steps:
            self.notify("no plan shown", severity="warning")
            return
        if self.refused_earlier("drawn with the present parts"):
            return
        table = self.query_one("#steps", DataTable)
        self.app.push_screen(StepPictureScreen(str(store.path), plan, table.cursor_row))

    def action_jump_to_parts(self) -> None:
        import re

        store = self.app.store
        if store is None:
            self.app.require_store()
            return
        table = self.query_one("#steps", DataTable)
        reasons = getattr(self, "step_reasons", [])
        step = reasons[table.cursor_row] if table.row_count and table.cursor_row < len(reasons) \
            else ""  # fmt: skip
        text = step or getattr(self, "named_text", "")
        if not text:  # a step without a problem: its own part
            current = self.highlighted_step()
            if current is None:
                self.notify("no plan shown", severity="warning")
                return
            self.app.jump_to_parts = [current.part]
            self.app.switch_mode("parts")
            return
        found = []
        for r in store.part_table():
            m = re.search(rf"(?<![\w.-]){re.escape(r['name'])}(?![\w-])", text)
            if m:
                found.append((m.start(), r["id"]))
        if not found:
            self.notify("the explanation names no part of this product", severity="warning")
            return
        self.app.jump_to_parts = [i for _, i in sorted(found)]
        self.app.switch_mode("parts")

    def highlighted_step(self) -> PlanStep | None:
        """The step of the highlighted row of the plan shown, or None."""
        plan = getattr(self, "plan_shown", None)
        table = self.query_one("#steps", DataTable)
        if plan is None or not table.row_count or table.cursor_row >= len(plan.steps):
            return None
        return plan.steps[table.cursor_row]

    def action_step_blocks(self) -> None:
        from dspstudio.tui.screens.blocks import BlocksScreen

        store, step = self.app.store, self.highlighted_step()
        if store is None or step is None:
            self.notify("no plan shown", severity="warning")
            return
        self.app.push_screen(BlocksScreen(str(store.path), step.part))

    def action_step_human(self) -> None:
        """The highlighted step's part to a human (tool override human), or, when the operator
        gave it to a human that way, back to the robot (its tool by rule)."""
        store, step = self.app.store, self.highlighted_step()
        if store is None or step is None:
            self.notify("no plan shown", severity="warning")
            return
        row = next((r for r in store.part_table() if r["id"] == step.part), None)
        if row is None:
            self.notify(f"{step.name} is no longer in the product", severity="warning")
            return
        if row["tool"] == "human":
            tool, said = "", f"{step.name}: back to the robot (its tool by rule)"
        elif step.robot:
            tool, said = "human", f"{step.name}: a human takes it out now (tool human)"
        else:
            self.notify(f"{step.name} is a human step already: {step.why_human or 'its label'}"
                        "; change its task on the Parts screen (2)", timeout=8)
            return
        self.save_tool(str(store.path), step.part, tool, said)

    @work(thread=True, group="review-edit")
    def save_tool(self, path: str, part: int, tool: str, said: str) -> None:
        from dspstudio.pipeline.product import edit_labels

        try:
            with Store.open(path) as store:
                edit_labels(store, [part], tool=tool)
        except DspError as exc:
            self.app.call_from_thread(self.notify, tui_words(exc), severity="error")
            return
        self.app.call_from_thread(
            self.notify, f"{said}; the plan is stale: press p on the Runs screen (3) to plan "
            "again", timeout=8)

    def action_unlock(self) -> None:
        from dspstudio.tui.screens.suggest import SuggestScreen

        store = self.app.require_store()
        if store is not None:
            self.app.push_screen(SuggestScreen(str(store.path)), lambda _applied: self.load())

    def action_pareto(self) -> None:
        from dspstudio.tui.screens.pareto import ParetoScreen

        if self.run is None or not len(self.alt_F):
            self.notify("no alternatives to plot: plan first (3, then p)", severity="warning")
            return
        table = self.query_one("#alternatives", DataTable)
        self.app.push_screen(
            ParetoScreen(self.alt_F, self.run.objectives, self.run.id, table.cursor_row),
            self._pareto_chosen,
        )

    def _pareto_chosen(self, k: int | None) -> None:
        """Show the alternative chosen on the Pareto view, as enter on its row does."""
        if k is None or self.run is None or k >= len(self.alt_X):
            return
        self.query_one("#alternatives", DataTable).move_cursor(row=k)
        store = self.app.store
        if store is None or self.refused_earlier("checked for alternatives"):
            return
        self.query_one("#review-head", Static).update(f"checking alternative {k + 1} ...")
        self.check_alternative(str(store.path), self.run.id, k, self.alt_X[k].tolist())

    def action_diff_runs(self) -> None:
        from dspstudio.tui.screens.diff import RunDiffScreen

        runs = self.marked_runs()
        if runs is not None:
            self.app.push_screen(RunDiffScreen(*runs))

    def action_keep_plan(self) -> None:
        store = self.app.store
        if store is None or self.run is None:
            self.notify("no plan run shown", severity="warning")
            return
        if self.refused_earlier("given another plan"):
            return
        if self.shown is not None:
            ids, what = self.shown[1], self.shown_name()
        elif self.search_best:
            ids, what = self.search_best, "the search's best"
        else:
            self.notify("press enter on an alternative first, then k", severity="warning")
            return
        self.query_one("#review-head", Static).update(f"making {what} the plan ...")
        self.keep_plan(str(store.path), self.run.id, list(ids), what)

    @work(thread=True, exclusive=True, group="review")
    def keep_plan(self, path: str, run_id: int, ids: list[int], what: str) -> None:
        """Store the sequence as the run's chosen plan (it is checked again: in a thread)."""
        from dspstudio.pipeline.planning import choose

        try:
            with Store.open(path) as store:
                choose(store, run_id, ids)
        except DspError as exc:
            self.post_message(RunFailed("review", said(exc)))
            return
        self.app.call_from_thread(self._kept, run_id, what)

    def _kept(self, run_id: int, what: str) -> None:
        self.load(run_id)
        self.notify(f"run {run_id}: {what} is now its plan (show, export and MCAP use it)")

    def action_export(self) -> None:
        from dspstudio.tui.screens.export import ExportScreen

        store = self.app.require_store()
        if store is None or self.refused_earlier("exported"):
            return
        run_id = self.run.id if self.run else None
        if self.shown is not None and run_id is not None:
            ids = self.shown[1]
            self.app.push_screen(
                ExportScreen(store.path, run_id, ids, f"{self.shown_name()} of plan run {run_id}")
            )
        else:
            self.app.push_screen(ExportScreen(store.path, run_id))
