"""Part and Assembly: plain dataclasses over numpy arrays, the currency of the core."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TASKS = ("screw", "bolt", "nut", "plate", "graspable", "manual")
FLAGS = ("value", "base", "ignore", "flexible", "permanent")
LABEL_SOURCES = ("name", "inferred", "operator", "default")


@dataclass
class Labels:
    """One task label and five flags, with where each came from.

    `permanent` marks a part set for good in another (a rivet, a heat-set insert, a glued magnet):
    it stays with its host and is never removed on its own, like an ignored part.

    `source` maps "task" and each flag name to one of LABEL_SOURCES.
    """

    task: str = "graspable"
    value: bool = False
    base: bool = False
    ignore: bool = False
    flexible: bool = False
    permanent: bool = False
    tool: str | None = None  # the operator's tool override (E1..E7), None = assigned by rule
    source: dict[str, str] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "task": self.task,
            "value": self.value,
            "base": self.base,
            "ignore": self.ignore,
            "flexible": self.flexible,
            "permanent": self.permanent,
            "tool": self.tool,
            "source": dict(self.source),
        }


@dataclass
class Part:
    """One rigid part instance.

    vertices : (n, 3) float64, metres, in the product frame (pose already applied)
    faces    : (m, 3) int64
    pose     : (4, 4) float64, the instance transform from the CAD tree
    """

    name: str
    path: str
    vertices: np.ndarray
    faces: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    labels: Labels = field(default_factory=Labels)
    id: int | None = None  # store id, set once stored

    @property
    def mesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @property
    def bbox(self) -> np.ndarray:
        """(2, 3) min and max corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


@dataclass
class Assembly:
    """A product: its name, its parts, and where it came from."""

    name: str
    parts: list[Part]
    source: str = ""

    def active(self) -> list[Part]:
        """Parts that take part in the plan (neither ignored nor permanent), in store order."""
        return [p for p in self.parts if not (p.labels.ignore or p.labels.permanent)]
