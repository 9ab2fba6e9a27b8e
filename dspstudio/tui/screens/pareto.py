"""The Pareto view of a plan run: its alternatives (the search's front) as a scatter of two
objectives in the terminal, the run's plan and the highlighted alternative marked."""

from __future__ import annotations

import numpy as np
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Static
from textual_plotext import PlotextPlot

from dspstudio.core.plan_settings import OBJECTIVES


def projected_front(F: np.ndarray, x: int, y: int) -> np.ndarray:
    """(n,) bool: the rows of F (n, 4) that no other row beats in both objectives x and y
    (the front of the projection; the others are non-dominated only through the other two)."""
    P = F[:, [x, y]]
    better = (P[None, :, :] <= P[:, None, :]).all(2) & (P[None, :, :] < P[:, None, :]).any(2)
    return ~better.any(1)


class ParetoScreen(ModalScreen[int | None]):
    """A scatter of the alternatives on two objectives. x and y choose the objectives, n and p
    move the highlight along the points (by the x objective), enter shows the highlighted
    alternative on Review, escape closes."""

    DEFAULT_CSS = """
    ParetoScreen { align: center middle; }
    #pareto-box { width: 96%; height: 94%; border: round $accent; background: $surface; }
    #pareto-plot { height: 1fr; }
    """
    BINDINGS = [
        Binding("escape", "dismiss_none", "Close"),
        Binding("x", "next_x", "x objective", tooltip="Plot the next objective along x"),
        Binding("y", "next_y", "y objective", tooltip="Plot the next objective along y"),
        Binding("n", "move(1)", "Next point", tooltip="Highlight the next point along x"),
        Binding("p", "move(-1)", "Previous point", tooltip="Highlight the previous point along x"),
        Binding("enter", "choose", "Show it", tooltip="Show the highlighted alternative"),
    ]

    def __init__(self, F: np.ndarray, plan: dict[str, float], run_id: int,
                 highlighted: int = 0) -> None:
        super().__init__()
        self.F = np.asarray(F, dtype=float).reshape(-1, 4)
        self.plan = np.array([plan.get(name, np.nan) for name in OBJECTIVES])
        self.run_id = run_id
        self.x, self.y = 1, 0  # efficiency along x, difficulty along y: the usual trade-off
        self.highlighted = min(max(highlighted, 0), max(len(self.F) - 1, 0))
        self.drawn: dict = {}  # what the last drawing showed (read by the tests)

    def compose(self) -> ComposeResult:
        with Vertical(id="pareto-box"):
            yield Static("", id="pareto-head")
            yield PlotextPlot(id="pareto-plot")

    def on_mount(self) -> None:
        self.draw()

    def draw(self) -> None:
        F, x, y = self.F, self.x, self.y
        on_front = projected_front(F, x, y) if len(F) else np.zeros(0, dtype=bool)
        plan_at = (np.flatnonzero(np.abs(F - self.plan).max(1) <= 1e-9)
                   if len(F) else np.zeros(0, dtype=int))
        k = self.highlighted
        head = (f"[b]run {self.run_id}[/]: {len(F)} alternatives, {OBJECTIVES[x]} (x) against "
                f"{OBJECTIVES[y]} (y); {int(on_front.sum())} on the front of these two, the "
                "others non-dominated through the other objectives. [red]◆[/] the run's plan"
                + ("" if len(plan_at) else " (not among them)")
                + ", [yellow]●[/] the highlighted one. x/y: objectives, n/p: move, enter: "
                "show it, escape: close")
        if len(F):
            f = F[k]
            head += (f"\nhighlighted: alternative {k + 1}: " + "  ".join(
                f"{name[:4]} {v:.3f}" for name, v in zip(OBJECTIVES, f)) + f"  sum {f.sum():.3f}")
        self.query_one("#pareto-head", Static).update(head)
        plot = self.query_one(PlotextPlot)
        plt = plot.plt
        plt.clear_data()
        plt.clear_figure()
        plt.xlabel(OBJECTIVES[x])
        plt.ylabel(OBJECTIVES[y])
        if len(F):
            for mask, colour, label in ((~on_front, "gray", "non-dominated in 4-D"),
                                        (on_front, "cyan", f"front of {OBJECTIVES[x][:4]}, "
                                                           f"{OBJECTIVES[y][:4]}")):
                if mask.any():
                    plt.scatter(F[mask, x].tolist(), F[mask, y].tolist(), marker="dot",
                                color=colour, label=label)
            if not np.isnan(self.plan).any():
                plt.scatter([self.plan[x]], [self.plan[y]], marker="◆", color="red",
                            label="the run's plan")
            plt.scatter([F[k, x]], [F[k, y]], marker="●", color="yellow",
                        label=f"alternative {k + 1}")
        plot.refresh()
        self.drawn = {"x": OBJECTIVES[x], "y": OBJECTIVES[y], "points": len(F),
                      "front": int(on_front.sum()), "plan_at": [int(i) for i in plan_at],
                      "highlighted": k}

    def action_next_x(self) -> None:
        self.x = (self.x + 1) % 4
        if self.x == self.y:
            self.x = (self.x + 1) % 4
        self.draw()

    def action_next_y(self) -> None:
        self.y = (self.y + 1) % 4
        if self.y == self.x:
            self.y = (self.y + 1) % 4
        self.draw()

    def action_move(self, step: int) -> None:
        """The highlight to the next point by the x objective (then y, then index)."""
        if not len(self.F):
            return
        order = list(np.lexsort((np.arange(len(self.F)), self.F[:, self.y], self.F[:, self.x])))
        at = order.index(self.highlighted)
        self.highlighted = int(order[(at + step) % len(order)])
        self.draw()

    def action_choose(self) -> None:
        self.dismiss(self.highlighted if len(self.F) else None)

    def action_dismiss_none(self) -> None:
        self.dismiss(None)
