"""`suggest` on the shared products that need a suggestion (ToolPost, runout_unklicky,
sb_sw_x_carriage_cw2) with default labels: its time (target, issue 24: under 10 s on each, on
2 cores), and the cost of its inner step, the parts removable from one state, as the search
computes it now (one BLAS product over all directions) against the einsum it used before
(measured in the same run, on the same input).

Run: .venv/bin/python benchmarks/bench_suggest.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from dspstudio.core.ccg import removable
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
                  f"{before * 1e6:.0f} | {before / now:.1f}x")


if __name__ == "__main__":
    main()
