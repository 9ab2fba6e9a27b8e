"""The analysis stage: relation matrices (IF, CF, CS, CT) of a stored product into its store."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field, fields

import numpy as np

from dspstudio.advice import Action, Advice, joined, say
from dspstudio.core.assembly import Assembly, bodies
from dspstudio.core.frame import (
    FrameSettings,
    axis_frame,
    fastener_axis,
    product_frame,
    snap_axis,
)
from dspstudio.core.joints import OWN, JointSettings, detect_joints, joints_to_json, trap_nuts
from dspstudio.core.parallel import default_workers, run_chunks
from dspstudio.core.relations import (
    DIRECTIONS,
    MOVES,
    RelationSettings,
    axis_free,
    axis_moves,
    part_geometry,
    tolerances,
)
from dspstudio.core.revision import Pending, Previous, geometry_hash
from dspstudio.core.sequence import AXIS_DIRECTIONS
from dspstudio.core.tasks import THREADED_TASKS
from dspstudio.core.threads import thread_free
from dspstudio.errors import DspError
from dspstudio.pipeline.captive import (
    captive_lines,
    captive_marks,
    declined_lines,
    held_nuts,
    is_mark,
    mark_captive,
    mark_holds,
    save_captive,
    save_unmarked,
    trapped_marks,
    unmark,
    unmarked_lines,
)
from dspstudio.pipeline.joints import apply_edits, joint_edits, joints_arrays
from dspstudio.pipeline.readers import apply_overrides, computed_if, load_relations
from dspstudio.pipeline.results import RelationsResult
from dspstudio.pipeline.revision import (
    body_key,
    fastener_key,
    kept_threads,
    load_geometry,
    part_hashes,
    previous_relations,
    save_geometry,
)
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store

__all__ = [
    "AnalysisSummary",
    "analyze",
    "own_axes",
    "matrices_json",
    "parse_length",
    "run_analysis_for_demo",
    "settings_from_dict",
]


@dataclass
class AnalysisSummary:
    """What one analysis did, for the CLI, the TUI and the demo."""

    product: str
    parts: int
    touching_pairs: int
    seconds: float
    narrow_pairs: int
    triangle_pairs: int
    workers: str
    largest_chord: list[tuple[str, float]] = field(default_factory=list)  # (part, metres)
    reuse: dict | None = None  # an incremental analysis: pairs reused, time saved
    captive: list[str | Advice] = field(default_factory=list)  # set permanent: what, and undo
    warnings: list[str] = field(default_factory=list)  # failures after the results were stored

    def describe(self) -> str | Advice:
        text = (
            f"relation matrices of {self.product}: {self.parts} parts, {self.touching_pairs} pairs "
            f"in contact, {self.narrow_pairs} narrow-phase pair tests "
            f"({self.triangle_pairs} triangle pairs) in {self.seconds:.2f} s on {self.workers}"
        )
        if self.reuse:
            r = self.reuse
            text += (f"; reused {r['pairs_reused']} of {r['pairs']} pairs from the last analysis "
                     f"({r['changed']} part(s) changed or new, {r['tasks_skipped']} of "
                     f"{r['tasks']} narrow-phase tests skipped)")
            if r.get("full_seconds"):
                text += (f"; the full analysis took {r['full_seconds']:.2f} s: "
                         f"{r['full_seconds'] - self.seconds:.2f} s saved "
                         f"({r['full_seconds'] / max(self.seconds, 1e-9):.1f}x)")
        if self.largest_chord:
            worst = ", ".join(f"{n} {e * 1e3:.3f} mm" for n, e in self.largest_chord)
            text += f"; largest chord errors (tessellation tolerance): {worst}"
        return joined("\n", [text, *self.captive, *(f"warning: {w}" for w in self.warnings)])


_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6}


def parse_length(text: str) -> float:
    """Metres from '0.1mm', '100um', '0.0001' (plain numbers are metres)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(m|cm|mm|um|µm)?\s*", text)
    if not m:
        raise DspError(f"cannot read the length {text!r}; write it like 0.1mm, 100um or 0.0001")
    return float(m.group(1)) * _UNITS[m.group(2) or "m"]


def settings_from_dict(data: dict) -> RelationSettings:
    """RelationSettings from a stored settings dict (unknown keys ignored)."""
    names = {f.name for f in fields(RelationSettings)}
    return RelationSettings(**{k: v for k, v in data.items() if k in names})


CAPTIVE_ROUNDS = 3  # a part captive in a host captive in another: a chain is found in rounds
TRAPPED_ROUNDS = 2  # a group set in its host may free another group


@dataclass
class _Computed:
    """One pass of the analysis over the bodies (permanent parts merged into their hosts)."""

    parts: list
    vertices: list
    faces: list
    hosts: dict
    frame: np.ndarray
    geoms: list
    keys: list  # body_key of each body
    hashes: list
    rel: object
    reuse: object
    tol: dict
    ids: np.ndarray
    names: list
    tasks: list
    com: np.ndarray
    detected: list
    joints: list
    axes: np.ndarray
    if_axis: np.ndarray
    threads: np.ndarray
    marks: list  # captive parts found (captive_marks)
    kept: dict  # the fastener axes and thread tests, for the next analysis (_thread_free)


@dataclass
class _Rounds:
    """What one analysis carries from round to round (a round more for each set of trapped
    groups set in their hosts): the product with the labels marked so far, and what the
    rounds computed once."""

    assembly: Assembly  # its labels marked in memory too
    was_marked: list[str]  # the analysis's own marks before it started
    gone: list[str]  # of those, the marks whose cause is gone (taken back)
    stored: bool  # the geometry an earlier analysis kept may be taken (not with `full`)
    marked: list = field(default_factory=list)  # (part, host, why) set by this analysis
    hosts: dict | None = None  # permanent part -> the part it is merged into (`bodies`)
    # id(vertices) -> (vertices, frame, geometry, body_key, geometry_hash) of each body met
    geometry: dict = field(default_factory=dict)
    loaded: set = field(default_factory=set)  # body keys read from the store: not rewritten
    threads: dict = field(default_factory=lambda: {"axes": {}, "tests": {}})  # kept tests
    declined: list = field(default_factory=list)  # marks not set: the operator's edit stands


GEOMETRY_INLINE_FACES = 40_000  # fewer faces than this get their geometry in this process


def _geometry_chunk(shared: tuple, chunk: list[int]) -> list:
    vertices, faces, s = shared
    return [part_geometry(vertices[b], faces[b], s) for b in chunk]


def _geometries(vertices: list, faces: list, s: RelationSettings, workers: int | None) -> list:
    """`part_geometry` of each mesh, on `workers` local processes where the meshes are large
    (the same geometry wherever it is computed)."""
    n = default_workers() if workers is None else workers
    if n == 1 or len(faces) < 2 or sum(len(f) for f in faces) < GEOMETRY_INLINE_FACES:
        return [part_geometry(v, f, s) for v, f in zip(vertices, faces, strict=True)]
    order = sorted(range(len(faces)), key=lambda b: (-len(faces[b]), b))  # largest first
    chunks = [order[c::4 * n] for c in range(min(4 * n, len(order)))]
    out: list = [None] * len(faces)
    for chunk, geoms in zip(chunks, run_chunks(_geometry_chunk, chunks, (vertices, faces, s),
                                               workers=n), strict=True):
        for b, g in zip(chunk, geoms, strict=True):
            out[b] = g
    return out


def _bodies_relations(store, assembly, s, fs, previous, workers, scheduler, progress,
                      state: _Rounds, volume: dict, partial: bool = False) -> _Computed:
    """The matrices, joints, own axes and thread passes of the assembly's current bodies, and
    the captive parts found (`marks`, volume: part id -> m^3). With `partial` (a round that
    another follows), a pass that finds some may stop short of the joints and of the contacts
    of the bodies they join: the next round computes them over the merged bodies.

    state : kept between the rounds of one analysis: the hosts found, each body's geometry by
    the identity of its vertex array (a body no captive part joined is the same array), and
    whether to take the geometry an earlier analysis kept (`load_geometry`)."""
    parts, vertices, faces, hosts = bodies(assembly, state.hosts)  # permanent merged in
    state.hosts = hosts
    if len(parts) < 2:
        raise DspError(
            say(f"{store.name} has {len(parts)} part(s) that are not ignored; relations need "
                "at least two (clear an ignore flag ",
                Action("label", store.name, ("PART",), ("--no-ignore",), verb="with"), ")")
        )
    progress(0, 1, "geometry")
    # the product's own frame: d1..d6 are its axes, whatever way the file is turned
    frame = product_frame(list(zip(vertices, faces, strict=True)), fs)
    # id(vertices) -> (vertices, frame, geometry, body_key, geometry_hash)
    known = state.geometry
    original = list(vertices)
    if not np.array_equal(frame, np.eye(3)):
        # turned back onto the product's axes, on a 1 nm grid: the rotation's float noise
        # (1e-17 m) must not decide a contact that lies exactly on a face of another part
        vertices = [np.round(v @ frame.T, fs.grid_decimals) for v in vertices]
    new = {}  # body index -> body_key, of the bodies not met in an earlier round
    for b, v0 in enumerate(original):
        hit = known.get(id(v0))
        if hit is None or hit[0] is not v0 or not np.array_equal(hit[1], frame):
            new[b] = body_key(vertices[b], faces[b], s)
    # the geometry an earlier analysis kept of the same bodies (a revision's unchanged parts)
    stored = (load_geometry(store, {key: (vertices[b], faces[b]) for b, key in new.items()})
              if state.stored else {})
    state.loaded.update(stored)  # not written again (save_geometry)
    todo = [b for b, key in new.items() if key not in stored]
    computed = dict(zip(todo, _geometries([vertices[b] for b in todo], [faces[b] for b in todo],
                                          s, workers if scheduler is None else 1), strict=True))
    for b, key in new.items():
        g, h = stored.get(key, (None, None))
        if g is None:
            g = computed[b]
            h = geometry_hash(g)
        known[id(original[b])] = (original[b], frame, g, key, h)  # v0 kept: its id its own
    geoms, keys, hashes = ([known[id(v0)][c] for v0 in original] for c in (2, 3, 4))
    ids = np.array([p.id for p in parts], dtype=np.int64)
    names = [p.name for p in parts]
    tasks = [p.labels.task for p in parts]
    # each fastener's axis and thread tests: those an earlier analysis (or round) made of the
    # same inputs (fastener_key) are taken, the others computed (the same values)
    threads_kept = state.threads
    zero = np.zeros(3)
    akeys = [fastener_key(keys[b], zero, fs) if tasks[b] in THREADED_TASKS else None
             for b in range(len(parts))]
    found = [None if a is None else threads_kept["axes"].get(a) for a in akeys]
    found = [u if u is not None or a is None or not len(faces[b])
             else fastener_axis(vertices[b], faces[b], fs)
             for b, (a, u) in enumerate(zip(akeys, found, strict=True))]
    axes = own_axes(vertices, faces, tasks, fs, found)
    # a revision: only the pairs where a part changed are computed again (identical result)
    pending = Pending(geoms, hashes, previous, s)
    marks = None
    if partial and not np.any(axes):
        # no own axis anywhere (nor one a joint could pass on): the captive pairs follow from
        # the sweeps and the threads alone, so they are found before the contacts, and where
        # some are, only the contacts of the bodies no captive part joins are computed (the
        # next round, over the merged bodies, computes the others and reuses these)
        pending.run([t for t in pending.tasks if len(t) == 3], workers, scheduler, progress)
        if_ = pending.relations().IF
        if_axis = axis_free(geoms, {}, s)
        threads, kept = _thread_free(geoms, vertices, faces, tasks, if_, if_axis, axes, s, fs,
                                     keys, akeys, found, threads_kept)
        marks = captive_marks(parts, if_, if_axis, threads, axes, volume,
                              state.declined)
        touched = {name for mark in marks for name in mark[:2]}
        contacts = [t for t in pending.tasks if len(t) == 2
                    and names[t[0]] not in touched and names[t[1]] not in touched]
        pending.run(contacts, workers, scheduler, progress)
        if marks:
            rel = pending.relations()
            # the contacts of the bodies left out are not computed: never reused
            hashes = ["" if n in touched else h for n, h in zip(names, hashes, strict=True)]
            return _Computed(parts, vertices, faces, hosts, frame, geoms, keys, hashes, rel,
                             pending.reuse(), None, ids, names, tasks, None, [], [], axes,
                             if_axis, threads, marks, kept)
    else:
        pending.run(pending.tasks, workers, scheduler, progress)
        threads = None
    rel, reuse = pending.relations(), pending.reuse()
    tol = tolerances(geoms)
    com = np.array([g.com for g in geoms]).reshape(-1, 3)
    oblique = np.flatnonzero(np.any(axes, axis=1)).tolist()
    own_moves = {}
    for k in oblique:  # how each oblique fastener sits in the parts it touches, along its axis
        R = axis_frame(axes[k])
        own_moves[k] = {}
        for i in np.flatnonzero(rel.CT[:, k]).tolist():
            touching, free = axis_moves(geoms[k], geoms[i], R, s)
            if i != k and touching:
                own_moves[k][i] = free
    args = (names, tasks, vertices, com, rel.CF, rel.CT)
    detected = trap_nuts(detect_joints(*args, axes=axes, own_moves=own_moves), rel.IF, rel.CT)
    joints = apply_edits(detected, joint_edits(store), names, vertices, com, JointSettings(), axes)
    for jt in joints:  # a nut or washer on an oblique fastener leaves along the same axis
        if jt.axis == OWN and jt.kind != "hole" and not np.any(axes[jt.other]):
            axes[jt.other] = axes[jt.fastener]
    frames = {k: axis_frame(axes[k]) for k in np.flatnonzero(np.any(axes, axis=1)).tolist()}
    if threads is None:  # (else found with the captive pairs: no own axes, the same sweeps)
        if_axis = axis_free(geoms, frames, s)
        # a screw turns out through its thread: blocked only by the thread is not blocked
        threads, kept = _thread_free(geoms, vertices, faces, tasks, rel.IF, if_axis, axes, s,
                                     fs, keys, akeys, found, threads_kept)
    if marks is None:
        marks = captive_marks(parts, rel.IF, if_axis, threads, axes, volume,
                              state.declined)
    marks = [*marks, *held_nuts(parts, joints, rel.IF, {m[0] for m in marks})]
    return _Computed(parts, vertices, faces, hosts, frame, geoms, keys, hashes, rel, reuse, tol,
                     ids, names, tasks, com, detected, joints, axes, if_axis, threads, marks,
                     kept)


def _thread_free(geoms, vertices, faces, tasks, if_, if_axis, axes, s, fs, keys, akeys, found,
                 threads_kept) -> tuple[np.ndarray, dict]:
    """`thread_free`, taking the tests kept in `threads_kept` (fastener_key, body_key ->
    passes) and adding those it makes; with what the next analysis keeps of this one: the
    fastener axes and the tests of these bodies (meta "fastener_axes", "thread_tests")."""
    tkeys = [None if a is None else fastener_key(keys[b], axes[b], fs)
             for b, a in enumerate(akeys)]
    tests = threads_kept["tests"]
    known = {(k, i): tests[(tk, keys[i])] for k, tk in enumerate(tkeys) if tk is not None
             for i in range(len(keys)) if (tk, keys[i]) in tests}
    done: dict = {}
    threads = thread_free(geoms, vertices, faces, tasks, if_, if_axis, axes, s, frame=fs,
                          fastener_axes=found, known=known, tests=done)
    tests.update({(tkeys[k], keys[i]): passes for (k, i), passes in done.items()})
    axes_kept = {a: found[b] for b, a in enumerate(akeys) if a is not None and found[b] is not None}
    threads_kept["axes"].update(axes_kept)
    return threads, {
        "fastener_axes": {a: [float(x) for x in u] for a, u in axes_kept.items()},
        "thread_tests": [[tkeys[k], keys[i], bool(p)] for (k, i), p in done.items()]}


def analyze(
    store: Store,
    settings: RelationSettings | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress = null_progress,
    full: bool = False,
) -> AnalysisSummary:
    """Compute the matrices over the non-ignored parts and store them as result "relations".

    Pairs of parts unchanged since the last analysis are reused (the result is identical);
    `full` computes every pair again. Parts locked one by one that leave together as one
    piece (trapped groups) are set in their group's largest part, and the matrices computed
    again over the bodies that makes, in up to TRAPPED_ROUNDS more rounds (few pairs change).

    Nothing is written until the computation is complete, so a cancel (Cancelled raised from
    `progress`) or Ctrl-C leaves the store as it was.
    """
    s = settings or RelationSettings()
    if s.clearance <= 0 or s.clearance > 0.01:
        raise DspError(
            f"clearance {s.clearance} m is out of range; give a small positive length like 0.1mm"
        )
    assembly = store.load_assembly()
    by_name = {p.name: p for p in assembly.parts}  # the analysis's own marks follow their cause
    was_marked = [p.name for p in assembly.parts if is_mark(p.labels.source)]
    gone = [n for n in was_marked if not mark_holds(by_name[n], by_name)]
    for name in gone:
        unmark(name, by_name[name].labels)
    state = _Rounds(assembly, was_marked, gone, stored=not full)
    volume = {r["id"]: r["volume"] for r in store.part_table()}
    for round_ in range(TRAPPED_ROUNDS + 1):
        # each round after the first reuses every pair of the one before that no trapped
        # part joined (the previous relations are the ones it saved)
        done = _analysis_round(store, s, workers, scheduler, progress, state, volume,
                               full=full and round_ == 0, first=round_ == 0)
        # from the result as saved and the product with the labels saved (save_captive)
        trapped = (trapped_marks(store, volume, done.saved, state.assembly)
                   if round_ < TRAPPED_ROUNDS else [])
        if not trapped:
            break
        save_captive(store, trapped)
        by_name = {p.name: p for p in state.assembly.parts}
        for part, host, why in trapped:
            mark_captive(by_name[part].labels, host, why)
        state.marked += trapped
    return _finish(store, state, done)


@dataclass
class _Round:
    """One round of `analyze`: the bodies computed, the result saved and what it reports."""

    c: _Computed
    saved: RelationsResult
    seconds: float
    where: str
    reused: dict | None


def _analysis_round(store: Store, s: RelationSettings, workers: int | None,
                    scheduler: str | None, progress: Progress, state: _Rounds, volume: dict,
                    full: bool, first: bool) -> _Round:
    """The matrices of the bodies as `state` marks them (captive parts found in up to
    CAPTIVE_ROUNDS passes, each set in its host), saved as the relations result."""
    t0 = time.perf_counter()
    assembly = state.assembly
    fs = FrameSettings()
    previous, previous_meta = (None, {}) if full else previous_relations(store, s)
    known = len(state.marked)
    # the fastener axes and thread tests it kept (none with `full`: previous_meta is empty)
    for part, kept in kept_threads(previous_meta).items():
        state.threads[part].update(kept)
    reuse = None
    for pass_ in range(CAPTIVE_ROUNDS):
        c = _bodies_relations(store, assembly, s, fs, previous, workers, scheduler, progress,
                              state, volume, partial=pass_ < CAPTIVE_ROUNDS - 1)
        reuse = c.reuse if pass_ == 0 else reuse
        marks = c.marks
        if not marks:
            break
        by_name = {p.name: p for p in assembly.parts}
        for part, host, why in marks:
            mark_captive(by_name[part].labels, host, why)
        state.marked += marks
        # the next pass computes only the pairs of the hosts that grew
        previous = Previous(c.hashes, c.rel.IF, c.rel.CF, c.rel.CS, c.rel.CT)
    if len(state.marked) > known:
        save_captive(store, state.marked[known:])
    if first:  # marks of an earlier analysis whose cause is gone
        save_unmarked(store, state.gone)
    input_hash = store.assembly_hash()
    parts, hosts, rel, hashes, frame, tol = c.parts, c.hosts, c.rel, c.hashes, c.frame, c.tol
    ids, names, detected, joints, axes = c.ids, c.names, c.detected, c.joints, c.axes
    seconds = time.perf_counter() - t0
    full_seconds = previous_meta.get("full_seconds") if reuse else seconds
    reused = None
    if reuse is not None:
        reused = {"pairs_reused": reuse.pairs_reused, "pairs": reuse.pairs,
                  "changed": len(reuse.changed), "tasks_skipped": reuse.tasks_skipped,
                  "tasks": reuse.tasks, "full_seconds": full_seconds}
    n = workers or default_workers()
    where = f"Dask at {scheduler}" if scheduler else ("1 process" if n == 1 else f"{n} processes")
    if scheduler and reuse is not None and reuse.tasks_skipped >= reuse.tasks:
        where = f"this process (every pair reused: nothing was sent to Dask at {scheduler})"
    meta = {
        "settings": s.as_dict(),
        "body_hashes": hashes,  # per body in matrix order: what a revision's analysis reuses
        "part_geometry": part_hashes(assembly),  # name -> geometry+pose hash, for `diff`
        "revision": store.revision(),  # the product revision analysed
        "full_seconds": full_seconds,
        "reuse": reused,
        "directions": list(DIRECTIONS),
        # the product's own frame: rows x, y, z in the file's coordinates; the directions
        # and every vector of this result are in it (file vector = frame^T @ vector)
        "frame": frame.tolist(),
        "frame_settings": fs.as_dict(),
        "axis_directions": list(AXIS_DIRECTIONS),
        "moves": list(MOVES),
        "names": [p.name for p in parts],
        "seconds": seconds,
        "narrow_pairs": rel.narrow_pairs,
        "triangle_pairs": rel.triangle_pairs,
        "workers": where,
        "tolerances": {"chord_error": tol["chord_error"].tolist()},
        "joint_settings": JointSettings().as_dict(),
        "detected_joints": joints_to_json(detected, ids, names, axes),
        "joints": joints_to_json(joints, ids, names, axes),
        "set_in": hosts,  # permanent part -> the part it is merged into (one rigid body)
        # for the next analysis: the fastener axes and thread tests of these bodies, by the
        # hash of their inputs (pipeline.revision.fastener_key, body_key)
        **c.kept,
    }
    arrays = {
        "parts": np.array([p.id for p in parts], dtype=np.int64),
        "if": rel.IF.astype(np.uint8),
        "cf": rel.CF.astype(np.uint8),
        "cs": rel.CS.astype(np.int64),
        "ct": rel.CT.astype(np.uint8),
        "joints": joints_arrays(joints, ids),
        # own oblique axes (product frame, 0 where none) and IF along them, + and -
        "axes": axes,
        "if_axis": c.if_axis.astype(np.uint8),
        # (row, i, k): screw k turns out head first through part i's hole (core.threads);
        # kept apart from "if" (the sweeps), which a revision reuses whatever the labels
        "threads": c.threads,
    }
    saved = RelationsResult.save(store, arrays, meta, input_hash)
    return _Round(c, saved, seconds, where, reused)


def _finish(store: Store, state: _Rounds, done: _Round) -> AnalysisSummary:
    """Keep the last round's body geometry for the next analysis; what the analysis reports."""
    c = done.c
    parts, rel, tol = c.parts, c.rel, c.tol
    # for the next analysis (a revision's); the results are stored already, so a failed write
    # of the kept geometry only costs the next analysis the time to compute it
    warnings = []
    try:
        save_geometry(store, c.keys, c.geoms, c.hashes,
                      list(zip(c.vertices, c.faces, strict=True)), state.loaded)
    except DspError as exc:
        warnings.append(f"the body geometry was not kept for the next analysis: {exc}")
    marked = state.marked
    return AnalysisSummary(
        product=store.name,
        parts=len(parts),
        touching_pairs=int(np.triu(rel.CT, 1).sum()),
        seconds=done.seconds,
        narrow_pairs=rel.narrow_pairs,
        triangle_pairs=rel.triangle_pairs,
        workers=done.where,
        reuse=done.reused,
        captive=[*captive_lines(store.name, [m for m in marked
                                             if m[0] not in state.was_marked]),
                 *unmarked_lines([n for n in state.gone if n not in {m[0] for m in marked}]),
                 *declined_lines(store.name, state.declined)],
        warnings=warnings,
        largest_chord=[
            (parts[k].name, float(tol["chord_error"][k]))
            for k in np.argsort(-tol["chord_error"], kind="stable")[:3]
            if tol["chord_error"][k] > 0
        ],
    )


def own_axes(
    vertices: list[np.ndarray], faces: list[np.ndarray], tasks: list[str],
    settings: FrameSettings | None = None, found: list | None = None,
) -> np.ndarray:
    """(N, 3) float: each screw's or bolt's own axis where it is oblique to the product frame
    (within `axis_snap` of a frame axis the frame's directions cover it), 0 elsewhere.
    found : per part, its `fastener_axis` where known (else computed here)."""
    out = np.zeros((len(tasks), 3))
    for k, task in enumerate(tasks):
        if task in THREADED_TASKS and len(faces[k]):
            u = found[k] if found is not None and found[k] is not None else fastener_axis(
                vertices[k], faces[k], settings)
            if snap_axis(u, settings) < 0:
                out[k] = u
    return out


def matrices_json(store: Store) -> tuple[dict, bool]:
    """The matrices as plain JSON data (0/1 integers, [j][i][k]) and whether they are stale."""
    result = load_relations(store, allow_stale=True)
    stale = store.is_stale(result)
    settings = result.settings
    settings["stale"] = stale
    if_, applied = apply_overrides(store, result)
    data = {
        "parts": [int(x) for x in result.parts],
        "names": result.names,
        "directions": result.directions,
        "moves": result.moves,
        "if": if_.astype(int).tolist(),
        "cf": np.asarray(result.cf).astype(int).tolist(),
        "cs": np.asarray(result.cs).astype(int).tolist(),
        "ct": np.asarray(result.ct).astype(int).tolist(),
        "settings": settings,
        # the product's own frame (rows x, y, z in the file's coordinates): "directions" are
        # its axes; "axes" the own oblique axis of each part in it (0 where none) and
        # "if_axis" [0 / 1][i][k] part k moving along +/- its own axis clears part i
        "frame": result.frame.tolist(),
        "axes": result.axes.tolist(),
        "if_axis": computed_if(result)[1].astype(int).tolist(),
        # entries of "if" set by the operator, not computed (`dspstudio overrides`)
        "overrides": applied,
        "tolerances": _tolerances_json(result.chord_error),
    }
    return data, stale


def _tolerances_json(chord_error: list[float]) -> dict:
    """Per-part chord errors and the pair tolerances they give (metres)."""
    chord = np.asarray(chord_error, dtype=float)
    pair = np.where(np.minimum.outer(chord, chord) > 0, np.add.outer(chord, chord), 0.0)
    np.fill_diagonal(pair, 0.0)
    return {"chord_error": chord.tolist(), "pair_tolerance": pair.tolist()}


def run_analysis_for_demo(store: Store, progress: Progress = null_progress, echo=print) -> None:
    """The demo's analysis step: default settings, all cores; echo one line of what it did."""
    echo(analyze(store, progress=progress).describe())
