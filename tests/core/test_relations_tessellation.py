"""Tolerances from the meshes themselves: facet overlaps of tessellated curved surfaces never
block, genuine blocks still do (METHOD section 2).

Every case is a generated pair: a plate (or block) with a hole and a part in it, each circle a
regular polygon of its own segment count and phase, optionally with a twisted tessellation
(each ring turned a little more than the one below, so the side facets lean along the axis as
some exporters write them). Vertices always lie on the true circles: the surfaces are the same,
only their tessellations differ.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely.geometry as sg

from dspstudio.core.demo import rect, region, stack
from dspstudio.core.relations import (
    DIRECTIONS,
    RelationSettings,
    chord_errors,
    part_geometry,
    relations,
    tolerances,
)


def circle(r: float, n: int, phase: float = 0.0) -> np.ndarray:
    """(n, 2) float: a regular n-gon of circumradius r (mm), first vertex at `phase` radians."""
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def d_shape(r: float, n: int, flat: float) -> np.ndarray:
    """A circle of radius r (n segments) cut by the chord y = r - flat: a D-shaft's section."""
    d = sg.Polygon(circle(r, n)).intersection(sg.box(-2 * r, -2 * r, 2 * r, r - flat))
    return np.asarray(d.exterior.coords)[:-1]


def solid(layers, twist: float = 0.0, segments: int = 24):
    """A stack of layers (mm) twisted by `twist` segments over 10 mm, scaled to metres."""
    m = stack(layers)
    if twist:
        v = m.vertices.copy()
        a = twist * 2 * np.pi / segments / 10.0 * v[:, 2]
        c, s = np.cos(a), np.sin(a)
        m.vertices = np.column_stack(
            [c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]]
        )
    m.apply_scale(1e-3)
    return m


def plate_with_hole(r, n, z0=0.0, z1=10.0, blind=None, twist=0.0):
    w = 2 * r + 20
    sq = rect(-w / 2, -w / 2, w / 2, w / 2)
    if blind is None:
        return solid([(region(sq, [circle(r, n)]), z0, z1)], twist, n)
    return solid([(region(sq), z0, blind), (region(sq, [circle(r, n)]), blind, z1)], twist, n)


def word(R, j, i, k) -> str:
    return "".join("1" if x else "0" for x in R[j][:, i, k])


def IF(parts, settings=None):
    R = relations([part_geometry(m.vertices, m.faces, settings) for m in parts], settings)
    return "".join("1" if x else "0" for x in R.IF[:, 0, 1]), R


CASES = [
    (r, nb, nh, phase, gap)
    for r in (1.0, 3.0, 6.0, 12.0, 30.0)
    for nb, nh in ((12, 12), (24, 26), (26, 24), (17, 23), (64, 12), (12, 64), (48, 64), (64, 64))
    for phase in (0.0, 0.37)
    for gap in (0.0, 0.1)
]


@pytest.mark.parametrize("r,nb,nh,phase,gap", CASES)
def test_boss_in_hole_leaves_along_its_axis_only(r, nb, nh, phase, gap):
    # a boss on a flange, in a through hole: out +z, blocked sideways and -z (the flange)
    plate = plate_with_hole(r + gap, nh)
    boss = solid(
        [(region(circle(r, nb, phase)), -3.0, 10.0), (region(circle(r + 5, nb, phase)), 10.0, 13.0)]
    )
    got, R = IF([plate, boss])
    assert got == "000010"
    cf = word([R.CF], 0, 0, 1)
    assert cf[4:6] == "10" and cf[10:] == "11"  # slides out, turns about its axis
    if gap == 0:
        assert cf[:4] == "0000" and R.CT[0, 1]  # line to line: every sideways move pushes in


@pytest.mark.parametrize("r,nb,nh,phase,gap", CASES[::3])
def test_shaft_through_bore_and_pin_in_blind_hole(r, nb, nh, phase, gap):
    plate = plate_with_hole(r + gap, nh)
    shaft = solid([(region(circle(r, nb, phase)), -5.0, 15.0)])
    assert IF([plate, shaft])[0] == "000011"
    # a pin in a blind hole: out of the open end only, not sideways nor into the blind end
    block = plate_with_hole(r + gap, nh, blind=4.0)
    pin = solid([(region(circle(r, nb, phase)), 4.0, 14.0)])
    assert IF([block, pin])[0] == "000010"


@pytest.mark.parametrize("r,nb,nh", [(3.0, 24, 26), (6.0, 24, 26), (12.0, 26, 24), (30.0, 64, 48)])
@pytest.mark.parametrize("tb,th", [(0.5, 0.0), (0.0, 0.5), (0.5, -0.5)])
def test_twisted_tessellations_slide_out(r, nb, nh, tb, th):
    # side facets leaning along the axis poke into each other along most of the fit
    plate = plate_with_hole(r, nh, twist=th)
    boss = solid(
        [(region(circle(r, nb, 0.1)), -3.0, 10.0), (region(circle(r + 5, nb, 0.1)), 10.0, 13.0)],
        tb,
        nb,
    )
    got, R = IF([plate, boss])
    assert got == "000010"
    assert word([R.CF], 0, 0, 1) == "000010000011"


def test_fixed_tolerances_alone_deadlock_a_twisted_boss():
    # the analysis before per-mesh tolerances (kept behind the switch): the Ø12 boss as a
    # twisted 24-gon in a 26-gon hole is stuck in every direction
    plate = plate_with_hole(6.0, 26)
    boss = solid(
        [(region(circle(6.0, 24, 0.1)), -3.0, 10.0), (region(circle(11.0, 24, 0.1)), 10.0, 13.0)],
        0.5,
        24,
    )
    assert IF([plate, boss], RelationSettings(mesh_tolerance=False))[0] == "000000"
    assert IF([plate, boss])[0] == "000010"


@pytest.mark.parametrize("n", [12, 24, 64])
def test_d_shaft_in_round_bore(n):
    plate = plate_with_hole(4.0, n)
    shaft = solid([(region(d_shape(4.0, n + 2, 0.8)), -5.0, 15.0)])
    assert IF([plate, shaft])[0] == "000011"


def test_chord_error_is_the_sagitta():
    for r, n in ((1.0, 12), (6.0, 24), (30.0, 64), (30.0, 12)):
        m = solid([(region(circle(r, n)), 0.0, 10.0)])
        g = part_geometry(m.vertices, m.faces)
        want = r * (1 - np.cos(np.pi / n)) * 1e-3
        assert g.chord.max() == pytest.approx(want, rel=1e-6)
    box = solid([(region(rect(0, 0, 10, 10)), 0.0, 10.0)])
    g = part_geometry(box.vertices, box.faces)
    assert not g.chord.any()  # flat faces are exact
    t = tolerances([g, part_geometry(m.vertices, m.faces)])
    assert t["pair_tolerance"][0, 1] == 0.0  # an overlap with a flat face is real
    assert chord_errors(np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3), int), 50).size == 0


def test_genuine_blocks_still_block():
    coarse = 12
    # a pin in a coarse bore with a wall 0.5 mm above its end: +z blocked by the wall
    plate = plate_with_hole(6.0, coarse)
    pin = solid([(region(circle(6.0, 26)), -5.0, 12.0)])
    wall = solid([(region(rect(-20, -20, 20, 20)), 12.5, 15.0)])
    R = relations([part_geometry(m.vertices, m.faces) for m in (plate, pin, wall)])
    assert not R.IF[DIRECTIONS.index("+z"), 2, 1]
    assert R.IF[DIRECTIONS.index("-z"), 2, 1]
    # a bolt whose head sits on the plate: it cannot go deeper (-z)
    bolt = solid(
        [(region(circle(6.0, 26)), -5.0, 10.0), (region(circle(10.0, 26, 0.2)), 10.0, 14.0)]
    )
    got, _ = IF([plate, bolt])
    assert got == "000010"


@pytest.mark.parametrize("n", [24, 64])
@pytest.mark.parametrize("overlap", [0.2, 0.3, 0.6])
def test_press_fit_and_thread_follow_the_overlap_rule(n, overlap):
    # a pin 0.3 mm radially into its hole (press fit), and a screw 0.2-0.6 mm into its tapped
    # hole: the same answers as the fixed tolerances gave, out along the axis, blocked sideways
    plate = plate_with_hole(3.0 - overlap, n, z1=8.0)
    pin = solid([(region(circle(3.0, n)), 2.0, 12.0), (region(circle(5.0, n)), 12.0, 15.0)])
    new, R = IF([plate, pin])
    old, R0 = IF([plate, pin], RelationSettings(mesh_tolerance=False))
    assert new == old == "000010"
    assert (R.CF == R0.CF).all()
    # pushed deeper from a shallow start (tip 0.5 mm into the plate): the overlap grows, blocked
    shallow = solid([(region(circle(3.0, n)), 7.5, 12.0), (region(circle(5.0, n)), 12.0, 15.0)])
    new, _ = IF([plate, shallow])
    old, _ = IF([plate, shallow], RelationSettings(mesh_tolerance=False))
    assert new == old and new[DIRECTIONS.index("-z")] == "0"


def test_mesh_tolerance_switch_is_stored_in_settings():
    s = replace(RelationSettings(), mesh_tolerance=False)
    assert s.as_dict()["mesh_tolerance"] is False
    assert RelationSettings().as_dict()["chord_angle"] == 50.0


def test_fan_centres_give_the_corner_normals_of_every_pair():
    """A finely tessellated cylinder (fan caps of 300 faces at one vertex): the grouped normals
    at the fan centres equal the all-pairs ones."""
    import trimesh

    import dspstudio.core.relations as rel

    m = trimesh.creation.cylinder(radius=0.004, height=0.02, sections=300)
    fast = rel.part_geometry(m.vertices, m.faces).corner_normal
    saved = rel.FAN_DEGREE
    try:
        rel.FAN_DEGREE = 10**9  # every pair everywhere
        slow = rel.part_geometry(m.vertices, m.faces).corner_normal
    finally:
        rel.FAN_DEGREE = saved
    assert np.allclose(fast, slow, atol=1e-12)
