"""Ctrl-C and kill -9 of real `dspstudio` processes: one line, no orphan worker, a sound store."""

from __future__ import annotations

import os
import random
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import typer

from dspstudio.cli.common import INTERRUPTED, INTERRUPTED_AFTER_SAVE, fail_on_error
from dspstudio.store import Store
from tests.cli.test_robot import make_capped
from tests.conftest import AS1
from tests.core.test_robot import workcell_file

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _procs() -> list[tuple[int, int, int]]:
    """(pid, parent pid, process group) of every live process; zombies left out."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        state, ppid, pgrp = stat.rsplit(")", 1)[1].split()[:3]
        if state != "Z":
            out.append((int(d.name), int(ppid), int(pgrp)))
    return out


def _group(pgid: int) -> list[int]:
    return [pid for pid, _, g in _procs() if g == pgid]


def _as_a_terminal_runs_it() -> None:
    """In the child before it starts: Ctrl-C as a terminal's shell leaves it. A suite started
    in the background (`pytest &` in a script) inherits SIGINT ignored, and Python started so
    never turns Ctrl-C into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(projects: Path, *args: str) -> subprocess.Popen:
    """The real command line in its own session (process group), as a shell job would run."""
    return subprocess.Popen(
        [sys.executable, "-c", "from dspstudio.cli import main; main()", *args],
        env={**os.environ, "DSP_PROJECTS": str(projects)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=_as_a_terminal_runs_it,
    )  # fmt: skip


def _wait_for_workers(p: subprocess.Popen, timeout: float = 120.0) -> None:
    """Until the process has started child processes (its pool)."""
    end = time.monotonic() + timeout
    while not any(ppid == p.pid for _, ppid, _ in _procs()):
        assert p.poll() is None, f"exited {p.returncode} before its workers started"
        assert time.monotonic() < end, "no worker process started"
        time.sleep(0.02)


def _none_left(pgid: int, within: float = 2.0) -> None:
    end = time.monotonic() + within
    while (left := _group(pgid)) and time.monotonic() < end:
        time.sleep(0.05)
    assert not left, f"processes of the killed command still alive: {left}"


def _integrity(path: Path) -> str:
    con = sqlite3.connect(path)
    try:
        return con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()


@pytest.fixture
def as1(cli, projects) -> Path:
    cli("import", AS1, "--name", "as1")
    cli("analyze", "-p", "as1", "--workers", "1")
    return projects / "as1.dsp"


def _relations(path: Path):
    with Store.open(path) as store:
        return store.load_result("relations")


@pytest.mark.slow
def test_kill_9_of_analyze_leaves_no_worker_and_a_sound_store(projects, as1) -> None:
    before = _relations(as1)
    p = _start(projects, "analyze", "-p", "as1", "--workers", "2", "--full")
    _wait_for_workers(p)
    p.kill()
    p.wait()
    _none_left(p.pid)
    assert _integrity(as1) == "ok"
    after = _relations(as1)
    for key, value in before.arrays.items():  # killed before or after its commit: whole either way
        assert np.array_equal(value, after.arrays[key]), key


@pytest.mark.slow
def test_kill_9_of_simulate_leaves_no_worker_and_a_sound_store(cli, projects, tmp_path) -> None:
    make_capped(projects, cli).close()
    cell = workcell_file(tmp_path, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    p = _start(projects, "simulate", "-p", "capped", "--workers", "2", "--workcell", str(cell))
    _wait_for_workers(p)
    p.kill()
    p.wait()
    _none_left(p.pid)
    path = projects / "capped.dsp"
    assert _integrity(path) == "ok"
    with Store.open(path) as store:
        assert store.load_result("relations") is not None  # the previous result is intact
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)  # a re-run works


@pytest.mark.slow
def test_ctrl_c_during_analyze_ends_in_one_line(projects, as1) -> None:
    """Ctrl-C (SIGINT to the whole job, as a terminal sends it) at seeded moments: while the
    command line loads, and at random moments after the workers started (computing, saving,
    printing, exiting). Always one line and 130, or a normal finish; never a traceback."""
    rng = random.Random(11)
    moments = [(False, rng.uniform(0.2, 0.6))] + [(True, rng.uniform(0.0, 1.0)) for _ in range(5)]
    previous = _relations(as1)
    for after_workers, delay in moments:
        p = _start(projects, "analyze", "-p", "as1", "--workers", "2", "--full")
        if after_workers:
            _wait_for_workers(p)
        time.sleep(delay)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=120)
        lines = err.strip().splitlines()
        where = f"SIGINT {delay:.2f} s after {'the workers' if after_workers else 'the start'}"
        if p.returncode == 0:  # it had finished; the late Ctrl-C changes nothing
            assert "relation matrices of as1" in out and not lines, (where, err)
        else:
            assert p.returncode == 130 and lines in ([INTERRUPTED], [INTERRUPTED_AFTER_SAVE]), (
                where, p.returncode, err,
            )  # fmt: skip
        _none_left(p.pid)
        assert _integrity(as1) == "ok", where
        now = _relations(as1)
        if lines == [INTERRUPTED]:
            assert now.created == previous.created, where
        else:
            assert now.created > previous.created, where
        previous = now


def test_ctrl_c_after_the_save_says_the_result_was_saved(projects, capsys) -> None:
    from dspstudio.core.assembly import Assembly
    from dspstudio.pipeline.product import import_assembly
    from tests.core.test_robot import capped_product

    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)

    @fail_on_error
    def command(save: bool) -> None:
        with Store.open("capped", projects) as store:
            store.part_table()  # a read is no save
            if save:
                store.set_labels([store.part_table()[0]["id"]], value=True)
            raise KeyboardInterrupt

    for save, said in ((False, INTERRUPTED), (True, INTERRUPTED_AFTER_SAVE), (False, INTERRUPTED)):
        with pytest.raises(typer.Exit) as exc:
            command(save)
        assert exc.value.exit_code == 130
        assert capsys.readouterr().err.strip() == said
    with Store.open("capped", projects) as store:
        assert store.part_table()[0]["value"]  # the edit before the Ctrl-C was kept

    @fail_on_error
    def analysis_saved() -> None:  # a result is saved by an upsert, which flushes nothing
        with Store.open("capped", projects) as store:
            store.save_result("relations", {"parts": np.arange(3)}, {}, "hash")
            raise KeyboardInterrupt

    with pytest.raises(typer.Exit):
        analysis_saved()
    assert capsys.readouterr().err.strip() == INTERRUPTED_AFTER_SAVE


def _in_our_code(err: str) -> bool:
    """Whether a Ctrl-C's traceback, if any, passed through a file of ours (rather than only
    through the interpreter's import machinery and the `-c` line)."""
    frames = re.findall(r'File "([^"]+)"', err)
    return not frames or any(not f.startswith("<") for f in frames)


def test_ctrl_c_while_a_short_command_starts_ends_in_one_line(projects) -> None:
    """The command line loads in a tenth of a second and the command then loads the store (and
    typer its argument checks): a Ctrl-C at any moment of that is one line and 130, or it came
    after a normal finish."""
    from dspstudio.core.assembly import Assembly
    from dspstudio.pipeline.product import import_assembly
    from tests.core.test_robot import capped_product

    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)
    rng = random.Random(5)
    interrupted = 0
    # from the moment Python runs the command line's first line (a Ctrl-C while the
    # interpreter itself starts is Python's: a loaded machine takes 0.03 to 0.1 s for it), and
    # once at the moment the command starts, after the imports: that one lands before the
    # command is done however late a busy machine wakes this process from its sleeps
    first = "import os; os.write(1, b'>'); from dspstudio.cli import main; main()"
    started = "import os; from dspstudio.cli import main; os.write(1, b'>'); main()"
    runs = [(first, d) for d in sorted(rng.uniform(0.0, 0.5) for _ in range(12))]
    for script, delay in [*runs, (started, 0.0)]:
        p = subprocess.Popen(
            [sys.executable, "-c", script, "parts", "-p", "capped"],
            env={**os.environ, "DSP_PROJECTS": str(projects)},
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
            preexec_fn=_as_a_terminal_runs_it,
        )  # fmt: skip
        assert p.stdout.read(1) == ">"
        time.sleep(delay)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=60)
        if p.returncode == 0:
            assert "capped: 3 parts" in out and not err, (delay, err)
        elif not _in_our_code(err):
            # the Ctrl-C came while Python still looked for the package, before its first
            # line ran: Python's own traceback, as for any program started that moment
            assert err.strip().endswith("KeyboardInterrupt"), (delay, err)
        else:
            assert (p.returncode, err.strip().splitlines()) == (130, [INTERRUPTED]), (delay, err)
            interrupted += 1
    assert interrupted  # the early moments land before the command is done
