"""A step picture drawn with text: colour half blocks (two pixels a cell), or plain ASCII where
the terminal shows no colours."""

from __future__ import annotations

import numpy as np
from rich.style import Style
from rich.text import Text

RAMP = " .:-=+*#%@"  # light to dark, for the ASCII view


def half_blocks(image: np.ndarray) -> Text:
    """(2h, w, 3) uint8 RGB -> h lines of w cells: "▀" with the upper pixel as foreground and the
    lower one as background (an odd last row is padded with white)."""
    if image.shape[0] % 2:
        image = np.concatenate([image, np.full_like(image[:1], 255)])
    text = Text()
    styles: dict[tuple, Style] = {}
    for y in range(0, image.shape[0], 2):
        for top, low in zip(image[y], image[y + 1]):
            key = (*top, *low)
            style = styles.get(key)
            if style is None:
                style = styles[key] = Style.parse(
                    f"rgb({top[0]},{top[1]},{top[2]}) on rgb({low[0]},{low[1]},{low[2]})")
            text.append("▀", style)
        text.append("\n")
    text.rstrip()
    return text


def ascii_art(image: np.ndarray, highlight: tuple, arrow: tuple) -> str:
    """(2h, w, 3) uint8 RGB -> h lines of w characters: `@` the part to remove, `>` the arrow,
    the other parts by a ramp of shades, blank the background (two pixel rows per line)."""
    rows = image[: image.shape[0] // 2 * 2].astype(float)
    cells = (rows[0::2] + rows[1::2]) / 2  # (h, w, 3)
    near = lambda colour, tol=60: np.abs(cells - np.array(colour)).sum(-1) < tol  # noqa: E731
    light = cells.mean(-1) / 255.0
    index = np.clip(((1 - light) * (len(RAMP) - 1)).round().astype(int), 0, len(RAMP) - 1)
    chars = np.array(list(RAMP))[index]
    r, g, b = cells[..., 0], cells[..., 1], cells[..., 2]
    chars[(r > 120) & (r > 1.6 * g) & (g > 1.3 * b)] = "@"  # orange at any shading
    chars[(b > 140) & (b > r + 60) | near(arrow)] = ">"
    chars[near(highlight)] = "@"
    return "\n".join("".join(line).rstrip() for line in chars)
