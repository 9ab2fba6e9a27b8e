"""The planning CLI on real stores: plan, show, runs, check, experiments, exact, refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from dspstudio.core.assembly import Assembly, Labels, Part
from dspstudio.core.plan_settings import OBJECTIVES as OBJECTIVE_NAMES
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store
from tests.core.test_sequence import COM, hand_made_matrices

# The hand-made product of tests/core/test_sequence.py as box meshes (sizes in metres); the
# relation matrices are the hand-made ones, written as the analysis stage would store them.
SHAPES = [
    ("base", (0.20, 0.20, 0.02), Labels(task="plate", base=True)),
    ("bracket", (0.08, 0.08, 0.03), Labels(task="graspable", value=True)),
    ("bolt", None, Labels(task="bolt")),
    ("cover", (0.10, 0.10, 0.01), Labels(task="manual")),
    ("cable", (0.01, 0.10, 0.01), Labels(task="manual", flexible=True)),
]


def _mesh(name, size, com):
    if size is None:  # an M4 bolt: 4 mm thread, 20 mm long
        m = trimesh.creation.cylinder(radius=0.002, height=0.02, sections=24)
    else:
        m = trimesh.creation.box(extents=size)
    m.apply_translation(np.array(com, float) / 100.0)
    return m


def make_product(projects, name="five", relations=True) -> Store:
    parts = []
    for (pname, size, labels), com in zip(SHAPES, COM):
        m = _mesh(pname, size, com)
        labels.source = {"task": "operator"}
        parts.append(
            Part(
                name=pname,
                path=f"/{pname}",
                vertices=np.asarray(m.vertices),
                faces=np.asarray(m.faces),
                labels=labels,
            )
        )
    import_assembly(Assembly(name=name, parts=parts), projects_dir=projects)
    store = Store.open(name, projects)
    if relations:
        save_relations(store)
    return store


def save_relations(store: Store) -> None:
    IF, CS, CT = hand_made_matrices()
    ids = np.array([r["id"] for r in store.part_table()])
    store.save_result(
        "relations",
        {"parts": ids, "if": IF, "cf": np.ones((12, 5, 5), bool), "cs": CS, "ct": CT},
        {},
        store.assembly_hash(),
    )


def ids_of(store: Store) -> dict[str, int]:
    return {r["name"]: r["id"] for r in store.part_table()}


def test_plan_show_runs(cli, projects):
    store = make_product(projects)
    ids = ids_of(store)
    out = cli(
        "plan",
        "-p",
        "five",
        "--generations",
        "5",
        "--iterations",
        "2",
        "--population",
        "8",
        "--json",
    ).stdout
    plan = json.loads(out)
    assert set(plan) >= {
        "run",
        "sequence",
        "names",
        "objectives",
        "available",
        "feasible",
        "stable",
        "steps",
    }
    assert plan["available"] and plan["feasible"] and plan["stable"]
    assert set(plan["objectives"]) == {"difficulty", "efficiency", "prioritization", "allocability"}
    assert plan["sequence"][-1] == ids["base"]
    seq_names = plan["names"]
    assert seq_names.index("cover") < seq_names.index("bolt") < seq_names.index("bracket")
    steps = {s["name"]: s for s in plan["steps"]}
    assert steps["cover"]["agent"] == "human" and steps["cover"]["tool"] == "human"
    assert steps["bolt"]["agent"] == "robot" and steps["bolt"]["tool"] == "E5"
    assert steps["bolt"]["direction"] == "+z"  # its only way out
    shown = json.loads(cli("show", "-p", "five", "--json").stdout)
    assert shown["run"] == plan["run"] and shown["sequence"] == plan["sequence"]
    table = cli("show", "-p", "five", "--run", str(plan["run"])).stdout
    assert "bracket" in table and "available" in table
    runs = json.loads(cli("runs", "-p", "five", "--json").stdout)
    assert [r["run"] for r in runs] == [plan["run"]] and runs[0]["kind"] == "plan"
    assert "plan" in cli("runs", "-p", "five").stdout
    run = store.load_run(plan["run"])
    assert run.arrays["rates"].shape == (2, 5, 3)
    assert run.arrays["obj_mean"].shape == (2, 5, 4)
    assert run.arrays["final_X"].shape == (2, 8, 5)
    assert set(run.arrays["best"].tolist()) == set(ids.values())


def test_choose_makes_another_sequence_the_runs_plan(cli, projects):
    store = make_product(projects)
    i = ids_of(store)
    plan = json.loads(cli("plan", "-p", "five", "--generations", "4", "--iterations", "1",
                          "--population", "8", "--json").stdout)  # fmt: skip
    other = [i[n] for n in ("cable", "cover", "bolt", "bracket", "base")]
    if other == plan["sequence"]:
        other = [i[n] for n in ("cover", "cable", "bolt", "bracket", "base")]
    seq = ",".join(map(str, other))
    chosen = json.loads(cli("choose", "-p", "five", "--sequence", seq, "--json").stdout)
    assert chosen["sequence"] == other and chosen["search_best"] == plan["sequence"]
    shown = json.loads(cli("show", "-p", "five", "--json").stdout)
    assert shown["sequence"] == other and shown["available"]
    exported = projects / "plan.json"
    cli("export", "-p", "five", "--json", str(exported))
    assert json.loads(exported.read_text())["sequence"] == other
    # choosing the search's best again restores the run as it was
    best = ",".join(map(str, plan["sequence"]))
    assert "search's best is its plan again" in cli("choose", "-p", "five", "--sequence",
                                                    best).stdout  # fmt: skip
    shown = json.loads(cli("show", "-p", "five", "--json").stdout)
    assert shown["sequence"] == plan["sequence"] and shown["search_best"] is None


def test_same_seed_repeats_a_run(cli, projects):
    store = make_product(projects)
    args = (
        "plan",
        "-p",
        "five",
        "--generations",
        "4",
        "--iterations",
        "2",
        "--population",
        "8",
        "--seed",
        "3",
        "--init",
        "ri",
        "--json",
    )
    a, b = json.loads(cli(*args).stdout), json.loads(cli(*args).stdout)
    assert a["sequence"] == b["sequence"] and a["run"] != b["run"]
    ra, rb = store.load_run(a["run"]), store.load_run(b["run"])
    for k in ("final_X", "rates", "obj_mean"):
        assert np.array_equal(ra.arrays[k], rb.arrays[k])


def test_check_explains_each_failure(cli, projects):
    store = make_product(projects)
    i = ids_of(store)
    good = ",".join(str(i[n]) for n in ("cable", "cover", "bolt", "bracket", "base"))
    out = json.loads(cli("check", "-p", "five", "--sequence", good, "--json").stdout)
    assert out["available"]
    bad = ",".join(str(i[n]) for n in ("bolt", "cover", "bracket", "cable", "base"))
    r = cli("check", "-p", "five", "--sequence", bad, ok=False)
    assert r.exit_code == 1
    assert "bolt is blocked in every direction" in r.output and "+z by cover" in r.output
    assert "touches none of the remaining parts" in r.output  # the cable after the bracket
    r = cli("check", "-p", "five", "--sequence", "1,2", ok=False)
    assert r.exit_code == 1 and "every non-ignored part" in r.output
    r = cli("check", "-p", "five", "--sequence", "a,b", ok=False)
    assert "part ids separated by commas" in r.output


def test_exact_plan(cli, projects):
    make_product(projects)
    out = json.loads(cli("plan", "-p", "five", "--exact", "--objective", "e", "--json").stdout)
    assert out["exact"] and out["available"]
    assert out["objectives"]["efficiency"] == pytest.approx((0.75 + 11 / 30) / 2)
    assert out["names"] == ["cable", "cover", "bolt", "bracket", "base"]
    r = cli("plan", "-p", "five", "--exact", "--objective", "z", ok=False)
    assert "unknown --objective" in r.output


def test_experiments(cli, projects, tmp_path):
    make_product(projects)
    rates = json.loads(cli("experiment", "init", "-p", "five", "--trials", "50", "--json").stdout)
    assert set(rates) == {"ccgi", "ccgi-feasible", "ri", "fr", "sr", "sfr"}
    assert rates["ccgi-feasible"]["available"] == 1.0
    assert "available %" in cli("experiment", "init", "-p", "five", "--trials", "20").stdout
    plots = tmp_path / "plots"
    out = json.loads(
        cli(
            "experiment",
            "ablation",
            "-p",
            "five",
            "--generations",
            "3",
            "--iterations",
            "2",
            "--population",
            "8",
            "--plots",
            plots,
            "--json",
        ).stdout
    )
    names = [m["method"] for m in out["methods"]]
    assert names[:3] == ["proposed", "w/o CCGI", "w/o NSGA-III"] and len(names) == 12
    assert names[-1] == "proposed + exact seeds"
    assert (plots / "radar.png").read_bytes()[:4] == b"\x89PNG"
    assert (plots / "convergence.png").stat().st_size > 1000


def test_refuses_missing_and_stale_matrices(cli, projects):
    store = make_product(projects, relations=False)
    r = cli("plan", "-p", "five", ok=False)
    assert r.exit_code == 1 and "relation matrices of five are missing" in r.output
    assert "dspstudio analyze -p five" in r.output
    save_relations(store)
    cli("label", "-p", "five", "bracket", "--no-value")
    r = cli("plan", "-p", "five", ok=False)
    assert r.exit_code == 1 and "stale" in r.output
    r = cli("show", "-p", "five", ok=False)
    assert r.exit_code == 1 and "no plan runs yet" in r.output


def test_locked_parts_are_named_and_stored(cli, projects):
    store = make_product(projects, relations=False)
    IF, CS, CT = hand_made_matrices()
    # lock cover, bolt and bracket against each other: the cover may no longer leave +z
    # relative to the bolt, and no other way either (D order: +x -x +y -y +z -z)
    IF[:, 2, 3] = False
    IF[[1, 0, 3, 2, 5, 4], 3, 2] = False
    ids = np.array([r["id"] for r in store.part_table()])
    store.save_result(
        "relations",
        {"parts": ids, "if": IF, "cf": np.ones((12, 5, 5), bool), "cs": CS, "ct": CT},
        {},
        store.assembly_hash(),
    )
    r = cli("plan", "-p", "five", "--generations", "3", "--iterations", "1", ok=False)
    assert r.exit_code == 1
    assert "no available sequence" in r.output
    for name in ("cover", "bolt", "bracket"):
        assert name in r.output
    run = store.load_run(kind="plan")
    assert not run.summary["available"] and run.summary["explanation"]
    assert sorted(run.summary["locked"]) == sorted(ids[[1, 2, 3]].tolist())
    shown = json.loads(cli("show", "-p", "five", "--json").stdout)
    assert not shown["available"] and any(not s["ok"] for s in shown["steps"])


def save_motions(store: Store, bracket_clear: bool = True) -> None:
    """A motion result as the robot stage stores it, its part order reversed on purpose."""
    ids = ids_of(store)
    parts = np.array([ids[n] for n in ("cable", "cover", "bolt", "bracket", "base")])
    col = {n: k for k, n in enumerate(("cable", "cover", "bolt", "bracket", "base"))}
    # bolt: motion 0 hits the cover (fine once it is gone), motion 1 (shorter) hits the base;
    # bracket: motion 2, clear of everything unless told otherwise
    mf = np.ones((3, 5), dtype=np.uint8)
    mf[0, col["cover"]] = 0
    mf[1, col["base"]] = 0
    if not bracket_clear:
        mf[2, col["base"]] = 0
    store.save_result(
        "motion",
        {
            "parts": parts,
            "motion_part": np.array([col["bolt"], col["bolt"], col["bracket"]]),
            "mf": mf,
            "motion_slot": np.array([0, 1, 2]),
            "motion_contact": np.tile([0.1, 0.2, 0.3, 1.0, 0, 0, 0], (3, 1)),
            "motion_direction": np.array([4, 4, 0]),
            "motion_length": np.array([2.0, 1.0, 3.0]),
            "traj_offsets": np.array([0, 2, 4, 7]),
            "traj_points": np.arange(49.0).reshape(7, 7),
            "traj_times": np.arange(7.0),
        },
        {"joint_names": [f"j{i}" for i in range(7)]},
        store.assembly_hash(),
    )


def test_show_adds_robot_motions(cli, projects):
    store = make_product(projects)
    save_motions(store)
    plan = json.loads(
        cli(
            "plan",
            "-p",
            "five",
            "--generations",
            "5",
            "--iterations",
            "1",
            "--population",
            "8",
            "--json",
        ).stdout
    )
    assert plan["available"]
    steps = {s["name"]: s for s in plan["steps"]}
    bolt, bracket = steps["bolt"], steps["bracket"]
    assert (
        bolt["slot"] == 0 and bolt["trajectory"]["points"] == np.arange(14.0).reshape(2, 7).tolist()
    )  # motion 1 is shorter but hits the base: motion 0 is the clear one
    assert bolt["trajectory"]["joint_names"][0] == "j0" and bolt["contact"][3] == 1.0
    assert bracket["slot"] == 2 and bracket["direction"] == "+x"  # the motion's direction
    assert len(bracket["trajectory"]["times"]) == 3
    assert "trajectory" not in steps["cover"]  # manual


def test_motions_of_other_tools_are_refused(cli, projects):
    store = make_product(projects)
    save_motions(store)
    m = store.load_result("motion")
    ids = ids_of(store)
    meta = {**m.meta, "tools": {str(ids["bolt"]): "E5", str(ids["bracket"]): "E7"}}
    store.save_result("motion", m.arrays, meta, m.input_hash)
    r = cli("plan", "-p", "five", ok=False)
    assert r.exit_code == 1 and "other tools for bracket" in r.output and "simulate" in r.output


def test_no_clear_motion_is_explained(cli, projects):
    store = make_product(projects)
    save_motions(store, bracket_clear=False)
    i = ids_of(store)
    seq = ",".join(str(i[n]) for n in ("cable", "cover", "bolt", "bracket", "base"))
    # the bracket's only motion meets the base, which stays: a human takes it out, saying why
    shown = json.loads(cli("check", "-p", "five", "--sequence", seq, "--json").stdout)
    bracket = next(st for st in shown["steps"] if st["name"] == "bracket")
    assert shown["available"] and bracket["agent"] == "human"
    assert bracket["why_human"].endswith("meets base, still there at this step")
    # the operator's robot label: the robot must take it out, and cannot
    cli("label", "-p", "five", "bracket", "--robot")
    r = cli("check", "-p", "five", "--sequence", seq, ok=False)
    assert r.exit_code == 1 and "bracket must be taken out by the robot" in r.output
    assert "(each meets base)" in " ".join(r.output.split())
    r = cli(
        "plan",
        "-p",
        "five",
        "--generations",
        "3",
        "--iterations",
        "1",
        "--population",
        "8",
        ok=False,
    )
    assert r.exit_code == 1 and "bracket" in r.output and "robot motion" in r.output


def test_toolpost_has_no_available_sequence(cli, projects):
    from dspstudio.pipeline.analysis import analyze
    from tests.conftest import TOOLPOST

    cli("import", TOOLPOST, "--name", "tp")
    with Store.open("tp", projects) as store:
        analyze(store, workers=1)
        parts = {r["name"]: r for r in store.part_table()}
    # the ring is trapped on the body: they leave the block together, as one piece
    assert parts["Ring"]["permanent"] and parts["Ring"]["label_source"]["host"] == "body"
    out = cli("plan", "-p", "tp", "--generations", "10", ok=False)
    assert out.exit_code == 1
    text = " ".join(out.output.split())
    assert "no available sequence with straight withdrawals (all 11 reachable removal states " \
           "tried): no order can take out wedge" in text
    assert "wedge is blocked +x by Part1" in text and "a human takes wedge out" in text
    assert "make wedge flexible" not in text  # a wedge is rigid: no suggestion bends it
    with Store.open("tp", projects) as store:
        run = store.load_run(kind="plan")
        assert not run.summary["available"] and run.summary["searched"]
        assert "no order can take out wedge" in run.summary["explanation"][0]
    shown = json.loads(cli("show", "-p", "tp", "--json").stdout)
    assert not shown["available"] and shown["explanation"]
    assert any("blocked in every direction" in " ".join(s["reasons"]) for s in shown["steps"])
    exact = cli("plan", "-p", "tp", "--exact", ok=False)
    assert exact.exit_code == 1 and "no available sequence" in exact.output


def test_ignored_parts_are_left_out(cli, projects):
    store = make_product(projects, relations=False)
    ids = ids_of(store)
    cli("label", "-p", "five", "cable", "--ignore")
    IF, CS, CT = hand_made_matrices()
    keep = [0, 1, 2, 3]  # without the cable
    order = np.array([r["id"] for r in store.part_table()])[keep]
    store.save_result(
        "relations",
        {
            "parts": order,
            "if": IF[:, keep][:, :, keep],
            "cf": np.ones((12, 4, 4), bool),
            "cs": CS[np.ix_(keep, keep)],
            "ct": CT[np.ix_(keep, keep)],
        },
        {},
        store.assembly_hash(),
    )
    plan = json.loads(
        cli(
            "plan",
            "-p",
            "five",
            "--generations",
            "5",
            "--iterations",
            "1",
            "--population",
            "6",
            "--json",
        ).stdout
    )
    assert plan["available"] and ids["cable"] not in plan["sequence"]
    assert plan["names"] == ["cover", "bolt", "bracket", "base"]
    r = cli(
        "check",
        "-p",
        "five",
        "--sequence",
        ",".join(str(ids[n]) for n in ("cable", "cover", "bolt", "bracket", "base")),
        ok=False,
    )
    assert "unknown or ignored part" in r.output


def test_negative_seed_is_a_usage_error(cli, projects):
    make_product(projects)
    for args in (("plan", "-p", "five"), ("experiment", "init", "-p", "five")):
        out = cli(*args, "--seed", "-1", ok=False)
        assert out.exit_code == 2 and "--seed" in out.output, args
        assert out.exception is None or isinstance(out.exception, SystemExit)
    assert Store.open("five", projects).list_runs() == []


def test_exact_all_and_the_gap_of_the_search(cli, projects):
    make_product(projects)
    r = cli("plan", "-p", "five", "--exact", "--objective", "all")
    assert "reachable removal states" in r.output and "exact optima" in r.output
    out = json.loads(cli("plan", "-p", "five", "--exact", "--objective", "all", "--json").stdout)
    assert out["exact"] and out["states"] > 0 and set(out["optima"]) == {
        "difficulty", "efficiency", "prioritization", "allocability"}
    assert out["optima"]["efficiency"] == pytest.approx((0.75 + 11 / 30) / 2)
    assert set(out["fronts"]) == {"de", "dp", "da", "ep", "ea", "pa", "depa"}
    assert "exact Pareto front of all four objectives (depa)" in r.output
    # every point comes with a sequence of part ids that `check` confirms scores it
    for key, points in out["fronts"].items():
        seqs = out["front_sequences"][key]
        assert len(seqs) == len(points) >= 1, key
        for seq, point in zip(seqs, points, strict=True):
            checked = json.loads(cli("check", "-p", "five", "--sequence", ",".join(map(str, seq)),
                                     "--json").stdout)
            assert checked["available"], (key, seq)
            got = [checked["objectives"][n] for n in OBJECTIVE_NAMES if n[0] in key]
            assert got == pytest.approx(point, abs=1e-9), (key, seq)
    refused = cli("plan", "-p", "five", "--exact", "--max-states", "2", ok=False)
    assert refused.exit_code != 0 and "reachable removal states" in refused.output
    assert "--max-states" in refused.output
    searched = json.loads(cli("plan", "-p", "five", "--generations", "5", "--iterations", "1",
                              "--population", "12", "--json").stdout)
    gap = searched["vs_exact"]["gap"]
    assert set(gap) == set(out["optima"]) and min(gap.values()) >= -1e-12
    # seeded with the exact optima, the final front holds each of them, even after 5 generations
    assert searched["seeded"]["used"] and searched["seeded"]["sequences"] >= 1
    assert searched["vs_exact"]["front_gap"] == pytest.approx(dict.fromkeys(gap, 0.0), abs=1e-12)
    # the search's front, grown by local search, is the exact four-objective front here
    depa = searched["vs_exact"]["fronts"]["depa"]
    assert depa["hypervolume_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert depa["found_points"] == depa["exact_points"] == searched["search_front"]["points"]
    assert searched["search_front"]["complete"] and searched["search_front"]["evaluations"] > 0
    assert searched["vs_exact"]["fronts"]["dp"]["exact_points"] >= 1
    said = cli("plan", "-p", "five", "--generations", "5", "--iterations", "1", "--population",
               "12", "--front-evaluations", "10").output
    assert "the search's front:" in said and "stopped at --front-evaluations 10" in said
    rows = json.loads(cli("experiment", "ablation", "-p", "five", "--generations", "3",
                          "--iterations", "1", "--population", "12", "--json").stdout)["methods"]
    assert all(r["gap"] is not None and min(r["gap"].values()) >= -1e-12 for r in rows)


def test_alternatives_are_the_distinct_non_dominated_sequences_best_sum_first():
    from datetime import datetime

    from dspstudio.pipeline.planning import alternatives
    from dspstudio.store import Run

    X = np.array([[[1, 2, 3], [2, 1, 3], [1, 2, 3]], [[3, 2, 1], [2, 3, 1], [1, 3, 2]]])
    F = np.array([[[0.2, 0.2, 0.2, 0.2], [0.1, 0.1, 0.1, 0.1], [0.2, 0.2, 0.2, 0.2]],
                  [[0.0, 0.0, 0.0, 0.9], [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.0, 0.0]]])
    keep = np.array([[True, True, True], [True, False, True]])
    run = Run(1, "plan", {}, {}, {"final_X": X, "final_F": F, "nondominated": keep}, "h",
              datetime.now())
    got_X, got_F = alternatives(run, limit=10)
    # [2, 3, 1] is dominated, [1, 2, 3] is there twice; the sum orders them
    assert got_X.tolist() == [[1, 3, 2], [2, 1, 3], [1, 2, 3], [3, 2, 1]]
    assert got_F.sum(1).tolist() == pytest.approx([0.0, 0.4, 0.8, 0.9])
    assert alternatives(run, limit=2)[0].tolist() == [[1, 3, 2], [2, 1, 3]]
    empty = Run(2, "plan", {}, {}, {}, "h", datetime.now())
    assert alternatives(empty, 5)[0].shape == (0, 0)
    # a run with a front (grown by local search): its members, best sum first
    front = Run(3, "plan", {}, {}, {"final_X": X, "final_F": F, "nondominated": keep,
                                    "front_X": np.array([[2, 1, 3], [3, 1, 2]]),
                                    "front_F": np.array([[0.1] * 4, [0.0, 0.0, 0.0, 0.05]])},
                "h", datetime.now())
    assert alternatives(front, 5)[0].tolist() == [[3, 1, 2], [2, 1, 3]]


def test_a_population_that_cannot_fit_in_memory_is_refused_before_anything_runs(cli, projects):
    store = make_product(projects)
    before = len(store.list_runs())
    r = cli("plan", "-p", "five", "--population", "1000000000", "--generations", "1", ok=False)
    said = " ".join(r.output.split())
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "--population 1,000,000,000 would need about" in said and "GiB" in said
    assert "lower --population" in said
    assert len(store.list_runs()) == before  # nothing stored
