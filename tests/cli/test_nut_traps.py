"""Nuts held in pockets (nut traps of printed and laser-cut parts), generated: a block with a
hex pocket, a plate screwed onto it through a clearance hole into the trapped nut. The nut
cannot be turned, so the screw turns out of it head first and leaves first; the nut then
leaves through the pocket's open side (a slot), or the way it went in once the plate is off
(a pocket open towards the head), and the product is available with default labels."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from shapely.geometry import Point, Polygon
from shapely.geometry import box as rect

from dspstudio.core.assembly import Assembly, Part
from dspstudio.pipeline.product import import_assembly

NUTS = {2.0: (4.0, 1.6), 2.5: (5.0, 2.0), 3.0: (5.5, 2.4), 4.0: (7.0, 3.2), 5.0: (8.0, 4.0)}


def hexagon(across_flats: float) -> Polygon:
    r = across_flats / np.sqrt(3)  # circumradius
    return Polygon([(r * np.cos(a), r * np.sin(a)) for a in np.radians(np.arange(0, 360, 60))])


def layer(shape, z0: float, z1: float) -> trimesh.Trimesh:
    mesh = trimesh.creation.extrude_polygon(shape, z1 - z0)
    mesh.apply_translation([0, 0, z0])
    return mesh


def nut_trap(d: float, kind: str, axis: int = 2) -> Assembly:
    """An M`d` screw through a plate into a nut trapped in a block (mm sizes, metres out).

    kind "slot": the pocket opens sideways (+x) at the nut's height, the nut slid in from the
    side; "pocket": a hex pocket open towards the plate, the nut dropped in from above;
    "closed": the nut printed into the block, no way out. The screw points along -z (tip
    down), then the whole turned to lay the axis along `axis`."""
    s, m = NUTS[d]
    w = 6 * s  # block width
    hole = Point(0, 0).buffer(d / 2 * 1.1, 32)  # clearance hole
    nut_z0, nut_z1 = 6.0, 6.0 + m
    gap = 0.2  # the pocket's clearance around the nut, as printed or cut parts have
    pocket_top = nut_z1 + gap
    block_top = nut_z1 if kind == "pocket" else pocket_top + 4.0
    square = rect(-w / 2, -w / 2, w / 2, w / 2)
    pieces = [layer(square, 0.0, nut_z0)]  # solid below the nut: its way off the tip, blocked
    if kind == "slot":
        channel = rect(0, -s / 2 - gap, w / 2, s / 2 + gap).union(hexagon(s + 2 * gap))
        pieces += [layer(square.difference(channel), nut_z0, pocket_top),
                   layer(square.difference(hole), pocket_top, block_top)]
    elif kind == "closed":  # the nut set in while printing: no way out of the block at all
        pieces += [layer(square.difference(hexagon(s + 2 * gap)), nut_z0, pocket_top),
                   layer(square.difference(hole), pocket_top, block_top)]
    else:
        pieces += [layer(square.difference(hexagon(s + 2 * gap)), nut_z0, nut_z1)]
    block = trimesh.util.concatenate(pieces)
    nut = layer(hexagon(s).difference(Point(0, 0).buffer(d / 2, 32)), nut_z0, nut_z1)
    plate = layer(square.difference(hole), block_top, block_top + 3.0)
    length = block_top + 3.0 - nut_z0 - 0.2  # the tip just above the block's floor
    shank = layer(Point(0, 0).buffer(d / 2, 32), block_top + 3.0 - length, block_top + 3.0)
    head = layer(Point(0, 0).buffer(0.8 * d, 32), block_top + 3.0, block_top + 3.0 + d)
    screw = trimesh.util.concatenate([shank, head])
    turn = np.eye(4)
    if axis == 0:
        turn = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])
    elif axis == 1:
        turn = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])
    parts = []
    name_size = f"{d:g}".replace(".", "_")
    for name, mesh in ((f"Block {kind}", block), ("Cover Plate", plate),
                       (f"M{name_size} Hex Nut", nut), (f"M{name_size}x{length:.0f} SHCS", screw)):
        mesh = mesh.copy()
        mesh.apply_transform(turn)
        mesh.apply_scale(0.001)
        parts.append(Part(name, f"/{name}", np.asarray(mesh.vertices), np.asarray(mesh.faces)))
    return Assembly(name=f"trap_{kind}_{name_size}_{'xyz'[axis]}", parts=parts)


CASES = ([(d, kind, 2) for d in (2.0, 3.0, 4.0, 5.0) for kind in ("slot", "pocket")]
         + [(3.0, kind, axis) for axis in (0, 1) for kind in ("slot", "pocket")])


@pytest.mark.slow
@pytest.mark.parametrize("d, kind, axis", CASES, ids=lambda v: str(v))
def test_a_screw_into_a_trapped_nut_comes_out_first(cli, projects, d, kind, axis):
    assembly = nut_trap(d, kind, axis)
    name = import_assembly(assembly, projects_dir=projects).name
    cli("analyze", "-p", name, "--workers", "1")
    joints = json.loads(cli("joints", "-p", name, "--json").stdout)
    nut = next(j for j in joints if j["kind"] == "nut")
    assert nut["captive"] and nut["pocket_name"] == f"Block {kind}", joints
    plan = json.loads(cli("plan", "-p", name, "--generations", "20", "--iterations", "1",
                          "--population", "20", "--json", ok=False).stdout)  # fmt: skip
    assert plan["available"], plan.get("explanation")
    order = plan["names"]
    screw = next(n for n in order if n.endswith("SHCS"))
    assert order.index(screw) < order.index(nut["other_name"])  # the screw before its nut
    assert order[-1] == f"Block {kind}"


@pytest.mark.slow
def test_a_nut_printed_into_its_block_stays_in_it_and_the_screw_turns_out(cli, projects):
    name = import_assembly(nut_trap(3.0, "closed"), projects_dir=projects).name
    out = " ".join(cli("analyze", "-p", name, "--workers", "1").output.split())
    assert "'M3 Hex Nut' is held in 'Block closed'" in out
    plan = json.loads(cli("plan", "-p", name, "--generations", "20", "--iterations", "1",
                          "--population", "20", "--json", ok=False).stdout)  # fmt: skip
    assert plan["available"], plan.get("explanation")
    assert "M3 Hex Nut" not in plan["names"]  # set in the block for good
    assert plan["names"].index("M3x9 SHCS") < plan["names"].index("Cover Plate")
