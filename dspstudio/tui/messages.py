"""Messages the app's workers post: plain data only, never live store or engine objects."""

from __future__ import annotations

from dataclasses import dataclass, field

from textual.message import Message

from dspstudio.advice import Advice


@dataclass
class ProductImported(Message):
    """A CAD file was imported into a product store."""

    name: str
    path: str
    description: str
    warnings: tuple[str | Advice, ...] = ()  # about the file read, one line each


@dataclass
class ImportFailed(Message):
    """Importing a CAD file failed; `error` is the one-line message for the operator."""

    error: str | Advice


@dataclass
class ToolsAssigned(Message):
    """The tools of some parts (part id -> tool name), assigned by rule or by override, with
    the (task, tool override) each was assigned from."""

    path: str
    tools: dict[int, str]
    inputs: dict[int, tuple[str, str | None]]
    reasons: dict[int, str] = field(default_factory=dict)
    # what the last robot simulation found per part ("contacts 12, free 8, reachable 3,
    # motions 2", or what the robot lacked), when it is of the present labels and tools
    found: dict[int, str] = field(default_factory=dict)


@dataclass
class RunProgressed(Message):
    """A long run advanced: `done` of `total` steps."""

    kind: str
    done: int
    total: int
    text: str


@dataclass
class GenerationCompleted(Message):
    """One generation of a plan search ended (iteration and generation from 1); rates (3,)
    feasible / stable / available and objective means (4,), as lists."""

    iteration: int
    generation: int
    rates: list[float]
    means: list[float]


@dataclass
class RunFinished(Message):
    """A run ended and stored its result; `summary` is one line for the operator."""

    kind: str
    summary: str
    run_id: int | None = None


@dataclass
class RunFailed(Message):
    """A run stopped with an error (`cancelled` when the operator stopped it)."""

    kind: str
    error: str | Advice
    cancelled: bool = False


@dataclass
class MotionToolsChecked(Message):
    """Whether the stored robot motions used other tools than the parts have now."""

    path: str
    stale: bool


@dataclass
class PlanChoices(Message):
    """The initialisers and algorithms the search stage offers, for the plan form."""

    inits: list[str]
    algorithms: list[str]


@dataclass
class EditNoted(Message):
    """A queued edit of the Parts screen was saved, refused or had nothing to do: what to say."""

    text: str
    title: str = ""
    severity: str = "information"
    timeout: float = 3


@dataclass
class LabelsSaved(Message):
    """The Parts screen's worker wrote `count` queued edits; `rows` is the part table after."""

    path: str
    rows: list[dict]
    count: int
