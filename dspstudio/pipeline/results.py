"""Typed stored results: each kind's meta and array keys, defaults and schema version in one
class, so no reader indexes a stored dict by string.

`RelationsResult` is what `analyze` stores (kind "relations"); `MotionResult` what `simulate`
stores (kind "motion"). Each wraps the store's `Result` row (its input hash says whether it is
stale) and reads every field through a property; `save` writes one with its schema version,
refusing keys the class does not know.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

import numpy as np

from dspstudio.advice import Action, Advice, say, stored
from dspstudio.core.relations import DIRECTIONS, MOVES
from dspstudio.errors import DspError
from dspstudio.store import Result, Run, Store

RELATIONS_KIND = "relations"
MOTION_KIND = "motion"


@dataclass(frozen=True)
class _Typed:
    """A stored result of one kind, read through typed properties."""

    stored: Result

    KIND = ""
    SCHEMA = 1  # the layout of meta and arrays that this code reads and writes
    META_KEYS: tuple[str, ...] = ()
    ARRAY_KEYS: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        schema = int(self.stored.meta.get("schema", 1))  # results before versions: 1
        if schema > self.SCHEMA:
            raise DspError(
                f"the stored {self.KIND} result was written by a newer dspstudio (schema "
                f"{schema}, this one reads {self.SCHEMA}); update dspstudio or run the stage "
                "again"
            )

    @classmethod
    def save(cls, store: Store, arrays: dict[str, np.ndarray], meta: dict,
             input_hash: str) -> _Typed:
        """Store a result of this kind (replacing the last); a key the class does not know is
        a programming error."""
        unknown = sorted(set(meta) - set(cls.META_KEYS)) + sorted(set(arrays) - set(cls.ARRAY_KEYS))
        if unknown:
            raise ValueError(f"unknown {cls.KIND} keys {unknown}: add them to {cls.__name__}")
        return cls(store.save_result(cls.KIND, arrays, {**meta, "schema": cls.SCHEMA},
                                     input_hash))

    def save_with(self, store: Store, arrays: dict | None = None, meta: dict | None = None
                  ) -> _Typed:
        """Store this result again, same input hash, with some arrays and meta replaced."""
        meta = {k: v for k, v in {**self.stored.meta, **(meta or {})}.items() if k != "schema"}
        return self.save(store, {**self.stored.arrays, **(arrays or {})}, meta,
                         self.stored.input_hash)

    @property
    def input_hash(self) -> str:
        return self.stored.input_hash

    @property
    def created(self) -> datetime:
        return self.stored.created

    @property
    def meta(self) -> dict:
        """The stored meta as it is: for JSON output and for the store's own bookkeeping."""
        return self.stored.meta

    @property
    def parts(self) -> np.ndarray:
        """(N,) int64: the part id of each row (and column) of the result's arrays."""
        return np.asarray(self.stored.arrays["parts"], dtype=np.int64)

    def _list(self, key: str) -> list:
        """A copy of a list of the meta, empty when the result has none."""
        return list(self.stored.meta.get(key, []))

    def _dict(self, key: str) -> dict:
        """A copy of a mapping of the meta, empty when the result has none."""
        return dict(self.stored.meta.get(key, {}))

    def _array(self, key: str, dtype, shape: tuple[int, ...]) -> np.ndarray:
        a = self.stored.arrays.get(key)
        return np.zeros(shape, dtype=dtype) if a is None else np.asarray(a, dtype=dtype)


@dataclass(frozen=True)
class RelationsResult(_Typed):
    """The relation matrices of the non-ignored bodies (permanent parts merged into their
    hosts), in matrix order, with the joints, own axes and thread passes found with them."""

    KIND = RELATIONS_KIND
    META_KEYS = (
        "schema", "settings", "body_hashes", "part_geometry", "revision", "full_seconds",
        "reuse", "directions", "frame", "frame_settings", "axis_directions", "moves", "names",
        "seconds", "narrow_pairs", "triangle_pairs", "workers", "tolerances", "joint_settings",
        "detected_joints", "joints", "set_in", "fastener_axes", "thread_tests",
    )
    ARRAY_KEYS = ("parts", "if", "cf", "cs", "ct", "joints", "axes", "if_axis", "threads")

    # arrays, matrix order (`parts`: the part id of each row and column)
    @property
    def n(self) -> int:
        return len(self.stored.arrays["parts"])

    @property
    def if_(self) -> np.ndarray:
        """(6, N, N) uint8: IF of the sweeps, [j, i, k] = 1 when k leaves i along d_j."""
        return np.asarray(self.stored.arrays["if"])

    @property
    def if_axis(self) -> np.ndarray:
        """(2, N, N) uint8: IF along each fastener's own oblique axis, + and -."""
        return self._array("if_axis", np.uint8, (2, self.n, self.n))

    @property
    def threads(self) -> np.ndarray:
        """(T, 3) int: (row, i, k) where screw k turns out head first through i's hole."""
        return self._array("threads", np.int64, (0, 3))

    @property
    def cf(self) -> np.ndarray:
        return np.asarray(self.stored.arrays["cf"])

    @property
    def cs(self) -> np.ndarray:
        return np.asarray(self.stored.arrays["cs"])

    @property
    def ct(self) -> np.ndarray:
        return np.asarray(self.stored.arrays["ct"])

    @property
    def axes(self) -> np.ndarray:
        """(N, 3) float: each fastener's own oblique axis (product frame), 0 where none."""
        return self._array("axes", float, (self.n, 3))

    # meta
    @property
    def names(self) -> list[str]:
        return self._list("names")

    @property
    def joints(self) -> list[dict]:
        """The threaded joints as the operator's edits leave them (JSON, ids and names)."""
        return self._list("joints")

    @property
    def detected_joints(self) -> list[dict]:
        """The threaded joints as detected, before the operator's edits."""
        return self._list("detected_joints")

    @property
    def frame(self) -> np.ndarray:
        """(3, 3): the product's own frame, rows x, y, z in the file's coordinates."""
        return np.asarray(self.stored.meta.get("frame", np.eye(3)), dtype=float)

    @property
    def set_in(self) -> dict[str, str]:
        """Permanent part -> the part it is merged into (one rigid body)."""
        return self._dict("set_in")

    @property
    def settings(self) -> dict:
        """The RelationSettings it was computed with (as_dict)."""
        return self._dict("settings")

    @property
    def body_hashes(self) -> list[str]:
        return self._list("body_hashes")

    @property
    def part_geometry(self) -> dict[str, str]:
        """Part name -> geometry and pose hash, for `diff`."""
        return self._dict("part_geometry")

    @property
    def revision(self) -> int:
        return int(self.stored.meta.get("revision", 1))

    @property
    def cancelled(self) -> str | None:
        """Where the operator stopped the search ("at generation 40 of 500, iteration 1 of
        10"): the plan is the best found until then. None: it ran through."""
        c = self.stored.summary.get("cancelled")
        if not c:
            return None
        return (f"at generation {c['generation']} of {c['generations']}, iteration "
                f"{c['iteration']} of {c['iterations']}")

    @property
    def seconds(self) -> float | None:
        """The analysis's seconds (the full one's where a revision reused pairs)."""
        return self.stored.meta.get("seconds", self.stored.meta.get("full_seconds"))

    @property
    def directions(self) -> list[str]:
        return list(self.stored.meta.get("directions", DIRECTIONS))

    @property
    def moves(self) -> list[str]:
        return list(self.stored.meta.get("moves", MOVES))

    @property
    def chord_error(self) -> list[float]:
        return list(self.stored.meta.get("tolerances", {}).get("chord_error", []))


@dataclass(frozen=True)
class MotionResult(_Typed):
    """The robot's motions of `simulate`: per motion its part, tool, contact, slot and
    trajectory, MF over the parts, and per part what the robot found or lacked."""

    KIND = MOTION_KIND
    META_KEYS = (
        "schema", "joint_names", "tools", "motion_tools", "settings", "workcell", "unreachable",
        "reasons", "diagnostics", "seconds", "plan_times", "workers", "root", "tool_changes",
    )
    ARRAY_KEYS = (
        "parts", "mf", "motion_part", "motion_length", "motion_direction", "motion_contact",
        "motion_slot", "motion_tool", "motion_opening", "motion_phases", "traj_offsets",
        "traj_points", "traj_times", "traj_velocities", "traj_accelerations", "change_tool",
        "change_offsets", "change_points", "change_times", "change_velocities",
        "change_accelerations", "change_dwell",
    )

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """The motion arrays as stored (the MCAP writer and the motion table read them)."""
        return self.stored.arrays

    @property
    def joint_names(self) -> list[str]:
        return self._list("joint_names")

    @property
    def workcell(self) -> dict:
        return self._dict("workcell")

    @property
    def tools(self) -> dict[str, str]:
        """Part id (str) -> the tool each part was simulated with."""
        return self._dict("tools")

    @property
    def motion_tools(self) -> dict[str, str]:
        """Part id (str) -> the other tool that found its motion, where its own found none."""
        return self._dict("motion_tools")

    @property
    def reasons(self) -> dict[str, str]:
        """Part id (str) -> what the robot lacked, where it found no motion."""
        return self._dict("reasons")

    @property
    def diagnostics(self) -> dict[str, dict]:
        return self._dict("diagnostics")

    @property
    def cancelled(self) -> str | None:
        """Where the operator stopped the search ("at generation 40 of 500, iteration 1 of
        10"): the plan is the best found until then. None: it ran through."""
        c = self.stored.summary.get("cancelled")
        if not c:
            return None
        return (f"at generation {c['generation']} of {c['generations']}, iteration "
                f"{c['iteration']} of {c['iterations']}")

    @property
    def seconds(self) -> float | None:
        return self.stored.meta.get("seconds")

    @property
    def workcell_source(self) -> str:
        """The workcell file the motions were made in ("" when none is recorded)."""
        return str(self.workcell.get("source", ""))

    @property
    def human_seconds(self) -> dict[str, float]:
        """Task -> a human's seconds for it, as the simulation's workcell gives them."""
        return dict(self.workcell.get("human") or {})

    def trajectory(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Motion k's joint waypoints (T, dof) and their times (T,), seconds."""
        a = self.stored.arrays
        lo, hi = int(a["traj_offsets"][k]), int(a["traj_offsets"][k + 1])
        return a["traj_points"][lo:hi], a["traj_times"][lo:hi]

    def contact(self, k: int) -> list[float]:
        """Motion k's contact point on its part (product frame)."""
        return [float(x) for x in self.stored.arrays["motion_contact"][k]]

    def slot(self, k: int) -> int:
        """The jig slot motion k was planned in."""
        return int(self.stored.arrays["motion_slot"][k])


def relations_of(result: Result | None) -> RelationsResult | None:
    return None if result is None else RelationsResult(result)


def motion_of(result: Result | None) -> MotionResult | None:
    return None if result is None else MotionResult(result)


PLAN_KIND = "plan"


@dataclass(frozen=True)
class PlanRun:
    """A stored plan run (`plan`, `plan --exact`, a selective plan, `choose`): its summary's
    keys in one place, read through typed properties; `save` refuses a key it does not know.

    A search's summary: the best plan (sequence, names, objectives, the three checks, steps,
    explanation) and how it was found; an exact run's: the optima and fronts; a selective
    plan's: the targets it frees and the parts it leaves. Arrays: the final populations and
    the front of a search (part ids), its statistics, `best`, `parts`.
    """

    stored: Run

    KIND = PLAN_KIND
    PLAN_KEYS = ("sequence", "names", "objectives", "available", "feasible", "stable", "steps",
                 "robot_simulated", "explanation")
    SEARCH_KEYS = ("seconds", "algorithm", "best_iteration", "searched", "found_by",
                   "suggestions", "final_available_rate", "search_front", "seeded", "vs_exact",
                   "locked", "proven", "unlock", "search_best", "cancelled")
    # exact runs: their optima and fronts; a search: its gap to them
    EXACT_KEYS = ("vs_exact", "seeded", "search_front", "optima", "optimal_sequences", "fronts",
                  "front_sequences", "fronts_seconds", "fronts_skipped", "states",
                  "state_layers")
    EXACT_RUN_KEYS = ("exact", "objective", "optimum", "states_seconds")
    # a selective plan: the targets it frees and the parts left assembled
    PARTIAL_KEYS = ("partial", "targets", "target_names", "not_freed", "left", "left_names",
                    "exact_search", "found_by", "states", "compared")
    SUMMARY_KEYS = tuple(dict.fromkeys(PLAN_KEYS + SEARCH_KEYS + EXACT_KEYS + EXACT_RUN_KEYS
                                       + PARTIAL_KEYS))

    MESSAGE_KEYS = ("explanation", "unlock")  # lists of lines, text or Advice (as data)

    @classmethod
    def check_keys(cls, summary: dict) -> dict:
        """The summary as it is stored: after checking that the class knows each of its keys
        (a programming error otherwise), its messages' advice as JSON."""
        unknown = sorted(set(summary) - set(cls.SUMMARY_KEYS))
        if unknown:
            raise ValueError(f"unknown plan run keys {unknown}: add them to PlanRun")
        return {k: [stored(x) for x in v] if k in cls.MESSAGE_KEYS and isinstance(v, list)
                else v for k, v in summary.items()}

    @classmethod
    def save(cls, store: Store, settings: dict, summary: dict, arrays: dict[str, np.ndarray],
             input_hash: str) -> int:
        """Store a plan run; returns its id."""
        return store.save_run(cls.KIND, settings, cls.check_keys(summary), arrays, input_hash)

    @classmethod
    def load(cls, store: Store, run_id: int | None = None) -> PlanRun:
        """A plan run (the latest by default); DspError naming the kind of another run."""
        run = store.load_run(run_id, kind=cls.KIND)
        if run.kind != cls.KIND:
            raise DspError(
                say(f"run {run.id} is a {run.kind} run, not a plan; list plans ",
                    Action("runs", store.name, verb="with"))
            )
        return cls(run)

    @property
    def id(self) -> int:
        return self.stored.id

    @property
    def settings(self) -> dict:
        return self.stored.settings

    @property
    def summary(self) -> dict:
        """The stored summary as it is: for JSON output and for `choose` to rewrite."""
        return self.stored.summary

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        return self.stored.arrays

    @property
    def revision(self) -> int:
        return self.stored.revision

    @property
    def created(self) -> datetime:
        return self.stored.created

    @property
    def input_hash(self) -> str:
        return self.stored.input_hash

    @property
    def has_plan(self) -> bool:
        """Whether the run found a sequence (a locked product's run stores an attempt too)."""
        return "sequence" in self.stored.summary

    @property
    def sequence(self) -> list[int]:
        """Part ids in removal order, root last (empty when the run found none)."""
        return list(self.stored.summary.get("sequence", []))

    @property
    def names(self) -> list[str]:
        return list(self.stored.summary.get("names", []))

    @property
    def objectives(self) -> dict[str, float]:
        return dict(self.stored.summary.get("objectives") or {})

    @property
    def available(self) -> bool:
        return bool(self.stored.summary.get("available", False))

    @property
    def feasible(self) -> bool:
        return bool(self.stored.summary.get("feasible", False))

    @property
    def stable(self) -> bool:
        return bool(self.stored.summary.get("stable", False))

    @property
    def steps(self) -> list[dict]:
        """Each step as stored (`PlanStep.to_json`)."""
        return list(self.stored.summary.get("steps") or [])

    @property
    def explanation(self) -> list[str | Advice]:
        """Why the plan is not available (each line text, or Advice: what to run, as data)."""
        return [Advice.from_json(x) for x in self.stored.summary.get("explanation") or []]

    @property
    def robot_simulated(self) -> bool | None:
        """False: planned from the matrices alone; None: a run from before it was kept."""
        return self.stored.summary.get("robot_simulated")

    @property
    def proven(self) -> bool:
        """Every reachable removal state was tried: no order exists, no search helps."""
        return bool(self.stored.summary.get("proven", False))

    @property
    def cancelled(self) -> str | None:
        """Where the operator stopped the search ("at generation 40 of 500, iteration 1 of
        10"): the plan is the best found until then. None: it ran through."""
        c = self.stored.summary.get("cancelled")
        if not c:
            return None
        return (f"at generation {c['generation']} of {c['generations']}, iteration "
                f"{c['iteration']} of {c['iterations']}")

    @property
    def seconds(self) -> float | None:
        s = self.stored.summary.get("seconds")
        return None if s is None else float(s)

    @property
    def best_iteration(self) -> int:
        return int(self.stored.summary.get("best_iteration", 0))

    @property
    def exact(self) -> bool:
        """Made by `plan --exact` (said by its settings and by its summary)."""
        return bool(self.stored.settings.get("exact", self.stored.summary.get("exact", False)))

    @property
    def states(self) -> int | None:
        """Reachable removal states an exact run or a selective plan went through."""
        return self.stored.summary.get("states")

    @property
    def found_by(self) -> str | None:
        """How the plan was found when the search alone did not (a walk, DP, a selective
        plan's method)."""
        return self.stored.summary.get("found_by")

    @property
    def fronts_skipped(self) -> dict[str, str]:
        """Pairs of objectives whose exact front was not computed, and why."""
        return dict(self.stored.summary.get("fronts_skipped") or {})

    @property
    def fronts_seconds(self) -> float:
        return float(self.stored.summary.get("fronts_seconds", 0.0))

    @property
    def seeded(self) -> dict:
        """How the search started from exact sequences: used, sequences, states, seconds."""
        return dict(self.stored.summary.get("seeded") or {})

    @property
    def search_front(self) -> dict:
        """The search's front: points, evaluations of its local search, complete, budget."""
        return dict(self.stored.summary.get("search_front") or {})

    @property
    def vs_exact(self) -> dict | None:
        """A search against the exact optima: gap, front_best, front_gap, fronts, source."""
        return self.stored.summary.get("vs_exact")

    @property
    def partial(self) -> bool:
        return bool(self.stored.summary.get("partial", False))

    @property
    def target_names(self) -> list[str]:
        return list(self.stored.summary.get("target_names") or [])

    @property
    def search_best(self) -> list[int] | None:
        """The search's own best sequence where an alternative was chosen as the plan."""
        return (self.stored.summary.get("search_best") or {}).get("sequence")

    @property
    def optima(self) -> dict[str, float]:
        """An exact run's optimum of each objective it computed (`--objective all`)."""
        return {k: v for k, v in (self.stored.summary.get("optima") or {}).items()
                if v is not None}

    @property
    def fronts(self) -> dict[str, list]:
        """An exact run's Pareto fronts: objective letters -> points."""
        return dict(self.stored.summary.get("fronts") or {})

    @property
    def objective(self) -> str | None:
        """The one objective (a letter) an exact run optimised, else None."""
        return self.stored.summary.get("objective")

    @property
    def optimum(self) -> float | None:
        return self.stored.summary.get("optimum")

    def extra(self) -> dict:
        """The keys an exact run, a search's comparison with it or a selective plan add to the
        plan's JSON, where the run has them."""
        s = self.stored.summary
        out = {k: s[k] for k in self.EXACT_KEYS if s.get(k) is not None}
        if self.partial:
            out.update({k: s[k] for k in self.PARTIAL_KEYS if k in s})
        return out


def plan_runs(store: Store) -> list[PlanRun]:
    """The product's plan runs, oldest first, without their arrays."""
    return [PlanRun(r) for r in store.list_runs(PLAN_KIND)]
