"""The page a workbench figure is laid out for: its size in pixels, its fonts, and estimates of
how much room text takes (line widths, wrapped lines, legend rows, the margins axis text needs),
the teaching grid's plan and where its point labels go (:func:`place_labels`).

:mod:`app.figures` lays its figures out in pixels with these so that no text lands on another;
the plot panel sets the page around each view's draw (:func:`page`).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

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
    #: The figure must fit the page's height (the whole view on screen): a figure that can
    #: re-plan itself does (:func:`grid_plan`) rather than grow taller.
    fit: bool = False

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
def page(width: float, height: float, scale: float = 1.0, *, fit: bool = False) -> Iterator[Page]:
    """Lay the figures built inside the block out for a ``width`` x ``height`` px element and
    fonts ``scale`` times the normal size (the plot panel sets it around a view's draw: the
    views that build the figures do not know the screen); ``fit``: see :attr:`Page.fit`."""
    token = _PAGE.set(Page(float(width), float(height), float(scale), bool(fit)))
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


# -- the teaching grid's plan: how many columns, where the legends go, at what text scale --------
#: Columns of the teaching grid tried, widest page first: three side by side from this width
#: on, else two (one below ``GRID_ONE_COLUMN_PX``).
GRID_THREE_COLUMNS_PX, GRID_ONE_COLUMN_PX = 1100.0, 520.0
#: A cell's plot area at least this tall (px, times the text scale) with its legend under it;
#: the plans with one legend for the grid, or none, may go down to ``GRID_SMALL_PLOT_PX``.
GRID_MIN_PLOT_PX, GRID_SMALL_PLOT_PX = 150.0, 100.0
#: A cell's plot area at least this wide (px, times the text scale).
GRID_MIN_CELL_PX = 150.0
#: Text scales tried in presentation mode when the page's own does not fit the grid.
GRID_SCALES = (1.45, 1.3, 1.15, 1.0)
#: Where the teaching grid's legends go, in the order tried: under each cell; one legend in a
#: column right of the grid; one under the grid; none (the view's caption names the curves).
LEGEND_MODES = ("cells", "side", "bottom", "none")
#: Widths of the side legend's column tried, as fractions of the page.
SIDE_LEGEND_FRACTIONS = (0.24, 0.3)


@dataclass(frozen=True)
class GridCell:
    """The texts of one cell of the teaching grid (plain strings)."""

    title: str
    x_label: str
    y_label: str
    names: tuple[str, ...]


@dataclass(frozen=True)
class GridPlan:
    """Where everything of the teaching grid goes on a page, in pixels.

    ``legend`` is one of :data:`LEGEND_MODES`: under each cell (``legends``), or one legend for
    the grid (``shared_names``, wrapped) in a column ``legend_w`` wide right of the grid or
    ``legend_h`` tall under it, or none. ``above[r]`` and ``below[r]`` are the text heights over
    and under the plots of row ``r``; ``height`` the figure's height (the page's, unless the
    plan needs more: then it does not :attr:`fit`)."""

    page: Page
    cols: int
    rows: int
    legend: str
    left: float
    gap_x: float
    cell_w: float
    plot_h: float
    top: float
    above: tuple[float, ...]
    below: tuple[float, ...]
    legend_w: float
    legend_h: float
    height: float
    titles: tuple[tuple[str, ...], ...]
    x_titles: tuple[tuple[str, ...], ...]
    y_titles: tuple[tuple[str, ...], ...]
    legends: tuple[tuple[tuple[str, ...], ...], ...]
    shared_names: tuple[tuple[str, ...], ...]

    @property
    def least_plot(self) -> float:
        return (GRID_MIN_PLOT_PX if self.legend == "cells" else GRID_SMALL_PLOT_PX) * self.page.scale

    @property
    def fits(self) -> bool:
        """The plots reach their smallest size within the page, the side legend within its
        column's height."""
        return (self.height <= self.page.height + 0.5 and self.cell_w >= GRID_MIN_CELL_PX * self.page.scale
                and (self.legend != "side" or self.legend_h <= self.page.height - self.top - 8))


def legend_line_px(p: Page) -> float:
    """Height of one line of a legend entry (px)."""
    return 1.3 * p.legend + 2


def shared_legend_px(names: list[tuple[str, ...]], width_px: float, p: Page) -> float:
    """Height of a horizontal legend of ``names`` (each its wrapped lines) in ``width_px``: the
    entries fill rows left to right, each row as tall as its entry of the most lines."""
    rows, used, tallest = [], 0.0, 0
    for lines in names:
        w = 46.0 + max(text_px(s, p.legend) for s in lines)
        if used and used + w > width_px:
            rows.append(tallest)
            used, tallest = 0.0, 0
        used += w
        tallest = max(tallest, len(lines))
    rows.append(tallest)
    return sum(n * 1.3 * p.legend + 4 for n in rows) + 8


def _legend_names(p: Page, legend: str, names: list[str], width_px: float):
    """The shared legend's wrapped names and its size: width of its column (side) and height."""
    if legend == "side":
        lines = [tuple(wrap(n, width_px - 50, p.legend)) for n in names]
        return lines, width_px, sum(len(n) for n in lines) * legend_line_px(p) + 10
    lines = [tuple(wrap(n, p.width - 80, p.legend)) for n in names]
    return lines, 0.0, (shared_legend_px(lines, p.width - 20, p) if legend == "bottom" else 0.0)


def _grid_plan(p: Page, title_px: float, cells: list[GridCell], shared_names: list[str], cols: int,
               legend: str, side_px: float = 0.0) -> GridPlan:
    rows = (len(cells) + cols - 1) // cols
    in_row = [range(r * cols, min(len(cells), (r + 1) * cols)) for r in range(rows)]
    names, legend_w, legend_h = _legend_names(p, legend, shared_names, side_px)
    y_lines = 1
    for _ in range(4):  # the y titles wrap to the plots' height, which their width changes
        left = text_px("0" * 5, p.tick) + 10 + y_lines * 1.35 * p.axis + 6
        gap_x = left + 18
        cell_w = (p.width - legend_w - left - 16 - (cols - 1) * gap_x) / cols
        titles = [tuple(wrap(c.title, cell_w + left - 8, p.axis)) for c in cells]
        x_titles = [tuple(wrap(c.x_label, cell_w, p.axis)) for c in cells]
        legends = [tuple(tuple(wrap(n, cell_w - 50, p.legend)) for n in c.names) for c in cells]
        # Over a row: its cells' titles and half a tick label (the top tick sticks out); under
        # it: tick labels and the axis title, and each cell's own legend.
        own = [sum(len(n) for n in lg) * legend_line_px(p) if legend == "cells" else 0.0 for lg in legends]
        above = [max(1.3 * p.axis * len(titles[k]) + 8 + 0.6 * p.tick for k in ks) for ks in in_row]
        below = [max(xaxis_px(p, len(x_titles[k])) + 12 + own[k] for k in ks) for ks in in_row]
        bottom = legend_h if legend == "bottom" else 0.0
        plot_h = (p.height - title_px - 8 - bottom - sum(above) - sum(below)) / rows
        lines = max(len(wrap(c.y_label, max(plot_h, 40.0), p.axis)) for c in cells)
        if lines <= y_lines:
            break
        y_lines = lines
    y_titles = [tuple(wrap(c.y_label, max(plot_h, 40.0), p.axis)) for c in cells]
    least = (GRID_MIN_PLOT_PX if legend == "cells" else GRID_SMALL_PLOT_PX) * p.scale
    height = p.height + max(0.0, rows * (least - plot_h))
    return GridPlan(p, cols, rows, legend, left, gap_x, cell_w, max(plot_h, least), title_px,
                    tuple(above), tuple(below), legend_w, legend_h, height, tuple(titles),
                    tuple(x_titles), tuple(y_titles), tuple(legends), tuple(names))


def grid_plan(cells: list[GridCell], shared_names: list[str], title_px: Callable[[Page], float]
              ) -> GridPlan:
    """The plan of the teaching grid of ``cells`` on the current :func:`page`.

    Tried in order, the first that fits (:attr:`GridPlan.fits`) is taken: three columns on a
    wide page (two on a narrow one, one on the narrowest) and then the other count, each cell
    with its legend under it. On a page that must be fitted (:attr:`Page.fit`: the view on
    screen) also one legend for the grid (``shared_names``), beside or under it, whichever leaves
    the larger plots, and in presentation mode the smaller text scales of :data:`GRID_SCALES`
    (never below the workbench's): every legend mode at a scale before a smaller scale, and no
    legend (:data:`LEGEND_MODES`) only after every scale with one. When none fits, the first,
    taller than the page. ``title_px`` gives the figure title's height for a page."""
    p = current_page()
    first = 3 if p.width >= GRID_THREE_COLUMNS_PX else 1 if p.width < GRID_ONE_COLUMN_PX else 2
    counts = [first] + [c for c in (3, 2) if c != first and p.width >= GRID_ONE_COLUMN_PX]
    scales = [p.scale] + [s for s in GRID_SCALES if 1.0 <= s < p.scale and p.fit]
    made: list[GridPlan] = []

    def fitting(q: Page, legends: tuple[str, ...]) -> list[GridPlan]:
        """The plans with these legend modes on ``q`` that fit, in the order tried."""
        top = title_px(q)
        plans = [_grid_plan(q, top, cells, shared_names, cols, legend, frac * p.width)
                 for legend in legends for cols in counts
                 for frac in (SIDE_LEGEND_FRACTIONS if legend == "side" else (0.0,))]
        made.extend(plans)
        return [g for g in plans if g.fits]

    def area(g: GridPlan) -> float:
        return g.cell_w * g.plot_h

    # Larger text before smaller; at a scale, a legend under each cell (the first column count
    # that fits), else the one legend for the grid that leaves the largest plots; no legend
    # only when no scale takes one.
    for s in scales:
        q = Page(p.width, p.height, s, p.fit)
        if fit := fitting(q, ("cells",)):
            return fit[0]
        if p.fit and (fit := fitting(q, ("side", "bottom"))):
            return max(fit, key=area)
    for s in scales if p.fit else ():
        if fit := fitting(Page(p.width, p.height, s, p.fit), ("none",)):
            return max(fit, key=area)
    return made[0]  # none fits: the first, grown taller than the page


# -- the teaching grid's point labels: where each goes, apart from the others -------------------
_OFFSETS = [(r * np.cos(a), r * np.sin(a)) for r in (1.6, 2.6, 3.8, 5.2, 6.8, 8.6)
            for a in np.deg2rad([-45, -135, 45, 135, -90, 90, 0, 180, -20, -160, 20, 160, -65, -115,
                                 65, 115])]


def boxes_overlap(a, b, pad: float = 3.0) -> bool:
    return not (a[2] + pad <= b[0] or b[2] + pad <= a[0] or a[3] + pad <= b[1] or b[3] + pad <= a[1])


def label_size(text: str, size: float) -> tuple[float, float]:
    lines = text.split("<br>")
    return max(text_px(s, size) for s in lines) + 6, len(lines) * 1.25 * size + 6


def place_labels(px: np.ndarray, py: np.ndarray, texts: list[str], area: tuple[float, float],
                 size: float = 14.0) -> list:
    """Offsets ``(ax, ay)`` in pixels of each point's label (lines joined by ``<br>``, font
    ``size``) so that no two labels, and no label and a marker, overlap, and every label stays
    inside the plot ``area = (width, height)`` (points in pixels from the top left), or None
    for a label with no such place (its point keeps its hover text). Greedy: each label takes
    the first free candidate of sixteen directions at six distances (in units of the font
    size)."""
    w_area, h_area = area
    markers = [(x - 5, y - 5, x + 5, y + 5) for x, y in zip(px, py, strict=True)]
    placed, out = [], []
    for x, y, t in zip(px, py, texts, strict=True):
        w, h = label_size(t, size)
        found = None
        for fx, fy in _OFFSETS:
            dx, dy = fx * size, fy * size
            box = (x + dx - w / 2, y + dy - h / 2, x + dx + w / 2, y + dy + h / 2)
            inside = box[0] >= 2 and box[1] >= 2 and box[2] <= w_area - 2 and box[3] <= h_area - 2
            if inside and not any(boxes_overlap(box, o) for o in placed + markers):
                found = (dx, dy)
                placed.append(box)
                break
        out.append(found)
    return out


def merge_coincident(px, py, texts, tol_px: float = 8.0) -> tuple[list[int], list[str]]:
    """Points closer than ``tol_px`` share one label (``"(a1, b1) = (a2, b2)"``)."""
    keep, out = [], []
    for i, t in enumerate(texts):
        for k, j in enumerate(keep):
            if abs(px[i] - px[j]) < tol_px and abs(py[i] - py[j]) < tol_px:
                out[k] += f" = {t}"
                break
        else:
            keep.append(i)
            out.append(t)
    return keep, out
