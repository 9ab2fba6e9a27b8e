"""The live chart of a plan search: available rate and mean objectives per generation."""

from __future__ import annotations

import numpy as np
from textual_plotext import PlotextPlot

OBJECTIVE_LABELS = ("difficulty", "efficiency", "prioritisation", "allocability")


class GenerationChart(PlotextPlot):
    """Plots, per generation of the running iteration, the available rate and objective means."""

    DEFAULT_CSS = """
    GenerationChart { height: 1fr; min-height: 10; }
    """

    def __init__(
        self, *, id: str | None = None, classes: str | None = None, interval_s: float = 0.25
    ) -> None:
        super().__init__(id=id, classes=classes)
        self.interval_s = interval_s
        self.dirty = False
        self.reset()

    def on_mount(self) -> None:
        # redraw at most every interval_s: a fast search posts many generations a second
        self.set_interval(self.interval_s, self._redraw_if_dirty)

    def _redraw_if_dirty(self) -> None:
        if self.dirty:
            self.replot()

    def reset(self) -> None:
        """Forget every point (a new run starts)."""
        self.iteration = 0
        self.generations: list[int] = []
        self.available: list[float] = []
        self.means: list[list[float]] = []
        self.replot()

    def add(self, iteration: int, generation: int, rates: list[float], means: list[float]) -> None:
        """One generation's rates (3,) feasible/stable/available and objective means (4,)."""
        if iteration != self.iteration:
            self.iteration = iteration
            self.generations, self.available, self.means = [], [], []
        self.generations.append(generation)
        self.available.append(float(rates[2]))
        self.means.append([float(m) for m in means])
        self.dirty = True

    def replot(self) -> None:
        """Draw the points now."""
        self.dirty = False
        plt = self.plt
        plt.clear_data()
        plt.clear_figure()
        plt.title(
            f"iteration {self.iteration}: available rate and mean objectives"
            if self.generations
            else "plan search: waiting for the first generation"
        )
        plt.xlabel("generation")
        plt.ylim(0, 1)
        if self.generations:
            x = self.generations
            plt.plot(x, self.available, label="available", marker="braille")
            means = np.asarray(self.means)
            for j, name in enumerate(OBJECTIVE_LABELS):
                plt.plot(x, means[:, j].tolist(), label=name, marker="braille")
        self.refresh()
