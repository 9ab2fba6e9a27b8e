"""A part's tool, decided in one place: labels, operator overrides and the workcell's tools.

`decide_tools` assigns every part's end-effector (METHOD section 6, `assign_tool`) with the tool
library of a workcell and stores the assignment as result "tools", with the assembly hash and the
overrides it was decided from; the robot simulation, the plan, `dspstudio tools` and the TUI read
it (`load_tools`), so they never disagree on a tool.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.tools import DEFAULT_TOOLS, HUMAN, Tool, assign_tool, tools_from_dict
from dspstudio.errors import DspError
from dspstudio.pipeline.results import MotionResult
from dspstudio.store import Result, Store

KIND = "tools"
# the robot settings the tool rules read (the others change motions, not tools)
RULE_SETTINGS = (
    "grip_clearance",
    "long_part_ratio",
    "thread_fit",
    "socket_fit",
    "thread_sections",
    "flat_normal_tol",
    "flat_offset_tol",
)


@dataclass
class ToolAssignment:
    """Every part's tool ("E1".."E7" or "human") and why, by store id.

    rules      : the tool library fields and rule settings that differ from the defaults
                 ({"tools": {"E1": {"stroke": 0.09}}, "settings": {...}}; {} = the defaults)
    input_hash : the store's assembly hash when the assignment was decided
    """

    tools: dict[int, str]
    reasons: dict[int, str]
    rules: dict
    input_hash: str
    meta: dict = field(default_factory=dict, repr=False)  # as stored

    def human(self, part_id: int) -> bool:
        return self.tools.get(part_id) == HUMAN


def changed_tools(motion: MotionResult, tools: dict[int, str]) -> list[int]:
    """Ids (in `tools` order) of the parts that the stored robot motions were simulated with
    another tool than `tools` gives them; parts the simulation did not record are not counted.
    The assembly hash leaves the tool override out, so a tool change is detected here."""
    stored = motion.tools
    return [i for i, tool in tools.items() if stored.get(str(i), tool) != tool]


def rules_of(tools: dict[str, Tool] | None, settings: RobotSettings | None) -> dict:
    """What of a tool library and robot settings differs from the defaults (JSON-ready)."""
    rules: dict = {}
    lib = {}
    for name, tool in (tools or DEFAULT_TOOLS).items():
        base = DEFAULT_TOOLS.get(name)
        diff = {
            f.name: getattr(tool, f.name)
            for f in fields(Tool)
            if base is None or getattr(tool, f.name) != getattr(base, f.name)
        }
        if diff:
            lib[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in diff.items()}
    if lib:
        rules["tools"] = lib
    s = settings or DEFAULT_SETTINGS
    changed = {
        k: getattr(s, k) for k in RULE_SETTINGS if getattr(s, k) != getattr(DEFAULT_SETTINGS, k)
    }
    if changed:
        rules["settings"] = changed
    return rules


def _library(rules: dict) -> tuple[dict[str, Tool], RobotSettings]:
    tools = tools_from_dict(rules.get("tools", {}))
    settings = replace(DEFAULT_SETTINGS, **rules.get("settings", {}))
    return tools, settings


def _overrides(store: Store) -> dict[str, str]:
    return {str(r["id"]): r["tool"] for r in store.part_table() if r["tool"]}


def stored_rules(store: Store) -> dict:
    """The tool rules of the stored assignment ({} = the defaults, also when none is stored)."""
    res = store.load_result(KIND)
    return {} if res is None else res.meta.get("rules", {})


def _part_key(p: Part) -> str:
    """What one part's tool depends on, besides the rules: its mesh, task and override."""
    h = hashlib.sha256(np.ascontiguousarray(p.vertices).tobytes())
    h.update(np.ascontiguousarray(p.faces).tobytes())
    h.update(f"{p.labels.task}|{p.labels.tool}".encode())
    return h.hexdigest()


def decide_tools(
    store: Store,
    workcell: str | Path | None = None,
    settings: RobotSettings | None = None,
    rules: dict | None = None,
    save: bool = True,
) -> ToolAssignment:
    """Decide every part's tool and store the assignment (result "tools") with its hash.

    The tool library is the workcell file's (`workcell`, the built-in one when None) with the
    rule settings of `settings`; or, given `rules`, that of a stored assignment. A part whose
    mesh, task and override did not change since the stored assignment with the same rules
    keeps its decision. A tool override that is not a tool is a DspError naming the part.
    """
    if rules is None:
        tools = None
        if workcell is not None:
            from dspstudio.core.robot.workcell import load_workcell

            tools = load_workcell(workcell).tools
        rules = rules_of(tools, settings)
    library, s = _library(rules)
    # the inputs first: labels changed while deciding make the stored assignment stale, not wrong
    input_hash, overrides = store.assembly_hash(), _overrides(store)
    previous = store.load_result(KIND)
    keys_before: dict = {}
    if previous is not None and previous.meta.get("rules", {}) == rules:
        keys_before = previous.meta.get("keys", {})
    out_tools, reasons, keys = {}, {}, {}
    for p in store.load_assembly().parts:
        key, sid = _part_key(p), str(p.id)
        if keys_before.get(sid) == key:
            out_tools[p.id] = previous.meta["tools"][sid]
            reasons[p.id] = previous.meta["reasons"][sid]
        else:
            choice = assign_tool(p, library, s)
            out_tools[p.id], reasons[p.id] = choice.tool, choice.reason
        keys[sid] = key
    meta = {
        "tools": {str(i): t for i, t in out_tools.items()},
        "reasons": {str(i): r for i, r in reasons.items()},
        "keys": keys,
        "rules": rules,
        "overrides": overrides,
    }
    assignment = ToolAssignment(out_tools, reasons, rules, input_hash, meta)
    if save:
        save_tools(store, assignment)
    return assignment


def save_tools(store: Store, assignment: ToolAssignment) -> None:
    """Store an assignment (result "tools"); a read-only store keeps none, which only costs a
    new decision next time."""
    try:
        store.save_result(KIND, {}, assignment.meta, assignment.input_hash)
    except DspError:
        pass


def current(store: Store, result: Result | None) -> bool:
    """Whether a stored assignment was decided from the store's present geometry, labels and
    overrides."""
    return (
        result is not None
        and result.meta.get("overrides") == _overrides(store)
        and result.input_hash == store.assembly_hash()
    )


def load_tools(store: Store) -> ToolAssignment:
    """The stored tool assignment, decided again (with its rules) when its inputs changed."""
    res = store.load_result(KIND)
    rules = {} if res is None else res.meta.get("rules", {})
    if current(store, res):
        m = res.meta
        return ToolAssignment(
            {int(k): v for k, v in m["tools"].items()},
            {int(k): v for k, v in m["reasons"].items()},
            rules,
            res.input_hash,
            m,
        )
    return decide_tools(store, rules=rules)
