"""What the TUI says instead of the CLI's words: keys to press, not commands to type."""

from __future__ import annotations

import re

from dspstudio.core.plan_settings import ALGORITHMS as SEARCH_ALGORITHMS
from dspstudio.core.plan_settings import INITIALISERS

# a CLI command in a message, and the keys that do the same in the TUI
_COMMANDS = {
    "analyze": "press a on the Runs screen (3)",
    "simulate": "press s on the Runs screen (3)",
    "plan": "press p on the Runs screen (3)",
    "import": "import it on the Products screen (1)",
    "label": "change it on the Parts screen (2)",
    "tools": "press o on the Parts screen (2)",
    "parts": "see the Parts screen (2)",
    "runs": "see the runs on the Review screen (4)",
    "products": "see the Products screen (1)",
    "show": "see the Review screen (4)",
    "report": "press d on the Parts screen (2)",
    "suggest": "press u on the Review screen (4)",
    "joints": "press j on the Parts screen (2)",
    "override": "press x on the Parts screen (2), then o",
    "undo": "press u on the Parts screen (2)",
    "redo": "press y on the Parts screen (2)",
    "copy": "press c on the Products screen (1)",
    "rename": "press e on the Products screen (1)",
    "delete": "press d on the Products screen (1)",
    "diff": "press v on the Products screen (1)",
}
_CLI = re.compile(r"(?:run |with |use |see )?`dspstudio (\w+)[^`]*`(?: again| first)?")

INITS = {name: f"{name}: {what}" for name, what in INITIALISERS.items()}  # the form's choices
ALGORITHMS = {name: f"{name}: {what}" for name, what in SEARCH_ALGORITHMS.items()}


def tui_words(text: str) -> str:
    """A pipeline message with each `dspstudio CMD ...` replaced by the keys that do it here,
    and the CLI's options by the form's fields."""

    def key(m: re.Match) -> str:
        return _COMMANDS.get(m.group(1), f"use `dspstudio {m.group(1)}`")

    text = _CLI.sub(key, text)
    text = re.sub(r"\b(?:pass |with |use )?--force\b", "tick replace", text)
    text = re.sub(r"--(generations|iterations|population|seed)\b", r"the \1 field", text)
    return text
