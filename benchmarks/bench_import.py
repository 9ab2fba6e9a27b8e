"""Import time of the shared assemblies into a fresh store (issue target: under 2 s each).

Run: .venv/bin/python benchmarks/bench_import.py
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from dspstudio.pipeline.product import import_file

ROOT = Path(__file__).resolve().parents[1]
ASSEMBLIES = ROOT.parent / "shared" / "assemblies"
TARGET_S = 2.0
REPEATS = 5


def time_import(path: Path) -> tuple[float, int]:
    times, parts = [], 0
    for _ in range(REPEATS):
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            summary = import_file(path, projects_dir=folder)
            times.append(time.perf_counter() - start)
            parts = summary.parts
    return statistics.median(times), parts


def main() -> None:
    print(f"{'file':<18} {'parts':>5} {'median s':>9} {'target s':>9}  ok")
    for name in ("as1-oc-214.stp", "ToolPost.stp"):
        seconds, parts = time_import(ASSEMBLIES / name)
        ok = "yes" if seconds < TARGET_S else "NO"
        print(f"{name:<18} {parts:>5} {seconds:>9.3f} {TARGET_S:>9.1f}  {ok}")


if __name__ == "__main__":
    main()
