"""The demo product: part count, labels, closed solids, designed overlaps, clamped fastenings."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from dspstudio.core.demo import DESIGNED_OVERLAPS, build_demo
from dspstudio.core.fcl_mesh import mesh_object
from dspstudio.core.relations import DIRECTIONS, part_geometry, relations

SHRINK = 0.05e-3  # metres each surface moves inward: touching pairs part, 0.3 mm overlaps stay


@pytest.fixture(scope="module")
def demo():
    return build_demo()


def test_part_count_and_names(demo):
    assert demo.name == "demo"
    assert len(demo.parts) >= 25
    names = [p.name for p in demo.parts]
    assert len(set(names)) == len(names)
    words = {w for n in names for w in n.lower().split("_")}
    for w in ("base", "manual", "value", "flexible", "ignore", "screw", "nut", "bolt", "plate"):
        assert w in words
    assert sum("ignore" in n for n in names) == 5
    assert all(p.path == f"demo/{p.name}" for p in demo.parts)
    assert {"m3", "m4"} <= words


def test_closed_positive_solids_in_metres(demo):
    for p in demo.parts:
        m = p.mesh
        assert m.is_watertight, p.name
        assert m.is_winding_consistent, p.name
        assert m.volume > 0, p.name
    lo = np.min([p.bbox[0] for p in demo.parts], axis=0)
    hi = np.max([p.bbox[1] for p in demo.parts], axis=0)
    assert np.allclose(hi - lo, [0.220, 0.100, 0.084])


def _shrunk(p):
    m = p.mesh
    return mesh_object(m.vertices - SHRINK * m.vertex_normals, m.faces)


def test_only_designed_overlaps(demo):
    objs = [_shrunk(p) for p in demo.parts]
    found = set()
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            if fcl.collide(objs[a], objs[b], fcl.CollisionRequest(), fcl.CollisionResult()):
                found.add(frozenset((demo.parts[a].name[:3], demo.parts[b].name[:3])))
    assert found == {frozenset(p) for p in DESIGNED_OVERLAPS}
    assert len(found) >= 2


def _inside(mesh, point) -> bool:
    """Parity of crossings of a generic ray from point with the mesh (Moller-Trumbore)."""
    d = np.array([0.5773, 0.3123, 0.7543])
    tri = mesh.vertices[mesh.faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(d, e2)
    a = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(a) > 1e-18
    f = 1.0 / np.where(ok, a, 1.0)
    s = point - tri[:, 0]
    u = f * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = f * (q @ d)
    t = f * np.einsum("ij,ij->i", e2, q)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return bool(hit.sum() % 2)


def test_no_part_inside_another(demo):
    # a part wholly inside another would not show as a surface crossing above
    for p in demo.parts:
        m = p.mesh
        point = m.vertices[0] - 1e-5 * m.vertex_normals[0]
        assert _inside(m, point), p.name
        for q in demo.parts:
            if q is not p and np.all(p.bbox[0] >= q.bbox[0]) and np.all(p.bbox[1] <= q.bbox[1]):
                assert not _inside(q.mesh, point), (p.name, q.name)


@pytest.mark.parametrize(
    "screw, part, z",
    [("P21", "P07", 0.018), ("P13", "P04", 0.014), ("P17", "P02", 0.016)],
)
def test_screw_in_hole_shares_vertices(demo, screw, part, z):
    # a screw shank and the clearance hole it passes through (housing flange, motor flange, panel
    # foot) coincide exactly where the head sits
    by = {p.name[:3]: p for p in demo.parts}
    screw_v, part_v = by[screw].vertices, by[part].vertices
    on_face = screw_v[np.isclose(screw_v[:, 2], z)]
    shared = (on_face[:, None, :] == part_v[None, :, :]).all(axis=2).any(axis=1)
    assert shared.sum() >= 24


# Each fastened part: (fasteners, parts it is held against, way the fasteners come out).
CLAMPS = {
    "P04": (("P13", "P14", "P15", "P16"), ("P01",), "+z"),  # motor flange, M3 from above
    "P02": (("P17", "P18"), ("P01",), "+z"),  # side panel foot tabs, M4 from above
    "P03": (("P19", "P20"), ("P01",), "+z"),
    "P07": (("P21", "P22", "P23", "P24"), ("P01",), "+z"),  # housing flange
    "P09": (("P25",), ("P08",), "+z"),  # output pulley web on the shaft end
    "P10": (("P12",), ("P11", "P01"), "+z"),  # idler under the nut on its bolt
}


@pytest.fixture(scope="module")
def demo_relations(demo):
    parts = [p for p in demo.parts if "ignore" not in p.name]
    R = relations([part_geometry(p.vertices, p.faces) for p in parts])
    return {p.name[:3]: j for j, p in enumerate(parts)}, R


@pytest.mark.parametrize("part", sorted(CLAMPS))
def test_fastened_parts_are_clamped_by_their_fasteners(demo_relations, part):
    # no fastened part can leave in any direction while its fasteners are in, and each fastener
    # itself slides out of what it holds along its way out: the fastener comes out first
    ix, R = demo_relations
    fasteners, holders, out = CLAMPS[part]
    k = ix[part]
    for j, d in enumerate(DIRECTIONS):
        assert not all(R.IF[j, ix[i], k] for i in fasteners + holders), (part, d)
    o = DIRECTIONS.index(out)
    for f in fasteners:
        assert not R.IF[o, ix[f], k], (f, part)
        assert all(R.IF[o, ix[i], ix[f]] for i in (part, *holders)), f
    # with its fasteners out, the part is free along their way out from what it is held against
    assert all(R.IF[o, ix[i], k] for i in holders), part
