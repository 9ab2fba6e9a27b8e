"""The runs screen: analyze, simulate and plan as cancellable workers with live progress."""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from rich.markup import escape
from textual import events, on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Checkbox, Header, Input, Label, ProgressBar, Select, Static

from dspstudio.core.plan_settings import PlanSettings
from dspstudio.errors import DspError
from dspstudio.progress import Cancelled, Progress
from dspstudio.store import Store
from dspstudio.tui.messages import (
    GenerationCompleted,
    MotionToolsChecked,
    PlanChoices,
    RunFailed,
    RunFinished,
    RunProgressed,
)
from dspstudio.tui.widgets.common import KeyBar
from dspstudio.tui.widgets.runs.chart import GenerationChart
from dspstudio.tui.words import ALGORITHMS, INITS, said, tui_words

KINDS = {"analyze": "analysis", "simulate": "robot simulation", "plan": "plan search"}
PLAN_FIELDS = ("generations", "iterations", "population", "seed")


def eta_text(elapsed: float, done: int, total: int) -> str:
    """How long a stage still takes at the pace so far ("about 2 min left"), once it is 2 %
    and 2 s along (before, the pace says little); "" before that or when done."""
    if total <= 0 or done <= 0 or done >= total or elapsed < 2.0 or done < 0.02 * total:
        return ""
    left = elapsed * (total - done) / done
    if left < 90:
        return f"about {max(5, round(left / 5) * 5):.0f} s left"
    if left < 5400:
        return f"about {round(left / 60):.0f} min left"
    return f"about {left / 3600:.1f} h left"


@dataclass
class StageOutcome:
    """What a stage run reports back: one line, and the stored run's id if it made one."""

    summary: str
    run_id: int | None = None


# on_generation(iteration, generation, rates (3,), means (4,)), both counted from 0
Observer = Callable[[int, int, np.ndarray, np.ndarray], None]


def run_analyze(
    store: Store, settings: dict, progress: Progress, on_generation: Observer
) -> StageOutcome:
    """The analysis stage with its default settings: relation matrices into the store."""
    from dspstudio.pipeline.analysis import analyze

    progress(0, 1, "analysis: reading the parts' geometry")
    summary = analyze(store, workers=ui_workers(), progress=progress)
    return StageOutcome(tui_words(summary.describe()))


def run_simulate(
    store: Store, settings: dict, progress: Progress, on_generation: Observer
) -> StageOutcome:
    """The robot stage with its default workcell: motions and motion feasibility into the store."""
    progress(0, 1, "robot simulation: loading the robot model and the workcell")
    from dspstudio.pipeline.robot import simulate

    progress(0, 1, "robot simulation: starting the workers (each loads the robot model)")
    summary = simulate(store, progress=progress, workers=ui_workers())
    return StageOutcome(tui_words(summary.describe()))


def run_plan(
    store: Store, settings: dict, progress: Progress, on_generation: Observer
) -> StageOutcome:
    """The search stage with the form's settings; the run is stored with its statistics. With
    targets (the form's "targets": part ids, names or globs, or `value`), the shortest partial
    plan that frees them (`plan --target`)."""
    from dspstudio.pipeline.planning import plan

    settings = dict(settings)
    targets = settings.pop("targets", None)
    if targets is not None:
        from dspstudio.pipeline.selective import plan_selective

        outcome = plan_selective(store, targets or None, PlanSettings(**settings),
                                 progress=progress)
        frees = ", ".join(outcome.run.target_names)
        state = "available" if outcome.available else "NOT available"
        text = f"plan run {outcome.run_id}: selective plan for {frees} {state}"
        if outcome.explanation:
            text += "\n" + tui_words(outcome.explanation[0])
        return StageOutcome(text, outcome.run_id)
    outcome = plan(store, PlanSettings(**settings), progress, on_generation=on_generation)
    objectives = outcome.run.objectives
    stopped = outcome.run.cancelled
    values = "  ".join(f"{k[:4]} {v:.3f}" for k, v in objectives.items())
    state = "available" if outcome.available else "NOT available"
    if outcome.explanation:
        values += "\n" + tui_words(outcome.explanation[0])
    what = f"stopped {stopped}, the best plan so far" if stopped else "best plan"
    return StageOutcome(f"plan run {outcome.run_id}: {what} {state}  {values}", outcome.run_id)


def ui_workers() -> int:
    """Worker processes of a stage started from the TUI: all cores but one, which stays with
    the app so keys are handled at once while the stage runs; at least two, so the work runs
    in processes, never in the app's own (one worker would share its interpreter lock)."""
    import os

    return max(2, (os.cpu_count() or 2) - 1)


RUNNERS: dict[str, Callable[..., StageOutcome]] = {
    "analyze": run_analyze,
    "simulate": run_simulate,
    "plan": run_plan,
}


class NumberField(Input):
    """A whole-number field of the plan form: a letter is no part of a number, so it leaves the
    field and does what the screen does with it (`p` starts the plan, and says what is wrong
    with a field), instead of vanishing without a word."""

    async def _on_key(self, event: events.Key) -> None:
        if event.character and len(event.key) == 1 and event.character.isalpha():
            event.stop()
            event.prevent_default()
            self.screen.set_focus(None)
            self.app.simulate_key(event.key)
            return
        await super()._on_key(event)


class RunsScreen(Screen):
    """Start the long stages and watch them."""

    TITLE = "Runs"
    AUTO_FOCUS = ""  # no field focused, so the run keys work at once
    HELP = (
        "Start the stages of the open product: `a` analyzes the geometry (relation matrices), "
        "`s` simulates the robot (motions), `p` searches for the plan with the settings in the "
        "form (`enter` in a field starts it too). One run at a time; it works in the "
        "background, so the app stays responsive. `c` cancels it: nothing is stored, but a "
        "plan search keeps the best plan found so far as a run marked 'stopped at generation "
        "G' (Review says so). While a "
        "plan runs, the chart shows the available rate and the mean objectives per generation. "
        "init is how the first sequences are made: ccgi follows the contact graph of the parts "
        "(the method's own), ri is random, fr / sr / sfr random then rearranged to be feasible, "
        "stable or both. algorithm: nsga3 (NSGA-III, made for the four objectives) or nsga2. "
        "`r` runs all three in a row (analyze, simulate, plan) with an estimate of the time "
        "left (from what each stage took last time); `c` cancels the stage running and the "
        "ones after it."
    )
    BINDINGS = [
        Binding("a", "start('analyze')", "Analyze", tooltip="Compute the relation matrices"),
        Binding("s", "start('simulate')", "Simulate", tooltip="Simulate the robot's motions"),
        Binding("p", "start('plan')", "Plan", tooltip="Search the plan with the form's settings"),
        Binding("r", "all_stages", "All",
                tooltip="Analyze, simulate and plan in a row, with the time left"),
        Binding("c", "cancel", "Cancel",
                tooltip="Stop the running stage; nothing is stored (a plan keeps its best so "
                "far as a run)"),
        Binding("u", "unlock", "Unlock",
                tooltip="When nothing is available: the fewest edits that unlock the product"),
        Binding(
            "escape",
            "leave_form",
            "Leave form",
            show=False,
            tooltip="Leave the settings form so the keys work",
        ),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.running: str | None = None
        self.started = 0.0
        self.cancel_event = threading.Event()
        self.last_outcome: str = ""
        self.live_generations = 0  # generations the live chart received in the latest run
        self.result_lines: list[str] = []
        self.run_path = None  # the store of the running (or last) run
        self.chain: list[str] = []  # stages still to run after this one (r: all stages)
        self.chain_times: dict[str, float | None] = {}  # what each took last time

    def compose(self) -> ComposeResult:
        s = self.app.settings
        yield Header()
        with Horizontal(id="runs-body"):
            with Vertical(id="plan-form"):
                yield Label("Plan settings", classes="section-title")
                for name in PLAN_FIELDS:
                    yield Label(name)
                    yield NumberField(
                        str(getattr(s, f"plan_{name}")),
                        type="integer",
                        id=f"plan-{name}",
                        compact=True,
                    )
                yield Label("targets")
                yield Input(
                    "",
                    placeholder="all; value; ids",
                    id="plan-targets",
                    compact=True,
                    tooltip="A selective plan: the fewest removals that free these parts "
                    "(ids, names or globs, comma-separated; `value`: the parts labelled value)",
                )
                yield Label("init")
                yield Select(  # the other choices come from the search stage, in a worker
                    [(INITS.get(s.plan_init, s.plan_init), s.plan_init)],
                    value=s.plan_init,
                    allow_blank=False,
                    compact=True,
                    id="plan-init",
                )
                yield Label("algorithm")
                yield Select(
                    [(ALGORITHMS.get(s.plan_algorithm, s.plan_algorithm), s.plan_algorithm)],
                    value=s.plan_algorithm,
                    allow_blank=False,
                    compact=True,
                    id="plan-algorithm",
                )
                yield Checkbox(
                    "human fallback",
                    value=s.plan_human_fallback,
                    tooltip="A part the robot cannot take out in a state is a human step there "
                    "(off: every part that is not manual needs a robot motion)",
                    compact=True,
                    id="plan-human-fallback",
                )
            with Vertical(id="run-panel"):
                yield Static("", id="run-state")
                with Horizontal(id="run-progress-row"):
                    yield ProgressBar(total=1, id="run-progress", show_eta=False)
                    yield Label("", id="run-elapsed")
                yield Static("", id="run-message")
                yield GenerationChart(id="run-chart")
                yield Static("", id="run-results")
        yield KeyBar()

    ready = False  # composed and mounted

    def on_mount(self) -> None:
        self.ready = True
        self.load_choices()
        self.set_interval(self.app.settings.elapsed_interval_s, self.tick)
        self.show_results()
        self.show_state()

    def on_screen_resume(self) -> None:
        store = self.app.store
        if (
            not self.running
            and self.run_path is not None
            and (store is None or store.path != self.run_path)
        ):  # another product is open: the last run's outcome and chart were not about it
            self.last_outcome, self.run_path = "", None
            self.query_one(GenerationChart).reset()
            self.query_one("#run-message", Static).update("")
            self.query_one("#run-progress", ProgressBar).update(total=1, progress=0)
            self.show_state()
        self.store_changed()

    def store_changed(self) -> None:
        """Another process or a worker wrote to the store: show what it holds now."""
        if not self.ready:
            return  # not composed yet: on_mount shows it
        try:
            self.show_results()
        except DspError as exc:
            self.query_one("#run-results", Static).update(f"[red]{escape(str(exc))}[/]")

    @work(thread=True, group="choices")
    def load_choices(self) -> None:
        """The initialisers and algorithms of the search stage (importing it takes a moment)."""
        from dspstudio.core.plan_settings import ALGORITHMS, INITIALISERS

        self.post_message(PlanChoices(list(INITIALISERS), list(ALGORITHMS)))

    def on_plan_choices(self, message: PlanChoices) -> None:
        for name, choices, words in (
            ("init", message.inits, INITS),
            ("algorithm", message.algorithms, ALGORITHMS),
        ):
            select = self.query_one(f"#plan-{name}", Select)
            value = select.value
            select.set_options([(words.get(c, c), c) for c in choices])
            if value in choices:
                select.value = value

    # -- display -----------------------------------------------------------------------------------

    def tick(self) -> None:
        if self.running:
            self.query_one("#run-elapsed", Label).update(f"{time.monotonic() - self.started:.1f} s")
            if self.chain_times:
                self.show_state()

    def show_state(self) -> None:
        state = self.query_one("#run-state", Static)
        if self.running and self.chain_times:
            from dspstudio.tui.screens.chain import CHAIN, chain_line, time_left

            bar = self.query_one("#run-progress", ProgressBar)
            fraction = bar.progress / bar.total if bar.total else None
            left = time_left(time.monotonic() - self.started, fraction,
                             {k: self.chain_times.get(k) for k in self.chain},
                             self.chain_times.get(self.running))  # fmt: skip
            step = CHAIN.index(self.running) + 1
            state.update(chain_line(self.running, step, left, KINDS))
        elif self.running:
            state.update(f"[b]{KINDS[self.running]}[/] running ... press c to cancel")
        else:
            state.update(self.last_outcome or "idle: press a (analyze), s (simulate) or p (plan)")

    def show_results(self) -> None:
        """What the store holds now, with stale results flagged."""
        panel = self.query_one("#run-results", Static)
        store = self.app.store
        if store is None:
            panel.update("no product open: press 1 for the products screen")
            return
        lines = [f"[b]{store.name}[/]"]
        for kind in store.info()["results"]:
            if kind not in ("relations", "motion"):
                continue  # the tool assignment and reports are not stages of this screen
            result = store.load_result(kind)
            if result is None:
                continue
            stale = (
                f"  [red]STALE: labels or geometry changed; press "
                f"{'a' if kind == 'relations' else 's'} to run it again[/]"
                if store.is_stale(result)
                else ""
            )
            lines.append(f"{kind}: {result.created:%Y-%m-%d %H:%M}{stale}")
        plans = store.list_runs("plan")
        if plans:
            last = plans[-1]
            stale = "  [red]STALE: press p to plan again[/]" if store.is_stale(last) else ""
            now = store.revision()
            if last.revision != now:  # planned before a re-import of a revised file
                stale = (f"  [red]planned on revision {last.revision} (the product is now at "
                         f"revision {now}; it stays readable on Review): press a, then p[/]")
            lines.append(
                f"plan runs: {len(plans)}, latest run {last.id} "
                f"({last.created:%Y-%m-%d %H:%M}){stale}"
            )
        if len(lines) == 1:
            lines.append("no results yet: press a to analyze")
        self.result_lines = lines
        panel.update("\n".join(lines))
        if "motion" in store.info()["results"]:
            self.check_motion_tools(str(store.path))

    @work(thread=True, exclusive=True, group="motion-tools")
    def check_motion_tools(self, path: str) -> None:
        """Whether the motions were simulated with other tools (assigns tools: in a thread)."""
        from dspstudio.pipeline.robot import motion_tools_stale

        try:
            with Store.open(path) as store:
                stale = motion_tools_stale(store)
        except DspError:
            return
        self.post_message(MotionToolsChecked(path, stale))

    def on_motion_tools_checked(self, message: MotionToolsChecked) -> None:
        store = self.app.store
        if not message.stale or store is None or str(store.path) != message.path:
            return
        line = "[red]motion: tools changed since the simulation; press s to simulate again[/]"
        self.query_one("#run-results", Static).update("\n".join([*self.result_lines, line]))

    # -- the form ----------------------------------------------------------------------------------

    def plan_settings(self) -> dict:
        """The form's plan settings; DspError for a field that is not a whole number."""
        values = {}
        for name in PLAN_FIELDS:
            text = self.query_one(f"#plan-{name}", Input).value.strip()
            try:
                values[name] = int(text)
            except ValueError:
                raise DspError(f"{name} must be a whole number, not {text!r}") from None
        targets = self.query_one("#plan-targets", Input).value.strip()
        if targets:  # `value`: the parts labelled value (plan --selective)
            values["targets"] = [] if targets.lower() == "value" else [
                t.strip() for t in targets.split(",") if t.strip()]
        values["init"] = self.query_one("#plan-init", Select).value
        values["algorithm"] = self.query_one("#plan-algorithm", Select).value
        values["human_fallback"] = bool(self.query_one("#plan-human-fallback", Checkbox).value)
        return values

    @on(Input.Submitted, "#plan-form Input")
    def _form_submitted(self) -> None:
        self.action_start("plan")

    def action_leave_form(self) -> None:
        self.set_focus(None)

    # -- runs --------------------------------------------------------------------------------------

    def action_start(self, kind: str) -> None:
        store = self.app.require_store()
        if store is None:
            return
        if self.running:
            self.notify(
                f"{KINDS[self.running]} is running; wait for it or press c to cancel",
                severity="warning",
            )
            return
        settings = {}
        if kind == "plan":
            try:
                settings = self.plan_settings()
            except DspError as exc:
                self.notify(str(exc), severity="error")
                return
            self.query_one(GenerationChart).reset()
            self.live_generations = 0
        self.running = kind
        self.run_path = store.path
        self.started = time.monotonic()
        self.cancel_event.clear()
        self.query_one("#run-progress", ProgressBar).update(total=None, progress=0)
        self.query_one("#run-elapsed", Label).update("0.0 s")
        self.query_one("#run-message", Static).update("")
        self.show_state()
        self.set_focus(None)  # out of a form field, so c cancels instead of typing a letter
        self.run_stage(kind, str(store.path), settings)

    def action_all_stages(self) -> None:
        """Analyze, simulate and plan, one after the other; each starts when the one before
        finished, and a failure or c stops the rest."""
        from dspstudio.tui.screens.chain import CHAIN, stage_seconds

        store = self.app.require_store()
        if store is None:
            return
        if self.running:
            self.action_start(CHAIN[0])  # says what runs
            return
        self.chain_times = {k: stage_seconds(store, k) for k in CHAIN}
        self.chain = list(CHAIN[1:])
        self.action_start(CHAIN[0])
        if not self.running:  # refused (a bad form value): nothing queued
            self.chain, self.chain_times = [], {}

    def _next_in_chain(self) -> None:
        if not self.chain:
            self.chain_times = {}
            return
        kind = self.chain.pop(0)
        self.action_start(kind)
        if not self.running:
            self.chain, self.chain_times = [], {}

    def action_unlock(self) -> None:
        from dspstudio.tui.screens.suggest import SuggestScreen

        store = self.app.require_store()
        if store is None or self.running:
            return
        self.app.push_screen(SuggestScreen(str(store.path)), lambda _applied: self.store_changed())

    def action_cancel(self) -> None:
        if not self.running:
            self.notify("nothing is running", severity="warning")
            return
        self.cancel_event.set()
        self.query_one("#run-state", Static).update(
            f"[b]{KINDS[self.running]}[/] cancelling at its next progress step ..."
        )

    @work(thread=True, exclusive=True, group="run")
    def run_stage(self, kind: str, path: str, settings: dict) -> None:
        """Run a stage in a thread on its own store connection; posts only plain data."""
        interval = self.app.settings.progress_interval_s
        last = [0.0]
        cancel, stopping = self.cancel_event, self.app.stopping

        def progress(done: int, total: int, message: str = "") -> None:
            if stopping.is_set():  # the app closes: nothing is kept
                raise Cancelled()
            if cancel.is_set():  # the operator's c: a search keeps its best plan so far
                raise Cancelled(keep_best=True)
            now = time.monotonic()
            if now - last[0] >= interval or done >= total:
                last[0] = now
                self.post_message(RunProgressed(kind, int(done), int(total), str(message)))

        def on_generation(iteration: int, generation: int, rates, means) -> None:
            if stopping.is_set():
                raise Cancelled()
            if cancel.is_set():
                raise Cancelled(keep_best=True)
            self.post_message(
                GenerationCompleted(
                    int(iteration) + 1,  # the search counts from 0, the operator from 1
                    int(generation) + 1,
                    [float(x) for x in np.asarray(rates)],
                    [float(x) for x in np.asarray(means)],
                )
            )

        try:
            with Store.open(path) as store:
                outcome = RUNNERS[kind](store, settings, progress, on_generation)
        except Cancelled as exc:
            self.post_message(RunFailed(kind, said(exc), cancelled=True))
        except DspError as exc:
            self.post_message(RunFailed(kind, said(exc)))
        except ImportError as exc:
            self.post_message(
                RunFailed(
                    kind, f"the {KINDS[kind]} stage is not available in this installation ({exc})"
                )
            )
        except Exception as exc:  # a bug in a stage must not take the operator's session down
            self.log.error(traceback.format_exc())
            self.post_message(
                RunFailed(
                    kind,
                    f"{type(exc).__name__}: {exc} (a bug; please report it with the product file)",
                )
            )
        else:
            self.post_message(RunFinished(kind, outcome.summary, outcome.run_id))

    def on_run_progressed(self, message: RunProgressed) -> None:
        bar = self.query_one("#run-progress", ProgressBar)
        bar.update(total=max(message.total, 1), progress=message.done)
        left = eta_text(time.monotonic() - self.started, message.done, message.total)
        self.query_one("#run-message", Static).update(
            message.text + (f"; {left}" if left else ""))

    def on_generation_completed(self, message: GenerationCompleted) -> None:
        self.live_generations += 1
        self.query_one(GenerationChart).add(
            message.iteration, message.generation, message.rates, message.means
        )

    def finish(self, text: str) -> None:
        elapsed = time.monotonic() - self.started
        self.running = None
        self.last_outcome = f"{text}  ({elapsed:.1f} s)"
        bar = self.query_one("#run-progress", ProgressBar)
        if bar.total is None:  # never started counting: show it still, not pulsing
            bar.update(total=1, progress=0)
        self.query_one("#run-elapsed", Label).update(f"{elapsed:.1f} s")
        self.show_state()
        self.show_results()

    def on_run_finished(self, message: RunFinished) -> None:
        bar = self.query_one("#run-progress", ProgressBar)
        bar.update(total=bar.total or 1, progress=bar.total or 1)
        self.finish(f"[green]{escape(message.summary)}[/]")
        store = self.app.store
        same_product = store is not None and store.path == self.run_path
        if message.kind == "plan" and message.run_id is not None and same_product:
            self.chart_from_run(message.run_id)
        self.notify(message.summary, title=f"{KINDS[message.kind]} done")
        if self.chain_times and self.cancel_event.is_set():  # c came as the stage ended
            rest = ", ".join(KINDS[k] for k in self.chain)
            self.chain, self.chain_times = [], {}
            self.last_outcome += f"  [yellow]cancelled: {rest} not started[/]"
            self.show_state()
        elif self.chain_times:
            self._next_in_chain()

    def on_run_failed(self, message: RunFailed) -> None:
        if self.chain:  # the stages after it need its result: they do not start
            message.error += f" (not started: {', '.join(KINDS[k] for k in self.chain)})"
        self.chain, self.chain_times = [], {}
        colour = "yellow" if message.cancelled else "red"
        error = tui_words(message.error)
        self.finish(f"[{colour}]{KINDS[message.kind]}: {escape(error)}[/]")
        self.notify(
            error,
            title=f"{KINDS[message.kind]} stopped",
            severity="warning" if message.cancelled else "error",
            timeout=10,
        )

    def chart_from_run(self, run_id: int) -> None:
        """Draw the stored statistics of a plan run's best iteration (the live chart showed
        the generations as they came; this is the record, also for runs made elsewhere)."""
        store = self.app.store
        if store is None:
            return
        from dspstudio.pipeline.results import PlanRun

        run = PlanRun.load(store, run_id)
        rates, means = run.arrays.get("rates"), run.arrays.get("obj_mean")
        if rates is None or means is None:
            return
        it = run.best_iteration
        chart = self.query_one(GenerationChart)
        chart.reset()
        for g in range(rates.shape[1]):
            chart.add(it + 1, g + 1, rates[it, g].tolist(), means[it, g].tolist())
        chart.replot()
