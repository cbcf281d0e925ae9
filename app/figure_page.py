"""The page a workbench figure is laid out for: its size in pixels, its fonts, and estimates of
how much room text takes (line widths, wrapped lines, legend rows, the margins axis text needs).

:mod:`app.figures` lays its figures out in pixels with these so that no text lands on another;
the plot panel sets the page around each view's draw (:func:`page`).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator
from dataclasses import dataclass

from . import markup


@dataclass(frozen=True)
class Page:
    """The size a figure is laid out for (pixels of the Plotly element) and its text scale.

    Figures are laid out in pixels so that no text lands on another: the gaps between
    subplots hold their tick labels and axis titles, legends get the rows they wrap into, and
    long titles are broken into lines that fit. ``scale`` is 1 for the workbench and larger in
    presentation mode (every font grows by it)."""

    width: float = 880.0
    height: float = 600.0
    scale: float = 1.0

    @property
    def tick(self) -> float:
        """Tick labels (px): readable from a lecture hall's back rows on a projected 1080p."""
        return 14.0 * self.scale

    @property
    def axis(self) -> float:
        """Axis titles and the teaching grid's cell titles (px)."""
        return 16.0 * self.scale

    @property
    def title(self) -> float:
        return 18.0 * self.scale

    @property
    def legend(self) -> float:
        return 14.0 * self.scale

    @property
    def label(self) -> float:
        """Point labels of the teaching figures."""
        return 14.0 * self.scale


_DEFAULT_PAGE = Page()
_PAGE: contextvars.ContextVar[Page] = contextvars.ContextVar("page", default=_DEFAULT_PAGE)


@contextlib.contextmanager
def page(width: float, height: float, scale: float = 1.0) -> Iterator[Page]:
    """Lay the figures built inside the block out for a ``width`` x ``height`` px element and
    fonts ``scale`` times the normal size (the plot panel sets it around a view's draw: the
    views that build the figures do not know the screen)."""
    token = _PAGE.set(Page(float(width), float(height), float(scale)))
    try:
        yield _PAGE.get()
    finally:
        _PAGE.reset(token)


def current_page() -> Page:
    """The page the figures are being laid out for (:func:`page`)."""
    return _PAGE.get()


#: Mean advance of a character as a fraction of the font size (Helvetica/Arial, digits and
#: lower case; a little high, so that estimates err towards more room).
_CHAR = 0.6


def text_px(text: str, size: float) -> float:
    """Estimated width in pixels of one line of ``text`` at font ``size``."""
    return _CHAR * size * len(text)


def wrap(text: str, max_px: float, size: float) -> list[str]:
    """``text`` broken at spaces into lines at most ``max_px`` wide (a word longer than that
    gets a line of its own); "Fig. 17" stays on one line."""
    lines: list[str] = []
    for word in text.replace("Fig. ", "Fig.\u00a0").split(" "):
        if lines and text_px(lines[-1] + " " + word, size) <= max_px:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return lines or [""]


def wrapped(text: str, max_px: float, size: float) -> tuple[str, int]:
    """Escaped Plotly text of ``text`` wrapped to ``max_px`` (lines joined by ``<br>``), and
    its number of lines."""
    lines = wrap(text, max_px, size)
    return "<br>".join(markup.plot_text(s) for s in lines), len(lines)


def legend_rows(names: list[str], width_px: float, size: float) -> int:
    """Rows a horizontal Plotly legend of ``names`` takes in ``width_px`` (each entry is its
    symbol, about 40 px, its text and a gap)."""
    rows, used = 1, 0.0
    for n in names:
        w = 46.0 + text_px(n, size)
        if used and used + w > width_px:
            rows, used = rows + 1, 0.0
        used += w
    return rows


def legend_px(rows: int, size: float) -> float:
    return rows * (1.45 * size + 2) + 6


def bottom_legend(size: float) -> dict:
    """A horizontal legend at the bottom of the figure (in the bottom margin, which the layout
    sizes to hold it)."""
    return dict(orientation="h", x=0.0, xanchor="left", y=0.0, yanchor="bottom", yref="container",
                font=dict(size=size), bgcolor="rgba(255,255,255,0)", tracegroupgap=0,
                entrywidthmode="pixels")


def xaxis_px(p: Page, title_lines: int = 1, ticks: bool = True) -> float:
    """Height below a subplot that its x tick labels and title take."""
    return (1.5 * p.tick + 6 if ticks else 4) + title_lines * 1.3 * p.axis + 6


def yaxis_px(p: Page, tick_chars: int = 5) -> float:
    """Width left of a subplot that its y tick labels and title take."""
    return text_px("0" * tick_chars, p.tick) + 10 + 1.35 * p.axis + 6
