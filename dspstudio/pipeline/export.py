"""Export operations: a plan of a store to JSON, the human-worker guide (HTML / Markdown), MCAP.

Every output is first written beside its target under a temporary name and moved into place only
when all requested outputs are complete, so a failure (or a cancel) leaves no half-written file.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dspstudio.advice import Action, Advice, say
from dspstudio.core.export.guide import (
    GuideSettings,
    guide_html,
    guide_markdown,
    guide_steps,
    overview_picture,
    step_pictures,
)
from dspstudio.core.export.mcap import write_mcap
from dspstudio.core.plan import Plan
from dspstudio.errors import DspError
from dspstudio.pipeline.plan_input import PLAN_KIND
from dspstudio.pipeline.planning import refuse_earlier_revision, show, show_sequence
from dspstudio.pipeline.results import RELATIONS_KIND, relations_of
from dspstudio.pipeline.robot import stored_motions
from dspstudio.pipeline.verify import analysed_parts, verify_segments, workcell_of
from dspstudio.progress import Progress, null_progress
from dspstudio.store import Store

GUIDE_SUFFIXES = {".html": "html", ".htm": "html", ".md": "md", ".markdown": "md"}
JSON_FORMAT = "dspstudio-plan/1"


@dataclass
class ExportSummary:
    """What one export wrote."""

    product: str
    run: int
    steps: int
    written: list[Path] = field(default_factory=list)
    warnings: list[str | Advice] = field(default_factory=list)
    seconds: float = 0.0

    def describe(self) -> str:
        files = ", ".join(str(p) for p in self.written)
        return f"exported plan run {self.run} of {self.product} ({self.steps} steps): {files}"


def load_plan(store: Store, run_id: int | None = None) -> Plan:
    """The plan of a run (latest plan by default), as `dspstudio show` gives it."""

    name = store.name
    runs = store.list_runs(kind=PLAN_KIND)
    plans = [r.id for r in runs]
    if not plans:
        raise DspError(say(f"{name} has no plan yet; ",
                           Action("plan", name, verb="run", then="first")))
    if run_id is not None and run_id not in plans:
        raise DspError(
            say(f"{name} has no plan run {run_id} (plan runs: {', '.join(map(str, plans))}); "
                "list them ", Action("runs", name, verb="with"), " or make one ",
                Action("plan", name, verb="with"))
        )
    run = runs[-1] if run_id is None else runs[plans.index(run_id)]
    refuse_earlier_revision(store, run, "exported (its pictures and motions would show the "
                                        "present parts)")
    return show(store, run_id)


def plan_document(store: Store, plan: Plan) -> dict:
    """The JSON export: the plan's JSON (`show --json`), the product's name and its parts."""
    parts = [
        {
            k: row[k]
            for k in (
                "id",
                "name",
                "task",
                "value",
                "base",
                "ignore",
                "flexible",
                "tool",
                "volume",
                "com",
                "bbox",
            )
        }
        for row in store.part_table()
    ]
    return {"format": JSON_FORMAT, "product": store.name, **plan.to_json(), "parts": parts}


def guide_kind(path: Path) -> str:
    """ "html" or "md" from the file's suffix; DspError for anything else."""
    kind = GUIDE_SUFFIXES.get(Path(path).suffix.lower())
    if kind is None:
        raise DspError(
            f"unknown guide format {Path(path).suffix or '(no suffix)'!r} for {path}; "
            "name the file FILE.html (one page, pictures embedded) or FILE.md (pictures beside it)"
        )
    return kind


def images_folder(md_path: Path) -> Path:
    """The folder of a Markdown guide's pictures: FILE_images beside FILE.md."""
    md_path = Path(md_path)
    return md_path.with_name(f"{md_path.stem}_images")


class _Staging:
    """Temporary files and folders beside their targets, moved into place together on commit."""

    def __init__(self) -> None:
        self.moves: list[tuple[Path, Path]] = []

    def temp_for(self, target: Path) -> Path:
        token = f"{os.getpid()}-{secrets.token_hex(4)}"  # never an old run's leftover
        temp = target.with_name(f".{target.name}.{token}.tmp")
        self.moves.append((temp, target))
        return temp

    def write(self, target: Path, data: bytes) -> None:
        self.temp_for(target).write_bytes(data)

    def commit(self) -> None:
        for temp, target in self.moves:
            if temp.is_dir():
                old = temp.with_suffix(".old")
                if target.exists():
                    os.replace(target, old)
                os.replace(temp, target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(temp, target)
        self.moves = []

    def discard(self) -> None:
        for temp, _ in self.moves:
            if temp.is_dir():
                shutil.rmtree(temp, ignore_errors=True)
            elif temp.exists():
                temp.unlink()
        self.moves = []


def _check_targets(targets: list[Path], folders: tuple[Path, ...] = ()) -> list[Path]:
    """DspError for a target given twice, a folder given as a file, or one under a file; the
    folders that do not exist yet (outermost first), which the export creates."""
    seen = set()
    missing: list[Path] = []
    for t in [*targets, *folders]:
        resolved = t.resolve()
        if resolved in seen:
            raise DspError(f"{t} is given for two outputs; give each output its own file")
        seen.add(resolved)
        up = [p for p in [t.parent, *t.parent.parents] if not p.exists()]
        first = (up[-1].parent if up else t.parent)
        if not first.is_dir():
            raise DspError(f"{first} is a file, not a folder; write {t.name} elsewhere")
        missing += [p for p in reversed(up) if p not in missing]
        if t.is_dir() and t not in folders:
            raise DspError(f"{t} is a folder; give a file name")
    return missing


def _make_folders(folders: list[Path]) -> list[Path]:
    """Create the missing output folders (outermost first); the ones made, for a failed export
    to take away again."""
    made = []
    try:
        for f in folders:
            f.mkdir()
            made.append(f)
    except OSError as exc:
        _remove_folders(made)
        raise DspError(f"cannot create the folder {f}: {exc.strerror}; write elsewhere") from None
    return made


def _remove_folders(made: list[Path]) -> None:
    for f in reversed(made):
        try:
            f.rmdir()  # only while empty: nothing of anyone else's is removed
        except OSError:
            pass


def export_plan(
    store: Store,
    run_id: int | None = None,
    json_path: Path | str | None = None,
    guide_path: Path | str | None = None,
    mcap_path: Path | str | None = None,
    settings: GuideSettings | None = None,
    progress: Progress = null_progress,
    sequence: list[int] | None = None,
    force: bool = False,
) -> ExportSummary:
    """Write the requested exports of one plan run; all of them or none.

    sequence   : part ids in removal order, another sequence of the run (an alternative the
                 operator chose) instead of its best plan

    json_path  : the plan dict (as `show --json`) with the product name and parts
    guide_path : FILE.html (self-contained) or FILE.md (+ FILE_images/step-NN.png)
    mcap_path  : ROS 2 messages: the plan JSON, and per robot step its contact pose and joint
                 trajectory (DspError when a robot step has no trajectory: run simulate, plan);
                 the file is read back and verified (`dspstudio verify`) before it is moved
                 into place, and one that fails is not written (DspError naming the first
                 violation) unless `force`, which writes it with a warning
    """
    t0 = time.perf_counter()
    paths = {
        k: Path(p)
        for k, p in (("json", json_path), ("guide", guide_path), ("mcap", mcap_path))
        if p is not None
    }
    if not paths:
        raise DspError(
            "nothing to export; give --json FILE, --guide FILE.html|FILE.md or --mcap FILE"
        )
    kind = guide_kind(paths["guide"]) if "guide" in paths else None
    targets = list(paths.values())
    folders = (images_folder(paths["guide"]),) if kind == "md" else ()
    missing = _check_targets(targets, folders)
    if sequence is None:
        plan = load_plan(store, run_id)
    else:

        load_plan(store, run_id)  # the same refusals for a missing run
        plan = show_sequence(store, run_id, list(sequence))
    summary = ExportSummary(store.name, int(plan.run), len(plan.steps))
    if not plan.available:
        why = (plan.explanation or [""])[0]
        summary.warnings.append(
            f"this plan is NOT available: a step is blocked, unstable or has no clear robot "
            f"motion, so following it will fail{': ' + why if why else ''}"
        )
    if plan.robot_simulated is False and any(st.robot for st in plan.steps):
        summary.warnings.append(
            say("the plan was made without robot simulation: its robot steps were not checked "
                "for reach or collisions; ", Action("simulate", store.name, verb="run"),
                ", then ", Action("plan", store.name, then="again"))
        )
    if plan.stale:
        summary.warnings.append(
            say(f"plan run {plan.run} is stale: the geometry or labels changed since it was "
                "made; ", Action("plan", store.name, verb="run"), " for a current plan")
        )
    made = _make_folders(missing)  # the exports' folders, removed again when it fails
    staging = _Staging()
    done = False
    try:
        if "json" in paths:
            doc = plan_document(store, plan)
            staging.write(paths["json"], (json.dumps(doc, indent=2) + "\n").encode())
        if "guide" in paths:
            _stage_guide(store, plan, paths["guide"], kind, staging, settings, progress)
        if "mcap" in paths:
            progress(0, 2, "writing MCAP")
            temp = staging.temp_for(paths["mcap"])
            _stage_mcap(store, plan, temp, paths["mcap"], force, summary, progress)
        staging.commit()
        done = True
    finally:
        staging.discard()
        if not done:
            _remove_folders(made)
    summary.written = [*targets, *folders]
    summary.seconds = time.perf_counter() - t0
    return summary


def _stage_mcap(store: Store, plan: Plan, temp: Path, target: Path, force: bool,
                summary: ExportSummary, progress: Progress) -> None:  # fmt: skip
    """Write the MCAP to `temp`, read it back and verify it: a file that fails is refused (or,
    with `force`, kept with a warning)."""
    from dspstudio.core.export.mcap import joint_state_faults, read_segments

    motions, workcell = stored_motions(store)
    # show() already put each robot step's contact, slot and trajectory into the plan; the
    # stored motions add what the verifier needs (velocities, grasp times, opening)
    write_mcap(temp, plan, motions, store.name, workcell, viewer_scene(store, workcell))
    progress(1, 2, "verifying MCAP")
    segments, _, head = read_segments(temp)
    found = []
    if segments:  # an all-human plan has no trajectory to verify
        found = verify_segments(store, segments, workcell_of(head.get("workcell"), None))
        found += joint_state_faults(temp)
    progress(2, 2, "MCAP verified")
    if not found:
        return
    more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
    if not force:
        raise DspError(f"{target} not written, it fails verification: {found[0]}{more}; "
                       "give --force to write it anyway")  # fmt: skip
    summary.warnings.append(f"{target} fails verification (written with --force): "
                            f"{found[0]}{more}")  # fmt: skip


def viewer_scene(store: Store, workcell: str):
    """The workcell and the analysed parts (matrix order) the MCAP's viewer topics show."""
    from dspstudio.core.export.viewer import ViewerScene
    from dspstudio.core.robot.workcell import load_workcell

    return ViewerScene(load_workcell(workcell_of(workcell, None)), analysed_parts(store))


def _stage_guide(
    store: Store,
    plan: Plan,
    path: Path,
    kind: str,
    staging: _Staging,
    settings: GuideSettings | None,
    progress: Progress,
) -> None:
    assembly = store.load_assembly()
    rel = relations_of(store.load_result(RELATIONS_KIND))  # where analyze set each permanent part
    steps = guide_steps(assembly, plan, settings, rel.set_in if rel else None)
    pictures = step_pictures(assembly, steps, settings, progress)
    stale = plan.stale
    if kind == "html":
        overview = overview_picture(assembly, settings)
        text = guide_html(store.name, plan, steps, pictures, settings, stale=stale,
                          overview=overview)  # fmt: skip
        staging.write(path, text.encode("utf-8"))
        return
    folder = images_folder(path)
    temp_folder = staging.temp_for(folder)
    temp_folder.mkdir()
    names = []
    for step, png in zip(steps, pictures):
        name = f"step-{step.number:02d}.png"
        (temp_folder / name).write_bytes(png)
        names.append(f"{folder.name}/{name}")
    text = guide_markdown(store.name, plan, steps, names, stale=stale, settings=settings)
    staging.write(path, text.encode("utf-8"))


def run_export_for_demo(
    store: Store,
    progress: Progress = null_progress,
    echo: Callable = print,
    settings: GuideSettings | None = None,
) -> ExportSummary:
    """`dspstudio demo`'s export stage: the guide (HTML), JSON and, when it can, MCAP.

    The files go beside the product's store: <name>-guide.html, <name>-plan.json, and
    <name>.mcap when every robot step of the latest plan has a trajectory (robot simulation
    ran before the plan); otherwise the MCAP is skipped with a line saying why.
    """
    folder = store.path.parent
    plan = load_plan(store)
    missing = [st.name for st in plan.steps[:-1] if st.robot and st.trajectory is None]
    mcap = folder / f"{store.name}.mcap" if not missing else None
    summary = export_plan(
        store,
        run_id=int(plan.run),
        json_path=folder / f"{store.name}-plan.json",
        guide_path=folder / f"{store.name}-guide.html",
        mcap_path=mcap,
        settings=settings,
        progress=progress,
    )
    echo(summary.describe())
    if missing:
        echo(
            say(f"MCAP skipped: {len(missing)} robot step(s) of plan run {plan.run} have no "
                f"trajectory (first: {missing[0]}); ", Action("simulate", store.name, verb="run"),
                " and ", Action("plan", store.name), ", then ",
                Action("export", options=("--mcap", "FILE")))
        )
    return summary
