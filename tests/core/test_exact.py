"""Exact optima by DP over subsets, checked against brute force, and as the GA's oracle."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.exact import all_available, exact_optimum
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.sequence import OBJECTIVE_KEYS, MotionTable, PlanInput, PlanSettings, evaluate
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


@pytest.mark.parametrize("seed", range(6))
def test_exact_equals_brute_force_on_random_products(seed):
    rng = np.random.default_rng(seed)
    inp = synthetic_input(8, rng)
    if seed % 2:  # half of them with a random motion table and a manual root
        robot = np.flatnonzero(~inp.manual)
        part = np.repeat(robot, 2)
        mf = rng.random((len(part), inp.n)) > 0.08
        inp.motion = MotionTable(part, mf, rng.random(len(part)), np.zeros(len(part), int))
        inp.flexible = rng.random(inp.n) < 0.25
        inp.__post_init__()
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


def test_exact_refuses_large_products():
    inp = synthetic_input(21, np.random.default_rng(0))
    with pytest.raises(DspError, match="limited to 20"):
        exact_optimum(inp, "d")
    with pytest.raises(DspError, match="unknown objective"):
        exact_optimum(hand_made(), "x")


def test_exact_handles_twenty_parts():
    inp = synthetic_input(20, np.random.default_rng(4))
    for objective in "depa":
        res = exact_optimum(inp, objective, PlanSettings())
        assert res.sequence is not None and res.states == 2**19
