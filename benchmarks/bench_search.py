"""Sequence search speed: the demo product's full search, and population evaluation throughput.

Prints (1) 500 generations x 10 iterations x population 100 of NSGA-III on the demo product
(imported and analysed here) beside the reference system's 1,050 s; (2) sequences evaluated per
second at N = 30 and N = 100, vectorised against a plain per-sequence Python loop, same run.

    .venv/bin/python benchmarks/bench_search.py [--quick]
    .venv/bin/python benchmarks/bench_search.py --fronts [--generations 200] [--seeds 10]

--fronts: the seeded and the unseeded search's final fronts against the exact four-objective
front (all four optima held? hypervolume ratio) on the demo and generated 30-40 part products.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from dspstudio.core.ccg import initialise
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.sequence import evaluate, evaluate_one

REFERENCE_SECONDS = 1050.0


def demo_store(directory: str):
    """The demo product in a fresh store with its relation matrices."""
    from dspstudio.core.demo import build_demo
    from dspstudio.pipeline.product import import_assembly
    from dspstudio.store import Store

    import_assembly(build_demo(), projects_dir=directory, force=True)
    store = Store.open(build_demo().name, directory)
    from dspstudio.pipeline.analysis import analyze

    analyze(store)
    return store


def bench_demo(generations: int, iterations: int, workers: int) -> None:
    from dspstudio.core.search import (
        keep_seeded_optima,
        polish_extremes,
        run_pymoo_iteration,
        run_search,
    )
    from dspstudio.pipeline.plan_input import load_plan_input, locked_parts

    with tempfile.TemporaryDirectory() as d:
        store = demo_store(d)
        inp = load_plan_input(store).inp
        store.close()
    locked = locked_parts(inp)
    settings = PlanSettings(
        generations=generations, iterations=iterations, population=100, workers=workers
    )
    t0 = time.perf_counter()
    res = run_search(inp, settings)
    dt = time.perf_counter() - t0
    print(
        f"demo product: N = {inp.n} parts, {generations} generations x {iterations} "
        f"iterations, population 100, NSGA-III, {workers} worker process(es); target < 10 s"
    )
    print(
        f"  search            {dt:8.1f} s   (reference system: {REFERENCE_SECONDS:.0f} s, "
        f"{REFERENCE_SECONDS / dt:.0f}x)"
    )
    print(f"  per generation    {1000 * dt / (generations * iterations):8.2f} ms")
    # before: pymoo's own loop, the same populations; timed on a share of the iterations;
    # the final local search (polish_extremes) timed on its own
    seeds = np.random.default_rng(settings.seed).integers(0, 2**31 - 1, iterations)
    n_before = max(1, iterations // 5)
    before = polish = 0.0
    same = True
    start = res.seeds.sequences if res.seeds is not None else None
    for i, x in enumerate(seeds[:n_before]):
        t0 = time.perf_counter()
        raw = run_pymoo_iteration(inp, settings, int(x), seeds=start)
        t1 = time.perf_counter()
        polished = keep_seeded_optima(inp, settings, polish_extremes(inp, settings, raw), start)
        same &= np.array_equal(polished.X, res.final_X[i])
        before += t1 - t0
        polish += time.perf_counter() - t1
    before *= iterations / n_before
    polish *= iterations / n_before
    print(f"  before (pymoo loop, {n_before} of {iterations} iterations, scaled) {before:8.1f} s"
          f"   = {before / dt:.1f}x the time; same final populations: {same}")
    print(f"  of the search, the final local search of each objective's best {polish:8.2f} s")
    if res.seeds is not None:
        print(f"  of the search, its exact seeds ({len(res.seeds.sequences)} sequences over "
              f"{res.seeds.states:,} states) {res.seeds.seconds:8.2f} s")
    print(
        f"  best available: {res.best_available}; objectives {np.round(res.best_F, 4)}"
        + (f"; locked parts {locked}" if locked else "")
    )


def bench_throughput(N: int, n_vec: int, n_loop: int, rng: np.random.Generator) -> None:
    inp = synthetic_input(N, rng)
    X = initialise(inp, "ri", n_vec, rng)
    X[: n_vec // 2] = initialise(inp, "ccgi-feasible", n_vec // 2, rng)
    evaluate(inp, X[:10])
    t0 = time.perf_counter()
    ev = evaluate(inp, X)
    t_vec = time.perf_counter() - t0
    t0 = time.perf_counter()
    for s in range(n_loop):
        evaluate_one(inp, X[s])
    t_loop = time.perf_counter() - t0
    vec, loop = n_vec / t_vec, n_loop / t_loop
    print(
        f"N = {N:3d}: vectorised {vec:12,.0f} seq/s   plain loop {loop:10,.0f} seq/s   "
        f"ratio {vec / loop:6.0f}x   ({ev.available.mean():.0%} available)"
    )


def bench_generated(n: int, generations: int, iterations: int) -> None:
    """NSGA-III on a generated product of n parts, population 100, one process."""
    from dspstudio.core.search import run_search

    inp = synthetic_input(n, np.random.default_rng(1))
    settings = PlanSettings(generations=generations, iterations=iterations, population=100,
                            workers=1)
    t0 = time.perf_counter()
    res = run_search(inp, settings)
    dt = time.perf_counter() - t0
    print(f"generated product: N = {n} parts, {generations} x {iterations}, population 100, "
          f"NSGA-III, 1 process: {dt:8.1f} s (target < 60 s); best available "
          f"{res.best_available}")


def bench_fronts(generations: int, iterations: int, n_seeds: int, only: list[str]) -> None:
    """The searches' final fronts against the exact four-objective front (issue 27): per
    product and search seed, whether the final populations hold each objective's exact optimum
    and their hypervolume ratio, for NSGA-III seeded with the exact optima and pairwise fronts
    and for the paper's proposed method (unseeded), from the same run."""
    from dataclasses import replace

    from bench_exact import GENERATED, generated

    from dspstudio.core.exact import reachable_states
    from dspstudio.core.exact_fronts import all_fronts, score_front
    from dspstudio.core.search import run_search

    products = {}
    if not only or "demo" in only:
        from dspstudio.pipeline.plan_input import load_plan_input

        with tempfile.TemporaryDirectory() as d:
            store = demo_store(d)
            products["demo"] = load_plan_input(store).inp
            store.close()
    for name in GENERATED:
        if not only or name in only:
            products[name] = generated(name)
    print(f"final fronts against the exact four-objective front: {generations} generations x "
          f"{iterations} iterations, population 100, search seeds 0-{n_seeds - 1} (plan's "
          "default: 500 x 10); target: the seeded search "
          "holds all four optima in every seed and a hypervolume ratio of at least 0.999")
    print("product | N | exact front points (s) | seeded + front local search: optima held, "
          "HV ratio min / mean, front points (mean), s a search | seeded, final population "
          "only: HV min / mean | proposed (the paper's, unseeded): optima held, HV min / mean, "
          "s a search")
    for name, inp in products.items():
        st = reachable_states(inp)
        t0 = time.perf_counter()
        fronts, _ = all_fronts(inp, st)
        t_exact = time.perf_counter() - t0
        exact = fronts["depa"].F
        optima = exact.min(0)
        cells = [name, str(inp.n), f"{len(exact)} ({t_exact:.1f})"]
        base = PlanSettings(generations=generations, iterations=iterations, population=100,
                            workers=1)
        paper = replace(base, exact_seed_states=0, front_evaluations=0)
        for settings in (base, paper):
            held, ratios, population, points, t_total = 0, [], [], [], 0.0
            for seed in range(n_seeds):
                t0 = time.perf_counter()
                r = run_search(inp, replace(settings, seed=seed))
                t_total += time.perf_counter() - t0
                F = r.front_F
                held += bool(len(F)) and bool(np.all(F.min(0) <= optima + 1e-9))
                ratios.append(score_front(exact, F)["hypervolume_ratio"])
                points.append(len(F))
                final = r.final_F.reshape(-1, 4)[r.final_available.reshape(-1)]
                population.append(score_front(exact, final)["hypervolume_ratio"])
            cells.append(f"{held}/{n_seeds}, {min(ratios):.4f} / {np.mean(ratios):.4f}, "
                         + (f"{np.mean(points):.0f}, " if settings is base else "")
                         + f"{t_total / n_seeds:.1f}")
            if settings is base:
                cells.append(f"{min(population):.4f} / {np.mean(population):.4f}")
        print(" | ".join(cells), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="50 generations x 2 iterations")
    ap.add_argument("--workers", type=int, default=1, help="processes for the iterations")
    ap.add_argument("--fronts", action="store_true",
                    help="only the final fronts against the exact four-objective front")
    ap.add_argument("--generations", type=int, default=200, help="with --fronts")
    ap.add_argument("--iterations", type=int, default=3, help="with --fronts")
    ap.add_argument("--seeds", type=int, default=10, help="with --fronts: search seeds")
    ap.add_argument("--only", default="", help="with --fronts: products, comma-separated")
    a = ap.parse_args()
    if a.fronts:
        bench_fronts(a.generations, a.iterations, a.seeds, [x for x in a.only.split(",") if x])
        return
    rng = np.random.default_rng(0)
    print(f"cores: {os.cpu_count()}")
    print("population evaluation throughput (same run):")
    bench_throughput(30, 20_000, 300, rng)
    bench_throughput(100, 5_000, 50, rng)
    bench_demo(50 if a.quick else 500, 2 if a.quick else 10, a.workers)
    bench_generated(100, 50 if a.quick else 500, 2 if a.quick else 10)


if __name__ == "__main__":
    main()
