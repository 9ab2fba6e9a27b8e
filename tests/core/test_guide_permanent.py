"""The guide says a permanent part stays set in its host (issue 10)."""

import numpy as np
import trimesh

from dspstudio.core.assembly import Assembly, Part
from dspstudio.core.export.guide import guide_steps
from dspstudio.core.plan import Plan, PlanStep


def _part(pid, name, mesh, permanent=False):
    part = Part(name, f"/{name}", np.asarray(mesh.vertices), np.asarray(mesh.faces), id=pid)
    part.labels.permanent = permanent
    return part


def test_a_permanent_part_is_named_in_the_step_of_its_host():
    frame = trimesh.creation.box(extents=[0.06, 0.04, 0.01])
    lid = trimesh.creation.box(extents=[0.06, 0.04, 0.004])
    lid.apply_translation([0, 0, 0.007])
    insert = trimesh.creation.cylinder(radius=0.0025, height=0.004)
    insert.apply_translation([0.02, 0, 0.003])  # in the frame's top face, under the lid
    parts = [_part(1, "frame", frame), _part(2, "lid", lid),
             _part(3, "M3 insert", insert, permanent=True)]
    assembly = Assembly("boxed", parts)
    assert [p.id for p in assembly.active()] == [1, 2]
    plan = Plan([2, 1], [PlanStep(2, "lid", "human"), PlanStep(1, "frame", "human")])
    lid_step, frame_step = guide_steps(assembly, plan)
    assert not any("Permanent" in n for n in lid_step.notes)
    assert any("M3 insert set in frame" in n for n in frame_step.notes)
    assert 3 in lid_step.context  # shown while its host is still there


def test_a_permanent_part_is_listed_at_the_host_analyze_merged_it_into():
    # a release sleeve set in a collet set in a frame (turtleneck's collets): the sleeve's box
    # also touches the larger lid above, which the guess by size would take; the analysis'
    # record (set_in, by name) is followed to the frame, a body of its own
    frame = trimesh.creation.box(extents=[0.05, 0.04, 0.01])
    lid = trimesh.creation.box(extents=[0.10, 0.08, 0.004])
    lid.apply_translation([0, 0, 0.007])
    collet = trimesh.creation.cylinder(radius=0.004, height=0.008)
    collet.apply_translation([0.01, 0, 0.001])
    sleeve = trimesh.creation.cylinder(radius=0.002, height=0.006)
    sleeve.apply_translation([0.01, 0, 0.003])  # its top reaches the lid's underside
    parts = [_part(1, "Frame", frame), _part(2, "lid", lid),
             _part(3, "Collet Body", collet, permanent=True),
             _part(4, "Plunger", sleeve, permanent=True)]
    assembly = Assembly("collets", parts)
    plan = Plan([2, 1], [PlanStep(2, "lid", "human"), PlanStep(1, "Frame", "human")])
    lid_step, frame_step = guide_steps(assembly, plan)
    assert any("Plunger" in n for n in lid_step.notes)  # the guess by size: the lid
    lid_step, frame_step = guide_steps(assembly, plan,
                                       set_in={"Plunger": "Collet Body", "Collet Body": "Frame"})
    assert not any("Permanent" in n for n in lid_step.notes)
    assert any("Collet Body, Plunger set in Frame" in n for n in frame_step.notes)
