"""Small dialogs: a yes/no question, a name to type (for rename and copy), a pick-list."""

from __future__ import annotations

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, OptionList, Static

from dspstudio.store import NAME_HELP, NAME_RULE


class ConfirmScreen(ModalScreen[bool]):
    """A question answered with y (yes) or n / escape (no)."""

    BINDINGS = [
        Binding("y", "answer(True)", "Yes"),
        Binding("n", "answer(False)", "No"),
        Binding("escape", "answer(False)", "No", show=False),
    ]

    def __init__(self, question: str) -> None:
        super().__init__()
        self.question = question

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Static(self.question, id="confirm-text")
            yield Static("y: yes   n or escape: no", id="confirm-keys")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class NameScreen(ModalScreen[str | None]):
    """A product name to type: enter confirms, escape cancels."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, question: str, value: str) -> None:
        super().__init__()
        self.question, self.value = question, value

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Static(self.question, id="confirm-text")
            yield Input(value=self.value, id="confirm-name")
            yield Static(f"enter: confirm   escape: cancel   ({NAME_HELP})", id="confirm-keys")

    @on(Input.Submitted, "#confirm-name")
    def _submitted(self, event: Input.Submitted) -> None:
        name = event.value.strip()
        if not NAME_RULE.fullmatch(name):
            self.query_one("#confirm-keys", Static).update(f"[red]a name is {NAME_HELP}[/]")
            return
        self.dismiss(name)

    def action_cancel(self) -> None:
        self.dismiss(None)


class TextScreen(ModalScreen[str | None]):
    """A line of text to type (a sequence of parts): enter confirms, escape cancels."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, question: str, value: str = "", hint: str = "") -> None:
        super().__init__()
        self.question, self.value, self.hint = question, value, hint

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Static(self.question, id="confirm-text")
            yield Input(value=self.value, id="confirm-line")
            yield Static(f"enter: confirm   escape: cancel   {self.hint}".rstrip(),
                         id="confirm-keys")

    @on(Input.Submitted, "#confirm-line")
    def _submitted(self, event: Input.Submitted) -> None:
        if event.value.strip():
            self.dismiss(event.value.strip())

    def action_cancel(self) -> None:
        self.dismiss(None)


class PickScreen(ModalScreen[int | None]):
    """One of a few choices, picked from a list: up/down (or the choice's number) and enter,
    escape cancels. Dismissed with the index of the choice, or None."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, question: str, choices: list[str], current: int = 0) -> None:
        super().__init__()
        self.question, self.choices, self.current = question, choices, current

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Static(self.question, id="confirm-text")
            yield OptionList(*(f"{n}  {c}" for n, c in enumerate(self.choices, start=1)),
                             id="pick-list")
            yield Static("up/down or the number, enter: choose   escape: cancel",
                         id="confirm-keys")

    def on_mount(self) -> None:
        options = self.query_one("#pick-list", OptionList)
        options.highlighted = self.current
        options.focus()

    def on_key(self, event) -> None:
        if event.character and event.character.isdigit():  # a number picks at once
            k = int(event.character) - 1
            if 0 <= k < len(self.choices):
                event.stop()
                self.dismiss(k)

    @on(OptionList.OptionSelected, "#pick-list")
    def _picked(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option_index)

    def action_cancel(self) -> None:
        self.dismiss(None)
