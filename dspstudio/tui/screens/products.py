"""The products screen: the stored products, opening one, importing a CAD file."""

from __future__ import annotations

import os
from pathlib import Path

from rich.markup import escape
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Checkbox, DataTable, Header, Input, Label, Static

from dspstudio.errors import DspError
from dspstudio.store import Store, list_products
from dspstudio.tui.messages import ImportFailed, ProductImported
from dspstudio.tui.screens.browse import BrowseScreen
from dspstudio.tui.widgets.common import KeyBar
from dspstudio.tui.widgets.products.path_input import (
    CadPathValidator,
    PathSuggester,
    check_cad_path,
)
from dspstudio.tui.words import said, tui_words

SOURCE_WIDTH = 36  # the source column at most: at 80 columns the table fits beside the others


def short_source(source: str, width: int) -> str:
    """A product's source (a file path) in at most `width` characters: its file name and as
    many of its last folders as fit, after "…/" (the full path is in `dspstudio products`)."""
    if len(source) <= width:
        return source
    parts = source.replace("\\", "/").split("/")
    out = parts[-1]
    for folder in reversed(parts[:-1]):
        if len(folder) + 1 + len(out) + 2 > width:
            break
        out = f"{folder}/{out}"
    out = f"…/{out}"
    return out if len(out) <= width else "…" + parts[-1][-(width - 1):]


class ProductsScreen(Screen):
    """Stored products and the import of a new one."""

    TITLE = "Products"
    AUTO_FOCUS = "#products"
    HELP = (
        "The products stored in the projects folder. Highlight one and press `enter` to open "
        "it. To import a CAD file (STEP, GLB/GLTF, OBJ/STL, or a folder of OBJ/STL), press `n`, "
        "type its path (the right arrow key accepts the completion shown) or press `o` to browse, "
        "optionally a product name, and press `enter`. `d` deletes the highlighted product "
        "(after a y), `e` renames it and `c` copies it under a new name (type it, `enter`); "
        "a product open in another process is not deleted or renamed. `v` shows what changed "
        "in the highlighted product since its last analysis (after an import with \"replace "
        "existing\" of a revised file): the parts added, removed and changed, and what that "
        "means for its latest plan (as `dspstudio diff`)."
    )
    BINDINGS = [
        Binding("enter", "open", "Open", tooltip="Open the highlighted product"),
        Binding("n", "new", "Import", tooltip="Type the path of a CAD file to import"),
        Binding("o", "browse", "Browse", tooltip="Pick the CAD file to import in a browser"),
        Binding("r", "refresh", "Refresh", tooltip="Read the projects folder again"),
        Binding("d", "delete", "Delete", tooltip="Delete the highlighted product (asks first)"),
        Binding("e", "rename", "Rename", tooltip="Rename the highlighted product"),
        Binding("c", "copy", "Copy", tooltip="Copy the highlighted product to a new name"),
        Binding("v", "revision_diff", "Changes",
                tooltip="Parts added, removed and changed since the last analysis, and what "
                "it means for the plan"),
        Binding(
            "escape",
            "leave_field",
            "Leave field",
            show=False,
            tooltip="Leave the import fields so the keys work",
        ),
    ]

    browsing = False  # the directory browser is open over this screen

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="products-body"):
            yield Label("", id="products-title", classes="section-title")
            yield DataTable(id="products", cursor_type="row", zebra_stripes=True)
            yield Label("Import a CAD file", classes="section-title")
            with Horizontal(id="import-row"):
                yield Input(
                    placeholder="path of a STEP / GLB / OBJ / STL file or OBJ/STL folder",
                    suggester=PathSuggester(),
                    validators=[CadPathValidator()],
                    validate_on=["changed", "submitted"],
                    id="import-path",
                )
                yield Input(placeholder="name (default: file name)", id="import-name")
                yield Checkbox("replace existing", id="import-force")
            yield Static("", id="import-status")
        yield KeyBar()

    def on_mount(self) -> None:
        table = self.query_one("#products", DataTable)
        for key in ("name", "parts", "results", "runs", "source"):
            table.add_column(key, key=key)
        self.refresh_products()
        table.focus()

    def on_screen_resume(self) -> None:
        self.refresh_products()
        # back from another screen the keys work at once: no field keeps the focus (a `4`
        # pressed next would be typed into the path); back from the browser, the path has it
        if not self.browsing:
            self.query_one("#products", DataTable).focus()
        self.browsing = False

    def action_leave_field(self) -> None:
        self.query_one("#products", DataTable).focus()

    def refresh_products(self, select: str | None = None) -> None:
        """Fill the table from the projects folder (reads each store's info, no meshes)."""
        table = self.query_one("#products", DataTable)
        folder = self.app.projects_dir
        # the highlight stays on the row it was on (a refresh after a dialog must not move it to
        # the open product: the next key would act on another product than the one looked at)
        was = (table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
               if table.row_count else None)  # fmt: skip
        table.clear()
        names = list_products(folder)
        current = self.app.store.path.stem if self.app.store else None
        for name in names:
            label = Text(f"● {name}" if name == current else name)
            try:
                with Store.open(name, folder) as store:
                    info = store.info()
                row = (
                    label,
                    str(info["parts"]),
                    ", ".join(info["results"]) or "-",
                    str(info["runs"]),
                    Text(short_source(info["source"], SOURCE_WIDTH)),
                )
            except DspError as exc:
                row = (label, "-", "-", "-", Text(str(exc), style="red"))
            table.add_row(*row, key=name)
        target = next((n for n in (select, was, current) if n in names), None)
        if target is not None:
            table.move_cursor(row=names.index(target))
        self.query_one("#products-title", Label).update(
            f"Products in {folder}" + ("" if names else " (none yet: import one below)")
        )

    # -- actions ---------------------------------------------------------------------------------

    def action_open(self) -> None:
        table = self.query_one("#products", DataTable)
        if table.row_count == 0:
            self.notify("no products yet; press n to import a CAD file", severity="warning")
            return
        name = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        self.open(name)

    def open(self, name: str) -> None:
        try:
            store = self.app.open_product(name)
        except DspError as exc:
            self.notify(str(exc), title="cannot open", severity="error", timeout=10)
            return
        self.notify(f"opened {store.name}")
        self.app.switch_mode("parts")

    @on(DataTable.RowSelected, "#products")
    def _row_selected(self, event: DataTable.RowSelected) -> None:
        self.open(event.row_key.value)

    def action_new(self) -> None:
        self.query_one("#import-path", Input).focus()

    # -- delete, rename, copy --------------------------------------------------------------------

    def highlighted(self) -> str | None:
        table = self.query_one("#products", DataTable)
        if table.row_count == 0:
            self.notify("no products yet; press n to import a CAD file", severity="warning")
            return None
        return table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value

    def action_delete(self) -> None:
        from dspstudio.tui.screens.confirm import ConfirmScreen

        name = self.highlighted()
        if name is None:
            return
        question = (f"Delete [b]{escape(name)}[/] with its labels, results and runs? It cannot "
                    "be undone.")

        def answered(yes: bool | None) -> None:
            if yes:
                self.manage("delete", name, None)

        self.app.push_screen(ConfirmScreen(question), answered)

    def action_rename(self) -> None:
        self._ask_name("rename", "Rename [b]{}[/] to:", "")

    def action_copy(self) -> None:
        self._ask_name("copy", "Copy [b]{}[/] (labels, results and runs) to:", "-copy")

    def _ask_name(self, op: str, question: str, suffix: str) -> None:
        from dspstudio.tui.screens.confirm import NameScreen

        name = self.highlighted()
        if name is None:
            return

        def typed(new: str | None) -> None:
            if new and new != name:
                self.manage(op, name, new)

        self.app.push_screen(NameScreen(question.format(escape(name)), name + suffix), typed)

    def manage(self, op: str, name: str, new: str | None) -> None:
        """Delete, rename or copy a product; the one open here is let go of first."""
        from dspstudio.pipeline import manage

        app = self.app
        was_open = app.store is not None and app.store.path.stem == name and op != "copy"
        if was_open:  # this app's own connections would block it
            if app.watcher is not None:
                app.watcher.close()
                app.watcher = None
            app.store.close()
            app.store = None
        try:
            if op == "delete":
                manage.delete_product(name, app.projects_dir)
                done = f"deleted {name}"
            elif op == "rename":
                manage.rename_product(name, new, app.projects_dir)
                done = f"renamed {name} to {new}"
            else:
                manage.copy_product(name, new, app.projects_dir)
                done = f"copied {name} to {new}"
        except DspError as exc:
            self.notify(escape(str(exc)), title=f"{op} refused", severity="error", timeout=10)
            if was_open:
                app.open_product(name)
            self.refresh_products()
            return
        if was_open and op == "rename":
            app.open_product(new)
        elif was_open:
            app.sub_title = ""
        self.notify(done)
        self.refresh_products(select=new)

    def action_refresh(self) -> None:
        self.refresh_products()

    def action_revision_diff(self) -> None:
        from dspstudio.tui.screens.revision import RevisionDiffScreen

        name = self.highlighted()
        if name is not None:
            self.app.push_screen(RevisionDiffScreen(Store.path_for(name, self.app.projects_dir)))

    def action_browse(self) -> None:
        self.browsing = True
        typed = self.query_one("#import-path", Input).value.strip()
        start = Path(os.path.expanduser(typed)) if typed else Path.cwd()
        if start.is_file():
            start = start.parent

        def picked(path: Path | None) -> None:
            if path is not None:
                field = self.query_one("#import-path", Input)
                field.value = str(path)
                field.focus()

        self.app.push_screen(BrowseScreen(start), picked)

    # -- import ----------------------------------------------------------------------------------

    @on(Input.Submitted, "#import-path")
    @on(Input.Submitted, "#import-name")
    def _submitted(self) -> None:
        path = self.query_one("#import-path", Input).value.strip()
        problem = check_cad_path(path)
        status = self.query_one("#import-status", Static)
        if problem:
            status.update(f"[red]{escape(problem)}[/]")
            return
        name = self.query_one("#import-name", Input).value.strip() or None
        force = self.query_one("#import-force", Checkbox).value
        status.update(f"importing {path} ...")
        self.import_cad(os.path.expanduser(path), name, force)

    @on(Input.Changed, "#import-path")
    def _path_changed(self, event: Input.Changed) -> None:
        status = self.query_one("#import-status", Static)
        if event.validation_result is None or not event.value:
            status.update("")
        elif not event.validation_result.is_valid:
            status.update(f"[yellow]{escape(event.validation_result.failure_descriptions[0])}[/]")
        else:
            status.update("[green]press enter to import[/]")

    @work(thread=True, exclusive=True, group="import")
    def import_cad(self, path: str, name: str | None, force: bool) -> None:
        """Import in a thread; ends by posting ProductImported or ImportFailed."""
        from dspstudio.pipeline.product import import_file

        try:
            summary = import_file(path, name=name, projects_dir=self.app.projects_dir, force=force)
        except DspError as exc:
            self.post_message(ImportFailed(said(exc)))
            return
        self.post_message(ProductImported(summary.name, str(summary.path),
                                          tui_words(summary.describe()),
                                          tuple(summary.warnings)))

    def on_product_imported(self, message: ProductImported) -> None:
        self.query_one("#import-status", Static).update(f"[green]{escape(message.description)}[/]")
        with self.prevent(Input.Changed):  # the form empties; what the import said stays
            self.query_one("#import-path", Input).value = ""
            self.query_one("#import-name", Input).value = ""
        self.refresh_products(select=Path(message.path).stem)
        self.query_one("#products", DataTable).focus()
        self.notify(message.description)
        if message.warnings:  # one toast, not one each: the list stays below the form
            words = [tui_words(w) for w in message.warnings]
            more = len(words) - 1
            self.notify(escape(words[0]) + (f" (and {more} more below the form)" if more else ""),
                        title=f"{len(words)} import warning(s)", severity="warning", timeout=8)
            self.query_one("#import-status", Static).update(
                f"[green]{escape(message.description)}[/]\n" + "\n".join(
                    f"[yellow]{escape(w)}[/]" for w in words))
        self.open(message.path)

    def on_import_failed(self, message: ImportFailed) -> None:
        error = tui_words(message.error)
        self.query_one("#import-status", Static).update(f"[red]{escape(error)}[/]")
        self.notify(escape(error), title="import failed", severity="error", timeout=10)
