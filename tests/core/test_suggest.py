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
