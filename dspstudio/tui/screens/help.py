"""The help screen: what the current screen is for and every key it and the app answer to."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen, Screen
from textual.widgets import Markdown


def help_markdown(screen: Screen, app_bindings: list) -> str:
    """Markdown: the screen's HELP text, then a table of its keys and the app's keys."""
    lines = [f"# {getattr(screen, 'TITLE', None) or type(screen).__name__}", ""]
    lines += [getattr(screen, "HELP", "") or "", ""]
    for title, bindings in (("This screen", screen.BINDINGS), ("Everywhere", app_bindings)):
        rows = [b for b in bindings if isinstance(b, Binding)]
        if not rows:
            continue
        lines += [f"## {title}", "", "| key | action |", "|---|---|"]
        for b in rows:
            key = b.key_display or b.key.replace("question_mark", "?")
            lines.append(f"| `{key}` | {b.tooltip or b.description} |")
        lines.append("")
    lines += [
        "Every action is also in the command palette (`ctrl+p`).",
        "",
        "Press `escape` or `?` to close this help.",
    ]
    return "\n".join(lines)


class HelpScreen(ModalScreen[None]):
    """Help for the screen below it."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close", show=False),
        Binding("question_mark", "dismiss", "Close", show=False),
    ]

    def __init__(self, below: Screen) -> None:
        super().__init__()
        self.below = below

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help-box"):
            yield Markdown(help_markdown(self.below, list(self.app.BINDINGS)), id="help-text")

    def action_dismiss(self) -> None:
        self.dismiss(None)
