"""dspstudio delete / rename / copy: only through SQLite, refused while another process holds
the store, copies by the backup API (they see what is still in the WAL)."""

import subprocess
import sys
import textwrap

from dspstudio.core.demo import build_demo
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store, list_products

HOLDER = textwrap.dedent(
    """
    import sys
    from dspstudio.store import Store
    store = Store.open(sys.argv[1])
    store.part_table()  # a connection that has read the file, then sits idle
    print("open", flush=True)
    sys.stdin.readline()
    """
)


def held(path):
    """A child process with the store open (idle) until its stdin closes."""
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(path)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert child.stdout.readline().strip() == "open"
    return child


def test_copy_rename_delete(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    with Store.open("demo", projects) as store:  # an edit still in the WAL while it stays open
        first = store.part_table()[0]["id"]
        store.set_labels([first], value=True)
        assert "copied demo to twin" in cli("copy", "demo", "twin").stdout
    with Store.open("twin", projects) as twin:
        assert next(r for r in twin.part_table() if r["id"] == first)["value"]
    assert not list(projects.glob(".*copying*"))
    r = cli("copy", "demo", "twin", ok=False)
    assert r.exit_code != 0 and "exists already" in r.output
    assert "renamed twin to spare" in cli("rename", "twin", "spare").stdout
    assert list_products(projects) == ["demo", "spare"]
    r = cli("delete", "spare", ok=False)  # asks first; no answer: nothing deleted
    assert r.exit_code != 0 and list_products(projects) == ["demo", "spare"]
    assert "deleted spare" in cli("delete", "spare", "--yes").stdout
    assert list_products(projects) == ["demo"] and not list(projects.glob("spare*"))
    r = cli("rename", "demo", "bad name", ok=False)
    assert r.exit_code != 0 and list_products(projects) == ["demo"]


def test_a_store_open_elsewhere_is_neither_deleted_nor_renamed(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    child = held(projects / "demo.dsp")
    try:
        for args in (("delete", "demo", "--yes"), ("rename", "demo", "other")):
            r = cli(*args, ok=False)
            assert r.exit_code != 0 and "open in another process" in r.output
        assert list_products(projects) == ["demo"]
        cli("copy", "demo", "twin")  # a copy is safe while it is in use
    finally:
        child.communicate("")
    assert list_products(projects) == ["demo", "twin"]
    cli("delete", "demo", "--yes")
    assert list_products(projects) == ["twin"]


def test_undo_and_redo_a_label_edit(cli, projects):
    import_assembly(build_demo(), projects_dir=projects)
    name = Store.open("demo", projects).part_table()[0]["name"]
    cli("label", "-p", "demo", name, "--value")
    assert f"undone: labels of {name}: value" in cli("undo", "-p", "demo").stdout
    with Store.open("demo", projects) as store:
        assert not store.part_table()[0]["value"]
    assert "nothing to undo" in cli("undo", "-p", "demo").stdout
    assert f"redone: labels of {name}: value" in cli("redo", "-p", "demo").stdout
    with Store.open("demo", projects) as store:
        assert store.part_table()[0]["value"]


def test_delete_rename_and_copy_take_the_product_with_p_too(cli, projects):
    cli("demo", "--generations", "3", "--iterations", "1", "--no-robot")
    assert "copied demo to twin" in cli("copy", "-p", "demo", "twin").stdout
    assert "renamed twin to spare" in cli("rename", "-p", "twin", "spare").stdout
    assert "deleted spare" in cli("delete", "-p", "spare", "--yes").stdout
    r = cli("delete", "--yes", ok=False)
    assert r.exit_code != 0 and "give the product to delete" in r.output
    r = cli("copy", "-p", "demo", ok=False)
    assert r.exit_code != 0 and "copy's name" in r.output
    assert (projects / "demo.dsp").exists() and not (projects / "spare.dsp").exists()
