"""The plan input as the search, the checks and the suggestions read it from the store, its
context (labels, overrides, what the robot lacked), and the texts every planning stage shares:
why parts are locked, why a step is human, a sequence's summary."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from datetime import datetime

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.assembly import Assembly, root_index
from dspstudio.core.joints import apply_joints
from dspstudio.core.plan import PlanStep
from dspstudio.core.plan_settings import OBJECTIVES, PlanSettings
from dspstudio.core.sequence import (
    DIRECTIONS,
    HUMAN_TOOL,
    MotionTable,
    PlanInput,
    check_sequence,
    evaluate,
    robot_required,
)
from dspstudio.core.suggest import locked
from dspstudio.errors import DspError
from dspstudio.pipeline.readers import (
    apply_overrides,
    computed_if,
    load_relations,
    override_entries,
    stored_joints,
    with_overrides,
)
from dspstudio.pipeline.results import MOTION_KIND, PLAN_KIND, PlanRun, RelationsResult, motion_of
from dspstudio.pipeline.tools import changed_tools, load_tools
from dspstudio.store import Run, Store


@dataclass
class PlanContext:
    """A PlanInput with what the pipeline needs around it."""

    inp: PlanInput
    input_hash: str  # the store's plan_hash: geometry, labels, tool and matrix overrides
    raw_if: np.ndarray | None = None  # IF with overrides, before the joints (to re-apply them)
    manual: np.ndarray | None = None  # (N,) bool, human steps, as the joints were applied
    # what the robot simulation found lacking for a part without any motion, by matrix index
    robot_lacks: dict[int, str] = field(default_factory=dict)
    labels: list = field(default_factory=list)  # the parts' Labels, in matrix order
    overrides: list = field(default_factory=list)  # (j, i, k, free): set again over the joints

    def rejoint(self, captive: frozenset[int]) -> np.ndarray:
        """IF with the joints applied again, the nuts `captive` (matrix indices) captive."""
        joints = [replace(j, captive=True) if j.kind == "nut" and j.other in captive else j
                  for j in self.inp.joints]
        return with_overrides(apply_joints(self.raw_if, joints, self.manual), self.overrides)


def load_plan_input(store: Store, geometry_only: bool = False,
                    result: RelationsResult | None = None,
                    assembly: Assembly | None = None, human_fallback: bool = True
                    ) -> PlanContext:
    """Build the search input from the store; DspError when matrices are missing or stale.

    geometry_only: the matrices, labels and joints alone, without deciding tools (every robot
    part gets the placeholder tool "robot") or reading robot motions: what the analysis needs
    to find trapped groups, at a fraction of the time. result, assembly : the relations result
    and the product as stored (what the analysis just saved, and its product with the labels
    it saved), instead of reading them again. human_fallback : a part the robot cannot take
    out in a state is a human step there (METHOD's original rule without it: the robot must),
    except the parts the operator gave to the robot (`robot` label or a robot tool).
    """
    rel = load_relations(store) if result is None else result  # DspError when missing, stale
    name = store.name
    input_hash = store.plan_hash()
    assignment = None if geometry_only else load_tools(store)  # every part's tool, decided once
    if_, _ = apply_overrides(store, rel)  # the operator's overrides win over computed entries
    ids = rel.parts
    assembly = store.load_assembly() if assembly is None else assembly
    by_id = {p.id: p for p in assembly.parts}
    table = {r["id"]: r for r in store.part_table()}
    missing = [int(i) for i in ids if int(i) not in by_id]
    active = [p.id for p in assembly.active()]
    if missing or sorted(active) != sorted(ids.tolist()):
        raise DspError(
            say(f"the relation matrices of {name} do not match its parts; ",
                Action("analyze", name, verb="run", then="again"))
        )
    parts = [by_id[int(i)] for i in ids]
    tools = ([HUMAN_TOOL if p.labels.task == "manual" or p.labels.tool == HUMAN_TOOL
              else "robot" for p in parts]
             if assignment is None else [assignment.tools[p.id] for p in parts])
    root = root_index(parts, {i: r["volume"] for i, r in table.items()})
    # threaded joints: the nut before its bolt, fasteners along their axes (core.joints)
    joints = stored_joints(rel)
    manual = np.array([p.labels.task == "manual" or t == HUMAN_TOOL for p, t in zip(parts, tools)])
    axes = rel.axes
    if np.any(axes):  # rows 6, 7: each fastener along its own oblique axis (+, -)
        if_ = np.concatenate([np.asarray(if_, bool), computed_if(rel)[1].astype(bool)])
    raw_if = if_
    overrides = override_entries(store, rel)
    if_ = with_overrides(apply_joints(if_, joints, manual), overrides)
    motion, lacks = None, {}
    mres = None if geometry_only else motion_of(store.load_result(MOTION_KIND))
    if mres is not None:
        if store.is_stale(mres):
            raise DspError(
                say(f"the robot motions of {name} are stale (geometry or labels changed); run "
                    "the robot simulation again (", Action("simulate", name), ")")
            )
        now = {p.id: t for p, t in zip(parts, tools, strict=True)}
        changed = [by_id[i].name for i in changed_tools(mres, now)]
        if changed:
            raise DspError(
                say(f"the robot motions of {name} were simulated with other tools for "
                    f"{', '.join(changed)} (a tool changed since); ",
                    Action("simulate", name, verb="run", then="again"))
            )
        # a part whose decided tool found no motion, and another tool did, uses that one
        used = mres.motion_tools
        tools = [used.get(str(p.id), t) for p, t in zip(parts, tools, strict=True)]
        motion = _motion_in_order(mres.arrays, ids)
        why = mres.reasons
        lacks = {k: str(why[str(int(i))]) for k, i in enumerate(ids) if why.get(str(int(i)))}
        flexible = np.array([p.labels.flexible for p in parts], dtype=bool)
        motion = motion.with_withdrawal(if_, flexible)
    inp = PlanInput(
        ids=ids,
        names=[p.name for p in parts],
        if_=if_,
        cs=rel.cs,
        ct=rel.ct,
        com=np.array([table[p.id]["com"] for p in parts], dtype=float),
        tasks=[p.labels.task for p in parts],
        tools=tools,
        value=np.array([p.labels.value for p in parts]),
        flexible=np.array([p.labels.flexible for p in parts]),
        root=root,
        motion=motion,
        joints=joints,
        axes=axes,
        strict=np.array([not human_fallback or robot_required(p.labels.tool) for p in parts],
                        dtype=bool),
    )
    return PlanContext(inp, input_hash, raw_if, manual, lacks, [p.labels for p in parts],
                       overrides)


def _motion_in_order(m: dict[str, np.ndarray], ids: np.ndarray) -> MotionTable:
    """The motion table with parts and MF columns in relation-matrix order."""
    mids = np.asarray(m["parts"], dtype=np.int64)
    pos = {int(i): k for k, i in enumerate(ids)}
    if sorted(mids.tolist()) != sorted(ids.tolist()):
        raise DspError("the robot motions were computed for other parts; run the simulation again")
    col = np.array([int(np.flatnonzero(mids == i)[0]) for i in ids])
    part = np.array([pos[int(mids[k])] for k in m["motion_part"]], dtype=np.int64)
    mf = np.asarray(m["mf"], dtype=bool)[:, col] if len(part) else np.zeros((0, len(ids)), bool)
    return MotionTable(
        part=part,
        mf=mf,
        length=np.asarray(m["motion_length"], dtype=float),
        direction=np.asarray(m["motion_direction"], dtype=np.int64),
    )


def locked_parts(inp: PlanInput) -> list[int]:
    """Parts that no order can take out with the root present (core.suggest.locked)."""
    return locked(inp)


def never_explanation(inp: PlanInput, never: list[int], states: int) -> list[str]:
    """Why no sequence is available when every reachable removal state was visited: the parts
    no state lets out, what blocks each in the assembled product, and its neighbours (a part
    leaves only while it touches one that stays)."""
    names = ", ".join(inp.names[k] for k in never)
    out = [f"no available sequence with straight withdrawals (all {states:,} reachable removal "
           f"states tried): no order can take out {names}"]
    everyone = list(range(inp.n))
    for k in never:
        parts = []
        for j in inp.rows_of(k):
            b = [i for i in everyone if i != k and not inp.if_[j, i, k]]
            d = inp.direction_label(inp.directions[j], k)
            parts.append(f"{d} by {', '.join(inp.names[i] for i in b)}" if b else f"{d} free")
        near = [inp.names[i] for i in everyone if i != k and inp.ct[i, k]]
        out.append(f"{inp.names[k]} is blocked " + "; ".join(parts) + f"; it touches only "
                   f"{', '.join(near) or 'nothing'} (it may leave only while one of those stays)")
    return out


def lock_explanation(inp: PlanInput, locked: list[int]) -> list[str]:
    """Why each locked part cannot leave: the locked parts (and the root) in each direction,
    and, for a part free along some direction, that no robot motion of it is clear, or that
    the rest would come apart without it."""
    stay = locked + [inp.root]
    details = []
    involved = set(locked)
    no_motion = []
    for k in locked:
        parts, free = [], []
        for j in inp.rows_of(k):
            d = inp.direction_label(inp.directions[j], k)
            b = [i for i in stay if i != k and not inp.if_[j, i, k]]
            involved.update(b)
            if b:
                parts.append(f"{d} by {', '.join(inp.names[i] for i in b)}")
            else:
                free.append(d)
        text = f"{inp.names[k]} is blocked " + "; ".join(parts)
        if inp.motion is not None and inp.needs_motion[k] and free:
            no_motion.append(k)
            text += (
                f"; free along {', '.join(free)}, but it must be taken out by the robot and no "
                f"robot motion ({inp.tools[k]}) is clear of the parts that stay"
            )
        details.append(text)
    names = [inp.names[k] for k in locked]  # the root is named on its own, not counted
    root = f" (with the root {inp.names[inp.root]})" if inp.root in involved else ""
    if not no_motion:
        head = (
            f"no available sequence with straight withdrawals: {len(locked)} part(s) lock each "
            f"other{root}: {', '.join(names)}"
        )
    else:
        blocked = len(locked) - len(no_motion)
        head = (
            f"no available sequence: {len(locked)} part(s) can never be taken out{root}: "
            f"{', '.join(names)} ({blocked} blocked in every direction, {len(no_motion)} "
            f"without a robot motion clear of the parts that stay: "
            f"{', '.join(inp.names[k] for k in no_motion)})"
        )
    return [head, *details]


def human_reason(ctx: PlanContext, st) -> str:
    """Why a human takes the part of a step out: the operator's or a name's label, or what the
    robot lacked (no motion at all, as the simulation found; or every motion meets a part still
    there)."""
    inp, k = ctx.inp, st.part
    lab = ctx.labels[k] if ctx.labels else None
    if inp.tools[k] == HUMAN_TOOL and lab is not None and lab.tool:
        return "the operator gave it to a human (tool human)"
    if inp.manual[k]:
        src = (lab.source.get("task", "") if lab is not None else "") or "label"
        why = {"operator": "the operator's label", "name": "its name",
               "inferred": "its shape"}.get(src, "its label")  # fmt: skip
        return f"task manual ({why})"
    tool = inp.tools[k]
    if st.motion_blockers:
        names = ", ".join(inp.names[i] for i in st.motion_blockers)
        return f"each robot motion of it ({tool}) meets {names}, still there at this step"
    if k in ctx.robot_lacks:
        return f"the robot ({tool}) cannot take it out: {ctx.robot_lacks[k]}"
    return f"the robot ({tool}) has no motion for it"


def plan_steps(ctx: PlanContext, seq: np.ndarray, settings: PlanSettings) -> list[PlanStep]:
    """Per step: part, name, agent, tool, direction, ok and reasons (indices -> ids); a human
    step says why it is human."""
    inp = ctx.inp
    out = []
    for st in check_sequence(inp, seq, settings):
        k = st.part
        last = st.step == inp.n - 1
        human = not st.robot
        d = st.direction  # the preferred free one (evaluate's)
        if st.motion is not None:
            d = DIRECTIONS[int(inp.motion.direction[st.motion])]
        out.append(PlanStep(
            part=int(inp.ids[k]),
            name=inp.names[k],
            agent="human" if human else "robot",
            tool=HUMAN_TOOL if human else inp.tools[k],
            direction=d if not last else None,
            ok=st.ok,
            reasons=st.reasons(inp),
            motion=None if st.motion is None or human else int(st.motion),
            why_human=human_reason(ctx, st) if human and not last else None,
            robot_tool=inp.tools[k] if human and inp.tools[k] != HUMAN_TOOL else None,
        ))
    return out


def objective_dict(F: np.ndarray) -> dict[str, float]:
    return {name: float(F[i]) for i, name in enumerate(OBJECTIVES)}


def plan_summary(ctx: PlanContext, seq: np.ndarray, settings: PlanSettings) -> dict:
    ev = evaluate(ctx.inp, seq[None, :], settings)
    return {
        "sequence": [int(ctx.inp.ids[k]) for k in seq],
        "names": [ctx.inp.names[k] for k in seq],
        "objectives": objective_dict(ev.F[0]),
        "available": bool(ev.available[0]),
        "feasible": bool(ev.feasible[0]),
        "stable": bool(ev.stable[0]),
        "steps": [st.to_json() for st in plan_steps(ctx, seq, settings)],
        # False: made from the matrices alone, robot steps unchecked for reach and collisions
        "robot_simulated": ctx.inp.motion is not None,
    }


@dataclass
class PlanOutcome:
    """What `plan` did: the stored run, whether its best plan is available, and why not."""

    run_id: int
    available: bool
    explanation: list[str]
    summary: dict

    @property
    def run(self) -> PlanRun:
        """The stored run's summary, read through PlanRun (without reading the store again)."""
        return PlanRun(Run(self.run_id, PLAN_KIND, {}, self.summary, {}, "", datetime.now()))


def explain_steps(summary: dict) -> list[str]:
    lines = ["the best sequence found is not available:"]
    for i, st in enumerate(summary["steps"], start=1):
        for r in st["reasons"]:
            lines.append(f"step {i}: {r}")
    return lines
