"""r on the Runs screen: analyze, simulate and plan as one action, in the real terminal (a pty)
on AS1, cancelled once."""

import os
import pty
import subprocess
import sys
from pathlib import Path

from dspstudio.tui.screens.chain import chain_line, time_left
from dspstudio.tui.screens.runs import KINDS
from tests.conftest import ROOT
from tests.tui.test_cli import exit_code, read_until


def test_time_left_adds_what_the_queued_stages_took():
    assert time_left(10.0, 0.02, {"plan": 5.0}) == (None, [])  # too early to tell
    assert time_left(10.0, 0.5, {"simulate": 20.0, "plan": 5.0}) == (35.0, [])
    assert time_left(10.0, 0.25, {"plan": None}) == (30.0, ["plan"])
    assert time_left(2.0, 0.0, {"plan": 5.0}, before=6.0) == (9.0, [])  # from its last time
    line = chain_line("simulate", 2, (30.0, ["plan"]), KINDS)
    assert "all stages 2/3" in line and "about 30 s left" in line and "plan search" in line


def test_r_runs_all_stages_and_c_cancels_them_in_a_terminal(projects, planned_as1):
    exe = Path(sys.executable).with_name("dspstudio")
    primary, secondary = pty.openpty()
    env = {**os.environ, "DSP_PROJECTS": str(projects), "TERM": "xterm-256color",
           "COLUMNS": "120", "LINES": "40"}  # fmt: skip
    child = subprocess.Popen([str(exe), "tui", "-p", planned_as1], cwd=ROOT, env=env,
                             stdin=secondary, stdout=secondary, stderr=secondary,
                             close_fds=True)  # fmt: skip
    os.close(secondary)
    try:
        read_until(primary, b"labels:", timeout=60)
        os.write(primary, b"3")
        read_until(primary, b"idle", timeout=30)
        os.write(primary, b"r")
        # AS1 was analysed (its time is known), never simulated: the estimate says so at once
        screen = read_until(primary, b"not timed before", timeout=30)
        assert b"all stages 1/3" in screen and b"s left + robot simulation" in screen
        os.write(primary, b"c")  # cancel once: simulate and plan never start
        screen = read_until(primary, b"not started", timeout=60)
        assert b"plan search" in screen and b"all stages 2/3" not in screen
        os.write(primary, b"\x11")  # ctrl+q
        assert exit_code(child, primary, timeout=30) == 0
    finally:
        if child.poll() is None:
            child.kill()
        os.close(primary)
    from dspstudio.store import Store

    with Store.open(planned_as1, projects) as store:
        assert store.load_result("motion") is None  # cancelled: nothing stored
        assert len(store.list_runs("plan")) == 1  # the fixture's only
