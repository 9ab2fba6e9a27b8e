"""Part labels: the vocabulary, labels read from part names, and inference from name words.

A name carries labels after its first `_`-separated token, which names the part itself:
`P4_motor_manual_value` is part "P4" with task `manual` and flag `value`; `bolt_1_6` carries no
label (its first token is its own name) and gets task `bolt` by inference from the word "bolt".
Matching is case-insensitive. The operator's edits (store) always win over both.
"""

from __future__ import annotations

import re

from dspstudio.core.assembly import FLAGS, TASKS, Labels

DEFAULT_TASK = "graspable"

# Words in a name that suggest a task, tried in this order (first match wins). A word matches
# when a name word equals it or ends with it ("baseplate", "locknut", "setscrew").
INFERENCE_WORDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("screw", ("screw", "screws", "grub", "setscrew", "capscrew")),
    ("bolt", ("bolt", "bolts", "stud")),
    ("nut", ("nut", "nuts", "locknut")),
    ("manual", ("belt", "cable", "wire", "hose", "harness", "spring", "clip", "gasket")),
    ("plate", ("plate", "plates", "panel", "panels", "cover", "lid", "sheet")),
    ("graspable", ("washer", "spacer", "shaft", "pin", "rod", "pulley", "housing", "motor")),
)


def name_words(name: str) -> list[str]:
    """Lower-case words of a name, split on anything not a letter or digit and on camelCase."""
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)
    return [w.lower() for w in re.split(r"[^A-Za-z0-9]+", spaced) if w]


def labels_from_name(name: str) -> Labels:
    """Labels for a part called `name`: read from its label tokens, else inferred.

    Every label kind gets a source: "name" (read from a token), "inferred" (task from words),
    or "default".
    """
    tokens = [t.lower() for t in name.split("_")]
    label_tokens = set(tokens[1:])
    labels = Labels(source={kind: "default" for kind in ("task", *FLAGS)})
    tasks = [t for t in tokens[1:] if t in TASKS]
    if tasks:
        labels.task = tasks[0]
        labels.source["task"] = "name"
    else:
        labels.task, found = infer_task(name)
        labels.source["task"] = "inferred" if found else "default"
    for flag in FLAGS:
        if flag in label_tokens:
            setattr(labels, flag, True)
            labels.source[flag] = "name"
    return labels


def infer_task(name: str) -> tuple[str, bool]:
    """(task, whether a word matched) from the words of a name; `graspable` when none does."""
    words = name_words(name)
    for task, keys in INFERENCE_WORDS:
        for word in words:
            if any(word == key or (len(word) > len(key) and word.endswith(key)) for key in keys):
                return task, True
    return DEFAULT_TASK, False
