"""Every default and limit of the terminal UI, in one place."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TuiSettings:
    """Defaults of the app; the plan form starts from `plan_*`, small enough to finish quickly."""

    progress_interval_s: float = 0.05  # least time between two progress messages of a worker
    elapsed_interval_s: float = 0.5  # how often the elapsed-time label of a run ticks
    store_watch_interval_s: float = 0.3  # how often the app looks for commits of other processes
    path_suggestions: int = 200  # most directory entries read for one path completion
    top_view_min_width: int = 24
    top_view_min_height: int = 8
    plan_generations: int = 50
    plan_iterations: int = 2
    plan_population: int = 40
    plan_seed: int = 0
    plan_init: str = "ccgi"
    plan_algorithm: str = "nsga3"
    plan_human_fallback: bool = True  # a part the robot cannot take out is a human step
    review_alternatives: int = 50  # most non-dominated alternatives listed
    message_log: int = 500  # toasts kept for the message log (@), the oldest dropped first
    review_explanation_lines: int = 4  # lines of "why not available" above the steps


DEFAULTS = TuiSettings()
