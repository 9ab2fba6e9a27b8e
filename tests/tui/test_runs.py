"""Runs screen: analyze and plan the demo product to completion, cancel leaves the store as it
was, and the review screen shows the plan, alternatives, comparison and stale flag."""

import asyncio
import time

import numpy as np
import pytest
from textual.widgets import DataTable, Input, Static

from dspstudio.store import Store
from dspstudio.tui.app import DspApp
from dspstudio.tui.widgets.runs.chart import GenerationChart
from tests.tui.conftest import PLAN_FORM, SIZE, sync, wait_until

# a search that runs for minutes unless stopped: a broken cancel fails the test (slowly), it does
# not hang it
LONG_RUN = "3000"


def store_state(name: str) -> tuple:
    """Everything a run could change: results (kind, created, hash) and runs."""
    with Store.open(name) as store:
        results = []
        for kind in store.info()["results"]:
            r = store.load_result(kind)
            results.append((kind, r.created, r.input_hash))
        runs = [(r.id, r.kind, r.created) for r in store.list_runs()]
        return results, runs, store.assembly_hash()


def fill_plan_form(screen, **values) -> None:
    for name, value in {**PLAN_FORM, **values}.items():
        screen.query_one(f"#plan-{name}", Input).value = value


@sync
async def test_analyze_and_plan_to_completion_then_review(projects, demo):
    app = DspApp(product=demo)
    async with app.run_test(size=SIZE) as pilot:
        assert app.current_mode == "parts" and app.sub_title == demo  # -p opens on the parts
        await pilot.press("3")
        screen = app.screen
        assert app.current_mode == "runs" and app.focused is None
        await pilot.press("a")
        assert screen.running == "analyze"
        await pilot.press("p")  # refused while a run is going on
        assert screen.running == "analyze"
        await wait_until(pilot, lambda: screen.running is None, timeout=120)
        state = str(screen.query_one("#run-state", Static).render())
        assert "relation matrices of demo" in state, state
        fill_plan_form(screen)
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=120)
        state = str(screen.query_one("#run-state", Static).render())
        assert "plan run 1" in state, state
        assert screen.live_generations == int(PLAN_FORM["generations"])  # live, one per gen
        chart = screen.query_one(GenerationChart)
        assert len(chart.generations) == int(PLAN_FORM["generations"])
        assert all(0 <= x <= 1 for x in chart.available)
        with Store.open(demo) as store:
            run = store.load_run(kind="plan")
        assert run.settings["generations"] == 12 and run.settings["population"] == 24
        assert run.summary["available"]
        await pilot.press("4")
        review = app.screen
        steps = review.query_one("#steps", DataTable)
        assert steps.row_count == len(run.summary["steps"]) == 25
        agents = {str(steps.get_row_at(i)[3]) for i in range(steps.row_count)}
        assert agents <= {"human", "robot"} and "robot" in agents
        head = str(review.query_one("#review-head", Static).render())
        assert "difficulty" in head and "allocability" in head and "STALE" not in head
        assert review.query_one("#alternatives", DataTable).row_count >= 1


@sync
async def test_cancel_a_plan_keeps_the_best_so_far_as_a_run(projects, planned_demo):
    before = store_state(planned_demo)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen, generations=LONG_RUN, iterations="1")
        await pilot.press("p")
        await wait_until(
            pilot,
            lambda: "generation" in str(screen.query_one("#run-message", Static).render()),
            timeout=60,
        )
        chart = screen.query_one(GenerationChart)
        await wait_until(pilot, lambda: len(chart.generations) >= 2, timeout=60)  # live chart
        assert screen.running == "plan"
        # 3000 generations: once it is under way, how long the rest takes at its pace
        await wait_until(
            pilot, lambda: " left" in str(screen.query_one("#run-message", Static).render()),
            timeout=90)
        await pilot.press("c")
        await wait_until(pilot, lambda: screen.running is None, timeout=60)
        state = str(screen.query_one("#run-state", Static).render())
        # stopped: the best plan found until then is kept as a run that says so
        assert "stopped at generation" in state and f"of {LONG_RUN}, iteration 1 of 1" in state
        await pilot.press("c")  # nothing to cancel now: a warning, no crash
        await pilot.press("4")
        head = app.screen.query_one("#review-head", Static)
        await wait_until(pilot, lambda: "search stopped at generation" in str(head.render()))
    results, runs, geometry = store_state(planned_demo)
    assert (results, geometry) == (before[0], before[2])  # nothing else changed
    assert runs[:-1] == before[1] and len(runs) == len(before[1]) + 1
    with Store.open(planned_demo) as store:
        from dspstudio.pipeline.results import PlanRun

        kept = PlanRun.load(store)
        assert kept.cancelled.startswith("at generation") and kept.has_plan
        assert kept.arrays["rates"].shape == (1, int(LONG_RUN), 3)


@sync
async def test_plan_form_errors_are_shown(projects, planned_demo):
    before = store_state(planned_demo)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        from dspstudio.core.plan_settings import INITIALISERS

        select = screen.query_one("#plan-init")
        await wait_until(pilot, lambda: len(select._options) == len(INITIALISERS))
        select.value = "ri"  # a choice the search stage offers besides the default
        assert select.value == "ri"
        fill_plan_form(screen, population="2")
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=60)
        state = str(screen.query_one("#run-state", Static).render())
        assert "the population field >= 4" in state
        fill_plan_form(screen, generations="")
        await pilot.press("p")
        assert screen.running is None
        assert any("whole number" in n.message for n in app._notifications)
    assert store_state(planned_demo) == before


@sync
async def test_review_alternatives_compare_and_stale_flag(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        review = app.screen
        runs = review.query_one("#runs", DataTable)
        assert runs.row_count == 2
        head = review.query_one("#review-head", Static)
        assert "best plan of run 2" in str(head.render())
        # pick an alternative: its steps replace the table
        alts = review.query_one("#alternatives", DataTable)
        alts.focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: "alternative 1" in str(head.render()), timeout=60)
        assert review.query_one("#steps", DataTable).row_count == 25
        # compare the two runs
        runs.focus()
        runs.move_cursor(row=0)
        await pilot.press("m", "down", "m", "c")
        text = str(review.query_one("#compare", Static).render())
        assert "run 1" in text and "run 2" in text and "seed: 3 -> 4" in text
        assert "same sequence" in text or "sequences differ at" in text
        # open run 1 with enter
        runs.move_cursor(row=0)
        await pilot.press("enter")
        assert "run 1" in str(head.render()) and review.run.id == 1
        # change a label: the plan becomes stale
        await pilot.press("2")
        await pilot.press("v")
        await wait_until(pilot, lambda: app.screen.unsaved == 0)  # saved by the edits' worker
        await pilot.press("4")
        assert "STALE" in str(app.screen.query_one("#review-head", Static).render())
        assert "STALE" in str(app.screen.query_one("#runs", DataTable).get_row_at(0)[-1])


@pytest.mark.slow  # the robot stage needs several seconds to set up before its first step
@sync
async def test_cancel_the_robot_simulation_leaves_the_store_unchanged(projects, planned_demo):
    before = store_state(planned_demo)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        await pilot.press("s")
        assert screen.running == "simulate"
        message = screen.query_one("#run-message", Static)
        await wait_until(pilot, lambda: "robot" in str(message.render()), timeout=60)
        await pilot.press("c")
        await wait_until(pilot, lambda: screen.running is None, timeout=120)
        state = str(screen.query_one("#run-state", Static).render())
        assert "robot simulation" in state and "cancelled" in state, state
    assert store_state(planned_demo) == before


@sync
async def test_a_plan_that_is_not_available_is_explained(projects, analysed_toolpost):
    app = DspApp(product=analysed_toolpost)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen, generations="3", population="8")
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=60)
        state = str(screen.query_one("#run-state", Static).render())
        assert "NOT available" in state and "no order can take out wedge" in state, state
        await pilot.press("4")
        head = str(app.screen.query_one("#review-head", Static).render())
        assert "NOT available" in head and "wedge is blocked" in head, head
        # the body and its ring come out as one piece: 7 steps for the 8 parts
        assert app.screen.query_one("#steps", DataTable).row_count == 7


async def quit_during_a_plan(planned_demo: str) -> tuple[float, tuple]:
    before = store_state(planned_demo)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen, generations=LONG_RUN, iterations="1")
        await pilot.press("p")
        chart = screen.query_one(GenerationChart)
        await wait_until(pilot, lambda: len(chart.generations) >= 1, timeout=60)
        await pilot.press("ctrl+q")
        quit_at = time.monotonic()
    return quit_at, before


def test_quitting_during_a_plan_stops_it_and_leaves_the_store_unchanged(projects, planned_demo):
    quit_at, before = asyncio.run(quit_during_a_plan(planned_demo))
    # asyncio.run joins the worker thread on its way out: it returns soon only if the search
    # stopped at once (a full run takes minutes)
    assert time.monotonic() - quit_at < 20
    assert store_state(planned_demo) == before


def test_motion_cell_summarises_a_stored_trajectory():
    from dspstudio.core.plan import PlanStep, Trajectory
    from dspstudio.tui.screens.review import motion_cell

    trajectory = Trajectory(["j1"], [[0.0]] * 40, [0.1 * i for i in range(40)])
    step = PlanStep(7, "cover", "robot", "E1", slot=2, trajectory=trajectory)
    assert motion_cell(step) == "jig 3 3.9s"  # short enough for 80 columns
    assert motion_cell(PlanStep(8, "bolt", "human")) == "-"
    step.tool_change = {"from": "E4", "to": "E1", "seconds": 9.14}
    assert motion_cell(step) == "E4>E1 9.1s, jig 3 3.9s"
    step.tool_change = {"from": "E4", "to": "E1", "seconds": None}
    assert motion_cell(step) == "E4>E1, jig 3 3.9s"


@pytest.fixture(scope="module")
def capped_file(tmp_path_factory):
    """The capped product of the CLI tests simulated in its two-slot cell and planned: the cap
    with E1, then the block with E2. With the fast robot settings of the core tests (half the
    time of the defaults): the review's columns are tested here, not the motions."""
    from dspstudio.pipeline.robot import simulate
    from tests.cli.test_robot import make_capped
    from tests.conftest import Cli
    from tests.core.test_robot import FAST, workcell_file
    from tests.tui.conftest import _whole

    folder = tmp_path_factory.mktemp("capped")
    cli = Cli(folder)
    with make_capped(folder, cli) as store:
        cell = workcell_file(folder, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
        simulate(store, cell, FAST, workers=1)
        store.engine.dispose()
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    return _whole(folder / "capped.dsp")


@pytest.mark.slow
@sync
async def test_review_shows_the_tool_change_and_the_robot_time(projects, capped_file):
    import shutil

    shutil.copy(capped_file, projects / "capped.dsp")
    app = DspApp(product="capped")
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        review = app.screen
        head = " ".join(str(review.query_one("#review-head", Static).render()).split())
        assert "robot time" in head and "(tool changes" in head
        steps = review.query_one("#steps", DataTable)
        assert steps.row_count == 3  # one row per step: the change is in the block's row
        cells = [str(steps.get_row_at(i)[6]) for i in range(3)]
        assert cells[1].startswith("E1>E2 ") and "jig " in cells[1]
        assert ">" not in cells[0] and cells[2] == "-"


@sync
async def test_review_follows_the_open_product(projects, planned_demo, planned_as1):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("4")
        review = app.screen
        runs = review.query_one("#runs", DataTable)
        runs.focus()
        runs.move_cursor(row=0)
        await pilot.press("m", "down", "m")
        assert review.marked == [1, 2]
        await pilot.press("1")  # open the other product
        table = app.screen.query_one("#products", DataTable)
        table.move_cursor(row=[k.value for k in table.rows].index(planned_as1))
        await pilot.press("enter", "4")
        assert app.screen is review and review.marked == [] and runs.row_count == 1
        assert review.run.id == 1 and "as1" in app.sub_title
        await pilot.press("c")  # nothing marked for this product: a warning, no crash
        assert review.query_one("#steps", DataTable).row_count == 18


@sync
async def test_runs_screen_forgets_the_last_run_of_another_product(
    projects, planned_demo, planned_as1
):
    app = DspApp(product=planned_as1)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen, generations="2", population="8")
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=60)
        state = screen.query_one("#run-state", Static)
        assert "plan run 2" in str(state.render())
        await pilot.press("1")
        table = app.screen.query_one("#products", DataTable)
        table.move_cursor(row=[k.value for k in table.rows].index(planned_demo))
        await pilot.press("enter", "3")
        assert "idle" in str(state.render()) and not screen.query_one(GenerationChart).generations
        assert "demo" in str(screen.query_one("#run-results", Static).render())


@sync
async def test_a_selective_plan_from_the_form_frees_the_value_parts(projects, planned_demo):
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen)
        screen.query_one("#plan-targets", Input).value = "value"
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=120)
        state = str(screen.query_one("#run-state", Static).render())
        assert "selective plan for" in state and "available" in state, state
        with Store.open(planned_demo) as store:
            run = store.load_run(kind="plan")
            values = {r["id"] for r in store.part_table() if r["value"]}
        assert run.settings["selective"] and set(run.settings["targets"]) == values
        assert len(run.summary["sequence"]) < len(store.part_table())  # not taken apart fully
        await pilot.press("4")
        head = str(app.screen.query_one("#review-head", Static).render())
        assert "Selective plan: it frees" in head and "stay assembled" in head, head


@sync
async def test_review_shows_why_a_human_takes_the_highlighted_step(projects, planned_as1):
    # AS1's rod is labelled manual by the operator: its step's note says so under the steps,
    # whole, where the table's last column is cut; a robot step without a problem has none
    app = DspApp(product=planned_as1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("4")
        review = app.screen
        steps = review.query_one("#steps", DataTable)
        await wait_until(pilot, lambda: steps.row_count > 0)
        plan = review.plan_shown
        rod = next(i for i, st in enumerate(plan.steps) if st.name == "rod")
        robot = next(i for i, st in enumerate(plan.steps[:-1]) if st.robot and not st.reasons)
        steps.focus()
        note = review.query_one("#step-note", Static)
        steps.move_cursor(row=rod)
        await wait_until(pilot, lambda: note.display)
        assert str(note.render()) == f"step {rod + 1}, rod: task manual (the operator's label)"
        steps.move_cursor(row=robot)
        await wait_until(pilot, lambda: not note.display)


@sync
async def test_a_letter_typed_in_a_number_field_acts_as_the_screens_key(projects, planned_demo):
    # the seed field emptied and focused: `p` is no digit, so it leaves the field and starts the
    # plan, which says what is wrong (it used to vanish in the field without a word)
    before = store_state(planned_demo)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        seed = screen.query_one("#plan-seed", Input)
        seed.value = ""
        seed.focus()
        await pilot.press("p")
        await wait_until(pilot, lambda: any("whole number" in n.message
                                            for n in app._notifications))
        assert screen.focused is None and seed.value == ""
        assert screen.running is None
    assert store_state(planned_demo) == before


@sync
async def test_another_product_opened_starts_the_runs_screen_afresh(projects, planned_demo):
    # a plan run on the demo fills the progress bar; with another product open, the runs screen
    # shows none of that run: no outcome, no chart, an empty progress bar (issue 25, item 10)
    from textual.widgets import ProgressBar

    from dspstudio.pipeline.manage import copy_product

    copy_product(planned_demo, "other", projects)
    app = DspApp(product=planned_demo)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("3")
        screen = app.screen
        fill_plan_form(screen)
        await pilot.press("p")
        await wait_until(pilot, lambda: screen.running is None, timeout=120)
        bar = screen.query_one("#run-progress", ProgressBar)
        assert bar.progress > 0
        app.open_product("other")
        await pilot.press("1", "3")
        await wait_until(pilot, lambda: bar.progress == 0)
        assert "plan run" not in str(screen.query_one("#run-state", Static).render())


@pytest.mark.slow
def test_one_staleness_rule_for_the_cli_the_tui_and_suggest(projects, capped_file):
    """pipeline.readers.stale_stages: nothing stale after the chain; a tool override makes the
    motions stale (not the matrices); a label makes both stale; the review's advice says it."""
    import shutil

    from dspstudio.pipeline.product import edit_labels
    from dspstudio.pipeline.readers import stale_stages
    from dspstudio.tui.screens.review import ReviewScreen

    shutil.copy(capped_file, projects / "capped.dsp")
    with Store.open("capped", projects) as store:
        assert stale_stages(store) == []
        rows = {r["name"]: r for r in store.part_table()}
        edit_labels(store, [rows["cap"]["id"]], tool="E2")
        assert stale_stages(store) == ["simulate"]
        edit_labels(store, [rows["cap"]["id"]], tool="")
        assert stale_stages(store) == []
        edit_labels(store, [rows["block"]["id"]], value=not rows["block"]["value"])
        assert stale_stages(store) == ["analyze", "simulate"]
        advice = ReviewScreen.stale_advice(None, store)
        assert advice.endswith("a (analyze), then s (simulate), then p (plan)")


@sync
async def test_the_pareto_view_plots_the_front_and_shows_a_chosen_point(projects, planned_as1):
    from dspstudio.pipeline.planning import alternatives
    from dspstudio.pipeline.results import PlanRun
    from dspstudio.tui.screens.pareto import ParetoScreen

    with Store.open(planned_as1) as store:
        run = PlanRun.load(store)
        X, F = alternatives(run, 50)
    app = DspApp(product=planned_as1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("4")
        review = app.screen
        await wait_until(pilot, lambda: review.run is not None and len(review.alt_F))
        alts = review.query_one("#alternatives", DataTable)
        # the run's plan is marked in the list: the search's best, the front's least sum
        marked = [k for k in range(alts.row_count) if "◆" in str(alts.get_row_at(k)[0])]
        assert marked == [0] and np.allclose(F[0], list(run.objectives.values()))
        alts.focus()
        await pilot.press("f")
        await wait_until(pilot, lambda: isinstance(app.screen, ParetoScreen))
        view = app.screen
        assert view.drawn["points"] == len(F) and view.drawn["plan_at"] == [0]
        assert (view.drawn["x"], view.drawn["y"]) == ("efficiency", "difficulty")
        assert 1 <= view.drawn["front"] <= len(F)
        head = str(view.query_one("#pareto-head", Static).render())
        assert f"{len(F)} alternatives" in head and "the run's plan" in head
        await pilot.press("x")  # efficiency -> prioritization along x
        assert view.drawn["x"] == "prioritization"
        await pilot.press("n")  # the next point along prioritization, then show it
        k = view.drawn["highlighted"]
        nxt = np.lexsort((np.arange(len(F)), F[:, 0], F[:, 2]))
        assert k == nxt[(list(nxt).index(0) + 1) % len(F)]
        await pilot.press("enter")
        head = review.query_one("#review-head", Static)
        await wait_until(pilot, lambda: f"alternative {k + 1} of run" in str(head.render()),
                         timeout=60)
        assert review.shown[0] == k and review.shown[1] == X[k].tolist()


def test_eta_text_says_the_rest_at_the_pace_so_far():
    from dspstudio.tui.screens.runs import eta_text

    assert eta_text(1.0, 50, 100) == ""  # not 2 s along yet
    assert eta_text(10.0, 1, 100) == ""  # not 2 % along yet
    assert eta_text(10.0, 100, 100) == ""  # done
    assert eta_text(10.0, 50, 100) == "about 10 s left"
    assert eta_text(60.0, 20, 100) == "about 4 min left"
    assert eta_text(3600.0, 20, 100) == "about 4.0 h left"


@sync
async def test_the_message_log_reads_every_toast_again(projects, planned_demo):
    from dspstudio.tui.screens.messages import MessageLogScreen

    app = DspApp(product=planned_demo)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("3")
        await pilot.press("c")  # nothing runs: a warning toast
        await wait_until(pilot, lambda: any("nothing is running" in n for n in
                                            [m.text for m in app.messages]))
        app.notify("[b]bold[/] words", title="a title", severity="error")
        app.notify("[not markup]", markup=False)
        await pilot.press("at")
        await wait_until(pilot, lambda: isinstance(app.screen, MessageLogScreen))
        text = str(app.screen.query_one("#messages-text", Static).render())
        lines = text.splitlines()
        assert "nothing is running" in lines[-3] and "a title: bold words" in lines[-2]
        assert lines[-1].endswith("[not markup]")  # shown as it was, not read as markup
        head = str(app.screen.query_one("#messages-head", Static).render())
        assert f"{len(app.messages)}, oldest first" in head
        await pilot.press("escape")
        await wait_until(pilot, lambda: not isinstance(app.screen, MessageLogScreen))


@sync
async def test_a_typed_sequence_is_checked_and_shown_like_an_alternative(projects, planned_as1):
    from textual.widgets import Input

    from dspstudio.tui.screens.confirm import TextScreen

    app = DspApp(product=planned_as1)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("4")
        review = app.screen
        await wait_until(pilot, lambda: review.run is not None)
        plan_names = review.run.names
        await pilot.press("s")
        await wait_until(pilot, lambda: isinstance(app.screen, TextScreen))
        field = app.screen.query_one("#confirm-line", Input)
        assert field.value == ", ".join(plan_names)  # the plan's order, to edit
        # the first two steps swapped, by name
        order = [plan_names[1], plan_names[0], *plan_names[2:]]
        field.value = ", ".join(order)
        await pilot.press("enter")
        head = review.query_one("#review-head", Static)
        await wait_until(pilot, lambda: "the typed sequence of run" in str(head.render()),
                         timeout=60)
        steps = review.query_one("#steps", DataTable)
        assert [str(steps.get_row_at(k)[2]) for k in range(2)] == order[:2]
        assert review.shown[0] == -1
        # a name that is no part is said, nothing is checked
        await pilot.press("s")
        await wait_until(pilot, lambda: isinstance(app.screen, TextScreen))
        app.screen.query_one("#confirm-line", Input).value = "nosuchpart, rod"
        await pilot.press("enter")
        await wait_until(pilot, lambda: any("no part 'nosuchpart'" in m.text
                                            for m in app.messages))
