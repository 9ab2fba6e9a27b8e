"""Label vocabulary, names and inference, as METHOD section 1 specifies."""

from dspstudio.core.labels import infer_task, labels_from_name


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
