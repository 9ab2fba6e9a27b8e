"""The faster narrow phase gives the matrices of the analysis before it, bit for bit
(data/make_before.py records them with that code: AS1, the demo and a real-CAD corpus file)."""

from __future__ import annotations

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
