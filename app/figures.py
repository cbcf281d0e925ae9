"""Plotly figures of the workbench: plain arrays in, a ``go.Figure`` out.

Nothing here computes a model quantity; the arrays come from ``pihyst`` calls made in
:mod:`app.views`. Figures are laid out by hand (axis domains instead of
``make_subplots``, no named template) because building them is on the slider-to-screen
path; traces are decimated and sent as float32.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go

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
    """Every k-th sample of each array (same k), at most about ``n`` points, as float32.

    The last sample is kept so a trace ends where the signal ends.
    """
    size = len(arrays[0])
    step = max(1, int(np.ceil(size / n)))
    idx = np.arange(0, size, step)
    if size and idx[-1] != size - 1:
        idx = np.append(idx, size - 1)
    return [np.asarray(a, dtype=np.float32)[idx] for a in arrays]


def _layout(title: str, **axes) -> dict:
    out = dict(
        title=dict(text=title, x=0.01, xanchor="left", font=dict(size=14)),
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
        out[name] = spec
    return out


def _line(x, y, name, color, *, width=2.0, dash=None, xaxis="x", yaxis="y", **kw) -> dict:
    x, y = decimate(x, y)
    return dict(type="scatter",
        x=x, y=y, name=name, mode="lines", xaxis=xaxis, yaxis=yaxis,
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
    layout["annotations"] = [dict(text=text, x=0.5, y=0.5, xref="paper", yref="paper",
                                  showarrow=False, font=dict(size=13, color="#555"))]
    return _figure([], layout)


def loop(x, z, *, units: tuple[str, str], t=None, data=None, title="Hysteresis loop") -> go.Figure:
    """The model's loop ``z(x)``; with ``data = (x, z, fitted, t)`` the measured loop and the
    residual ``fitted - z`` against time below it."""
    ui, uo = units
    traces = []
    if data is None:
        layout = _layout(title, xaxis=dict(title=f"input x ({ui})"),
                         yaxis=dict(title=f"output z ({uo})"))
        traces.append(_line(x, z, "model", MODEL))
        return _figure(traces, layout)
    dx, dz, fitted, dtime = data
    layout = _layout(
        title,
        xaxis=dict(title=f"input x ({ui})", anchor="y"),
        yaxis=dict(title=f"output z ({uo})", domain=[0.36, 1.0]),
        xaxis2=dict(title="time (s)", anchor="y2"),
        yaxis2=dict(title=f"residual ({uo})", domain=[0.0, 0.2]),
    )
    traces.append(_line(dx, dz, "measured", MEASURED, width=1.2))
    traces.append(_line(dx, fitted, "model on measured input", MODEL))
    traces.append(_line(dtime, np.asarray(fitted) - np.asarray(dz), "residual (model - measured)",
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


def inverse(x, z, zd, x_inv, t, compensated, *, units: tuple[str, str], forced: bool) -> go.Figure:
    """Left: the forward curve, the inverse ``x = Gamma^-1(z)`` drawn as (z, x), and y = x.
    Right: the compensated response ``Gamma[Gamma^-1[z_d]]`` against the desired ``z_d``."""
    ui, uo = units
    lo = float(min(np.min(x), np.min(z), np.min(x_inv), np.min(zd)))
    hi = float(max(np.max(x), np.max(z), np.max(x_inv), np.max(zd)))
    label = "eq. 13 'inverse' (forced, not an inverse)" if forced else "inverse (eq. 12-13)"
    layout = _layout(
        "Inverse reflected across y = x, and the compensated response",
        xaxis=dict(title=f"input ({ui}) / desired ({uo})", domain=[0.0, 0.46], anchor="y"),
        yaxis=dict(title="output", scaleanchor="x", scaleratio=1.0),
        xaxis2=dict(title="time (s)", domain=[0.56, 1.0], anchor="y2"),
        yaxis2=dict(title=f"output ({uo})", anchor="x2"),
    )
    traces = [
        dict(type="scatter", x=[lo, hi], y=[lo, hi], mode="lines", name="y = x",
                   line=dict(color=FAINT, dash="dash", width=1.2)),
        _line(x, z, "forward model", MODEL),
        _line(zd, x_inv, label, BAD if forced else INVERSE),
        _line(t, zd, "desired z_d", FAINT, width=3.0, xaxis="x2", yaxis="y2"),
        _line(t, compensated, "forward of inverse", BAD if forced else GOOD, xaxis="x2",
              yaxis="y2"),
    ]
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
    """A markdown table of ``rows`` (numbers rounded to ``digits`` significant figures)."""
    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return "nan" if v != v else f"{v:.{digits}g}"
        return str(v)

    head = "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |\n" for r in rows)


def _short_label(label: str) -> str:
    """``"x1: a1 = -0.3"`` -> ``"a1"``; ``"b1 = 0.3"`` -> ``"b1"``; ``"(1)"`` -> ``"(a1, b1)"``."""
    text = label.split(":")[-1].split("=")[0].strip()
    if text.startswith("(") and text.endswith(")") and text[1:-1].isdigit():
        return f"(a{text[1:-1]}, b{text[1:-1]})"
    return text


def teaching_grid(figs) -> go.Figure:
    """Chapter figures (``pihyst.teaching.Figure``: curves and labelled points) in a 2-column grid."""
    rows = (len(figs) + 1) // 2
    gap = 0.085 if rows > 1 else 0.0
    height = (1.0 - gap * (rows - 1)) / rows
    axes, traces = {}, []
    for k, f in enumerate(figs):
        row, col = divmod(k, 2)
        n = "" if k == 0 else str(k + 1)
        top = 1.0 - row * (height + gap)
        axes[f"xaxis{n}"] = dict(title=dict(text=f.x_label, font=dict(size=11)),
                                 domain=[0.0, 0.45] if col == 0 else [0.55, 1.0], anchor=f"y{n}")
        axes[f"yaxis{n}"] = dict(title=dict(text=f.y_label, font=dict(size=11)),
                                 domain=[max(top - height, 0.0), min(top, 1.0)], anchor=f"x{n}")
        for j, c in enumerate(f.curves):
            color = FAINT if c.label == "y = x" else PALETTE[j % len(PALETTE)]
            traces.append(_line(c.x, c.y, c.label, color, width=1.6,
                                dash="dash" if c.label == "y = x" else None,
                                xaxis=f"x{n}", yaxis=f"y{n}", showlegend=False,
                                hovertemplate=f"{c.label}<br>%{{x:.4g}}, %{{y:.4g}}<extra></extra>"))
        if f.points:
            traces.append(dict(type="scatter",
                x=np.array([p.x for p in f.points], np.float32),
                y=np.array([p.y for p in f.points], np.float32), mode="markers+text",
                text=[_short_label(p.label) for p in f.points], hovertext=[p.label for p in f.points],
                hoverinfo="text", textposition="top left", xaxis=f"x{n}", yaxis=f"y{n}",
                marker=dict(color=BAD, size=7), textfont=dict(color=BAD, size=10),
                showlegend=False))
    layout = _layout("Ill-conditioned hysteresis and the singularity-free domain "
                     "(chapter Fig. 16, 17, 18, 20, 21, 22)", **axes)
    layout["annotations"] = [
        dict(text=f"<b>{f.title}</b>", x=0.0 if k % 2 == 0 else 0.55, xanchor="left",
             y=1.0 - (k // 2) * (height + gap) + 0.005, yanchor="bottom", xref="paper",
             yref="paper", showarrow=False, font=dict(size=11))
        for k, f in enumerate(figs)]
    layout["margin"] = dict(l=60, r=16, t=56, b=44)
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


def tracking(signal: str, traces: dict) -> go.Figure:
    """Desired and measured trajectories (top) and errors (bottom) per controller."""
    layout = _layout(
        f"Tracking: {signal}",
        xaxis=dict(title="", anchor="y", matches="x2", showticklabels=False),
        yaxis=dict(title="displacement (um)", domain=[0.4, 1.0]),
        xaxis2=dict(title="time in the scored window (s)", anchor="y2"),
        yaxis2=dict(title="error (um)", domain=[0.0, 0.32]),
    )
    out, first = [], True
    for k, (label, tr) in enumerate(sorted(traces.items())):
        if first:
            out.append(_line(tr["t"], tr["desired"], "desired", "#222", width=2.5))
            first = False
        c = PALETTE[(k + 1) % len(PALETTE)]
        out.append(_line(tr["t"], tr["measured"], label, c, width=1.2, legendgroup=label))
        out.append(_line(tr["t"], np.asarray(tr["measured"]) - np.asarray(tr["desired"]), label,
                         c, width=1.0, xaxis="x2", yaxis="y2", legendgroup=label,
                         showlegend=False))
    return _figure(out, layout)
