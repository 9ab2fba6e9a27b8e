"""Deadlock suggestions: every suggestion comes with a sequence that `check_sequence` confirms
on the changed product (property test over generated products), the fewest parts first."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.sequence import PlanInput, check_sequence, evaluate
from dspstudio.core.suggest import Action, apply, locked, suggest


def generated(seed: int, n: int) -> PlanInput:
    """A random product: contacts along a random tree plus a few more, random blocking."""
    rng = np.random.default_rng(seed)
    ct = np.zeros((n, n), dtype=bool)
    for k in range(1, n):
        i = int(rng.integers(0, k))
        ct[i, k] = ct[k, i] = True
    extra = rng.random((n, n)) < 0.1
    ct |= extra | extra.T
    np.fill_diagonal(ct, False)
    if_ = rng.random((6, n, n)) > 0.55
    if_ |= ~ct[None] & (rng.random((6, n, n)) > 0.2)  # parts apart block less
    for j in range(0, 6, 2):  # METHOD's identity IF[-d, i, k] = IF[+d, k, i]
        if_[j + 1] = if_[j].T
    for j in range(6):
        np.fill_diagonal(if_[j], True)
    tasks = list(rng.choice(["screw", "nut", "plate", "graspable"], n))
    return PlanInput(
        ids=np.arange(1, n + 1), names=[f"p{k}" for k in range(n)], if_=if_,
        cs=ct.astype(np.int64) * 6, ct=ct, com=rng.random((n, 3)), tasks=tasks,
        tools=["E1"] * n, value=np.zeros(n, bool), flexible=np.zeros(n, bool), root=0,
    )


def deadlocked(count: int) -> list[PlanInput]:
    out, seed = [], 0
    while len(out) < count:
        inp = generated(seed, 6 + seed % 9)
        seed += 1
        if locked(inp):
            out.append(inp)
    return out


@pytest.mark.parametrize("inp", deadlocked(25), ids=lambda inp: f"n{inp.n}")
def test_every_suggestion_is_confirmed_by_check(inp):
    found = suggest(inp)
    for x in found:
        changed, keep = apply(inp, x.actions)
        position = {int(k): i for i, k in enumerate(keep)}
        seq = np.array([position[int(k)] for k in x.sequence])
        assert all(st.ok for st in check_sequence(changed, seq))
        assert evaluate(changed, seq[None, :]).available[0]
        assert not locked(changed)
    touched = [x.touched for x in found]
    assert touched == sorted(touched)  # the fewest parts first


def test_most_deadlocks_are_unlocked():
    cases = deadlocked(25)
    unlocked = sum(bool(suggest(inp)) for inp in cases)
    assert unlocked >= 20, f"only {unlocked} of 25 generated deadlocks got a suggestion"


def test_an_available_product_needs_no_suggestion():
    seed = 0
    while locked(inp := generated(seed, 8)):
        seed += 1
    assert suggest(inp) == []


def test_suggestions_are_reproducible_with_a_seed():
    inp = deadlocked(1)[0]
    a = [(x.actions, x.sequence.tolist()) for x in suggest(inp)]
    b = [(x.actions, x.sequence.tolist()) for x in suggest(inp)]
    assert a == b


def test_ignore_leaves_the_part_out_of_the_sequence():
    inp = deadlocked(3)[2]
    k = next(k for k in range(inp.n) if k != inp.root)
    changed, keep = apply(inp, (Action("ignore", k),))
    assert changed.n == inp.n - 1 and k not in keep.tolist()
    assert changed.names == [inp.names[i] for i in keep]


def test_subset_knows_every_field_of_the_plan_input():
    import dataclasses

    # a field added to PlanInput must be carried by subset (else an "ignore" suggestion drops it)
    fields = {f.name for f in dataclasses.fields(PlanInput) if f.init}
    assert fields == {"ids", "names", "if_", "cs", "ct", "com", "tasks", "tools", "value",
                      "flexible", "root", "motion", "joints", "axes", "strict"}


def test_a_generated_100_part_product_needing_two_edits_gets_the_mechanics_answer():
    """Two belts hooked around their pulleys beside 19 screwed covers: flex both belts (two
    edits, each a part that bends), checked by an available sequence."""
    from dspstudio.core.experiments import interlocked_input

    inp, volume = interlocked_input(100, 2, np.random.default_rng(0))
    assert inp.n == 100 and len(locked(inp)) == 4
    found = suggest(inp, volume)
    assert not found.stopped_early and found
    first = found[0]
    assert sorted((a.kind, inp.names[a.part]) for a in first.actions) == [
        ("flexible", "GT2 Drive Belt 1"), ("flexible", "GT2 Drive Belt 2")]
    for x in found:  # never a rigid part made flexible
        assert all(a.kind != "flexible" or "Belt" in inp.names[a.part] for a in x.actions)
        changed, keep = apply(inp, x.actions)
        position = {int(k): i for i, k in enumerate(keep)}
        seq = np.array([position[int(k)] for k in x.sequence])
        assert evaluate(changed, seq[None, :]).available[0]


def test_the_time_limit_returns_what_was_verified_and_says_it_stopped():
    from dspstudio.core.experiments import interlocked_input
    from dspstudio.core.suggest import SuggestSettings

    inp, volume = interlocked_input(100, 2, np.random.default_rng(0))
    seen = []
    none = suggest(inp, volume, SuggestSettings(time_limit=0.0), progress=lambda *a: seen.append(a))
    assert none.stopped_early and none.tried == 0 and list(none) == [] and seen == []
    whole = suggest(inp, volume, progress=lambda *a: seen.append(a))
    assert not whole.stopped_early and whole.tried > 1
    assert len(seen) == whole.tried  # a progress call before each edit set tried
    assert seen[-1][2].startswith("sets of 2 edit(s)")
