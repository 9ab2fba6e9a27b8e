"""The faster narrow phase gives the matrices of the analysis before it, bit for bit
(data/make_before.py records them with that code: AS1, the demo and a real-CAD corpus file)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dspstudio.core.relations import part_geometry, relations
from tests.core.data.make_before import products

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def recorded():
    return np.load(DATA / "relations_before.npz")


@pytest.fixture(scope="module")
def meshes():
    return products()


@pytest.mark.parametrize("name", ["as1", "demo", "v0_adxl"])
def test_same_matrices_as_before(name, recorded, meshes):
    meshes = meshes[name]
    rel = relations([part_geometry(v, f) for v, f in meshes])
    for m in ("IF", "CF", "CS", "CT"):
        assert np.array_equal(getattr(rel, m), recorded[f"{name}_{m}"]), m


def dense_cell() -> list[tuple[np.ndarray, np.ndarray]]:
    """One bolted cell of benchmarks/bench_relations.py at real-mesh density (circles of 1250
    sections, 25k triangles): tile, block, M6 bolt and nut, whose coincident vertices give the
    clips that collapse to a point (`thin_pairs`)."""
    from dspstudio.core.demo import rect, region, ring, stack

    hole = [ring(15.0, 15.0, 3.0, n=1250)]
    meshes = [
        stack([(region(rect(0, 0, 30, 30), hole), 0.0, 10.0)]),
        stack([(region(rect(5, 5, 25, 25), hole), 10.0, 20.0)]),
        stack([(region(ring(15.0, 15.0, 3.0, n=1250)), -4.0, 20.0),
               (region(ring(15.0, 15.0, 5.0, n=1250)), 20.0, 24.0)]),
        stack([(region(ring(15.0, 15.0, 5.0 / math.cos(math.pi / 6), 6), hole), -4.0, 0.0)]),
    ]
    return [(np.asarray(m.vertices) * 1e-3, np.asarray(m.faces)) for m in meshes]


def test_dense_cell_same_as_before_the_culls():
    """The face-pair culls of issue 14 (thin_pairs, the slab boxes, the in-plane test) give the
    matrices of commit 2bdf558, before them (recorded in data/dense_cell_before.npz), on the
    dense cell, where float-noise clips decide some of them."""
    recorded = np.load(DATA / "dense_cell_before.npz")
    rel = relations([part_geometry(v, f) for v, f in dense_cell()])
    for m in ("IF", "CF", "CS", "CT"):
        assert np.array_equal(getattr(rel, m), recorded[m]), m


def test_faces_exactly_at_the_slab_limits_touch_as_before():
    """A box resting exactly the clearance above another (or sunk exactly the overlap depth
    into it), the pair turned 13 ways: which of them touch and which moves they block is what
    the code before the speed-up said (data/tilted_before.npz), although float noise puts such
    faces on either side of the slab's limits. The culls must compute the heights as the clip
    does; computed another way 9 of these 26 came out otherwise."""
    from dspstudio.core.relations import RelationSettings, contact_moves
    from tests.core.data.make_before import tilted_pairs

    recorded = np.load(DATA / "tilted_before.npz")
    s = RelationSettings()
    for n, (gap, seed, (vk, fk, vi, fi)) in enumerate(tilted_pairs()):
        touching, blk_k, blk_i, _ = contact_moves(part_geometry(vk, fk), part_geometry(vi, fi), s)
        assert touching == recorded["touching"][n], (gap, seed)
        assert np.array_equal(blk_k, recorded["blocked_k"][n]), (gap, seed)
        assert np.array_equal(blk_i, recorded["blocked_i"][n]), (gap, seed)
