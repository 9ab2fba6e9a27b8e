"""Tool library and METHOD's tool rules on small synthetic parts and on AS1."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dspstudio.core.assembly import Labels, Part
from dspstudio.core.robot.tools import (
    DEFAULT_TOOLS,
    assign_tool,
    flat_patch,
    screw_geometry,
    tool_primitives,
)
from dspstudio.errors import DspError
from tests.conftest import ASSEMBLIES  # honours DSP_SHARED


def _part(mesh: trimesh.Trimesh, task: str, name: str = "p", **kw) -> Part:
    return Part(
        name,
        name,
        np.asarray(mesh.vertices),
        np.asarray(mesh.faces),
        labels=Labels(task=task, **kw),
    )


def _screw(d: float, head: float, length: float, head_h: float) -> trimesh.Trimesh:
    shank = trimesh.creation.cylinder(radius=d / 2, height=length, sections=32)
    shank.apply_translation([0, 0, -length / 2])
    cap = trimesh.creation.cylinder(radius=head / 2, height=head_h, sections=32)
    cap.apply_translation([0, 0, head_h / 2])
    m = trimesh.util.concatenate([shank, cap])
    m.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 1, 0]))
    return m


@pytest.mark.parametrize(
    ("d", "head", "tool"),
    [
        (0.003, 0.0055, "E4"),
        (0.004, 0.007, "E5"),
        (0.006, 0.010, "E6"),
        (0.010, 0.016, "E3"),
    ],
)
def test_screw_thread_picks_wrench(d: float, head: float, tool: str) -> None:
    p = _part(_screw(d, head, 0.02, 0.004), "screw")
    g = screw_geometry(p)
    assert g.thread == pytest.approx(d, rel=0.03)
    assert g.head == pytest.approx(head, rel=0.03)
    # the axis points from the head into the shank
    tip = p.vertices @ g.axis
    assert (g.head_point @ g.axis) == pytest.approx(tip.min(), abs=1e-6)
    assert assign_tool(p).tool == tool


def test_nut_socket_by_size() -> None:
    nut10 = trimesh.creation.cylinder(radius=0.005 / np.cos(np.pi / 6), height=0.005, sections=6)
    assert assign_tool(_part(nut10, "nut")).tool == "E6"
    nut17 = trimesh.creation.cylinder(radius=0.0085 / np.cos(np.pi / 6), height=0.008, sections=6)
    c = assign_tool(_part(nut17, "nut"))
    assert c.tool == "E3" and "no socket" in c.reason


def test_plate_suction_and_gripper_widths() -> None:
    plate = trimesh.creation.box([0.1, 0.08, 0.003])
    area, span, normal, _ = flat_patch(_part(plate, "plate"))
    assert area == pytest.approx(0.008, rel=1e-6) and span == pytest.approx(0.08, rel=0.05)
    assert abs(normal[2]) == pytest.approx(1.0)
    assert assign_tool(_part(plate, "plate")).tool == "E7"
    assert assign_tool(_part(trimesh.creation.box([0.03, 0.04, 0.05]), "graspable")).tool == "E2"
    assert assign_tool(_part(trimesh.creation.box([0.07, 0.09, 0.1]), "graspable")).tool == "E1"
    rod = trimesh.creation.cylinder(radius=0.005, height=0.2)
    assert assign_tool(_part(rod, "graspable")).tool == "E3"
    wide = trimesh.creation.box([0.2, 0.2, 0.15])
    assert assign_tool(_part(wide, "graspable")).tool == "E7"
    narrow_plate = trimesh.creation.box([0.02, 0.1, 0.004])
    c = assign_tool(_part(narrow_plate, "plate"))
    assert c.tool == "E2" and "cup" in c.reason


def test_override_and_manual() -> None:
    box = trimesh.creation.box([0.03, 0.04, 0.05])
    assert assign_tool(_part(box, "manual")).tool == "human"
    c = assign_tool(_part(box, "graspable", tool="e5"))
    assert (c.tool, c.reason) == ("E5", "operator override")
    with pytest.raises(DspError, match="E9"):
        assign_tool(_part(box, "graspable", tool="E9"))


def test_primitives_real_dimensions() -> None:
    prims = tool_primitives(DEFAULT_TOOLS["E1"], opening=0.04)
    fingers = [p for p in prims if p.size[2] == DEFAULT_TOOLS["E1"].finger_length]
    gap = abs(fingers[0].T[0, 3] - fingers[1].T[0, 3]) - DEFAULT_TOOLS["E1"].finger_thickness
    assert gap == pytest.approx(0.04)
    for t in DEFAULT_TOOLS.values():
        zmin = min(
            p.T[2, 3] - (p.size[2] if p.kind in ("box", "tube") else p.size[1]) / 2
            for p in tool_primitives(t)
        )
        assert zmin == pytest.approx(-t.tcp_length)


def test_as1_tools() -> None:
    scene = trimesh.load(ASSEMBLIES / "as1-oc-214.stp")
    T, g = scene.graph["bolt_1"]
    m = scene.geometry[g].copy()
    m.apply_transform(T)
    m.merge_vertices()
    g = screw_geometry(_part(m, "bolt"))
    assert g.thread == pytest.approx(0.010, abs=0.0005)  # an M10 bolt
    assert assign_tool(_part(m, "bolt")).tool == "E3"
