"""Product operations: import a CAD file into a store, list products and parts, edit labels."""

from __future__ import annotations

import fnmatch
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from dspstudio.advice import Action, Advice, Option, say
from dspstudio.core.assembly import Assembly
from dspstudio.core.labels import label_parts_of, pattern_table
from dspstudio.errors import DspError
from dspstudio.pipeline.report import make_report, warning_lines
from dspstudio.pipeline.revision import keep_revision, last_analysis
from dspstudio.store import Store, check_name, integrity_problem, list_products, name_from_file

__all__ = ["ImportSummary", "edit_labels", "import_assembly", "import_file", "label_parts",
           "list_products", "select_part", "select_parts"]


IMPORT_KIND = "import"  # result kind: how the file was read (tessellation settings, cache, times)


@dataclass
class ImportSummary:
    name: str
    path: Path
    parts: int
    kept_edits: int
    replaced: bool
    damaged_kept: Path | None = None  # where a damaged store that was replaced now lies
    warnings: list[str | Advice] = field(default_factory=list)  # about the file read, a line each
    read: dict = field(default_factory=dict)  # how the file was read (Assembly.read), timings
    dropped: list[str] = field(default_factory=list)  # a re-import's results of the old parts

    def describe(self) -> str | Advice:
        what = "re-imported" if self.replaced else "imported"
        kept = f", kept {self.kept_edits} operator label edit(s)" if self.kept_edits else ""
        damaged = (f"; the damaged store it replaced is kept as {self.damaged_kept}"
                   if self.damaged_kept else "")
        timing = ""
        if "import_s" in self.read:
            cached = {"hit": ", tessellation from the cache", "miss": ", tessellation cached"}
            timing = (f" in {self.read['import_s']:.2f} s (file read {self.read['read_s']:.2f} s"
                      f"{cached.get(self.read.get('cache'), '')})")
        out = f"{what} {self.name}: {self.parts} parts into {self.path}{timing}{kept}{damaged}"
        if self.dropped:
            again = [Action("analyze", self.name), " (it reuses the pairs of unchanged parts)"]
            if "motion" in self.dropped:
                again += [", then ", Action("simulate", self.name)]
            return say(out, f"; the results of the parts as they were "
                       f"({', '.join(self.dropped)}) are dropped: run ", *again)
        return out


def import_file(
    path: str | Path,
    name: str | None = None,
    projects_dir: str | Path | None = None,
    force: bool = False,
    units: str | None = None,
    patterns: list[str | Path] | tuple = (),
) -> ImportSummary:
    """Import a CAD file (or a folder of OBJ/STL) as product `name` (default: the file's stem).

    patterns : the user's label pattern files, read before the built-in hardware patterns
    """
    from dspstudio.core.cad import read_cad  # trimesh is heavy: load it when importing only

    name = check_name(name) if name is not None else name_from_file(Path(path).stem)
    Store.path_for(name, projects_dir)  # a bad name or folder fails before the long read
    pattern_table(patterns)  # so does a pattern file that does not parse
    start = time.perf_counter()
    assembly, warnings = read_cad(path, name=name, units=units)
    summary = import_assembly(assembly, projects_dir=projects_dir, force=force, patterns=patterns)
    summary.warnings = warnings + import_report(summary.path)
    summary.read = {**assembly.read, "import_s": round(time.perf_counter() - start, 4)}
    with Store.open(summary.path) as store:
        store.save_result(IMPORT_KIND, {}, summary.read, store.assembly_hash())
    return summary


def import_report(path: Path) -> list[str]:
    """Compute the import report of a stored product (its label edits made): a line per defect."""

    with Store.open(path) as store:
        return warning_lines(make_report(store))


def import_assembly(
    assembly: Assembly, projects_dir: str | Path | None = None, force: bool = False,
    patterns: list[str | Path] | tuple = (),
) -> ImportSummary:
    """Store `assembly` as a product; an existing one is replaced only with `force`.

    A new product is written to a temporary file and moved into place, so a failure leaves no
    half-written store; a forced re-import replaces the parts in one transaction and keeps the
    operator's label edits for parts whose names still match.
    """
    if not assembly.parts:
        raise DspError(f"{assembly.name} has no parts to import")
    label_parts_of(assembly.parts, patterns)  # names, then shapes; operator edits kept
    check_name(assembly.name)
    target = Store.path_for(assembly.name, projects_dir)
    damaged_kept = None
    if target.exists():
        if not force:
            raise DspError(
                say(f"product {assembly.name!r} already exists ({target}); ",
                    Option("pass --force", "tick replace"), " to re-import it (operator label "
                    "edits are kept) or ", Option("--name", "give another name"),
                    " to import under another name")
            )
        problem = integrity_problem(target)
        if problem is None:
            # in place, in one transaction: a TUI or CLI job may have the file open, and a live
            # SQLite file must never be replaced or deleted under its connections
            with Store.open(target) as store:

                previous = last_analysis(store)  # a revision reuses its pairs
                had = set(store.info()["results"])
                kept = store.replace_assembly(assembly, keep_operator_labels=True)
                keep_revision(store, previous)
            dropped = sorted(had & {"relations", "motion", "tools"})  # what the user ran
            return ImportSummary(assembly.name, target, len(assembly.parts), kept, True,
                                 dropped=dropped)
        damaged_kept = _set_damaged_aside(target, problem)
    _make_directory(target.parent)
    try:
        Store.create_atomic(target, lambda store: store.replace_assembly(assembly))
    except FileExistsError:  # the link never replaces a store made meanwhile by another import
        raise DspError(
            say(f"product {assembly.name!r} was created by another import meanwhile ({target}); ",
                Option("pass --force", "tick replace"), " to replace it or ",
                Option("--name", "give another name"), " to import under another name")
        ) from None
    return ImportSummary(assembly.name, target, len(assembly.parts), 0,
                         replaced=damaged_kept is not None, damaged_kept=damaged_kept)


def _make_directory(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DspError(f"cannot create the projects folder {directory}: {exc.strerror}; choose "
                       "another with --projects") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise DspError(f"cannot write to the projects folder {directory} (read-only); choose "
                       "another with --projects or make it writable")


def _set_damaged_aside(target: Path, problem: str) -> Path:
    """Move a damaged store (and its -wal/-shm) to `<name>.dsp.damaged[-N]`: nothing is lost."""
    try:
        return Store.set_aside(target)
    except OSError as exc:
        raise DspError(f"{target} is damaged ({problem}) and cannot be moved aside "
                       f"({exc.strerror}); move or delete it yourself, then import again") from None


def select_parts(store: Store, selectors: list[str]) -> list[int]:
    """Part ids for selectors that are ids, names or globs (`bolt*`); DspError for no match."""
    table = store.part_table()
    by_id = {row["id"]: row for row in table}
    chosen: list[int] = []
    for selector in selectors:
        if selector.isdigit() and int(selector) in by_id:
            matches = [int(selector)]
        else:
            matches = [row["id"] for row in table if fnmatch.fnmatchcase(row["name"].lower(),
                                                                        selector.lower())]
        if not matches:
            raise DspError(
                say(f"unknown part {selector!r} in {store.name}; give an id or a name from ",
                    Action("parts", store.name), " (globs like 'bolt*' select several)")
            )
        chosen.extend(m for m in matches if m not in chosen)
    return chosen


def select_part(store: Store, selector: str, role: str = "part") -> int:
    """The id of the one part `selector` (an id, a name or a glob) names; DspError for none or
    several (`role` names the argument in the message)."""
    ids = select_parts(store, [selector])
    if len(ids) != 1:
        names = {r["id"]: r["name"] for r in store.part_table()}
        shown = ", ".join(names[i] for i in ids[:5])
        raise DspError(f"{role} {selector!r} matches {len(ids)} parts ({shown}); give one id or "
                       "name")
    return ids[0]


def label_parts(store: Store, selectors: list[str], **changes) -> list[dict]:
    """Apply label changes (operator edits) to the selected parts; returns their new rows."""
    _require_change(changes)
    return edit_labels(store, select_parts(store, selectors), **changes)


def edit_labels(store: Store, ids: list[int], **changes) -> list[dict]:
    """Apply label changes (operator edits) to parts by id, in one transaction; their new rows.

    The edit of both front ends (`label_parts` for the CLI, the Parts screen's keys). `changes`
    as for `Store.set_labels` (task, value, base, ignore, flexible, permanent; tool="" clears an
    override); a DspError refuses an unknown task, an unknown part and a second base.
    """
    _require_change(changes)
    return store.set_labels(ids, **changes)


def move_base(store: Store, part_id: int) -> None:
    """Make one part the base, clearing the base label of any other, in one transaction (one
    edit to undo)."""
    was = [r["id"] for r in store.part_table() if r["base"] and r["id"] != part_id]
    store.apply_edits([*(([i], {"base": False}) for i in was), ([part_id], {"base": True})], [])


def _require_change(changes: dict) -> None:
    if not any(v is not None for v in changes.values()):
        raise DspError("no label change given; use --task, --value, --base, --ignore, --flexible, "
                       "--permanent, --robot")
