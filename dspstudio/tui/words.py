"""What the TUI says instead of the CLI's words: keys to press, not commands to type."""

from __future__ import annotations

from dspstudio.advice import Action, Advice
from dspstudio.core.plan_settings import ALGORITHMS as SEARCH_ALGORITHMS
from dspstudio.core.plan_settings import INITIALISERS
from dspstudio.errors import DspError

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
INITS = {name: f"{name}: {what}" for name, what in INITIALISERS.items()}  # the form's choices
ALGORITHMS = {name: f"{name}: {what}" for name, what in SEARCH_ALGORITHMS.items()}


def action_keys(action: Action) -> str:
    """An advised command as the keys that do it here (a command the TUI has no key for: the
    CLI's words)."""
    return _COMMANDS.get(action.command, action.cli())


def said(error: DspError) -> str | Advice:
    """What an error says, kept as data (its Advice) for a message to the app's thread."""
    return error.advice if error.advice is not None else str(error)


def tui_words(message: str | Advice | DspError) -> str:
    """A pipeline message as the TUI says it: each advised command as the keys that do it
    here, each option as the form's field (dspstudio/advice.py); plain text as it is."""
    advice = message.advice if isinstance(message, DspError) else message
    if isinstance(advice, Advice):
        return advice.render(action_keys, lambda option: option.field)
    return str(message)
