"""Relation matrices against the true ones (data/make_truth.py) and the METHOD definitions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dspstudio.core.cad import load_cad
from dspstudio.core.demo import build_demo
from dspstudio.core.relations import (
    DIRECTIONS,
    MOVES,
    RelationSettings,
    _face_pairs,
    _in_plane,
    _near_pairs,
    _slab_box,
    clip_triangle,
    noise_diameter,
    part_geometry,
    polygon_width,
    relations,
    thin_pairs,
)
from tests.conftest import AS1, TOOLPOST

DATA = Path(__file__).parent / "data"


def cf_word(R, i, k) -> str:
    """CF of part k moving relative to part i as 12 digits in MOVES order."""
    return "".join(str(int(x)) for x in R.CF[:, i, k])


def _match(parts, truth) -> list[int]:
    """Index into `parts` of each truth part, by bounding-box centre (mm)."""
    centres = np.array([(p.bbox[0] + p.bbox[1]) / 2 * 1000 for p in parts])
    order = []
    for c in truth["centres_mm"]:
        d = np.linalg.norm(centres - np.array(c), axis=1)
        assert d.min() < 0.05, c
        order.append(int(d.argmin()))
    assert sorted(order) == list(range(len(parts)))
    return order


@pytest.fixture(scope="module")
def as1():
    parts = load_cad(AS1).parts
    truth = json.loads((DATA / "as1_truth.json").read_text())
    parts = [parts[j] for j in _match(parts, truth)]
    R = relations([part_geometry(p.vertices, p.faces) for p in parts])
    return truth, R


@pytest.fixture(scope="module")
def demo():
    parts = [p for p in build_demo().parts if "ignore" not in p.name]
    truth = json.loads((DATA / "demo_truth.json").read_text())
    assert [p.name.split("_")[0] for p in parts] == truth["names"]
    R = relations([part_geometry(p.vertices, p.faces) for p in parts])
    return truth, R


def _diff(truth, IF):
    bad = np.argwhere(np.array(truth["if"]) != IF.astype(int))
    return [(DIRECTIONS[j], truth["names"][i], truth["names"][k]) for j, i, k in bad[:10]]


def test_as1_if_and_ct_match_truth(as1):
    truth, R = as1
    assert _diff(truth, R.IF) == []
    assert (R.CT.astype(int) == np.array(truth["ct"])).all()
    assert int(np.triu(R.CT, 1).sum()) == 32
    # broad phase: of 153 pairs x (3 sweep axes + contact) far fewer reach the narrow phase
    assert R.narrow_pairs < 0.5 * 4 * 153


def test_demo_if_and_ct_match_truth(demo):
    truth, R = demo
    assert _diff(truth, R.IF) == []
    assert (R.CT.astype(int) == np.array(truth["ct"])).all()


def test_identity_and_symmetry(as1, demo):
    for _, R in (as1, demo):
        for j in range(0, 6, 2):
            assert (R.IF[j] == R.IF[j + 1].T).all()  # IF[-d, i, k] = IF[+d, k, i]
        assert (R.CS == R.CS.T).all() and (R.CT == R.CT.T).all()
        touching = R.CT
        assert ((R.CS > 0) == touching).all()
        assert (R.CS[~touching] == 0).all()


def test_as1_cf_representative_pairs(as1):
    truth, R = as1
    ix = {n: j for j, n in enumerate(truth["names"])}
    # bolt in plate: slides along its axis and turns about it, nothing else (METHOD: a bolt in
    # a hole of its own diameter); the nut on the bolt likewise
    assert cf_word(R, ix["plate"], ix["bolt_a"]) == "000011000011"
    assert cf_word(R, ix["bolt_a"], ix["nut_a"]) == "000011000011"
    assert R.CS[ix["plate"], ix["bolt_a"]] == 10  # the plate turning about its own centre
    # plate on plate: the bracket slides on the plate, lifts off, turns about z; it cannot press
    # into it or tip (its foot edge would dig in)
    assert cf_word(R, ix["plate"], ix["bracket_1"]) == "111110000011"
    assert R.CS[ix["plate"], ix["bracket_1"]] == 5
    # rod through bracket: slides along x and turns about its axis only
    assert cf_word(R, ix["bracket_1"], ix["rod"]) == "110000110000"
    # nut on the plate's underside: slides, drops away, turns about z
    assert cf_word(R, ix["plate"], ix["nut_a"]) == "111101000011"
    # parts apart: all free, CS 0
    assert R.CF[:, ix["bolt_a"], ix["bolt_d"]].all() and R.CS[ix["bolt_a"], ix["bolt_d"]] == 0


def test_demo_thread_overlap_slides_out_blocked_sideways(demo):
    truth, R = demo
    ix = {n: j for j, n in enumerate(truth["names"])}
    # P21: M4 screw from above through the housing flange, 0.3 mm into the tapped base plate
    plate, screw = ix["P01"], ix["P21"]
    assert R.IF[DIRECTIONS.index("+z"), plate, screw]
    assert not R.IF[DIRECTIONS.index("-z"), plate, screw]
    for d in ("+x", "-x", "+y", "-y"):
        assert not R.IF[DIRECTIONS.index(d), plate, screw]
    assert cf_word(R, plate, screw) == "000011000011"
    # P13: M3 screw from above through the motor flange into the tapped base plate: out is +z
    assert R.IF[DIRECTIONS.index("+z"), plate, ix["P13"]]
    assert not R.IF[DIRECTIONS.index("-z"), plate, ix["P13"]]
    # the idler rolls on the belt: only pressing into it (-y) and tipping about x are blocked
    assert cf_word(R, ix["P06"], ix["P10"]) == "111011001111"
    assert R.CS[ix["P06"], ix["P10"]] == 3


def test_toolpost_every_part_touches_another():
    parts = load_cad(TOOLPOST).parts
    assert len(parts) == 8
    R = relations([part_geometry(p.vertices, p.faces) for p in parts])
    assert R.CT.any(axis=0).all()
    assert R.IF.shape == (6, 8, 8) and R.CF.shape == (12, 8, 8)


def _box(lo, hi) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=np.subtract(hi, lo))
    m.apply_translation(np.add(lo, hi) / 2)
    return m


def test_thin_part_cannot_be_jumped_over():
    # a 0.05 mm foil 30 mm ahead of a block: any sampled sweep with steps over 0.05 mm misses it
    block = _box((0, 0, 0), (0.01, 0.01, 0.01))
    foil = _box((0.04, -0.01, -0.01), (0.04005, 0.02, 0.02))
    far = _box((0.04, 0.05, 0), (0.05, 0.06, 0.01))
    G = [part_geometry(m.vertices, m.faces) for m in (block, foil, far)]
    R = relations(G)
    assert not R.IF[DIRECTIONS.index("+x"), 1, 0]  # the foil blocks the block going +x
    assert R.IF[DIRECTIONS.index("-x"), 1, 0]
    assert not R.IF[DIRECTIONS.index("-x"), 0, 1]  # identity: the foil going -x hits the block
    assert R.IF[:, 2, 0].all() and R.IF[:, 0, 2].all()  # beside the path: free
    assert not R.CT.any()


def test_touching_faces_slide_and_block():
    # two cubes face to face along x: free in every direction but into each other
    a = _box((0, 0, 0), (0.01, 0.01, 0.01))
    b = _box((0.01, 0, 0), (0.02, 0.01, 0.01))
    R = relations([part_geometry(m.vertices, m.faces) for m in (a, b)])
    assert [bool(x) for x in R.IF[:, 1, 0]] == [False, True, True, True, True, True]
    assert R.CT[0, 1] and cf_word(R, 1, 0)[:6] == "011111"
    # with a 0.2 mm gap they are apart for CF (gap > clearance) but +x still blocks
    c = _box((0.0102, 0, 0), (0.02, 0.01, 0.01))
    R2 = relations([part_geometry(m.vertices, m.faces) for m in (a, c)])
    assert not R2.IF[0, 1, 0] and not R2.CT.any() and R2.CF.all()
    # the clearance is a setting: 0.3 mm makes them touch
    R3 = relations(
        [part_geometry(m.vertices, m.faces) for m in (a, c)], RelationSettings(clearance=3e-4)
    )
    assert R3.CT[0, 1]


def test_thin_pairs_never_drop_a_pair_the_clip_counts():
    """thin_pairs leaves out only pairs whose clip is no wider than the width, the clips that
    collapse to a point (whose width is float noise, counted as it always was) included."""
    rng = np.random.default_rng(3)
    n = 40_000
    Ta = 0.03 + 0.02 * rng.random((n, 3, 2))
    Tb = 0.03 + 0.02 * rng.random((n, 3, 2))
    q = n // 4
    Ta[:q, 0] = Tb[:q, 0]  # a shared corner
    Tb[q : 2 * q, 1] = 0.5 * (Ta[q : 2 * q, 0] + Ta[q : 2 * q, 1])  # a corner on an edge
    Ta[2 * q : 3 * q, 2] = Ta[2 * q : 3 * q, 1] + 2e-5 * rng.standard_normal((q, 2))  # slivers
    Tb[2 * q : 3 * q, 2] = Tb[2 * q : 3 * q, 0] + 2e-5 * rng.standard_normal((q, 2))
    P, cnt = clip_triangle(Ta.copy(), np.full(n, 3), Tb)
    w = polygon_width(P, cnt)
    idx = np.arange(P.shape[1])
    nxt = (idx[None] + 1) % np.maximum(cnt, 1)[:, None]
    edge = np.linalg.norm(np.take_along_axis(P, nxt[..., None].repeat(2, 2), 1) - P, axis=2)
    perimeter = np.where(idx[None] < cnt[:, None], edge, 0.0).sum(axis=1)
    thin = thin_pairs(Ta, Tb, 1e-5)
    assert not (thin & (w > 1e-5)).any()
    assert thin.sum() > n // 5  # it does leave pairs out
    assert ((w > 1e-5) & (perimeter < 1e-9)).sum() > 50  # point-like clips of noise width, kept


def test_box_cull_keeps_the_faces_the_in_plane_cull_keeps():
    """Faces of i coplanar with k's face, facing it, each beyond one of its edges by a share of
    the in-plane keep distance delta (reach_k + reach_i): the box cull (`_face_pairs`) keeps
    every pair the in-plane and slab culls (`_near_pairs`) keep, those just beyond the edge
    included, which the slab boxes grown by depth_eps alone miss."""
    s = RelationSettings()
    corners = np.array([[0.05, 0.05, 0.0], [0.5, 0.05, 0.0], [0.05, 0.5, 0.0]])  # normal +z
    k = part_geometry(corners, np.array([[0, 1, 2]]), s)
    shares = [0.1, 0.5, 0.9, 2.0, 5.0]

    def beyond(gaps):
        tris = []
        for c in range(3):
            p, q = corners[c], corners[(c + 1) % 3]
            out = np.cross(q - p, [0.0, 0.0, 1.0])
            out /= np.linalg.norm(out)
            for gap in gaps[c]:
                a, b = p + 0.25 * (q - p) + gap * out, p + 0.75 * (q - p) + gap * out
                tris.append([a, b, 0.5 * (a + b) + 0.1 * out])  # facing -z
        v = np.array(tris).reshape(-1, 3)
        return part_geometry(v, np.arange(len(v)).reshape(-1, 3), s)

    shape = beyond([[0.0] * len(shares)] * 3)  # the same triangles on the edges: their reach
    delta = noise_diameter(0.5, s.lateral_tol)
    keep = delta * (_in_plane(k)[1][0] + _in_plane(shape)[1]).reshape(3, -1)
    i = beyond(keep * np.array(shares))
    assert max(np.abs(k.tri).max(), np.abs(i.tri).max()) == 0.5  # delta is the pairs' own
    assert (i.normal[:, 2] == -1).all() and keep.min() > 10 * s.depth_eps
    A, B = np.zeros(len(i.tri), np.int64), np.arange(len(i.tri))
    near = set(_near_pairs(k, i, A, B, s, delta)[1].tolist())
    within = {c * len(shares) + j for c in range(3) for j, f in enumerate(shares) if f < 1}
    assert near == within  # the in-plane cull keeps those within the keep distance, no more
    assert near <= set(_face_pairs(k, i, s, delta)[1].tolist())
    lo, hi = _slab_box(k, s)
    met = np.all((lo <= i.tri.max(axis=1)) & (hi >= i.tri.min(axis=1)), axis=1)
    assert not met[sorted(near)].all()  # the pairs beyond the edges along x and y


def test_clip_triangle_area():
    P = np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]]])
    T = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])[:, ::-1]  # clockwise works too
    Q, cnt = clip_triangle(P.copy(), np.array([3]), T)
    assert cnt[0] == 3
    assert polygon_width(Q, cnt)[0] == pytest.approx(2 * 0.5 / (2 + np.sqrt(2)))
    far = T + 5
    _, c2 = clip_triangle(P.copy(), np.array([3]), far)
    assert c2[0] == 0


def test_names_of_moves():
    assert len(MOVES) == 12 and MOVES[:6] == DIRECTIONS


def test_mismatched_tessellations_do_not_block():
    # a 17-sided pin in a 23-sided hole of the same nominal radius (the pin's vertices poke
    # through the hole's chords, as with independently tessellated CAD faces): it slides along
    # its axis and turns about it, and is blocked sideways
    from dspstudio.core.demo import rect, region, ring, stack

    plate = stack([(region(rect(-10, -10, 10, 10), [ring(0, 0, 3.0, 23)]), 0.0, 5.0)])
    pin = stack([(region(ring(0, 0, 3.0, 17)), -5.0, 10.0)])
    for m in (plate, pin):
        m.apply_scale(1e-3)
    R = relations([part_geometry(m.vertices, m.faces) for m in (plate, pin)])
    assert [bool(x) for x in R.IF[:, 0, 1]] == [False, False, False, False, True, True]
    assert cf_word(R, 0, 1) == "000011000011"
    assert R.CT[0, 1] and R.CS[0, 1] == 8


def test_split_vertices_give_the_same_matrices():
    # the same AS1 bolt and plate with every face's vertices split apart (as some exporters do)
    parts = [p for p in load_cad(AS1).parts if p.name in ("plate", "bolt_1")]
    merged = [part_geometry(p.vertices, p.faces) for p in parts]
    split = [
        part_geometry(
            p.vertices[p.faces].reshape(-1, 3), np.arange(3 * len(p.faces)).reshape(-1, 3)
        )
        for p in parts
    ]
    a, b = relations(merged), relations(split)
    assert (a.IF == b.IF).all() and (a.CF == b.CF).all() and (a.CS == b.CS).all()


def test_stacked_thin_parts_are_not_a_modelled_overlap():
    # two 0.4 mm shims stacked on a block: the lower shim leaves downwards only if the block is
    # gone, never blocked by the shim above it (its top face is 0.8 mm behind the lower shim's
    # bottom face, within the overlap depth, but both shims' faces lie between)
    block = _box((0, 0, -0.01), (0.01, 0.01, 0))
    lower = _box((0, 0, 0), (0.01, 0.01, 0.0004))
    upper = _box((0, 0, 0.0004), (0.01, 0.01, 0.0008))
    R = relations([part_geometry(m.vertices, m.faces) for m in (block, lower, upper)])
    z_down = DIRECTIONS.index("-z")
    assert R.IF[z_down, 2, 1]  # lower shim moving -z: free of the upper shim
    assert not R.IF[z_down, 0, 1]  # but the block is in the way
    assert R.IF[DIRECTIONS.index("+z"), 1, 2] and not R.IF[DIRECTIONS.index("+z"), 2, 1]


def test_box_pairs_sweep_equals_brute_force():
    from dspstudio.core.relations import _tri_pairs

    rng = np.random.default_rng(7)
    for _ in range(30):
        na, nb = rng.integers(0, 50, 2)
        lo_a = rng.integers(0, 20, (na, 3)).astype(float)
        lo_b = rng.integers(0, 20, (nb, 3)).astype(float)
        hi_a, hi_b = lo_a + rng.integers(0, 5, (na, 3)), lo_b + rng.integers(0, 5, (nb, 3))
        ia, ib = _tri_pairs(lo_a, hi_a, lo_b, hi_b, int(rng.integers(1, 80)))
        want = {
            (i, j)
            for i in range(na)
            for j in range(nb)
            if np.all(lo_a[i] <= hi_b[j]) and np.all(lo_b[j] <= hi_a[i])
        }
        assert len(ia) == len(want) and set(zip(ia.tolist(), ib.tolist(), strict=True)) == want


def test_pin_entering_a_mismatched_hole_slides_on():
    # the pin's 17-gon pokes out of the 23-gon hole by the chord error: not a modelled overlap
    from dspstudio.core.demo import rect, region, ring, stack

    plate = stack([(region(rect(-10, -10, 10, 10), [ring(0, 0, 3.0, 23)]), 0.0, 5.0)])
    pin = stack([(region(ring(0, 0, 3.0, 17)), -20.0, 0.5)])
    for m in (plate, pin):
        m.apply_scale(1e-3)
    R = relations([part_geometry(m.vertices, m.faces) for m in (plate, pin)])
    assert [bool(x) for x in R.IF[:, 0, 1]] == [False, False, False, False, True, True]


@pytest.mark.parametrize("sections", [24, 64])
def test_fine_thread_overlap_blocks_sideways_only(sections):
    # an M4 screw 0.3 mm into a tapped plate, finely tessellated: out along +z, blocked sideways
    from dspstudio.core.demo import rect, region, ring, stack

    plate = stack([(region(rect(-10, -10, 10, 10), [ring(0, 0, 1.7, sections)]), 0.0, 8.0)])
    screw = stack(
        [
            (region(ring(0, 0, 2.0, sections)), 2.0, 12.0),
            (region(ring(0, 0, 3.5, sections)), 12.0, 15.0),
        ]
    )
    for m in (plate, screw):
        m.apply_scale(1e-3)
    R = relations([part_geometry(m.vertices, m.faces) for m in (plate, screw)])
    assert [bool(x) for x in R.IF[:, 0, 1]] == [False, False, False, False, True, False]
    assert cf_word(R, 0, 1) == "000011000011"
