"""Views of the product in the terminal (top, front, side): part outlines from bounding boxes,
the selected part highlighted."""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

CELL_ASPECT = 2.0  # a terminal cell is about twice as tall as it is wide

# view name -> (axis to the right, axis up, caption)
VIEWS: dict[str, tuple[int, int, str]] = {
    "top": (0, 1, "Top view (+x right, +y up)"),
    "front": (0, 2, "Front view (+x right, +z up)"),
    "side": (1, 2, "Side view (+y right, +z up)"),
}


def layout_boxes(
    bbox: np.ndarray,
    width: int,
    height: int,
    axes: tuple[int, int] = (0, 1),
    aspect: float = CELL_ASPECT,
) -> np.ndarray:
    """Cell rectangles of parts projected on two axes: axes[0] to the right, axes[1] up
    (the default (0, 1) is the view from above, +x right and +y up).

    bbox : (n, 2, 3) float, min and max corners in metres
    returns (n, 4) int: column0, row0, column1, row1 (inclusive, row 0 at the top)
    """
    bbox = np.asarray(bbox, dtype=float).reshape(-1, 2, 3)
    if len(bbox) == 0 or width < 2 or height < 2:
        return np.zeros((0, 4), dtype=int)
    bbox = bbox[:, :, list(axes)]
    lo = bbox[:, 0].min(0)
    hi = bbox[:, 1].max(0)
    span = np.maximum(hi - lo, 1e-12)
    # one scale for both axes (cells per metre), rows count `aspect` times more per metre
    scale = min((width - 1) / span[0], (height - 1) * aspect / span[1])
    used = np.array([span[0] * scale, span[1] * scale / aspect])
    offset = (np.array([width - 1, height - 1]) - used) / 2
    x0 = offset[0] + (bbox[:, 0, 0] - lo[0]) * scale
    x1 = offset[0] + (bbox[:, 1, 0] - lo[0]) * scale
    # rows grow downwards: the second axis points up
    y0 = offset[1] + (hi[1] - bbox[:, 1, 1]) * scale / aspect
    y1 = offset[1] + (hi[1] - bbox[:, 0, 1]) * scale / aspect
    cells = np.stack([x0, y0, x1, y1], axis=1).round().astype(int)
    cells[:, [0, 2]] = cells[:, [0, 2]].clip(0, width - 1)
    cells[:, [1, 3]] = cells[:, [1, 3]].clip(0, height - 1)
    return cells


def draw_top_view(
    bbox: np.ndarray,
    width: int,
    height: int,
    selected: int | None = None,
    dim: np.ndarray | None = None,
    axes: tuple[int, int] = (0, 1),
) -> Text:
    """The view on `axes` (see layout_boxes) as rich Text of `height` lines of `width` cells.

    bbox : (n, 2, 3) float; selected : row index of the highlighted part or None;
    dim : (n,) bool, parts drawn faint (ignored ones). Larger parts are drawn first so small
    parts stay visible; the selected part is drawn last, filled.
    """
    chars = np.full((height, width), " ", dtype="<U1")
    style = np.zeros((height, width), dtype=np.int8)  # 0 plain, 1 dim, 2 part, 3 selected
    cells = layout_boxes(bbox, width, height, axes)
    n = len(cells)
    dim = np.zeros(n, dtype=bool) if dim is None else np.asarray(dim, dtype=bool)
    area = (cells[:, 2] - cells[:, 0] + 1) * (cells[:, 3] - cells[:, 1] + 1)
    order = [i for i in np.argsort(-area, kind="stable") if i != selected]
    if selected is not None and 0 <= selected < n:
        order.append(selected)
    for i in order:
        c0, r0, c1, r1 = cells[i]
        s = 3 if i == selected else (1 if dim[i] else 2)
        if i == selected:
            chars[r0 : r1 + 1, c0 : c1 + 1] = "░"
            style[r0 : r1 + 1, c0 : c1 + 1] = s
        if c1 > c0 and r1 > r0:
            chars[r0, c0 : c1 + 1] = chars[r1, c0 : c1 + 1] = "─"
            chars[r0 : r1 + 1, c0] = chars[r0 : r1 + 1, c1] = "│"
            chars[r0, c0], chars[r0, c1], chars[r1, c0], chars[r1, c1] = "┌┐└┘"
            style[r0, c0 : c1 + 1] = style[r1, c0 : c1 + 1] = s
            style[r0 : r1 + 1, c0] = style[r0 : r1 + 1, c1] = s
        cr, cc = (r0 + r1) // 2, (c0 + c1) // 2
        chars[cr, cc] = "+"
        style[cr, cc] = s
    styles = {0: "", 1: "grey42", 2: "cyan", 3: "bold black on yellow"}
    text = Text(no_wrap=True, overflow="crop")
    for r in range(height):
        row = chars[r]
        runs = np.flatnonzero(np.diff(style[r])) + 1
        for a, b in zip(np.r_[0, runs], np.r_[runs, width]):
            text.append("".join(row[a:b]), style=styles[int(style[r, a])])
        if r < height - 1:
            text.append("\n")
    return text


class TopView(Widget):
    """The product seen from above (or, with `view`, from the front or the side); `selected`
    (a row index) is highlighted."""

    DEFAULT_CSS = """
    TopView { height: 1fr; min-height: 8; }
    """

    selected: reactive[int | None] = reactive(None)
    view: reactive[str] = reactive("top")

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self.bbox = np.zeros((0, 2, 3))
        self.dim = np.zeros(0, dtype=bool)

    def set_parts(self, bbox: np.ndarray, dim: np.ndarray) -> None:
        """bbox : (n, 2, 3) float, metres; dim : (n,) bool."""
        self.bbox = np.asarray(bbox, dtype=float).reshape(-1, 2, 3)
        self.dim = np.asarray(dim, dtype=bool)
        self.refresh()

    def render(self) -> Text:
        width, height = self.content_size
        if len(self.bbox) == 0:
            return Text("no parts", style="grey42")
        right, up, _ = VIEWS[self.view]
        return draw_top_view(
            self.bbox, max(width, 2), max(height, 2), self.selected, self.dim, (right, up)
        )

    def next_view(self) -> str:
        """Switch to the next of VIEWS; returns its caption."""
        names = list(VIEWS)
        self.view = names[(names.index(self.view) + 1) % len(names)]
        return VIEWS[self.view][2]
