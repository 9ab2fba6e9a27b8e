"""`analyze` on every shared CAD file (default labels) raises no floating-point warning:
degenerate faces, zero-length normals and empty overlaps are handled where they arise."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from dspstudio.core.cad import load_cad
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store
from tests.conftest import ASSEMBLIES

SHARED = sorted([*ASSEMBLIES.glob("*.stp"), *(ASSEMBLIES / "corpus").glob("*.st*p")])


@pytest.mark.slow
@pytest.mark.parametrize("path", SHARED, ids=lambda p: p.stem)
def test_analyze_of_a_shared_file_warns_nothing(projects, path):
    assembly = load_cad(path)
    import_assembly(assembly, projects_dir=projects)
    with Store.open(assembly.name, projects) as store, warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # numpy's divide, invalid, overflow
        with np.errstate(all="raise"):
            summary = analyze(store, workers=1)
    assert summary is not None


def test_corners_of_degenerate_faces_get_no_normal_and_no_warning():
    from dspstudio.core.relations import corner_normals

    # a real triangle and a collapsed one (no normal, zero corner angles) on its own vertices
    faces = np.array([[0, 1, 2], [3, 4, 5]])
    normal = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    angle = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error", RuntimeWarning)
        normals = corner_normals(faces, normal, angle, 30.0)
    assert np.allclose(normals[0], [0, 0, 1]) and np.all(np.isfinite(normals))
    assert np.allclose(normals[1], 0)
