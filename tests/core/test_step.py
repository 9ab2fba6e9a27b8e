"""STEP text: the part instances a file declares match what the reader returns for sound files."""

from collections import Counter

import pytest

from dspstudio.core import step
from dspstudio.core.cad import read_cad
from tests.conftest import AS1, TOOLPOST


@pytest.mark.parametrize("path", [AS1, TOOLPOST], ids=lambda p: p.name)
def test_declared_instances_match_the_parts_read(path):
    declared = step.declared(path.read_bytes())
    assembly, warnings = read_cad(path)
    assert declared.total == len(assembly.parts)
    assert step.damage(declared) is None and warnings == []
    assert step.missing_instances(declared, [p.name.split(".")[0] for p in assembly.parts]) == {}


def test_as1_declares_its_hardware_by_product():
    declared = step.declared(AS1.read_bytes())
    assert declared.instances == Counter({"nut": 8, "bolt": 6, "l-bracket": 2, "plate": 1,
                                          "rod": 1})
    assert declared.solids == 5


def test_damage_names_the_missing_entity_the_repeated_id_and_the_broken_statement():
    text = AS1.read_bytes()
    gone = text.replace(b"#751 = NEXT_ASSEMBLY", b"#99999 = NEXT_ASSEMBLY")
    assert "#751 is referenced (by #750 PRODUCT_DEFINITION_SHAPE) but never defined" in (
        step.damage(step.declared(gone)))
    line = b"#12 = CARTESIAN_POINT('',(0.E+000,0.E+000,0.E+000));"
    assert "#12 is defined twice" in step.damage(step.declared(text.replace(line, line + line)))
    odd_quote = text.replace(line, b"#12 = CARTESIAN_POINT(',(0.E+000,0.E+000,0.E+000));")
    assert step.damage(step.declared(odd_quote))  # read in linear time, reported as damage


def test_a_lost_quote_loses_its_own_statement_not_the_parts_after_it():
    # a flipped byte that eats a closing quote: the string must end at the next statement, or
    # every entity up to the next quote (the l-bracket's solid, the plate's) is lost with it
    text = AS1.read_bytes()
    line = b"#12 = CARTESIAN_POINT('',(0.E+000,0.E+000,0.E+000));"
    assert line in text
    declared = step.declared(text.replace(line, line.replace(b"(''", b"('x")))
    assert declared.instances == step.declared(text).instances  # every part still declared
    assert "#12 is referenced" in step.damage(declared)  # the one statement lost, named
    # a string may hold ';' where no statement follows it
    kept = step.declared(text.replace(b"PRODUCT('plate','plate'", b"PRODUCT('p','plate; 2 mm'"))
    assert kept.instances["plate; 2 mm"] == 1 and not step.damage(kept)


def test_missing_instances_match_the_readers_suffixed_names():
    declared = step.declared(AS1.read_bytes())
    names = ["nut", "nut_1", "nut_2", "bolt", "bolt_1", "bolt_2", "bolt_3", "bolt_4", "bolt_5",
             "l-bracket", "plate", "rod"]
    assert step.missing_instances(declared, names) == {"nut": (3, 8), "l-bracket": (1, 2)}
