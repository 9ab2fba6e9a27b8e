"""Inferred labels against expected labels written by hand for every real assembly (issue 10).

`tests/data/labels/<stem>.json` gives, for each part name of the imported file, its task and the
flags a mechanic gives it ("screw", "graspable permanent", "manual flexible"), read from the
part's name, size, section and position. Base and ignore are left out: the root is the largest
part unless the operator says otherwise, and leaving duplicates or variants out is the import
report's job. Inference must agree on at least 95 % of the parts of each assembly.
"""

import json
from pathlib import Path

import pytest

from dspstudio.core.cad import load_cad
from dspstudio.core.labels import label_parts_of
from tests.conftest import ASSEMBLIES

EXPECTED = Path(__file__).resolve().parents[1] / "data" / "labels"
FILES = sorted(EXPECTED.glob("*.json"))
AGREEMENT = 0.95


def inferred(labels, compared: list[str]) -> str:
    return " ".join([labels.task, *(f for f in compared[1:] if getattr(labels, f))])


@pytest.mark.parametrize("expected_file", FILES, ids=[f.stem for f in FILES])
def test_inferred_labels_agree_with_the_expected_file(expected_file):
    expected = json.loads(expected_file.read_text(encoding="utf-8"))
    assembly = load_cad(ASSEMBLIES / expected["file"])
    label_parts_of(assembly.parts)
    got = {p.name: inferred(p.labels, expected["compared"]) for p in assembly.parts}
    assert sorted(got) == sorted(expected["parts"]), "the expected file names other parts"
    wrong = {n: (want, got[n]) for n, want in expected["parts"].items() if got[n] != want}
    for name, (want, have) in sorted(wrong.items()):
        print(f"{expected_file.stem}: {name!r} expected {want!r}, inferred {have!r}")
    agreement = 1 - len(wrong) / len(got)
    print(f"{expected_file.stem}: {agreement:.1%} of {len(got)} parts agree")
    assert agreement >= AGREEMENT, wrong


def test_every_shared_assembly_has_an_expected_file():
    files = sorted(ASSEMBLIES.glob("*.st*p")) + sorted((ASSEMBLIES / "corpus").glob("*.st*p"))
    assert {f.stem for f in files} == {f.stem for f in FILES}
