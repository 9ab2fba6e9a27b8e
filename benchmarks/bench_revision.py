"""Design revisions and selective plans (issue 15): incremental re-analysis after a one-part
change against the full analysis in the same run, and one-target selective plans.

    .venv/bin/python benchmarks/bench_revision.py [--only demo,pushdevice]

For the demo and the largest corpus assembly (pushdevice: 67 parts, 155k triangles): import,
`analyze` (full), then the product re-imported with its smallest part moved 0.5 mm (`import
--force` of a revised file) and analysed again, reusing every pair the moved part is not in;
then `analyze --full` of the same revision, each `--repeat` times (the incremental one from the
revision as imported each time). Prints the median of each, their ratio, every incremental
time, the pairs reused, and whether the incremental matrices equal the full ones. Then, for
AS1 and the demo, the selective plan of each value part with its time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dspstudio.core.demo import build_demo  # noqa: E402
from dspstudio.pipeline.analysis import analyze  # noqa: E402
from dspstudio.pipeline.product import import_assembly, import_file  # noqa: E402
from dspstudio.pipeline.readers import load_relations  # noqa: E402
from dspstudio.pipeline.selective import plan_selective  # noqa: E402
from dspstudio.store import Store, name_from_file  # noqa: E402

SHARED = Path(os.environ.get("DSP_SHARED", ROOT.parent / "shared")) / "assemblies"


LARGEST = "pushdevice.step"  # the corpus's largest: 67 parts, 155k triangles (bench_realcad)


def largest_corpus_file() -> Path:
    return SHARED / "corpus" / LARGEST


def moved(store: Store, distance: float = 5e-4):
    """The product's assembly with its smallest non-ignored part moved `distance` along x."""
    assembly = store.load_assembly()
    part = min(assembly.active(), key=lambda p: float(np.prod(np.ptp(p.vertices, axis=0))))
    part.vertices = part.vertices + np.array([distance, 0.0, 0.0])
    for p in assembly.parts:
        p.id = None
    return assembly, part.name


def matrices(store: Store) -> dict:
    r = load_relations(store)
    return {k: np.asarray(v) for k, v in r.arrays.items() if k in ("if", "cf", "cs", "ct")}


def revision_row(name: str, folder: Path, repeat: int = 3) -> str:
    with Store.open(name, folder) as store:
        t0 = time.perf_counter()
        analyze(store, full=True)
        first = time.perf_counter() - t0
        assembly, part = moved(store)
    import_assembly(assembly, projects_dir=folder, force=True)
    # the revision as imported, kept aside: each incremental run starts from it again
    path = Store.path_for(name, folder)
    files = [path.with_name(path.name + x) for x in ("", "-wal", "-shm")]
    aside = {f: f.read_bytes() for f in files if f.exists()}
    incremental, full = [], []
    for _ in range(repeat):
        for f in files:
            f.unlink(missing_ok=True)
            if f in aside:
                f.write_bytes(aside[f])
        with Store.open(name, folder) as store:
            t0 = time.perf_counter()
            summary = analyze(store)
            incremental.append(time.perf_counter() - t0)
            inc = matrices(store)
    with Store.open(name, folder) as store:
        for _ in range(repeat):
            t0 = time.perf_counter()
            analyze(store, full=True)
            full.append(time.perf_counter() - t0)
        same = all(np.array_equal(inc[k], v) for k, v in matrices(store).items())
    reuse = summary.reuse or {}
    inc_s, full_s = statistics.median(incremental), statistics.median(full)
    runs = " ".join(f"{t:.2f}" for t in incremental)
    return (f"{name} | {summary.parts} | {part} | {first:.2f} | {full_s:.2f} | "
            f"{inc_s:.2f} ({runs}) | {full_s / max(inc_s, 1e-9):.1f}x | "
            f"{reuse.get('pairs_reused', 0)}/{reuse.get('pairs', 0)} | {'yes' if same else 'NO'}")


def selective_rows(name: str, folder: Path) -> list[str]:
    out = []
    with Store.open(name, folder) as store:
        analyze(store)
        rows = [r for r in store.part_table() if not r["ignore"] and not r["permanent"]]
        targets = [r for r in rows if r["value"]] or rows[:1]
        for r in targets:
            t0 = time.perf_counter()
            outcome = plan_selective(store, [str(r["id"])])
            seconds = time.perf_counter() - t0
            steps = len(outcome.summary.get("sequence", []))
            out.append(f"{name} | {r['name']} | {steps} | {seconds:.2f} | "
                       f"{'yes' if outcome.available else 'no'}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated products of the revision table")
    ap.add_argument("--repeat", type=int, default=3,
                    help="incremental and full runs, each; their medians are compared")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        demo = build_demo()
        import_assembly(demo, projects_dir=folder)
        big = largest_corpus_file()
        big_name = name_from_file(big.stem)
        import_file(big, name=big_name, projects_dir=folder)
        import_file(SHARED / "as1-oc-214.stp", name="as1", projects_dir=folder)
        chosen = [n for n in (demo.name, big_name)
                  if not args.only or n in args.only.split(",")]
        print("product | parts | moved part | first analyze s | full s | incremental s | "
              "full / incremental | pairs reused | same matrices   (medians of --repeat runs)")
        for name in chosen:
            print(revision_row(name, folder, args.repeat), flush=True)
        print()
        print("product | target | steps | selective plan s | available")
        for name in ("as1", demo.name):
            for line in selective_rows(name, folder):
                print(line, flush=True)


if __name__ == "__main__":
    main()
