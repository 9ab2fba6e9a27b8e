"""Render time of the human-worker guide (target: under 0.3 s per step on the demo product).

Builds a real plan of the demo (relation matrices, a feasibility-aware CCGI sequence and its free
directions), renders every step's picture, and compares one picture with the matplotlib
Poly3DCollection way of drawing the same triangles, measured in the same run. Also times a few
pictures of AS1 (real CAD).

Run: .venv/bin/python benchmarks/bench_export.py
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
from dspstudio.core.relations import part_geometry, relations
from dspstudio.core.robot.tools import HUMAN, assign_tool
from dspstudio.core.sequence import PlanInput, PlanSettings, check_sequence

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


def main() -> None:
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
    print(f"(load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
