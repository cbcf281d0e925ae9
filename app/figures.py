"""Plotly figures of the workbench: plain arrays in, plain Plotly dicts out (:class:`app.transport.Figure`).

Nothing here computes a model quantity; the arrays come from ``pihyst`` calls made in
:mod:`app.views`, and the figures of results come from :mod:`pihyst.experiments` (:func:`house`
only gives them the workbench's presentation). Figures are laid out by hand (axis domains instead of
``make_subplots``, no named template) because building them is on the slider-to-screen
path; traces are decimated and sent as float32.

Every text a figure carries (titles, axis titles, legend names, hover text, annotations) may hold
outside strings (units, data names, experiment and controller names from a session), so the
functions here pass it through :func:`app.markup.plot_text` where it enters the figure: callers
give plain strings, never escaped ones.
"""

from __future__ import annotations

import functools
import re

import numpy as np

from . import decimate as decimation
from . import markup
from .figure_page import (
    GRID_MIN_PLOT_PX,
    GRID_ONE_COLUMN_PX,
    GRID_THREE_COLUMNS_PX,
    GridCell,
    GridPlan,
    Page,
    current_page,
    grid_plan,
    legend_rows,
    page,
    place_labels,
    text_px,
    wrap,
)
from .figure_page import bottom_legend as _bottom_legend
from .figure_page import label_size as _label_size
from .figure_page import legend_px as _legend_px
from .figure_page import merge_coincident as _merge_coincident
from .figure_page import wrapped as _wrapped
from .figure_page import xaxis_px as _xaxis_px
from .figure_page import yaxis_px as _yaxis_px
from .transport import Figure

__all__ = ["GRID_MIN_PLOT_PX", "GRID_ONE_COLUMN_PX", "GRID_THREE_COLUMNS_PX", "Page", "current_page",
           "legend_rows", "page", "place_labels", "text_px", "wrap"]  # with the figures below

MAX_POINTS = 1200
MODEL = "#1f5fa8"
MEASURED = "#7f7f7f"
INVERSE = "#d9730d"
BAD = "#c62828"
GOOD = "#2e7d32"
FAINT = "#9e9e9e"
PALETTE = ("#1f5fa8", "#d9730d", "#2e7d32", "#7b1fa2", "#c62828", "#00838f", "#6d4c41",
           "#ad1457", "#827717", "#37474f")

_AXIS = dict(
    showline=True, linecolor="#888", mirror=True, ticks="outside", gridcolor="#e6e6e6",
    zeroline=False, automargin=True, exponentformat="power", separatethousands=False,
)


def decimate(*arrays: np.ndarray, n: int = MAX_POINTS) -> list[np.ndarray]:
    """The same samples of each array, at most about ``n`` points, as float32: the first two
    arrays are a trace ``(x, y)`` whose extremes are kept (:func:`app.decimate.indices`, the
    smallest and largest values of each run of samples), so peaks survive the decimation."""
    idx = decimation.indices(arrays[0], arrays[1 % len(arrays)], n)
    return [np.asarray(a, dtype=np.float32)[idx] for a in arrays]


def _layout(title: str, *, legend: bool = False, **axes) -> dict:
    """The house layout for the current :class:`Page`: the title wrapped to the width with the
    top margin that holds it, every axis's fonts, and (``legend=True``) a horizontal legend at
    the bottom; callers size the bottom margin for it."""
    p = current_page()
    text, lines = _wrapped(title, p.width - 24, p.title)
    top = lines * 1.35 * p.title + 18
    out = dict(
        # Plotly centres the lines of a multi-line title about the anchored line (measured in
        # Chromium: about 0.85 of the font size per further line up): moved down by that so
        # the whole title starts 8 px below the top.
        title=dict(text=text, x=0.01, xanchor="left", xref="container",
                   y=1.0 - (8 + (lines - 1) * 0.85 * p.title) / p.height,
                   yanchor="top", yref="container", font=dict(size=p.title)),
        margin=dict(l=_yaxis_px(p), r=16, t=top, b=_xaxis_px(p)),
        paper_bgcolor="white", plot_bgcolor="white",
        font=dict(family="Inter, Helvetica, Arial, sans-serif", size=p.tick, color="#222"),
        showlegend=legend, hovermode="closest", uirevision="keep",
    )
    if legend:
        out["legend"] = _bottom_legend(p.legend)
    for name, spec in axes.items():
        spec = {**_AXIS, "tickfont": dict(size=p.tick), **spec}
        if isinstance(spec.get("title"), str):  # plotly.js wants {"text": ...}
            spec["title"] = {"text": spec["title"]}
        if isinstance(spec.get("title"), dict):
            spec["title"] = {"font": dict(size=p.axis), **spec["title"]}
            t = spec["title"]["text"]  # a list: lines of a wrapped title
            lines = [t] if isinstance(t, str) else t
            spec["title"]["text"] = "<br>".join(markup.plot_text(s) for s in lines)
        out[name] = spec
    return out


class _Frame:
    """Pixel boxes of a figure's plot area as Plotly domains: ``x(a, b)`` from ``a`` to ``b``
    px right of the left margin, ``y(a, b)`` from ``a`` to ``b`` px below the top margin."""

    def __init__(self, layout: dict):
        p = current_page()
        m = layout["margin"]
        self.w = max(p.width - m["l"] - m["r"], 50.0)
        self.h = max(p.height - m["t"] - m["b"], 50.0)

    def x(self, a: float, b: float) -> list[float]:
        return [max(0.0, a / self.w), min(1.0, b / self.w)]

    def y(self, a: float, b: float) -> list[float]:
        return [max(0.0, 1.0 - b / self.h), min(1.0, 1.0 - a / self.h)]


def _axis_title(text: str, width_px: float) -> tuple[dict, int]:
    """An axis title wrapped to ``width_px`` (plain text in, escaped by :func:`_layout`) and
    its number of lines."""
    lines = wrap(text, width_px, current_page().axis)
    return {"text": lines}, len(lines)


def _line(x, y, name, color, *, width=2.0, dash=None, xaxis="x", yaxis="y", **kw) -> dict:
    x, y = decimate(x, y)
    return dict(type="scatter",
        x=x, y=y, name=markup.plot_text(name), mode="lines", xaxis=xaxis, yaxis=yaxis,
        line=dict(color=color, width=width, dash=dash), **kw,
    )


def _figure(traces: list[dict], layout: dict) -> Figure:
    """A figure of plain trace and layout dicts (:class:`app.transport.Figure`): plotly.py's
    figure objects are built only when asked for, never on the slider-to-screen path; the
    browser's Plotly checks the same JSON anyway, and the unit tests exercise every figure."""
    return Figure(traces, layout)


def message(title: str, text: str) -> Figure:
    """An empty figure carrying a message (a view with nothing to draw yet)."""
    p = current_page()
    layout = _layout(title, xaxis=dict(visible=False), yaxis=dict(visible=False))
    size = 1.05 * p.tick
    text, _ = _wrapped(text, p.width - 60, size)
    layout["annotations"] = [dict(text=text, x=0.5, y=0.5, xref="paper", yref="paper",
                                  showarrow=False, font=dict(size=size, color="#555"))]
    return _figure([], layout)


def residual_range(residual, start: int) -> list[float]:
    """The residual axis range: the residuals from the first scored sample ``start`` on (the
    skipped start-up spike left off scale), padded by 5 % of their span."""
    r = np.asarray(residual, dtype=float)[max(0, min(int(start), len(residual) - 1)):]
    lo, hi = float(np.min(r)), float(np.max(r))
    pad = 0.05 * (hi - lo) or 0.05 * max(abs(hi), 1e-12)
    return [lo - pad, hi + pad]


def error_range(error, scale: float) -> list[float] | None:
    """An error axis's range when the error is round-off (below ``1e-9 * scale``, ``scale`` the
    signal's range): ``+-1e-6 scale`` around zero, so the ticks read 0 instead of SI prefixes
    of round-off ("20f"); None (autorange) otherwise."""
    e = np.asarray(error, dtype=float)
    e = e[np.isfinite(e)]
    top = float(np.max(np.abs(e))) if e.size else 0.0
    s = max(float(scale), 1e-300)
    return [-1e-6 * s, 1e-6 * s] if top < 1e-9 * s else None


def _legend_bottom(layout: dict, names: list[str], below_px: float) -> float:
    """Give ``layout`` a bottom legend of ``names`` under ``below_px`` of axis text; the
    bottom margin that holds both."""
    p = current_page()
    rows = legend_rows(names, p.width - 20, p.legend)
    layout["legend"] = _bottom_legend(p.legend)
    layout["showlegend"] = True
    layout["margin"]["b"] = below_px + _legend_px(rows, p.legend)
    return layout["margin"]["b"]


def loop(x, z, *, units: tuple[str, str], t=None, data=None, title="Hysteresis loop",
         scored_from: int = 0) -> Figure:
    """The model's loop ``z(x)``; with ``data = (x, z, fitted, t)`` the measured loop drawn over
    the model's, and the residual ``fitted - z`` against time below it, its axis scaled to the
    scored samples (from ``scored_from`` on, as the score under the plot)."""
    ui, uo = units
    p = current_page()
    if data is None:
        layout = _layout(title, xaxis=dict(title=f"input x ({ui})"),
                         yaxis=dict(title=f"output z ({uo})"))
        return _figure([_line(x, z, "model", MODEL)], layout)
    dx, dz, fitted, dtime = data
    residual = np.asarray(fitted) - np.asarray(dz)
    layout = _layout(title)
    names = ["model on measured input", "measured", "residual (model - measured)"]
    _legend_bottom(layout, names, _xaxis_px(p))
    f = _Frame(layout)
    gap = _xaxis_px(p)  # the loop's x tick labels and title sit between the two subplots
    res_h = max(0.24 * (f.h - gap), 3.2 * p.tick)
    layout.update(
        xaxis=dict(_AXIS, title=dict(text=markup.plot_text(f"input x ({ui})"), font=dict(size=p.axis)),
                   anchor="y", tickfont=dict(size=p.tick)),
        yaxis=dict(_AXIS, title=dict(text=markup.plot_text(f"output z ({uo})"), font=dict(size=p.axis)),
                   domain=f.y(0, f.h - gap - res_h), tickfont=dict(size=p.tick)),
        xaxis2=dict(_AXIS, title=dict(text="time (s)", font=dict(size=p.axis)), anchor="y2",
                    tickfont=dict(size=p.tick)),
        yaxis2=dict(_AXIS, title=dict(text=markup.plot_text(f"residual ({uo})"), font=dict(size=p.axis)),
                    domain=f.y(f.h - res_h, f.h), range=residual_range(residual, scored_from),
                    nticks=4, tickfont=dict(size=p.tick)),
    )
    # The model first and the measured loop on top, thinner and darker, so both stay visible.
    traces = [_line(dx, fitted, names[0], MODEL, width=2.2, opacity=0.75),
              _line(dx, dz, names[1], "#333333", width=1.0),
              _line(dtime, residual, names[2], BAD, width=1.0, xaxis="x2", yaxis="y2")]
    return _figure(traces, layout)


def loading(u, phi, thresholds, slopes, bad, *, units: tuple[str, str]) -> Figure:
    """Loading curve ``phi`` (eq. 5) over the play thresholds, with the slopes ``W_hi`` (eq. 6)
    as bars; the intervals and bars of non-positive slopes in red."""
    ui, uo = units
    p = current_page()
    n = len(thresholds)
    layout = _layout("Initial loading curve and its slopes")
    f = _Frame(layout)
    gap = _xaxis_px(p)
    bars_h = 0.3 * (f.h - gap)
    layout.update(
        xaxis=dict(_AXIS, title=dict(text=markup.plot_text(f"input x - x_offset ({ui})"),
                                     font=dict(size=p.axis)), anchor="y", tickfont=dict(size=p.tick)),
        yaxis=dict(_AXIS, title=dict(text=markup.plot_text(f"phi ({uo})"), font=dict(size=p.axis)),
                   domain=f.y(0, f.h - gap - bars_h), tickfont=dict(size=p.tick)),
        xaxis2=dict(_AXIS, title=dict(text="operator i", font=dict(size=p.axis)), anchor="y2",
                    tickmode="array", tickvals=list(range(n)), ticktext=[str(i) for i in range(n)],
                    tickfont=dict(size=p.tick)),
        yaxis2=dict(_AXIS, title=dict(text="slope W_hi", font=dict(size=p.axis)),
                    domain=f.y(f.h - bars_h, f.h), zeroline=True, zerolinecolor="#444", nticks=4,
                    tickfont=dict(size=p.tick)),
    )
    traces = [_line(u, phi, "phi(x)", MODEL)]
    edges = [*list(thresholds), float(u[-1])]
    for i in np.flatnonzero(bad):
        lo, hi = edges[i], edges[i + 1]
        sel = (u >= lo) & (u <= hi)
        traces.append(_line(u[sel], phi[sel], f"W_h{i} <= 0", BAD, width=4.0, showlegend=False))
    colors = [BAD if b else GOOD for b in bad]
    traces.append(dict(type="bar", x=np.arange(n), y=np.asarray(slopes, dtype=np.float32), name="slopes W_hi",
                         marker=dict(color=colors), xaxis="x2", yaxis="y2", showlegend=False))
    return _figure(traces, layout)


#: One colour per inverse, the same for its curve, its output and its error; the width and
#: dash keep coinciding curves (two exact inverses) both visible.
INVERSE_COLORS = {"eq13": BAD, "singularity-free": GOOD, "exact": "#7b1fa2", "inverse": INVERSE}
INVERSE_STYLE = {"eq13": (1.8, None), "singularity-free": (4.0, None), "exact": (1.6, "dash"),
                 "inverse": (1.8, None)}


def inverse(x, z, t, zd, runs: list[dict], *, units: tuple[str, str]) -> Figure:
    """Left: the forward loop, each inverse drawn as (desired, input) and y = x. Right, top:
    the model's output driven by each inverse against the desired ``z_d``; bottom: the errors.

    ``runs`` are dicts ``{"key", "label", "x", "output"}`` (``key`` picks the colour)."""
    ui, uo = units
    p = current_page()
    arrays = [x, z, zd] + [r["x"] for r in runs]
    lo = float(min(np.min(a) for a in arrays))
    hi = float(max(np.max(a) for a in arrays))
    layout = _layout("Inverses on one desired trajectory: input against desired, output and error")
    names = ["y = x", "forward model (input -> output)", "desired z_d"] + [r["label"] for r in runs]
    f0 = _Frame(layout)
    left_w = 0.42 * f0.w
    same = ui == uo
    x_title, x_lines = _axis_title(f"input or desired output ({ui})" if same else
                                   f"input ({ui}) or desired output ({uo})", left_w)
    _legend_bottom(layout, names, _xaxis_px(p, x_lines))
    f = _Frame(layout)
    gap_x = _yaxis_px(p) + 10  # the right column's y tick labels and titles
    gap_y = 10.0  # the output's x axis shows no tick labels (it matches the error's)
    err_h = 0.4 * (f.h - gap_y)
    errors = np.concatenate([np.asarray(r["output"]) - np.asarray(zd) for r in runs]) if runs else [0.0]
    y_title, _ = _axis_title(f"output or input ({uo})" if same else f"output ({uo}) or input ({ui})",
                             f.h)
    layout.update(
        xaxis=dict(_AXIS, title=dict(x_title, font=dict(size=p.axis)), domain=f.x(0, left_w),
                   anchor="y", tickfont=dict(size=p.tick)),
        yaxis=dict(_AXIS, title=dict(y_title, font=dict(size=p.axis)), scaleanchor="x",
                   scaleratio=1.0, domain=[0.0, 1.0], tickfont=dict(size=p.tick)),
        xaxis2=dict(_AXIS, domain=f.x(left_w + gap_x, f.w), anchor="y2", matches="x3",
                    showticklabels=False),
        yaxis2=dict(_AXIS, title=dict(text=markup.plot_text(f"output ({uo})"), font=dict(size=p.axis)),
                    domain=f.y(0, f.h - err_h - gap_y), anchor="x2", nticks=5, tickfont=dict(size=p.tick)),
        xaxis3=dict(_AXIS, title=dict(text="time (s)", font=dict(size=p.axis)),
                    domain=f.x(left_w + gap_x, f.w), anchor="y3", tickfont=dict(size=p.tick)),
        yaxis3=dict(_AXIS, title=dict(text=markup.plot_text(f"error ({uo})"), font=dict(size=p.axis)),
                    domain=f.y(f.h - err_h, f.h), anchor="x3", zeroline=True, zerolinecolor="#bbb",
                    nticks=4, tickfont=dict(size=p.tick)),
    )
    for k in ("xaxis", "yaxis"):
        layout[k]["title"]["text"] = "<br>".join(markup.plot_text(s) for s in layout[k]["title"]["text"])
    er = error_range(errors, hi - lo)
    if er is not None:
        layout["yaxis3"]["range"] = er
    traces = [
        dict(type="scatter", x=[lo, hi], y=[lo, hi], mode="lines", name=names[0],
             line=dict(color=FAINT, dash="dash", width=1.2)),
        _line(x, z, names[1], MODEL),
        _line(t, zd, names[2], "#222", width=2.6, dash="dot", xaxis="x2", yaxis="y2"),
    ]
    for r in runs:
        c = INVERSE_COLORS[r["key"]]
        g = r["key"]
        w, dash = INVERSE_STYLE[g]
        traces.append(_line(zd, r["x"], r["label"], c, width=w, dash=dash, legendgroup=g))
        traces.append(_line(t, r["output"], r["label"], c, width=w, dash=dash, xaxis="x2",
                            yaxis="y2", legendgroup=g, showlegend=False))
        traces.append(_line(t, np.asarray(r["output"]) - np.asarray(zd), r["label"], c, width=w,
                            dash=dash, xaxis="x3", yaxis="y3", legendgroup=g, showlegend=False))
    return _figure(traces, layout)


def rate_stack(loops: list[tuple[float, tuple | None, tuple]], *, units: tuple[str, str],
               source: str) -> Figure:
    """The 3D rate stack: each loop ``(peak rate, (x, measured) or None, (x, model))`` drawn at
    the height of its rate, the measured loops grey and the model's blue, on axes in the
    model's ``units``; ``source`` says what drove them (in the title)."""
    ui, uo = units
    p = current_page()
    traces = []
    for kind, color, width, k in (("measured", "#8c8c8c", 2.0, 1), ("model", MODEL, 3.0, 2)):
        xs, rs, zs = [], [], []
        for loop_ in loops:
            if loop_[k] is None:
                continue
            x, z = decimate(*loop_[k], n=400)
            # One trace per kind: the loops joined with a gap (NaN) between them.
            xs.append(np.append(x, np.nan))
            rs.append(np.append(np.full(x.size, loop_[0], np.float32), np.nan))
            zs.append(np.append(z, np.nan))
        if xs:
            traces.append(dict(type="scatter3d", mode="lines", name=kind, x=np.concatenate(xs),
                               y=np.concatenate(rs), z=np.concatenate(zs),
                               line=dict(color=color, width=width), hoverinfo="skip"))
    layout = _layout(f"Loops at several input rates: {source}")
    layout["margin"] = dict(l=0, r=0, t=layout["margin"]["t"], b=0)
    layout["showlegend"] = True
    layout["legend"] = dict(x=0.0, y=1.0, xanchor="left", yanchor="top", font=dict(size=p.legend))
    axis = dict(tickfont=dict(size=0.85 * p.tick), backgroundcolor="white", gridcolor="#ddd",
                exponentformat="power")
    layout["scene"] = dict(
        xaxis=dict(axis, title=dict(text=markup.plot_text(f"input x ({ui})"), font=dict(size=p.axis))),
        yaxis=dict(axis, title=dict(text=markup.plot_text(f"peak rate ({ui}/s)"), font=dict(size=p.axis))),
        zaxis=dict(axis, title=dict(text=markup.plot_text(f"output z ({uo})"), font=dict(size=p.axis))),
        aspectmode="manual", aspectratio=dict(x=1.0, y=1.4, z=0.8),
        camera=dict(eye=dict(x=1.6, y=-1.7, z=0.9)))
    return _figure(traces, layout)


def table_markdown(rows: list[dict], columns: list[str], *, digits: int = 4) -> str:
    """A markdown table of ``rows`` (numbers rounded to ``digits`` significant figures); the
    column names and text cells (from a session's results) are shown as text."""
    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return "nan" if v != v else f"{v:.{digits}g}"
        return markup.text(v)

    head = ("| " + " | ".join(markup.text(c) for c in columns) + " |\n|" + "---|" * len(columns)
            + "\n")
    return head + "".join("| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |\n" for r in rows)


def _short_label(label: str) -> str:
    """``"x1: a1 = -0.3"`` -> ``"a1"``; ``"b1 = 0.3"`` -> ``"b1"``; ``"(1)"`` -> ``"(a1, b1)"``;
    ``"turn (minimum of the loading curve)"`` -> ``"turn"``."""
    text = label.split(":")[-1].split("=")[0].strip()
    if text.startswith("(") and text.endswith(")") and text[1:-1].isdigit():
        return f"(a{text[1:-1]}, b{text[1:-1]})"
    return text.split(" (")[0]


def _range(values: list[np.ndarray], pad: float = 0.08) -> list[float]:
    v = np.concatenate([np.asarray(a, float).ravel() for a in values if np.size(a)])
    lo, hi = float(np.min(v)), float(np.max(v))
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return [lo - pad * span, hi + pad * span]


POINTS_NAME = "marked points (hover for values)"
#: Names of the teaching grid's traces of point labels and of their leader lines (in no legend).
LABELS_NAME, LEADERS_NAME = "point labels", "point label leaders"
DIAGONAL = "y = x"


def _grid_names(f) -> list[str]:
    return [c.label for c in f.curves] + ([POINTS_NAME] if f.points else [])


def _fig_tag(title: str, k: int) -> str:
    """``"... (chapter Fig. 17)"`` -> ``"Fig. 17"``; else the cell's number."""
    m = re.search(r"Fig\.\s?(\d+)", title)
    return f"Fig. {m.group(1)}" if m else f"({k + 1})"


def _shared_name(f, k: int, label: str) -> str:
    """A curve's entry in the legend under the whole grid: its figure's tag and its label
    (the diagonal and the marked points are one entry for every cell)."""
    return label if label in (DIAGONAL, POINTS_NAME) else f"{_fig_tag(f.title, k)}: {label}"


def _grid_cells(figs) -> tuple[list[GridCell], list[str]]:
    cells = [GridCell(f.title, f.x_label, f.y_label, tuple(_grid_names(f))) for f in figs]
    shared: list[str] = []
    for k, f in enumerate(figs):
        for n in _grid_names(f):
            s = _shared_name(f, k, n)
            if s not in shared:
                shared.append(s)
    return cells, shared


#: Words for the colours of the teaching grid's curves (:data:`PALETTE`), for its caption.
COLOR_WORDS = dict(zip(PALETTE, ("blue", "orange", "green", "purple", "red", "teal", "brown", "pink",
                                 "olive", "slate"), strict=True))


def grid_key(figs, *, title: str) -> str:
    """Markdown naming the teaching grid's curves by colour, for the view's caption, when the
    grid on the current :class:`Page` has no legend (:func:`teaching_grid`); else empty. Names
    are shown as text (:func:`app.markup.text`)."""
    cells, shared_names = _grid_cells(figs)
    if _plan(tuple(cells), tuple(shared_names), title, current_page()).legend != "none":
        return ""
    parts = []
    for k, f in enumerate(figs):
        words = [("grey dashes" if c.label == DIAGONAL else COLOR_WORDS[PALETTE[j % len(PALETTE)]])
                 + f": {markup.text(c.label)}" for j, c in enumerate(f.curves)]
        if f.points:
            words.append(f"red dots: {POINTS_NAME}")
        parts.append(f"{markup.text(_fig_tag(f.title, k))}: " + "; ".join(words))
    return ("**Curves** (the window is too short for legends; hover a curve for its name): "
            + ". ".join(parts) + ".")


@functools.lru_cache(maxsize=16)
def _plan(cells: tuple[GridCell, ...], shared_names: tuple[str, ...], title: str, q: Page) -> GridPlan:
    """The teaching grid's plan (:func:`app.figure_page.grid_plan`) on page ``q``: kept for the
    same texts and page, since a slider step redraws the grid with the same plan, and the view
    asks for it twice (the figure and :func:`grid_key`)."""
    with page(q.width, q.height, q.scale, fit=q.fit):
        return grid_plan(list(cells), list(shared_names), lambda r: _title_px(title, r))


def _title_px(title: str, q: Page) -> float:
    with page(q.width, q.height, q.scale, fit=q.fit):
        return float(_layout(title)["margin"]["t"])


def teaching_grid(figs, *, title: str) -> Figure:
    """Chapter figures (``pihyst.ill_conditioned.Figure``: curves and labelled points) in a grid
    that fits the :class:`Page` (:func:`app.figure_page.grid_plan`): three columns on a wide page,
    two (or one) on a narrow one, each cell with its title above, its own legend below (or one
    legend under the whole grid when the page is short, each entry named by its figure) and its
    point labels placed apart (leader lines point to the markers). In presentation mode the text may
    shrink towards the workbench's size to fit. When even the smallest plan does not fit, the
    figure grows taller than the page (``layout.height`` says how tall); with no legend,
    :func:`grid_key` names the curves for the caption."""
    p = current_page()
    cells, shared_names = _grid_cells(figs)
    plan = _plan(tuple(cells), tuple(shared_names), title, p)
    with page(p.width, p.height, plan.page.scale, fit=p.fit):
        return _draw_grid(figs, title, plan, shared_names)


def _entry(plan: GridPlan, f, k: int, j: int, label: str, index: dict, shown: set) -> dict:
    """Legend name of entry ``j`` (``label``) of cell ``k``, wrapped as planned; under one legend
    for the grid also its group and whether it shows (once for each name); with no legend, the
    name for hover only."""
    if plan.legend == "cells":
        return dict(name="<br>".join(markup.plot_text(t) for t in plan.legends[k][j]))
    s = _shared_name(f, k, label)
    if plan.legend == "none":
        return dict(name=markup.plot_text(s), showlegend=False)
    first = s not in shown
    shown.add(s)
    return dict(name="<br>".join(markup.plot_text(t) for t in plan.shared_names[index[s]]),
                showlegend=first, legendgroup=s)


#: Axes whose room the layout plans (no margin pushed, automargin off) and whose tick labels it
#: spaces (:func:`_tick_count`): labels never turned and never hidden, so Plotly need not measure
#: each label on every redraw to turn or hide it (benchmarks/bench_plotly_figures.py).
_FLAT_TICKS = dict(automargin=False, tickangle=0, ticklabeloverflow="allow")


def _tick_count(length_px: float, per_label_px: float) -> int:
    """Most ticks on an axis ``length_px`` long whose labels each take ``per_label_px`` (Plotly
    rounds the tick step up, so it shows at most this many): 3 to 6."""
    return int(min(6, max(3, length_px // per_label_px)))


def _draw_grid(figs, title: str, plan: GridPlan, shared_names: list[str]) -> Figure:
    p = current_page()
    cols, left, cell_w, plot_h = plan.cols, plan.left, plan.cell_w, plan.plot_h
    bottom = 8.0 + (plan.legend_h if plan.legend == "bottom" else 0.0)
    height = plan.height
    total_w, total_h = p.width - left - 16 - plan.legend_w, height - plan.top - bottom
    axes, traces, annotations, legends = {}, [], [], {}
    index = {n: i for i, n in enumerate(shared_names)}
    shown: set[str] = set()
    y_px = 0.0
    for k, f in enumerate(figs):
        row, col = divmod(k, cols)
        if col == 0 and row:
            y_px += plan.above[row - 1] + plot_h + plan.below[row - 1]
        top_px = y_px + plan.above[row]
        x0_px = col * (cell_w + plan.gap_x)
        x_dom = [x0_px / total_w, min(1.0, (x0_px + cell_w) / total_w)]
        y_dom = [max(0.0, 1.0 - (top_px + plot_h) / total_h), 1.0 - top_px / total_h]
        n = "" if k == 0 else str(k + 1)
        xs = [c.x for c in f.curves] + [np.array([pt.x for pt in f.points])]
        ys = [c.y for c in f.curves] + [np.array([pt.y for pt in f.points])]
        xr, yr = _range(xs), _range(ys)
        x_ticks = _tick_count(cell_w, text_px("-0.25", p.tick) + p.tick)
        axes[f"xaxis{n}"] = dict(title=dict(text=list(plan.x_titles[k])), range=xr, domain=x_dom,
                                 anchor=f"y{n}", nticks=x_ticks, **_FLAT_TICKS)
        axes[f"yaxis{n}"] = dict(title=dict(text=list(plan.y_titles[k])), range=yr, domain=y_dom,
                                 anchor=f"x{n}", nticks=_tick_count(plot_h, 2.2 * p.tick), **_FLAT_TICKS)
        if plan.legend != "cells":
            legend = "legend"
        else:
            legend = "legend" if k == 0 else f"legend{k + 1}"
            legends[legend] = dict(
                orientation="v", x=x_dom[0], xanchor="left", xref="paper",
                y=1.0 - (top_px + plot_h + _xaxis_px(p, len(plan.x_titles[k])) + 4) / total_h,
                yanchor="top", font=dict(size=p.legend), bgcolor="rgba(255,255,255,0)", tracegroupgap=0)

        for j, c in enumerate(f.curves):
            is_diag = c.label == DIAGONAL
            color = FAINT if is_diag else PALETTE[j % len(PALETTE)]
            tr = _line(c.x, c.y, "", color, width=1.6, dash="dash" if is_diag else None,
                       xaxis=f"x{n}", yaxis=f"y{n}", legend=legend,
                       hovertemplate=f"{markup.plot_text(c.label)}<br>%{{x:.4g}}, "
                                     "%{y:.4g}<extra></extra>")
            tr.update(_entry(plan, f, k, j, c.label, index, shown))
            traces.append(tr)
        if f.points:
            _point_labels(f, n, legend, _entry(plan, f, k, len(f.curves), POINTS_NAME, index, shown),
                          (xr, yr), (cell_w, plot_h), traces)
        annotations.append(dict(text="<br>".join(f"<b>{markup.plot_text(s)}</b>" for s in plan.titles[k]),
                                x=(x0_px - left + 8) / total_w, xanchor="left", align="left",
                                y=y_dom[1] + (0.6 * p.tick + 4) / total_h, yanchor="bottom",
                                xref="paper", yref="paper", showarrow=False, font=dict(size=p.axis)))
    layout = _layout(title, **axes)
    layout.update(legends)
    if plan.legend == "bottom":
        layout["legend"] = _bottom_legend(p.legend)
    if plan.legend == "side":  # in the right margin, from the top of the plots down
        layout["legend"] = dict(orientation="v", x=1.0 + 12 / total_w, xanchor="left", xref="paper",
                                y=1.0, yanchor="top", yref="paper", font=dict(size=p.legend),
                                bgcolor="rgba(255,255,255,0)", tracegroupgap=0)
    layout["annotations"] = annotations
    # Every margin is the plan's: nothing may push one (a push redraws the whole figure).
    layout["margin"] = dict(l=left, r=16 + plan.legend_w, t=plan.top, b=bottom, autoexpand=False)
    layout["height"] = height
    layout["showlegend"] = plan.legend != "none"
    lines = layout["title"]["text"].count("<br>")  # the title's y for the figure's own height
    layout["title"]["y"] = 1.0 - (8 + lines * 0.85 * p.title) / height
    return _figure(traces, layout)


def _point_labels(f, n: str, legend: str, entry: dict, ranges, area, traces: list) -> None:
    """The marked points of teaching figure ``f`` (subplot ``n``) as a marker trace, and their
    labels placed apart (coincident points share a label, long labels wrap) as a text trace
    with a trace of leader lines from each point to its label's edge.

    The labels are a trace rather than arrow annotations because Plotly measures every
    annotation's text box on each redraw (a forced style-and-layout update of the whole page
    per annotation: about 200 per slider step for the grid's 16 labels), while a trace's texts
    are placed without measuring them (benchmarks/bench_plotly_figures.py); the grid's only
    annotations are the cells' titles."""
    p = current_page()
    (xr, yr), (area_w, area_h) = ranges, area
    px = np.array([pt.x for pt in f.points], float)
    py = np.array([pt.y for pt in f.points], float)
    pix_x = (px - xr[0]) / (xr[1] - xr[0]) * area_w
    pix_y = (yr[1] - py) / (yr[1] - yr[0]) * area_h
    traces.append(dict(type="scatter", x=px.astype(np.float32), y=py.astype(np.float32), mode="markers",
                       **entry, hovertext=[markup.plot_text(pt.label) for pt in f.points],
                       hoverinfo="text", xaxis=f"x{n}", yaxis=f"y{n}", legend=legend,
                       marker=dict(color=BAD, size=7)))
    keep, texts = _merge_coincident(pix_x, pix_y, [_short_label(pt.label) for pt in f.points])
    texts = ["<br>".join(markup.plot_text(s) for s in wrap(t, 0.45 * area_w, p.label)) for t in texts]
    per_x, per_y = (xr[1] - xr[0]) / area_w, (yr[1] - yr[0]) / area_h  # data units per pixel
    at_x, at_y, shown, lead_x, lead_y = [], [], [], [], []
    for offset, t, x0, y0 in zip(place_labels(pix_x[keep], pix_y[keep], texts, (area_w, area_h),
                                              size=p.label),
                                 texts, px[keep], py[keep], strict=True):
        if offset is None:
            continue
        dx, dy = offset  # the label's centre, px right of and below the point
        at_x.append(x0 + dx * per_x)
        at_y.append(y0 - dy * per_y)
        shown.append(t)
        w, h = _label_size(t, p.label)
        # The leader line runs from the point to where it meets the label's box (less 2 px).
        reach = 1.0 - min(w / 2 / max(abs(dx), 1e-9), h / 2 / max(abs(dy), 1e-9))
        reach = max(reach - 2.0 / max(float(np.hypot(dx, dy)), 1e-9), 0.0)
        lead_x += [x0, x0 + reach * dx * per_x, np.nan]
        lead_y += [y0, y0 - reach * dy * per_y, np.nan]
    if not shown:
        return
    traces.append(dict(type="scatter", mode="lines", x=np.array(lead_x, np.float32),
                       y=np.array(lead_y, np.float32), xaxis=f"x{n}", yaxis=f"y{n}", legend=legend,
                       line=dict(color=BAD, width=0.8), hoverinfo="skip", showlegend=False,
                       name=LEADERS_NAME))
    traces.append(dict(type="scatter", mode="text", x=np.array(at_x, np.float32),
                       y=np.array(at_y, np.float32), text=shown, textposition="middle center",
                       textfont=dict(color=BAD, size=p.label), xaxis=f"x{n}", yaxis=f"y{n}",
                       legend=legend, hoverinfo="skip", showlegend=False, cliponaxis=False,
                       name=LABELS_NAME))


def rate(rates, slopes, intercepts, coefficients, r2, *, current=None) -> Figure:
    """Identified slopes ``W_hi`` against rate with their straight lines (chapter Fig. 11)."""
    rates = np.asarray(rates, dtype=float)
    slopes = np.asarray(slopes, dtype=float)
    layout = _layout("Slopes against actuation rate (chapter Fig. 11)",
                     xaxis=dict(title="rate v (um/s)"), yaxis=dict(title="slope W_hi"))
    layout["legend"] = dict(orientation="v", x=1.01, y=1.0, font=dict(size=10))
    v = np.array([0.0, float(rates.max())])
    traces = []
    for i in range(slopes.shape[1]):
        c = PALETTE[i % len(PALETTE)]
        traces.append(dict(type="scatter", x=rates, y=slopes[:, i], mode="markers", marker=dict(color=c),
                                 name=f"W_h{i} (R^2 {r2[i]:.3f})", legendgroup=str(i)))
        traces.append(dict(type="scatter", x=v, y=intercepts[i] + coefficients[i] * v, mode="lines",
                                 line=dict(color=c), showlegend=False, legendgroup=str(i)))
        if current is not None:
            traces.append(dict(type="scatter", x=current[0], y=current[1][:, i], mode="lines",
                                     line=dict(color=c, dash="dash", width=1.0),
                                     showlegend=False, legendgroup=str(i)))
    return _figure(traces, layout)


def house(spec: dict) -> Figure:
    """A figure pihyst laid out as Plotly's figure dict (:func:`pihyst.experiments.tracking_figure_dict`)
    in the workbench's presentation: its title and axes in the house layout, its texts escaped
    (:func:`app.markup.plot_text`: the traces' names may be names from a session), its line
    traces decimated and sent as float32 like the workbench's own figures."""
    source = spec.get("layout", {})
    title = source.get("title") or {}
    axes = {k: dict(v) for k, v in source.items() if k.startswith(("xaxis", "yaxis"))}
    layout = _layout(title.get("text", "") if isinstance(title, dict) else str(title), **axes)
    traces = []
    for tr in spec.get("data", []):
        tr = dict(tr)
        if tr.get("mode") == "lines":
            tr["x"], tr["y"] = decimate(tr["x"], tr["y"])
        if "name" in tr:
            tr["name"] = markup.plot_text(tr["name"])
        traces.append(tr)
    return _figure(traces, layout)
