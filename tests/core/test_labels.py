"""Label vocabulary, names and inference, as METHOD section 1 specifies."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from shapely.geometry import Point, Polygon

from dspstudio.core.assembly import Part
from dspstudio.core.labels import (
    infer_task,
    label_parts_of,
    label_reason,
    labels_from_name,
    pattern_table,
)
from dspstudio.errors import DspError


def test_labels_read_from_name_tokens():
    labels = labels_from_name("P4_motor_manual_value")
    assert labels.task == "manual" and labels.value
    assert not labels.base and not labels.ignore and not labels.flexible
    assert labels.source["task"] == "name" and labels.source["value"] == "name"
    assert labels.source["base"] == "default"


def test_label_tokens_are_case_insensitive():
    labels = labels_from_name("P7_Belt_MANUAL_Flexible")
    assert labels.task == "manual" and labels.flexible
    assert labels.source["flexible"] == "name"


def test_first_token_is_the_parts_own_name_not_a_label():
    # AS1 names carry no labels: "bolt_1_6" is a bolt by inference, not by label.
    labels = labels_from_name("bolt_1_6")
    assert labels.task == "bolt" and labels.source["task"] == "inferred"


def test_flag_with_inferred_task():
    labels = labels_from_name("P01_baseplate_base")
    assert labels.base and labels.source["base"] == "name"
    assert labels.task == "plate" and labels.source["task"] == "inferred"


def test_inference_words():
    assert infer_task("M4 hex screw") == ("screw", True)
    assert infer_task("locknut") == ("nut", True)
    assert infer_task("SidePanel") == ("plate", True)
    assert infer_task("nut_3_8") == ("nut", True)
    assert infer_task("drive belt") == ("manual", True)
    assert infer_task("distance piece") == ("graspable", False)


def test_default_task_is_graspable():
    labels = labels_from_name("Part1_1")
    assert labels.task == "graspable" and labels.source["task"] == "default"


# -- hardware patterns (issue 10) ------------------------------------------------------------------

HARDWARE_NAMES = {
    "M3x20": "screw",
    "M3x8 SHCS": "screw",
    "M2x6mm_BHCS": "screw",
    '#10-32 x 1/2" L BHCS': "screw",
    "1/4-20 x 3/4 FHCS": "screw",
    "BS EN ISO 7045 - M2 x 4 - Z": "screw",
    "DIN EN ISO 7049 - ST2.2 x 6.5 - F - Z": "screw",
    "94500A222_316 Stainless Steel Button Head Hex Drive Screws (1)": "screw",
    "90380A328_Phillips Rounded Head Thread-Forming Screws (1)": "screw",
    "Thumb Screw": "screw",
    "M2x10 STS": "screw",
    "Self-tapping Screw": "screw",
    "ISO 4762 M4x12": "screw",
    "DIN 912 M5x16": "screw",
    "DIN 933 M8x30": "bolt",
    "ISO 4032 M3": "nut",
    "DIN 985 M4": "nut",
    "M3 Hex Nut": "nut",
    "M5 Nyloc": "nut",
    "M5 T-Nut": "nut",
    "ISO 7089 M3": "graspable",
    "608ZZ": "graspable",
    "LM8UU": "graspable",
    "GT2 20T pulley": "graspable",
}

HARDWARE_FLAGS = {
    "M3 Threaded Insert": "permanent",
    "M3 heat-set insert": "permanent",
    "4 mm blind rivet": "permanent",
    "PEM FH-M3-10": "permanent",
    "3x6mm Magnet (5)": "permanent",
    "GT2 belt 6 mm": "flexible",
    "Tension Spring": "flexible",
    "DIN 471 8 mm circlip": "flexible",
    "O-ring 10x1": "flexible",
    "Wire (red)": "flexible",
    "NEMA17 stepper motor": "value",
}


def test_hardware_designations_give_tasks():
    wrong = {n: labels_from_name(n).task for n, t in HARDWARE_NAMES.items()
             if labels_from_name(n).task != t}
    assert not wrong


def test_hardware_kinds_give_flags_with_their_reason():
    for name, flag in HARDWARE_FLAGS.items():
        labels = labels_from_name(name)
        assert getattr(labels, flag), name
        assert labels.source[flag] == "inferred"
        assert "hardware.toml" in labels.source["reasons"][flag]
    belt = labels_from_name("GT2 belt 6 mm")
    assert belt.task == "manual" and belt.flexible


def test_names_that_hold_hardware_are_not_hardware():
    assert labels_from_name("Belt Clip").task == "graspable"
    assert not labels_from_name("Belt Clip").flexible
    assert labels_from_name("adxl_screw_spacer:1").task == "graspable"  # not the token "screw"
    assert labels_from_name("Top_1515_NoNut").task == "graspable"
    assert labels_from_name("P25_screw_M3").source["task"] == "name"


def test_user_patterns_come_first(tmp_path, monkeypatch):
    mine = tmp_path / "mine.toml"
    mine.write_text('[[pattern]]\nname = "our clamp"\nregex = \'\\bclamp\\b\'\ntask = "bolt"\n'
                    'flags = ["value"]\n')
    table = pattern_table([mine])
    labels = labels_from_name("big clamp", table)
    assert labels.task == "bolt" and labels.value
    assert labels.source["reasons"]["task"] == "pattern our clamp (mine.toml)"
    monkeypatch.setenv("DSP_LABEL_PATTERNS", str(mine))
    assert labels_from_name("big clamp").task == "bolt"


def test_a_bad_pattern_file_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[pattern]]\nname = "x"\nregex = "unclosed\n')
    with pytest.raises(DspError, match=r"bad\.toml.*line 3"):
        pattern_table([bad])
    bad.write_text('# mine\n\n[[pattern]]\nregex = \'(\'\ntask = "screw"\n')
    with pytest.raises(DspError, match=r"bad\.toml, line 3: bad regex"):
        pattern_table([bad])
    bad.write_text('[[pattern]]\nregex = \'x\'\ntask = "hammer"\n')
    with pytest.raises(DspError, match="unknown task 'hammer'"):
        pattern_table([bad])


# -- shape cues ------------------------------------------------------------------------------------


def _part(name, mesh):
    return Part(name, f"/{name}", np.asarray(mesh.vertices), np.asarray(mesh.faces))


def test_shape_cues_for_silent_names():
    # An M5x20 cap screw, an M5 hex nut, a washer and a 3 mm plate of 100 x 60, in metres.
    shank = trimesh.creation.cylinder(radius=0.0025, height=0.02, sections=32)
    head = trimesh.creation.cylinder(radius=0.0042, height=0.005, sections=32)
    head.apply_translation([0, 0, 0.0125])
    hex_outline = trimesh.creation.cylinder(radius=0.0046, height=0.004, sections=6)
    hexagon = Polygon([(0.0046 * np.cos(a), 0.0046 * np.sin(a)) for a in np.arange(6) * np.pi / 3])
    nut = trimesh.creation.extrude_polygon(hexagon.difference(Point(0, 0).buffer(0.0025, 32)),
                                           0.004)
    washer = trimesh.creation.extrude_polygon(
        Point(0, 0).buffer(0.005, 32).difference(Point(0, 0).buffer(0.0027, 32)), 0.001)
    plate = trimesh.creation.box(extents=[0.1, 0.06, 0.003])
    parts = [
        _part("Part1", trimesh.util.concatenate([shank, head])),
        _part("Body2", nut),
        _part("NAUO3", washer),
        _part("=>[0:1:1:4]", plate),
        _part("Document", hex_outline),  # a hexagonal prism without a bore says nothing
        # an eccentric spacer: a nut's hex, but its bore 0.8 mm off the centre
        _part("Document_61", trimesh.creation.extrude_polygon(
            hexagon.difference(Point(0.0008, 0).buffer(0.0025, 32)), 0.004)),
    ]
    for p in parts:
        p.vertices = p.vertices + [0.3, 0, 0]
    label_parts_of(parts)
    tasks = {p.name: p.labels.task for p in parts}
    assert tasks == {"Part1": "screw", "Body2": "nut", "NAUO3": "graspable",
                     "=>[0:1:1:4]": "plate", "Document": "graspable",
                     "Document_61": "graspable"}
    assert parts[0].labels.source["task"] == "inferred"
    assert parts[0].labels.source["reasons"]["task"].startswith("shape: small elongated")
    assert parts[4].labels.source["task"] == "default"
    assert label_reason(parts[1].labels, "task").startswith("inferred: shape: small hexagonal")


def test_operator_labels_are_not_inferred_again():
    plate = trimesh.creation.box(extents=[0.1, 0.06, 0.003])
    part = _part("Part9", plate)
    part.labels.source = {"task": "operator"}
    label_parts_of([part])
    assert part.labels.task == "graspable" and part.labels.source == {"task": "operator"}


REALISTIC = Path(__file__).resolve().parents[1] / "data" / "labels" / "realistic_names.txt"


def realistic_names() -> list[tuple[str, list[str]]]:
    rows = [line.split("|") for line in REALISTIC.read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.startswith("#")]  # fmt: skip
    return [(name.strip(), want.split()) for name, want in rows]


def test_labels_of_realistic_names_written_for_the_test_agree():
    """245 part names in the styles CAD users write them (sizes, designations, suffixes, compound
    nouns, German, French, Italian and Spanish), none from the corpus: at least 97 % agree."""
    rows = realistic_names()
    assert len(rows) >= 200
    wrong = {}
    for name, want in rows:
        labels = labels_from_name(name)
        got = [labels.task] + [f for f in ("value", "flexible", "permanent") if getattr(labels, f)]
        if got != want:
            wrong[name] = (want, got)
    for name, (want, got) in wrong.items():
        print(f"{name!r}: expected {want}, inferred {got}")
    assert 1 - len(wrong) / len(rows) >= 0.97, wrong


def test_the_head_noun_says_what_a_part_is_and_its_modifiers_only_qualify_it():
    assert labels_from_name("Motor Mount Plate").task == "plate"  # not the motor's value
    assert not labels_from_name("Motor Mount Plate").value
    for name in ("Tube Anchor", "Chain Guide Plate", "Belt Tensioner Arm", "Cable Entry Cover",
                 "Spring Retainer Cap", "Hose Clamp Bracket"):
        assert not labels_from_name(name).flexible, name  # a rigid head is never flexible
    # where the head says nothing, the modifiers do: a cable tie is a cable's
    assert labels_from_name("Cable Tie").flexible
    # sizes, revisions, instance and side suffixes are not the head
    for name in ("Lock Nut M3 (2)", "Hex Nut M4 left", "nut v2", "Nut_Rev_B"):
        assert labels_from_name(name).task == "nut", name
    # French, Italian and Spanish put the head first
    assert labels_from_name("Piastra base").task == "plate"
    assert labels_from_name("Support moteur").task == "graspable"
