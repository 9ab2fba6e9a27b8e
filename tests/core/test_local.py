"""Local search on sequences: the segment-move neighbourhood and the polish's guarantees."""

from __future__ import annotations

import numpy as np

from dspstudio.core.ccg import ccgi
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.local import (
    _move_count,
    _values,
    insertion_values,
    neighbours,
    polish,
    segment_limit,
    segment_moves,
    tool_block_moves,
)
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import MotionTable, PlanInput, evaluate


def test_segment_moves_are_distinct_permutations():
    for L in (1, 2, 5, 8):
        P = segment_moves(L, L)
        assert ((np.sort(P, axis=1) == np.arange(L)).all())
        assert len(np.unique(P, axis=0)) == len(P)
        assert not (P == np.arange(L)).all(1).any()
        assert len(P) <= _move_count(L, L) + L * L
    # insertions only: every move of one gene elsewhere, (L - 1)^2 distinct orders
    assert len(segment_moves(6, 1)) == 25
    # adjacent exchanges, block exchanges and the whole reversal are single moves
    P = {tuple(p) for p in segment_moves(4, 4)}
    assert {(1, 0, 2, 3), (0, 2, 1, 3), (2, 3, 0, 1), (3, 2, 1, 0)} <= P and len(P) == 15
    assert segment_limit(17, 20_000) == 17 and segment_limit(99, 20_000) == 1


def test_tool_block_moves_keep_runs_whole():
    x = np.array([3, 4, 0, 1, 2, 5])  # root 5 last
    tool = np.array([0, 0, 0, 1, 1, 2])  # runs of x: [3, 4] (tool 1), [0, 1, 2] (tool 0)
    B = tool_block_moves(x, tool)
    assert (B[:, -1] == 5).all() and len(np.unique(B, axis=0)) == len(B)
    assert any(r.tolist() == [0, 1, 2, 3, 4, 5] for r in B)  # the run [3, 4] moved behind 2


def test_polish_never_worsens_and_is_deterministic():
    inp = synthetic_input(14, np.random.default_rng(3))
    X = ccgi(inp, 40, np.random.default_rng(0), feasible=True)
    ev = evaluate(inp, X)
    s = PlanSettings()
    x = X[np.flatnonzero(ev.available)[0]]
    for j in range(4):
        y, v, n = polish(inp, x, j, s)
        e = evaluate(inp, y[None])
        assert e.available[0] and v == e.F[0, j] <= evaluate(inp, x[None]).F[0, j]
        assert y[-1] == inp.root and sorted(y) == list(range(inp.n)) and n > 1
        assert np.array_equal(polish(inp, x, j, s)[0], y)


def test_insertion_values_are_the_evaluated_ones():
    """The one-gene moves' values from x's own counts are the values of evaluating every
    neighbour, number for number (inf where not available), for all four objectives: plain,
    with flexible parts, with own-axis rows and robot motions, and without value parts."""
    rng = np.random.default_rng(5)
    base = synthetic_input(40, np.random.default_rng(5))
    a = base
    flex = PlanInput(a.ids, a.names, a.if_, a.cs, a.ct, a.com, a.tasks, a.tools, a.value,
                     rng.random(40) < 0.2, a.root)
    if8 = np.concatenate([a.if_, rng.random((2, 40, 40)) < 0.95])
    motion = MotionTable(np.repeat(np.arange(40), 4), rng.random((160, 40)) < 0.995,
                         rng.random(160), rng.integers(0, 6, 160))
    robot = PlanInput(a.ids, a.names, if8, a.cs, a.ct, a.com, a.tasks, a.tools, a.value,
                      a.flexible, a.root, motion=motion, axes=rng.random((40, 3)),
                      strict=np.ones(40, bool))
    # the human fallback: a part without a clear motion is a human step, not a dead end
    fallback = PlanInput(a.ids, a.names, if8, a.cs, a.ct, a.com, a.tasks, a.tools, a.value,
                         a.flexible, a.root, motion=motion, axes=robot.axes)
    for inp in (base, flex, robot, fallback, synthetic_input(12, np.random.default_rng(4))):
        P = segment_moves(inp.n - 1, 1)
        finite = 0
        for x in ccgi(inp, 4, np.random.default_rng(0), feasible=True):
            for j in range(4):
                want = _values(inp, neighbours(x, P), j, PlanSettings())
                assert np.array_equal(insertion_values(inp, x, j), want)
                finite += np.isfinite(want).sum()
        assert finite > 0  # available neighbours were compared, not only inf
