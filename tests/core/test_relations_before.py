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
