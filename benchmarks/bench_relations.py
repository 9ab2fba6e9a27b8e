"""Time the relation analysis: AS1, the demo, generated products of 25..200 parts, the shared
real-CAD assemblies, real-mesh density, naive baseline.

    .venv/bin/python benchmarks/bench_relations.py [--workers N] [--sizes 25,50,100,200]
                                                   [--baseline-step 1.0] [--dense 25,50,100,200]
                                                   [--before 4030271] [--before-max 100]
                                                   [--phases]

Real meshes (issue 14): every STEP file of ../shared/assemblies/ and its corpus, imported into a
temporary store and analysed as `dspstudio analyze --full` does (`analyze` seconds, own-axis
sweeps and joints included), and the relation matrices of the same parts by the code of git
revision `--before` (the module loaded from git under another name) and by today's, in the same
run, checked equal; then the generated series at real-mesh density (circles of 1250 sections:
about 5k triangles a part), before and after up to `--before-max` parts. `--phases` prints
only the dense series, phase by phase (frame, part geometry, broad phase, sweeps, contacts).

Prints, per product: parts, seconds (geometry + narrow phase, all four matrices, and the threaded
joints), the seconds of the analysis before per-mesh tolerances and joints in the same run
(`RelationSettings(mesh_tolerance=False)`, no joint detection), narrow-phase pair tests and
triangle pairs clipped; the growth exponent fitted to time ~ N^p over the generated
products; and, on AS1 and the 25-part product, the ratio against a naive baseline run in the same
process: every ordered pair, every direction, python-fcl collision checks of the moved mesh at
sampled steps (`--baseline-step` mm) along the sweep.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import fcl
import numpy as np

import dspstudio.core.relations as relations_mod
from dspstudio.core.assembly import bodies
from dspstudio.core.cad import load_cad
from dspstudio.core.demo import build_demo, rect, region, ring, stack
from dspstudio.core.fcl_mesh import bvh_model
from dspstudio.core.frame import FrameSettings, product_frame
from dspstudio.core.joints import detect_joints
from dspstudio.core.relations import RelationSettings, part_geometry, relations
from dspstudio.pipeline.analysis import analyze
from dspstudio.store import Store

AS1 = "../shared/assemblies/as1-oc-214.stp"
SHARED = Path(os.environ.get("DSP_SHARED", Path(__file__).resolve().parents[1].parent / "shared")
              ) / "assemblies"
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' recorder of "before"
from tests.core.data.make_before import BEFORE, module_at  # noqa: E402


def generated_product(
    n_parts: int, sections: int | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices m, faces) of about n_parts parts: a grid of bolted cells, 4 parts each.

    A cell is a 30 x 30 mm base tile (touching its neighbours), a 20 x 20 mm block on it, an M6
    bolt from above through both and a hex nut under the tile. sections : of each circle (the
    demo's by default; 1250 gives real-mesh density, about 5k triangles a part).
    """
    kw = {} if sections is None else {"n": sections}
    cells = max(1, round(n_parts / 4))
    cols = math.ceil(math.sqrt(cells))
    out = []
    for c in range(cells):
        x0, y0 = 30.0 * (c % cols), 30.0 * (c // cols)
        cx, cy = x0 + 15.0, y0 + 15.0
        hole = [ring(cx, cy, 3.0, **kw)]
        meshes = [
            stack([(region(rect(x0, y0, x0 + 30, y0 + 30), hole), 0.0, 10.0)]),
            stack([(region(rect(cx - 10, cy - 10, cx + 10, cy + 10), hole), 10.0, 20.0)]),
            stack(
                [
                    (region(ring(cx, cy, 3.0, **kw)), -4.0, 20.0),
                    (region(ring(cx, cy, 5.0, **kw)), 20.0, 24.0),
                ]
            ),
            stack([(region(ring(cx, cy, 5.0 / math.cos(math.pi / 6), 6), hole), -4.0, 0.0)]),
        ]
        out += [(np.asarray(m.vertices) * 1e-3, np.asarray(m.faces)) for m in meshes]
    return out


def timed(meshes, workers, tasks=None) -> tuple[float, object]:
    """Seconds of today's analysis: per-mesh tolerances, all four matrices, threaded joints."""
    t = time.perf_counter()
    geoms = [part_geometry(v, f) for v, f in meshes]
    rel = relations(geoms, workers=workers)
    tasks = tasks or ["bolt" if len(v) else "graspable" for v, _ in meshes]
    com = np.array([g.com for g in geoms])
    names = [str(k) for k in range(len(meshes))]
    detect_joints(names, tasks, [v for v, _ in meshes], com, rel.CF, rel.CT)
    return time.perf_counter() - t, rel


def timed_before(meshes, workers) -> float:
    """Seconds of the analysis before per-mesh tolerances and joints (the fixed tolerances)."""
    s = RelationSettings(mesh_tolerance=False)
    t = time.perf_counter()
    relations([part_geometry(v, f, s) for v, f in meshes], s, workers=workers)
    return time.perf_counter() - t


def naive_baseline(meshes, step_mm: float, tol_mm: float = 0.01) -> float:
    """Seconds for the naive analysis: every ordered pair, 6 directions, sampled steps.

    At each step the moved mesh is checked with python-fcl (contacts with penetration depth);
    a step blocks when the deepest penetration exceeds the tolerance and the depth found at the
    start (so touching and modelled thread overlaps do not block on their own).
    """
    t = time.perf_counter()
    objs, boxes = [], []
    for v, f in meshes:
        objs.append(bvh_model(v, f))
        boxes.append((v.min(axis=0), v.max(axis=0)))
    step, tol = step_mm * 1e-3, tol_mm * 1e-3
    req = fcl.CollisionRequest(num_max_contacts=10_000, enable_contact=True)

    def depth(mk, oi, d) -> float:
        res = fcl.CollisionResult()
        fcl.collide(fcl.CollisionObject(mk, fcl.Transform(d)), oi, req, res)
        return max((c.penetration_depth for c in res.contacts), default=0.0)

    for k, mk in enumerate(objs):
        for i, mi in enumerate(objs):
            if i == k:
                continue
            oi = fcl.CollisionObject(mi, fcl.Transform())
            start = depth(mk, oi, np.zeros(3))
            for axis in range(3):
                length = (
                    boxes[k][1][axis] - boxes[k][0][axis] + boxes[i][1][axis] - boxes[i][0][axis]
                )
                for sign in (1.0, -1.0):
                    for s in np.arange(step, length + step, step):
                        d = np.zeros(3)
                        d[axis] = sign * s
                        if depth(mk, oi, d) > start + tol:
                            break
    return time.perf_counter() - t


def shared_products(projects: Path):
    """(name, store) of every STEP file of the shared assemblies, imported into `projects`."""
    from dspstudio.pipeline.product import import_file

    files = sorted(SHARED.glob("*.st*p")) + sorted((SHARED / "corpus").glob("*.st*p"))
    for f in files:
        name = import_file(f, projects_dir=projects).path.stem.removesuffix(".dsp")
        yield name, Store.open(name, projects)


def store_geometry(store: Store, mod) -> list:
    """Part geometries of `mod` (a relations module) for a store, as `analyze` builds them."""
    parts, vertices, faces, _ = bodies(store.load_assembly())
    frame = product_frame(list(zip(vertices, faces, strict=True)), FrameSettings())
    return [mod.part_geometry(v @ frame.T, f) for v, f in zip(vertices, faces, strict=True)]


def timed_relations(geoms_of, mod, workers) -> tuple[float, object]:
    t = time.perf_counter()
    rel = mod.relations(geoms_of(mod), workers=workers)
    return time.perf_counter() - t, rel


def same(a, b) -> bool:
    return all(np.array_equal(getattr(a, m), getattr(b, m)) for m in ("IF", "CF", "CS", "CT"))


def real_meshes(args) -> None:
    """The shared assemblies and the dense generated series, before and after."""
    old = module_at(args.before)
    print(f"real meshes: relations by the code of {args.before} (before) and today's (after); "
          "analyze = today's `analyze --full`, all stages")
    print(f"{'product':>22} {'parts':>6} {'tris':>8} {'before':>8} {'after':>7} {'ratio':>6} "
          f"{'analyze':>8} same")
    with tempfile.TemporaryDirectory() as tmp:
        for name, store in shared_products(Path(tmp)):
            with store:
                sec_a = analyze(store, workers=args.workers, full=True).seconds

                def geoms_of(m, store=store):
                    return store_geometry(store, m)

                before, rel_b = timed_relations(geoms_of, old, args.workers)
                after, rel_a = timed_relations(geoms_of, relations_mod, args.workers)
                tris = sum(len(g.tri) for g in store_geometry(store, relations_mod))
            print(f"{name:>22} {rel_a.IF.shape[1]:>6} {tris:>8} {before:8.2f} {after:7.2f} "
                  f"{before / after:5.1f}x {sec_a:8.2f} {same(rel_a, rel_b)}   target < 5 s",
                  flush=True)
        for n in (int(x) for x in args.dense.split(",") if x):
            meshes = generated_product(n, sections=1250)
            tris = sum(len(f) for _, f in meshes)

            def geoms_of(m, meshes=meshes):
                return [m.part_geometry(v, f) for v, f in meshes]

            after, rel_a = timed_relations(geoms_of, relations_mod, args.workers)
            if len(meshes) <= args.before_max:
                before, rel_b = timed_relations(geoms_of, old, args.workers)
                ratio = f"{before / after:5.1f}x"
                cols = f"{before:8.2f} {after:7.2f} {ratio} {'':>8} {same(rel_a, rel_b)}"
            else:
                cols = f"{'-':>8} {after:7.2f} {'-':>6} {'':>8} -"
            from dspstudio.core.parallel import default_workers

            cores = default_workers() if args.workers is None else args.workers
            rate = rel_a.triangle_pairs / (after * cores)  # over the whole run: a lower bound
            print(f"{'dense ' + str(len(meshes)):>22} {len(meshes):>6} {tris:>8} {cols}"
                  f"   {rate:,.0f} triangle pairs/s/core"
                  + ("   target < 60 s" if n >= 200 else ""), flush=True)


def dense_phases(args) -> None:
    """The dense generated series, phase by phase (wall seconds, `--workers` processes): product
    frame, part geometry, broad phase, the sweeps (translation tasks) and the contacts, each its
    own pool run, and the whole; triangle pairs clipped."""
    from dspstudio.core.parallel import default_workers, run_chunks

    workers = default_workers() if args.workers is None else args.workers
    print(f"dense series, phase by phase, {workers} worker process(es), wall seconds")
    print(f"{'parts':>6} {'tris':>9} {'frame':>6} {'geom':>6} {'broad':>6} {'sweeps':>7} "
          f"{'contacts':>8} {'total':>7} {'tri pairs':>10} {'pairs/s/core':>12}  (narrow "
          "phase: sweeps and contacts)")
    s = RelationSettings()
    for n in (int(x) for x in args.dense.split(",") if x):
        meshes = generated_product(n, sections=1250)
        tris = sum(len(f) for _, f in meshes)
        t0 = time.perf_counter()
        product_frame(meshes, FrameSettings())
        t1 = time.perf_counter()
        geoms = [part_geometry(v, f) for v, f in meshes]
        t2 = time.perf_counter()
        trans, contact = relations_mod.broad_phase(geoms, s)
        t3 = time.perf_counter()
        results, ends = [], []
        for tasks in (trans, contact):
            chunks = relations_mod.task_chunks(geoms, tasks, 16 * workers)
            parts = run_chunks(relations_mod._chunk, chunks, shared=(geoms, s), workers=workers)
            results += [r for p in parts for r in p]
            ends.append(time.perf_counter())
        rel = relations_mod.assemble(len(geoms), results)
        print(f"{len(meshes):>6} {tris:>9} {t1 - t0:6.2f} {t2 - t1:6.2f} {t3 - t2:6.2f} "
              f"{ends[0] - t3:7.2f} {ends[1] - ends[0]:8.2f} {ends[1] - t0:7.2f} "
              f"{rel.triangle_pairs:>10} "
              f"{rel.triangle_pairs / ((ends[1] - t3) * workers):>12,.0f}"
              + ("   target < 60 s" if n >= 200 else ""), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: all)")
    ap.add_argument("--sizes", default="25,50,100,200")
    ap.add_argument("--baseline-step", type=float, default=1.0, help="mm between fcl checks")
    ap.add_argument("--dense", default="25,50,100,200", help="real-mesh density sizes ('' none)")
    ap.add_argument("--before", default=BEFORE, help="git revision of the 'before' relations")
    ap.add_argument("--before-max", type=int, default=100, help="largest dense 'before' run")
    ap.add_argument("--real-only", action="store_true", help="only the real-mesh tables")
    ap.add_argument("--phases", action="store_true",
                    help="only the dense series (--dense), phase by phase")
    args = ap.parse_args()
    if args.phases:
        dense_phases(args)
        return
    real_meshes(args)
    if args.real_only:
        return

    as1_parts = load_cad(AS1).parts
    as1 = [(p.vertices, p.faces) for p in as1_parts]
    demo_parts = [p for p in build_demo().parts if "ignore" not in p.name]
    demo = [(p.vertices, p.faces) for p in demo_parts]
    print(f"workers: {args.workers or 'all cores'}")
    print(
        f"{'product':>12} {'parts':>6} {'seconds':>8} {'before':>7} {'narrow':>7} {'tri pairs':>10}"
    )
    for name, meshes, parts, target in (
        ("AS1", as1, as1_parts, 3.0),
        ("demo", demo, demo_parts, 5.0),
    ):
        sec, rel = timed(meshes, args.workers, [p.labels.task for p in parts])
        before = timed_before(meshes, args.workers)
        print(
            f"{name:>12} {len(meshes):>6} {sec:8.2f} {before:7.2f} {rel.narrow_pairs:7d} "
            f"{rel.triangle_pairs:10d}   target < {target:.0f} s, "
            f"touching pairs {int(np.triu(rel.CT, 1).sum())}"
        )
    sizes, times = [], []
    gen = {}
    for n in (int(x) for x in args.sizes.split(",")):
        meshes = generated_product(n)
        gen[n] = meshes
        tasks = ["graspable", "plate", "bolt", "nut"] * (len(meshes) // 4)
        sec, rel = timed(meshes, args.workers, tasks)
        before = timed_before(meshes, args.workers)
        sizes.append(len(meshes))
        times.append(sec)
        print(
            f"{'generated':>12} {len(meshes):>6} {sec:8.2f} {before:7.2f} {rel.narrow_pairs:7d} "
            f"{rel.triangle_pairs:10d}" + ("   target < 120 s" if n >= 200 else "")
        )
    if len(sizes) >= 2:
        p = np.polyfit(np.log(sizes), np.log(times), 1)[0]
        print(f"fitted growth: time ~ N^{p:.2f} (all-pairs narrow phase would be N^2)")
    print(f"naive baseline (fcl at {args.baseline_step} mm steps, every pair and direction):")
    for name, meshes in (("AS1", as1), ("generated", gen.get(25) or generated_product(25))):
        ours, _ = timed(meshes, 1)
        base = naive_baseline(meshes, args.baseline_step)
        print(
            f"{name:>12} {len(meshes):>6} parts: ours {ours:.2f} s (1 worker), "
            f"baseline {base:.2f} s, ratio {base / ours:.1f}x"
        )


if __name__ == "__main__":
    main()
