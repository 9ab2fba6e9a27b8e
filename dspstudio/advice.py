"""Advice as data: what a message tells the user to run, as structured actions.

An error or a hint that advises a command says it with `say(...)`: text and `Action`s (a
command of the CLI with its product, arguments and options) or `Option`s (a setting of the
command that failed) in order. The CLI renders an action as the command line to type
(`str(advice)`); the TUI renders it as the keys that do the same there (`advice.render(...)`
with its own words, tui/words.py). Nothing parses a rendered message back.

    raise DspError(say(f"{name} has no plan yet; ", Action("plan", name, verb="run",
                                                              then="first")))
    # CLI: demo has no plan yet; run `dspstudio plan -p demo` first
    # TUI: demo has no plan yet; press p on the Runs screen (3)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Action:
    """A command to run next: `dspstudio COMMAND [-p PRODUCT] [ARGS...] [OPTIONS...]`, said as
    `verb` + the command line + `then` in the CLI ("run `dspstudio plan -p x` first")."""

    command: str
    product: str | None = None
    args: tuple[str, ...] = ()  # positional arguments: parts, FILE, BOLT NUT ...
    options: tuple[str, ...] = ()  # e.g. ("--ignore",), ("--apply", "1")
    verb: str = ""  # the words before the command line in the CLI: "run", "see", "with"
    then: str = ""  # the words after it: "first", "again"

    def command_line(self) -> str:
        """The words as the user types them (arguments as the message gives them: quoted
        where a name needs it)."""
        words = ["dspstudio", self.command]
        if self.product is not None:
            words += ["-p", self.product]
        return " ".join([*words, *self.args, *self.options])

    def cli(self) -> str:
        return " ".join(w for w in (self.verb, f"`{self.command_line()}`", self.then) if w)

    def to_json(self) -> dict:
        return {"action": self.command, "product": self.product, "args": list(self.args),
                "options": list(self.options), "verb": self.verb, "then": self.then}


@dataclass(frozen=True)
class Option:
    """A setting of the command that failed, said as `cli` in the CLI ("pass --force") and
    as `field`, the form's words for it, in the TUI ("tick replace")."""

    cli_words: str
    field: str

    def cli(self) -> str:
        return self.cli_words

    def to_json(self) -> dict:
        return {"option": self.cli_words, "field": self.field}


Part = str | Action | Option


class Advice(str):
    """A message: text and the actions it advises, in order. It is the CLI's text (a str, so
    it prints, compares, joins and serialises as the message always did) and keeps its parts
    for the TUI to say each action its own way (`render`)."""

    parts: tuple[Part, ...]

    def __new__(cls, parts) -> Advice:
        flat: list[Part] = []
        for p in parts:
            flat.extend(p.parts if isinstance(p, Advice) else (p,))
        self = super().__new__(cls, "".join(p.cli() if isinstance(p, Action | Option) else p
                                            for p in flat))
        self.parts = tuple(flat)
        return self

    def __getnewargs__(self):  # pickled (a worker process's error) with its parts
        return (self.parts,)

    def render(self, action: Callable[[Action], str] | None = None,
               option: Callable[[Option], str] | None = None) -> str:
        """The message with each action and option said by `action` and `option` (the CLI's
        words when they are None)."""
        out = []
        for p in self.parts:
            if isinstance(p, Action):
                out.append(action(p) if action is not None else p.cli())
            elif isinstance(p, Option):
                out.append(option(p) if option is not None else p.cli())
            else:
                out.append(p)
        return "".join(out)

    @property
    def actions(self) -> list[Action]:
        return [p for p in self.parts if isinstance(p, Action)]

    def __add__(self, other: str) -> Advice:
        return Advice((*self.parts, other))

    def __radd__(self, other: str) -> Advice:
        return Advice((other, *self.parts))

    def to_json(self) -> dict:
        """For a stored message (a plan run's explanation): {"say": [text | action, ...]}."""
        return {"say": [p if isinstance(p, str) else p.to_json() for p in self.parts]}

    @classmethod
    def from_json(cls, data) -> str | Advice:
        """A stored message: plain text (as runs stored before advice was data) or Advice."""
        if not isinstance(data, dict) or "say" not in data:
            return data
        parts: list[Part] = []
        for p in data["say"]:
            if isinstance(p, str):
                parts.append(p)
            elif "action" in p:
                parts.append(Action(p["action"], p.get("product"), tuple(p.get("args", ())),
                                    tuple(p.get("options", ())), p.get("verb", ""),
                                    p.get("then", "")))
            else:
                parts.append(Option(p["option"], p["field"]))
        return cls(parts)


def joined(separator: str, lines) -> str | Advice:
    """Lines (text or Advice) joined by `separator`: Advice when any is."""
    lines = list(lines)
    if not any(isinstance(x, Advice) for x in lines):
        return separator.join(lines)
    parts: list[Part] = []
    for i, x in enumerate(lines):
        if i:
            parts.append(separator)
        parts.extend(x.parts if isinstance(x, Advice) else (x,))
    return Advice(parts)


def say(*parts: Part) -> Advice:
    """A message from text, actions and options in the order they are said."""
    return Advice(p for p in parts if not (isinstance(p, str) and not p))


def stored(line: str | Advice) -> str | dict:
    """A message as a run's summary stores it (JSON)."""
    return line.to_json() if isinstance(line, Advice) else line

