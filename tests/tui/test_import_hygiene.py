"""The headless core (core, store, pipeline) never imports Textual."""

import subprocess
import sys

from tests.conftest import ROOT

SCRIPT = """
import importlib, pkgutil, sys
import dspstudio.core, dspstudio.pipeline, dspstudio.store
names = ["dspstudio.store", "dspstudio.progress", "dspstudio.errors"]
for package in (dspstudio.core, dspstudio.pipeline):
    names += [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
for name in names:
    importlib.import_module(name)
bad = sorted(m for m in sys.modules if m == "textual" or m.startswith("textual."))
print(len(names), "modules imported")
if bad:
    raise SystemExit("textual imported by the headless core: " + ", ".join(bad[:5]))
"""


def test_core_store_and_pipeline_do_not_import_textual():
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr + done.stdout
    assert int(done.stdout.split()[0]) > 10


def test_the_tui_does_import_textual():
    """The check above can fail: the same probe sees Textual when the app is imported."""
    probe = "import sys, dspstudio.tui.app; print('textual' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.stdout.strip() == "True", done.stderr
