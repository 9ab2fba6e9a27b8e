"""Exact optima and exact Pareto fronts over the reachable removal states (issues 16 and 27).

For the demo, AS1, every shared corpus assembly with an available plan (suggestion 1 applied up
to three times where none is), and generated 30-40 part products (chain-like, with a robot cell
under which who takes a part out depends on the order): the reachable state count and its
breadth-first time, the four exact optima and their DP time, the subset DP's time where it
applies (N <= 20, same optima checked), the size of each pair's exact front and of the
four-objective front, and the time of all seven fronts (target: under 60 s a product).

    .venv/bin/python benchmarks/bench_exact.py [--projects DIR] [--only A,B]

With --projects, stores of that folder are used as they are (import and analyse them first,
e.g. `dspstudio import FILE --projects DIR; dspstudio analyze -p NAME --projects DIR`).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dspstudio.core.exact import ExactLimit, optimum_over, reachable_states  # noqa: E402
from dspstudio.core.exact_fronts import all_fronts  # noqa: E402
from dspstudio.core.exact_subsets import subset_optimum  # noqa: E402
from dspstudio.core.experiments import chain_input, with_robot_cell  # noqa: E402
from dspstudio.core.sequence import PlanInput  # noqa: E402

GENERATED = {f"chain-{n}-cell-{seed}": (n, seed) for n, seed in
             [(30, 0), (30, 1), (33, 0), (33, 1), (36, 1), (36, 2), (40, 2)]}


def generated(name: str) -> PlanInput:
    n, seed = GENERATED[name]
    rng = np.random.default_rng(seed)
    return with_robot_cell(chain_input(n, rng), rng)


SHARED = Path(os.environ.get("DSP_SHARED", ROOT.parent / "shared")) / "assemblies"


def store_input(name: str, folder: Path, source: Path | None) -> tuple[PlanInput, bool]:
    """The product's PlanInput, imported and analysed first when `source` is given, and
    whether it has an available plan."""
    from dspstudio.core.suggest import witness
    from dspstudio.pipeline.analysis import analyze
    from dspstudio.pipeline.plan_input import load_plan_input
    from dspstudio.pipeline.planning import after_apply
    from dspstudio.pipeline.product import import_assembly, import_file
    from dspstudio.pipeline.suggest import apply_suggestion, suggestions
    from dspstudio.store import Store

    if source is not None:
        if name == "demo":
            from dspstudio.core.demo import build_demo

            import_assembly(build_demo(), projects_dir=folder, force=True)
        else:
            import_file(source, name=name, projects_dir=folder)
        with Store.open(name, folder) as store:
            analyze(store, workers=1)
    with Store.open(name, folder) as store:
        for _ in range(3):
            inp = load_plan_input(store).inp
            if witness(inp, np.random.default_rng(0), 32)[0] is not None:
                return inp, True
            if source is None or not suggestions(store):
                return inp, False
            after_apply(store, apply_suggestion(store, 1))
        inp = load_plan_input(store).inp
        return inp, witness(inp, np.random.default_rng(0), 32)[0] is not None


def bench(name: str, inp: PlanInput) -> list[str]:
    out = [name, str(inp.n)]
    t0 = time.perf_counter()
    try:
        st = reachable_states(inp)
    except ExactLimit as exc:
        return out + [f"refused: {exc}"]
    out += [f"{st.count:,}", f"{st.seconds:.2f}"]
    if not st.complete:
        return out + ["no available sequence (no reachable state leaves the root alone)"]
    t1 = time.perf_counter()
    res = {c: optimum_over(inp, st, c) for c in "depa"}
    dp = time.perf_counter() - t1
    out += [" ".join(f"{res[c].value:.4f}" for c in "depa"), f"{dp:.2f}"]
    if inp.n <= 20 and inp.motion is None:
        t1 = time.perf_counter()
        ref = {c: subset_optimum(inp, c) for c in "depa"}
        same = all(ref[c].value == res[c].value for c in "depa")
        out.append(f"{time.perf_counter() - t1:.1f} ({'same' if same else 'DIFFERENT'})")
    else:
        out.append("-")
    t1 = time.perf_counter()
    fronts, skipped = all_fronts(inp, st)
    seconds = time.perf_counter() - t1
    sizes = " ".join(f"{k} {len(f.F)}" for k, f in fronts.items() if len(k) == 2)
    four = fronts.get("depa")
    out += [sizes + "".join(f" {k} skipped" for k in skipped),
            f"{len(four.F)} ({four.labels:,} labels)" if four else "skipped",
            f"{seconds:.1f}", f"{time.perf_counter() - t0:.1f}"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--projects", type=Path, default=None)
    parser.add_argument("--only", default="")
    args = parser.parse_args()
    sources = {"demo": None, "as1-oc-214": SHARED / "as1-oc-214.stp"}
    sources.update({p.stem: p for p in sorted((SHARED / "corpus").glob("*.st*p"))})
    cols = ["product", "N", "states", "BFS s", "exact d e p a", "DP s", "subset DP s",
            "pair fronts (points)", "4-objective front points", "all fronts s", "total s"]
    print(" | ".join(cols), flush=True)
    chosen = [n for n in [*sources, *GENERATED] if not args.only or n in args.only.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.projects or Path(tmp)
        for name in chosen:
            if name in GENERATED:
                inp = generated(name)
            else:
                src = None if args.projects else (sources[name] or Path("demo"))
                try:
                    inp, _ = store_input(name, folder, src)
                except Exception as exc:  # a product that does not import or analyse
                    print(f"{name} | failed: {exc}", flush=True)
                    continue
            print(" | ".join(bench(name, inp)), flush=True)


if __name__ == "__main__":
    main()
