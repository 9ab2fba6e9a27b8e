"""Readers of stored results that every stage shares: the relations (as computed, with the
operator's overrides), the threaded joints kept with them, and the one rule of what is stale
and must be run again. The stages, the CLI and the TUI import them from here, so no stage
imports another just to read what it stored."""

from __future__ import annotations

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.joints import Joint, joints_from_json
from dspstudio.core.sequence import DIRECTIONS
from dspstudio.core.threads import with_threads
from dspstudio.errors import DspError
from dspstudio.pipeline.results import MOTION_KIND, RELATIONS_KIND, RelationsResult, motion_of
from dspstudio.pipeline.tools import changed_tools
from dspstudio.store import Store


def load_relations(store: Store, allow_stale: bool = False) -> RelationsResult:
    """The stored relations result; DspError when missing, or stale unless allow_stale."""
    result = store.load_result(RELATIONS_KIND)
    name = store.name
    if result is None:
        raise DspError(
            say(f"the relation matrices of {name} are missing: ",
                Action("analyze", name, verb="run"))
        )
    if not allow_stale and store.is_stale(result):
        raise DspError(
            say(f"the relation matrices of {name} are stale (geometry or labels changed "
                "since): ", Action("analyze", name, verb="run"))
        )
    return RelationsResult(result)


def computed_if(result: RelationsResult) -> tuple[np.ndarray, np.ndarray]:
    """IF (6, N, N) and IF along the own axes (2, N, N) as computed, uint8: the sweeps, with
    the entries free where a screw turns out through its thread (`threads`)."""
    return with_threads(result.if_, result.if_axis, result.threads, np.uint8)


def apply_overrides(store: Store, result: RelationsResult) -> tuple[np.ndarray, list[dict]]:
    """IF with the operator's active overrides applied, and the overrides that applied.

    An override says part k moving along d relative to part i is free (or blocked); by
    METHOD's identity `IF[-d, k, i] = IF[+d, i, k]`, the opposite entry is set with it.
    """
    if_, _ = computed_if(result)
    index = {name: k for k, name in enumerate(result.names)}
    applied = []
    for o in store.list_overrides():
        if not o.active or o.part not in index or o.other not in index:
            continue
        j = DIRECTIONS.index(o.direction)
        k, i = index[o.part], index[o.other]
        if_[j, i, k] = if_[j ^ 1, k, i] = int(o.free)
        applied.append(o.as_dict())
    return if_, applied


def override_entries(store: Store, result: RelationsResult) -> list[tuple[int, int, int, bool]]:
    """(j, i, k, free) of the operator's active overrides in the result's matrix order."""
    index = {name: k for k, name in enumerate(result.names)}
    return [(DIRECTIONS.index(o.direction), index[o.other], index[o.part], bool(o.free))
            for o in store.list_overrides()
            if o.active and o.part in index and o.other in index]


def with_overrides(if_: np.ndarray, entries: list[tuple[int, int, int, bool]]) -> np.ndarray:
    """IF with the overrides set again, after the joints: an override is the operator's last
    word on its entry (and the state a suggestion was verified on)."""
    out = np.asarray(if_, dtype=bool).copy()
    for j, i, k, free in entries:
        out[j, i, k] = out[j ^ 1, k, i] = free
    return out


def stored_joints(result: RelationsResult) -> list[Joint]:
    """The joints of a relations result, in its matrix order."""
    return joints_from_json(result.joints, result.parts)


def stale_stages(store: Store) -> list[str]:
    """The stages whose stored results are stale, in the order to run them again: "analyze"
    when the relations were computed from other geometry or labels, "simulate" when the robot
    motions were, or were simulated with a tool the operator has overridden since. A stage
    that never ran is not listed (it has nothing stale)."""
    out = []
    rel = store.load_result(RELATIONS_KIND)
    if rel is not None and store.is_stale(rel):
        out.append("analyze")
    motion = motion_of(store.load_result(MOTION_KIND))
    if motion is not None:
        overrides = {r["id"]: r["tool"] for r in store.part_table() if r["tool"]}
        if store.is_stale(motion) or changed_tools(motion, overrides):
            out.append("simulate")
    return out
