"""The picture of the highlighted step, as the guide draws it, inside the terminal."""

from __future__ import annotations

import os

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Static

from dspstudio.core.plan import Plan
from dspstudio.errors import DspError
from dspstudio.store import Store

ASCII_ENV = "DSP_ASCII_PICTURES"  # set to 1 for the ASCII view in a colour terminal too


class StepPictureScreen(ModalScreen[None]):
    """One step of a plan drawn as the guide draws it; up/down (or k/j) go through the steps."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close"),
        Binding("down", "step(1)", "Next step"),
        Binding("up", "step(-1)", "Previous step"),
        Binding("a", "toggle_ascii", "ASCII", tooltip="Switch between colour blocks and ASCII"),
    ]

    def __init__(self, path: str, plan: Plan, step: int) -> None:
        super().__init__()
        self.path, self.plan, self.step = path, plan, step
        self.scene = self.assembly = None
        self.ascii = bool(os.environ.get(ASCII_ENV))
        self.shown: tuple[int, bool] | None = None  # (step, ascii) of the picture on screen

    def compose(self) -> ComposeResult:
        with Vertical(id="picture-box"):
            yield Static("", id="picture-head")
            yield Static("drawing ...", id="picture")
            yield Static("up/down: previous/next step   a: ASCII or colour   escape: close",
                         id="picture-keys")

    def on_mount(self) -> None:
        if self.app.console.color_system in (None, "standard"):
            self.ascii = True  # no true colour here: the ASCII view
        self.call_after_refresh(self.draw)  # once laid out: the picture fills its box

    def action_step(self, delta: int) -> None:
        self.step = min(max(self.step + delta, 0), len(self.plan.steps) - 1)
        self.draw()

    def action_toggle_ascii(self) -> None:
        self.ascii = not self.ascii
        self.draw()

    def draw(self) -> None:
        box = self.query_one("#picture", Static)
        width = max(box.size.width or self.app.size.width - 8, 20)
        height = max(box.size.height or self.app.size.height - 10, 6)
        st = self.plan.steps[self.step]
        self.query_one("#picture-head", Static).update(
            f"[b]step {self.step + 1} of {len(self.plan.steps)}[/]: {escape(st.name)} "
            f"({st.agent}, {st.tool}, {st.direction or '-'})"
        )
        self.render_step(self.step, width, height, self.ascii)

    @work(thread=True, exclusive=True, group="picture")
    def render_step(self, k: int, width: int, height: int, ascii_view: bool) -> None:
        """Render in a thread (meshes, z-buffer): the picture comes back as text."""
        from dspstudio.core.export.guide import GuideSettings, guide_steps
        from dspstudio.core.export.render import RenderSettings, build_scene, render_view
        from dspstudio.tui.widgets.review.picture import ascii_art, half_blocks

        settings = RenderSettings(width=width, height=2 * height, supersample=2, inset=0.0)
        try:
            if self.scene is None:
                with Store.open(self.path) as store:
                    self.assembly = store.load_assembly()
                self.scene = build_scene(self.assembly.parts, settings)
            steps = guide_steps(self.assembly, self.plan, GuideSettings(render=settings))
        except DspError as exc:
            self.app.call_from_thread(self.query_one("#picture", Static).update,
                                      f"[red]{escape(str(exc))}[/]")  # fmt: skip
            return
        s = steps[k]
        image, view = render_view(self.scene, s.remaining + s.context, s.part, s.direction,
                                  settings)  # fmt: skip
        picture = (ascii_art(image, settings.highlight, settings.arrow) if ascii_view
                   else half_blocks(image))  # fmt: skip
        below = "  (seen from below)" if view.from_below else ""
        self.app.call_from_thread(self._shown, k, ascii_view, picture, below)

    def _shown(self, k: int, ascii_view: bool, picture, below: str) -> None:
        if k != self.step or ascii_view != self.ascii:
            return  # the operator moved on meanwhile
        self.shown = (k, ascii_view)
        self.query_one("#picture", Static).update(picture)
        if below:
            head = self.query_one("#picture-head", Static)
            head.update(f"{head.render()}{below}")
