"""The settings of sequence search, apart from the search: the command line reads their defaults
(`dspstudio plan --help`) without loading numpy and the planner."""

from __future__ import annotations

from dataclasses import dataclass

from dspstudio.errors import DspError

OBJECTIVES = ("difficulty", "efficiency", "prioritization", "allocability")
OBJECTIVE_KEYS = {"d": 0, "e": 1, "p": 2, "a": 3}
# --init: how the search's first population is made (core/ccg.py), and what each is
INITIALISERS = {
    "ccgi": "contact graph",
    "ccgi-feasible": "contact graph, feasible only",
    "ri": "random",
    "fr": "random, feasible",
    "sr": "random, stable",
    "sfr": "random, feasible and stable",
}
ALGORITHMS = {"nsga3": "NSGA-III", "nsga2": "NSGA-II"}  # --algorithm (core/search.py)


@dataclass(frozen=True)
class PlanSettings:
    """Every default and tolerance of sequence search, stored with each run.

    `objectives` is a string of letters from "depa" (d = difficulty, e = efficiency,
    p = prioritization, a = allocability); the search minimises those, all four are reported.
    `direction_order` is the preference among free withdrawal directions when a step has several.
    """

    generations: int = 500
    iterations: int = 10
    population: int = 100
    seed: int = 0
    init: str = "ccgi"
    algorithm: str = "nsga3"
    objectives: str = "depa"
    crossover_rate: float = 0.9
    mutation_rate: float = 0.3
    cut_paste_rate: float = 0.3
    break_join_rate: float = 0.2
    das_dennis_partitions: int = 6
    direction_order: tuple[str, ...] = ("+z", "+x", "-x", "+y", "-y", "-z")
    eval_chunk: int = 4096  # sequences per vectorised block; bounds memory at large N
    exact_max_parts: int = 20
    init_max_passes: int = 3  # rearrangement passes of the FR / SR / SFR initialisers
    workers: int | None = 1  # processes for the iterations (None = all cores); same result
    mating_retries: int = 20  # new matings while duplicate elimination leaves offspring short
    # local search at the end of each iteration (core/local.py): "escape" polishes the best
    # single-objective sequence by descent and block escapes and, in a many-objective run, the
    # best sequence of each searched objective by descent; "descent" never escapes; "none"
    polish: str = "escape"
    polish_moves: int = 20_000  # most segment moves per descent step (longer segments beyond)
    escape_top: int = 32  # best other neighbours an escape descends from (16 missed v0 e twice)
    escape_rounds: int = 3
    # a part the robot cannot take out in a state is a human step there; False: the method's
    # original rule, every part that is not manual needs a clear robot motion (an ablation)
    human_fallback: bool = True
    # the search starts from the exact optima and the exact pairwise Pareto fronts (beside its
    # initialiser's sequences) when the product has at most this many reachable removal states
    # and a front at most `exact_seed_labels` labels (about 10 s and 400 MiB at most here: a
    # 33-part product of 318,780 states); 0: never
    exact_seed_states: int = 400_000
    exact_seed_labels: int = 8_000_000
    # beyond exact_seed_states and up to this many states, the exact optima alone seed it
    # (about 5 s at 793,520 states of a 40-part product here)
    exact_optima_states: int = 2_000_000
    # Pareto local search on the final front of a many-objective search (core/front.py): at
    # most this many neighbour sequences evaluated (about 20 s at 36 parts here); 0: never
    front_evaluations: int = 2_000_000

    def __post_init__(self) -> None:
        # the search ranks the free directions by this order and the local search counts a
        # step free along any of the six: both hold only for a permutation of the six
        from dspstudio.core.relations import DIRECTIONS  # numpy: not at the CLI's start

        if sorted(self.direction_order) != sorted(DIRECTIONS):
            raise DspError(
                f"direction_order {list(self.direction_order)} must list each of "
                f"{', '.join(DIRECTIONS)} once"
            )

    def objective_indices(self) -> list[int]:
        """Column indices into OBJECTIVES of the searched objectives, in OBJECTIVES order."""
        letters = self.objectives.replace(",", "").strip().lower()
        bad = sorted(set(letters) - set(OBJECTIVE_KEYS))
        if bad or not letters:
            raise DspError(f"unknown objective letters {bad or letters!r}; use a subset of d,e,p,a")
        return sorted({OBJECTIVE_KEYS[c] for c in letters})

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["direction_order"] = list(self.direction_order)
        return d

