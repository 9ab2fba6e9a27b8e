"""Widgets every screen uses: a row table whose Home/End jump rows, and a key bar that fits."""

from __future__ import annotations

from rich.text import Text
from textual.binding import Binding
from textual.widgets import DataTable, Static

KEY_NAMES = {
    "space": "␣",
    "slash": "/",
    "question_mark": "?",
    "escape": "esc",
    "enter": "⏎",
    "tab": "tab",
}
SCREENS = (("1", "Products"), ("2", "Parts"), ("3", "Runs"), ("4", "Review"))


class RowTable(DataTable):
    """A DataTable of rows: Home and End go to the first and the last row (not sideways)."""

    BINDINGS = [
        Binding("home", "first_row", "First row", show=False),
        Binding("end", "last_row", "Last row", show=False),
    ]

    def action_first_row(self) -> None:
        if self.row_count:
            self.move_cursor(row=0)

    def action_last_row(self) -> None:
        if self.row_count:
            self.move_cursor(row=self.row_count - 1)


def key_items(bindings: list) -> list[tuple[str, str]]:
    """(key as shown, description) of the bindings shown in the key bar."""
    out = []
    for b in bindings:
        if isinstance(b, Binding) and b.show and b.description:
            key = b.key_display or KEY_NAMES.get(b.key, b.key)
            out.append((key, b.description))
    return out


def fit_keys(items: list[tuple[str, str]], width: int) -> Text:
    """One line of keys that fits `width`: the screen's keys, then help and the screens.

    The screens' keys shrink to "1-4 screens" when all four do not fit, then the screen's own
    keys are left out from the last (each is listed under `?`).
    """

    def line(parts: list[tuple[str, str]]) -> Text:
        text = Text(no_wrap=True, overflow="crop")
        for k, (key, desc) in enumerate(parts):
            if k:
                text.append("  ")
            text.append(key, style="bold")
            text.append(f" {desc}")
        return text

    tail_full = [("?", "Help"), *SCREENS]
    tail_short = [("?", "Help"), ("1-4", "screens")]
    own = list(items)
    for tail in (tail_full, tail_short):
        if line(own + tail).cell_len <= width:
            return line(own + tail)
    while own and line(own + tail_short).cell_len > width:
        own.pop()
    return line(own + tail_short)


class KeyBar(Static):
    """The bottom line of a screen: its keys, shortened to the terminal's width, never cut."""

    DEFAULT_CSS = """
    KeyBar { dock: bottom; height: 1; background: $panel; color: $foreground; padding: 0 1; }
    """

    def on_mount(self) -> None:
        self.show_keys()

    def on_resize(self) -> None:
        self.show_keys()

    def show_keys(self) -> None:
        width = max(self.size.width or self.app.size.width, 20) - 2
        self.update(fit_keys(key_items(self.screen.BINDINGS), width))
