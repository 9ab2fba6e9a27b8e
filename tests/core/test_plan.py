"""The plan type: its JSON is the shape `show --json` prints, key for key and in order."""

from dspstudio.core.plan import Plan, PlanStep, Trajectory

SHOWN = {
    "run": 3, "sequence": [2, 1], "names": ["bolt", "base"],
    "objectives": {"difficulty": 0.5, "efficiency": 1.0, "prioritization": 0.0,
                   "allocability": 0.25},
    "available": True, "feasible": True, "stable": True,
    "steps": [
        {"part": 2, "name": "bolt", "agent": "robot", "tool": "E5", "direction": "+z",
         "ok": True, "reasons": [], "contact": [0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0], "slot": 1,
         "trajectory": {"joint_names": ["j1"], "points": [[0.0], [0.5]], "times": [0.0, 1.0]}},
        {"part": 1, "name": "base", "agent": "human", "tool": "human", "direction": None,
         "ok": True, "reasons": []},
    ],
    "explanation": [], "stale": False, "exact": False, "robot_simulated": True,
    "search_best": None, "vs_exact": {"gap": 0.0},
}  # fmt: skip


def test_show_json_round_trips_in_order():
    plan = Plan.from_json(SHOWN)
    assert plan.steps[0].trajectory == Trajectory(["j1"], [[0.0], [0.5]], [0.0, 1.0])
    assert plan.steps[0].robot and not plan.steps[1].robot
    assert plan.extra == {"vs_exact": {"gap": 0.0}}
    assert list(plan.to_json().items()) == list(SHOWN.items())


def test_an_alternative_has_no_search_best():
    plan = Plan([1], [PlanStep(1, "base")], run=2, alternative=True)
    out = plan.to_json()
    assert out["alternative"] is True and "search_best" not in out


def test_a_selective_plan_names_what_it_leaves():
    plan = Plan.from_json({"sequence": [4], "steps": [], "partial": True, "left": [5, 6],
                           "left_names": ["a", "b"], "target_names": ["motor"]})
    assert plan.partial and plan.left == [5, 6] and plan.target_names == ["motor"]
    assert not Plan([], []).partial and Plan([], []).left == []
