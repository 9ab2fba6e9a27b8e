"""Damaged CAD files through the CLI: a one-line error or an import whose warnings say what is off.

The fuzz test mutates the shared STEP files (byte flips, deleted, duplicated and cut lines) with a
fixed seed; OpenCASCADE crashes on some of them, which must cost a clean error, not the process.
"""

import faulthandler
import re
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import AS1, TOOLPOST

FULL = {AS1: 18, TOOLPOST: 8}
MUTATION_KINDS = ("flip", "delete", "duplicate", "cut")


def mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    """One random damage to a STEP text: flip a bit, delete, duplicate or cut short one line."""
    lines = data.split(b"\n")
    i = int(rng.integers(len(lines)))
    kind = MUTATION_KINDS[int(rng.integers(len(MUTATION_KINDS)))]
    if kind == "flip" and lines[i]:
        line = bytearray(lines[i])
        line[int(rng.integers(len(line)))] ^= 1 << int(rng.integers(7))
        lines[i] = bytes(line)
    elif kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "cut":
        lines[i] = lines[i][: int(rng.integers(len(lines[i]) + 1))]
    return f"{kind} line {i + 1}", b"\n".join(lines)


def mutants(folder: Path, count: int, seed: int = 0) -> list[tuple[Path, Path, str]]:
    """`count` damaged copies of AS1 (two in three) and ToolPost: (file, original, what done)."""
    rng = np.random.default_rng(seed)
    sources = {AS1: AS1.read_bytes(), TOOLPOST: TOOLPOST.read_bytes()}
    out = []
    for k in range(count):
        original = AS1 if k % 3 else TOOLPOST
        what, data = mutate(sources[original], rng)
        path = folder / f"m{k:02d}.stp"
        path.write_bytes(data)
        out.append((path, original, what))
    return out


def lines_of(text: str) -> list[str]:
    return [line for line in text.strip().splitlines() if line.strip()]


def names_what_is_missing(warning: str) -> bool:
    """A warning that names the parts missing, or the entity missing from the file."""
    return bool(re.search(r"missing '[^']+'|#\d+ is referenced .* but never defined", warning))


def check_outcome(result, projects: Path, path: Path, original: Path, what: str) -> str:
    """Assert a mutant's import is a clean error or a warned import; returns the outcome's kind."""
    label = f"{path.name} ({original.name}, {what})"
    assert "Traceback" not in result.output, label + "\n" + result.output
    if result.exit_code != 0:
        assert result.exit_code == 1 and isinstance(result.exception, SystemExit), label
        errors = lines_of(result.stderr)
        assert len(errors) == 1 and errors[0].startswith("error:"), label + "\n" + result.output
        assert not result.stdout.strip(), label
        assert not (projects / f"{path.stem}.dsp").exists(), label  # the store is unchanged
        return "crash" if "crashed (signal" in errors[0] else "error"
    summary = lines_of(result.stdout)
    assert len(summary) == 1, label + "\n" + result.output
    parts = int(re.search(r": (\d+) parts into", summary[0]).group(1))
    notes = lines_of(result.stderr)
    assert all(n.startswith("warning: ") for n in notes), label + "\n" + result.output
    if parts < FULL[original]:
        assert any(names_what_is_missing(n) for n in notes), label + "\n" + result.output
        return "fewer"
    return "read"


@pytest.mark.slow  # 52 imports, about half a second each
def test_fuzzed_step_files_give_an_error_or_a_warned_import(cli, projects, tmp_path):
    outcomes = []
    faulthandler.dump_traceback_later(600, exit=True)  # a hang fails the run, never stalls it
    try:
        for path, original, what in mutants(tmp_path, 52):
            result = cli("import", path, ok=False)
            outcomes.append(check_outcome(result, projects, path, original, what))
    finally:
        faulthandler.cancel_dump_traceback_later()
    # the seeded set meets each case: reader crashes, parts lost (and named), clean imports
    assert {"crash", "fewer", "read"} <= set(outcomes), outcomes


def test_a_step_file_that_crashes_the_reader_is_a_one_line_error(cli, projects, tmp_path):
    lines = AS1.read_bytes().split(b"\n")
    damaged = tmp_path / "bad.stp"
    damaged.write_bytes(b"\n".join(lines[:5838] + lines[5839:]))  # sed '5839d'
    result = cli("import", damaged, ok=False)
    assert check_outcome(result, projects, damaged, AS1, "delete line 5839") == "crash"
    assert "cannot read bad.stp: the STEP reader crashed (signal 11" in result.stderr
    assert "re-export it" in result.stderr
    assert list(projects.iterdir()) == []


def test_a_step_reader_past_its_time_is_stopped_with_a_one_line_error(cli, projects,
                                                                     monkeypatch, step_cache):
    monkeypatch.setenv("DSP_STEP_TIMEOUT", "0.01")  # AS1 takes a few tenths of a second
    result = cli("import", AS1, ok=False)
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert lines_of(result.stderr) == [
        "error: cannot read as1-oc-214.stp: the STEP reader did not finish within 0.01 s — the "
        "file may be damaged; re-export it from your CAD system, or allow more time with "
        "DSP_STEP_TIMEOUT=SECONDS"]
    assert list(projects.iterdir()) == []


def test_a_step_file_whose_parts_the_reader_drops_imports_with_a_warning_naming_them(
        cli, projects, tmp_path):
    # line 3538 of AS1 is the middle of a spline of the l-bracket: without it the reader drops
    # the l-bracket's solid, and both its instances, while the file still declares them
    lines = AS1.read_bytes().split(b"\n")
    damaged = tmp_path / "as1.stp"
    damaged.write_bytes(b"\n".join(lines[:3537] + lines[3538:]))
    result = cli("import", damaged)
    assert "as1: 16 parts" in result.stdout, result.output
    warnings = lines_of(result.stderr)
    assert warnings[0] == (
        "warning: as1.stp declares 18 part instances, 16 were read: missing 'l-bracket' (2 of 2); "
        "re-export the file from your CAD system if those parts matter")
    # without the brackets the rod and its nuts hang in the air: the import report says so
    assert any("('rod', 'nut_1', 'nut') touch each other but nothing" in w for w in warnings)
    assert all(w.startswith("warning: ") for w in warnings)


def test_seeded_byte_damage_that_drops_parts_names_them_and_no_part_that_was_read(
        cli, projects, tmp_path):
    # seed 35 of the fuzz rule: 64 bytes of AS1 set at random; one eats a closing quote, and
    # the reader drops the l-bracket's solid. The warning names the brackets; the plate, which
    # was read, is not called "a component with no solid"
    import random

    rng = random.Random(35)
    data = bytearray(AS1.read_bytes())
    for _ in range(rng.choice([1, 4, 16, 64])):
        data[rng.randrange(len(data))] = rng.randrange(256)
    damaged = tmp_path / "as1.stp"
    damaged.write_bytes(bytes(data))
    result = cli("import", damaged)
    assert "as1: 16 parts" in result.stdout, result.output
    warnings = lines_of(result.stderr)
    assert warnings[0].startswith(
        "warning: as1.stp declares 18 part instances, 16 were read: missing 'l-bracket' (2 of 2)")
    assert not any("has no solid" in w for w in warnings), warnings
    report = cli("report", "-p", "as1").stdout
    assert "no_geometry" not in report and "'plate'" not in report.split("open_mesh")[0]


def write_obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_binary_stl(path: Path, triangles: np.ndarray) -> Path:
    """triangles : (m, 3, 3) float corners."""
    data = bytearray(80) + struct.pack("<I", len(triangles))
    for corners in triangles:
        data += struct.pack("<12fH", 0, 0, 0, *np.asarray(corners, float).ravel(), 0)
    path.write_bytes(bytes(data))
    return path


TETRA = [(0, 0, 0), (10, 0, 0), (0, 10, 0), (0, 0, 10)]
TETRA_FACES = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def assert_clean_failure(result, *words):
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    errors = lines_of(result.output)
    assert len(errors) == 1 and errors[0].startswith("error:"), result.output
    for word in words:
        assert word in errors[0], result.output


def test_nan_or_infinite_coordinates_are_a_one_line_error(cli, projects, tmp_path):
    nan = write_obj(tmp_path / "nan.obj", TETRA[:3] + [(0, 0, float("nan"))], TETRA_FACES)
    assert_clean_failure(cli("import", nan, ok=False), "nan.obj", "NaN or infinite", "repair")
    corners = np.array(TETRA, float)[np.array(TETRA_FACES)]
    corners[3, 2, 0] = np.inf
    inf = write_binary_stl(tmp_path / "inf.stl", corners)
    assert_clean_failure(cli("import", inf, ok=False), "inf.stl", "NaN or infinite")
    assert list(projects.iterdir()) == []


def test_a_flat_stl_is_a_one_line_error_without_numpy_warnings(cli, projects, tmp_path):
    square = np.array([[(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(1, 0, 0), (1, 1, 0), (0, 1, 0)]])
    flat = write_binary_stl(tmp_path / "flat.stl", square)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a leaked numpy warning fails the test
        result = cli("import", flat, ok=False)
    assert_clean_failure(result, "flat.stl", "flat", "closed solid")
    line = write_obj(tmp_path / "line.obj", [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    assert_clean_failure(cli("import", line, ok=False), "line.obj", "degenerate")
    assert list(projects.iterdir()) == []


def test_degenerate_triangles_are_dropped_with_a_warning(cli, tmp_path):
    # a closed tetrahedron plus a repeated-corner and a zero-area triangle
    mesh = write_obj(tmp_path / "tet.obj", TETRA + [(20, 0, 0)],
                     TETRA_FACES + [(0, 0, 1), (0, 1, 4)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = cli("import", mesh)
    assert lines_of(result.stderr) == ["warning: tet.obj: dropped 2 degenerate triangle(s) "
                                       "(no area)"]
    rows = cli("parts", "-p", "tet", "--json").stdout
    assert '"volume": 1.6666' in rows  # 10 mm tetrahedron: 1000/6 mm^3, watertight


def test_open_parts_are_imported_with_a_warning_naming_them(cli, tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    write_obj(folder / "closed.obj", TETRA, TETRA_FACES)
    write_obj(folder / "lid_off.obj", TETRA, TETRA_FACES[:3])
    write_obj(folder / "side_off.obj", TETRA, TETRA_FACES[1:])
    result = cli("import", folder)
    assert "3 parts" in result.stdout
    warnings = lines_of(result.stderr)
    assert warnings[0] == ("warning: 2 parts are not watertight (volume from their convex hull): "
                           "lid_off, side_off")
    assert all(w.startswith("warning: ") for w in warnings)  # the import report's come after
