"""Part and Assembly: plain dataclasses over numpy arrays, the currency of the core."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TASKS = ("screw", "bolt", "nut", "plate", "graspable", "manual")
FLAGS = ("value", "base", "ignore", "flexible", "permanent")
LABEL_SOURCES = ("name", "inferred", "operator", "default")
FASTENER_TASKS = ("screw", "bolt", "nut")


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
    # how the file was read (STEP: its SHA-256, the tessellation settings, whether the cache
    # served it, the read time); stored by the import as result kind "import"
    read: dict = field(default_factory=dict)

    def active(self) -> list[Part]:
        """Parts that take part in the plan (neither ignored nor permanent), in store order."""
        return [p for p in self.parts if not (p.labels.ignore or p.labels.permanent)]


def host_of(part: Part, candidates: list[Part]) -> Part | None:
    """The part a permanent part is set in, None when no candidate's box overlaps its own.

    Among the candidates whose bounding boxes overlap the part's (fasteners only when nothing
    else does), the host is the one whose
    vertices lie closest to the part's (the median over the part's vertices of the distance to
    the candidate's nearest vertex): an insert's bore is tessellated around it, while a face it
    merely touches (the other half of a housing, flush with the insert) is not.
    """
    from scipy.spatial import cKDTree

    box = part.bbox
    overlapping = [c for c in candidates
                   if np.all(np.minimum(box[1], c.bbox[1]) >= np.maximum(box[0], c.bbox[0]))]
    bodies_only = [c for c in overlapping if c.labels.task not in FASTENER_TASKS]
    overlapping = bodies_only or overlapping  # an insert is set in a body, not in its screw
    if len(overlapping) <= 1:
        return overlapping[0] if overlapping else None
    points = np.asarray(part.vertices, dtype=float)
    scores = [float(np.median(cKDTree(c.vertices).query(points)[0])) for c in overlapping]
    return overlapping[int(np.argmin(scores))]


def bodies(assembly: Assembly) -> tuple[list[Part], list[np.ndarray], list[np.ndarray],
                                         dict[str, str]]:
    """The planned parts as rigid bodies: each with the permanent parts set in it merged in.

    A heat-set insert, a rivet or a glued magnet moves with its host, so its faces are the
    host's: a screw in an insert is a screw in the host, and contacts through the insert are
    the host's. Returns the active parts, each one's vertices (n, 3) and faces (m, 3) with its
    permanent parts appended, and permanent part name -> host name (permanent parts that touch
    no active part are left out, like ignored ones).
    """
    active = assembly.active()
    vertices = [p.vertices for p in active]
    faces = [p.faces for p in active]
    hosts: dict[str, str] = {}
    index = {id(p): k for k, p in enumerate(active)}
    for p in assembly.parts:
        if not p.labels.permanent or p.labels.ignore:
            continue
        host = host_of(p, active)
        if host is None:
            continue
        k = index[id(host)]
        faces[k] = np.vstack([faces[k], p.faces + len(vertices[k])])
        vertices[k] = np.vstack([vertices[k], p.vertices])
        hosts[p.name] = host.name
    return active, vertices, faces, hosts
