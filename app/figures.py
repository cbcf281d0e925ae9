"""Plotly figures of the workbench: plain arrays in, a ``go.Figure`` out.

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

import numpy as np
import plotly.graph_objects as go

from . import decimate as decimation
from . import markup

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
    zeroline=False, automargin=True,
)


def decimate(*arrays: np.ndarray, n: int = MAX_POINTS) -> list[np.ndarray]:
    """The same samples of each array, at most about ``n`` points, as float32: the first two
    arrays are a trace ``(x, y)`` whose extremes are kept (:func:`app.decimate.indices`, the
    smallest and largest values of each run of samples), so peaks survive the decimation."""
    idx = decimation.indices(arrays[0], arrays[1 % len(arrays)], n)
    return [np.asarray(a, dtype=np.float32)[idx] for a in arrays]


def _layout(title: str, **axes) -> dict:
    out = dict(
        title=dict(text=markup.plot_text(title), x=0.01, xanchor="left", font=dict(size=14)),
        margin=dict(l=60, r=16, t=40, b=44),
        paper_bgcolor="white", plot_bgcolor="white",
        font=dict(family="Inter, Helvetica, Arial, sans-serif", size=12, color="#222"),
        legend=dict(orientation="h", x=0.0, y=-0.14, yanchor="top", font=dict(size=11)),
        hovermode="closest", uirevision="keep",
    )
    for name, spec in axes.items():
        spec = {**_AXIS, **spec}
        if isinstance(spec.get("title"), str):  # plotly.js wants {"text": ...}
            spec["title"] = {"text": spec["title"]}
        if isinstance(spec.get("title"), dict):
            spec["title"] = {**spec["title"], "text": markup.plot_text(spec["title"]["text"])}
        out[name] = spec
    return out


def _line(x, y, name, color, *, width=2.0, dash=None, xaxis="x", yaxis="y", **kw) -> dict:
    x, y = decimate(x, y)
    return dict(type="scatter",
        x=x, y=y, name=markup.plot_text(name), mode="lines", xaxis=xaxis, yaxis=yaxis,
        line=dict(color=color, width=width, dash=dash), **kw,
    )


def _figure(traces: list[dict], layout: dict) -> go.Figure:
    """A figure from plain trace and layout dicts, not validated by plotly.py: validation is
    most of the cost of building a figure, the browser's Plotly checks the same JSON anyway,
    and the unit tests exercise every figure."""
    return go.Figure(data=traces, layout=layout, _validate=False)


def message(title: str, text: str) -> go.Figure:
    """An empty figure carrying a message (a view with nothing to draw yet)."""
    layout = _layout(title, xaxis=dict(visible=False), yaxis=dict(visible=False))
    layout["annotations"] = [dict(text=markup.plot_text(text), x=0.5, y=0.5, xref="paper", yref="paper",
                                  showarrow=False, font=dict(size=13, color="#555"))]
    return _figure([], layout)


def residual_range(residual, start: int) -> list[float]:
    """The residual axis range: the residuals from the first scored sample ``start`` on (the
    skipped start-up spike left off scale), padded by 5 % of their span."""
    r = np.asarray(residual, dtype=float)[max(0, min(int(start), len(residual) - 1)):]
    lo, hi = float(np.min(r)), float(np.max(r))
    pad = 0.05 * (hi - lo) or 0.05 * max(abs(hi), 1e-12)
    return [lo - pad, hi + pad]


def loop(x, z, *, units: tuple[str, str], t=None, data=None, title="Hysteresis loop",
         scored_from: int = 0) -> go.Figure:
    """The model's loop ``z(x)``; with ``data = (x, z, fitted, t)`` the measured loop drawn over
    the model's, and the residual ``fitted - z`` against time below it, its axis scaled to the
    scored samples (from ``scored_from`` on, as the score under the plot)."""
    ui, uo = units
    traces = []
    if data is None:
        layout = _layout(title, xaxis=dict(title=f"input x ({ui})"),
                         yaxis=dict(title=f"output z ({uo})"))
        traces.append(_line(x, z, "model", MODEL))
        return _figure(traces, layout)
    dx, dz, fitted, dtime = data
    residual = np.asarray(fitted) - np.asarray(dz)
    layout = _layout(
        title,
        xaxis=dict(title=f"input x ({ui})", anchor="y"),
        yaxis=dict(title=f"output z ({uo})", domain=[0.36, 1.0]),
        xaxis2=dict(title="time (s)", anchor="y2"),
        yaxis2=dict(title=f"residual ({uo})", domain=[0.0, 0.2],
                    range=residual_range(residual, scored_from)),
    )
    # The model first and the measured loop on top, thinner and darker, so both stay visible.
    traces.append(_line(dx, fitted, "model on measured input", MODEL, width=2.2, opacity=0.75))
    traces.append(_line(dx, dz, "measured", "#333333", width=1.0))
    traces.append(_line(dtime, residual, "residual (model - measured)",
                        BAD, width=1.0, xaxis="x2", yaxis="y2"))
    return _figure(traces, layout)


def loading(u, phi, thresholds, slopes, bad, *, units: tuple[str, str]) -> go.Figure:
    """Loading curve ``phi`` (eq. 5) over the play thresholds, with the slopes ``W_hi`` (eq. 6)
    as bars; the intervals and bars of non-positive slopes in red."""
    ui, uo = units
    n = len(thresholds)
    layout = _layout(
        "Initial loading curve and its slopes",
        xaxis=dict(title=f"input x - x_offset ({ui})", anchor="y"),
        yaxis=dict(title=f"phi ({uo})", domain=[0.42, 1.0]),
        xaxis2=dict(title="operator i", anchor="y2", tickmode="array",
                    tickvals=list(range(n)), ticktext=[str(i) for i in range(n)]),
        yaxis2=dict(title="W_hi", domain=[0.0, 0.28], zeroline=True, zerolinecolor="#444"),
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


def inverse(x, z, t, zd, runs: list[dict], *, units: tuple[str, str]) -> go.Figure:
    """Left: the forward loop, each inverse drawn as (desired, input) and y = x. Right, top:
    the model's output driven by each inverse against the desired ``z_d``; bottom: the errors.

    ``runs`` are dicts ``{"key", "label", "x", "output"}`` (``key`` picks the colour)."""
    ui, uo = units
    arrays = [x, z, zd] + [r["x"] for r in runs]
    lo = float(min(np.min(a) for a in arrays))
    hi = float(max(np.max(a) for a in arrays))
    layout = _layout(
        "Inverses on one desired trajectory: input against desired, output and error",
        xaxis=dict(title=f"input ({ui}) / desired output ({uo})", domain=[0.0, 0.40], anchor="y"),
        yaxis=dict(title=f"output ({uo}) / input ({ui})", scaleanchor="x", scaleratio=1.0,
                   domain=[0.0, 1.0]),
        xaxis2=dict(title="", domain=[0.52, 1.0], anchor="y2", matches="x3", showticklabels=False),
        yaxis2=dict(title=f"output ({uo})", domain=[0.42, 1.0], anchor="x2"),
        xaxis3=dict(title="time (s)", domain=[0.52, 1.0], anchor="y3"),
        yaxis3=dict(title=f"error ({uo})", domain=[0.0, 0.32], anchor="x3", zeroline=True,
                    zerolinecolor="#bbb"),
    )
    layout["legend"] = dict(orientation="h", x=0.0, y=-0.16, yanchor="top", font=dict(size=11))
    layout["margin"] = dict(l=60, r=16, t=40, b=70)
    traces = [
        dict(type="scatter", x=[lo, hi], y=[lo, hi], mode="lines", name="y = x",
             line=dict(color=FAINT, dash="dash", width=1.2)),
        _line(x, z, "forward model (input -> output)", MODEL),
        _line(t, zd, "desired z_d", "#222", width=2.6, dash="dot", xaxis="x2", yaxis="y2"),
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


def rate_stack_segments(loops: list[tuple[float, np.ndarray, np.ndarray]], *,
                        scale: tuple[float, float, float]) -> np.ndarray:
    """Line segments ``(N, 2, 3)`` of loops placed at height ``rate`` in 3D: (x, rate, z)."""
    segs = []
    sx, sr, sz = scale
    for rate, x, z in loops:
        x, z = decimate(x, z, n=600)
        p = np.stack([x * sx, np.full_like(x, rate * sr), z * sz], axis=1)
        segs.append(np.stack([p[:-1], p[1:]], axis=1))
    return np.concatenate(segs, axis=0) if segs else np.zeros((0, 2, 3), np.float32)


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


#: The size the teaching grid is laid out for (the plot panel's width and TALL aspect).
GRID_SIZE_PX = (900.0, 1035.0)
_GRID_MARGIN = dict(l=64, r=16, t=64, b=24)
_LABEL_FONT = 10
_CHAR_PX = 7.0  # mean width of a character of the label font
_OFFSETS = [(dx, dy) for r in (22, 36, 52) for dx, dy in
            ((r, -r), (-r, -r), (r, r), (-r, r), (0, -r), (0, r), (r * 1.4, 0), (-r * 1.4, 0))]


def _boxes_overlap(a, b, pad: float = 3.0) -> bool:
    return not (a[2] + pad <= b[0] or b[2] + pad <= a[0] or a[3] + pad <= b[1] or b[3] + pad <= a[1])


def place_labels(px: np.ndarray, py: np.ndarray, texts: list[str], area: tuple[float, float]) -> list:
    """Offsets ``(ax, ay)`` in pixels of each point's label so that no two labels, and no label
    and a marker, overlap, and every label stays inside the plot ``area = (width, height)``
    (points in pixels from the top left). Greedy: each label takes the first free candidate of
    eight directions at three distances; a point without one gets the farthest-apart candidate."""
    w_area, h_area = area
    markers = [(x - 5, y - 5, x + 5, y + 5) for x, y in zip(px, py, strict=True)]
    placed, out = [], []
    for x, y, t in zip(px, py, texts, strict=True):
        w, h = len(t) * _CHAR_PX + 4, _LABEL_FONT + 6
        best, best_score = None, -np.inf
        for dx, dy in _OFFSETS:
            cx, cy = x + dx, y + dy
            box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            inside = box[0] >= 0 and box[1] >= 0 and box[2] <= w_area and box[3] <= h_area
            clashes = sum(_boxes_overlap(box, o) for o in placed + markers)
            score = -clashes * 10 - (0 if inside else 100) - 0.01 * (abs(dx) + abs(dy))
            if score > best_score:
                best, best_score = (dx, dy, box), score
            if inside and not clashes:
                break
        placed.append(best[2])
        out.append((best[0], best[1]))
    return out


def _merge_coincident(px, py, texts, tol_px: float = 6.0) -> tuple[list[int], list[str]]:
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


def _range(values: list[np.ndarray], pad: float = 0.08) -> list[float]:
    v = np.concatenate([np.asarray(a, float).ravel() for a in values if np.size(a)])
    lo, hi = float(np.min(v)), float(np.max(v))
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return [lo - pad * span, hi + pad * span]


def teaching_grid(figs, *, title: str, size_px: tuple[float, float] = GRID_SIZE_PX) -> go.Figure:
    """Chapter figures (``pihyst.ill_conditioned.Figure``: curves and labelled points) in a 2-column
    grid, each with its own legend below it and its point labels placed apart (arrows point
    to the markers)."""
    rows = (len(figs) + 1) // 2
    W, H = size_px
    plot_w = W - _GRID_MARGIN["l"] - _GRID_MARGIN["r"]
    plot_h = H - _GRID_MARGIN["t"] - _GRID_MARGIN["b"]
    n_legend = max([len(f.curves) + (1 if f.points else 0) for f in figs] + [1])
    gap = (44 + 18 * n_legend + 34) / plot_h if rows > 1 else 0.0  # ticks + title, legend, next title
    height = (1.0 - gap * (rows - 1) - (44 + 18 * n_legend) / plot_h) / rows
    col_domain = ([0.0, 0.44], [0.56, 1.0])
    axes, traces, annotations, layout_legends = {}, [], [], {}
    for k, f in enumerate(figs):
        row, col = divmod(k, 2)
        n = "" if k == 0 else str(k + 1)
        top = 1.0 - row * (height + gap)
        y_dom = [max(top - height, 0.0), min(top, 1.0)]
        xs = [c.x for c in f.curves] + [np.array([p.x for p in f.points])]
        ys = [c.y for c in f.curves] + [np.array([p.y for p in f.points])]
        xr, yr = _range(xs), _range(ys)
        axes[f"xaxis{n}"] = dict(title=dict(text=f.x_label, font=dict(size=11)), range=xr,
                                 domain=col_domain[col], anchor=f"y{n}")
        axes[f"yaxis{n}"] = dict(title=dict(text=f.y_label, font=dict(size=11)), range=yr,
                                 domain=y_dom, anchor=f"x{n}")
        legend = "legend" if k == 0 else f"legend{k + 1}"
        layout_legends[legend] = dict(
            orientation="v", x=col_domain[col][0], xanchor="left", y=y_dom[0] - 44 / plot_h,
            yanchor="top", font=dict(size=10), bgcolor="rgba(255,255,255,0)", tracegroupgap=0)
        for j, c in enumerate(f.curves):
            is_diag = c.label == "y = x"
            color = FAINT if is_diag else PALETTE[j % len(PALETTE)]
            traces.append(_line(c.x, c.y, c.label, color, width=1.6, dash="dash" if is_diag else None,
                                xaxis=f"x{n}", yaxis=f"y{n}", legend=legend,
                                hovertemplate=f"{markup.plot_text(c.label)}<br>%{{x:.4g}}, "
                                              "%{y:.4g}<extra></extra>"))
        if f.points:
            px = np.array([p.x for p in f.points], float)
            py = np.array([p.y for p in f.points], float)
            texts = [_short_label(p.label) for p in f.points]
            area_w = plot_w * (col_domain[col][1] - col_domain[col][0])
            area_h = plot_h * height
            pix_x = (px - xr[0]) / (xr[1] - xr[0]) * area_w
            pix_y = (yr[1] - py) / (yr[1] - yr[0]) * area_h
            traces.append(dict(type="scatter", x=px.astype(np.float32), y=py.astype(np.float32),
                               mode="markers", name="marked points (hover for values)",
                               hovertext=[markup.plot_text(p.label) for p in f.points], hoverinfo="text",
                               xaxis=f"x{n}", yaxis=f"y{n}", legend=legend,
                               marker=dict(color=BAD, size=7)))
            keep, texts = _merge_coincident(pix_x, pix_y, texts)
            for (ax, ay), t, x0, y0 in zip(place_labels(pix_x[keep], pix_y[keep], texts,
                                                        (area_w, area_h)),
                                           texts, px[keep], py[keep], strict=True):
                annotations.append(dict(x=float(x0), y=float(y0), xref=f"x{n}", yref=f"y{n}",
                                        text=markup.plot_text(t), showarrow=True, arrowhead=0, arrowwidth=0.8,
                                        arrowcolor=BAD, ax=float(ax), ay=float(ay),
                                        font=dict(color=BAD, size=_LABEL_FONT)))
        annotations.append(dict(text=f"<b>{markup.plot_text(f.title)}</b>", x=col_domain[col][0],
                                xanchor="left",
                                y=y_dom[1] + 6 / plot_h, yanchor="bottom", xref="paper",
                                yref="paper", showarrow=False, font=dict(size=11)))
    layout = _layout(title, **axes)
    layout.update(layout_legends)
    layout["annotations"] = annotations
    layout["margin"] = dict(_GRID_MARGIN)
    layout["title"]["y"] = 1.0 - 14 / H
    layout["title"]["yanchor"] = "top"
    return _figure(traces, layout)


def rate(rates, slopes, intercepts, coefficients, r2, *, current=None) -> go.Figure:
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


def house(spec: dict) -> go.Figure:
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
