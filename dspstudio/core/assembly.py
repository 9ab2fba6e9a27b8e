"""Part and Assembly: plain dataclasses over numpy arrays, the currency of the core."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from dspstudio.core.tasks import FIXING_TASKS
from dspstudio.errors import DspError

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


def mass_properties(part: Part) -> tuple[float, np.ndarray, bool]:
    """(volume m^3, centre of mass, watertight); open or flat: hull volume or 0, bbox centre."""
    vertices = np.asarray(part.vertices, dtype=float)
    if vertices.size == 0 or not np.isfinite(vertices).all():
        raise DspError(f"part {part.name!r} has no finite vertices; export it again from the CAD "
                       "system")
    mesh = part.mesh
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        watertight = bool(mesh.is_watertight)
        if watertight and abs(mesh.volume) > 0:
            return float(abs(mesh.volume)), np.asarray(mesh.center_mass, float), True
        try:
            volume = float(mesh.convex_hull.volume)
        except Exception:  # a flat or degenerate body has no hull: qhull raises its own errors
            volume = 0.0
    return (volume if np.isfinite(volume) else 0.0), mesh.bounds.mean(axis=0), watertight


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


def root_index(parts: list[Part], volume: dict[int, float]) -> int:
    """Index of the root among `parts`: the first base-labelled part, else the largest by
    `volume` (by part id)."""
    bases = [k for k, p in enumerate(parts) if p.labels.base]
    if bases:
        return bases[0]
    return int(np.argmax([volume[p.id] for p in parts]))


def host_of(part: Part, candidates: list[Part], gap: float = 1e-3,
            models: dict | None = None) -> Part | None:
    """The part a permanent part is set in, None when no candidate's box comes within `gap`
    (metres) of its own.

    Among the candidates whose bounding boxes come that near (fasteners only when nothing
    else does): first those of the deepest sub-assembly of the CAD tree it shares (a switch's
    pins belong to the switch's body), then the one whose surface meets it over most triangle
    pairs (an insert's bore wraps it, while the face of a lid it is flush with touches its rim).
    models : kept between calls, each part's collision model (built once).
    """
    box = part.bbox
    overlapping = [c for c in candidates
                   if np.all(np.minimum(box[1], c.bbox[1]) >= np.maximum(box[0], c.bbox[0]) - gap)]
    bodies_only = [c for c in overlapping if c.labels.task not in FIXING_TASKS]
    overlapping = bodies_only or overlapping  # an insert is set in a body, not in its screw
    if len(overlapping) <= 1:
        return overlapping[0] if overlapping else None
    depth = [_shared_depth(part.path, c.path) for c in overlapping]
    overlapping = [c for c, d in zip(overlapping, depth) if d == max(depth)]
    if len(overlapping) == 1:
        return overlapping[0]
    models = {} if models is None else models
    touching = [_touching_pairs(part, c, models) for c in overlapping]
    return overlapping[int(np.argmax(touching))]


def _shared_depth(a: str, b: str) -> int:
    """How many levels of the CAD tree two instance paths share above their own names."""
    pa, pb = a.split("/")[:-1], b.split("/")[:-1]
    n = 0
    while n < min(len(pa), len(pb)) and pa[n] == pb[n]:
        n += 1
    return n


def _touching_pairs(a: Part, b: Part, models: dict, limit: int = 20_000) -> int:
    """Triangle pairs of two meshes that touch or cross (python-fcl), up to `limit`; models :
    id(part) -> (part, its fcl object), filled as needed."""
    import fcl

    from dspstudio.core.fcl_mesh import mesh_object

    for p in (a, b):
        if id(p) not in models or models[id(p)][0] is not p:
            models[id(p)] = (p, mesh_object(p.vertices, p.faces))
    objs = [models[id(p)][1] for p in (a, b)]
    request = fcl.CollisionRequest(num_max_contacts=limit, enable_contact=True)
    result = fcl.CollisionResult()
    return int(fcl.collide(objs[0], objs[1], request, result))


def bodies(assembly: Assembly, known: dict[str, str] | None = None
           ) -> tuple[list[Part], list[np.ndarray], list[np.ndarray], dict[str, str]]:
    """The planned parts as rigid bodies: each with the permanent parts set in it merged in.

    A heat-set insert, a rivet or a glued magnet moves with its host, so its faces are the
    host's: a screw in an insert is a screw in the host, and contacts through the insert are
    the host's. Returns the active parts, each one's vertices (n, 3) and faces (m, 3) with its
    permanent parts appended, and permanent part name -> host name (permanent parts that touch
    no active part are left out, like ignored ones). known : the hosts an earlier round of the
    same analysis found (the same candidates give the same hosts), taken instead of searching.
    """
    active = assembly.active()
    vertices = [p.vertices for p in active]
    faces = [p.faces for p in active]
    hosts: dict[str, str] = {}
    index = {id(p): k for k, p in enumerate(active)}
    permanent = [p for p in assembly.parts if p.labels.permanent and not p.labels.ignore]
    # a permanent part may sit in another (a switch's button in its cover, the cover in the
    # switch's body): follow the chain to a part that is planned
    # a host named with the label (source "host": a captive part is set in the part it is
    # captive in) wins over the guess
    by_name = {q.name: q for q in active + permanent}
    known = known or {}
    models: dict = {}  # each candidate's collision model, built once
    direct = {id(p): by_name.get(p.labels.source.get("host")) or by_name.get(known.get(p.name))
              or host_of(p, active + [q for q in permanent if q is not p], models=models)
              for p in permanent}
    for p in permanent:
        host, seen = direct[id(p)], {id(p)}
        while host is not None and id(host) not in index and id(host) not in seen:
            seen.add(id(host))
            host = direct.get(id(host))
        if host is None or id(host) not in index:
            continue
        k = index[id(host)]
        faces[k] = np.vstack([faces[k], p.faces + len(vertices[k])])
        vertices[k] = np.vstack([vertices[k], p.vertices])
        hosts[p.name] = host.name
    return active, vertices, faces, hosts
