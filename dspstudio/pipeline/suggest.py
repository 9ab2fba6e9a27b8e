"""Suggestions out of a deadlock, as operator edits: list them, apply one in one transaction."""

from __future__ import annotations

import shlex
from dataclasses import dataclass

import numpy as np

from dspstudio.advice import Action as Command
from dspstudio.advice import Advice, say
from dspstudio.core.sequence import DIRECTIONS, PlanInput
from dspstudio.core.suggest import Action, Found, SuggestSettings, suggest
from dspstudio.errors import DspError
from dspstudio.pipeline.joints import edit_joint
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store

WHY = {
    "flexible": "it deforms off (a belt, a spring, a ring): no straight withdrawal needed",
    "human": "a human tilts or wiggles it out",
    "ignore": "it is not removed on its own: it leaves with the part it sits in",
    "free": "the model is wrong about this contact (a facet overlap, a modelling error)",
    "base": "it is the part fixed in the jig and removed last (not the largest part)",
    "captive": "the nut sits in a pocket or slot (a T-nut): its screw turns out of it first",
}


@dataclass
class SuggestionView:
    """One suggestion as the operator reads it: what to do, why, the commands, and proof."""

    number: int
    actions: list[dict]
    sequence: list[int]  # an available sequence after the edits (part ids)
    names: list[str]

    def as_dict(self) -> dict:
        return {"number": self.number, "actions": self.actions, "sequence": self.sequence,
                "names": self.names}


def _describe(inp: PlanInput, a: Action, product: str) -> dict:
    name = inp.names[a.part]
    quoted = shlex.quote(name)
    if a.kind == "free":
        other, d = inp.names[a.other], DIRECTIONS[a.direction]
        text = f"override: {name} leaves {other} along {d}"
        command = (f"dspstudio override -p {product} {quoted} --from {shlex.quote(other)} "
                   f"--dir {d} --free --reason 'suggested'")
        return {"kind": a.kind, "part": int(inp.ids[a.part]), "name": name,
                "other": int(inp.ids[a.other]), "other_name": other, "direction": d,
                "text": text, "why": WHY[a.kind], "command": command}
    if a.kind == "captive":
        return {"kind": a.kind, "part": int(inp.ids[a.part]), "name": name,
                "text": f"mark the nut {name} captive", "why": WHY[a.kind],
                "command": f"dspstudio joints -p {product} --captive {quoted}"}
    flags = {"flexible": "--flexible", "human": "--task manual --flexible",
             "ignore": "--ignore", "base": "--base"}[a.kind]
    text = {"flexible": f"make {name} flexible", "human": f"a human takes {name} out",
            "ignore": f"ignore {name}", "base": f"make {name} the base"}[a.kind]
    return {"kind": a.kind, "part": int(inp.ids[a.part]), "name": name, "text": text,
            "why": WHY[a.kind], "command": f"dspstudio label -p {product} {quoted} {flags}"}


def suggestions(store: Store, settings: SuggestSettings | None = None,
                progress: Progress = null_progress) -> Found:
    """The smallest sets of operator edits that make the product available (empty when it
    has no locked parts), SuggestionViews; DspError when the matrices are missing or stale.
    `stopped_early` when the time limit ended the search (core.suggest.suggest)."""
    ctx = load_plan_input(store)
    return suggestions_for(store, ctx.inp, settings, ctx.rejoint, progress)


def nothing_found(store: Store, found: Found | None = None) -> Advice:
    """Why there is no suggestion: nothing is locked, or no small set of edits unlocks it (or
    none was found before the time limit: `found`, the empty search result)."""
    from dspstudio.core.suggest import locked

    inp = load_plan_input(store).inp
    stuck = locked(inp)
    what = "lock each other"
    if not stuck and found is not None and found.stuck:  # none locked, but no order found
        stuck, what = found.stuck, "are left over by every order tried"
    name = store.name
    if not stuck:
        return say("an available sequence exists; plan it ", Command("plan", name, verb="with"))
    shown = ", ".join(inp.names[k] for k in stuck[:6]) + (" ..." if len(stuck) > 6 else "")
    if found is not None and found.stopped_early:
        return say(f"{len(stuck)} part(s) {what} ({shown}) and no set of edits that unlocks "
                   f"them was found in {found.seconds:.0f} s ({found.tried:,} sets tried "
                   "before the time limit); allow more ",
                   Command("suggest", name, options=("--time-limit", "SECONDS"), verb="with"))
    return say(f"{len(stuck)} part(s) {what} ({shown}) and no set of up to four edits unlocks "
               "them; see why ", Command("plan", name, verb="with"), " and ",
               Command("blocks", name, ("PART",)), ", then label parts (", Command("label"),
               ") or free single entries (", Command("override"), ") yourself")


def suggestions_for(store: Store, inp: PlanInput, settings: SuggestSettings | None = None,
                    rejoint=None, progress: Progress = null_progress) -> Found:
    """`suggestions` for a PlanInput already loaded from `store` (`rejoint`: PlanContext's)."""
    volume = {r["id"]: r["volume"] for r in store.part_table()}
    found = suggest(inp, np.array([volume[int(i)] for i in inp.ids]), settings, rejoint,
                    progress)
    return Found([
        SuggestionView(
            n,
            [_describe(inp, a, store.name) for a in x.actions],
            [int(inp.ids[k]) for k in x.sequence],
            [inp.names[k] for k in x.sequence],
        )
        for n, x in enumerate(found, start=1)
    ], found.stopped_early, found.tried, found.seconds, found.stuck)


def apply_suggestion(store: Store, number: int,
                     settings: SuggestSettings | None = None) -> SuggestionView:
    """Apply suggestion `number` (as listed now) as operator edits, in one transaction."""
    views = suggestions(store, settings)
    if not views:
        raise DspError(f"nothing to suggest for {store.name}: " + nothing_found(store, views))
    if not 1 <= number <= len(views):
        raise DspError(say(f"there is no suggestion {number}; {store.name} has {len(views)} "
                           f"(1 to {len(views)}), listed by ", Command("suggest", store.name)))
    view = views[number - 1]
    labels, overrides, captive = [], [], []
    for a in view.actions:
        if a["kind"] == "captive":
            captive.append(str(a["part"]))
        elif a["kind"] == "free":
            overrides.append((a["name"], a["other_name"], a["direction"], True,
                              f"suggestion {number}: {a['why']}"))
        else:
            changes = {"flexible": {"flexible": True},
                       "human": {"task": "manual", "flexible": True},
                       "ignore": {"ignore": True}, "base": {"base": True}}[a["kind"]]
            if a["kind"] == "base":  # one base: the current one, if any, is cleared first
                labels += [([r["id"]], {"base": False}) for r in store.part_table()
                           if r["base"] and r["id"] != a["part"]]
            labels.append(([a["part"]], changes))
    store.apply_edits(labels, overrides)
    if captive:

        for nut in captive:
            edit_joint(store, "captive", None, nut)
    return view


def unlock_lines(views: list[SuggestionView], product: str, limit: int = 3
                 ) -> list[str | Advice]:
    """Lines for a no-plan explanation: how to unlock the product (empty when nothing helps)."""
    if not views:
        return []
    lines = ["to unlock it (each checked: an available sequence exists after it):"]
    for v in views[:limit]:
        lines.append(say(f"  {v.number}. " + "; ".join(a["text"] for a in v.actions) + ": ",
                         Command("suggest", product, options=("--apply", str(v.number)))))
    return lines
