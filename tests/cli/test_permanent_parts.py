"""A permanent part (a heat-set insert) moves with its host: a screw in the insert is a screw in
the host, so it touches the host and the plan takes the screw out before the host."""

from __future__ import annotations

import json

import numpy as np
import trimesh

from dspstudio.core.assembly import Assembly, Labels, Part, bodies
from dspstudio.pipeline.product import import_assembly


def part(name: str, mesh: trimesh.Trimesh, task: str = "graspable", **flags) -> Part:
    source = {"task": "operator", **{f: "operator" for f in flags}}
    return Part(name, name, np.asarray(mesh.vertices) * 1e-3, np.asarray(mesh.faces),
                labels=Labels(task=task, source=source, **flags))


def insert_product() -> Assembly:
    """A 40 x 40 x 10 mm block with a bore, an insert in it standing 1 mm proud, an M3 screw in
    the insert whose head rests on the insert only."""
    block = trimesh.creation.box((40, 40, 10))  # z from -5 to 5
    insert = trimesh.creation.annulus(r_min=1.5, r_max=2.5, height=7, sections=32)
    insert.apply_translation((0, 0, 5 + 1 - 3.5))  # top at z = 6
    shank = trimesh.creation.cylinder(radius=1.5, height=6, sections=32)
    shank.apply_translation((0, 0, 6 - 3))
    head = trimesh.creation.cylinder(radius=2.5, height=2, sections=32)
    head.apply_translation((0, 0, 7))
    screw = trimesh.util.concatenate([shank, head])
    return Assembly("inserted", [
        part("block", block, base=True),
        part("insert", insert, permanent=True),
        part("screw", screw, task="screw"),
    ])


def test_a_permanent_insert_is_merged_into_its_host():
    active, vertices, faces, hosts = bodies(insert_product())
    assert [p.name for p in active] == ["block", "screw"]
    assert hosts == {"insert": "block"}
    assert len(faces[0]) == 12 + len(insert_product().parts[1].faces)


def test_a_screw_in_an_insert_touches_the_host(cli, projects):
    import_assembly(insert_product(), projects_dir=projects)
    cli("analyze", "-p", "inserted", "--workers", "1")
    data = json.loads(cli("matrices", "-p", "inserted", "--json").output)
    assert data["names"] == ["block", "screw"]
    assert data["ct"][0][1] == 1  # through the insert, which moves with the block
    out = cli("plan", "-p", "inserted", "--generations", "5", "--iterations", "1",
              "--population", "8", "--json")
    plan = json.loads(out.output)
    assert plan["available"] and [s["name"] for s in plan["steps"]] == ["screw", "block"]
