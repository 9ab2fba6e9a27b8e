"""Triangle meshes as python-fcl collision models (fcl is imported on first use)."""

from __future__ import annotations

import numpy as np


def bvh_model(vertices: np.ndarray, faces: np.ndarray):
    """An fcl BVH of a triangle mesh: vertices (n, 3) float, faces (m, 3) int."""
    import fcl

    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.ascontiguousarray(vertices, float), np.ascontiguousarray(faces, np.int32))
    m.endModel()
    return m


def mesh_object(vertices: np.ndarray, faces: np.ndarray):
    """The mesh as an fcl CollisionObject where it stands (identity transform)."""
    import fcl

    return fcl.CollisionObject(bvh_model(vertices, faces), fcl.Transform())
