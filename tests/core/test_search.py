"""NSGA-III / NSGA-II / GA runs: repeatability, statistics, and the exact DP as oracle (AS1)."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.ccg import ccgi
from dspstudio.core.exact import exact_optimum
from dspstudio.core.experiments import ablation, ablation_methods, synthetic_input
from dspstudio.core.plan_settings import OBJECTIVE_KEYS, PlanSettings
from dspstudio.core.search import (
    best_index,
    das_dennis,
    nondominated,
    run_nsga3_iteration,
    run_pymoo_iteration,
    run_search,
)
from dspstudio.core.sequence import evaluate
from dspstudio.errors import DspError
from dspstudio.progress import Cancelled
from tests.conftest import AS1


def small(**kw) -> PlanSettings:
    return PlanSettings(**{"generations": 15, "iterations": 2, "population": 24, **kw})


@pytest.fixture(scope="module")
def product():
    return synthetic_input(14, np.random.default_rng(11))


def test_same_seed_same_run_and_other_seed_differs(product):
    a = run_search(product, small(seed=5))
    b = run_search(product, small(seed=5))
    c = run_search(product, small(seed=6))
    for k in ("final_X", "rates", "obj_mean", "best"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    assert not np.array_equal(a.final_X, c.final_X)


@pytest.mark.parametrize("init", ["ccgi", "ri"])
def test_array_nsga3_is_pymoo_nsga3_step_for_step(product, init):
    # the array loop replaced pymoo's for speed; same seed, same populations and statistics
    s = small(generations=25, population=30, init=init)
    for seed in (0, 7):
        a = run_nsga3_iteration(product, s, seed)
        b = run_pymoo_iteration(product, s, seed)
        for k in ("X", "F", "available", "rates", "obj_mean", "obj_std"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), (seed, k)


def test_parallel_iterations_give_the_same_result(product):
    a = run_search(product, small(seed=2, iterations=3))
    b = run_search(product, small(seed=2, iterations=3, workers=2))
    for k in a.arrays():
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.seeds is not None and np.array_equal(a.seeds.sequences, b.seeds.sequences)


@pytest.mark.parametrize(
    "algorithm,objectives", [("nsga3", "depa"), ("nsga2", "depa"), ("nsga3", "e"), ("nsga3", "dp")]
)
def test_statistics_and_best(product, algorithm, objectives):
    s = small(algorithm=algorithm, objectives=objectives)
    r = run_search(product, s)
    assert r.rates.shape == (2, 15, 3) and r.obj_mean.shape == (2, 15, 4)
    assert ((r.rates >= 0) & (r.rates <= 1)).all() and (r.obj_std >= 0).all()
    # available implies feasible and stable in every generation
    assert (r.rates[..., 2] <= r.rates[..., :2].min(-1) + 1e-12).all()
    assert r.best_available
    ev = evaluate(product, r.best[None])
    assert ev.available[0] and np.allclose(ev.F[0], r.best_F)
    obj = s.objective_indices()
    # the best is the available final sequence of least objective sum
    F, A = r.final_F.reshape(-1, 4), r.final_available.reshape(-1)
    assert r.best_F[obj].sum() == pytest.approx(F[A][:, obj].sum(1).min())
    assert r.nondominated.any() and (r.final_available | ~r.nondominated).all()


def test_best_index_ties_and_nondominated():
    F = np.array([[0.2, 0.3, 0, 0], [0.3, 0.2, 0, 0], [0.1, 0.1, 0, 0], [0.5, 0.5, 0, 0]])
    A = np.array([True, True, False, True])
    assert best_index(F, A, [0, 1]) == 0  # sums tie at 0.5: lower f_d wins; 2 is unavailable
    assert nondominated(F, A, [0, 1]).tolist() == [True, True, False, False]


def test_progress_and_cancel(product):
    calls = []
    run_search(product, small(), lambda d, t, m: calls.append((d, t)))
    assert calls[0] == (0, 30) and calls[-1] == (30, 30)

    def stop(done, total, message):
        if done >= 3:
            raise Cancelled()

    with pytest.raises(Cancelled):
        run_search(product, small(), stop)


def test_generation_observer_sees_every_generation(product):
    for workers in (1, 2):
        seen = []
        r = run_search(
            product,
            small(workers=workers),
            on_generation=lambda i, g, rates, means, seen=seen: seen.append((i, g, rates, means)),
        )
        assert [(i, g) for i, g, _, _ in seen] == [(i, g) for i in range(2) for g in range(15)]
        assert np.allclose(seen[-1][2], r.rates[1, 14]) and np.allclose(
            seen[0][3], r.obj_mean[0, 0]
        )


def test_reference_directions_fit_the_population():
    assert len(das_dennis(4, 100, 6)) == 84
    assert len(das_dennis(4, 30, 6)) <= 30
    with pytest.raises(DspError):
        run_search(synthetic_input(6, np.random.default_rng(0)), small(population=2))
    with pytest.raises(DspError, match="unknown objective"):
        small(objectives="dx").objective_indices()


def test_ablation_methods_and_summaries(product):
    methods = ablation_methods(small())
    assert list(methods)[:3] == ["proposed", "w/o CCGI", "w/o NSGA-III"]
    assert methods["w/o CCGI"].init == "fr" and methods["w/o NSGA-III"].algorithm == "nsga2"
    assert methods["w/o efficiency"].objectives == "dpa"
    assert methods["allocability only"].objectives == "a"
    # the paper's methods run as the paper does; the exact seeds and the local search on the
    # front are a method of their own
    seeded = methods.pop("proposed + exact seeds")
    assert all(m.exact_seed_states == 0 and m.front_evaluations == 0 for m in methods.values())
    assert seeded.exact_seed_states > 0 and seeded.init == "ccgi" and seeded.objectives == "depa"
    assert seeded.front_evaluations > 0
    chosen = {k: methods[k] for k in ("proposed", "difficulty only")}
    out = ablation(product, small(), methods=chosen)
    assert [m.name for m in out] == ["proposed", "difficulty only"]
    assert out[0].mean.shape == (4,) and out[0].rates_mean.shape == (15, 3)
    assert out[0].available_rate == 1.0


def test_a_seeded_search_keeps_every_exact_optimum_in_its_final_front(product):
    from dspstudio.core.exact import exact_optimum

    optima = [exact_optimum(product, c).value for c in "depa"]
    for seed in range(3):  # few generations: survival alone could lose an extreme point
        r = run_search(product, small(seed=seed, generations=3))
        assert r.seeds is not None and len(r.seeds.sequences) >= 1
        for it in range(r.final_F.shape[0]):
            F = r.final_F[it][r.final_available[it]]
            assert F.min(0) == pytest.approx(optima, abs=1e-12), (seed, it)
    unseeded = run_search(product, small(exact_seed_states=0))
    assert unseeded.seeds is None


# -- the exact DP as the oracle, on the real AS1 assembly ---------------------------------------


@pytest.fixture(scope="module")
def as1(tmp_path_factory):
    """AS1 imported through the product pipeline, with operator labels (the rod and one
    bracket valuable, the two rod nuts manual) and its relation matrices."""
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.plan_input import load_plan_input
    from dspstudio.pipeline.product import import_file
    from dspstudio.store import Store

    d = tmp_path_factory.mktemp("as1")
    import_file(AS1, name="as1", projects_dir=d)
    with Store.open("as1", d) as store:
        ids = {r["name"]: r["id"] for r in store.part_table()}
        store.set_labels([ids["rod"], ids["l-bracket"]], value=True)
        store.set_labels([ids["nut"], ids["nut_1"]], task="manual")
        analyze(store, workers=1)
        return load_plan_input(store).inp


@pytest.fixture(scope="module")
def as1_exact(as1):
    return {o: exact_optimum(as1, o) for o in "depa"}


@pytest.mark.slow
def test_as1_ccgi_feasible_gives_available_sequences(as1):
    X = ccgi(as1, 1000, np.random.default_rng(0), feasible=True)
    assert evaluate(as1, X).available.mean() >= 0.99


# objective values closer than this are one optimum: mirror-image orders of AS1's symmetric
# bolts and nuts differ by a micrometre of travel (mesh centres of mass), 1e-7 in f_e
SAME = 1e-6


def ccgi_single_objective_hits(inp, optima, objective, generations=30, population=60):
    """Seeds of 10 whose single-objective run from CCGI ends on the exact optimum."""
    j = OBJECTIVE_KEYS[objective]
    hits = 0
    for seed in range(10):
        r = run_search(
            inp,
            PlanSettings(generations=generations, iterations=1, population=population,
                         seed=seed, objectives=objective),
        )
        assert r.best_available
        assert r.best_F[j] >= optima[objective] - 1e-12  # never below the optimum
        hits += r.best_F[j] - optima[objective] < SAME
    return hits


def nsga3_gaps(inp, optima, generations=500, iterations=2, seed=0):
    """(4,) the largest gap, over the iterations, between each exact optimum and the best of its
    objective in an NSGA-III final population."""
    r = run_search(inp, PlanSettings(generations=generations, iterations=iterations,
                                     population=100, seed=seed))
    pops = list(zip(r.final_F, r.final_available))
    return np.array(
        [max(F[A][:, OBJECTIVE_KEYS[o]].min() - optima[o] for F, A in pops) for o in "depa"]
    )


@pytest.mark.parametrize(
    "objective", [pytest.param(o, marks=pytest.mark.slow) if o != "e" else o for o in "depa"]
)
def test_as1_ccgi_single_objective_reaches_the_exact_optimum(as1, as1_exact, objective):
    # issue 14 target 3. f_e has two basins on AS1 (the manual rod nuts first, or after every
    # bolt with the bolts in reverse order), one block move apart only through much worse
    # orders, and CCGI starts every run in the first: without the final local search and its
    # block escapes (core/local.py) 1 seed of 10 ended on the optimum, 0.006 to 0.008 above it
    optima = {o: res.value for o, res in as1_exact.items()}
    assert ccgi_single_objective_hits(as1, optima, objective) >= 9


def test_as1_nsga3_final_population_holds_every_exact_optimum(as1, as1_exact):
    # each objective's best is polished by descent at the end of an iteration; before it the
    # efficiency optimum was 0.007 away after 100 generations
    optima = {o: res.value for o, res in as1_exact.items()}
    assert (nsga3_gaps(as1, optima) <= 0.005).all()


CORPUS_SMALL = {  # the corpus assemblies of at most 20 active parts, with the edits they need
    "klicky_probe_v1": None,
    "runout_unklicky": 1,  # `dspstudio suggest --apply 1`: no available sequence without it
    "v0_adxl_mount_lis3dh": None,
    "voron_m4nament": None,
}


@pytest.fixture(scope="module")
def corpus_small(tmp_path_factory):
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.plan_input import load_plan_input
    from dspstudio.pipeline.product import import_file
    from dspstudio.pipeline.suggest import apply_suggestion
    from dspstudio.store import Store
    from tests.conftest import ASSEMBLIES

    d = tmp_path_factory.mktemp("corpus")
    out = {}
    for name, suggestion in CORPUS_SMALL.items():
        import_file(ASSEMBLIES / "corpus" / f"{name}.step", name=name, projects_dir=d)
        with Store.open(name, d) as store:
            analyze(store, workers=1)
            if suggestion:
                apply_suggestion(store, suggestion)
                analyze(store, workers=1)
            out[name] = load_plan_input(store).inp
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CORPUS_SMALL))
def test_corpus_ccgi_searches_reach_the_exact_optima(corpus_small, name):
    inp = corpus_small[name]
    assert inp.n <= 20
    optima = {o: exact_optimum(inp, o).value for o in "depa"}
    for o in "depa":
        assert ccgi_single_objective_hits(inp, optima, o) >= 9, o
    assert (nsga3_gaps(inp, optima) <= 0.005).all()


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The built-in demo product (25 non-ignored parts), imported and analysed."""
    from dspstudio.core.demo import build_demo
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.plan_input import load_plan_input
    from dspstudio.pipeline.product import import_assembly
    from dspstudio.store import Store

    d = tmp_path_factory.mktemp("demo")
    assembly = build_demo()
    import_assembly(assembly, projects_dir=d)
    with Store.open(assembly.name, d) as store:
        analyze(store, workers=1)
        return load_plan_input(store).inp


@pytest.mark.slow
def test_demo_ccgi_feasible_and_best_available(demo):
    X = ccgi(demo, 1000, np.random.default_rng(0), feasible=True)
    assert evaluate(demo, X).available.mean() >= 0.99
    # 25 parts, beyond the subset DP: the reachable states give every optimum
    optima = np.array([exact_optimum(demo, o).value for o in "depa"])
    for init in ("ccgi", "ccgi-feasible", "fr"):
        r = run_search(
            demo, PlanSettings(generations=40, iterations=2, population=60, init=init, seed=1)
        )
        assert r.best_available and r.iter_best_available.all(), init
        assert (r.best_F >= optima - 1e-12).all()


def test_as1_reachable_states_give_the_subset_dp_results(as1):
    # the reachable-state search over AS1 (threaded joints included) against DP over all
    # 2^17 subsets: the same optima, the same sequences
    from dspstudio.core.exact import reachable_states
    from dspstudio.core.exact_subsets import subset_optimum

    st = reachable_states(as1)
    assert st.complete and st.count < 2 ** (as1.n - 1) // 20
    for objective in "depa":
        res, ref = exact_optimum(as1, objective, states=st), subset_optimum(as1, objective)
        assert res.value == ref.value and res.sequence.tolist() == ref.sequence.tolist()
