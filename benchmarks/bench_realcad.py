"""Real CAD as a new user meets it: import, analyze and plan every assembly of ../shared/assemblies
and its corpus with default labels; where nothing is available, apply suggestion 1 (up to three
times) and plan again.

    .venv/bin/python benchmarks/bench_realcad.py [--generations 100] [--only NAME,...]

Prints one row per assembly: parts, faces, import s, analyze s, labels agreeing with the
expected-labels file of tests/data/labels (%), report findings (defects/notes), available with
default labels, suggestions applied, available after them, the objectives of the best plan (d e p
a), and then every label disagreement left. Plans run without the robot simulation (every motion
feasible), as `plan` does before `simulate`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dspstudio.core.plan_settings import PlanSettings  # noqa: E402
from dspstudio.errors import DspError  # noqa: E402
from dspstudio.pipeline.analysis import analyze  # noqa: E402
from dspstudio.pipeline.planning import after_apply, plan  # noqa: E402
from dspstudio.pipeline.product import import_file  # noqa: E402
from dspstudio.pipeline.report import load_report  # noqa: E402
from dspstudio.pipeline.suggest import apply_suggestion, suggestions  # noqa: E402
from dspstudio.store import Store, name_from_file  # noqa: E402

SHARED = Path(os.environ.get("DSP_SHARED", ROOT.parent / "shared")) / "assemblies"
EXPECTED = ROOT / "tests" / "data" / "labels"


def files() -> list[Path]:
    return sorted(SHARED.glob("*.st*p")) + sorted((SHARED / "corpus").glob("*.st*p"))


def agreement(store: Store, stem: str) -> tuple[float, list[str]]:
    """Share of parts whose task and flags agree with the expected file, and the others."""
    path = EXPECTED / f"{stem}.json"
    if not path.exists():
        return float("nan"), [f"{stem}: no expected-labels file"]
    expected = json.loads(path.read_text(encoding="utf-8"))
    compared = expected["compared"]
    rows = {r["name"]: r for r in store.part_table()}
    wrong = []
    for name, want in expected["parts"].items():
        r = rows.get(name)
        have = " ".join([r["task"], *(f for f in compared[1:] if r[f])]) if r else "(missing)"
        if have != want:
            wrong.append(f"{stem}: {name!r} expected {want!r}, got {have!r}")
    return 1 - len(wrong) / max(len(expected["parts"]), 1), wrong


def run(path: Path, folder: Path, settings: PlanSettings) -> tuple[dict, list[str]]:
    name = name_from_file(path.stem)
    t0 = time.perf_counter()
    import_file(path, name=name, projects_dir=folder)
    import_s = time.perf_counter() - t0
    row = {"assembly": path.stem, "import s": import_s}
    with Store.open(name, folder) as store:
        faces = sum(len(p.faces) for p in store.load_assembly().parts)
        row.update(parts=len(store.part_table()), faces=faces)
        share, wrong = agreement(store, path.stem)
        row["labels %"] = 100 * share
        report = load_report(store)
        row["report"] = f"{len(report.defects)}/{len(report.findings) - len(report.defects)}"
        t0 = time.perf_counter()
        analyze(store)
        row["analyze s"] = time.perf_counter() - t0
        outcome = plan(store, settings)
        row["available"] = outcome.available
        applied = 0
        while not outcome.available and applied < 3:
            try:
                if not suggestions(store):
                    break
                view = apply_suggestion(store, 1)
                after_apply(store, view)
            except DspError as exc:
                wrong.append(f"{path.stem}: suggestion failed: {exc}")
                break
            applied += 1
            outcome = plan(store, settings)
        row["suggestions"] = applied
        row["available after"] = outcome.available
        obj = outcome.summary.get("objectives", {})
        row["d e p a"] = " ".join(f"{v:.3f}" for v in obj.values()) if outcome.available else "-"
        if not outcome.available:
            wrong += [f"{path.stem}: {line}" for line in outcome.explanation[:4]]
    return row, wrong


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--only", default="", help="comma-separated file stems")
    args = parser.parse_args()
    settings = PlanSettings(generations=args.generations, iterations=1, population=60, seed=0)
    chosen = [f for f in files() if not args.only or f.stem in args.only.split(",")]
    cols = ["assembly", "parts", "faces", "import s", "analyze s", "labels %", "report",
            "available", "suggestions", "available after", "d e p a"]
    print(" | ".join(cols))
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in chosen:
            row, wrong = run(path, Path(tmp), settings)
            notes += wrong
            cells = []
            for c in cols:
                v = row.get(c, "")
                cells.append(f"{v:.1f}" if isinstance(v, float) else str(v))
            print(" | ".join(cells), flush=True)
    print()
    for line in notes:
        print(line)


if __name__ == "__main__":
    main()
