"""Part labels: the vocabulary, labels read from part names, and inference from names and shapes.

A name carries labels after its first `_`-separated token, which names the part itself:
`P4_motor_manual_value` is part "P4" with task `manual` and flag `value`; `bolt_1_6` carries no
label (its first token is its own name) and gets task `bolt` by inference from the word "bolt".
Matching is case-insensitive. The operator's edits (store) always win over both.

Inference reads the hardware patterns of `data/hardware.toml` (designations such as `ISO 7045`,
`M3x8`, `#10-32`, abbreviations such as SHCS, catalogue descriptions, kinds of nut, washer, pin,
bearing, ring, rivet, insert, belt, spring, cable), after the user's own pattern files
(`DSP_LABEL_PATTERNS`, or `--patterns` at import). Where the name says nothing, `shape_cues` reads
the shape. Each inferred label keeps its reason in `source["reasons"]`, a map from label kind to
the rule that fired; the other keys of `source` stay one of LABEL_SOURCES.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from dspstudio.core.assembly import FLAGS, TASKS, Labels, Part, mass_properties
from dspstudio.errors import DspError

DEFAULT_TASK = "graspable"
HARDWARE_FILE = Path(__file__).with_name("data") / "hardware.toml"
PATTERNS_ENV = "DSP_LABEL_PATTERNS"
PATTERN_FLAGS = ("value", "flexible", "permanent")  # flags a pattern may give


@dataclass(frozen=True)
class Pattern:
    """One row of a pattern file: a regular expression over the normalised name and its labels."""

    name: str
    regex: re.Pattern
    task: str | None
    flags: tuple[str, ...]
    file: str  # the file's name, shown in the reason


def normalise(name: str) -> str:
    """Lower-case name, camelCase split, `_` read as a space (`SidePanel` -> `side panel`)."""
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)
    return " ".join(spaced.replace("_", " ").lower().split())


def name_words(name: str) -> list[str]:
    """Lower-case words of a name, split on anything not a letter or digit and on camelCase."""
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)
    return [w.lower() for w in re.split(r"[^A-Za-z0-9]+", spaced) if w]


def read_patterns(path: str | Path) -> tuple[Pattern, ...]:
    """The patterns of one TOML file; DspError naming the file and line of what is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DspError(f"pattern file {path} cannot be read ({exc.strerror}); check the path") \
            from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DspError(f"pattern file {path}: {exc}; fix it (TOML, see "
                       f"{HARDWARE_FILE.name} for the format)") from None
    rows = data.get("pattern", [])
    starts = [i + 1 for i, line in enumerate(text.splitlines()) if line.strip() == "[[pattern]]"]
    if not isinstance(rows, list):
        raise DspError(f"pattern file {path}: `pattern` must be an array of tables "
                       "([[pattern]] sections)")
    patterns = []
    for k, row in enumerate(rows):
        where = f"pattern file {path}, line {starts[k] if k < len(starts) else '?'}"
        if not isinstance(row, dict) or not isinstance(row.get("regex"), str):
            raise DspError(f"{where}: each [[pattern]] needs a `regex` string")
        try:
            regex = re.compile(row["regex"], re.IGNORECASE)
        except re.error as exc:
            raise DspError(f"{where}: bad regex {row['regex']!r} ({exc})") from None
        task = row.get("task")
        if task is not None and task not in TASKS:
            raise DspError(f"{where}: unknown task {task!r}; use one of {', '.join(TASKS)}")
        flags = row.get("flags", [])
        if not isinstance(flags, list) or any(f not in PATTERN_FLAGS for f in flags):
            raise DspError(f"{where}: flags must be a list of {', '.join(PATTERN_FLAGS)}")
        if task is None and not flags:
            raise DspError(f"{where}: a pattern needs a `task` or `flags`")
        patterns.append(Pattern(str(row.get("name", row["regex"])), regex, task, tuple(flags),
                                path.name))
    return tuple(patterns)


@lru_cache(maxsize=16)
def _cached_patterns(path: str, mtime: float) -> tuple[Pattern, ...]:
    return read_patterns(path)


def pattern_table(extra: list[str | Path] | tuple = ()) -> tuple[Pattern, ...]:
    """User patterns (`extra`, then the files in DSP_LABEL_PATTERNS) before the built-in ones."""
    files = [Path(p) for p in extra]
    files += [Path(p) for p in os.environ.get(PATTERNS_ENV, "").split(os.pathsep) if p]
    files.append(HARDWARE_FILE)
    table: list[Pattern] = []
    for f in files:
        try:
            mtime = f.stat().st_mtime
        except OSError:
            raise DspError(f"pattern file {f} not found; check the path (--patterns or "
                           f"{PATTERNS_ENV})") from None
        table.extend(_cached_patterns(str(f), mtime))
    return tuple(table)


def match_pattern(name: str, table: tuple[Pattern, ...] | None = None) -> Pattern | None:
    """The first pattern whose regex occurs in the normalised name, or None."""
    text = normalise(name)
    for pattern in pattern_table() if table is None else table:
        if pattern.regex.search(text):
            return pattern
    return None


def labels_from_name(name: str, table: tuple[Pattern, ...] | None = None) -> Labels:
    """Labels for a part called `name`: read from its label tokens, else inferred.

    A task token followed by words that name another kind of part is part of the name, not a
    label (`adxl_screw_spacer`). Every label kind gets a source: "name" (read from a token),
    "inferred" (from a pattern) or "default"; `source["reasons"]` says which pattern gave each
    inferred label.
    """
    tokens = [t.lower() for t in name.split("_")]
    label_tokens = set(tokens[1:])
    labels = Labels(source={kind: "default" for kind in ("task", *FLAGS)})
    reasons: dict[str, str] = {}
    pattern = match_pattern(name, table)
    tasks = [t for i, t in enumerate(tokens) if i and t in TASKS
             and not _names_a_kind(" ".join(tokens[i + 1:]), table)]
    if tasks:
        labels.task = tasks[0]
        labels.source["task"] = "name"
    elif pattern is not None and pattern.task is not None:
        labels.task = pattern.task
        labels.source["task"] = "inferred"
        reasons["task"] = f"pattern {pattern.name} ({pattern.file})"
    else:
        labels.task = DEFAULT_TASK
    for flag in FLAGS:
        if flag in label_tokens:
            setattr(labels, flag, True)
            labels.source[flag] = "name"
        elif pattern is not None and flag in pattern.flags:
            setattr(labels, flag, True)
            labels.source[flag] = "inferred"
            reasons[flag] = f"pattern {pattern.name} ({pattern.file})"
    if reasons:
        labels.source["reasons"] = reasons
    return labels


def _names_a_kind(rest: str, table: tuple[Pattern, ...] | None) -> bool:
    """Whether the tokens after a task word name the part's kind (`adxl_screw_spacer` is a
    spacer, not a screw; `P25_screw_M3` is a screw)."""
    pattern = match_pattern(rest, table) if rest else None
    return pattern is not None and pattern.task is not None


def infer_task(name: str) -> tuple[str, bool]:
    """(task, whether a pattern gave one) from a name; `graspable` when none does."""
    pattern = match_pattern(name)
    if pattern is None or pattern.task is None:
        return DEFAULT_TASK, False
    return pattern.task, True


def label_reason(labels: Labels, kind: str) -> str:
    """Why a label has its value: the rule that fired, or its plain source."""
    source = labels.source.get(kind, "default")
    reason = labels.source.get("reasons", {}).get(kind)
    return f"{source}: {reason}" if reason and source == "inferred" else source


def label_parts_of(parts: list[Part], patterns: list[str | Path] | tuple = ()) -> None:
    """Label every part that has no operator edit: from its name, then from its shape.

    A part whose labels carry an operator source keeps them all; the others are labelled again
    (with the user's `patterns` first) and, where the name gives no task, by `shape_cues`.
    """
    from dspstudio.core.shape_cues import shape_labels

    table = pattern_table(patterns)
    fresh = [p for p in parts if "operator" not in p.labels.source.values()]
    for part in fresh:
        part.labels = labels_from_name(part.name, table)
    shape_labels([p for p in fresh if p.labels.source.get("task") == "default"], parts)
    infer_base(parts)


BASE_SHARE = 0.5  # the frame under a cover is at least this share of the cover's volume
COVER_TASKS = ("plate",)
LOOSE_TASKS = ("screw", "bolt", "nut", "manual")  # never the frame a product is built on


def infer_base(parts: list[Part]) -> None:
    """Flag as `base` the part the product is built on, where the largest part is a cover.

    METHOD's root is the base part, else the part of largest volume. A cover (a `plate`: lid,
    panel, cover) comes off, whatever its size: where the largest part is one, the largest part
    that is not a cover, a fastener or a manual part and has at least `BASE_SHARE` of its volume
    is the base (turtleneck: `Frame` under its `lid`). Nothing changes where any part has a base
    label (name, operator edit, or one cleared by the operator) or no such part exists.
    """
    if any(p.labels.base or p.labels.source.get("base") in ("name", "operator") for p in parts):
        return
    active = [p for p in parts if not (p.labels.ignore or p.labels.permanent)]
    if len(active) < 2:
        return
    volume = {id(p): mass_properties(p)[0] for p in active}
    largest = max(active, key=lambda p: volume[id(p)])
    if largest.labels.task not in COVER_TASKS or "base" in name_words(largest.name):
        return
    frames = [p for p in active if p.labels.task not in COVER_TASKS + LOOSE_TASKS
              and not p.labels.flexible and volume[id(p)] >= BASE_SHARE * volume[id(largest)]]
    if not frames:
        return
    base = max(frames, key=lambda p: volume[id(p)])
    base.labels.base = True
    base.labels.source["base"] = "inferred"
    base.labels.source.setdefault("reasons", {})["base"] = (
        f"the largest part that is not a cover ({largest.name!r}, a {largest.labels.task}, comes "
        "off)")
