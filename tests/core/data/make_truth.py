"""Generate the true relation matrices of AS1 and of the demo product (run by hand, not by tests).

    .venv/bin/python tests/core/data/make_truth.py      # writes as1_truth.json, demo_truth.json

How the truth is derived (independently of dspstudio.core.relations and of any mesh):

1. Each part is written down from its design as constructive solid geometry of exact primitives
   in millimetres: axis-aligned boxes, true circular cylinders, convex prisms, unions of solids
   minus unions of holes. AS1 was read off the STEP file (every vertex of the plate, brackets,
   nuts and rod lies on the boxes and radius-5 circles listed below; the bolts are r5 shanks
   z -4..30 with r7.5 heads z 30..33; the six bolt axes form two equilateral triangles of side
   15*sqrt(3)); the demo is the design of dspstudio/core/demo.py with true circles.
2. IF follows the definition of METHOD section 2 line by line: k moving along d is blocked by i
   when some line parallel to d crosses a stretch [a, b] of k and a stretch [c, e] of i with
   c > a and e > b, i.e. material of i ahead of k that the motion would newly penetrate; a stretch
   of i that starts behind k's (a thread modelled into its tapped hole, overlapping k from its
   back) is part of the assembled state and never grows. Stretches are exact intersections of the
   line with the primitives. Lines are laid on a 0.25 mm grid with an irrational offset over the
   overlap of the two parts' projected boxes (no line runs along a face; every blocking region
   of these products is wider than 1 mm).
3. CT lists the pairs that touch, by the structure of each product (fasteners touch what they
   clamp and what they sit in; parts resting on each other touch), written out below.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GRID = 0.25
OFFSET = 0.0731 * math.sqrt(2)
EPS = 1e-9

# --------------------------------------------------------------------------------------------
# primitives: each returns (t_in, t_out) along axis `a` for lines at points U (L, 3) (the
# coordinate `a` of U is ignored); NaN where the line misses


def box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def hit(U, a):
        o = [c for c in range(3) if c != a]
        inside = np.all((U[:, o] > lo[o]) & (U[:, o] < hi[o]), axis=1)
        t0 = np.where(inside, lo[a], np.nan)
        t1 = np.where(inside, hi[a], np.nan)
        return t0, t1

    return hit


def cyl(axis, centre, r, lo, hi):
    """Circular cylinder along `axis` (0/1/2) through `centre` (3,), radius r, axis range."""
    c = np.asarray(centre, float)

    def hit(U, a):
        if a == axis:
            o = [q for q in range(3) if q != a]
            inside = ((U[:, o] - c[o]) ** 2).sum(axis=1) < r * r
            return np.where(inside, lo, np.nan), np.where(inside, hi, np.nan)
        w = 3 - a - axis
        inside_axis = (U[:, axis] > lo) & (U[:, axis] < hi)
        dw = U[:, w] - c[w]
        h2 = r * r - dw * dw
        ok = inside_axis & (h2 > 0)
        h = np.sqrt(np.where(ok, h2, 0.0))
        return np.where(ok, c[a] - h, np.nan), np.where(ok, c[a] + h, np.nan)

    return hit


def prism_z(poly, lo, hi):
    """Convex prism along z over the polygon poly (n, 2), counter-clockwise."""
    P = np.asarray(poly, float)
    Q = np.roll(P, -1, axis=0)
    nrm = np.column_stack([Q[:, 1] - P[:, 1], P[:, 0] - Q[:, 0]])  # outward for CCW
    off = (nrm * P).sum(axis=1)

    def hit(U, a):
        if a == 2:
            inside = np.all(U[:, :2] @ nrm.T < off - EPS, axis=1)
            return np.where(inside, lo, np.nan), np.where(inside, hi, np.nan)
        e = np.zeros(2)
        e[a] = 1.0
        p0 = U[:, :2].copy()
        p0[:, a] = 0.0
        s = p0 @ nrm.T  # (L, n)
        de = nrm @ e  # (n,)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = (off - s) / de
        t0 = np.max(np.where(de < 0, bound, -np.inf), axis=1)
        t1 = np.min(np.where(de > 0, bound, np.inf), axis=1)
        par = np.all(np.where(de == 0, s < off, True), axis=1)
        ok = (t1 > t0) & par & (U[:, 2] > lo) & (U[:, 2] < hi)
        return np.where(ok, t0, np.nan), np.where(ok, t1, np.nan)

    return hit


def ngon(cx, cy, r, n, phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


class Part:
    def __init__(self, name, solids, holes=(), lo=None, hi=None):
        self.name, self.solids, self.holes = name, list(solids), list(holes)
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)

    def runs(self, U, a):
        """Material stretches along axis a for lines at U: (L, R, 2), NaN-padded."""
        ev_t, ev_s, ev_h = [], [], []
        for prims, is_hole in ((self.solids, False), (self.holes, True)):
            for prim in prims:
                t0, t1 = prim(U, a)
                for t, sgn in ((t0, 1), (t1, -1)):
                    ev_t.append(t)
                    ev_s.append(np.full(len(U), 0 if is_hole else sgn))
                    ev_h.append(np.full(len(U), sgn if is_hole else 0))
        T = np.column_stack(ev_t)
        S = np.column_stack(ev_s)
        H = np.column_stack(ev_h)
        miss = np.isnan(T)
        S[miss] = 0
        H[miss] = 0
        T = np.where(miss, np.inf, T)
        order = np.argsort(T, axis=1, kind="stable")
        T = np.take_along_axis(T, order, axis=1)
        S = np.cumsum(np.take_along_axis(S, order, axis=1), axis=1)
        H = np.cumsum(np.take_along_axis(H, order, axis=1), axis=1)
        mat = (S > 0) & (H == 0)
        lo, hi = T[:, :-1], T[:, 1:]
        m = mat[:, :-1] & np.isfinite(hi) & (hi > lo)
        gap = ~mat[:, :-1] & np.isfinite(hi) & (hi > lo)
        # material segments separated only by zero-length ones form one stretch
        run = np.cumsum(gap, axis=1)
        width = run.shape[1] + 1
        out = np.full((len(U), width, 2), np.nan)
        rows, cols = np.nonzero(m)
        r_id = run[rows, cols]
        lo_run = np.full((len(U), width), np.inf)
        hi_run = np.full((len(U), width), -np.inf)
        np.minimum.at(lo_run, (rows, r_id), lo[rows, cols])
        np.maximum.at(hi_run, (rows, r_id), hi[rows, cols])
        ok = np.isfinite(lo_run)
        out[..., 0] = np.where(ok, lo_run, np.nan)
        out[..., 1] = np.where(ok, hi_run, np.nan)
        return out


def blocked(k: Part, i: Part, a: int, sign: int) -> bool:
    """Truth of 'i blocks k moving along sign * e_a' by the stretch rule on grid lines."""
    o = [c for c in range(3) if c != a]
    lo = np.maximum(k.lo[o], i.lo[o])
    hi = np.minimum(k.hi[o], i.hi[o])
    if np.any(hi - lo <= 0):
        return False
    gu = np.arange(math.floor(lo[0] / GRID) * GRID + OFFSET, hi[0], GRID)
    gv = np.arange(math.floor(lo[1] / GRID) * GRID + OFFSET * 1.37, hi[1], GRID)
    gu, gv = gu[gu > lo[0]], gv[gv > lo[1]]
    if len(gu) == 0 or len(gv) == 0:
        return False
    uu, vv = np.meshgrid(gu, gv, indexing="ij")
    U = np.zeros((uu.size, 3))
    U[:, o[0]], U[:, o[1]] = uu.ravel(), vv.ravel()
    rk, ri = k.runs(U, a) * sign, i.runs(U, a) * sign
    if sign < 0:  # reversed axis: a stretch [lo, hi] becomes [-hi, -lo]
        rk, ri = rk[..., ::-1], ri[..., ::-1]
    A, B = rk[:, :, None, 0], rk[:, :, None, 1]
    C, E = ri[:, None, :, 0], ri[:, None, :, 1]
    with np.errstate(invalid="ignore"):
        hit = (C > A + EPS) & (E > B + EPS)
    return bool(hit.any())


def if_matrix(parts: list[Part]) -> np.ndarray:
    n = len(parts)
    IF = np.ones((6, n, n), dtype=int)
    for a in range(3):
        for sgn, j in ((1, 2 * a), (-1, 2 * a + 1)):
            for kk in range(n):
                for ii in range(n):
                    if kk != ii and blocked(parts[kk], parts[ii], a, sgn):
                        IF[j, ii, kk] = 0
    return IF


# --------------------------------------------------------------------------------------------
# AS1 (as1-oc-214.stp), millimetres


def as1_parts() -> tuple[list[Part], list[tuple[str, str]]]:
    s = 7.5 * math.sqrt(3)
    bolt_xy = {
        "bolt_a": (25.0, 75.0),  # bracket 1, under the rod
        "bolt_b": (47.5, 75.0 - s),
        "bolt_c": (47.5, 75.0 + s),
        "bolt_d": (155.0, 75.0),  # bracket 2, under the rod
        "bolt_e": (132.5, 75.0 + s),
        "bolt_f": (132.5, 75.0 - s),
    }
    parts = [
        Part(
            "plate",
            [box((0, 0, 0), (180, 150, 20))],
            [cyl(2, (x, y, 0), 5, -1, 21) for x, y in bolt_xy.values()],
            (0, 0, 0),
            (180, 150, 20),
        )
    ]
    for name, x0, x1, ux0, ux1, bolts in (
        ("bracket_1", 5, 55, 5, 15, ("bolt_a", "bolt_b", "bolt_c")),
        ("bracket_2", 125, 175, 165, 175, ("bolt_d", "bolt_e", "bolt_f")),
    ):
        parts.append(
            Part(
                name,
                [box((x0, 25, 20), (x1, 125, 30)), box((ux0, 25, 30), (ux1, 125, 80))],
                [cyl(2, (*bolt_xy[b], 0), 5, 19, 31) for b in bolts]
                + [cyl(0, (0, 75, 60), 5, x0 - 1, x1 + 1)],
                (x0, 25, 20),
                (x1, 125, 80),
            )
        )
    for b, (x, y) in bolt_xy.items():
        parts.append(
            Part(
                b,
                [cyl(2, (x, y, 0), 5, -4, 30), cyl(2, (x, y, 0), 7.5, 30, 33)],
                [],
                (x - 7.5, y - 7.5, -4),
                (x + 7.5, y + 7.5, 33),
            )
        )
        parts.append(
            Part(
                "nut_" + b[-1],
                [box((x - 10, y - 7.5, -3), (x + 10, y + 7.5, 0))],
                [cyl(2, (x, y, 0), 5, -4, 1)],
                (x - 10, y - 7.5, -3),
                (x + 10, y + 7.5, 0),
            )
        )
    parts.append(Part("rod", [cyl(0, (0, 75, 60), 5, -10, 190)], [], (-10, 70, 55), (190, 80, 65)))
    for name, x0, x1 in (("rodnut_1", 2, 5), ("rodnut_2", 175, 178)):
        parts.append(
            Part(
                name,
                [box((x0, 67.5, 50), (x1, 82.5, 70))],
                [cyl(0, (0, 75, 60), 5, x0 - 1, x1 + 1)],
                (x0, 67.5, 50),
                (x1, 82.5, 70),
            )
        )
    # touching pairs, by the structure: every bolt touches its nut (bore), the plate (hole, nut
    # side) and its bracket (hole, head); every bolt nut is pressed on the plate's underside; the
    # brackets stand on the plate; the rod runs in both bracket holes and through both rod nuts;
    # each rod nut is pressed on the outside of its bracket. 6*3 + 6 + 2 + 2 + 2 + 2 = 32.
    touching = []
    for b in bolt_xy:
        bracket = "bracket_1" if b in ("bolt_a", "bolt_b", "bolt_c") else "bracket_2"
        touching += [(b, "nut_" + b[-1]), (b, "plate"), (b, bracket), ("nut_" + b[-1], "plate")]
    touching += [("bracket_1", "plate"), ("bracket_2", "plate")]
    touching += [("rod", "bracket_1"), ("rod", "bracket_2"), ("rod", "rodnut_1")]
    touching += [("rod", "rodnut_2"), ("rodnut_1", "bracket_1"), ("rodnut_2", "bracket_2")]
    return parts, touching


# --------------------------------------------------------------------------------------------
# the demo product (dspstudio/core/demo.py), millimetres, true circles, ignored parts left out


def demo_parts() -> tuple[list[Part], list[tuple[str, str]]]:
    motor_xy = [(50 + sx * 28.0, 50 + sy * 15.5) for sy in (-1, 1) for sx in (-1, 1)]
    panel_xy = [(30.0, 17.0), (190.0, 17.0), (30.0, 83.0), (190.0, 83.0)]
    house_xy = [(160 + sx * 14.0, 50 + sy * 14.0) for sy in (-1, 1) for sx in (-1, 1)]

    def zc(x, y, r, lo, hi):
        return cyl(2, (x, y, 0), r, lo, hi)

    def P(name, solids, holes, lo, hi):
        return Part(name, solids, holes, lo, hi)

    parts = [
        P(
            "P01",
            [box((0, 0, 0), (220, 100, 10))],
            [zc(x, y, 1.2, -1, 11) for x, y in motor_xy]
            + [zc(x, y, 1.7, -1, 11) for x, y in panel_xy]
            + [zc(x, y, 1.7, -1, 11) for x, y in house_xy]
            + [zc(105, 75, 3, -1, 11)],
            (0, 0, 0),
            (220, 100, 10),
        ),
        P(
            "P02",  # side panel: foot strip with two screw tabs (M4 clearance), wall on it
            [
                box((10, 0, 10), (210, 12, 16)),
                box((20, 0, 10), (40, 24, 16)),
                box((180, 0, 10), (200, 24, 16)),
                box((11, 1, 16), (209, 9, 80)),
            ],
            [zc(x, y, 2.0, 9, 17) for x, y in panel_xy[:2]],
            (10, 0, 10),
            (210, 24, 80),
        ),
        P(
            "P03",
            [
                box((10, 88, 10), (210, 100, 16)),
                box((20, 76, 10), (40, 100, 16)),
                box((180, 76, 10), (200, 100, 16)),
                box((11, 91, 16), (209, 99, 80)),
            ],
            [zc(x, y, 2.0, 9, 17) for x, y in panel_xy[2:]],
            (10, 76, 10),
            (210, 100, 80),
        ),
        P(
            "P04",  # motor: flange with M3 clearance holes, body, boss, shaft
            [
                box((16, 27, 10), (84, 73, 14)),
                box((29, 29, 14), (71, 71, 37)),
                zc(50, 50, 11, 37, 39),
                zc(50, 50, 2.5, 39, 70),
            ],
            [zc(x, y, 1.5, 9, 15) for x, y in motor_xy],
            (16, 27, 10),
            (84, 73, 70),
        ),
    ]

    def pulley(name, cx, bore, web_bore=None):
        z0 = 41  # with web_bore, the top 2 mm of the hub is a web with that smaller bore
        top = z0 + 21 if web_bore is None else z0 + 18
        webs = [] if web_bore is None else [zc(cx, 50, web_bore, z0 - 1, z0 + 21)]
        return P(
            name,
            [
                zc(cx, 50, 19, z0, z0 + 2),
                zc(cx, 50, 15, z0 + 2, z0 + 12),
                zc(cx, 50, 19, z0 + 12, z0 + 14),
                zc(cx, 50, 8, z0 + 14, z0 + 20),
            ],
            [zc(cx, 50, bore, z0 - 1, top), *webs],
            (cx - 19, 31, z0),
            (cx + 19, 69, z0 + 20),
        )

    parts.append(pulley("P05", 50, 2.5))
    parts.append(
        P(
            "P06",  # belt: outer stadium r17 minus inner stadium r15 around both pulleys
            [box((50, 33, 43), (160, 67, 53)), zc(50, 50, 17, 43, 53), zc(160, 50, 17, 43, 53)],
            [box((50, 35, 42), (160, 65, 54)), zc(50, 50, 15, 42, 54), zc(160, 50, 15, 42, 54)],
            (33, 33, 43),
            (177, 67, 53),
        )
    )
    parts.append(
        P(
            "P07",  # bearing housing: flange with M4 clearance holes, boss, bore r4
            [box((140, 30, 10), (180, 70, 18)), zc(160, 50, 12, 18, 40)],
            [zc(x, y, 2.0, 9, 19) for x, y in house_xy] + [zc(160, 50, 4, 9, 41)],
            (140, 30, 10),
            (180, 70, 40),
        )
    )
    parts.append(
        P("P08", [zc(160, 50, 4, 10, 59)], [zc(160, 50, 1.2, 49, 60)], (156, 46, 10), (164, 54, 59))
    )
    parts.append(pulley("P09", 160, 4.0, web_bore=1.5))
    parts.append(
        P("P10", [zc(105, 75, 8, 43, 53)], [zc(105, 75, 3, 42, 54)], (97, 67, 43), (113, 83, 53))
    )
    parts.append(
        P("P11", [zc(105, 75, 5, -4, 0), zc(105, 75, 3, 0, 62)], [], (100, 70, -4), (110, 80, 62))
    )
    hexagon = ngon(105, 75, 5.0 / math.cos(math.pi / 6), 6)
    parts.append(
        P(
            "P12",
            [prism_z(hexagon, 54, 59)],
            [zc(105, 75, 3, 53, 60)],
            (99.2, 70, 54),
            (110.8, 80, 59),
        )
    )

    def screw(name, x, y, r, head_r, h0, h1, tip):
        if tip > h1:
            solids = [zc(x, y, head_r, h0, h1), zc(x, y, r, h1, tip)]
            lo, hi = h0, tip
        else:
            solids = [zc(x, y, r, tip, h0), zc(x, y, head_r, h0, h1)]
            lo, hi = tip, h1
        return P(name, solids, [], (x - head_r, y - head_r, lo), (x + head_r, y + head_r, hi))

    for k, (x, y) in enumerate(motor_xy):
        parts.append(screw(f"P{13 + k}", x, y, 1.5, 2.75, 14, 17, 3))
    for k, (x, y) in enumerate(panel_xy):
        parts.append(screw(f"P{17 + k}", x, y, 2.0, 3.5, 16, 20, 2))
    for k, (x, y) in enumerate(house_xy):
        parts.append(screw(f"P{21 + k}", x, y, 2.0, 3.5, 18, 22, 2))
    parts.append(screw("P25", 160, 50, 1.5, 2.75, 62, 65, 51))
    # Touching pairs of the design (ignored spacers and washers are not parts of the analysis,
    # so contacts through them do not count): every screw touches the part its head bears on
    # and the part it is threaded into (or passes through): the motor, panel and housing screws
    # go from above through the motor flange, the panel feet and the housing flange into the
    # base plate, the shaft screw through the output pulley's web into the shaft's end (its
    # head bears on an ignored washer); panels, motor, housing and shaft stand on the base
    # plate; the pulleys sit on their shafts (bores; the output pulley's web also rests on the
    # shaft's end); the belt lies in both pulley grooves and touches the idler along a line; the
    # idler turns on its bolt; the nut sits on the idler bolt.
    touching = [("P01", p) for p in ("P02", "P03", "P04", "P07", "P08", "P11")]
    touching += [(f"P{13 + k}", p) for k in range(4) for p in ("P01", "P04")]
    touching += [("P17", "P01"), ("P17", "P02"), ("P18", "P01"), ("P18", "P02")]
    touching += [("P19", "P01"), ("P19", "P03"), ("P20", "P01"), ("P20", "P03")]
    touching += [(f"P{21 + k}", p) for k in range(4) for p in ("P01", "P07")]
    touching += [("P25", "P08"), ("P25", "P09"), ("P04", "P05"), ("P07", "P08"), ("P08", "P09")]
    touching += [("P06", "P05"), ("P06", "P09"), ("P06", "P10"), ("P10", "P11"), ("P11", "P12")]
    return parts, touching


def write(name: str, parts: list[Part], touching: list[tuple[str, str]]) -> None:
    names = [p.name for p in parts]
    n = len(parts)
    ct = np.zeros((n, n), dtype=int)
    for a, b in touching:
        ct[names.index(a), names.index(b)] = ct[names.index(b), names.index(a)] = 1
    data = {
        "names": names,
        "centres_mm": [((p.lo + p.hi) / 2).round(3).tolist() for p in parts],
        "if": if_matrix(parts).tolist(),
        "ct": ct.tolist(),
    }
    (HERE / f"{name}_truth.json").write_text(json.dumps(data) + "\n")
    print(name, n, "parts,", int(np.triu(ct, 1).sum()), "touching pairs")


if __name__ == "__main__":
    write("as1", *as1_parts())
    write("demo", *demo_parts())
