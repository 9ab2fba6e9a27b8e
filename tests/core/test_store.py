"""The product store: transactions, re-import, staleness, and two processes side by side."""

import sqlite3
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from dspstudio.core.cad import load_cad
from dspstudio.errors import DspError
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store
from tests.conftest import AS1, ROOT, file_digest


@pytest.fixture
def as1_store(projects):
    import_assembly(load_cad(AS1, name="as1"), projects_dir=projects)
    with Store.open("as1", projects) as store:
        yield store


def test_parts_round_trip_meshes_and_mass_properties(as1_store):
    assembly = as1_store.load_assembly()
    original = {p.name: p for p in load_cad(AS1).parts}
    assert len(assembly.parts) == 18
    for part in assembly.parts:
        np.testing.assert_array_equal(part.vertices, original[part.name].vertices)
        np.testing.assert_array_equal(part.faces, original[part.name].faces)
    table = {r["name"]: r for r in as1_store.part_table()}
    plate = table["plate"]
    assert plate["watertight"] and plate["volume"] > 0
    np.testing.assert_allclose(plate["com"], original["plate"].mesh.center_mass)
    assert plate["path"] == "as1/plate_1"


def test_failed_label_write_changes_nothing(as1_store):
    before = as1_store.part_table()
    bolt = next(r["id"] for r in before if r["name"] == "bolt")
    with pytest.raises(DspError, match="unknown part id"):
        as1_store.set_labels([bolt, 999], task="screw")
    assert as1_store.part_table() == before


def test_second_base_is_refused(as1_store):
    ids = {r["name"]: r["id"] for r in as1_store.part_table()}
    as1_store.set_labels([ids["plate"]], base=True)
    with pytest.raises(DspError, match="already the base part"):
        as1_store.set_labels([ids["rod"]], base=True)
    assert [r["name"] for r in as1_store.part_table() if r["base"]] == ["plate"]


def test_failed_reimport_leaves_store_as_it_was(as1_store):
    path = as1_store.path
    as1_store.close()
    digest = file_digest(path)
    broken = load_cad(AS1, name="as1")
    broken.parts[5].vertices = None  # fails half way through writing the parts
    with pytest.raises(DspError, match="no finite vertices"):
        import_assembly(broken, projects_dir=path.parent, force=True)
    with Store.open(path) as store:
        assert len(store.part_table()) == 18
    assert file_digest(path) == digest


def test_label_edit_marks_results_stale(as1_store):
    as1_store.save_result("relations", {"ct": np.eye(3)}, {"settings": {}},
                          as1_store.assembly_hash())
    result = as1_store.load_result("relations")
    assert not as1_store.is_stale(result)
    np.testing.assert_array_equal(result.arrays["ct"], np.eye(3))
    rod = next(r["id"] for r in as1_store.part_table() if r["name"] == "rod")
    as1_store.set_labels([rod], ignore=True)
    assert as1_store.is_stale(as1_store.load_result("relations"))


def test_runs_are_kept_in_order(as1_store):
    h = as1_store.assembly_hash()
    first = as1_store.save_run("plan", {"seed": 0}, {"best": [1, 2]}, {"x": np.arange(3)}, h)
    second = as1_store.save_run("plan", {"seed": 1}, {"best": [2, 1]}, {}, h)
    assert [r.id for r in as1_store.list_runs("plan")] == [first, second]
    assert as1_store.load_run().id == second
    np.testing.assert_array_equal(as1_store.load_run(first).arrays["x"], np.arange(3))
    with pytest.raises(DspError, match="unknown run"):
        as1_store.load_run(9999)


def test_a_run_summary_is_replaced_whole_and_its_arrays_stay(as1_store):
    h = as1_store.assembly_hash()
    run = as1_store.save_run("plan", {"seed": 0}, {"best": [1, 2]}, {"x": np.arange(3)}, h)
    as1_store.set_run_summary(run, {"best": [2, 1], "searched": {"best": [1, 2]}})
    again = as1_store.load_run(run)
    assert again.summary == {"best": [2, 1], "searched": {"best": [1, 2]}}
    np.testing.assert_array_equal(again.arrays["x"], np.arange(3))
    assert again.input_hash == h and again.settings == {"seed": 0}
    with pytest.raises(DspError, match="unknown run"):
        as1_store.set_run_summary(9999, {})


WRITER = textwrap.dedent(
    """
    import sys
    from dspstudio.store import Store
    store = Store.open(sys.argv[1])
    ids = [r["id"] for r in store.part_table()]
    for n in range(60):
        store.set_labels([ids[n % len(ids)]], value=bool(n % 2))
        store.save_result("writer", {}, {"n": n}, store.assembly_hash())
    print("writer done")
    """
)


def test_two_processes_work_side_by_side(as1_store):
    """A second process writes while this one reads and writes: WAL + busy timeout."""
    process = subprocess.Popen([sys.executable, "-c", WRITER, str(as1_store.path)], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rod = next(r["id"] for r in as1_store.part_table() if r["name"] == "rod")
    reads = 0
    while process.poll() is None or reads < 20:
        assert len(as1_store.part_table()) == 18
        as1_store.set_labels([rod], flexible=bool(reads % 2))
        reads += 1
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert "writer done" in out
    assert as1_store.load_result("writer").meta == {"n": 59}
    mode = as1_store.engine.connect().exec_driver_sql("PRAGMA journal_mode").scalar()
    assert mode == "wal"


def test_label_and_override_edits_are_undone_and_redone(as1_store):
    store = as1_store
    rows = {r["name"]: r for r in store.part_table()}
    rod, plate = rows["rod"]["id"], rows["plate"]["id"]
    hash0 = store.plan_hash()
    store.set_labels([rod], task="manual", value=True)
    store.set_override("rod", "plate", "+z", True, "cut by hand")
    store.apply_edits([([plate], {"base": True})], [("rod", "plate", "-z", True, "")])
    assert [h["what"] for h in store.history()][:2] == ["labels of rod: task manual, value",
                                                        "override rod +z plate"]  # fmt: skip
    assert store.undo() == "edits"  # one action, one step: the grouped edits together
    assert not next(r for r in store.part_table() if r["id"] == plate)["base"]
    assert [(o.direction) for o in store.list_overrides()] == ["+z"]
    assert store.undo() == "override rod +z plate" and store.list_overrides() == []
    assert store.redo() == "override rod +z plate" and len(store.list_overrides()) == 1
    assert store.undo() and store.undo() == "labels of rod: task manual, value"
    again = next(r for r in store.part_table() if r["id"] == rod)
    assert again["task"] == rows["rod"]["task"] and not again["value"]
    assert again["label_source"] == rows["rod"]["label_source"]
    assert store.plan_hash() == hash0 and store.undo() is None
    assert store.redo() == "labels of rod: task manual, value"
    store.set_labels([rod], flexible=True)  # a new edit: the undone ones cannot come back
    assert store.redo() is None
    assert [h["undone"] for h in store.history()] == [False, False]


def test_an_edit_changed_since_is_not_undone(as1_store, projects):
    rod = next(r["id"] for r in as1_store.part_table() if r["name"] == "rod")
    as1_store.set_labels([rod], value=True)
    con = sqlite3.connect(projects / "as1.dsp")  # changed behind the history's back
    con.execute("UPDATE parts SET value = 0 WHERE id = ?", (rod,))
    con.commit()
    con.close()
    with pytest.raises(DspError, match="changed since"):
        as1_store.undo()


def test_a_store_of_schema_version_3_gets_the_history_table(projects):
    from dspstudio.store import SCHEMA_VERSION

    import_assembly(load_cad(AS1, name="as1"), projects_dir=projects)
    path = projects / "as1.dsp"
    con = sqlite3.connect(path)
    con.execute("DROP TABLE edits")
    con.execute("DROP TABLE revisions")
    con.execute("DROP TABLE geometry_cache")
    con.execute("ALTER TABLE runs DROP COLUMN revision")
    con.execute("DELETE FROM schema_version")  # as version 3 had it
    con.execute("INSERT INTO schema_version (version, created) VALUES (3, '2026-06-01')")
    con.commit()
    con.close()
    with Store.open(path) as store:
        rod = next(r["id"] for r in store.part_table() if r["name"] == "rod")
        store.set_labels([rod], value=True)
        assert store.undo() == "labels of rod: value"
    con = sqlite3.connect(path)
    assert con.execute("SELECT max(version) FROM schema_version").fetchone() == (SCHEMA_VERSION,)
    assert SCHEMA_VERSION == 6


def test_a_store_of_schema_version_4_gets_revisions_and_keeps_its_runs(projects):
    import_assembly(load_cad(AS1, name="as1"), projects_dir=projects)
    path = projects / "as1.dsp"
    with Store.open(path) as store:
        h = store.assembly_hash()
        run = store.save_run("plan", {}, {"names": ["rod"]}, {}, h)
    con = sqlite3.connect(path)
    con.execute("DROP TABLE revisions")
    con.execute("DROP TABLE geometry_cache")
    con.execute("ALTER TABLE runs DROP COLUMN revision")
    con.execute("DELETE FROM schema_version")  # as version 4 had it
    con.execute("INSERT INTO schema_version (version, created) VALUES (4, '2026-11-01')")
    con.commit()
    con.close()
    with Store.open(path) as store:
        assert store.revision() == 1 and store.load_run(run).revision == 1
        assert store.revision_change(1) is None
        revised = store.load_assembly()  # the rod moved: revision 2, the run stays of 1
        rod = next(p for p in revised.parts if p.name == "rod")
        rod.vertices = rod.vertices + 1e-3
        import_assembly(revised, projects_dir=projects, force=True)
        assert store.revision() == 2 and [r.revision for r in store.list_runs()] == [1]
        change = store.revision_change(1)
        assert (change.added, change.removed, change.changed) == ([], [], ["rod"])
        assert store.load_run(store.save_run("plan", {}, {}, {}, h)).revision == 2


def test_hashes_are_kept_until_the_store_changes_here_or_elsewhere(as1_store):
    first = as1_store.assembly_hash()
    assert as1_store.assembly_hash() == first  # no change: the same, without recomputing
    rod = next(r["id"] for r in as1_store.part_table() if r["name"] == "rod")
    with Store.open(as1_store.path) as other:  # another connection (as another process)
        other.set_labels([rod], value=True)
    second = as1_store.assembly_hash()
    assert second != first
    as1_store.set_labels([rod], value=False)  # this store's own commit
    assert as1_store.assembly_hash() == first
    assert as1_store.plan_hash() == first  # no overrides: the plan hash is the assembly's



def test_a_saved_result_keeps_the_parts_hash_a_part_changed_elsewhere_does_not(as1_store):
    """A result is no part: the parts' hash known before saving one holds after it (not read
    and computed again), but where another connection changed a part before the save, the
    next hash is computed again and is the new one."""
    computed = []
    compute = as1_store._assembly_hash
    as1_store._assembly_hash = lambda: computed.append(1) or compute()
    first = as1_store.assembly_hash()
    saved = as1_store.save_result("relations", {"x": np.arange(3)}, {"m": (1, 2)}, first)
    assert as1_store.assembly_hash() == first and len(computed) == 1
    assert saved.meta == {"m": [1, 2]} == as1_store.load_result("relations").meta
    rod = next(r["id"] for r in as1_store.part_table() if r["name"] == "rod")
    with Store.open(as1_store.path) as other:  # another connection (as another process)
        other.set_labels([rod], value=True)
    as1_store.save_result("relations", {"x": np.arange(3)}, {}, first)
    assert as1_store.assembly_hash() != first and len(computed) == 2
    with Store.open(as1_store.path) as fresh:
        assert fresh.assembly_hash() == as1_store.assembly_hash()

def test_a_store_of_schema_version_5_gets_the_geometry_cache_and_drops_its_cache_rows(
        as1_store, projects):
    """Version 5 kept the body geometry as result rows "cache:<key>": the upgrade drops them
    (the next analysis computes the geometry again) and keeps the results."""
    path = projects / "as1.dsp"
    as1_store.save_result("relations", {"x": np.arange(3)}, {"m": 1}, "h")
    as1_store.close()
    con = sqlite3.connect(path)
    con.execute("DROP TABLE geometry_cache")
    con.execute("INSERT INTO results (kind, created, input_hash, meta, arrays) "
                "VALUES ('cache:0123', '2026-12-01', '', '[]', x'')")
    con.execute("DELETE FROM schema_version")  # as version 5 had it
    con.execute("INSERT INTO schema_version (version, created) VALUES (5, '2026-12-01')")
    con.commit()
    con.close()
    with Store.open(path) as store:
        assert store.info()["results"] == ["relations"]
        assert np.array_equal(store.load_result("relations").arrays["x"], np.arange(3))
        entries = _cache_entries(2)
        store.save_cache(entries)
        assert set(store.load_cache(list(entries))) == set(entries)
    con = sqlite3.connect(path)
    assert con.execute("SELECT max(version) FROM schema_version").fetchone() == (6,)
    assert con.execute("SELECT count(*) FROM results WHERE kind LIKE 'cache:%'").fetchone() == (0,)
    con.close()


def _cache_entries(seed: int) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return {f"k{i}": {"a": rng.random((50, 3)), "b": rng.integers(0, 9, 7)} for i in range(4)}


def test_two_stores_saving_the_same_cache_at_once_both_succeed(as1_store, projects):
    """Two analyses of one product (the TUI's and a CLI's) keep the same bodies' geometry at
    the same moment: both read that the cache lacks the rows, wait for the write lock (held
    here by a third connection), and the second to write finds the first's rows: no error,
    the store sound, the rows the first's."""
    import threading

    from dspstudio.store import integrity_problem

    path = projects / "as1.dsp"
    entries = _cache_entries(0)
    a, b = Store.open(path), Store.open(path)
    lock = sqlite3.connect(path, isolation_level=None)
    lock.execute("BEGIN IMMEDIATE")
    errors = []

    def save(store: Store) -> None:
        try:
            store.save_cache(entries)
        except Exception as exc:  # noqa: BLE001 -- the test reports it
            errors.append(exc)

    threads = [threading.Thread(target=save, args=(s,)) for s in (a, b)]
    for t in threads:
        t.start()
    time.sleep(1.0)  # both have read the cache and wait for the lock
    lock.execute("COMMIT")
    lock.close()
    for t in threads:
        t.join(60)
    assert errors == []
    for store in (a, b):
        got = store.load_cache(list(entries))
        assert set(got) == set(entries)
        for k, arrays in entries.items():
            for name, v in arrays.items():
                assert np.array_equal(got[k][name], v) and got[k][name].dtype == v.dtype
        store.close()
    assert integrity_problem(path) is None


def test_two_stores_saving_a_new_result_at_once_both_succeed(as1_store, projects):
    """The first analysis of a product run twice at once (the TUI's and a CLI's): both find no
    result of the kind and wait for the lock; the second replaces the first's."""
    import threading

    path = projects / "as1.dsp"
    a, b = Store.open(path), Store.open(path)
    lock = sqlite3.connect(path, isolation_level=None)
    lock.execute("BEGIN IMMEDIATE")
    errors = []

    def save(store: Store, n: int) -> None:
        try:
            store.save_result("relations", {"x": np.arange(n)}, {"n": n}, "h")
        except Exception as exc:  # noqa: BLE001 -- the test reports it
            errors.append(exc)

    threads = [threading.Thread(target=save, args=(s, n)) for s, n in ((a, 3), (b, 4))]
    for t in threads:
        t.start()
    time.sleep(1.0)
    lock.execute("COMMIT")
    lock.close()
    for t in threads:
        t.join(60)
    assert errors == []
    r = a.load_result("relations")
    assert r.meta["n"] in (3, 4) and np.array_equal(r.arrays["x"], np.arange(r.meta["n"]))
    assert b.info()["results"] == ["relations"]
    a.close()
    b.close()


def test_a_cache_row_whose_layout_does_not_match_its_bytes_is_a_miss(as1_store, projects):
    entries = _cache_entries(1)
    as1_store.save_cache(entries)
    con = sqlite3.connect(projects / "as1.dsp")
    con.execute("UPDATE geometry_cache SET arrays = substr(arrays, 1, length(arrays) - 8) "
                "WHERE key = 'k0'")
    con.execute("UPDATE geometry_cache SET layout = 'not json' WHERE key = 'k1'")
    con.execute("""UPDATE geometry_cache SET layout = '[["a", "|O", [50, 3]], ["b", "<i8", [7]]]'
                   WHERE key = 'k2'""")
    con.commit()
    con.close()
    assert set(as1_store.load_cache(list(entries))) == {"k3"}
    as1_store.save_cache({k: entries[k] for k in ("k0", "k1")}, keep=["k3"])  # written anew
    assert set(as1_store.load_cache(list(entries))) == {"k0", "k1", "k3"}  # k2 dropped
    as1_store.save_cache({"k3": entries["k3"]})  # the others dropped
    assert set(as1_store.load_cache(list(entries))) == {"k3"}
    assert all(np.array_equal(as1_store.load_cache(["k3"])["k3"][n], v)
               for n, v in entries["k3"].items())
