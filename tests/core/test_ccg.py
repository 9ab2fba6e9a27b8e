"""The contact-and-connection graph and the initialisers."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.ccg import bfs_distance, ccg, ccgi, initialise, random_init
from dspstudio.core.experiments import init_rates, synthetic_input
from dspstudio.core.plan_settings import INITIALISERS
from dspstudio.core.sequence import PlanInput, evaluate
from dspstudio.errors import DspError
from tests.core.test_sequence import hand_made


def graph_product(edges: list[tuple[int, int]], tasks: list[str]) -> PlanInput:
    """A product that is only a contact graph: no interference at all, root 0."""
    n = len(tasks)
    ct = np.zeros((n, n), dtype=bool)
    for a, b in edges:
        ct[a, b] = ct[b, a] = True
    return PlanInput(
        ids=np.arange(n),
        names=[f"n{k}" for k in range(n)],
        if_=np.ones((6, n, n), bool),
        cs=ct.astype(int),
        ct=ct,
        com=np.zeros((n, 3)),
        tasks=tasks,
        tools=["E1"] * n,
        value=np.zeros(n, bool),
        flexible=np.zeros(n, bool),
        root=0,
    )


def test_graph_nodes_and_connection_edges():
    g = ccg(hand_made())
    assert g.number_of_nodes() == 5
    assert g.nodes[2]["fixing"] and not g.nodes[1]["fixing"]
    assert g.edges[1, 2]["connection"] and not g.edges[0, 1]["connection"]
    assert set(g.edges) == {(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (1, 4)}


def test_breadth_first_distance_within_alive_parts():
    p = graph_product([(0, 1), (1, 2), (2, 3)], ["plate"] * 4)
    alive = np.array([[1, 1, 1, 1], [1, 0, 1, 1]], dtype=bool)
    d = bfs_distance(p._adj, alive, 0)
    assert d[0].tolist() == [0, 1, 2, 3]
    assert d[1].tolist() == [0, -1, -1, -1]


def test_ccgi_follows_the_five_steps():
    # root 0 - plate 1; bolt 2 joins 1 and 0; plate 3 on 1 held by screw 4, which touches 1 too.
    # distances: 1, 2 -> 1; 3, 4 -> 2.  Step 3 draws 3 or 4 (farthest); if 3 (not fixing), its
    # fixing neighbour 4 connects to another part (1), so 4 goes anyway.  Then 3 is alone at
    # distance 2 and has no fixing neighbour left: 3.  Then 1 or 2 is drawn; 2 is fixing, and
    # for 1 its fixing neighbour 2 also touches 0: 2.  Then 1, the root last.
    p = graph_product(
        [(0, 1), (0, 2), (1, 2), (1, 3), (3, 4), (1, 4)],
        ["plate", "plate", "bolt", "plate", "screw"],
    )
    X = ccgi(p, 50, np.random.default_rng(0))
    assert (X == [4, 3, 2, 1, 0]).all()


def test_ccgi_fixing_neighbour_that_holds_nothing_else_is_not_taken():
    # plate 2 and nut 3 both hang on plate 1 (distance 2).  Drawing the nut removes it; drawing
    # plate 2 removes plate 2 itself, since the nut is not its neighbour.
    p = graph_product([(0, 1), (1, 2), (1, 3)], ["plate", "plate", "plate", "nut"])
    X = ccgi(p, 30, np.random.default_rng(1))
    assert set(map(tuple, X.tolist())) == {(2, 3, 1, 0), (3, 2, 1, 0)}


def test_ccgi_random_choice_among_farthest():
    p = graph_product([(0, 1), (0, 2), (0, 3)], ["plate"] * 4)
    X = ccgi(p, 200, np.random.default_rng(2))
    firsts = np.bincount(X[:, 0], minlength=4)
    assert firsts[0] == 0 and (firsts[1:] > 30).all()


def test_initialisers_give_permutations_with_root_last():
    inp = synthetic_input(15, np.random.default_rng(3))
    for m in INITIALISERS:
        X = initialise(inp, m, 40, np.random.default_rng(4))
        assert X.shape == (40, 15)
        assert (np.sort(X, axis=1) == np.arange(15)).all()
        assert (X[:, -1] == inp.root).all()
    with pytest.raises(DspError, match="unknown initialiser"):
        initialise(inp, "magic", 3, np.random.default_rng(0))


def test_same_seed_same_initial_sequences():
    inp = synthetic_input(12, np.random.default_rng(5))
    a = initialise(inp, "ccgi", 20, np.random.default_rng(9))
    b = initialise(inp, "ccgi", 20, np.random.default_rng(9))
    assert (a == b).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ccgi_feasible_gives_available_sequences(seed):
    inp = synthetic_input(20, np.random.default_rng(seed))
    X = ccgi(inp, 300, np.random.default_rng(seed), feasible=True)
    assert evaluate(inp, X).available.mean() >= 0.99


def test_rearrangement_helps_feasibility():
    inp = synthetic_input(20, np.random.default_rng(7))
    rates = init_rates(inp, 150, np.random.default_rng(7))
    assert rates["fr"]["feasible"] >= rates["ri"]["feasible"]
    assert rates["sfr"]["feasible"] >= rates["ri"]["feasible"]
    assert rates["ccgi-feasible"]["available"] >= 0.99
    X = random_init(inp, 5, np.random.default_rng(0))
    assert (X[:, -1] == inp.root).all()


def test_feasible_ccgi_keeps_a_part_carried_by_its_pin():
    # an idler carried only by its pin (a bolt into the root): CCGI step 4 takes the pin first
    # (it connects the idler to the root) and leaves the idler floating; ccgi-feasible does not
    p = graph_product([(0, 1), (1, 2)], ["plate", "bolt", "graspable"])
    plain = ccgi(p, 10, np.random.default_rng(0))
    assert (plain == [1, 2, 0]).all() and not evaluate(p, plain).stable.any()
    smart = ccgi(p, 10, np.random.default_rng(0), feasible=True)
    assert (smart == [2, 1, 0]).all() and evaluate(p, smart).available.all()
