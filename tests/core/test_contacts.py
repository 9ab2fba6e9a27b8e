"""The cup on real plates: faces with holes, narrow faces, and planes the tessellation splits."""

from __future__ import annotations

import numpy as np
import pytest
import shapely.geometry as g
import trimesh

from dspstudio.core.assembly import Labels, Part
from dspstudio.core.robot.contacts import suction_contacts
from dspstudio.core.robot.settings import RobotSettings
from dspstudio.core.robot.tools import DEFAULT_TOOLS, flat_patches

CUP = DEFAULT_TOOLS["E7"]


def plate(outline: g.Polygon, holes: list[tuple[float, float, float]], thick: float = 0.003,
          turn: np.ndarray | None = None) -> tuple[Part, g.Polygon]:
    """A printed or cut plate: an outline with round through holes (x, y, radius), extruded;
    its top face as a shapely polygon (the product frame before `turn`)."""
    top = outline
    for x, y, rad in holes:
        top = top.difference(g.Point(x, y).buffer(rad, 32))
    m = trimesh.creation.extrude_polygon(top, thick)
    if turn is not None:
        m.apply_transform(turn)
    return Part("plate", "plate", np.asarray(m.vertices), np.asarray(m.faces),
                labels=Labels(task="plate")), top


def cups_on_top(part: Part, top: g.Polygon, turn: np.ndarray | None = None) -> list[g.Polygon]:
    """The footprint of each contact's cup on the plate's top or bottom face (the same outline),
    in the plate's own frame; asserts each presses onto its face."""
    c = suction_contacts(part, CUP, np.random.default_rng(0))
    inv = np.linalg.inv(turn) if turn is not None else np.eye(4)
    out = []
    for T in c.T:
        T = inv @ T
        assert abs(T[2, 2]) == pytest.approx(1.0)  # square onto a face
        # on the top pressing down, or on the bottom pressing up (0.5 mm off the face)
        assert T[2, 3] == pytest.approx(0.003 if T[2, 2] < 0 else 0.0, abs=1e-3)
        out.append(g.Point(T[0, 3], T[1, 3]).buffer(CUP.cup_diameter / 2, 32))
    return out


def test_a_narrow_plate_with_screw_holes_takes_the_cup_between_them():
    # a lid 64 x 32 mm with four M3 clearance holes 4 mm from its corners: a 30 mm cup fits
    # only along the middle, between the holes (random points on the face rarely find it)
    holes = [(x, y, 0.0017) for x in (0.004, 0.060) for y in (0.004, 0.028)]
    part, top = plate(g.box(0, 0, 0.064, 0.032), holes)
    cups = cups_on_top(part, top)
    assert cups
    for cup in cups:  # the whole cup on the face: no hole under it, not over the edge
        assert top.buffer(1e-6).contains(cup.buffer(-1e-4))


def test_the_cup_keeps_off_a_central_hole_and_works_on_a_turned_plate():
    holes = [(0.040, 0.025, 0.010)]  # a 20 mm hole in the middle of an 80 x 50 plate
    turn = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])
    part, top = plate(g.box(0, 0, 0.080, 0.050), holes, turn=turn)
    cups = cups_on_top(part, top, turn)
    assert len(cups) >= 3
    hole = g.Point(0.040, 0.025).buffer(0.010)
    assert all(not cup.buffer(-1e-4).intersects(hole) for cup in cups)


def test_a_plate_too_narrow_for_the_cup_has_no_cup_contact():
    part, _ = plate(g.box(0, 0, 0.060, 0.028), [])
    assert len(suction_contacts(part, CUP, np.random.default_rng(0))) == 0


def test_a_plane_on_a_rounding_boundary_is_one_patch():
    # the top at 1.5 offset tolerances: its triangles round to two plane groups; the patch is
    # the whole face all the same (its area, and so whether the cup is chosen)
    s = RobotSettings()
    z = 1.5 * s.flat_offset_tol
    m = trimesh.creation.box([0.06, 0.04, z])
    m.apply_translation([0, 0, z / 2])
    m = m.subdivide().subdivide()
    v = np.asarray(m.vertices).copy()
    top = np.isclose(v[:, 2], z)
    v[top, 2] += np.where(np.arange(top.sum()) % 2, 1e-9, -1e-9)  # the two sides of the boundary
    part = Part("p", "p", v, np.asarray(m.faces), labels=Labels(task="plate"))
    area, _, normal, _, _ = flat_patches(part, s, 1)[0]
    assert area == pytest.approx(0.06 * 0.04, rel=1e-6) and abs(normal[2]) == pytest.approx(1)


def test_a_driver_sits_on_the_axis_its_joint_turns_out_along():
    # a thread-forming screw whose head's recess tilts its bounding box: the joint analyze
    # found (out along +z) puts the driver square on the head, coaxial, pressing down
    from dspstudio.core.joints import Joint
    from dspstudio.core.robot.contacts import wrench_contacts
    from dspstudio.core.robot.feasibility import fastener_outs

    shank = trimesh.creation.cylinder(radius=0.0011, height=0.0065, sections=24)
    shank.apply_translation([0, 0, -0.00325])
    head = trimesh.creation.cylinder(radius=0.002, height=0.0015, sections=24)
    head.apply_translation([0, 0, 0.00075])
    notch = trimesh.creation.box([0.0035, 0.0006, 0.0006])  # a slot off the axis: the box tilts
    notch.apply_translation([0.0004, 0.0012, 0.0017])
    m = trimesh.util.concatenate([shank, head, notch])
    m.apply_translation([0.01, 0.02, 0.29])
    screw = Part("ST2.2 x 6.5", "s", np.asarray(m.vertices), np.asarray(m.faces),
                 labels=Labels(task="screw"))
    wood = Part("board", "b", np.zeros((3, 3)), np.zeros((1, 3), int), labels=Labels())
    outs = fastener_outs([Joint("hole", 0, 1, 2, +1, -1)], [screw, wood])
    assert outs == {0: 4}  # +z: the way out towards the head
    s = RobotSettings()
    c = wrench_contacts(screw, DEFAULT_TOOLS["E4"], s, np.array([0.0, 0.0, 1.0]))
    assert len(c) == s.wrench_samples
    top = float(m.vertices[:, 2].max())
    for T in c.T:
        assert T[:3, 2] == pytest.approx([0, 0, -1])  # the bit along the axis, into the head
        assert T[:2, 3] == pytest.approx([0.01, 0.02], abs=2e-4)  # on the shank's axis
        assert T[2, 3] == pytest.approx(top - s.wrench_engagement, abs=1e-9)
    # a nut leaves by its joint's side: the socket comes from that side only
    nut = Part("nut", "n", np.asarray(m.vertices), np.asarray(m.faces), labels=Labels(task="nut"))
    assert fastener_outs([Joint("nut", 1, 0, 0, +1, -1)], [nut, wood]) == {0: 1}
