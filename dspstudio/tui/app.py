"""The dspstudio Textual app: screens for products, parts, runs and review, keyboard only."""

from __future__ import annotations

import importlib
import threading
from collections import deque
from collections.abc import Iterable
from datetime import datetime
from functools import partial
from pathlib import Path

from textual import work
from textual.app import App, SystemCommand
from textual.binding import Binding
from textual.css.query import NoMatches
from textual.screen import Screen

from dspstudio.errors import DspError
from dspstudio.store import Store, StoreWatcher, default_projects_dir
from dspstudio.tui.screens.help import HelpScreen
from dspstudio.tui.screens.parts import PartsScreen
from dspstudio.tui.screens.products import ProductsScreen
from dspstudio.tui.settings import DEFAULTS, TuiSettings

# modules the screens need later, imported in a thread once the first screen is up
PRELOAD = (
    "dspstudio.core.cad",
    "dspstudio.core.robot.tools",
    "dspstudio.pipeline.product",
    "dspstudio.pipeline.planning",
    "dspstudio.tui.screens.runs",
    "dspstudio.tui.screens.review",
)

MODE_TITLES = {"products": "Products", "parts": "Parts", "runs": "Runs", "review": "Review"}


class DspApp(App):
    """The operator's app. `product` opens a stored product at launch."""

    CSS_PATH = Path(__file__).with_name("app.tcss")
    TITLE = "dspstudio"
    MODES = {
        "products": ProductsScreen,
        "parts": PartsScreen,
        "runs": lambda: _runs_screen(),
        "review": lambda: _review_screen(),
    }
    DEFAULT_MODE = "products"
    # screens lay themselves out for narrow terminals (80 columns) with the class -narrow
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (100, "-wide")]
    # and for short ones (24 rows): the tables that matter get the rows, the others fewer
    VERTICAL_BREAKPOINTS = [(0, "-short"), (30, "-tall")]
    BINDINGS = [
        Binding("question_mark", "help", "Help", key_display="?", tooltip="Keys of this screen"),
        Binding("1", "show('products')", "Products", tooltip="List, open and import products"),
        Binding("2", "show('parts')", "Parts", tooltip="Parts table, labels and top view"),
        Binding("3", "show('runs')", "Runs", tooltip="Run analyze, simulate and plan"),
        Binding("4", "show('review')", "Review", tooltip="The best plan, alternatives, runs"),
        Binding("at", "messages", "Messages", key_display="@",
                tooltip="Every message of this session again, newest last"),
        Binding("ctrl+q", "quit", "Quit", tooltip="Leave dspstudio", priority=True, show=False),
    ]

    def __init__(
        self,
        product: str | None = None,
        projects_dir: Path | str | None = None,
        settings: TuiSettings = DEFAULTS,
    ) -> None:
        projects_dir = Path(projects_dir) if projects_dir else default_projects_dir()
        store, self._open_error = None, None
        if product:
            try:
                store = Store.open(product, projects_dir)
            except DspError as exc:
                self._open_error = str(exc)
        # start on the parts screen when a product opened, without drawing the products first
        self.DEFAULT_MODE = "parts" if store else "products"
        super().__init__()
        self.projects_dir = projects_dir
        self.settings = settings
        # set when the app closes: every running stage stops at its next progress step, so
        # quitting never waits for a long run (its worker thread would keep the process alive)
        self.stopping = threading.Event()
        self.store: Store | None = store
        self.watcher: StoreWatcher | None = None
        self.messages: deque = deque(maxlen=settings.message_log)  # every toast, to read again
        if store is not None:
            self.sub_title = store.name

    def on_ready(self) -> None:
        self.preload()
        self._watch(self.store)
        self.set_interval(self.settings.store_watch_interval_s, self.check_store)

    def _watch(self, store: Store | None) -> None:
        if self.watcher is not None:
            self.watcher.close()
        self.watcher = StoreWatcher(store.path) if store is not None else None

    def check_store(self) -> None:
        """When another process (or a worker) committed to the open store, the screen reloads."""
        if self.watcher is None or not self.watcher.changed():
            return
        for screen in list(self.screen_stack):
            changed = getattr(screen, "store_changed", None)
            if changed is None or not screen.is_attached:
                continue
            try:
                changed()
            except NoMatches:
                pass  # a screen being taken down (the app closing) has no widgets to refresh

    @work(thread=True, group="preload")
    def preload(self) -> None:
        """Import what later screens need while the operator looks at the first one."""
        for name in PRELOAD:
            importlib.import_module(name)

    def on_mount(self) -> None:
        if self._open_error:
            self.notify(self._open_error, title="cannot open product", severity="error", timeout=10)

    # -- the open product -----------------------------------------------------------------------

    def open_product(self, name_or_path: str | Path) -> Store:
        """Open a product's store (closing the one open); DspError if it is not a store."""
        store = Store.open(name_or_path, self.projects_dir)
        if self.store is not None:
            self.store.close()
        self.store = store
        self.sub_title = store.name
        self._watch(store)
        return store

    def require_store(self) -> Store | None:
        """The open store, or None after telling the operator to open a product."""
        if self.store is None:
            self.notify(
                "no product open; open or import one on the Products screen (key 1)",
                severity="warning",
            )
        return self.store

    async def action_quit(self) -> None:
        self.stopping.set()
        await super().action_quit()

    def on_unmount(self) -> None:
        self.stopping.set()
        if self.watcher is not None:
            self.watcher.close()
        if self.store is not None:
            self.store.close()

    # -- actions ---------------------------------------------------------------------------------

    def action_show(self, mode: str) -> None:
        if self.current_mode != mode:
            self.switch_mode(mode)

    def notify(self, message, *, title: str = "", severity: str = "information",
               timeout: float | None = None, markup: bool = True) -> None:
        """A toast, kept in the message log (`@`) as well."""
        from dspstudio.tui.screens.messages import LoggedMessage

        self.messages.append(LoggedMessage(datetime.now(), severity, str(title), str(message),
                                           markup))
        super().notify(message, title=title, severity=severity, timeout=timeout, markup=markup)

    def action_messages(self) -> None:
        from dspstudio.tui.screens.messages import MessageLogScreen

        if not isinstance(self.screen, MessageLogScreen):
            self.push_screen(MessageLogScreen(list(self.messages)))

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen(self.screen))

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        """Textual's own commands, then one for every key binding of the app and the screen."""
        yield from super().get_system_commands(screen)
        seen = set()
        for node, prefix in ((screen, MODE_TITLES.get(self.current_mode, "")), (self, "")):
            for binding in node.BINDINGS:
                if not isinstance(binding, Binding) or binding.action in seen:
                    continue
                seen.add(binding.action)
                title = f"{prefix}: {binding.description}" if prefix else binding.description
                key = binding.key_display or binding.key
                yield SystemCommand(
                    title,
                    f"{binding.tooltip or binding.description} (key {key})",
                    partial(self.call_later, node.run_action, binding.action),
                )


def _runs_screen() -> Screen:
    from dspstudio.tui.screens.runs import RunsScreen

    return RunsScreen()


def _review_screen() -> Screen:
    from dspstudio.tui.screens.review import ReviewScreen

    return ReviewScreen()


def run_app(product: str | None = None, projects_dir: Path | None = None) -> int:
    """Run the app in this terminal until the operator quits; the exit status (1 on a crash)."""
    app = DspApp(product=product, projects_dir=projects_dir)
    app.run()
    return app.return_code or 0
