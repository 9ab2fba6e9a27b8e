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

from dspstudio.core.assembly import Labels
from dspstudio.core.captive import captive_pairs
from dspstudio.store import PartRow, ProductRow, Store

KEPT = ("operator", "name")  # sources of a permanent label the analysis leaves alone


def captive_marks(c, volume: dict[int, float]) -> list[tuple[str, str]]:
    """(part, host) for each captive pair of one analysis pass `c` (`_Computed`): the smaller
    part (never the base) goes into the larger. Pairs with a flexible part (it deforms out), or
    whose part has a permanent label from its name or the operator, are left."""
    if_ = np.array(c.rel.IF, dtype=bool)
    if_axis = np.array(c.if_axis, dtype=bool)
    for row, i, k in np.asarray(c.threads, dtype=np.int64).reshape(-1, 3):
        if row < 6:
            if_[row, i, k] = if_[row ^ 1, k, i] = True
        else:
            if_axis[row - 6, i, k] = True
    out: list[tuple[str, str]] = []
    taken: set[str] = set()
    for k, i in captive_pairs(if_, if_axis, c.axes):
        a, b = c.parts[k], c.parts[i]
        if a.labels.flexible or b.labels.flexible:
            continue
        if a.labels.base or b.labels.base:
            small, big = (b, a) if a.labels.base else (a, b)
        else:
            small, big = sorted((a, b), key=lambda p: (volume.get(p.id, 0.0), p.name))
        if small.name in taken or small.labels.source.get("permanent") in KEPT:
            continue
        out.append((small.name, big.name))
        taken.add(small.name)
    return out


def reason(host: str) -> str:
    return (f"captive in {host!r}: neither can leave the other along any direction, so they "
            "come out as one piece")


def mark_captive(labels: Labels, host: str) -> None:
    """Set `labels` permanent in `host`, inferred, with its reason (in memory)."""
    labels.permanent = True
    labels.source["permanent"] = "inferred"
    labels.source["host"] = host
    labels.source.setdefault("reasons", {})["permanent"] = reason(host)


def save_captive(store: Store, marks: list[tuple[str, str]]) -> None:
    """Write the captive parts' labels, one transaction."""
    hosts = dict(marks)
    with store.session() as s:
        for row in s.scalars(select(PartRow).where(PartRow.name.in_(list(hosts)))):
            source = json.loads(row.label_source)
            if source.get("permanent") in KEPT:
                continue
            row.permanent = True
            source["permanent"] = "inferred"
            source["host"] = hosts[row.name]
            source.setdefault("reasons", {})["permanent"] = reason(hosts[row.name])
            row.label_source = json.dumps(source)
        product = s.scalar(select(ProductRow))
        if product is not None:
            product.updated = datetime.now(UTC)


def captive_lines(store_name: str, marks: list[tuple[str, str]]) -> list[str]:
    """One line per captive part: what was done and how to undo it."""
    return [f"{part!r} is {reason(host)}: set permanent in {host!r}; undo with `dspstudio label "
            f"-p {store_name} {part!r} --no-permanent`" for part, host in marks]
