"""The message log: every toast and stage result of the session, to read again (`@`)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from rich.markup import escape
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

STYLE = {"error": "red", "warning": "yellow", "information": ""}


@dataclass(frozen=True)
class LoggedMessage:
    """One toast as it was shown: when, how grave, its title and its text (markup or not)."""

    at: datetime
    severity: str
    title: str
    text: str
    markup: bool = True

    def line(self) -> str:
        """The message as one markup line of the log."""
        text = self.text if self.markup else escape(self.text)
        title = f"[b]{escape(self.title)}[/]: " if self.title else ""
        style = STYLE.get(self.severity, "")
        body = f"[{style}]{title}{text}[/]" if style else f"{title}{text}"
        return f"[dim]{self.at:%H:%M:%S}[/] {body}"


class MessageLogScreen(ModalScreen[None]):
    """The session's messages, oldest first, scrolled to the newest; escape or @ closes."""

    DEFAULT_CSS = """
    MessageLogScreen { align: center middle; }
    #messages-box { width: 94%; height: 90%; border: round $accent; background: $surface;
                    padding: 0 1; }
    """
    BINDINGS = [
        Binding("escape", "dismiss_log", "Close"),
        Binding("at", "dismiss_log", "Close", key_display="@", show=False),
    ]

    def __init__(self, messages: list[LoggedMessage]) -> None:
        super().__init__()
        self.messages = list(messages)

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="messages-box"):
            head = (f"[b]messages of this session[/]: {len(self.messages)}, oldest first "
                    "(up/down, page up/down scroll; escape closes)")
            yield Static(head, id="messages-head")
            yield Static("\n".join(m.line() for m in self.messages)
                         or "no messages yet", id="messages-text")

    def on_mount(self) -> None:
        box = self.query_one("#messages-box", VerticalScroll)
        box.focus()
        box.scroll_end(animate=False)

    def action_dismiss_log(self) -> None:
        self.dismiss(None)
