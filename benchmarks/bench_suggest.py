"""`suggest` on the shared products that need a suggestion (ToolPost, runout_unklicky,
sb_sw_x_carriage_cw2) with default labels: its time (target, issue 24: under 10 s on each, on
2 cores), and the cost of its inner step, the parts removable from one state, as the search
computes it now (one BLAS product over all directions) against the einsum it used before
(measured in the same run, on the same input). Then generated products of 100 and 200 parts
that need two and three edits (core.experiments.interlocked_input: belts hooked around their
pulleys beside screwed covers), and the 100-part one under a time limit too short to finish.

Run: .venv/bin/python benchmarks/bench_suggest.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from dspstudio.core.ccg import removable
from dspstudio.core.experiments import interlocked_input
from dspstudio.core.suggest import SuggestSettings, suggest
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.pipeline.product import import_file
from dspstudio.pipeline.suggest import suggestions
from dspstudio.store import Store

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "assemblies"
FILES = [SHARED / "ToolPost.stp", SHARED / "corpus" / "runout_unklicky.step",
         SHARED / "corpus" / "sb_sw_x_carriage_cw2.stp"]  # fmt: skip


def per_call(fn, repeats: int = 2000) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    print("product | parts | suggestions | suggest s | removable now µs | einsum µs | ratio")
    with tempfile.TemporaryDirectory() as folder:
        for path in FILES:
            name = import_file(path, projects_dir=folder).name
            with Store.open(name, folder) as store:
                analyze(store, workers=1)
                inp = load_plan_input(store).inp
                alive = np.ones((1, inp.n), dtype=bool)
                af = alive.astype(np.float32)
                now = per_call(lambda inp=inp, alive=alive: removable(
                    inp, alive, stable=False, motion=False))
                before = per_call(lambda inp=inp, af=af: np.einsum(
                    "si,vji->svj", af, inp._block_noself, optimize=True) == 0)
                start = time.perf_counter()
                found = suggestions(store)
                seconds = time.perf_counter() - start
            print(f"{name} | {inp.n} | {len(found)} | {seconds:.1f} | {now * 1e6:.0f} | "
                  f"{before * 1e6:.0f} | {before / now:.1f}x", flush=True)
    print("\ngenerated | parts | edits needed | suggestions | edits of the first | sets tried "
          "| suggest s | stopped early")
    runs = [(100, 2, SuggestSettings()), (200, 3, SuggestSettings()),
            (100, 2, SuggestSettings(time_limit=0.05))]
    for n, pairs, settings in runs:
        inp, volume = interlocked_input(n, pairs, np.random.default_rng(0))
        start = time.perf_counter()
        found = suggest(inp, volume, settings)
        seconds = time.perf_counter() - start
        first = "; ".join(f"{a.kind} {inp.names[a.part]}" for a in found[0].actions) if found \
            else "-"
        limit = f" (time limit {settings.time_limit:g} s)" if settings.time_limit < 60 else ""
        print(f"interlocked-{n}{limit} | {n} | {pairs} | {len(found)} | {first} | "
              f"{found.tried} | {seconds:.2f} | {found.stopped_early}", flush=True)


if __name__ == "__main__":
    main()
