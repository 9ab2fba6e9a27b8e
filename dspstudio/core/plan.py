"""A removal plan and its steps: the one type that search results, show, export, the guide, MCAP
and the TUI share, with its JSON (the shape `dspstudio show --json` prints)."""

from __future__ import annotations

from dataclasses import dataclass, field

STEP_KEYS = ("part", "name", "agent", "tool", "direction", "ok", "reasons")


@dataclass
class Trajectory:
    """A robot step's joint trajectory: points (P, J) joint positions at times (P,) seconds."""

    joint_names: list[str]
    points: list[list[float]]
    times: list[float]

    def to_json(self) -> dict:
        return {"joint_names": self.joint_names, "points": self.points, "times": self.times}

    @classmethod
    def from_json(cls, d: dict) -> Trajectory:
        return cls(list(d.get("joint_names", [])), d["points"], d["times"])


@dataclass
class PlanStep:
    """One removal: which part, by whom (human or robot), with which tool, along which direction
    (None for the root, which stays), whether it passes every check and why not."""

    part: int
    name: str
    agent: str = "human"  # "human" or "robot"
    tool: str | None = None  # an end-effector (E1-E7) or "human"
    direction: str | None = None  # "+x" ... "-z"
    ok: bool = True
    reasons: list[str] = field(default_factory=list)
    motion: int | None = None  # the stored motion this robot step uses (index in its result)
    contact: list[float] | None = None  # (7,) xyz + quaternion wxyz, product frame
    slot: int | None = None
    trajectory: Trajectory | None = None
    # a robot step whose tool differs from the previous robot step's: {"from", "to", "seconds"}
    # (seconds None without stored paths to the rack), the change at the rack made before it
    tool_change: dict | None = None
    # a human step: why a human takes it out (a label, or what the robot lacked), and the robot
    # tool it would have had
    why_human: str | None = None
    robot_tool: str | None = None

    @property
    def robot(self) -> bool:
        return self.agent == "robot"

    def to_json(self) -> dict:
        out = {k: getattr(self, k) for k in STEP_KEYS}
        if self.motion is not None:
            out["motion"] = self.motion
        if self.contact is not None:
            out["contact"] = self.contact
        if self.slot is not None:
            out["slot"] = self.slot
        if self.trajectory is not None:
            out["trajectory"] = self.trajectory.to_json()
        if self.tool_change is not None:
            out["tool_change"] = self.tool_change
        if self.why_human is not None:
            out["why_human"] = self.why_human
        if self.robot_tool is not None:
            out["robot_tool"] = self.robot_tool
        return out

    @classmethod
    def from_json(cls, d: dict) -> PlanStep:
        part = int(d["part"])
        traj = d.get("trajectory")
        return cls(
            part=part,
            name=str(d.get("name", part)),
            agent=str(d.get("agent", "human")),
            tool=d.get("tool"),
            direction=d.get("direction"),
            ok=bool(d.get("ok", True)),
            reasons=list(d.get("reasons") or []),
            motion=None if d.get("motion") is None else int(d["motion"]),
            contact=None if d.get("contact") is None else list(d["contact"]),
            slot=None if d.get("slot") is None else int(d["slot"]),
            trajectory=Trajectory.from_json(traj) if isinstance(traj, dict) else None,
            tool_change=dict(d["tool_change"]) if isinstance(d.get("tool_change"), dict)
            else None,
            why_human=d.get("why_human"),
            robot_tool=d.get("robot_tool"),
        )


@dataclass
class Plan:
    """A removal sequence of part ids (root last), its objectives and checks, and its steps.

    extra : what only some plans carry, as stored: an exact run's optima and fronts, a search's
            gap to them (`vs_exact`), a selective plan's targets and the parts it leaves
    """

    sequence: list[int]
    steps: list[PlanStep]
    names: list[str] = field(default_factory=list)
    objectives: dict[str, float] = field(default_factory=dict)
    available: bool = True
    feasible: bool = True
    stable: bool = True
    run: int | None = None
    explanation: list = field(default_factory=list)  # lines: text, or Advice (dspstudio/advice)
    stale: bool = False
    exact: bool = False
    robot_simulated: bool | None = None  # None: a run from before it was kept
    search_best: list[int] | None = None  # a chosen alternative: the search's best sequence
    alternative: bool = False  # another sequence of a run, not its plan
    extra: dict = field(default_factory=dict)

    @property
    def partial(self) -> bool:
        """A selective plan: it frees some targets and leaves other parts assembled."""
        return bool(self.extra.get("partial"))

    @property
    def left(self) -> list[int]:
        return [int(i) for i in self.extra.get("left", [])] if self.partial else []

    @property
    def left_names(self) -> list[str]:
        return list(self.extra.get("left_names", []))

    @property
    def target_names(self) -> list[str]:
        return list(self.extra.get("target_names", []))

    def to_json(self) -> dict:
        """The JSON of `dspstudio show --json` (and of the plan part of `export --json`)."""
        head = {"run": self.run, "sequence": self.sequence, "names": self.names,
                "objectives": self.objectives, "available": self.available,
                "feasible": self.feasible, "stable": self.stable}
        steps = [st.to_json() for st in self.steps]
        if self.alternative:
            return {**head, "robot_simulated": self.robot_simulated, "steps": steps,
                    "explanation": self.explanation, "stale": self.stale, "exact": self.exact,
                    "alternative": True, **self.extra}
        return {**head, "steps": steps, "explanation": self.explanation, "stale": self.stale,
                "exact": self.exact, "robot_simulated": self.robot_simulated,
                "search_best": self.search_best, **self.extra}

    @classmethod
    def from_json(cls, d: dict) -> Plan:
        known = {"run", "sequence", "names", "objectives", "available", "feasible", "stable",
                 "steps", "explanation", "stale", "exact", "robot_simulated", "search_best",
                 "alternative"}
        return cls(
            sequence=[int(i) for i in d.get("sequence", [])],
            steps=[PlanStep.from_json(st) for st in d.get("steps", [])],
            names=list(d.get("names", [])),
            objectives=dict(d.get("objectives") or {}),
            available=bool(d.get("available", True)),
            feasible=bool(d.get("feasible", True)),
            stable=bool(d.get("stable", True)),
            run=d.get("run"),
            explanation=list(d.get("explanation") or []),
            stale=bool(d.get("stale", False)),
            exact=bool(d.get("exact", False)),
            robot_simulated=d.get("robot_simulated"),
            search_best=d.get("search_best"),
            alternative=bool(d.get("alternative", False)),
            extra={k: v for k, v in d.items() if k not in known},
        )


def tool_changes(steps: list[PlanStep]) -> dict[int, tuple[str, str]]:
    """The tool changes of a plan's steps: {index of the robot step: (old tool, new tool)}
    where a robot step's tool differs from the previous robot step's (the human steps between
    leave the tool mounted; the first robot step's tool is mounted before the plan starts).

    steps : in plan order; the last (the root, which stays on its jig) is no motion.
    """
    out, prev = {}, None
    for i, st in enumerate(steps[:-1]):
        if not st.robot or not st.tool:
            continue
        if prev is not None and st.tool != prev:
            out[i] = (prev, st.tool)
        prev = st.tool
    return out


def tool_change_text(change: dict) -> str:
    """ "tool change E4 -> E2 at the rack, 9.1 s" of a step's `tool_change` (no time when the
    paths to the rack are not stored)."""
    secs = change.get("seconds")
    return (f"tool change {change['from']} -> {change['to']} at the rack"
            + (f", {secs:.1f} s" if secs is not None else ""))  # fmt: skip


def robot_time_text(robot_seconds: float, change_seconds: float | None) -> str:
    """ "robot time 20.0 s (tool changes 10.5 s)": a plan's robot time."""
    return (f"robot time {robot_seconds:.1f} s"
            + (f" (tool changes {change_seconds:.1f} s)" if change_seconds else ""))  # fmt: skip


def plan_time_text(extra: dict) -> str:
    """ "9 robot steps, 3 human steps; robot time 80.0 s (tool changes 10.5 s), human time
    36.0 s, total 116.0 s" of a shown plan's extra (or its JSON); the robot time alone of a plan
    `show` did not count the steps of, "" when neither is known."""
    times = []
    if extra.get("robot_seconds") is not None:
        times.append(robot_time_text(extra["robot_seconds"], extra.get("tool_change_seconds")))
    if "human_steps" not in extra:
        return ", ".join(times)
    r, h = extra["robot_steps"], extra["human_steps"]
    head = f"{r} robot step{'s' * (r != 1)}, {h} human step{'s' * (h != 1)}"
    times.append(f"human time {extra['human_seconds']:.1f} s")
    if extra.get("total_seconds") is not None:
        times.append(f"total {extra['total_seconds']:.1f} s")
    return head + "; " + ", ".join(times)
