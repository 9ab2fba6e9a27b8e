"""The robot stage: tools per part, robot simulation into result "motion", MCAP of a plan."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dspstudio.advice import Action, Advice, say
from dspstudio.core.assembly import root_index
from dspstudio.core.plan import Plan
from dspstudio.core.robot.feasibility import motion_arrays
from dspstudio.core.robot.feasibility import simulate as simulate_parts
from dspstudio.core.robot.settings import RobotSettings
from dspstudio.core.robot.toolchange import change_arrays
from dspstudio.core.robot.tools import HUMAN, ROBOT, TOOL_NAMES
from dspstudio.core.robot.workcell import load_workcell
from dspstudio.errors import DspError
from dspstudio.pipeline.product import edit_labels, select_part
from dspstudio.pipeline.readers import computed_if, load_relations, stored_joints
from dspstudio.pipeline.results import MOTION_KIND, MotionResult, motion_of
from dspstudio.pipeline.tools import changed_tools, decide_tools, load_tools, save_tools
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store

KIND = MOTION_KIND

__all__ = [
    "KIND",
    "SimulationSummary",
    "export_mcap",
    "run_robot_for_demo",
    "set_tool",
    "simulate",
    "stored_motions",
    "tool_table",
]


@dataclass
class SimulationSummary:
    """What one robot simulation did, for the CLI, the TUI and the demo."""

    product: str
    parts: int
    robot_parts: int
    motions: int
    unreachable: list[str]
    seconds: float
    workers: str
    median_plan_s: float
    per_part: list[dict] = field(default_factory=list)
    # tool changes: the tools with a path to the rack, the time it took, why a tool has none
    rack_tools: list[str] = field(default_factory=list)
    rack_s: float = 0.0
    rack_reasons: dict[str, str] = field(default_factory=dict)

    def by_tool(self) -> dict[str, tuple[int, int]]:
        """{tool: (robot parts with a motion, robot parts)} of the robot parts, by tool."""
        out: dict[str, list[int]] = {}
        for r in self.per_part:
            if r["tool"] == HUMAN or r.get("root"):
                continue
            got = out.setdefault(r["tool"], [0, 0])
            got[0] += r["motions"] > 0
            got[1] += 1
        return {t: (a, b) for t, (a, b) in sorted(out.items())}

    def describe(self) -> str | Advice:
        reached = sum(a for a, _ in self.by_tool().values())
        tools = ", ".join(f"{t} {a}/{b}" for t, (a, b) in self.by_tool().items())
        s = (
            f"robot motions of {self.product}: {self.motions} motions in {self.seconds:.1f} s "
            f"on {self.workers} (median RRT-Connect query {self.median_plan_s * 1000:.0f} ms)"
        )
        if self.rack_tools:
            s += (f"; paths to the tool rack for {', '.join(self.rack_tools)} in "
                  f"{self.rack_s:.1f} s")  # fmt: skip
        if self.rack_reasons:
            s += (f"; {', '.join(self.rack_reasons.values())} (no tool change to "
                  f"{', '.join(self.rack_reasons)} can be exported; move the rack)")  # fmt: skip
        s += f"\n{reached} of {self.robot_parts} robot parts got a robot motion"
        if tools:
            s += f" (by tool: {tools})"
        if self.unreachable:
            return say(s, f"; a human takes out the {len(self.unreachable)} without one: "
                       f"{', '.join(self.unreachable)} (why: ", Action("tools", self.product),
                       ")")
        return s


def simulate(
    store: Store,
    workcell: str | Path | None = None,
    settings: RobotSettings | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress = null_progress,
) -> SimulationSummary:
    """Simulate the robot for every robot-handled part and store result "motion".

    A robot part without any motion does not stop the product: it is listed in
    meta["unreachable"] with what the robot lacked (meta["reasons"], meta["diagnostics"]), and
    the plan makes it a human step. Nothing is written before the simulation is complete, so a
    cancel leaves the store as it was.
    """
    from dspstudio.core.parallel import run_chunks

    s = settings or RobotSettings()
    t0 = time.perf_counter()
    rel = load_relations(store)  # DspError when missing or stale
    wc = load_workcell(workcell)  # fail early on a bad file
    input_hash = store.assembly_hash()
    # the one decision of the tools, with this workcell's library; the simulation takes each
    # part's decided tool as given (as if overridden), so it cannot decide otherwise
    assignment = decide_tools(store, workcell, s, save=False)  # kept with the motions
    ids = rel.parts
    by_id = {p.id: p for p in store.load_assembly().parts}
    parts = [
        replace(by_id[int(i)], labels=replace(by_id[int(i)].labels,
                                              tool=assignment.tools[int(i)]))
        for i in ids
    ]  # fmt: skip

    def runner(fn, chunks, shared, prog):
        return run_chunks(fn, chunks, shared=shared, workers=workers, scheduler=scheduler,
                          progress=prog, message="robot simulation")  # fmt: skip

    root = root_index(parts, {r["id"]: r["volume"] for r in store.part_table()})
    from dspstudio.core.robot.feasibility import fastener_outs

    results = simulate_parts(
        parts, computed_if(rel)[0], None if workcell is None else str(workcell), s,
        progress, runner, root, fastener_outs(stored_joints(rel), parts),
    )  # fmt: skip
    unreachable = [r for r in results if r.tool != HUMAN and not r.motions and r.part != root]
    arrays = motion_arrays(results, len(parts), wc.arm.dof)
    arrays["parts"] = ids
    # tool changes: a path to the rack per tool the robot parts use, when they use several
    used = sorted({r.used for r in results if r.tool != HUMAN and r.motions})
    changes, change_reasons = {}, {}
    t_rack = time.perf_counter()
    if len(used) > 1:
        from dspstudio.core.robot.feasibility import build_worlds
        from dspstudio.core.robot.ik import BatchIK
        from dspstudio.core.robot.toolchange import plan_dock_paths

        progress(0, 1, "robot: paths to the tool rack")
        changes, change_reasons = plan_dock_paths(wc, used, build_worlds(wc, parts),
                                                  BatchIK(wc.arm, s), s)  # fmt: skip
    arrays.update(change_arrays(changes, wc.change_s, wc.arm.dof))
    rack_s = time.perf_counter() - t_rack
    plan_times = [t for r in results for t in r.plan_times]
    seconds = time.perf_counter() - t0
    where = f"Dask at {scheduler}" if scheduler else f"{workers or 'all'} local worker(s)"
    meta = {
        "joint_names": wc.arm.joint_names,
        "tools": {str(p.id): r.tool for p, r in zip(parts, results, strict=True)},
        # the tool of each part's motions where the decided one found none and another did
        "motion_tools": {str(p.id): r.used for p, r in zip(parts, results, strict=True)
                         if r.motions and r.used != r.tool},
        "settings": s.as_dict(),
        "workcell": wc.as_dict(),
        "unreachable": [int(parts[r.part].id) for r in unreachable],
        "reasons": {str(parts[r.part].id): r.reason for r in results if r.reason},
        # per part and its tool: contacts found, free of the part, reachable, with a motion
        "diagnostics": {str(parts[r.part].id): _diagnostics(r, r.part == root)
                        for r in results if r.tool != HUMAN},
        "seconds": seconds,
        "plan_times": plan_times,
        "workers": where,
        "root": int(parts[root].id),
        "tool_changes": {
            "tools": used,
            "dock_seconds": {t: p.duration for t, p in changes.items()},
            "dwell_s": wc.change_s,
            "reasons": change_reasons,
            "seconds": rack_s,
        },
    }
    save_tools(store, assignment)
    MotionResult.save(store, arrays, meta, input_hash)
    per_part = [
        {
            "id": int(parts[r.part].id),
            "name": parts[r.part].name,
            "tool": r.tool,
            "contacts": r.contacts,
            "kept": r.kept,
            "motions": len(r.motions),
            "reason": r.reason,
            **_diagnostics(r, r.part == root),
        }
        for r in results
    ]
    return SimulationSummary(
        store.name,
        len(parts),
        sum(r.tool != HUMAN for r in results) - (results[root].tool != HUMAN),
        len(arrays["motion_part"]),
        [parts[r.part].name for r in unreachable],
        seconds,
        where,
        float(np.median(plan_times)) if plan_times else 0.0,
        per_part,
        sorted(changes),
        rack_s,
        change_reasons,
    )


def _diagnostics(r, root: bool) -> dict:
    """What the simulation found for one robot part: contacts sampled, free of the part itself,
    reachable (IK solved and the arm clear in some slot), motions kept."""
    return {"tool": r.tool, "contacts": r.contacts, "kept": r.kept, "reachable": r.reachable,
            "motions": len(r.motions), "root": root, "reason": r.reason,
            "failures": dict(r.failures), "used": r.used or None}


def motion_tools_stale(store: Store) -> bool:
    """True when the stored motions used other tools than the current assignment."""
    m = motion_of(store.load_result(KIND))
    return m is not None and bool(changed_tools(m, load_tools(store).tools))


def found_text(d: dict | None) -> str:
    """One line of what the simulation found for a part (`tool_table`'s "simulated")."""
    if d is None:
        return ""
    if d["root"]:
        return "the root stays on its jig"
    counts = (f"{d['contacts']} contacts, {d['kept']} free of the part, {d['reachable']} "
              f"reachable, {d['motions']} motions")
    if d["motions"] and d.get("used") and d["used"] != d.get("tool"):
        return f"{counts}; {d['reason']}"
    return counts + (f"; no motion: {d['reason']}" if not d["motions"] else "")


def _simulated(store: Store, assignment) -> dict[int, dict]:
    """Part id -> what the last simulation found for it (`_diagnostics`), for the parts it
    simulated with the tool they have now; {} before a simulation or when it is stale."""
    m = motion_of(store.load_result(KIND))
    if m is None or store.is_stale(m):
        return {}
    return {int(k): d for k, d in m.diagnostics.items()
            if assignment.tools.get(int(k)) == d.get("tool")}  # fmt: skip


def robot_found(store: Store, assignment=None) -> dict[int, str]:
    """Part id -> `found_text` of the last simulation (see `_simulated`)."""
    found = _simulated(store, assignment or load_tools(store))
    return {i: found_text(d) for i, d in found.items()}


def tool_table(store: Store) -> list[dict]:
    """Each non-ignored part's tool and why (operator overrides marked)."""
    out = []
    assignment = load_tools(store)
    found = _simulated(store, assignment)
    for r in store.part_table():
        if r["ignore"] or r.get("permanent"):
            continue
        d = found.get(r["id"])
        out.append(
            {
                "id": r["id"],
                "name": r["name"],
                "task": r["task"],
                "tool": assignment.tools[r["id"]],
                "reason": assignment.reasons[r["id"]],
                "override": r["tool"],
                # of the last simulation (None before it): contacts found, free of the part,
                # reachable, motions, and why none
                "simulated": None if d is None else {k: d.get(k) for k in (
                    "contacts", "kept", "reachable", "motions", "reason", "root", "used")},
            }
        )
    return out


def set_tool(store: Store, part: str, tool: str | None) -> dict:
    """Override a part's tool as an operator edit: "E1".."E7" (the robot with that tool), "robot"
    (the robot, tool by the rules), both without the human fallback, or "human"; None or ""
    clears."""
    part_id = select_part(store, part, "part")
    value = (tool or "").strip()
    if value:
        value = value.lower() if value.lower() in (HUMAN, ROBOT) else value.upper()
        if value not in (HUMAN, ROBOT) and value not in TOOL_NAMES:
            raise DspError(f"unknown tool {tool!r}; use one of {', '.join(TOOL_NAMES)}, robot "
                           "(the robot, tool by the rules) or human")
    (row,) = edit_labels(store, [part_id], tool=value)  # the label edit of every front end
    assignment = load_tools(store)
    return {
        "id": part_id,
        "name": row["name"],
        "tool": assignment.tools[part_id],
        "reason": assignment.reasons[part_id],
    }


def run_robot_for_demo(store: Store, progress: Progress = null_progress, echo=print) -> None:
    """The demo's robot stage: simulate with the default workcell, say what happened."""
    summary = simulate(store, progress=progress)
    echo(summary.describe())


def stored_motions(store: Store) -> tuple[dict | None, str]:
    """The stored motion arrays (with "joint_names") when they are of the present geometry, and
    the workcell file they were made in ("" when none is recorded): what the MCAP carries for
    `dspstudio verify`."""
    m = motion_of(store.load_result(KIND))
    if m is None or m.input_hash != store.assembly_hash():
        return None, ""
    return {**m.arrays, "joint_names": m.joint_names}, m.workcell_source


def export_mcap(store: Store, plan: Plan, path: Path | str) -> None:
    """Write a plan's robot steps as MCAP, unverified (`dspstudio export --mcap` verifies).

    plan : as `show` gives it; steps lacking a trajectory take it from the stored motions.
    """
    from dspstudio.core.export.mcap import write_mcap

    motions, workcell = stored_motions(store)
    write_mcap(path, plan, motions, store.name, workcell)


def settings_with(**changes) -> RobotSettings:
    """RobotSettings with some fields changed (for the CLI options)."""
    return replace(RobotSettings(), **{k: v for k, v in changes.items() if v is not None})
