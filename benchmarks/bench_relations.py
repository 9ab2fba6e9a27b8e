"""Time the relation analysis: AS1, the demo, generated products of 25..200 parts, naive baseline.

    .venv/bin/python benchmarks/bench_relations.py [--workers N] [--sizes 25,50,100,200]
                                                   [--baseline-step 1.0]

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
import time

import fcl
import numpy as np

from dspstudio.core.cad import load_cad
from dspstudio.core.demo import build_demo, rect, region, ring, stack
from dspstudio.core.joints import detect_joints
from dspstudio.core.relations import RelationSettings, part_geometry, relations

AS1 = "../shared/assemblies/as1-oc-214.stp"


def generated_product(n_parts: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices m, faces) of about n_parts parts: a grid of bolted cells, 4 parts each.

    A cell is a 30 x 30 mm base tile (touching its neighbours), a 20 x 20 mm block on it, an M6
    bolt from above through both and a hex nut under the tile.
    """
    cells = max(1, round(n_parts / 4))
    cols = math.ceil(math.sqrt(cells))
    out = []
    for c in range(cells):
        x0, y0 = 30.0 * (c % cols), 30.0 * (c // cols)
        cx, cy = x0 + 15.0, y0 + 15.0
        hole = [ring(cx, cy, 3.0)]
        meshes = [
            stack([(region(rect(x0, y0, x0 + 30, y0 + 30), hole), 0.0, 10.0)]),
            stack([(region(rect(cx - 10, cy - 10, cx + 10, cy + 10), hole), 10.0, 20.0)]),
            stack(
                [(region(ring(cx, cy, 3.0)), -4.0, 20.0), (region(ring(cx, cy, 5.0)), 20.0, 24.0)]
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
        m = fcl.BVHModel()
        m.beginModel(len(v), len(f))
        m.addSubModel(v, f)
        m.endModel()
        objs.append(m)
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: all)")
    ap.add_argument("--sizes", default="25,50,100,200")
    ap.add_argument("--baseline-step", type=float, default=1.0, help="mm between fcl checks")
    args = ap.parse_args()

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
