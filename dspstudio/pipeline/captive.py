"""Captive parts found by the analysis, set permanent in the part that holds them (core.captive).

The label is an ordinary inferred label with its reason and its host (`source["host"]`, which
`assembly.bodies` honours); the operator undoes it with `dspstudio label -p NAME PART
--no-permanent`, and that edit wins from then on.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime

import numpy as np
from sqlalchemy import select

from dspstudio.advice import Action, Advice, say
from dspstudio.core.assembly import Assembly, Labels
from dspstudio.core.captive import captive_pairs, trapped_groups
from dspstudio.core.tasks import FIXING_TASKS
from dspstudio.core.threads import with_threads
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.store import PartRow, ProductRow, Result, Store

KEPT = ("operator", "name")  # sources of a permanent label the analysis leaves alone
MARK_REASONS = ("captive in", "trapped with", "held in")  # the analysis's own permanent labels


Mark = tuple[str, str, str]  # (part, host, why): the part is set permanent in the host


def is_mark(source: dict) -> bool:
    """Whether a part's permanent label is one an analysis inferred (captive or trapped)."""
    why = str(source.get("reasons", {}).get("permanent", ""))
    return source.get("permanent") == "inferred" and why.startswith(MARK_REASONS)


def edited(source: dict) -> bool:
    """Whether the operator edited any of a part's labels (its label source): an inference
    then leaves it."""
    return "operator" in source.values()


def mark_holds(part, by_name: dict) -> bool:
    """Whether the cause of a part's captive or trapped label still holds, from the labels as
    they are now (the geometry is the one the mark was found on: a re-import that changes a
    part drops its marks): its host is there, neither is a fastener nor flexible (no pair of
    those is captive), and the operator has not edited the part since."""
    host = by_name.get(part.labels.source.get("host"))
    if host is None or edited(part.labels.source):
        return False
    if part.labels.flexible or host.labels.flexible:
        return False
    why = str(part.labels.source.get("reasons", {}).get("permanent", ""))
    fasteners = {part.labels.task, host.labels.task} & set(FIXING_TASKS)
    return not (why.startswith("captive in") and fasteners)


def unmark(name: str, labels: Labels) -> None:
    """The analysis's permanent label taken back (in memory): the part's permanent label is
    what its name gives again, so the analysis finds it captive anew or not at all."""
    from dspstudio.core.labels import labels_from_name

    fresh = labels_from_name(name)
    labels.permanent = fresh.permanent
    labels.source["permanent"] = fresh.source["permanent"]
    labels.source.pop("host", None)
    reasons = labels.source.get("reasons", {})
    reasons.pop("permanent", None)
    if "permanent" in fresh.source.get("reasons", {}):
        reasons["permanent"] = fresh.source["reasons"]["permanent"]
    if not reasons:
        labels.source.pop("reasons", None)


def save_unmarked(store: Store, names: list[str]) -> None:
    """Write the taken-back permanent labels of `names` (parts no longer captive), one
    transaction; a part whose label is no longer the analysis's own is left."""
    if not names:
        return
    with store.session() as s:
        for row in s.scalars(select(PartRow).where(PartRow.name.in_(list(names)))):
            source = json.loads(row.label_source)
            if not is_mark(source):
                continue
            labels = Labels(permanent=row.permanent, source=source)
            unmark(row.name, labels)
            row.permanent = labels.permanent
            row.label_source = json.dumps(labels.source)
        product = s.scalar(select(ProductRow))
        if product is not None:
            product.updated = datetime.now(UTC)


def captive_marks(parts: list, if_: np.ndarray, if_axis: np.ndarray, threads: np.ndarray,
                  axes: np.ndarray, volume: dict[int, float],
                  declined: list | None = None) -> list[Mark]:
    """(part, host, why) for each captive pair of the bodies `parts` of one analysis pass (IF as
    swept, along the own axes `axes`, and the thread passes): the smaller part (never the base)
    goes into the larger. Pairs with a flexible part (it deforms out), a fastener (a screw
    blocked all round is one with no hole modelled, which the report names), or whose part has
    a permanent label from its name or the operator, are left."""
    if_, if_axis = with_threads(if_, if_axis, threads)
    out: list[Mark] = []
    taken: set[str] = set()
    for k, i in captive_pairs(if_, if_axis, axes):
        a, b = parts[k], parts[i]
        if a.labels.flexible or b.labels.flexible:
            continue
        if {a.labels.task, b.labels.task} & set(FIXING_TASKS):
            continue  # a screw held all round has no hole modelled: it is to come out (report)
        if a.labels.base or b.labels.base:
            small, big = (b, a) if a.labels.base else (a, b)
        else:
            small, big = sorted((a, b), key=lambda p: (volume.get(p.id, 0.0), p.name))
        if small.name in taken or small.labels.source.get("permanent") in KEPT:
            continue
        why = (f"captive in {big.name!r}: neither can leave the other along any direction, so "
               "they come out as one piece")
        if edited(small.labels.source):  # the operator's edit stands; what it would do is said
            if declined is not None and small.name not in {d[0] for d in declined}:
                declined.append((small.name, big.name, why))
            continue
        out.append((small.name, big.name, why))
        taken.add(small.name)
    return out


def held_nuts(parts: list, joints: list, if_: np.ndarray, taken: set[str]) -> list[Mark]:
    """(nut, pocket part, why) for each trapped nut (`core.joints.trap_nuts`) that no direction
    lets out of its pocket even once its screw is out: it stays in its host for good. Nuts
    whose permanent label the operator or the name set, or the operator edited, are left."""
    out = []
    for jt in joints:
        if jt.kind != "nut" or jt.pocket < 0 or not jt.captive or jt.source == "operator":
            continue
        nut, host = parts[jt.other], parts[jt.pocket]
        source = nut.labels.source
        if nut.name in taken or source.get("permanent") in KEPT or edited(source):
            continue
        if not np.any(np.asarray(if_)[:6, jt.pocket, jt.other]):
            out.append((nut.name, host.name, f"held in {host.name!r}: a nut in a closed pocket "
                        "(a nut trap) that nothing lets out once its screw is out"))
            taken = taken | {nut.name}
    return out


def trapped_marks(store: Store, volume: dict[int, float], result: Result | None = None,
                  assembly: Assembly | None = None) -> list[Mark]:
    """(part, host, why) for every part of a trapped group (`core.captive.trapped_groups`) of
    the stored analysis, host its largest part; parts whose permanent label the operator or
    the name set are left, and so is a group any of whose parts is left. result, assembly :
    the analysis as stored and its product with the labels stored, where at hand (else read:
    `load_plan_input`)."""

    inp = load_plan_input(store, geometry_only=True, result=result, assembly=assembly).inp
    vol = np.array([volume.get(int(i), 0.0) for i in inp.ids])
    source = ({p.name: p.labels.source for p in assembly.parts} if assembly is not None
              else {r["name"]: r["label_source"] for r in store.part_table()})
    out: list[Mark] = []
    for group, host, free in trapped_groups(inp, vol):
        others = [k for k in group if k != host]
        if any(source[inp.names[k]].get("permanent") in KEPT or edited(source[inp.names[k]])
               for k in others):
            continue
        why = (f"trapped with {inp.names[host]!r}: the {len(group)} parts lock each other one "
               f"by one but leave together along {' or '.join(free)}, so they come out as one "
               "piece")
        out += [(inp.names[k], inp.names[host], why) for k in others]
    return out


def mark_captive(labels: Labels, host: str, why: str) -> None:
    """Set `labels` permanent in `host`, inferred, with its reason (in memory)."""
    labels.permanent = True
    labels.source["permanent"] = "inferred"
    labels.source["host"] = host
    labels.source.setdefault("reasons", {})["permanent"] = why


def save_captive(store: Store, marks: list[Mark]) -> None:
    """Write the marked parts' labels, one transaction."""
    by_part = {part: (host, why) for part, host, why in marks}
    with store.session() as s:
        for row in s.scalars(select(PartRow).where(PartRow.name.in_(list(by_part)))):
            source = json.loads(row.label_source)
            if source.get("permanent") in KEPT:
                continue
            host, why = by_part[row.name]
            row.permanent = True
            source["permanent"] = "inferred"
            source["host"] = host
            source.setdefault("reasons", {})["permanent"] = why
            row.label_source = json.dumps(source)
        product = s.scalar(select(ProductRow))
        if product is not None:
            product.updated = datetime.now(UTC)


def declined_lines(store_name: str, declined: list[Mark]) -> list[Advice]:
    """What the analysis would have done to parts the operator edited, and how to accept it."""
    return [say(f"{part!r} would be {why}; you edited its labels, so it is left as you set "
                "them: accept ", Action("label", store_name, (repr(part),), ("--permanent",),
                                        verb="with"))
            for part, _host, why in declined]


def unmarked_lines(names: list[str]) -> list[str]:
    return [f"{name!r} is no longer captive or trapped (its cause is gone): its permanent "
            "label is taken back" for name in names]


def captive_lines(store_name: str, marks: list[Mark]) -> list[Advice]:
    """What was done and how to undo it: one line per captive part, one per trapped group."""
    out, groups = [], {}
    for part, host, why in marks:
        if why.startswith("trapped"):
            groups.setdefault((host, why), []).append(part)
        else:
            out.append(say(f"{part!r} is {why}: set permanent in {host!r}; undo ",
                           Action("label", store_name, (repr(part),), ("--no-permanent",),
                                  verb="with")))
    for (host, why), parts in groups.items():
        shown = ", ".join(parts[:6]) + (" ..." if len(parts) > 6 else "")
        out.append(say(f"{len(parts)} part(s) ({shown}) are {why}: set permanent in "
                       f"{host!r}; undo ", Action("label", store_name, ("PART...",),
                                                   ("--no-permanent",), verb="with")))
    return out
