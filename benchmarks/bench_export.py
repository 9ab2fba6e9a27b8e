"""Render time of the human-worker guide (target: under 0.3 s per step on the demo product).

Builds a real plan of the demo (relation matrices, a feasibility-aware CCGI sequence and its free
directions), renders every step's picture, and compares one picture with the matplotlib
Poly3DCollection way of drawing the same triangles, measured in the same run. Also times a few
pictures of AS1 (real CAD).

Then the MCAP a robot engineer watches (issue 29): the demo run through the whole chain
(`dspstudio demo`), its export timed with the viewer topics (robot model, /joint_states, /tf,
parts, MoveIt's path) against the same plan written with the trajectories only (the baseline,
same run), the messages per topic, and pictures of the file's scene at three moments of the plan
drawn from the MCAP alone into benchmarks/pictures/ for a person to look at.

Run: .venv/bin/python benchmarks/bench_export.py [--mcap-only]
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import numpy as np

from dspstudio.core.assembly import Assembly
from dspstudio.core.cad import load_cad
from dspstudio.core.ccg import ccgi
from dspstudio.core.demo import build_demo
from dspstudio.core.export.guide import GuideSettings, guide_html, guide_steps, step_pictures
from dspstudio.core.export.render import build_scene, png_bytes, render_step
from dspstudio.core.labels import labels_from_name
from dspstudio.core.plan import Plan
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.relations import part_geometry, relations
from dspstudio.core.robot.tools import HUMAN, assign_tool
from dspstudio.core.sequence import PlanInput, check_sequence

ROOT = Path(__file__).resolve().parents[1]
AS1 = ROOT.parent / "shared" / "assemblies" / "as1-oc-214.stp"
TARGET_S = 0.3
REPEATS = 3


def labelled(assembly: Assembly) -> Assembly:
    for k, p in enumerate(assembly.parts):
        p.id = k + 1
        p.labels = labels_from_name(p.name)
    return assembly


def demo_plan(assembly: Assembly) -> Plan:
    """A plan (as `show` gives it) of the demo from its real relation matrices."""
    active = assembly.active()
    rel = relations([part_geometry(p.vertices, p.faces) for p in active])
    tools = [assign_tool(p).tool for p in active]
    root = next(k for k, p in enumerate(active) if p.labels.base)
    inp = PlanInput(
        ids=np.array([p.id for p in active]),
        names=[p.name for p in active],
        if_=rel.IF,
        cs=rel.CS,
        ct=rel.CT,
        com=np.array([p.vertices.mean(axis=0) for p in active]),
        tasks=[p.labels.task for p in active],
        tools=tools,
        value=np.array([p.labels.value for p in active]),
        flexible=np.array([p.labels.flexible for p in active]),
        root=root,
    )
    seq = ccgi(inp, 1, np.random.default_rng(0), feasible=True)[0]
    order = PlanSettings().direction_order
    steps = []
    for st in check_sequence(inp, seq):
        free = [d for d in order if d in st.free]
        last = st.step == inp.n - 1
        steps.append(
            {
                "part": int(inp.ids[st.part]),
                "name": inp.names[st.part],
                "agent": "human" if tools[st.part] == HUMAN else "robot",
                "tool": tools[st.part],
                "direction": free[0] if free and not last else None,
            }
        )
    return Plan.from_json({"run": 0, "sequence": [s["part"] for s in steps], "steps": steps,
                           "available": True})


def matplotlib_picture(assembly: Assembly, settings: GuideSettings) -> float:
    """Seconds for one picture of the whole product drawn with mplot3d's Poly3DCollection."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    r = settings.render
    start = time.perf_counter()
    fig = plt.figure(figsize=(r.width / 100, r.height / 100), dpi=100 * r.supersample)
    ax = fig.add_subplot(projection="3d")
    tris = np.concatenate([p.vertices[p.faces] for p in assembly.parts])
    ax.add_collection3d(Poly3DCollection(tris, facecolors="0.7", shade=True))
    lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_axis_off()
    fig.canvas.draw()
    np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    return time.perf_counter() - start


def stamper(stamps: list[float]):
    """A Progress callback that records when each picture starts."""

    def progress(done: int, total: int, message: str = "") -> None:
        stamps.append(time.perf_counter())

    return progress


def mcap_figures() -> None:
    """Export of the demo's MCAP with and without the viewer topics; pictures from the file."""
    import subprocess
    import sys
    import tempfile
    from collections import Counter

    from mcap.reader import make_reader

    from dspstudio.core.export.mcap import write_mcap
    from dspstudio.core.export.replay import write_pictures
    from dspstudio.pipeline.export import load_plan, viewer_scene
    from dspstudio.pipeline.robot import stored_motions
    from dspstudio.store import Store

    exe = Path(sys.executable).with_name("dspstudio")
    with tempfile.TemporaryDirectory() as folder:
        env = {**os.environ, "DSP_PROJECTS": folder}
        t0 = time.perf_counter()
        subprocess.run([exe, "demo"], env=env, check=True, capture_output=True)
        chain_s = time.perf_counter() - t0
        with Store.open("demo", Path(folder)) as store:
            plan = load_plan(store)
            motions, workcell = stored_motions(store)
            plain, full = Path(folder) / "plain.mcap", Path(folder) / "full.mcap"
            t0 = time.perf_counter()
            write_mcap(plain, plan, motions, "demo", workcell)
            plain_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            scene = viewer_scene(store, workcell)
            write_mcap(full, plan, motions, "demo", workcell, scene)
            full_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        done = subprocess.run([exe, "verify", "--mcap", full], env=env, capture_output=True,
                              text=True)  # fmt: skip
        verify_s = time.perf_counter() - t0
        summary = make_reader(open(full, "rb")).get_summary()
        counts = Counter({summary.channels[c].topic: n
                          for c, n in summary.statistics.channel_message_counts.items()})
        span = (summary.statistics.message_end_time - summary.statistics.message_start_time) / 1e9
        pictures = write_pictures(full, ROOT / "benchmarks" / "pictures")
        sizes = plain.stat().st_size / 1e6, full.stat().st_size / 1e6
    print(f"demo MCAP (whole chain by `dspstudio demo` in {chain_s:.0f} s):")
    print(f"  trajectories only (baseline): {plain_s:.2f} s, {sizes[0]:.2f} MB")
    print(f"  with the viewer topics: {full_s:.2f} s ({full_s / plain_s:.1f}x the baseline), "
          f"{sizes[1]:.2f} MB, {counts.total()} messages over {span:.0f} s of plan")
    print("  " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    print(f"  verify (trajectories + /joint_states): {verify_s:.1f} s: {done.stdout.strip()}")
    for path in pictures:
        print(f"  picture: {path}")


def main() -> None:
    import sys

    if "--mcap-only" in sys.argv:
        mcap_figures()
        return
    settings = GuideSettings()
    assembly = labelled(build_demo())
    plan = demo_plan(assembly)
    steps = guide_steps(assembly, plan)
    best = None
    for _ in range(REPEATS):  # the best of a few runs: the 2 cores are shared
        stamps: list[float] = []
        start, cpu = time.perf_counter(), time.process_time()
        pictures = step_pictures(assembly, steps, settings, stamper(stamps))
        total, cpu = time.perf_counter() - start, time.process_time() - cpu
        if best is None or total < best[0]:
            best = (total, cpu, np.diff(stamps))
    total, cpu, per_step = best
    t0 = time.perf_counter()
    page = guide_html("demo", plan, steps, pictures, settings)
    html_s = time.perf_counter() - t0
    baseline = min(matplotlib_picture(assembly, settings) for _ in range(2))
    n_tri = sum(len(p.faces) for p in assembly.parts)
    print(
        f"demo: {len(steps)} steps, {n_tri} triangles, "
        f"{settings.render.width}x{settings.render.height} px (x{settings.render.supersample})"
    )
    print(
        f"  guide pictures: {total:.2f} s total, per step median {np.median(per_step):.3f} s, "
        f"max {per_step.max():.3f} s; CPU {cpu / len(steps):.3f} s per step (target < {TARGET_S} s)"
    )
    print(f"  HTML page: {html_s * 1000:.0f} ms, {len(page) / 1e6:.2f} MB")
    print(
        f"  matplotlib Poly3DCollection, one picture of the same product: {baseline:.3f} s "
        f"({baseline / np.median(per_step):.1f}x our per-step time; painter's order, no "
        "z-buffer, one colour, no outlines, no view search, no PNG encoding)"
    )

    as1 = labelled(load_cad(AS1))
    scene = build_scene(as1.parts, settings.render)
    ids = [p.id for p in as1.parts]
    times = []
    for target in ids[:6]:
        t0 = time.perf_counter()
        png_bytes(render_step(scene, ids, target, "+z", settings.render))
        times.append(time.perf_counter() - t0)
    n_tri = sum(len(p.faces) for p in as1.parts)
    print(f"AS1: {n_tri} triangles, per picture median {statistics.median(times):.3f} s")
    mcap_figures()
    print(f"(load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
