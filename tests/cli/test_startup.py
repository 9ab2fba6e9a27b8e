"""The command line starts light: `--help` and the short commands (`products`, `parts`) load no
pipeline and none of the heavy libraries (search, geometry, robot, MCAP, TUI); each command
imports what it needs when it runs."""

from __future__ import annotations

import json
import subprocess
import sys

from dspstudio.core.assembly import Assembly
from dspstudio.pipeline.product import import_assembly
from tests.conftest import ROOT
from tests.core.test_robot import capped_product

HEAVY = ("pymoo", "torch", "trimesh", "scipy", "textual", "fcl", "ompl", "mcap", "networkx",
         "matplotlib", "dask", "distributed")

# the modules loaded after importing the app and after each command run in the same process
PROBE = """
import json, sys
from typer.testing import CliRunner

def loaded():
    return sorted(m for m in sys.modules if m.split(".")[0] in HEAVY
                  or m.startswith(("dspstudio.pipeline", "dspstudio.tui", "dspstudio.store"))
                  or m.split(".")[0] in ("numpy", "sqlalchemy"))

HEAVY = set(json.loads(sys.argv[1]))
from dspstudio.cli import app
seen = {"import": loaded()}
for args in json.loads(sys.argv[2]):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, (args, result.output, result.exception)
    seen[" ".join(args)] = loaded()
print(json.dumps(seen))
"""


def probe(*commands: list[str]) -> dict[str, list[str]]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(HEAVY), json.dumps(list(commands))],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def libraries(modules: list[str]) -> list[str]:
    return [m for m in modules if m.split(".")[0] in HEAVY]


def pipelines(modules: list[str]) -> list[str]:
    return [m for m in modules if m.startswith(("dspstudio.pipeline", "dspstudio.tui"))]


def test_help_loads_neither_the_store_nor_numpy() -> None:
    seen = probe(["--help"], ["plan", "--help"], ["label", "--help"])
    for when, modules in seen.items():
        assert modules == [], when  # not even numpy, sqlalchemy or the store


def test_short_commands_load_the_store_and_nothing_heavy(projects) -> None:
    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)
    where = ["--projects", str(projects)]
    seen = probe(["products", *where], ["parts", "-p", "capped", *where],
                 ["parts", "-p", "capped", "--json", *where])
    assert "dspstudio.store" in seen["parts -p capped " + " ".join(where)]  # it did run
    for when, modules in seen.items():
        assert libraries(modules) == [] and pipelines(modules) == [], when


def test_reading_runs_does_not_load_the_search(projects) -> None:
    """`runs` (and `show`, `check`) read the planning pipeline, not pymoo, networkx or scipy."""
    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)
    where = ["--projects", str(projects)]
    seen = probe(["runs", "-p", "capped", *where],
                 ["label", "-p", "capped", "1", "--value", *where])
    runs = seen["runs -p capped " + " ".join(where)]
    assert "dspstudio.pipeline.planning" in runs and libraries(runs) == []
    assert libraries(seen["label -p capped 1 --value " + " ".join(where)]) == []


def test_the_probe_sees_a_heavy_command_load_its_libraries(projects) -> None:
    """The checks above can fail: `report` loads the geometry checks (scipy)."""
    import_assembly(Assembly(name="capped", parts=capped_product()), projects_dir=projects)
    seen = probe(["report", "-p", "capped", "--projects", str(projects)])
    assert "scipy" in libraries(seen["report -p capped --projects " + str(projects)])
