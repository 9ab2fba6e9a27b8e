"""Constraints and objectives: a hand-made 5-part product worked by hand, and vector == loop."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.ccg import initialise, random_init
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import MotionTable, PlanInput, check_sequence, evaluate, evaluate_one
from dspstudio.errors import DspError

ALL = {"+x", "-x", "+y", "-y", "+z", "-z"}
D = ["+x", "-x", "+y", "-y", "+z", "-z"]
OPP = {"+x": "-x", "-x": "+x", "+y": "-y", "-y": "+y", "+z": "-z", "-z": "+z"}

# The hand-made product (indices 0..4):
#   P0 base plate (root, plate, tool E7)      com (0, 0, 0)
#   P1 bracket on the base (graspable, value, E1)   com (0, 0, 3)
#   P2 bolt through the bracket into the base (bolt, E5)  com (0, 0, 4)
#   P3 cover on the bracket over the bolt head (manual, human)  com (0, 0, 6)
#   P4 cable tucked under the bracket (manual, flexible, human)  com (4, 0, 3)
# Free directions of part k relative to part i, FREE[(k, i)]; the reverse pair follows from
# IF[-d, i, k] = IF[+d, k, i]; unlisted pairs are free in every direction.
FREE = {
    (1, 0): ALL - {"-z"},
    (2, 0): {"+z"},
    (2, 1): {"+z"},
    (3, 1): ALL - {"-z"},
    (3, 0): ALL - {"-z"},
    (3, 2): ALL - {"-z"},
    (4, 0): ALL - {"-z"},
    (4, 1): {"-z"},
}
CONTACT_CS = {(0, 1): 2, (0, 2): 10, (1, 2): 10, (1, 3): 3, (2, 3): 1, (1, 4): 5}
COM = [(0, 0, 0), (0, 0, 3), (0, 0, 4), (0, 0, 6), (4, 0, 3)]
TASKS = ["plate", "graspable", "bolt", "manual", "manual"]
TOOLS = ["E7", "E1", "E5", "human", "human"]


def hand_made_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IF (6, 5, 5), CS (5, 5), CT (5, 5) of the hand-made product."""
    IF = np.ones((6, 5, 5), dtype=bool)
    for (k, i), free in FREE.items():
        for j, d in enumerate(D):
            IF[j, i, k] = d in free
            IF[D.index(OPP[d]), k, i] = d in free
    CS = np.zeros((5, 5), dtype=np.int64)
    for (i, k), c in CONTACT_CS.items():
        CS[i, k] = CS[k, i] = c
    return IF, CS, CS > 0


def hand_made(flexible_cable: bool = True, motion: MotionTable | None = None) -> PlanInput:
    IF, CS, CT = hand_made_matrices()
    return PlanInput(
        ids=np.array([10, 11, 12, 13, 14]),
        names=["base", "bracket", "bolt", "cover", "cable"],
        if_=IF,
        cs=CS,
        ct=CT,
        com=np.array(COM, float),
        tasks=TASKS,
        tools=TOOLS,
        value=np.array([0, 1, 0, 0, 0], bool),
        flexible=np.array([0, 0, 0, 0, flexible_cable], bool),
        root=0,
        motion=motion,
    )


def test_identity_of_the_hand_made_interference_matrix():
    IF, _, _ = hand_made_matrices()
    for j, d in enumerate(D):
        assert (IF[D.index(OPP[d])] == IF[j].T).all()


def test_available_sequence_worked_by_hand():
    inp = hand_made()
    ev = evaluate(inp, np.array([[4, 3, 2, 1, 0]]))
    assert ev.feasible[0] and ev.stable[0] and ev.available[0] and ev.cv[0] == 0
    # f_d: loads CS[R_t, s_t]: cable 5 (bracket), cover 1 + 3, bolt 10 + 10, bracket 2 -> H = 20
    #      20 / (12 * 4) = 0.416667
    # f_e: tools human human E5 E1 E7 -> 3 changes; travel 5 + 2 + 1 + 3 = 11, D_max = 6
    #      (3 / 4 + 11 / (5 * 6)) / 2 = 0.558333
    # f_p: bracket (value) removed at t = 4, pos = 5 - 4 + 1 = 2; R_max = 5 -> 1 - 2/5 = 0.6
    # f_a: manual cable pos 5, cover pos 4 -> span 1 / 4 = 0.25
    assert ev.F[0] == pytest.approx([20 / 48, (3 / 4 + 11 / 30) / 2, 0.6, 0.25])


def test_second_available_sequence_worked_by_hand():
    inp = hand_made()
    ev = evaluate(inp, np.array([[3, 4, 2, 1, 0]]))
    assert ev.available[0]
    # f_d: cover 1 + 3 = 4, cable 5, bolt 20, bracket 2 -> 20 / 48
    # f_e: 3 tool changes; travel d(3,4) + d(4,2) + d(2,1) + d(1,0) = 5 + sqrt(17) + 1 + 3
    # f_p: 0.6; f_a: manual at positions 5 and 4 -> 0.25
    travel = 9 + np.sqrt(17)
    assert ev.F[0] == pytest.approx([20 / 48, (3 / 4 + travel / 30) / 2, 0.6, 0.25])
    # the chosen withdrawal of the cover prefers +z (settings' direction order)
    assert ev.direction[0, 0] == D.index("+z")


def test_bolt_before_its_cover_is_not_order_feasible():
    inp = hand_made()
    ev = evaluate(inp, np.array([[2, 3, 1, 4, 0]]))
    # the bolt only leaves +z from base and bracket, the cover blocks +z
    assert not ev.order_ok[0, 0] and not ev.feasible[0] and not ev.available[0]
    assert (ev.F[0] == 1).all() and ev.cv[0] >= 1
    steps = check_sequence(inp, [2, 3, 1, 4, 0])
    assert not steps[0].order_ok
    assert steps[0].blockers["+z"] == [3]
    assert "blocked in every direction" in steps[0].reasons(inp)[0]
    assert "+z by cover" in steps[0].reasons(inp)[0]


def test_leaving_the_cable_alone_on_the_base_is_unstable():
    inp = hand_made()
    ev = evaluate(inp, np.array([[3, 2, 1, 4, 0]]))
    # after the bracket goes, the cable touches nothing: R = {cable, base} is disconnected
    assert ev.feasible[0] and not ev.stable[0] and not ev.available[0]
    assert list(ev.stable_ok[0]) == [True, True, True, False, True]
    steps = check_sequence(inp, [3, 2, 1, 4, 0])
    assert "touches none" in steps[3].reasons(inp)[0]


def test_flexible_part_needs_no_free_direction():
    seq = np.array([[4, 3, 2, 1, 0]])
    # the cable is blocked by the bracket in every direction but -z, and -z by the base
    assert evaluate(hand_made(True), seq).available[0]
    rigid = evaluate(hand_made(False), seq)
    assert not rigid.order_ok[0, 0] and not rigid.available[0]
    # but a flexible part still blocks the others as its geometry does: the bracket can only
    # leave +z while the cable is there (FREE[(1, 4)] = {+z}), which is free here
    assert evaluate(hand_made(True), np.array([[3, 2, 1, 4, 0]])).feasible[0]


def test_motion_feasibility_from_motion_table():
    # the bolt has one motion that hits the cover (column 3) and one that hits the base
    mf = np.ones((2, 5), dtype=bool)
    mf[0, 3] = False
    mf[1, 0] = False
    motion = MotionTable(
        part=np.array([2, 2]), mf=mf, length=np.array([1.0, 0.5]), direction=np.array([4, 4])
    )
    inp = hand_made(motion=motion)
    inp.strict = np.ones(5, bool)  # the robot must take out every part that is not manual
    inp.__post_init__()
    # bracket and base have no motions at all: robot steps without a motion fail
    ev = evaluate(inp, np.array([[4, 3, 2, 1, 0]]))
    assert not ev.motion_ok[0, 3] and not ev.feasible[0]
    assert ev.motion_ok[0, 2]  # motion 0 is clear once the cover is gone
    why = check_sequence(inp, [4, 3, 2, 1, 0])[3].reasons(inp)
    assert why == ["bracket must be taken out by the robot, but no robot motion of it is clear "
                   "of the remaining parts (it has no robot motion)"]
    # give the bracket a clear motion: the sequence becomes available
    mf2 = np.ones((3, 5), dtype=bool)
    mf2[:2] = mf
    motion2 = MotionTable(
        part=np.array([2, 2, 1]),
        mf=mf2,
        length=np.array([1.0, 0.5, 2.0]),
        direction=np.array([4, 4, 4]),
    )
    inp2 = hand_made(motion=motion2)
    inp2.strict = np.ones(5, bool)
    inp2.__post_init__()
    assert evaluate(inp2, np.array([[4, 3, 2, 1, 0]])).available[0]
    steps = check_sequence(inp2, [4, 3, 2, 1, 0])
    assert steps[2].motion == 0  # the only clear motion of the bolt (motion 1 hits the base)
    assert steps[0].motion is None  # the cable is manual


def test_a_part_the_robot_cannot_take_out_is_a_human_step():
    # the bracket has no robot motion and the bolt's only clear motion needs the cover gone:
    # by default (the human fallback) a human takes the bracket out, and, where the cover is
    # still there, the bolt; the tool changes and the human span count those steps as human
    mf = np.ones((2, 5), dtype=bool)
    mf[0, 3] = False  # motion 0 of the bolt hits the cover
    mf[1, 0] = False  # motion 1 hits the base
    motion = MotionTable(part=np.array([2, 2]), mf=mf, length=np.array([1.0, 0.5]),
                         direction=np.array([4, 4]))
    inp = hand_made(motion=motion)
    seq = [4, 3, 2, 1, 0]  # cable, cover, bolt, bracket, base
    ev = evaluate(inp, np.array([seq]))
    assert ev.available[0]
    assert ev.robot[0].tolist() == [False, False, True, False, True]
    # agents human, human, E5, human, E7: 3 tool changes, travel 5 + 2 + 1 + 3 = 11 (D_max 6)
    assert ev.F[0, 1] == pytest.approx((3 / 4 + 11 / 30) / 2)
    assert ev.F[0, 3] == pytest.approx(3 / 4)  # human steps at 0 and 3 (was 0 and 1: 1 / 4)
    steps = check_sequence(inp, seq)
    assert [st.robot for st in steps] == [False, False, True, False, True]
    assert steps[3].ok and steps[3].reasons(inp) == []
    f, feasible, stable = evaluate_one(inp, seq)
    assert feasible and stable and f == pytest.approx(ev.F[0])
    # the operator's `robot` label keeps the strict rule for that part alone
    inp.strict = np.array([0, 1, 0, 0, 0], bool)
    inp.__post_init__()
    ev = evaluate(inp, np.array([seq]))
    assert not ev.feasible[0] and ev.motion_ok[0].tolist() == [True, True, True, False, True]


def test_a_motion_carries_its_part_out_only_along_a_free_withdrawal():
    # The bracket's robot motion withdraws it +x, clear of every part for the arm and tool.
    # The bracket itself leaves +x freely from the base, but the cable (while there) and the
    # bolt block it in +x: the motion counts only once they are gone.
    mf = np.ones((1, 5), dtype=bool)
    motion = MotionTable(part=np.array([1]), mf=mf, length=np.array([1.0]),
                         direction=np.array([D.index("+x")]))
    IF, _, _ = hand_made_matrices()
    carried = motion.with_withdrawal(IF, np.zeros(5, bool))
    assert list(carried.mf[0]) == [True, True, False, True, False]  # bolt 2, cable 4 block
    flexible = motion.with_withdrawal(IF, np.array([0, 1, 0, 0, 0], bool))
    assert flexible.mf.all()  # a flexible part needs no free direction
    # withdrawing +z instead, the bracket is held by the bolt through it and the cover on it
    up = MotionTable(motion.part, mf, motion.length, np.array([D.index("+z")]))
    assert list(up.with_withdrawal(IF, np.zeros(5, bool)).mf[0]) == [True, True, False, False,
                                                                      True]


def test_check_rejects_bad_sequences():
    inp = hand_made()
    with pytest.raises(DspError, match="exactly once"):
        check_sequence(inp, [4, 3, 2, 2, 0])
    with pytest.raises(DspError, match="must come last"):
        check_sequence(inp, [0, 3, 2, 1, 4])


def test_no_priority_and_single_manual_give_zero():
    inp = hand_made()
    inp.value[:] = False
    inp2 = PlanInput(
        ids=inp.ids,
        names=inp.names,
        if_=inp.if_,
        cs=inp.cs,
        ct=inp.ct,
        com=inp.com,
        tasks=["plate", "graspable", "bolt", "manual", "graspable"],
        tools=["E7", "E1", "E5", "human", "E1"],  # one human step (a "human" tool is one too)
        value=np.zeros(5, bool),
        flexible=inp.flexible,
        root=0,
    )
    ev = evaluate(inp2, np.array([[4, 3, 2, 1, 0]]))
    assert ev.F[0, 2] == 0.0 and ev.F[0, 3] == 0.0


@pytest.mark.parametrize("strict", [False, True])
@pytest.mark.parametrize("seed,n", [(0, 11), (1, 11), (2, 11), (3, 70), (4, 130)])
def test_vectorised_evaluation_equals_the_plain_loop(seed, n, strict):
    rng = np.random.default_rng(seed)
    inp = synthetic_input(n, rng)
    # random motion table: 2 motions per robot part, each colliding with a few parts
    robot = np.flatnonzero(~inp.manual)
    part = np.repeat(robot, 2)
    mf = rng.random((len(part), inp.n)) > 0.1
    inp = PlanInput(
        ids=inp.ids,
        names=inp.names,
        if_=inp.if_,
        cs=inp.cs,
        ct=inp.ct,
        com=inp.com,
        tasks=inp.tasks,
        tools=inp.tools,
        value=inp.value,
        flexible=rng.random(inp.n) < 0.2,
        root=inp.root,
        motion=MotionTable(part, mf, rng.random(len(part)), rng.integers(0, 6, len(part))),
        strict=np.full(inp.n, strict),
    )
    X = random_init(inp, 300 if n < 20 else 20, rng)
    X[:5] = initialise(inp, "ccgi-feasible", 5, rng)  # some available ones at every size
    ev = evaluate(inp, X, PlanSettings(eval_chunk=64))
    for s in range(len(X)):
        f, feas, stab = evaluate_one(inp, X[s])
        assert feas == ev.feasible[s] and stab == ev.stable[s]
        assert f == pytest.approx(ev.F[s])


def test_a_direction_order_that_is_no_permutation_of_the_six_is_refused():
    with pytest.raises(DspError, match="must list each of"):
        PlanSettings(direction_order=("+z", "+x", "-x", "+y", "-y"))
    with pytest.raises(DspError, match="must list each of"):
        PlanSettings(direction_order=("+z", "+z", "-x", "+y", "-y", "-z"))
    turned = PlanSettings(direction_order=["-z", "+z", "+x", "-x", "+y", "-y"])
    assert turned.as_dict()["direction_order"][0] == "-z"
