"""The headless core (core, store, pipeline) never imports Textual or Rich, and core imports
nothing above it (pipeline, cli, tui, store)."""

import ast
import subprocess
import sys

from tests.conftest import ROOT

PACKAGE = ROOT / "dspstudio"
UI = ("textual", "rich")  # the front ends' libraries: cli/ uses rich, tui/ textual
ABOVE_CORE = ("dspstudio.pipeline", "dspstudio.cli", "dspstudio.tui", "dspstudio.store")

SCRIPT = """
import importlib, pkgutil, sys
import dspstudio.core, dspstudio.pipeline, dspstudio.store
names = ["dspstudio.store", "dspstudio.progress", "dspstudio.errors"]
for package in (dspstudio.core, dspstudio.pipeline):
    names += [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
for name in names:
    importlib.import_module(name)
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("textual", "rich"))
print(len(names), "modules imported")
if bad:
    raise SystemExit("textual or rich imported by the headless core: " + ", ".join(bad[:5]))
"""

CORE_SCRIPT = """
import importlib, pkgutil, sys
import dspstudio.core
names = [m.name for m in pkgutil.walk_packages(dspstudio.core.__path__, "dspstudio.core.")]
for name in names:
    importlib.import_module(name)
above = ("dspstudio.pipeline", "dspstudio.cli", "dspstudio.tui", "dspstudio.store")
bad = sorted(m for m in sys.modules if m.startswith(above))
print(len(names), "modules imported")
if bad:
    raise SystemExit("core imported modules above it: " + ", ".join(bad[:5]))
"""


def imports_of(path) -> list[tuple[int, str]]:
    """Every module a source file imports, also inside functions (lazy imports): (line, name)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def sources(*parts: str) -> list:
    files = []
    for part in parts:
        where = PACKAGE / part
        files += sorted(where.rglob("*.py")) if where.is_dir() else [where]
    return files


def offending(files, prefixes) -> list[str]:
    return [f"{path.relative_to(ROOT)}:{line} imports {name}"
            for path in files for line, name in imports_of(path)
            if name in prefixes or name.startswith(tuple(p + "." for p in prefixes))]


def test_core_store_and_pipeline_do_not_import_textual_or_rich():
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr + done.stdout
    assert int(done.stdout.split()[0]) > 10


def test_no_headless_source_imports_textual_or_rich_even_lazily():
    files = sources("core", "pipeline", "store.py", "progress.py", "errors.py")
    assert len(files) > 10
    assert offending(files, UI) == []


def test_core_imports_nothing_from_pipeline_cli_tui_or_store():
    done = subprocess.run(
        [sys.executable, "-c", CORE_SCRIPT], cwd=ROOT, capture_output=True, text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr + done.stdout
    assert int(done.stdout.split()[0]) > 10
    assert offending(sources("core"), ABOVE_CORE) == []


def test_the_static_check_sees_imports_inside_functions():
    """The checks above can fail: the front ends import rich, also inside functions."""
    assert offending(sources("cli"), UI)
    assert offending(sources("tui"), ("dspstudio.pipeline",))


def test_the_tui_does_import_textual():
    """The check above can fail: the same probe sees Textual when the app is imported."""
    probe = "import sys, dspstudio.tui.app; print('textual' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.stdout.strip() == "True", done.stderr


def pipeline_imports() -> dict[str, set[str]]:
    """Which module of pipeline/ imports which others of it, also inside functions."""
    graph = {}
    for path in sources("pipeline"):
        me = f"dspstudio.pipeline.{path.stem}"
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module == "dspstudio.pipeline":
                found |= {f"dspstudio.pipeline.{a.name}" for a in node.names}  # import x as y
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        graph[me] = {m for m in found if m.startswith("dspstudio.pipeline.") and m != me}
    return graph


def circle(graph: dict[str, set[str]]) -> list[str]:
    """One circle of imports in `graph` (its modules in order, the first again at the end),
    [] when there is none."""
    done, path = set(), []

    def visit(m: str) -> list[str]:
        if m in path:
            return path[path.index(m):] + [m]
        if m in done:
            return []
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if found := visit(n):
                return found
        path.pop()
        done.add(m)
        return []

    for m in sorted(graph):
        if found := visit(m):
            return found
    return []


def test_the_pipeline_has_no_circle_of_imports_even_inside_functions():
    """The stages import the readers and each other one way only: no import inside a
    function dodges a circle (every lazy import could be at the top of its module)."""
    graph = pipeline_imports()
    assert "dspstudio.pipeline.readers" in graph and "dspstudio.pipeline.plan_input" in graph
    assert graph["dspstudio.pipeline.planning"] >= {"dspstudio.pipeline.suggest",
                                                    "dspstudio.pipeline.exact"}
    assert circle(graph) == [], " -> ".join(circle(graph))
    assert (PACKAGE / "pipeline" / "__init__.py").is_file()


def test_the_circle_check_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert circle(graph) == ["a", "b", "c", "a"]
    assert circle({"a": {"b"}, "b": set()}) == []


HOMES = {  # one home per concept: every module imports it from there
    "TASKS": "dspstudio.core.tasks",
    "FLAGS": "dspstudio.core.tasks",
    "FIXING_TASKS": "dspstudio.core.tasks",
    "THREADED_TASKS": "dspstudio.core.tasks",
    "PlanSettings": "dspstudio.core.plan_settings",
    "OBJECTIVES": "dspstudio.core.plan_settings",
    "OBJECTIVE_KEYS": "dspstudio.core.plan_settings",
    "INITIALISERS": "dspstudio.core.plan_settings",
    "load_relations": "dspstudio.pipeline.readers",
    "stored_joints": "dspstudio.pipeline.readers",
    "load_plan_input": "dspstudio.pipeline.plan_input",
    "PlanContext": "dspstudio.pipeline.plan_input",
}


def elsewhere(files) -> list[str]:
    """`path:line imports NAME from MODULE` for each name of HOMES imported from another module."""
    out = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module:
                out += [f"{path.relative_to(ROOT)}:{node.lineno} imports {a.name} from "
                        f"{node.module}" for a in node.names
                        if a.name in HOMES and node.module != HOMES[a.name]]
    return out


def test_each_concept_is_imported_from_its_one_home(tmp_path):
    files = sources("core", "pipeline", "cli", "tui", "store.py")
    assert elsewhere(files) == []
    stray = ROOT / "tests" / f"stray_{tmp_path.name}.py"  # the check can fail
    try:
        stray.write_text("from dspstudio.core.assembly import TASKS\n")
        assert elsewhere([stray]) == [f"tests/{stray.name}:1 imports TASKS from "
                                      "dspstudio.core.assembly"]
    finally:
        stray.unlink()
    for name in ("FASTENER_TASKS", "FIXING_TASKS = ", "INITIALISERS = "):
        defined = [p.name for p in files if f"\n{name}" in p.read_text()]
        assert len(defined) <= 1, (name, defined)  # one definition, or none left
