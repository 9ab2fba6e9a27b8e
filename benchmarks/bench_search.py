"""Sequence search speed: the demo product's full search, and population evaluation throughput.

Prints (1) 500 generations x 10 iterations x population 100 of NSGA-III on the demo product
(imported and analysed here) beside the reference system's 1,050 s; (2) sequences evaluated per
second at N = 30 and N = 100, vectorised against a plain per-sequence Python loop, same run.

    .venv/bin/python benchmarks/bench_search.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from dspstudio.core.ccg import initialise
from dspstudio.core.experiments import synthetic_input
from dspstudio.core.sequence import PlanSettings, evaluate, evaluate_one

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
    from dspstudio.core.search import polish_extremes, run_pymoo_iteration, run_search
    from dspstudio.pipeline.planning import load_plan_input, locked_parts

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
    for i, x in enumerate(seeds[:n_before]):
        t0 = time.perf_counter()
        raw = run_pymoo_iteration(inp, settings, int(x))
        t1 = time.perf_counter()
        same &= np.array_equal(polish_extremes(inp, settings, raw).X, res.final_X[i])
        before += t1 - t0
        polish += time.perf_counter() - t1
    before *= iterations / n_before
    polish *= iterations / n_before
    print(f"  before (pymoo loop, {n_before} of {iterations} iterations, scaled) {before:8.1f} s"
          f"   = {before / dt:.1f}x the time; same final populations: {same}")
    print(f"  of the search, the final local search of each objective's best {polish:8.2f} s")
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="50 generations x 2 iterations")
    ap.add_argument("--workers", type=int, default=1, help="processes for the iterations")
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"cores: {os.cpu_count()}")
    print("population evaluation throughput (same run):")
    bench_throughput(30, 20_000, 300, rng)
    bench_throughput(100, 5_000, 50, rng)
    bench_demo(50 if a.quick else 500, 2 if a.quick else 10, a.workers)
    bench_generated(100, 50 if a.quick else 500, 2 if a.quick else 10)


if __name__ == "__main__":
    main()
