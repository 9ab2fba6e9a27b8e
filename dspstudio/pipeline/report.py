"""The import report over a store: find the CAD defects, make its label edits, store and show it.

The report is stored as the result kind `report` (meta: the findings, the settings, the time it
took), so `dspstudio report` and the TUI show it without computing it again. Its actions are
ordinary labels marked `inferred`, with the reason `report: ...` in `label_source["reasons"]`:
the operator undoes one with `dspstudio label`, and that edit (an operator edit) wins over the
report from then on, also when it is computed again (`--refresh`) or the file is re-imported.
"""

from __future__ import annotations

import json
import shlex
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import select

from dspstudio.advice import Action, Advice, joined, say
from dspstudio.core.report import Finding, PartInput, ReportSettings, find_defects
from dspstudio.errors import DspError
from dspstudio.store import PartRow, ProductRow, Store

KIND = "report"
REASON = "report"  # the prefix of the reason of every label the report sets


@dataclass
class Report:
    """A stored report: its findings and how each action stands now."""

    product: str
    findings: list[Finding]
    meta: dict
    labels: dict[str, dict]  # part name -> its row of part_table (labels and sources now)

    @property
    def defects(self) -> list[Finding]:
        return [f for f in self.findings if f.defect]

    def action_state(self, finding: Finding) -> list[str | Advice]:
        """What was done for a finding, one line per action group, with how to undo it."""
        if not finding.actions:
            parts = tuple(shlex.quote(n) for n in finding.parts)
            text = ADVICE.get(finding.kind, "nothing changed")
            if finding.kind in ("isolated", "detached"):  # move it, or ignore it
                return [say(text, Action("label", self.product, parts, ("--ignore",),
                                         verb="with"))]
            return [text]
        done, kept_by_operator, by_name = [], [], []
        for action in finding.actions:
            row = self.labels.get(action.part)
            if row is None:
                continue
            source = row["label_source"].get(action.label)
            if source == "operator":
                kept_by_operator.append(action.part)
            elif source == "name" and row.get(action.label) == action.value:
                by_name.append(action.part)
            elif row.get(action.label) == action.value:
                done.append(action.part)
        lines = []
        label = finding.actions[0].label
        if done:
            undo = tuple(shlex.quote(n) for n in done)
            lines.append(say(f"{_verb(label)}; undo ",
                             Action("label", self.product, undo, (f"--no-{label}",),
                                    verb="with")))
        if kept_by_operator:
            lines.append(f"not {_verb(label)}: the operator's label wins for "
                         + ", ".join(repr(n) for n in kept_by_operator))
        if by_name:
            lines.append(f"already {_verb(label)} by its name: "
                         + ", ".join(repr(n) for n in by_name))
        return lines or ["nothing changed"]

    def as_dict(self) -> dict:
        return {
            "product": self.product,
            "created": self.meta.get("created"),
            "seconds": self.meta.get("seconds"),
            "settings": self.meta.get("settings"),
            "defects": len(self.defects),
            "findings": [f.as_dict() | {"done": [str(x) for x in self.action_state(f)]}
                         for f in self.findings],
        }


ADVICE = {
    "no_geometry": "nothing imported; export the component's solid if it matters",
    "open_mesh": "kept; repair or re-export the body if its volume or contacts matter",
    "interference": "kept (the analysis takes the overlap as part of the assembled state); model "
                    "the hole in the CAD file if the parts must come apart",
    "units": "nothing changed; re-import the file in its true units",
    "unnamed": "nothing changed",
    "fit": "nothing changed",
    "isolated": "kept, but the plan sees no contact for it: move it in the CAD file, or ignore "
                "it ",  # + the label command (Report.action_state)
    "detached": "kept, but the plan sees no contact for them: move them in the CAD file, or "
                "ignore them ",
}


def _verb(label: str) -> str:
    return {"ignore": "ignored"}.get(label, f"set {label}")


def part_inputs(store: Store) -> tuple[list[PartInput], list[dict]]:
    """The report's view of the stored parts, and their rows of part_table."""
    assembly = store.load_assembly()
    rows = store.part_table()
    by_id = {r["id"]: r for r in rows}
    parts = [PartInput(p.name, p.path, p.vertices, p.faces, bool(by_id[p.id]["watertight"]),
                       float(by_id[p.id]["volume"])) for p in assembly.parts]
    return parts, rows


def empty_components(source: str | Path | None) -> tuple[list[str], str | None]:
    """Components without a solid in the source STEP file, and a note when it was not read."""
    if not source:
        return [], None
    path = Path(source)
    if path.suffix.lower() not in (".stp", ".step"):
        return [], None
    try:
        text = path.read_bytes()
    except OSError:
        return [], f"the source file {path} is no longer there: components without geometry " \
                   "were not checked"
    from dspstudio.core.report import components_without_geometry

    return components_without_geometry(text), None


def make_report(store: Store, settings: ReportSettings | None = None) -> Report:
    """Compute the report of a store's product, make its label edits and store it."""
    settings = settings or ReportSettings()
    start = time.perf_counter()
    parts, rows = part_inputs(store)
    source = store.info()["source"]
    empty, note = empty_components(source)
    findings = find_defects(parts, settings, empty)
    apply_actions(store, findings)
    seconds = time.perf_counter() - start
    meta = {"findings": [f.as_dict() for f in findings], "settings": settings.as_dict(),
            "seconds": round(seconds, 3), "created": datetime.now(UTC).isoformat(),
            "source": source, "notes": [note] if note else []}
    store.save_result(KIND, {}, meta, store.assembly_hash())
    return load_report(store, compute=False)


def apply_actions(store: Store, findings: list[Finding]) -> int:
    """Set the findings' labels, one transaction; returns how many labels changed.

    A label the operator set, or one read from the part's name, is left as it is. A label an
    earlier report set that no finding asks for now is set back to its default.
    """
    wanted: dict[tuple[str, str], tuple[object, str]] = {}
    for f in findings:
        for a in f.actions:
            wanted[(a.part, a.label)] = (a.value, f"{REASON}: {f.kind}: {f.detail}")
    changed = 0
    with store.session() as s:
        for row in s.scalars(select(PartRow)):
            source = json.loads(row.label_source)
            reasons = source.get("reasons", {})
            before = row.label_source
            for label in ("ignore",):
                want = wanted.get((row.name, label))
                mine = (source.get(label) == "inferred"
                        and str(reasons.get(label, "")).startswith(REASON))
                if want is not None and source.get(label) not in ("operator", "name"):
                    setattr(row, label, want[0])
                    source[label] = "inferred"
                    reasons[label] = want[1]
                elif want is None and mine:
                    setattr(row, label, False)
                    source[label] = "default"
                    reasons.pop(label, None)
            if reasons:
                source["reasons"] = reasons
            else:
                source.pop("reasons", None)
            row.label_source = json.dumps(source)
            if row.label_source != before:
                changed += 1
        if changed:
            product = s.scalar(select(ProductRow))
            if product is not None:
                product.updated = datetime.now(UTC)
    return changed


def load_report(store: Store, compute: bool = True) -> Report:
    """The stored report (computed now when there is none and `compute`)."""
    result = store.load_result(KIND)
    if result is None:
        if not compute:
            raise DspError(say(f"{store.name} has no import report; ",
                               Action("report", store.name, options=("--refresh",),
                                      verb="run")))
        return make_report(store)
    findings = [Finding.from_dict(d) for d in result.meta.get("findings", [])]
    labels = {r["name"]: r for r in store.part_table()}
    return Report(store.name, findings, result.meta, labels)


def report_lines(report: Report) -> list[str | Advice]:
    """The report as plain lines: a headline, then per finding what it is and what was done."""
    defects = report.defects
    head = (f"{report.product}: no CAD defects found" if not defects else
            f"{report.product}: {len(defects)} CAD defect(s) found")
    lines = [head]
    for f in report.findings:
        tag = "defect" if f.defect else "note"
        lines.append(f"- [{tag}] {f.kind}: {f.detail}")
        lines += ["    -> " + x for x in report.action_state(f)]
    lines += [f"  note: {n}" for n in report.meta.get("notes", [])]
    return lines


def warning_lines(report: Report) -> list[str | Advice]:
    """One line per defect with what was done, and where the whole report is (for `import`)."""
    lines = []
    for f in report.defects:
        if f.kind != "open_mesh":  # the reader's own warning names them
            lines.append(f"{f.detail}: " + joined("; ", report.action_state(f)))
    if report.findings:
        notes = len(report.findings) - len(report.defects)
        lines.append(say(f"import report: {len(report.defects)} defect(s), {notes} note(s); ",
                         Action("report", report.product, verb="see")))
    return lines
