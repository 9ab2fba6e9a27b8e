"""Design revisions on a product store: keep the last analysis across a re-import, reuse its
unchanged pairs in the next one, and say what changed (`dspstudio diff`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np

from dspstudio import __version__
from dspstudio.advice import Action, say
from dspstudio.core.assembly import Assembly
from dspstudio.core.frame import FrameSettings
from dspstudio.core.joints import JointSettings
from dspstudio.core.relations import PartGeometry, RelationSettings
from dspstudio.core.revision import Previous
from dspstudio.core.threads import ThreadSettings
from dspstudio.pipeline.results import RELATIONS_KIND, RelationsResult, plan_runs, relations_of
from dspstudio.store import Store

REVISION_KIND = "revision"  # the relations of the revision before the last re-import
# what is kept of a PartGeometry: every field but its per-process cache (a new field changes
# every body_key, so no row without it is read)
_FIELDS = tuple(f.name for f in dataclasses.fields(PartGeometry) if f.name != "cache")
# the version of what `part_geometry` computes (core.relations: part_geometry, chord_errors,
# corner_normals): bump it when that changes, so geometry kept by an older analysis is computed
# again; with dspstudio's version it is part of every body_key
GEOMETRY_VERSION = 1
# the version of a fastener's axis and thread tests (core.frame.fastener_axis, core.joints
# head_side, core.threads thread_core and thread_free's test): bump it when those change, so the
# results an older analysis kept are computed again; part of every fastener_key
THREADS_VERSION = 1


def part_hash(vertices: np.ndarray, faces: np.ndarray) -> str:
    """SHA-256 of one part's mesh in the product frame (so of its geometry and its pose)."""
    h = hashlib.sha256(np.ascontiguousarray(vertices, dtype=np.float64))  # bytes, no copy
    h.update(b"|")
    h.update(np.ascontiguousarray(faces, dtype=np.int64))
    return h.hexdigest()


def part_hashes(assembly: Assembly) -> dict[str, str]:
    """Name -> geometry and pose hash of every part (ignored ones too)."""
    return {p.name: part_hash(p.vertices, p.faces) for p in assembly.parts}


def body_key(vertices: np.ndarray, faces: np.ndarray, settings: RelationSettings) -> str:
    """The hash of what `part_geometry` computes one body's geometry from: its vertices (in the
    product frame, as analysed), faces and the settings, and of the code (GEOMETRY_VERSION,
    dspstudio's version, the fields kept)."""
    h = hashlib.sha256()  # SHA-256: faster than BLAKE2 where the CPU computes it
    h.update(json.dumps([GEOMETRY_VERSION, __version__, _FIELDS, settings.as_dict()],
                        sort_keys=True).encode())
    h.update(np.ascontiguousarray(vertices, dtype=np.float64))  # their bytes, not a copy
    h.update(b"|")
    h.update(np.ascontiguousarray(faces, dtype=np.int64))
    return h.hexdigest()


def fastener_key(body: str, axis: np.ndarray, frame: FrameSettings) -> str:
    """The hash of what a fastener's axis and thread tests are computed from besides the part
    a test passes: its body (`body_key`: mesh as analysed, relation settings, code), its own
    oblique axis (0 where none: then its `fastener_axis`), the frame, thread and joint settings
    and THREADS_VERSION."""
    h = hashlib.sha256()
    h.update(json.dumps([THREADS_VERSION, frame.as_dict(), ThreadSettings().as_dict(),
                         JointSettings().as_dict(), body], sort_keys=True).encode())
    h.update(np.ascontiguousarray(axis, dtype=np.float64).tobytes())
    return h.hexdigest()


def kept_threads(meta: dict) -> dict:
    """The fastener axes and thread tests an analysis kept (its meta): {"axes": fastener_key
    -> (3,) float, "tests": (fastener_key, body_key) -> passes}; entries of another shape are
    left out (computed again)."""
    axes = {k: np.array(u, dtype=np.float64) for k, u in meta.get("fastener_axes", {}).items()
            if isinstance(u, list) and len(u) == 3 and all(isinstance(x, float) for x in u)}
    tests = {(t[0], t[1]): t[2] for t in meta.get("thread_tests", [])
             if isinstance(t, list) and len(t) == 3 and isinstance(t[2], bool)}
    return {"axes": axes, "tests": tests}


def load_geometry(store: Store, meshes: dict[str, tuple[np.ndarray, np.ndarray]]
                  ) -> dict[str, tuple[PartGeometry, str]]:
    """body_key -> (PartGeometry, its `geometry_hash`) of those bodies an earlier analysis kept
    (`save_geometry`): `part_geometry` of the same vertices, faces and settings, not computed
    again. meshes : body_key -> the body's (vertices, faces), as analysed."""
    out = {}
    for key, a in store.load_cache(list(meshes)).items():
        g = _kept_geometry(a, *meshes[key])
        if g is not None:
            out[key] = (g, str(a["hash"]))
    return out


def _kept_geometry(a: dict[str, np.ndarray], vertices: np.ndarray, faces: np.ndarray
                   ) -> PartGeometry | None:
    """The PartGeometry of one kept row, None where the row is not one `save_geometry` wrote
    for this mesh (a field missing or of the wrong length): a miss, computed again."""
    names = [f for f in _FIELDS if f != "tri"]
    if any(f not in a for f in (*names, "hash")) or ("tri" in a) == ("kept" in a):
        return None
    fields = {f: a[f] for f in names}
    if "tri" in a:
        fields["tri"] = a["tri"]
    else:  # the triangles are the kept faces' corners
        kept, faces = a["kept"], np.asarray(faces, dtype=np.int64)
        if kept.ndim != 1 or kept.dtype.kind not in "iu" or (
                kept.size and (kept.min() < 0 or kept.max() >= len(faces))):
            return None
        fields["tri"] = np.asarray(vertices, dtype=np.float64)[faces[kept]]
    m = len(fields["tri"])
    shapes = {"tri": (m, 3, 3), "normal": (m, 3), "lo": (3,), "hi": (3,), "com": (3,),
              "rmax": (3,), "corner_normal": (m, 3, 3), "chord": (m,)}
    if a["hash"].shape != () or any(fields[f].shape != s for f, s in shapes.items()):
        return None
    return PartGeometry(**fields)


def save_geometry(store: Store, keys: list[str], geoms: list[PartGeometry], hashes: list[str],
                  meshes: list[tuple[np.ndarray, np.ndarray]], loaded: set[str]) -> None:
    """Keep the geometry of the bodies of this analysis for the next (a revision's), dropping
    what the store kept of other bodies; the rows this analysis took (`loaded`, by key) are not
    written again, every other body's replaces any row of its key (a bad one it missed). The
    triangles are kept as the indices of the faces they are (those of non-zero area), where
    those give them exactly. meshes : each body's (vertices, faces), as analysed."""
    entries = {}
    for key, g, h, (v, f) in zip(keys, geoms, hashes, meshes, strict=True):
        if key in loaded:
            continue
        entry = {"hash": np.array(h), **{n: getattr(g, n) for n in _FIELDS if n != "tri"}}
        tri = np.asarray(v, dtype=np.float64)[np.asarray(f, dtype=np.int64)]
        kept = np.flatnonzero(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0],
                                                      tri[:, 2] - tri[:, 0]), axis=1) > 0)
        if np.array_equal(tri[kept], g.tri):
            entry["kept"] = kept
        else:
            entry["tri"] = g.tri
        entries[key] = entry
    store.save_cache(entries, keep=[k for k in keys if k in loaded])


def keep_revision(store: Store, previous: RelationsResult | None) -> None:
    """After a re-import: keep the earlier revision's relations (result kind "revision"), so
    the next analysis reuses its unchanged pairs and `diff` compares against it."""
    if previous is None or not previous.body_hashes:
        return
    meta = {**previous.meta, "revision": previous.revision}
    store.save_result(REVISION_KIND, dict(previous.stored.arrays), meta, previous.input_hash)


def last_analysis(store: Store) -> RelationsResult | None:
    """The relations result of the latest analysis: the current one, else the kept revision
    (also across re-imports with no analysis between them); its `stored.kind` says which."""
    for kind in (RELATIONS_KIND, REVISION_KIND):
        r = relations_of(store.load_result(kind))
        if r is not None and r.body_hashes:
            return r
    return None


def previous_relations(store: Store, settings: RelationSettings) -> tuple[Previous | None, dict]:
    """The earlier matrices an analysis with `settings` may reuse (None when there are none, or
    they were computed with other settings), and that analysis's meta."""
    r = last_analysis(store)
    if r is None or r.settings != settings.as_dict():
        return None, {}
    prev = Previous(r.body_hashes, np.asarray(r.if_, dtype=bool), np.asarray(r.cf, dtype=bool),
                    np.asarray(r.cs, dtype=np.int64), np.asarray(r.ct, dtype=bool))
    return prev, r.meta


def diff(store: Store) -> dict:
    """Parts added, removed and changed (geometry or pose) since the last analysis, and what
    that means for the latest plan."""
    r = last_analysis(store)
    now = part_hashes(store.load_assembly())
    name = store.name
    if r is None:
        return {"product": name, "since": None, "added": sorted(now), "removed": [],
                "changed": [], "unchanged": 0,
                "lines": [say(f"{name} has no analysis to compare with; ",
                              Action("analyze", name, verb="run"))]}
    before = r.part_geometry
    added = sorted(set(now) - set(before))
    removed = sorted(set(before) - set(now))
    changed = sorted(k for k in set(now) & set(before) if now[k] != before[k])
    out = {"product": name, "since": r.stored.kind, "revision": r.revision,
           "added": added, "removed": removed, "changed": changed,
           "unchanged": len(set(now) & set(before)) - len(changed)}
    lines = [f"since the last analysis ({'the earlier revision' if r.stored.kind == REVISION_KIND else 'this revision'}): "  # noqa: E501
             f"{len(added)} added, {len(removed)} removed, {len(changed)} changed, "
             f"{out['unchanged']} unchanged"]
    for word, names in (("added", added), ("removed", removed), ("changed", changed)):
        if names:
            lines.append(f"  {word}: {', '.join(names)}")
    out["plan"] = _plan_change(store, set(removed) | set(changed), bool(added))
    lines += out["plan"]["lines"]
    out["lines"] = lines
    return out


def _plan_change(store: Store, touched: set[str], added: bool) -> dict:
    """How the latest plan changes: the steps on parts changed or removed, whether it still
    holds on the present matrices."""
    runs = plan_runs(store)
    if not runs:
        return {"run": None, "lines": ["no plan yet"]}
    run = next((x for x in reversed(runs) if x.has_plan), runs[-1])
    names = run.names
    hit = [n for n in names if n in touched]
    flags = ([f"planned on revision {run.revision}"] if run.revision != store.revision() else [])
    flags += ["stale"] if store.is_stale(run) else []
    lines = [f"latest plan: run {run.id}" + (f" ({', '.join(flags)})" if flags else "")]
    if hit:
        lines.append(f"  its steps on changed or removed parts: {', '.join(hit)}")
    if added:
        lines.append("  new parts are in no step of it")
    if hit or added or store.is_stale(run):
        lines.append(say("  analyse and plan again: ", Action("analyze", store.name),
                         ", then ", Action("plan", store.name)))
    else:
        lines.append("  it is unaffected")
    return {"run": run.id, "revision": run.revision, "steps_touched": hit,
            "stale": store.is_stale(run), "lines": lines}
