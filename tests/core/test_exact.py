"""Exact optima over reachable removal states, checked against brute force and the subset DP."""

from __future__ import annotations

import re

import numpy as np
import pytest

from dspstudio.core.ccg import removable
from dspstudio.core.exact import (
    ExactLimit,
    all_available,
    exact_optimum,
    reachable_states,
    removal_table,
)
from dspstudio.core.exact_subsets import subset_optimum
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, PlanSettings
from dspstudio.core.sequence import MotionTable, PlanInput, evaluate, robot_steps
from dspstudio.errors import DspError
from tests.core.test_sequence import hand_made


def brute_force_minimum(inp: PlanInput, objective: str) -> float | None:
    X = all_available(inp)
    if not len(X):
        return None
    return float(evaluate(inp, X).F[:, OBJECTIVE_KEYS[objective]].min())


@pytest.mark.parametrize("objective", list("depa"))
def test_exact_equals_brute_force_on_the_hand_made_product(objective):
    inp = hand_made()
    res = exact_optimum(inp, objective)
    assert res.value == pytest.approx(brute_force_minimum(inp, objective))
    assert evaluate(inp, res.sequence[None]).available[0]


def test_hand_made_optima_by_hand():
    inp = hand_made()
    # available: cover before bolt before bracket, the cable anywhere but last before the root
    # (it only touches the bracket): 4 3 2 1 / 3 4 2 1 / 3 2 4 1 (+ base)
    assert len(all_available(inp)) == 3
    # f_e is least for 4 3 2 1 0: 3 changes, travel 11 -> (3/4 + 11/30) / 2
    res = exact_optimum(inp, "e")
    assert res.sequence.tolist() == [4, 3, 2, 1, 0]
    assert res.value == pytest.approx((0.75 + 11 / 30) / 2)
    assert exact_optimum(inp, "a").value == pytest.approx(0.25)
    assert exact_optimum(inp, "d").value == pytest.approx(20 / 48)


@pytest.mark.parametrize("fallback", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_exact_equals_brute_force_on_random_products(seed, fallback):
    # with the human fallback, who takes a part out depends on the order: efficiency's tool
    # changes and allocability's span follow it, and the DP must still find the optimum
    rng = np.random.default_rng(seed)
    inp = synthetic_input(8, rng)
    if seed % 2 or fallback:  # with a random motion table and a manual root
        robot = np.flatnonzero(~inp.manual)
        part = robot if fallback else np.repeat(robot, 2)
        mf = rng.random((len(part), inp.n)) > (0.15 if fallback else 0.08)
        inp.motion = MotionTable(part, mf, rng.random(len(part)), np.zeros(len(part), int))
        inp.flexible = rng.random(inp.n) < 0.25
        inp.strict = np.full(inp.n, not fallback)
        inp.__post_init__()
    if fallback:  # some orders make a part a human step that others leave to the robot
        X = all_available(inp)
        by_part = np.zeros((len(X), inp.n), dtype=bool)
        np.put_along_axis(by_part, X, robot_steps(inp, X), axis=1)
        assert (by_part.any(0) & ~by_part.all(0)).any()
    for objective in "depa":
        res = exact_optimum(inp, objective)
        expected = brute_force_minimum(inp, objective)
        if expected is None:
            assert res.value is None and res.sequence is None
        else:
            assert res.value == pytest.approx(expected), objective


def test_manual_root_counts_in_allocability():
    inp = hand_made()
    inp.tasks = ["manual", "graspable", "bolt", "manual", "graspable"]
    inp.__post_init__()
    assert exact_optimum(inp, "a").value == pytest.approx(brute_force_minimum(inp, "a"))


def test_exact_refuses_beyond_max_states_naming_the_count():
    inp = synthetic_input(16, np.random.default_rng(0))
    full = reachable_states(inp)
    with pytest.raises(ExactLimit, match="reachable removal states") as err:
        exact_optimum(inp, "d", max_states=full.count // 3)
    assert full.count // 3 < err.value.states <= full.count and err.value.needed > 0
    assert re.search(r"need at least [1-9][\d.]* (bytes|KiB|MiB|GiB)", str(err.value))
    assert "--max-states" in str(err.value)
    with pytest.raises(ExactLimit) as err:  # one state: still a size that is not 0.0
        exact_optimum(inp, "d", max_states=1)
    assert re.search(r"need at least [1-9][\d.]* (bytes|KiB)", str(err.value)), str(err.value)
    with pytest.raises(DspError, match="unknown objective"):
        exact_optimum(hand_made(), "x")


def with_random_motion(inp: PlanInput, rng: np.random.Generator, per_part: int, blocked: float,
                       flexible: float, strict: bool) -> PlanInput:
    """`inp` with a random motion table (`per_part` motions of each robot part, each blocked by
    a part with probability `blocked`), parts flexible with probability `flexible`, and every
    part strict (the robot must) or not (a part without a clear motion is a human step)."""
    robot = np.flatnonzero(~inp.manual)
    part = np.repeat(robot, per_part)
    mf = rng.random((len(part), inp.n)) > blocked
    inp.motion = MotionTable(part, mf, rng.random(len(part)), np.zeros(len(part), int))
    inp.flexible = rng.random(inp.n) < flexible
    inp.strict = np.full(inp.n, strict)
    inp.__post_init__()
    return inp


def _random_product(seed: int, n: int, strict: bool = True) -> PlanInput:
    """A synthetic product; odd seeds with a random motion table, flexible and manual parts,
    every robot part strict (the method's original rule: the robot must do it) unless not
    `strict` (then a part without a clear motion is a human step)."""
    rng = np.random.default_rng(seed)
    inp = synthetic_input(n, rng)
    if seed % 2:  # half of them with a random motion table, flexible parts, manual parts
        with_random_motion(inp, rng, per_part=2, blocked=0.05, flexible=0.2, strict=strict)
    return inp


@pytest.mark.parametrize("seed", range(4))
def test_reachable_states_give_the_subset_dp_results(seed):
    # the same optima and the same sequences (ties broken alike) as DP over all subsets
    inp = _random_product(seed, 13)
    st = reachable_states(inp)
    assert st.count < 2 ** (inp.n - 1)
    for objective in "depa":
        res, ref = exact_optimum(inp, objective, states=st), subset_optimum(inp, objective)
        assert (res.value is None) == (ref.value is None)
        if ref.value is not None:
            assert res.value == ref.value and res.sequence.tolist() == ref.sequence.tolist()


def test_removal_table_is_the_per_state_removal_test():
    inp = _random_product(1, 12)
    st = reachable_states(inp)
    for t in (1, 4, 8):
        K = st.keys[t]
        alive = np.unpackbits(K.view(np.uint8), axis=1, count=inp.n, bitorder="little")
        want = removable(inp, alive.astype(bool))
        assert np.array_equal(removal_table(inp, K), want)
        assert np.array_equal(st.removable(t), want)


def test_exact_handles_twenty_parts_and_more():
    for n in (20, 22):
        inp = synthetic_input(n, np.random.default_rng(4))
        st = reachable_states(inp)
        for objective in "depa":
            res = exact_optimum(inp, objective, PlanSettings(), states=st)
            assert res.sequence is not None and res.states == st.count
