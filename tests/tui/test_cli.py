"""`dspstudio tui` as an operator starts it: the real command in a pseudo-terminal."""

import os
import pty
import re
import select
import subprocess
import sys
import time
from pathlib import Path

from typer.testing import CliRunner

from tests.conftest import ROOT


def test_tui_command_is_registered_with_its_options():
    from dspstudio.cli import app

    result = CliRunner().invoke(app, ["tui", "--help"])
    assert result.exit_code == 0, result.output
    assert "--product" in result.output and "--projects" in result.output


ESCAPES = re.compile(rb"\x1b(\[[0-9;?<>=]*[ -/]*[@-~]|\][^\x07]*\x07|[()][0-9A-Za-z]|[=>78])")


def shown(raw: bytes) -> bytes:
    """The characters a terminal would print, without its control sequences."""
    return ESCAPES.sub(b"", raw)


def read_until(fd: int, needle: bytes, timeout: float) -> bytes:
    """What the terminal shows (control sequences removed) until `needle` appears."""
    seen = b""
    end = time.monotonic() + timeout
    while needle not in shown(seen):
        left = end - time.monotonic()
        if left <= 0:
            got = shown(seen)[-400:]
            raise AssertionError(f"{needle!r} not shown within {timeout} s; got {got!r}")
        ready, _, _ = select.select([fd], [], [], left)
        if ready:
            try:
                seen += os.read(fd, 65536)
            except OSError:  # the child closed the terminal
                break
    return shown(seen)


def exit_code(child: subprocess.Popen, fd: int, timeout: float) -> int:
    """The child's exit code once it ends, reading what it writes meanwhile: a terminal nobody
    reads fills up, and the app's last frames then block it on its way out."""
    end = time.monotonic() + timeout
    while child.poll() is None:
        left = end - time.monotonic()
        if left <= 0:
            raise AssertionError(f"the app did not end within {timeout} s")
        ready, _, _ = select.select([fd], [], [], min(left, 0.1))
        if ready:
            try:
                os.read(fd, 65536)
            except OSError:  # the child closed the terminal
                return child.wait(timeout=max(left, 1))
    return child.returncode


def test_tui_opens_a_product_in_a_terminal_and_quits_with_ctrl_q(projects, demo):
    exe = Path(sys.executable).with_name("dspstudio")
    primary, secondary = pty.openpty()
    env = {
        **os.environ,
        "DSP_PROJECTS": str(projects),
        "TERM": "xterm-256color",
        "COLUMNS": "120",
        "LINES": "40",
    }
    child = subprocess.Popen(
        [str(exe), "tui", "-p", demo],
        cwd=ROOT,
        env=env,
        stdin=secondary,
        stdout=secondary,
        stderr=secondary,
        close_fds=True,
    )
    os.close(secondary)
    try:
        screen = read_until(primary, b"labels:", timeout=60)  # the highlighted part's info
        assert b"Parts" in screen and demo.encode() in screen
        os.write(primary, b"\x11")  # ctrl+q
        assert exit_code(child, primary, timeout=30) == 0
    finally:
        if child.poll() is None:
            child.kill()
        os.close(primary)
