"""The store under hostile conditions: bad product names, damaged and old files, and kill -9 of
analyze, simulate and plan at seeded random moments. Nothing is lost, nothing is corrupted."""

from __future__ import annotations

import contextlib
import json
import os
import random
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import trimesh

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import SCHEMA_VERSION, Store, integrity_problem
from tests.conftest import AS1, file_digest

DSP = str(Path(sys.executable).with_name("dspstudio"))


def tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture
def box_stl(tmp_path) -> Path:
    path = tmp_path / "box.stl"
    trimesh.creation.box((10, 20, 5)).export(path)
    return path


REJECTED = ["a/b", "../escape", "x.dsp", "q?x", "h#x", "p%41x", "x" * 300, "with space",
            "ünïcode", "", ".hidden", "-lead", "tab\tname"]


@pytest.mark.parametrize("name", REJECTED)
def test_a_rejected_name_writes_nothing(cli, projects, tmp_path, box_stl, name):
    before = tree(tmp_path)
    result = cli("import", box_stl, "--name", name, ok=False)
    assert result.exit_code == 1
    assert result.output.startswith("error: invalid product name"), result.output
    assert "letters, digits, - and _" in result.output
    assert len(result.output.strip().splitlines()) <= 2 and "Traceback" not in result.output
    assert tree(tmp_path) == before


def test_accepted_names_round_trip_through_products(cli, projects, box_stl):
    names = ["as1", "AS1-v2_final", "9lives", "x" * 80]
    for name in names:
        cli("import", box_stl, "--name", name)
    listed = cli("products", "--json").output
    assert sorted(r["name"] for r in json.loads(listed)) == sorted(names)
    for name in names:
        assert json.loads(cli("parts", "-p", name, "--json").output)[0]["name"] == "box"


def test_a_file_name_that_is_no_valid_name_gives_one(cli, projects, tmp_path, box_stl):
    odd = tmp_path / "My Gearbox (rev 2).stl"
    box_stl.rename(odd)
    assert "imported My-Gearbox-rev-2" in cli("import", odd).output
    assert (projects / "My-Gearbox-rev-2.dsp").is_file()


def damage(path: Path, seed: int = 0) -> None:
    """Overwrite every page of an SQLite file but the first two and the last two with random
    bytes (so every table is hit, whatever the layout)."""
    rng = np.random.default_rng(seed)
    pages = path.stat().st_size // 4096
    with open(path, "r+b") as f:
        f.seek(4096 * 2)
        f.write(rng.bytes(4096 * max(4, pages - 4)))


@pytest.fixture
def damaged(cli, projects):
    """Two products: `good` and `bad` (a copy of good, with pages overwritten)."""
    import_assembly(build_demo(), projects_dir=projects)
    cli("analyze", "-p", "demo", "--workers", "1")
    (projects / "demo.dsp").rename(projects / "good.dsp")
    bad = projects / "bad.dsp"
    bad.write_bytes((projects / "good.dsp").read_bytes())
    damage(bad)
    return bad


@pytest.mark.parametrize("command", [
    ["runs"], ["parts"], ["show"], ["matrices", "--json"], ["analyze", "--workers", "1"],
    ["plan", "--generations", "2", "--iterations", "1"],
])
def test_a_damaged_store_gives_one_line_and_stays_as_it_was(cli, damaged, command):
    digest = file_digest(damaged)
    result = cli(*command[:1], "-p", "bad", *command[1:], ok=False)
    assert result.exit_code == 1, result.output
    lines = [x for x in result.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert "is damaged" in lines[0] and "--force" in lines[0]
    assert file_digest(damaged) == digest


def test_products_lists_the_sound_stores_beside_a_damaged_one(cli, damaged):
    rows = {r["name"]: r for r in json.loads(cli("products", "--json").output)}
    assert rows["good"]["parts"] == 30 and "relations" in rows["good"]["results"]
    assert "is damaged" in rows["bad"]["error"]


def test_import_force_onto_a_damaged_store_keeps_it_aside(cli, projects, damaged, box_stl):
    digest = file_digest(damaged)
    out = cli("import", box_stl, "--name", "bad", "--force").output
    assert "kept as" in out and "bad.dsp.damaged" in out
    assert file_digest(projects / "bad.dsp.damaged") == digest  # nothing lost
    assert integrity_problem(projects / "bad.dsp") is None
    assert "box" in cli("parts", "-p", "bad").output


def test_a_file_that_is_no_store_is_named_as_such(cli, projects):
    (projects / "notes.dsp").write_text("not a database, just text\n" * 100)
    result = cli("parts", "-p", "notes", ok=False)
    assert result.exit_code == 1 and "not a dspstudio store (not an SQLite file)" in result.output


def test_a_store_of_schema_version_1_is_upgraded_in_place(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    path = projects / "demo.dsp"
    con = sqlite3.connect(path)
    con.execute("ALTER TABLE parts DROP COLUMN permanent")  # as version 1 had it
    con.execute("DROP TABLE overrides")
    con.execute("DROP TABLE revisions")
    con.execute("DROP TABLE geometry_cache")
    con.execute("ALTER TABLE runs DROP COLUMN revision")
    con.execute("DELETE FROM schema_version")
    con.execute("INSERT INTO schema_version (version, created) VALUES (1, '2026-01-01')")
    con.commit()
    con.close()
    with Store.open(path) as store:
        rows = store.part_table()
        assert len(rows) == 30 and not any(r["permanent"] for r in rows)
    cli("label", "-p", "demo", rows[0]["name"], "--ignore")  # and it is writable as before
    version = sqlite3.connect(path).execute("SELECT max(version) FROM schema_version").fetchone()
    assert version == (SCHEMA_VERSION,)


@contextlib.contextmanager
def read_only(path: Path):
    """`path` read-only for this process: chmod for a user, the immutable attribute for root
    (root writes through permissions); skipped where neither holds."""
    if os.geteuid() != 0:
        mode = path.stat().st_mode
        path.chmod(0o555 if path.is_dir() else 0o444)
        try:
            yield
        finally:
            path.chmod(mode)
        return
    if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("root, and no immutable attribute here (chattr)")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)


def test_import_into_a_read_only_folder_is_refused(cli, projects, box_stl):
    with read_only(projects):
        result = cli("import", box_stl, ok=False)
    assert result.exit_code == 1 and "read-only" in result.output


def test_a_healthy_store_in_a_read_only_place_is_called_read_only_not_damaged(
        cli, projects, box_stl):
    cli("import", box_stl, "--name", "box")
    path = projects / "box.dsp"
    before = file_digest(path)
    assert not list(projects.glob("box.dsp-*"))  # no -wal/-shm: SQLite would have to make them
    with read_only(projects):
        again = cli("import", box_stl, "--name", "box", "--force", ok=False)
        label = cli("label", "-p", "box", "1", "--value", ok=False)
    for result in (again, label):
        assert result.exit_code == 1 and "read-only" in result.output, result.output
        assert "damaged" not in result.output and "another process" not in result.output
    with read_only(path):
        for args in (["rename", "box", "cube"], ["delete", "box", "--yes"]):
            result = cli(*args, ok=False)
            assert result.exit_code == 1 and "read-only" in result.output, result.output
            assert "another process" not in result.output
    assert file_digest(path) == before  # nothing written, the product still where it was
    assert {p.name for p in projects.iterdir()} <= {"box.dsp", "box.dsp-wal", "box.dsp-shm"}
    assert cli("parts", "-p", "box").exit_code == 0


# -- kill -9 at seeded random moments -------------------------------------------------------------


def state(path: Path) -> tuple:
    """What must survive a killed job: every result's time, hash and arrays, and every run."""
    with Store.open(path) as store:
        results = {}
        for kind in store.info()["results"]:
            r = store.load_result(kind)
            results[kind] = (r.created, r.input_hash, sorted(r.arrays), r.meta.get("names"))
        runs = {r.id: (r.created, r.input_hash) for r in store.list_runs()}
    return results, runs


def kill_at(args: list[str], projects: Path, delay: float) -> list[int]:
    """Start a CLI job, kill -9 it after `delay` s; returns the pids of its children then."""
    proc = subprocess.Popen([DSP, *args], env={**os.environ, "DSP_PROJECTS": str(projects)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    children = []
    try:
        children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        pass
    proc.kill()
    proc.wait()
    return children


def assert_gone(pids: list[int], within: float = 5.0) -> None:
    deadline = time.monotonic() + within
    alive = pids
    while alive and time.monotonic() < deadline:
        alive = [p for p in alive if psutil.pid_exists(p)
                 and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.1)
    for pid in alive:  # do not leave them behind for the next test
        psutil.Process(pid).kill()
    assert not alive, f"worker processes {alive} outlived their killed parent"


@pytest.mark.slow
def test_kill_9_of_analyze_simulate_and_plan_leaves_a_sound_store(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    path = projects / "demo.dsp"
    cli("analyze", "-p", "demo", "--workers", "1")
    cli("plan", "-p", "demo", "--generations", "5", "--iterations", "1", "--population", "20",
        ok=False)  # stored, available or not
    rng = random.Random(11)
    jobs = [
        (["analyze", "-p", "demo", "--workers", "2", "--full"], 5.0, 3),
        (["plan", "-p", "demo", "--generations", "40", "--iterations", "1"], 5.0, 3),
        (["simulate", "-p", "demo", "--workers", "2"], 12.0, 2),
    ]
    for args, span, tries in jobs:
        for _ in range(tries):
            before_results, before_runs = state(path)
            children = kill_at(args, projects, rng.uniform(0.5, span))
            assert integrity_problem(path) is None
            results, runs = state(path)
            # every earlier run is intact; a result is either the earlier one or a whole new one
            assert all(runs[i] == before_runs[i] for i in before_runs)
            for kind, earlier in before_results.items():
                assert results[kind] == earlier or results[kind][0] > earlier[0]
            with Store.open(path) as store:  # and what is there loads
                for run in store.list_runs():
                    store.load_run(run.id)
                for kind in results:
                    assert isinstance(store.load_result(kind).arrays, dict)
            assert_gone(children)
    cli("analyze", "-p", "demo", "--workers", "1")  # a re-run works
    assert integrity_problem(path) is None


def test_an_interrupted_import_leaves_no_store_and_no_temp_files(projects):
    proc = subprocess.Popen([DSP, "import", str(AS1), "--name", "as1"],
                            env={**os.environ, "DSP_PROJECTS": str(projects)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    proc.kill()
    proc.wait()
    leftovers = [p.name for p in projects.iterdir() if p.name.startswith(".")]
    assert not (projects / "as1.dsp").exists() or integrity_problem(projects / "as1.dsp") is None
    # a temp file of a killed import is ignored by listings and a later import of the name works
    subprocess.run([DSP, "import", str(AS1), "--name", "as1"], check=True,
                   env={**os.environ, "DSP_PROJECTS": str(projects)}, capture_output=True)
    assert integrity_problem(projects / "as1.dsp") is None
    assert all(not name.endswith(".dsp") for name in leftovers)


@pytest.mark.slow
def test_two_analyses_of_one_store_at_once_both_succeed(cli, projects):
    """The TUI's analysis and a CLI's may run side by side: two `analyze` processes on one
    store both finish (each keeps the same bodies' geometry), the store is sound, and its
    matrices and kept geometry are those one analysis alone gives."""
    import_assembly(build_demo(), projects_dir=projects)
    path = projects / "demo.dsp"
    env = {**os.environ, "DSP_PROJECTS": str(projects)}
    procs = [subprocess.Popen([DSP, "analyze", "-p", "demo", "--workers", "1"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert not any("damaged" in out or "warning" in out for out in outs), outs
    assert integrity_problem(path) is None
    with Store.open(path) as store:
        both = store.load_result("relations").arrays
        rows = sqlite3.connect(path).execute(
            "SELECT key, layout, arrays FROM geometry_cache ORDER BY key").fetchall()
        cli("analyze", "-p", "demo", "--workers", "1", "--full")
        alone = store.load_result("relations").arrays
        for k in ("parts", "if", "cf", "cs", "ct", "joints"):
            assert np.array_equal(both[k], alone[k]), k
        assert sqlite3.connect(path).execute(
            "SELECT key, layout, arrays FROM geometry_cache ORDER BY key").fetchall() == rows


def test_a_text_value_whose_bytes_flipped_is_reported_as_damage(cli, projects):
    # a byte of a part's bounding box (JSON text) flipped to one no UTF-8 text holds: the store
    # is damaged, said so in one line with what, not SQLite's raw decode error
    import_assembly(build_demo(), projects_dir=projects)
    path = projects / "demo.dsp"
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    bbox = con.execute("SELECT bbox FROM parts ORDER BY id LIMIT 1").fetchone()[0]
    con.close()
    data = bytearray(path.read_bytes())
    at = data.find(bbox.encode())
    assert at > 0
    data[at + 1] = 0xFF
    path.write_bytes(bytes(data))
    r = cli("parts", "-p", "demo", ok=False)
    said = " ".join(r.output.split())
    assert r.exit_code == 1 and "Traceback" not in r.output and len(r.output.splitlines()) >= 1
    assert "is damaged" in said and "column 'bbox'" in said and "is not text any more" in said
    assert "--force" in said  # what to do


def test_seeded_byte_flips_of_a_store_are_one_line_damage_or_read_as_before(cli, projects):
    """SQLite keeps no checksums: a flipped byte may land where no reader looks (the command
    then works as before), or in a page, a schema entry, a text or JSON value or packed arrays;
    each of those is one line saying the store is damaged, and nothing is written to it."""
    import_assembly(build_demo(), projects_dir=projects)
    path = projects / "demo.dsp"
    con = sqlite3.connect(path)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    data = path.read_bytes()
    clear = cli("parts", "-p", "demo", "--json").stdout
    damaged = 0
    for seed in range(1, 31):
        rng = random.Random(seed)
        b = bytearray(data)
        for _ in range(rng.choice([1, 4, 16, 64])):
            b[rng.randrange(len(b))] = rng.randrange(256)
        for extra in wal_like(path):
            extra.unlink()
        path.write_bytes(bytes(b))
        for args in (["parts", "-p", "demo", "--json"], ["label", "-p", "demo", "1", "--value"]):
            before = path.read_bytes()
            r = cli(*args, ok=False)
            assert "Traceback" not in r.output, (seed, args, r.output)
            if r.exit_code == 0:
                assert args[0] != "parts" or r.stdout == clear, seed
                continue
            said = " ".join(r.output.split())
            assert r.exit_code == 1 and said.startswith("error: ") and "damaged" in said, (
                seed, args, r.output)
            # nothing written to it (but the journal mode every open sets, WAL: the header's
            # mode bytes 18-19 and the counters SQLite bumps with it, 24-27 and 92-99)
            assert masked(path.read_bytes()) == masked(before), (seed, args)
            damaged += 1
    assert damaged >= 10  # the flips do reach what the commands read


def masked(data: bytes) -> bytes:
    return data[:18] + data[20:24] + data[28:92] + data[100:]


def wal_like(path: Path) -> list[Path]:
    return [p for p in (Path(f"{path}-wal"), Path(f"{path}-shm")) if p.exists()]
