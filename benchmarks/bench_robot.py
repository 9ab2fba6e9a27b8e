"""Robot stage speed: batched IK vs stock PseudoInverseIK, `simulate` on AS1 and the demo, RRT time.

Targets: batched IK >= 2,000 targets/s on one torch thread with >= 97 % success on reachable
targets (FK of random joint vectors), success meaning position error <= 0.5 mm and orientation
error <= 0.5 deg, printed beside stock pytorch-kinematics PseudoInverseIK on the same targets;
`simulate` on AS1 under 2 min and on the demo product under 5 min; the median RRT-Connect
planning time per query is printed, then a short plan on the simulated product and its robot
time (trajectories and tool changes at the rack, `show --json`'s `robot_seconds`); with
`--collision-share`, `simulate` once more on one process under cProfile and the share of its
time spent in collision checks (python-fcl calls and the collision world's own code).

The shared real products (issue 23): AS1, ToolPost, the demo and the seven corpus files with
default labels (and suggestion 1 where no plan exists without simulation), each through the
whole chain as a new user runs it: analyze, simulate, plan, export --mcap, verify. Printed per
product: the simulate time, the share of the parts that are not manual that got a robot motion
(target >= 80 %) and the same share per tool, the plan's robot and human steps, and whether the
exported MCAP verifies (targets: a 40-part product simulated under 60 s, pushdevice's 67 parts
under 120 s, on 2 cores).

Run: .venv/bin/python benchmarks/bench_robot.py [--skip-simulate] [--collision-share]
     [--corpus-only] [--only turtleneck,klicky_probe_v1]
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
POS_MM, ROT_DEG = 0.5, 0.5


def errors(arm, q: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation (deg) error of the flange at q against targets."""
    F = arm.flange(q)
    pos = np.linalg.norm(F[:, :3, 3] - targets[:, :3, 3], axis=1)
    M = np.einsum("nij,nkj->nik", targets[:, :3, :3], F[:, :3, :3])
    cos = np.clip((np.trace(M, axis1=1, axis2=2) - 1) / 2, -1, 1)
    return pos, np.degrees(np.arccos(cos))


def stock_ik(wc, s: RobotSettings, targets: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """pytorch-kinematics PseudoInverseIK as shipped, same targets, seeds, tolerances, damping
    and iterations; the converged seed nearest home per target (as BatchIK picks)."""
    import pytorch_kinematics as pk
    import torch

    chain = wc.arm.chain()
    ik = pk.PseudoInverseIK(
        chain, max_iterations=s.ik_iterations, num_retries=len(seeds),
        retry_configs=torch.tensor(seeds), joint_limits=torch.tensor(
            np.stack([wc.arm.lower, wc.arm.upper], axis=1)),
        pos_tolerance=s.ik_pos_tol, rot_tolerance=s.ik_rot_tol,
        early_stopping_any_converged=True, lm_damping=s.ik_damping,
        enforce_joint_limits=False, clamp_to_limits=True,
    )
    with torch.no_grad():
        sol = ik.solve(pk.Transform3d(matrix=torch.tensor(targets)))
    q = sol.solutions.numpy()
    good = sol.converged.numpy()
    cost = np.where(good, np.linalg.norm(q - wc.home, axis=2), np.inf)
    return q[np.arange(len(q)), np.argmin(cost, axis=1)]


def bench_ik() -> None:
    """Success = position error <= 0.5 mm and orientation error <= 0.5 deg, checked here by the
    arm's own forward kinematics, for BatchIK and for stock PseudoInverseIK on the same targets."""
    import torch

    wc = load_workcell()
    s = RobotSettings()
    ik = BatchIK(wc.arm, s)
    rng = np.random.default_rng(0)
    q = rng.uniform(wc.arm.lower, wc.arm.upper, (BATCH, wc.arm.dof))
    targets = wc.arm.flange(q)  # reachable by construction
    seeds = ik.seeds(rng, s.ik_seeds, wc.home)
    print(f"IK, {BATCH} reachable targets (FK of random joint vectors), {s.ik_seeds} seeds "
          f"(home first), <= {s.ik_iterations} iterations; success = position error <= "
          f"{POS_MM} mm and orientation error <= {ROT_DEG} deg")
    print(f"{'solver':<34} {'threads':>7} {'targets/s':>10} {'success %':>9} "
          f"{'max pos mm':>10} {'max rot deg':>11}")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        rows = []
        ik.solve(targets[:50], seeds)  # warm up
        t0 = time.perf_counter()
        sol, _ = ik.solve(targets, seeds, wc.home)
        rows.append(("BatchIK (DLS, warm starts)", time.perf_counter() - t0, sol))
        stock_ik(wc, s, targets[:50], seeds)
        t0 = time.perf_counter()
        sol = stock_ik(wc, s, targets, seeds)
        rows.append(("stock pk PseudoInverseIK", time.perf_counter() - t0, sol))
        for name, dt, sol in rows:
            pos, rot = errors(wc.arm, sol, targets)
            ok = (pos <= POS_MM / 1000) & (rot <= ROT_DEG)
            print(f"{name:<34} {threads:>7} {BATCH / dt:>10,.0f} {ok.mean() * 100:>9.1f} "
                  f"{pos[ok].max() * 1000:>10.3f} {rot[ok].max():>11.3f}", flush=True)
    torch.set_num_threads(1)


def collision_share(store: Store) -> float:
    """Share of a one-process `simulate` spent in collision checks (cProfile's own time of
    python-fcl's calls and of core/robot/collision.py's functions)."""
    import cProfile
    import pstats

    profile = cProfile.Profile()
    profile.enable()
    simulate(store, workers=1)
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(v[2] for v in stats.values())
    checks = sum(v[2] for (path, _, fn), v in stats.items()
                 if path.endswith("robot/collision.py") or "fcl" in path or "fcl" in fn)
    return checks / max(total, 1e-9)


def bench_simulate(name: str, make, workers: int = 2, share: bool = False) -> None:
    from dspstudio.core.plan_settings import PlanSettings
    from dspstudio.pipeline.planning import plan, show

    with tempfile.TemporaryDirectory() as tmp:
        make(tmp)
        with Store.open(name, tmp) as store:
            analyze(store, workers=workers)
            t0 = time.perf_counter()
            summary = simulate(store, workers=workers)
            wall = time.perf_counter() - t0
            m = store.load_result("motion")
            outcome = plan(store, PlanSettings(generations=60, iterations=1, seed=0))
            shown = show(store, outcome.run_id).to_json()
            fraction = collision_share(store) if share else None
        times = m.meta["plan_times"]
        print(
            f"simulate {name}: {wall:.1f} s on {workers} workers, {summary.parts} parts, "
            f"{summary.motions} motions, no motion for {summary.unreachable or 'none'}; "
            f"RRT-Connect per query: median {np.median(times) * 1000:.0f} ms, "
            f"90th percentile {np.percentile(times, 90) * 1000:.0f} ms over {len(times)} queries"
        )
        robot, changes = shown.get("robot_seconds"), shown.get("tool_change_seconds")
        steps = sum(1 for st in shown["steps"] if st.get("tool_change"))
        print(f"  plan {'available' if outcome.available else 'NOT available'}: robot time "
              f"{robot if robot is None else f'{robot:.1f} s'} of which {steps} tool changes "
              f"{changes if changes is None else f'{changes:.1f} s'}")
        if fraction is not None:
            print(f"  collision checks: {100 * fraction:.0f} % of a one-process simulate")


SHARED = ROOT.parent / "shared" / "assemblies"


def real_products() -> list[tuple[str, object]]:
    """(name, make(tmp)) of AS1, ToolPost, the demo and every corpus file."""
    files = [AS1, SHARED / "ToolPost.stp", *sorted((SHARED / "corpus").glob("*.st*p"))]
    out = [(f.stem, lambda tmp, f=f: import_file(f, name=f.stem, projects_dir=tmp))
           for f in files]  # fmt: skip
    out.insert(2, ("demo", lambda tmp: import_assembly(build_demo(), projects_dir=tmp)))
    return out


def bench_chain(name: str, make, workers: int = 2) -> dict:
    """The whole chain on one product with default labels; the figures of issue 23."""
    from dspstudio.core.plan_settings import PlanSettings
    from dspstudio.errors import DspError
    from dspstudio.pipeline.export import export_plan
    from dspstudio.pipeline.planning import after_apply, plan, show
    from dspstudio.pipeline.suggest import apply_suggestion, suggestions
    from dspstudio.pipeline.verify import verify_file

    row = {"product": name}
    settings = PlanSettings(generations=100, iterations=2, population=60, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        make(tmp)
        with Store.open(name, tmp) as store:
            analyze(store, workers=workers)
            row["parts"] = len(store.load_assembly().active())
            applied = 0  # what a new user does first: suggestion 1, up to three times
            while applied < 3 and not plan(store, settings).available and suggestions(store):
                after_apply(store, apply_suggestion(store, 1))
                applied += 1
                analyze(store, workers=workers)
            row["suggestion"] = applied or "-"
            t0 = time.perf_counter()
            summary = simulate(store, workers=workers)
            row["simulate s"] = time.perf_counter() - t0
            by_tool = summary.by_tool()
            got = sum(a for a, _ in by_tool.values())
            total = sum(b for _, b in by_tool.values())
            row["robot share"] = got / total if total else 1.0
            row["by tool"] = " ".join(f"{t} {a}/{b}" for t, (a, b) in by_tool.items())
            outcome = plan(store, settings)
            shown = show(store, outcome.run_id)
            row["available"] = outcome.available
            row["robot steps"] = shown.extra.get("robot_steps")
            row["human steps"] = shown.extra.get("human_steps")
            path = Path(tmp) / f"{name}.mcap"
            try:
                export_plan(store, outcome.run_id, mcap_path=path)
            except DspError as exc:
                row["verify"] = f"export refused: {exc}"
        if path.exists():
            row["verify"] = verify_file(path, Path(tmp), name).lines()[0]
    return row


def main() -> None:
    if "--corpus-only" not in sys.argv:
        bench_ik()
    only = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("--only=")), "")
    if "--skip-simulate" in sys.argv:
        return
    cols = ["product", "parts", "suggestion", "simulate s", "robot share", "by tool",
            "available", "robot steps", "human steps", "verify"]
    print(" | ".join(cols), flush=True)
    rows = []
    for n, make in real_products():
        if only and n not in only.split(","):
            continue
        r = bench_chain(n, make)
        rows.append(r)
        print(" | ".join(f"{r[c]:.2f}" if isinstance(r.get(c), float) else str(r.get(c, "-"))
                         for c in cols), flush=True)  # fmt: skip
    shares = [r["robot share"] for r in rows]
    if shares:
        print(f"robot share: least {min(shares):.0%}, mean {np.mean(shares):.0%} over "
              f"{len(rows)} products (target: >= 80 % on each)")
    if "--corpus-only" in sys.argv:
        return
    share = "--collision-share" in sys.argv
    bench_simulate("as1-oc-214", lambda tmp: import_file(AS1, projects_dir=tmp), share=share)
    bench_simulate("demo", lambda tmp: import_assembly(build_demo(), projects_dir=tmp),
                   share=share)


if __name__ == "__main__":
    main()
