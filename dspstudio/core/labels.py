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

from dspstudio.core.assembly import Labels, Part, mass_properties
from dspstudio.core.tasks import FLAGS, TASKS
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


# words after a part's head noun that only qualify it (side, instance, revision, size, units),
# and designation words before a standard's number: none of them says what the part is
QUALIFIERS = frozenset("""
    left right l r lh rh top bottom front rear back upper lower inner outer middle centre center
    side mirrored mirror copy new old final alt alternative variant version rev revision v ver
    assy asm assembly part body solid mm cm in inch x y z a b c d e f g h i j k
    links rechts oben unten vorne hinten gauche droite haut bas sinistra destra izquierda derecha
    iso din en ansi asme jis gb uni nf
""".split())
_WORD = re.compile(r"[a-z0-9äöüßàâçéèêëîïôûùüÿñáíóú][a-z0-9äöüßàâçéèêëîïôûùüÿñáíóú.#/-]*")
_QUALIFYING = re.compile(r"(\d[\d./x×*-]*(mm|cm|in)?|m\d[\d.x×*-]*|st\d[\d.x×*-]*|#\d+"
                         r"|v\d+[a-z]?|r\d+|rev\w*|\d+[a-z]?"
                         r"|[a-z]+\d[a-z\d]*)")  # a model or catalogue code: LIS3DH, NEMA17


def head_span(text: str) -> tuple[int, int] | None:
    """(start, end) in a normalised name of its head noun: the last word that is not a size, a
    number, a designation or a qualifier ("Motor Mount Plate (2) left" -> "plate"); None when
    the name is only sizes and designations ("ISO 4762 M3x10"). French, Italian and Spanish
    names put the head first ("Piastra base", "Vis CHC M3x10"): a first word of those languages'
    kinds (`ROMANCE_HEADS`) is the head."""
    words = list(_WORD.finditer(text))
    if words and _ROMANCE_HEAD.fullmatch(words[0].group(0)):
        return words[0].start(), words[0].end()
    for m in reversed(words):
        word = m.group(0).strip(".-/#")
        if word and word not in QUALIFIERS and not _QUALIFYING.fullmatch(word):
            return m.start(), m.start() + len(m.group(0).rstrip(".-/#"))
    return None


def rigid_head(name: str) -> bool:
    """Whether the head noun of a part's name is of a rigid kind (`RIGID_HEADS`)."""
    text = normalise(name)
    head = head_span(text)
    return head is not None and bool(_RIGID_HEAD.fullmatch(text[head[0]:head[1]]))


def match_pattern(name: str, table: tuple[Pattern, ...] | None = None) -> Pattern | None:
    """The pattern that says what a part called `name` is, or None.

    In English part names the head noun (the last word, after sizes, numbers, revision and
    instance suffixes) says what the part is and the words before it only qualify it: a "Motor
    Mount Plate" is a plate, a "Tube Anchor" an anchor. The first pattern (in table order) with
    a match over the head decides; where none has, a head noun of a rigid kind (`RIGID_HEADS`)
    names a rigid part and no pattern applies; only where the head says nothing at all does
    the first pattern that occurs anywhere in the name decide (a "Cable Tie" is a cable's).
    """
    text = normalise(name)
    patterns = pattern_table() if table is None else table
    head = head_span(text)
    if head is not None:
        for pattern in patterns:
            if any(m.start() < head[1] and m.end() > head[0]
                   for m in pattern.regex.finditer(text)):  # fmt: skip
                return pattern
        if _RIGID_HEAD.fullmatch(text[head[0]:head[1]]):
            return None
    for pattern in patterns:
        if pattern.regex.search(text):
            return pattern
    return None


# head nouns of rigid parts no pattern names (the name then says "a rigid part": not flexible,
# not the hardware a modifier mentions); English, German, French, Italian and Spanish
RIGID_HEADS = """
    anchor arm bar base beam bezel bolster boss brace bridge bumper cam carriage chassis clamp
    clevis collar column coupler cradle crossbar disc disk enclosure endcap extrusion finger
    fixture flange foot frame gantry gusset guard guide handle hinge hook hub jaw key knob latch
    leg lever link lug manifold mandrel mast nozzle paddle pedestal pillar pivot plunger
    post profile rail rib rocker saddle seat shell shoe skid sled slide slider socket spindle
    spine spoke stand stop strut support tab tower track tray trolley truss upright wedge wing
    yoke adapter adaptor coupling body case casing crank carrier holder mount bracket
    block housing rod shaft roller wheel cap cover lid panel plate spacer standoff shim
    halter halterung träger traeger winkel gehäuse gehaeuse deckel platte leiste schiene hebel
    griff rahmen sockel flansch buchse
    plaque capot couvercle boîtier boitier bride levier poignée poignee cadre socle
    supporto piastra coperchio staffa leva maniglia telaio
    soporte placa tapa cubierta palanca manija marco carcasa brida
""".split()
ROMANCE_HEADS = """
    vis vite viti tornillo tornillos écrou ecrou écrous dado dadi tuerca tuercas rondelle rondella
    arandela goupille spina perno pasador piastra placa plaque coperchio couvercle tapa capot
    cubierta supporto soporte staffa bride brida roulement cuscinetto rodamiento molla ressort
    muelle resorte courroie cinghia correa câble cavo capteur sensore aimant magnete imán iman
    inserto insert levier leva palanca boîtier boitier carcasa telaio cadre marco
""".split()
_ROMANCE_HEAD = re.compile("|".join(sorted(set(ROMANCE_HEADS), key=len, reverse=True)) + "s?")
_RIGID_HEAD = re.compile(r"(" + "|".join(sorted(set(RIGID_HEADS), key=len, reverse=True))
                         + r")(s|es|en|n|e|i)?")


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
    # the flag tokens are labels, not words of the name: "P01_baseplate_base" is a baseplate
    words = "_".join(t for i, t in enumerate(name.split("_")) if not i or t.lower() not in FLAGS)
    pattern = match_pattern(words, table)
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
