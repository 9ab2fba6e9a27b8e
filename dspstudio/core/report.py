"""The import report: CAD defects of an assembly and the label edits that answer them.

Pure functions over parts (meshes in metres, product frame). Each finding says what is wrong, with
the parts it concerns, and the label edit dspstudio makes for it, if any (`Action`): the edit is
an ordinary label, which the operator can undo with `dspstudio label`. Kinds of finding:

* `duplicate`     two parts with the same mesh at the same place: the second copy is ignored
* `isolated`      a part touching nothing (farther than the clearance from every other part):
                  ignored when it is far from the rest, kept when it is merely near (a magnet
                  held across a gap)
* `reference`     a body named like a reference (Origin, Datum, Sketch, ...), or a bare box or
                  plane at the origin, touching nothing: ignored
* `detached`      a group of parts touching each other but nothing of the product (a design
                  variant laid beside the assembled one): ignored, all of it, when far
* `no_geometry`   a component of the CAD tree with no solid: nothing was imported for it
* `open_mesh`     a mesh that is not watertight: its volume comes from its convex hull
* `interference`  two parts overlapping deeper than a threaded or press fit (a screw with no
                  pilot hole, a bearing in a plate with no bore), with the depth and volume
* `units`         a product too large or too small to be in the units the file claims
* `unnamed`       a body whose name says nothing (`SOLID_2`, `Part38`): labels come from its shape
* `fit`           overlaps within the threaded or press fit range, listed in one note (the
                  analysis takes them as part of the assembled state)

`unnamed` and `fit` are notes; the others are defects.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import asdict, dataclass, field

import numpy as np

from dspstudio.core.fcl_mesh import mesh_object

KINDS = ("duplicate", "reference", "isolated", "detached", "no_geometry", "interference",
         "open_mesh", "units", "unnamed", "fit")
NOTES = ("unnamed", "fit")  # said for the operator's information, not defects
REFERENCE_NAME = re.compile(
    r"(?<![a-z])(origin|reference|datum|sketch|construction|work ?plane|ref ?plane|"
    r"coordinate system|csys)(?![a-z])", re.IGNORECASE)
GENERIC_NAME = re.compile(
    r"^(=>\[[\d:]+\]|(solid|compound|document|nauo|unnamed|default)[\s_-]*\d*|"
    r"(body|part|component|mesh|shell)[\s_-]*\d+|\d+)([\s_.-]*\d+)?$", re.IGNORECASE)


@dataclass(frozen=True)
class ReportSettings:
    """Tolerances of the report (lengths in metres); stored with the report.

    clearance      : parts closer than this touch (the relation analysis' delta, METHOD 0.1 mm)
    near_gap       : a part or group apart from the product by less than this is kept (a magnet
                     across a gap, a loose clearance fit); farther, it is ignored
    fit_depth      : overlaps up to this thick are threaded or press fits (METHOD: 0.2-0.6 mm)
    fit_fraction   : deeper overlaps count when they hold at least this share of the smaller part
    duplicate_tol  : vertices of two duplicate meshes agree within this
    largest, smallest : a product whose bounding box diagonal is outside these is in wrong units
    origin_tol     : a box or plane "at the origin" has its centre or a corner this near it
    grid_points    : sample points per overlap estimate (time bound)
    """

    clearance: float = 1e-4
    near_gap: float = 1e-3
    fit_depth: float = 6e-4
    fit_fraction: float = 0.01
    duplicate_tol: float = 1e-6
    largest: float = 5.0
    smallest: float = 1e-3
    origin_tol: float = 1e-3
    grid_points: int = 120_000

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class Action:
    """One label edit the report makes: set `label` of part `part` to `value`."""

    part: str
    label: str
    value: bool | str


@dataclass
class Finding:
    """One defect: its kind, the parts it concerns (names), a sentence, an action, numbers."""

    kind: str
    parts: list[str]
    detail: str
    actions: list[Action] = field(default_factory=list)
    data: dict = field(default_factory=dict)

    @property
    def defect(self) -> bool:
        return self.kind not in NOTES

    def as_dict(self) -> dict:
        return {"kind": self.kind, "defect": self.defect, "parts": list(self.parts),
                "detail": self.detail, "actions": [asdict(a) for a in self.actions],
                "data": dict(self.data)}

    @staticmethod
    def from_dict(d: dict) -> Finding:
        return Finding(d["kind"], list(d["parts"]), d["detail"],
                       [Action(**a) for a in d.get("actions", [])], dict(d.get("data", {})))


@dataclass
class PartInput:
    """What the report needs of a part.

    vertices : (n, 3) float64 metres, faces : (m, 3) int64; path : its place in the CAD tree
    """

    name: str
    path: str
    vertices: np.ndarray
    faces: np.ndarray
    watertight: bool
    volume: float


def mm(x: float) -> str:
    return f"{x * 1000:.2f} mm"


# -- geometry helpers ------------------------------------------------------------------------------

def mesh_key(vertices: np.ndarray, faces: np.ndarray, tol: float) -> str:
    """A hash of a mesh's shape at its place, independent of vertex and face order.

    vertices (n, 3) float, faces (m, 3) int: the sorted vertices rounded to `tol`, and the
    sorted triangles as sets of rounded corners.
    """
    q = np.round(np.asarray(vertices) / tol).astype(np.int64)
    tri = q[np.asarray(faces)]  # (m, 3, 3)
    # each triangle's corners in lexicographic order, then the triangles in lexicographic order
    corner = np.lexsort(tri.transpose(2, 0, 1)[::-1], axis=-1)  # (m, 3)
    rows = np.take_along_axis(tri, corner[:, :, None], axis=1).reshape(len(tri), 9)
    rows = rows[np.lexsort(rows.T[::-1])]
    h = hashlib.sha256(np.ascontiguousarray(rows).tobytes())
    return h.hexdigest()


def boxes(parts: list[PartInput]) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) lower and upper corners of the parts' bounding boxes."""
    lo = np.array([p.vertices.min(axis=0) for p in parts]).reshape(-1, 3)
    hi = np.array([p.vertices.max(axis=0) for p in parts]).reshape(-1, 3)
    return lo, hi


def box_gaps(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, n) distance between bounding boxes (0 where they meet or overlap)."""
    gap = np.maximum(lo[:, None, :] - hi[None, :, :], lo[None, :, :] - hi[:, None, :])
    return np.linalg.norm(np.maximum(gap, 0.0), axis=2)


def pair_distances(parts: list[PartInput], pairs: list[tuple[int, int]]) -> dict:
    """Surface distance of each pair (0 where the surfaces meet or cross): {(a, b): metres}."""
    import fcl

    objs = [mesh_object(p.vertices, p.faces) for p in parts]
    out = {}
    creq, dreq = fcl.CollisionRequest(), fcl.DistanceRequest()
    for a, b in pairs:
        if fcl.collide(objs[a], objs[b], creq, fcl.CollisionResult()):
            out[(a, b)] = 0.0
        else:
            out[(a, b)] = max(0.0, float(fcl.distance(objs[a], objs[b], dreq,
                                                      fcl.DistanceResult())))
    return out


def inside_grid(tri: np.ndarray, xs: np.ndarray, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """(nx, ny, nz) bool: which grid points lie inside a closed triangle mesh.

    tri : (m, 3, 3) float triangles; xs, ys, zs : the grid's coordinates along each axis, evenly
    spaced. Parity of the crossings of a ray along +z below each point, per (x, y) column.
    """
    nx, ny, nz = len(xs), len(ys), len(zs)
    hx = xs[1] - xs[0] if nx > 1 else 1.0
    hy = ys[1] - ys[0] if ny > 1 else 1.0
    tlo, thi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
    i0 = np.ceil((tlo[:, 0] - xs[0]) / hx).astype(np.int64).clip(0, nx)
    i1 = np.floor((thi[:, 0] - xs[0]) / hx).astype(np.int64).clip(-1, nx - 1)
    j0 = np.ceil((tlo[:, 1] - ys[0]) / hy).astype(np.int64).clip(0, ny)
    j1 = np.floor((thi[:, 1] - ys[0]) / hy).astype(np.int64).clip(-1, ny - 1)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ni * nj
    keep = count > 0
    tri, i0, j0, ni, nj, count = tri[keep], i0[keep], j0[keep], ni[keep], nj[keep], count[keep]
    crossings = np.zeros((nx * ny, nz + 1), dtype=np.int32)
    if len(tri):
        t = np.repeat(np.arange(len(tri)), count)
        offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        ci = i0[t] + offset // nj[t]
        cj = j0[t] + offset % nj[t]
        px, py = xs[ci], ys[cj]
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        d = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        with np.errstate(all="ignore"):
            u = ((b[:, 0] - px) * (c[:, 1] - py) - (c[:, 0] - px) * (b[:, 1] - py)) / d
            v = ((c[:, 0] - px) * (a[:, 1] - py) - (a[:, 0] - px) * (c[:, 1] - py)) / d
        w = 1.0 - u - v
        hit = (d != 0) & (u >= 0) & (v >= 0) & (w > 0)
        z = u * a[:, 2] + v * b[:, 2] + w * c[:, 2]
        column = (ci * ny + cj)[hit]
        level = np.searchsorted(zs, z[hit])  # crossings below sample k are those at level <= k
        np.add.at(crossings, (column, level), 1)
    below = np.cumsum(crossings[:, :nz], axis=1)
    return (below % 2 == 1).reshape(nx, ny, nz)


def overlap(a: PartInput, b: PartInput, settings: ReportSettings) -> tuple[float, float]:
    """(volume m^3, thickness m) of the region inside both parts, sampled on a grid.

    The thickness is that of the overlap at its thickest: twice the largest distance from a point
    of it to its boundary (a screw thread reaching 0.3 mm into its hole gives 0.3 mm; a screw
    shank in solid material, its diameter).
    """
    from scipy.ndimage import distance_transform_edt

    lo = np.maximum(a.vertices.min(axis=0), b.vertices.min(axis=0))
    hi = np.minimum(a.vertices.max(axis=0), b.vertices.max(axis=0))
    size = hi - lo
    if np.any(size <= settings.fit_depth):
        return 0.0, 0.0
    h = max(float(np.prod(size) / settings.grid_points) ** (1 / 3), settings.fit_depth / 8)
    # odd offsets, so rays miss the mesh's vertices and edges that lie on round coordinates
    axes = [np.arange(lo[k] + h * (0.5 + 0.0137 * (k + 1)), hi[k], h) for k in range(3)]
    if min(len(x) for x in axes) < 2:
        return 0.0, 0.0
    both = np.ones((len(axes[0]), len(axes[1]), len(axes[2])), dtype=bool)
    for part in (a, b):
        tri = part.vertices[part.faces]
        with np.errstate(all="ignore"):
            both &= inside_grid(tri, *axes)
        if not both.any():
            return 0.0, 0.0
    volume = float(both.sum()) * h ** 3
    depth = 2.0 * float(distance_transform_edt(np.pad(both, 1)).max()) * h - h
    return volume, max(depth, h)


# -- the report --------------------------------------------------------------------------------

def find_defects(
    parts: list[PartInput],
    settings: ReportSettings | None = None,
    empty_components: list[str] | tuple = (),
) -> list[Finding]:
    """Every finding of the import report for `parts` (see the module's docstring).

    empty_components : names of CAD components without a solid (from the STEP text)
    """
    s = settings or ReportSettings()
    n = len(parts)
    findings: list[Finding] = []
    if n == 0:
        return findings
    lo, hi = boxes(parts)
    findings += _units(lo, hi, s)
    dupes = _duplicates(parts, lo, hi, s)
    findings += dupes
    dropped = {parts_index for f in dupes for parts_index in f.data["copies"]}
    live = [i for i in range(n) if i not in dropped]
    findings += _apart(parts, live, lo, hi, s)
    findings += _interferences(parts, live, lo, hi, s)
    findings += [Finding("no_geometry", [name], f"component {name!r} has no solid in the CAD "
                         "file: nothing was imported for it") for name in empty_components]
    findings += [Finding("open_mesh", [p.name], f"{p.name!r} is not watertight: its volume "
                         f"comes from its convex hull ({p.volume * 1e6:.3f} cm³)")
                 for p in parts if not p.watertight]
    findings += _unnamed(parts)
    order = {k: i for i, k in enumerate(KINDS)}
    findings.sort(key=lambda f: order[f.kind])
    return findings


def _units(lo: np.ndarray, hi: np.ndarray, s: ReportSettings) -> list[Finding]:
    size = float(np.linalg.norm(hi.max(axis=0) - lo.min(axis=0)))
    if size > s.largest:
        return [Finding("units", [], f"the product is {size:.1f} m across: it may be 1000x too "
                        "large (a file in mm read as m); export it again in its true units",
                        data={"size": size})]
    if size < s.smallest:
        return [Finding("units", [], f"the product is {size * 1000:.3f} mm across: it may be "
                        "1000x too small (a file in m read as mm); import OBJ/STL with --units m",
                        data={"size": size})]
    return []


def _natural(text: str) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def _duplicates(parts, lo, hi, s: ReportSettings) -> list[Finding]:
    """Groups of coincident copies: the same counts, box and mesh; the first in the tree kept."""
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(parts):
        box = tuple(np.round(np.concatenate([lo[i], hi[i]]) / (10 * s.duplicate_tol)).astype(int))
        groups.setdefault((len(p.vertices), len(p.faces), box), []).append(i)
    out = []
    for members in groups.values():
        if len(members) < 2:
            continue
        by_key: dict[str, list[int]] = {}
        for i in members:
            key = mesh_key(parts[i].vertices, parts[i].faces, s.duplicate_tol)
            by_key.setdefault(key, []).append(i)
        for same in by_key.values():
            if len(same) < 2:
                continue
            same.sort(key=lambda i: (_natural(parts[i].path), _natural(parts[i].name)))
            keep, copies = same[0], same[1:]
            names = [parts[i].name for i in copies]
            out.append(Finding(
                "duplicate", [parts[keep].name, *names],
                f"{_quoted(names)} {'is a copy' if len(names) == 1 else 'are copies'} of "
                f"{parts[keep].name!r} at the same place",
                [Action(name, "ignore", True) for name in names],
                {"kept": parts[keep].name, "copies": copies}))
    return out


def _quoted(names: list[str]) -> str:
    return ", ".join(repr(x) for x in names)


def _apart(parts, live: list[int], lo, hi, s: ReportSettings) -> list[Finding]:
    """Parts and groups touching nothing of the product (its largest group of touching parts)."""
    if len(live) < 2:
        return []
    idx = np.array(live)
    gaps = box_gaps(lo[idx], hi[idx])
    reach = max(s.clearance, s.near_gap)
    near = [(int(idx[a]), int(idx[b])) for a, b in zip(*np.nonzero(np.triu(gaps <= reach, 1)),
                                                        strict=True)]
    dist = pair_distances(parts, near)
    parent = {i: i for i in live}

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for (a, b), d in dist.items():
        if d <= s.clearance:
            parent[root(a)] = root(b)
    groups: dict[int, list[int]] = {}
    for i in live:
        groups.setdefault(root(i), []).append(i)
    if len(groups) < 2:
        return []
    volume = {g: sum(parts[i].volume for i in m) for g, m in groups.items()}
    main = max(groups, key=lambda g: (len(groups[g]), volume[g]))
    out = []
    for g, members in groups.items():
        if g == main:
            continue
        gap, nearest = _nearest(parts, members, groups[main], lo, hi, dist)
        names = [parts[i].name for i in members]
        far = gap > s.near_gap
        where = (f"{mm(gap)} from {parts[nearest].name!r}" if gap <= 10 * s.near_gap
                 else f"{mm(gap)} from the product")
        actions = [Action(name, "ignore", True) for name in names] if far else []
        data = {"gap": gap, "nearest": parts[nearest].name}
        if len(members) > 1:
            out.append(Finding(
                "detached", names,
                f"{len(names)} parts ({_quoted(names[:4])}{' ...' if len(names) > 4 else ''}) "
                f"touch each other but nothing of the product, {where}: "
                + ("a design variant or a spare set laid beside it, or parts modelled out of "
                   "place" if far else "near enough to belong to it"),
                actions, data))
            continue
        (i,) = members
        kind = "reference" if _reference_like(parts[i], s) else "isolated"
        out.append(Finding(
            kind, names,
            f"{names[0]!r} {'is a reference body and ' if kind == 'reference' else ''}touches "
            f"nothing, {where}"
            + ("" if far else " (near enough to belong to it)"),
            actions, data))
    return out


def _nearest(parts, members, others, lo, hi, dist) -> tuple[float, int]:
    """(distance, index) of the part of `others` nearest to any of `members`."""
    best, who = np.inf, others[0]
    pairs = []
    for i in members:
        g = np.maximum(np.maximum(lo[i] - hi[others], lo[others] - hi[i]), 0.0)
        box = np.linalg.norm(g, axis=1)
        for k in np.argsort(box)[:3]:
            pairs.append((i, others[k]))
    todo = [(min(a, b), max(a, b)) for a, b in pairs if (min(a, b), max(a, b)) not in dist]
    dist.update(pair_distances(parts, todo))
    for a, b in pairs:
        d = dist[(min(a, b), max(a, b))]
        if d < best:
            best, who = d, b
    return float(best), who


def _reference_like(part: PartInput, s: ReportSettings) -> bool:
    """A reference by name, or a bare box or plane (at most 12 triangles) at the origin."""
    if REFERENCE_NAME.search(part.name):
        return True
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    at_origin = (np.linalg.norm((lo + hi) / 2) <= s.origin_tol
                 or np.linalg.norm(lo) <= s.origin_tol)
    return bool(len(part.faces) <= 12 and at_origin)


def _interferences(parts, live: list[int], lo, hi, s: ReportSettings) -> list[Finding]:
    """Pairs overlapping deeper than a threaded or press fit, with the depth and volume."""
    idx = np.array(live)
    ov = np.minimum(hi[idx, None], hi[None, idx]) - np.maximum(lo[idx, None], lo[None, idx])
    cand = np.triu(np.all(ov > s.fit_depth, axis=2), 1)
    out, fits = [], []
    for a, b in zip(*np.nonzero(cand), strict=True):
        pa, pb = parts[idx[a]], parts[idx[b]]
        volume, depth = overlap(pa, pb, s)
        if volume <= 0:
            continue
        small, big = (pa, pb) if pa.volume <= pb.volume else (pb, pa)
        fraction = volume / small.volume if small.volume > 0 else 1.0
        if depth <= s.fit_depth or fraction < s.fit_fraction:
            if fraction >= s.fit_fraction:
                fits.append({"parts": [small.name, big.name], "depth": depth,
                             "fraction": fraction})
            continue
        out.append(Finding(
            "interference", [small.name, big.name],
            f"{small.name!r} is {fraction:.0%} inside {big.name!r}, {depth * 1000:.1f} mm deep "
            f"(a threaded or press fit is at most {s.fit_depth * 1000:.1f} mm): no hole modelled "
            "for it?",
            data={"depth": depth, "volume": volume, "fraction": fraction}))
    if fits:
        fits.sort(key=lambda f: -f["fraction"])
        shown = "; ".join(f"{f['parts'][0]!r} in {f['parts'][1]!r} {f['depth'] * 1000:.1f} mm, "
                          f"{f['fraction']:.0%}" for f in fits[:3])
        out.append(Finding(
            "fit", sorted({n for f in fits for n in f["parts"]}),
            f"{len(fits)} overlap(s) within the threaded or press fit range (at most "
            f"{s.fit_depth * 1000:.1f} mm deep), taken as part of the assembled state: {shown}"
            + (" ..." if len(fits) > 3 else ""), data={"fits": fits}))
    return out


def _unnamed(parts: list[PartInput]) -> list[Finding]:
    """One note naming the bodies whose names say nothing, each with its nearest named owner."""
    found = [(p.name, _component_name(p.path)) for p in parts if GENERIC_NAME.match(p.name.strip())]
    if not found:
        return []
    shown = ", ".join(f"{name!r}" + (f" (in {owner!r})" if owner else "")
                      for name, owner in found[:6])
    return [Finding(
        "unnamed", [name for name, _ in found],
        f"{len(found)} bod{'y has' if len(found) == 1 else 'ies have'} no name of their own: "
        f"{shown}{' ...' if len(found) > 6 else ''}; their labels come from their shapes (rename "
        "them in the CAD system for better labels)",
        data={"components": {name: owner for name, owner in found}})]


def _component_name(path: str) -> str:
    """The nearest named component above a part in the CAD tree (`Probe v2:1` -> `Probe v2`)."""
    for node in reversed(path.split("/")[:-1]):
        name = re.sub(r":\d+$", "", node).strip()
        if name and name.isprintable() and not GENERIC_NAME.match(name):
            return name
    return ""


def components_without_geometry(text: bytes) -> list[str]:
    """Names of the leaf components of a STEP assembly tree that hold no solid.

    text : the STEP file's bytes. A leaf is a product definition placed by an assembly usage
    (NEXT_ASSEMBLY_USAGE_OCCURRENCE) that places nothing itself; it is empty when no solid-bearing
    instance of its product is declared (`step.declared`).
    """
    from dspstudio.core import step

    start = text.find(b"DATA;")
    data = text[start + 5:] if start >= 0 else text
    wanted = {b"PRODUCT", b"PRODUCT_DEFINITION_FORMATION",
              b"PRODUCT_DEFINITION_FORMATION_WITH_SPECIFIED_SOURCE", b"PRODUCT_DEFINITION",
              b"NEXT_ASSEMBLY_USAGE_OCCURRENCE"}
    rows: dict[bytes, list[tuple[int, list[bytes]]]] = {k: [] for k in wanted}
    for match in step.ENTITY.finditer(data):
        keyword = step.KEYWORD.match(match.group(2))
        if keyword is not None and keyword.group(1) in wanted:
            rows[keyword.group(1)].append((int(match.group(1)), step._args(match.group(2))))
    product = {n: step._string(a[1]) or step._string(a[0])
               for n, a in rows[b"PRODUCT"] if len(a) > 1}
    formation = {n: step._ref(a[2]) for kind in (b"PRODUCT_DEFINITION_FORMATION",
                                                 b"PRODUCT_DEFINITION_FORMATION_WITH_SPECIFIED_SOURCE")
                 for n, a in rows[kind] if len(a) > 2}
    definition = {n: product.get(formation.get(step._ref(a[2])), f"#{n}")
                  for n, a in rows[b"PRODUCT_DEFINITION"] if len(a) > 2}
    parents, children = set(), []
    for _, a in rows[b"NEXT_ASSEMBLY_USAGE_OCCURRENCE"]:
        if len(a) > 4:
            parents.add(step._ref(a[3]))
            children.append(step._ref(a[4]))
    solid = step.declared(text).instances
    out = []
    for child in dict.fromkeys(children):
        name = definition.get(child)
        if name is not None and child not in parents and not solid.get(name):
            out.append(name)
    return out
