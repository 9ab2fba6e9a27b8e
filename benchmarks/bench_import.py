"""Import time of the shared assemblies (issue target: under 2 s each for AS1 and ToolPost).

For each file: the STEP read as it was (OpenCASCADE in this process, through trimesh.load), the
read as it is (OpenCASCADE in a child process, the text checked against the parts read), and the
whole import into a fresh store. Medians of REPEATS runs (CORPUS_REPEATS for the corpus files).

Run: .venv/bin/python benchmarks/bench_import.py [--no-corpus]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import trimesh

from dspstudio.core.cad import _parts_from_scene, read_cad
from dspstudio.pipeline.product import import_file

ROOT = Path(__file__).resolve().parents[1]
ASSEMBLIES = ROOT.parent / "shared" / "assemblies"
TARGET_S = 2.0
REPEATS = 5
CORPUS_REPEATS = 3


def read_in_process(path: Path) -> int:
    """The read before STEP moved to a child process: trimesh.load here. Returns the parts."""
    scene = trimesh.load(str(path), force="scene")
    return len(_parts_from_scene(scene, scale=1.0, name_from="geometry"))


def read_in_child(path: Path) -> int:
    return len(read_cad(path)[0].parts)


def import_whole(path: Path) -> int:
    with tempfile.TemporaryDirectory() as folder:
        return import_file(path, projects_dir=folder).parts


def median_time(function, path: Path, repeats: int) -> tuple[float, int]:
    times, parts = [], 0
    for _ in range(repeats):
        start = time.perf_counter()
        parts = function(path)
        times.append(time.perf_counter() - start)
    return statistics.median(times), parts


def main() -> None:
    files = [ASSEMBLIES / "as1-oc-214.stp", ASSEMBLIES / "ToolPost.stp"]
    if "--no-corpus" not in sys.argv:
        files += sorted((ASSEMBLIES / "corpus").glob("*.st*p"))
    read_in_process(files[0])  # load OpenCASCADE's libraries once, before any timing
    print(f"{'file':<28} {'parts':>5} {'read before s':>13} {'read after s':>12} "
          f"{'import s':>9}  target {TARGET_S:.0f} s")
    for path in files:
        repeats = REPEATS if path.parent == ASSEMBLIES else CORPUS_REPEATS
        before, parts_before = median_time(read_in_process, path, repeats)
        after, parts = median_time(read_in_child, path, repeats)
        whole, _ = median_time(import_whole, path, repeats)
        same = "" if parts == parts_before else f"  (before: {parts_before} parts)"
        ok = "yes" if whole < TARGET_S else "no"
        print(f"{path.name:<28} {parts:>5} {before:>13.3f} {after:>12.3f} {whole:>9.3f}  "
              f"{ok}{same}", flush=True)


if __name__ == "__main__":
    main()
