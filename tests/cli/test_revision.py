"""Design revisions: a re-import keeps the last analysis, analyze computes only changed pairs
(identical to a full analysis), diff names what changed."""

from __future__ import annotations

import json
import sqlite3
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dspstudio.core.assembly import Assembly, Labels, Part, bodies
from dspstudio.core.demo import build_demo
from dspstudio.core.relations import RelationSettings, part_geometry
from dspstudio.core.revision import geometry_hash
from dspstudio.pipeline import revision
from dspstudio.pipeline.analysis import analyze, settings_from_dict
from dspstudio.pipeline.product import import_assembly, import_file
from dspstudio.pipeline.revision import body_key, load_geometry
from dspstudio.store import Store
from tests.conftest import AS1


def _full_again(store: Store) -> dict:
    """The matrices of a full analysis of the same product (nothing reused, no kept geometry)."""
    summary = analyze(store, workers=1, full=True)
    assert summary.reuse is None
    return store.load_result("relations").arrays


def _analysed_bodies(store: Store) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """Body (its part's name) -> (body_key, vertices, faces) of the bodies of the stored
    analysis, as analysed: the set-in parts merged in, turned onto the product frame."""
    meta = store.load_result("relations").meta
    frame, grid = np.array(meta["frame"]), meta["frame_settings"]["grid_decimals"]
    parts, vertices, faces, _ = bodies(store.load_assembly(), meta["set_in"])
    if not np.array_equal(frame, np.eye(3)):
        vertices = [np.round(v @ frame.T, grid) for v in vertices]
    s = settings_from_dict(meta["settings"])
    return {p.name: (body_key(v, f, s), v, f)
            for p, v, f in zip(parts, vertices, faces, strict=True)}


def _body_keys(store: Store) -> dict[str, str]:
    return {name: key for name, (key, _, _) in _analysed_bodies(store).items()}


def _turned_demo():
    """The demo turned 30 degrees about z: its product frame is no longer the file's."""
    demo = build_demo()
    M = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    for p in demo.parts:
        p.vertices = p.vertices @ M.T
    return demo


def _assert_fresh(kept: dict, bodies_: dict, s: RelationSettings) -> None:
    """The kept geometry of every body is `part_geometry` of the analysed mesh, bit for bit."""
    assert set(kept) == {key for key, _, _ in bodies_.values()}
    for key, v, f in bodies_.values():
        g, h = kept[key]
        fresh = part_geometry(v, f, s)
        for name in ("tri", "normal", "lo", "hi", "com", "rmax", "corner_normal", "chord"):
            assert np.array_equal(getattr(g, name), getattr(fresh, name)), name
        assert h == geometry_hash(fresh)


def test_the_geometry_of_unchanged_bodies_is_kept_across_a_revision(projects):
    """analyze keeps each body's geometry (what `part_geometry` gives, bit for bit, of the
    body as analysed: in the product frame, not the file's) by the hash of its mesh; a
    re-import keeps it, the next analysis takes the unchanged bodies' and keeps only the bodies
    it analysed."""
    demo = _turned_demo()
    import_assembly(demo, projects_dir=projects)
    store = Store.open(demo.name, projects)
    analyze(store, workers=1)
    assert not np.allclose(store.load_result("relations").meta["frame"], np.eye(3))
    analysed = _analysed_bodies(store)
    keys = {name: key for name, (key, _, _) in analysed.items()}
    meshes = {key: (v, f) for key, v, f in analysed.values()}
    _assert_fresh(load_geometry(store, meshes), analysed, RelationSettings())
    assert store.info()["results"] == ["relations"]  # the kept geometry is no result
    revised = _turned_demo()
    pulley = next(p for p in revised.parts if "outputpulley" in p.name)
    pulley.vertices = pulley.vertices + np.array([0.0, 0.0, 5e-4])
    import_assembly(revised, projects_dir=projects, force=True)
    assert set(load_geometry(store, meshes)) == set(keys.values())
    analyze(store, workers=1)
    now = _body_keys(store)
    assert now[pulley.name] != keys[pulley.name]
    assert set(store.load_cache([*keys.values(), *now.values()])) == set(now.values())


def test_kept_geometry_is_missed_on_other_settings_another_version_or_a_bad_row(
        cli, projects, monkeypatch):
    """The key covers the settings and the code's version: another crease angle or a bumped
    GEOMETRY_VERSION finds nothing kept; a row lacking a field (as an older version's would)
    is computed again; analyze --full writes every row anew, a bad one too. The matrices are
    those of a full analysis throughout."""
    demo = build_demo()
    import_assembly(demo, projects_dir=projects)
    store = Store.open(demo.name, projects)
    analyze(store, workers=1)
    full = store.load_result("relations").arrays
    analysed = _analysed_bodies(store)
    meshes = {key: (v, f) for key, v, f in analysed.values()}
    s = RelationSettings()
    assert set(load_geometry(store, meshes)) == set(meshes)
    other = replace(s, crease_angle=s.crease_angle / 2)
    assert not set(load_geometry(store, {body_key(v, f, other): (v, f)
                                         for _, v, f in analysed.values()}))
    with monkeypatch.context() as m:
        m.setattr(revision, "GEOMETRY_VERSION", revision.GEOMETRY_VERSION + 1)
        bumped = {body_key(v, f, s): (v, f) for _, v, f in analysed.values()}
        assert not set(bumped) & set(meshes) and not load_geometry(store, bumped)
        analyze(store, workers=1)  # computes every body, keeps them under the new keys
        _same(store.load_result("relations").arrays, full)
        assert set(store.load_cache([*meshes, *bumped])) == set(bumped)
    analyze(store, workers=1)
    first = next(iter(meshes))
    rows = store.load_cache(list(meshes))
    rows[first].pop("chord")  # a field the row lacks
    store.save_cache(rows)
    assert set(load_geometry(store, meshes)) == set(meshes) - {first}
    cli("analyze", "-p", demo.name, "--workers", "1")
    _same(store.load_result("relations").arrays, full)
    _assert_fresh(load_geometry(store, meshes), analysed, s)
    rows = store.load_cache(list(meshes))
    bad = rows[first]["chord"] = rows[first]["chord"] + 1e-3  # of the right shape, gone bad
    store.save_cache(rows)
    cli("analyze", "-p", demo.name, "--workers", "1")  # takes it (it cannot tell)
    assert np.array_equal(store.load_cache([first])[first]["chord"], bad)
    cli("analyze", "-p", demo.name, "--workers", "1", "--full")  # the escape hatch
    _same(store.load_result("relations").arrays, full)
    _assert_fresh(load_geometry(store, meshes), analysed, s)


def test_a_failed_write_of_the_kept_geometry_only_warns(cli, projects):
    """The results are stored before the geometry is kept: where keeping it fails, analyze
    says so and succeeds (here SQLite refuses every cache row, by a trigger)."""
    demo = build_demo()
    import_assembly(demo, projects_dir=projects)
    con = sqlite3.connect(projects / f"{demo.name}.dsp")
    con.execute("CREATE TRIGGER no_cache BEFORE INSERT ON geometry_cache "
                "BEGIN SELECT RAISE(ABORT, 'no room for the cache'); END")
    con.commit()
    con.close()
    out = cli("analyze", "-p", demo.name, "--workers", "1").stdout
    assert "warning: the body geometry was not kept for the next analysis" in out
    store = Store.open(demo.name, projects)
    assert store.load_result("relations") is not None and not store.is_stale(
        store.load_result("relations"))
    assert not store.load_cache(list(_body_keys(store).values()))


def _same(a: dict, b: dict) -> None:
    for k in ("parts", "if", "cf", "cs", "ct", "joints"):
        assert np.array_equal(a[k], b[k]), k


def test_demo_with_a_changed_pulley(cli, projects):
    demo = build_demo()
    import_assembly(demo, projects_dir=projects)
    store = Store.open(demo.name, projects)
    analyze(store, workers=1)
    revised = build_demo()
    pulley = next(p for p in revised.parts if "outputpulley" in p.name)
    pulley.vertices = pulley.vertices + np.array([0.0, 0.0, 5e-4])  # 0.5 mm up its shaft
    import_assembly(revised, projects_dir=projects, force=True)
    d = json.loads(cli("diff", "-p", demo.name, "--json").stdout)
    assert d["changed"] == [pulley.name] and not d["added"] and not d["removed"]
    out = cli("analyze", "-p", demo.name, "--workers", "1").stdout
    assert "reused 276 of 300 pairs" in out and "saved" in out
    incremental = store.load_result("relations").arrays
    _same(incremental, _full_again(store))
    d = json.loads(cli("diff", "-p", demo.name, "--json").stdout)
    assert not d["changed"] and d["since"] == "relations"


@pytest.mark.slow
def test_as1_with_a_bolt_moved_and_a_part_added(cli, projects, tmp_path):
    import_file(AS1, name="as1", projects_dir=projects)
    store = Store.open("as1", projects)
    analyze(store, workers=1)
    revised = store.load_assembly()
    bolt = next(p for p in revised.parts if p.name == "bolt_1")
    bolt.vertices = bolt.vertices + np.array([0.0, 0.0, 1e-3])
    block = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    top = max(float(p.vertices[:, 2].max()) for p in revised.parts)
    block.apply_translation([0.0, 0.0, top + 0.005])
    parts = [Part(name=p.name, path=p.path, vertices=p.vertices, faces=p.faces, labels=p.labels)
             for p in revised.parts]
    parts.append(Part(name="spacer_block", path="/spacer_block", vertices=block.vertices,
                      faces=block.faces))
    revised.parts = parts
    import_assembly(revised, projects_dir=projects, force=True)
    d = json.loads(cli("diff", "-p", "as1", "--json").stdout)
    assert d["changed"] == ["bolt_1"] and d["added"] == ["spacer_block"]
    summary = analyze(store, workers=1)
    assert summary.reuse is not None and summary.reuse["changed"] == 2
    _same(store.load_result("relations").arrays, _full_again(store))


def _as1_revised(store: Store):
    """AS1 with bolt_1 moved 1 mm up and the rod removed, and its part names."""
    revised = store.load_assembly()
    bolt = next(p for p in revised.parts if p.name == "bolt_1")
    bolt.vertices = bolt.vertices + np.array([0.0, 0.0, 1e-3])
    revised.parts = [Part(name=p.name, path=p.path, vertices=p.vertices, faces=p.faces,
                          labels=p.labels) for p in revised.parts if p.name != "rod"]
    return revised


def test_as1_plans_of_the_earlier_revision_stay_readable(cli, projects):
    import_file(AS1, name="as1", projects_dir=projects)
    store = Store.open("as1", projects)
    cli("analyze", "-p", "as1", "--workers", "1")
    cli("plan", "-p", "as1", "--generations", "5", "--iterations", "1", "--population", "20",
        "--seed", "1")
    planned = json.loads(cli("show", "-p", "as1", "--run", "1", "--json").stdout)
    assert planned["revision"] == 1 and "revision_change" not in planned
    assert store.revision() == 1
    import_assembly(store.load_assembly(), projects_dir=projects, force=True)
    assert store.revision() == 1  # the same parts again: no new revision
    import_assembly(_as1_revised(store), projects_dir=projects, force=True)
    assert store.revision() == 2
    runs = json.loads(cli("runs", "-p", "as1", "--json").stdout)
    assert [(r["run"], r["revision"], r["stale"]) for r in runs] == [(1, 1, True)]
    table = cli("runs", "-p", "as1").stdout
    assert "1 (old)" in table and "now at revision 2" in table
    shown = json.loads(cli("show", "-p", "as1", "--run", "1", "--json").stdout)
    assert shown["revision"] == 1 and shown["stale"]
    assert shown["revision_change"] == {"since": 1, "now": 2, "added": [], "removed": ["rod"],
                                        "changed": ["bolt_1"]}
    # the steps keep the names they were planned with (ids are reused by the new revision)
    assert [st["name"] for st in shown["steps"]] == planned["names"] == shown["names"]
    assert "rod" in shown["names"]
    out = cli("show", "-p", "as1", "--run", "1").stdout
    assert ("run 1: revision 1 (the product is now at revision 2): parts changed since: "
            "changed bolt_1; removed rod") in " ".join(out.split())
    # reading it is all: export, choose and alternatives say why not
    for args in (["export", "-p", "as1", "--json", str(projects / "p.json")],
                 ["choose", "-p", "as1", "--run", "1", "--sequence",
                  ",".join(map(str, planned["sequence"]))]):
        failed = cli(*args, ok=False)
        assert failed.exit_code == 1 and "planned on revision 1" in failed.output, args
    d = json.loads(cli("diff", "-p", "as1", "--json").stdout)
    assert d["changed"] == ["bolt_1"] and d["removed"] == ["rod"]
    assert "rod" in d["plan"]["steps_touched"]
    # a plan of the new revision is of revision 2; the old one still reads
    cli("analyze", "-p", "as1", "--workers", "1")
    cli("plan", "-p", "as1", "--generations", "5", "--iterations", "1", "--population", "20",
        "--seed", "1")
    runs = json.loads(cli("runs", "-p", "as1", "--json").stdout)
    assert [(r["run"], r["revision"], r["stale"]) for r in runs] == [(1, 1, True), (2, 2, False)]
    latest = json.loads(cli("show", "-p", "as1", "--json").stdout)
    assert latest["revision"] == 2 and "rod" not in latest["names"]
    store.close()



MM = 1e-3


def _ring(hole: float, z0: float, z1: float) -> trimesh.Trimesh:
    """A round plate of radius 7 mm from z0 to z1 with a hole of radius `hole` on the z axis."""
    m = trimesh.creation.annulus(r_min=hole, r_max=7 * MM, height=z1 - z0, sections=48)
    m.apply_translation([0, 0, (z0 + z1) / 2])
    return m


def _thread_product(head: float, cap: bool) -> Assembly:
    """A screw (a modelled thread from r 0.85 to 1.1 mm, a head of radius `head`) through the
    1.0 mm hole of a switch into a frame it taps, a cover over its head, and a box far off
    whose faces set the product frame to the file's. With `cap` the switch also has a cap
    over the head with a 1.5 mm hole: a 1.9 mm head cannot pass it, thread or none. The
    operator says no part is permanent (no trapped group is set in a host)."""
    profile = [(0.0, -10.0), (0.85, -10.0)]
    for z in np.arange(-10.0, 0.0, 0.5):
        profile += [(1.1, z + 0.25), (0.85, z + 0.5)]
    profile += [(head / MM, 0.0), (head / MM, 2.0), (0.0, 2.0)]
    screw = trimesh.creation.revolve(np.array(profile) * MM, sections=48)
    switch = _ring(1.0 * MM, -5.8 * MM, 0.0)
    if cap:
        switch = trimesh.util.concatenate([switch, _ring(1.5 * MM, 2.2 * MM, 2.8 * MM)])
    box = trimesh.creation.box(extents=(0.06, 0.06, 0.01))
    box.apply_translation([0.1, 0.0, 0.0])
    meshes = {"screw_1": (screw, "screw"), "switch": (switch, "graspable"),
              "cover": (_ring(0.5 * MM, 3 * MM, 5 * MM), "plate"),
              "frame": (_ring(0.9 * MM, -10 * MM, -5.8 * MM), "graspable"),
              "base": (box, "graspable")}
    parts = [Part(name=n, path=f"/{n}", vertices=np.asarray(m.vertices, dtype=float),
                  faces=np.asarray(m.faces, dtype=np.int64),
                  labels=Labels(task=task,
                                source={"task": "operator", "permanent": "operator"}))
             for n, (m, task) in meshes.items()]
    return Assembly(name="threaded", parts=parts)


def _threads(store: Store) -> set[tuple[str, str]]:
    """(screw, part) of each thread pass of the stored analysis."""
    r = store.load_result("relations")
    names = r.meta["names"]
    return {(names[k], names[i]) for _, i, k in r.arrays["threads"].tolist()}


def _revise(store: Store, projects, **kw) -> None:
    """Re-import the threaded product as `_thread_product(**kw)` and analyse it: one part
    changed, the others' pairs reused; every matrix and thread pass that of --full."""
    import_assembly(_thread_product(**kw), projects_dir=projects, force=True)
    summary = analyze(store, workers=1)
    assert summary.reuse is not None and summary.reuse["changed"] == 1
    incremental = store.load_result("relations")
    full = _full_again(store)
    _same(incremental.arrays, full)
    for k in ("threads", "axes", "if_axis"):
        assert np.array_equal(incremental.arrays[k], full[k]), k
    store.save_result("relations", incremental.arrays, incremental.meta, incremental.input_hash)


def test_kept_thread_tests_are_taken_only_where_the_screw_and_the_part_are_as_tested(projects):
    """analyze keeps each thread test (a screw's core against a part blocking it) by the hash of
    both as tested; a revision takes the tests of the pairs unchanged and makes the others.
    The switch given a cap over the head (the unchanged screw's core no longer passes it),
    then the screw given a smaller head (its core passes the unchanged switch again): the
    thread passes follow, and every matrix is that of --full. A kept test is taken (one gone
    bad is read as it is, as the kept geometry is), and --full makes every test again."""
    import_assembly(_thread_product(head=1.9 * MM, cap=False), projects_dir=projects)
    store = Store.open("threaded", projects)
    analyze(store, workers=1)
    meta = store.load_result("relations").meta
    assert np.array_equal(meta["frame"], np.eye(3))
    assert _threads(store) == {("screw_1", "switch")}  # its core through the switch's hole
    assert len(meta["thread_tests"]) == 2  # against the switch and the cover over its head
    _revise(store, projects, head=1.9 * MM, cap=True)
    assert _threads(store) == set()  # the head does not pass the switch's cap
    _revise(store, projects, head=1.4 * MM, cap=True)
    assert _threads(store) == {("screw_1", "switch")}  # a 1.4 mm head does
    # the kept tests are taken: gone bad in the store, they are read as they are ...
    r = store.load_result("relations")
    keys = _body_keys(store)
    assert {i for _, i, _ in r.meta["thread_tests"]} == {keys["switch"], keys["cover"]}
    bad = [[f, i, not p] for f, i, p in r.meta["thread_tests"]]
    store.save_result("relations", r.arrays, {**r.meta, "thread_tests": bad}, r.input_hash)
    revised = _thread_product(head=1.4 * MM, cap=True)
    base = next(p for p in revised.parts if p.name == "base")
    base.vertices = base.vertices + np.array([1e-3, 0.0, 0.0])  # far from the screw
    import_assembly(revised, projects_dir=projects, force=True)
    analyze(store, workers=1)
    assert _threads(store) == {("screw_1", "cover")}
    # ... and --full makes every test again
    analyze(store, workers=1, full=True)
    assert _threads(store) == {("screw_1", "switch")}


def test_a_forced_reimport_says_which_results_it_dropped_and_what_to_run(cli, projects):
    # an unchanged file imported again: the analysis, the motions and the tools of the parts as
    # they were are gone (their ids are new), and the user is told, with the commands to run;
    # the operator's joint edits (by part name) stay for the next analysis
    from dspstudio.store import Store
    from tests.conftest import AS1

    cli("import", AS1, "--name", "cc")
    cli("analyze", "-p", "cc", "--workers", "1")
    with Store.open("cc", projects) as store:
        store.save_result("joint_edits", {}, {"edits": []}, "")
    out = cli("import", AS1, "--name", "cc", "--force")
    said = " ".join(out.stdout.split())
    assert "the results of the parts as they were (relations) are dropped" in said
    assert "run `dspstudio analyze -p cc`" in said
    kinds = set(Store.open("cc", projects).info()["results"])
    assert "relations" not in kinds and "joint_edits" in kinds
    cli("analyze", "-p", "cc", "--workers", "1")
    r = cli("plan", "-p", "cc", "--generations", "5", "--iterations", "1", "--population", "20")
    assert "note: planned without robot motions" in " ".join(r.stderr.split())
