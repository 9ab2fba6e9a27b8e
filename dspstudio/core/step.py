"""STEP files: OpenCASCADE run in a child process, and the part instances the text declares.

The reader (cascadio) is native code that a damaged file can crash or hang, so it runs in a child
process that writes a GLB file; a crash or a hang is a one-line DspError, never the end of ours.
The text is read here too, without OpenCASCADE, to check what the reader returned against what the
file says it holds, and to tell a damaged file (a reference to an entity that is not there) from a
sound one.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from dspstudio.errors import DspError

# an entity instance `#12 = NAME(...);` or a complex one `#12 = (A(...) B(...));`, strings quoted
# (a quote inside a string is doubled, `''`, which reads as two strings back to back: the same
# bytes, and a pattern without nested repeats, so an odd quote in a damaged file cannot make it
# backtrack for ever)
# a string (between quotes) ends before the next statement: in a damaged file a lost quote
# must not swallow the statements after it (OpenCASCADE's reader resynchronises there too)
_QUOTED = rb"'[^';]*(?:;(?!\s*#\d+\s*=)[^';]*)*'"
ENTITY = re.compile(rb"#(\d+)\s*=\s*([^;']*(?:" + _QUOTED + rb"[^;']*)*);")
STRING = re.compile(rb"'[^']*'")
REFERENCE = re.compile(rb"#(\d+)")
KEYWORD = re.compile(rb"\s*\(?\s*([A-Z_][A-Z0-9_]*)")

READER = Path(__file__).with_name("step_reader.py")
TIMEOUT_S = 300.0  # the corpus's largest files take 2 s; $DSP_STEP_TIMEOUT overrides it
SOLIDS = {b"MANIFOLD_SOLID_BREP", b"BREP_WITH_VOIDS", b"FACETED_BREP",
          b"SHELL_BASED_SURFACE_MODEL", b"TESSELLATED_SOLID", b"TESSELLATED_SHELL"}


@dataclass(frozen=True)
class Tessellation:
    """How OpenCASCADE turns the STEP surfaces into triangles (BRepMesh deflections).

    linear   : chord error, the largest distance of a facet from its surface, in the file's
               length unit after OpenCASCADE's conversion (mm); it is the error the relation
               tolerances must absorb
    angular  : largest angle between neighbouring facet normals, radians
    relative : linear as a share of each edge's length instead of a distance
    """

    linear: float = 0.01
    angular: float = 0.5
    relative: bool = False

    def as_dict(self) -> dict:
        return {"linear": self.linear, "linear_unit": "mm", "angular": self.angular,
                "angular_unit": "rad", "relative": self.relative}

    def argv(self) -> list[str]:
        return [repr(float(self.linear)), repr(float(self.angular)), str(int(self.relative))]


# the settings of trimesh's own STEP loader (cascadio's defaults), so meshes are as they were
TESSELLATION = Tessellation()


def start_reader(source: Path, glb: Path,
                 tessellation: Tessellation = TESSELLATION) -> subprocess.Popen:
    """Start the child that tessellates `source` into `glb` (its output is discarded)."""
    return subprocess.Popen(
        [sys.executable, str(READER), str(source), str(glb), *tessellation.argv()],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,  # Ctrl-C reaches us, and we stop the child; the TUI keeps its tty
    )


def finish_reader(child: subprocess.Popen, source: Path, timeout: float | None = None) -> None:
    """Wait for the child; DspError, one line with what to do, if it crashed, hung or failed."""
    if timeout is None:
        timeout = float(os.environ.get("DSP_STEP_TIMEOUT") or TIMEOUT_S)
    try:
        status = child.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
        raise DspError(
            f"cannot read {source.name}: the STEP reader did not finish within {timeout:g} s — the "
            "file may be damaged; re-export it from your CAD system, or allow more time with "
            "DSP_STEP_TIMEOUT=SECONDS"
        ) from None
    except BaseException:  # Ctrl-C or an error of ours: never leave the reader running
        child.kill()
        child.wait()
        raise
    if status < 0:
        try:
            name = f"signal {-status}, {signal.Signals(-status).name}"
        except ValueError:
            name = f"signal {-status}"
        raise DspError(
            f"cannot read {source.name}: the STEP reader crashed ({name}) — the file is damaged "
            "or holds something the reader cannot handle; re-export it from your CAD system"
        )
    if status != 0:
        raise DspError(
            f"cannot read {source.name}: the STEP reader could not make meshes of it (exit status "
            f"{status}); check that it opens in a CAD program and export it again"
        )


@dataclass
class Declared:
    """What a STEP file's entities declare.

    instances : product name -> how many instances of that product, each with a solid, the
                assembly tree places (the paths from the root to it)
    solids    : number of solid entities in the file
    dangling  : (referencing entity id, its type, missing id) for references to undefined entities
    broken    : number of `#N = ...;` statements that could not be read as an entity
    repeated  : ids defined more than once
    """

    instances: Counter = field(default_factory=Counter)
    solids: int = 0
    dangling: list[tuple[int, str, int]] = field(default_factory=list)
    broken: int = 0
    repeated: list[int] = field(default_factory=list)

    @property
    def total(self) -> int:
        return sum(self.instances.values())


def declared(text: bytes) -> Declared:
    """Read the part instances a STEP file declares. text : the file's bytes."""
    start = text.find(b"DATA;")
    data = text[start + 5:] if start >= 0 else text
    entities: dict[int, tuple[bytes, bytes]] = {}  # id -> (type, body)
    out = Declared()
    for match in ENTITY.finditer(data):
        body = match.group(2)
        keyword = KEYWORD.match(body)
        clean = STRING.sub(b"", body) if b"'" in body else body
        if keyword is None or clean.count(b"(") != clean.count(b")"):
            out.broken += 1
            continue
        number = int(match.group(1))
        if number in entities:
            out.repeated.append(number)
        entities[number] = (keyword.group(1), body)
    bare = STRING.sub(b"", data)
    missing = {int(r) for r in REFERENCE.findall(bare)} - set(entities)
    for number, (kind, body) in entities.items() if missing else ():
        for ref in REFERENCE.findall(STRING.sub(b"", body)):
            if int(ref) in missing:
                out.dangling.append((number, kind.decode(), int(ref)))
    out.solids = sum(kind in SOLIDS for kind, _ in entities.values())
    out.instances = _instances(entities)
    return out


def _args(body: bytes) -> list[bytes]:
    """Top-level arguments of a simple entity `NAME(a, b, (c, d), 'e')`, each as raw text."""
    inner = body[body.find(b"(") + 1:body.rfind(b")")]
    args, depth, start, i = [], 0, 0, 0
    while i < len(inner):
        c = inner[i:i + 1]
        if c == b"'":
            i = inner.find(b"'", i + 1)
            while i >= 0 and inner[i + 1:i + 2] == b"'":
                i = inner.find(b"'", i + 2)
            if i < 0:
                break
        elif c == b"(":
            depth += 1
        elif c == b")":
            depth -= 1
        elif c == b"," and depth == 0:
            args.append(inner[start:i].strip())
            start = i + 1
        i += 1
    args.append(inner[start:].strip())
    return args


def _ref(arg: bytes) -> int | None:
    found = REFERENCE.fullmatch(arg.strip())
    return int(found.group(1)) if found else None


def _string(arg: bytes) -> str:
    arg = arg.strip()
    if len(arg) >= 2 and arg[:1] == b"'" and arg[-1:] == b"'":
        return arg[1:-1].replace(b"''", b"'").decode("latin-1")
    return ""


def _instances(entities: dict[int, tuple[bytes, bytes]]) -> Counter:
    """Product name -> number of its solid-bearing instances in the assembly tree."""
    by_kind: dict[bytes, list[int]] = {}
    for number, (kind, _) in entities.items():
        by_kind.setdefault(kind, []).append(number)

    def simple(kind: bytes) -> list[tuple[int, list[bytes]]]:
        return [(n, _args(entities[n][1])) for n in by_kind.get(kind, ())
                if not entities[n][1].lstrip().startswith(b"(")]

    def kind_of(number: int | None) -> bytes | None:
        return entities[number][0] if number in entities else None

    # product definition -> product name, through its formation
    formation_product = {n: _ref(a[2]) for n, a in simple(b"PRODUCT_DEFINITION_FORMATION")
                         if len(a) > 2}
    formation_product |= {n: _ref(a[2]) for n, a in
                          simple(b"PRODUCT_DEFINITION_FORMATION_WITH_SPECIFIED_SOURCE")
                          if len(a) > 2}
    product_name = {n: _string(a[1]) or _string(a[0]) for n, a in simple(b"PRODUCT") if len(a) > 1}
    definition_name = {}
    for n, a in (simple(b"PRODUCT_DEFINITION")
                 + simple(b"PRODUCT_DEFINITION_WITH_ASSOCIATED_DOCUMENTS")):
        if len(a) > 2:
            product = formation_product.get(_ref(a[2]))
            definition_name[n] = product_name.get(product, f"#{n}")
    # representations, linked by plain shape representation relationships (same part)
    linked: dict[int, set[int]] = {}
    for _, a in simple(b"SHAPE_REPRESENTATION_RELATIONSHIP"):
        if len(a) > 3 and _ref(a[2]) and _ref(a[3]):
            linked.setdefault(_ref(a[2]), set()).add(_ref(a[3]))
            linked.setdefault(_ref(a[3]), set()).add(_ref(a[2]))

    def direct_solids(rep: int) -> int:
        if rep not in entities:
            return 0
        args = _args(entities[rep][1])
        items = REFERENCE.findall(args[1]) if len(args) > 1 else []
        return sum(kind_of(int(i)) in SOLIDS for i in items)

    def rep_solids(rep: int) -> int:
        seen, todo, count = {rep}, [rep], 0
        while todo:
            current = todo.pop()
            count += direct_solids(current)
            for other in linked.get(current, ()):
                if other not in seen:
                    seen.add(other)
                    todo.append(other)
        return count

    shape_of = {n: _ref(a[2]) for n, a in simple(b"PRODUCT_DEFINITION_SHAPE") if len(a) > 2}
    solids: Counter = Counter()
    for _, a in simple(b"SHAPE_DEFINITION_REPRESENTATION"):
        if len(a) > 1:
            definition = shape_of.get(_ref(a[0]))
            rep = _ref(a[1])
            if definition in definition_name and rep is not None:
                solids[definition] += rep_solids(rep)
    parents: dict[int, list[int]] = {}
    for _, a in simple(b"NEXT_ASSEMBLY_USAGE_OCCURRENCE"):
        if len(a) > 4 and _ref(a[3]) in definition_name and _ref(a[4]) in definition_name:
            parents.setdefault(_ref(a[4]), []).append(_ref(a[3]))
    paths: dict[int, int] = {}  # definition -> number of paths from a root to it

    def count_paths(definition: int, visiting: set[int]) -> int:
        if definition in paths:
            return paths[definition]
        if definition in visiting:  # a cycle in a damaged tree places nothing
            return 0
        above = parents.get(definition)
        if not above:
            paths[definition] = 1
            return 1
        visiting.add(definition)
        total = sum(count_paths(parent, visiting) for parent in above)
        visiting.discard(definition)
        paths[definition] = total
        return total

    counts: Counter = Counter()
    for definition, name in definition_name.items():
        if solids[definition]:
            number = count_paths(definition, set())
            if number:
                counts[name] += number
    return counts


def damage(declared: Declared) -> str | None:
    """What is wrong in the text of a STEP file, in a few words, or None when nothing is."""
    problems = []
    if declared.dangling:
        number, kind, missing = declared.dangling[0]
        more = len(declared.dangling) - 1
        problems.append(f"#{missing} is referenced (by #{number} {kind}) but never defined"
                        + (f", and {more} more reference(s) like it" if more else ""))
    if declared.broken:
        problems.append(f"{declared.broken} entity statement(s) cannot be read")
    if declared.repeated:
        problems.append(f"#{declared.repeated[0]} is defined "
                        + (f"twice (and {len(declared.repeated) - 1} more)"
                           if len(declared.repeated) > 1 else "twice"))
    return "; ".join(problems) or None


def missing_instances(declared: Declared, names: list[str]) -> dict[str, tuple[int, int]]:
    """Products with fewer instances read than declared: name -> (read, declared).

    names : the parts read, named by product; the reader suffixes repeats (`nut`, `nut_1`, ...)
    """
    read: Counter = Counter()
    for name in names:
        product = name
        while product not in declared.instances and re.search(r"_\d+$", product):
            product = product.rsplit("_", 1)[0]
        read[product] += 1
    return {name: (read[name], count) for name, count in declared.instances.items()
            if read[name] < count}
