"""Operator overrides of the relation matrices, and what blocks a part (the view they start from).

An operator who knows better ("that boss leaves its hole along +z; the overlap is a facet
artefact") records it as an override of one IF entry. Overrides are stored by part name with
the geometry the operator judged; they hold across re-analysis while both parts are unchanged,
are applied before search and check, and are shown as overrides, not computed values.
"""

from __future__ import annotations

from dataclasses import dataclass

from dspstudio.advice import Action, say
from dspstudio.core.sequence import DIRECTIONS
from dspstudio.errors import DspError
from dspstudio.pipeline.product import select_part
from dspstudio.pipeline.readers import apply_overrides, computed_if, load_relations
from dspstudio.store import Override, Store


def _one_part(store: Store, selector: str, role: str) -> str:
    part_id = select_part(store, selector, role)
    return next(r["name"] for r in store.part_table() if r["id"] == part_id)


def _direction(text: str) -> str:
    d = text.strip().lower()
    if d in ("x", "y", "z"):  # which way along the axis matters: a part free +z is not free -z
        raise DspError(f"direction {text!r} has no sign; give +{d} or -{d}")
    if d not in DIRECTIONS:
        raise DspError(f"unknown direction {text!r}; use one of {', '.join(DIRECTIONS)}")
    return d


def set_override(store: Store, part: str, other: str, direction: str, free: bool,
                 reason: str = "") -> Override:
    """Record that `part` moving along `direction` relative to `other` is free (or blocked)."""
    return store.set_override(_one_part(store, part, "part"), _one_part(store, other, "--from"),
                              _direction(direction), free, reason)


def clear_overrides(store: Store, part: str, other: str | None = None,
                    direction: str | None = None) -> int:
    """Delete overrides of `part` (from `other`, along `direction`); DspError when none match."""
    name = _one_part(store, part, "part")
    other_name = _one_part(store, other, "--from") if other else None
    n = store.clear_overrides(name, other_name, _direction(direction) if direction else None)
    if n == 0:
        raise DspError(say(f"{name} has no such override; list them ",
                           Action("overrides", store.name, verb="with")))
    return n


@dataclass
class Blocker:
    """One part that blocks (or, by override, does not block) a direction of the chosen part."""

    id: int
    name: str
    computed_free: bool
    free: bool  # after overrides
    override: dict | None


@dataclass
class Blocks:
    """What keeps a part in place: per direction, the parts in its way (computed and overridden).

    `free_directions` are those no remaining part blocks (the whole product present).
    """

    part_id: int
    name: str
    directions: dict[str, list[Blocker]]
    stale: bool

    @property
    def free_directions(self) -> list[str]:
        return [d for d, bs in self.directions.items() if all(b.free for b in bs)]

    def as_dict(self) -> dict:
        return {
            "part": self.part_id,
            "name": self.name,
            "stale": self.stale,
            "free_directions": self.free_directions,
            "directions": {
                d: [{"id": b.id, "name": b.name, "computed_free": b.computed_free,
                     "free": b.free, "override": b.override} for b in bs]
                for d, bs in self.directions.items()
            },
        }


def blocks(store: Store, part: str) -> Blocks:
    """For each direction, the parts that block `part` (those an override frees included)."""
    result = load_relations(store, allow_stale=True)
    name = _one_part(store, part, "part")
    names = result.names
    if name not in names:
        raise DspError(say(f"{name} is not in the relation matrices (ignored or permanent, or "
                           "added since); ", Action("analyze", store.name, verb="run")))
    ids = [int(i) for i in result.parts]
    computed = computed_if(result)[0].astype(bool)
    if_, applied = apply_overrides(store, result)
    by_key = {(o["part"], o["other"], o["direction"]): o for o in applied}
    k = names.index(name)
    directions = {}
    for j, d in enumerate(DIRECTIONS):
        listed = []
        for i, other in enumerate(names):
            if i == k:
                continue
            o = by_key.get((name, other, d)) or by_key.get((other, name, DIRECTIONS[j ^ 1]))
            if computed[j, i, k] and o is None:
                continue
            listed.append(Blocker(ids[i], other, bool(computed[j, i, k]), bool(if_[j, i, k]), o))
        directions[d] = listed
    return Blocks(ids[k], name, directions, store.is_stale(result))
