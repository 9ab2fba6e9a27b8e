"""Robot stage speed: batched IK vs single-target solves, `simulate` on AS1 and the demo, RRT time.

Targets: batched IK >= 2,000 solved targets/s with >= 95 % success on reachable targets (FK of
random joint vectors), on this 2-core CPU; `simulate` on AS1 under 2 min and on the demo product
under 5 min; the median RRT-Connect planning time per query is printed.

Run: .venv/bin/python benchmarks/bench_robot.py [--skip-simulate]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dspstudio.core.demo import build_demo
from dspstudio.core.robot.ik import BatchIK
from dspstudio.core.robot.settings import RobotSettings
from dspstudio.core.robot.workcell import load_workcell
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.product import import_assembly, import_file
from dspstudio.pipeline.robot import simulate
from dspstudio.store import Store

ROOT = Path(__file__).resolve().parents[1]
AS1 = ROOT.parent / "shared" / "assemblies" / "as1-oc-214.stp"
BATCH = 2000
SINGLE = 100


def bench_ik() -> None:
    import torch

    wc = load_workcell()
    s = RobotSettings()
    ik = BatchIK(wc.arm, s)
    rng = np.random.default_rng(0)
    q = rng.uniform(wc.arm.lower, wc.arm.upper, (BATCH, wc.arm.dof))
    targets = wc.arm.flange(q)  # reachable by construction
    seeds = ik.seeds(rng, s.ik_seeds, wc.home)
    for threads in (1, 2):
        torch.set_num_threads(threads)
        ik.solve(targets[:50], seeds)  # warm up
        t0 = time.perf_counter()
        sol, ok = ik.solve(targets, seeds, wc.home)
        batch_s = time.perf_counter() - t0
        err = np.linalg.norm(wc.arm.flange(sol[ok])[:, :3, 3] - targets[ok, :3, 3], axis=1)
        t0 = time.perf_counter()
        single_ok = 0
        for k in range(SINGLE):
            single_ok += int(ik.solve(targets[k : k + 1], seeds, wc.home)[1][0])
        single_s = time.perf_counter() - t0
        rate, single_rate = BATCH / batch_s, SINGLE / single_s
        print(
            f"IK ({threads} torch thread(s), {s.ik_seeds} seeds x {s.ik_iterations} iterations): "
            f"batched {BATCH} targets in {batch_s:.2f} s = {rate:,.0f} targets/s, success "
            f"{ok.mean() * 100:.1f} % (max position error {err.max() * 1000:.2f} mm); "
            f"single-target loop {single_rate:,.0f} targets/s ({single_ok}/{SINGLE} solved); "
            f"batched / loop = {rate / single_rate:.0f}x"
        )
    torch.set_num_threads(1)


def bench_simulate(name: str, make, workers: int = 2) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        make(tmp)
        with Store.open(name, tmp) as store:
            analyze(store, workers=workers)
            t0 = time.perf_counter()
            summary = simulate(store, workers=workers, allow_unreachable=True)
            wall = time.perf_counter() - t0
            m = store.load_result("motion")
        times = m.meta["plan_times"]
        print(
            f"simulate {name}: {wall:.1f} s on {workers} workers, {summary.parts} parts, "
            f"{summary.motions} motions, no motion for {summary.unreachable or 'none'}; "
            f"RRT-Connect per query: median {np.median(times) * 1000:.0f} ms, "
            f"90th percentile {np.percentile(times, 90) * 1000:.0f} ms over {len(times)} queries"
        )


def main() -> None:
    bench_ik()
    if "--skip-simulate" in sys.argv:
        return
    bench_simulate("as1-oc-214", lambda tmp: import_file(AS1, projects_dir=tmp))
    bench_simulate("demo", lambda tmp: import_assembly(build_demo(), projects_dir=tmp))


if __name__ == "__main__":
    main()
