"""How figures reach the browser: only what the eye can see.

A Plotly update in viser resends the whole figure as JSON and the browser redraws it, so the
bytes and the points of a figure are the cost of every slider step. :func:`lighten` drops the
points of each line trace that lie within a fraction of a pixel of the polyline through the
points kept (Ramer-Douglas-Peucker in screen pixels, per axis pair), which turns a smooth
1200-point loop into a few hundred points drawn identically at the figure's size. Markers,
bars and short traces are sent as they are. Nothing here changes a value: kept points are the
view's own samples.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import numpy as np
import plotly.graph_objects as go

TOLERANCE_PX = 0.3
MIN_POINTS = 64
PLOT_WIDTH_PX = 860.0
MAX_LEVELS = 12


def simplify(x: np.ndarray, y: np.ndarray, tol_x: float, tol_y: float) -> np.ndarray:
    """Indices of the points of the polyline ``(x, y)`` to keep so that no dropped point lies
    farther than one tolerance (``tol_x`` in x units, ``tol_y`` in y units) from the polyline
    through the kept ones; the first and last points are always kept, and so are non-finite
    points and their neighbours (they break a Plotly line).

    Ramer-Douglas-Peucker, split level by level: every pass measures all dropped points
    against their current segment at once and splits each segment at its farthest point.
    After ``MAX_LEVELS`` passes (noisy data, where little can be dropped) the segments still
    too coarse keep all their points.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n <= 2 or not (tol_x > 0 and tol_y > 0):
        return np.arange(n)
    u, v = x / tol_x, y / tol_y
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    bad = ~(np.isfinite(u) & np.isfinite(v))
    if bad.any():
        keep |= bad | np.roll(bad, 1) | np.roll(bad, -1)
        u, v = np.where(bad, 0.0, u), np.where(bad, 0.0, v)
    pts = np.arange(n)
    for level in range(MAX_LEVELS + 1):
        k = np.flatnonzero(keep)
        seg = np.searchsorted(k, pts, side="right") - 1
        seg[-1] = seg[-2] if n > 1 else 0
        a, b = k[seg], k[np.minimum(seg + 1, k.size - 1)]
        du, dv = u[b] - u[a], v[b] - v[a]
        pu, pv = u - u[a], v - v[a]
        l2 = du * du + dv * dv
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(l2 > 0, np.clip((pu * du + pv * dv) / np.where(l2 > 0, l2, 1.0), 0, 1), 0)
        d = np.hypot(pu - t * du, pv - t * dv)
        d[keep] = -1.0
        far = np.maximum.reduceat(d, k[:-1])
        split = far > 1.0
        if not split.any():
            return k
        if level == MAX_LEVELS:  # a noisy trace: keep every point of the segments not yet fine
            keep |= split[np.minimum(seg, far.size - 1)]
            return np.flatnonzero(keep)
        cand = np.flatnonzero((d > 1.0) & (d == far[np.minimum(seg, far.size - 1)]))
        _, first = np.unique(seg[cand], return_index=True)
        keep[cand[first]] = True


def _axis_px(layout: dict, name: str, length_px: float) -> float:
    """Pixels spanned by axis ``name`` (``xaxis``, ``yaxis2``...) given the plot area's size."""
    dom = (layout.get(name) or {}).get("domain") or [0.0, 1.0]
    return max((float(dom[1]) - float(dom[0])) * length_px, 1.0)


def _axis_name(ref: str | None, letter: str) -> str:
    ref = ref or letter
    return f"{letter}axis{ref[1:]}"


def _encoded(a: np.ndarray):
    """A NumPy array as Plotly.js reads it: numbers base64-encoded (float64 sent as float32,
    64-bit integers as int32 when they fit, booleans as uint8), anything else as a list."""
    if a.dtype.kind == "f":
        a = a.astype(np.float32, copy=False)
    elif a.dtype.kind in "iu" and a.dtype.itemsize == 8:  # Plotly.js has no 64-bit integers
        small = a.size == 0 or (a.min() >= -2**31 and a.max() < 2**31)
        a = a.astype(np.int32) if small else a.astype(np.float64)
    elif a.dtype.kind == "b":
        a = a.astype(np.uint8)
    elif a.dtype.kind not in "iu":
        return a.tolist()
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str.lstrip("<|="), "bdata": base64.b64encode(a.tobytes()).decode("ascii")}


def _default(o):
    if isinstance(o, np.ndarray):
        return _encoded(o)
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"cannot send {type(o).__name__} in a figure")


class Figure:
    """A workbench figure as the plain Plotly dicts it was built from (:mod:`app.figures`).

    Building a ``plotly.graph_objects.Figure`` costs more than the view that computes the
    arrays (plotly.py wraps every trace and layout key in objects, even unvalidated), and the
    browser's Plotly reads the same JSON, so the plot panel sends the dicts as they are
    (:func:`lighten`). Anything else asked of the figure (``fig.data``, ``fig.layout.title``,
    ``update_layout``, ``to_json``...) goes to a ``go.Figure`` built from the dicts on first use
    (:attr:`plotly`); from then on that figure, with any change made to it, is what
    :func:`lighten` sends. The document sent is the same either way (tests/test_app_figure_dicts.py).
    """

    __slots__ = ("_plotly", "layout_dict", "traces")

    def __init__(self, traces: list[dict], layout: dict):
        self.traces = traces
        self.layout_dict = layout
        self._plotly: go.Figure | None = None

    @property
    def plotly(self) -> go.Figure:
        """The figure as plotly.py's ``go.Figure`` (built once, not validated)."""
        if self._plotly is None:
            self._plotly = go.Figure(data=self.traces, layout=self.layout_dict, _validate=False)
        return self._plotly

    @property
    def height(self) -> float | None:
        """The figure's ``layout.height`` (px), if it sets one."""
        if self._plotly is not None:
            return self._plotly.layout.height
        return self.layout_dict.get("height")

    def parts(self) -> tuple[list[dict], dict]:
        """Copies of the traces and the layout (its plotly.py template left out) to send."""
        if self._plotly is not None:
            return figure_parts(self._plotly)
        return ([dict(t) for t in self.traces],
                {k: v for k, v in self.layout_dict.items() if k != "template"})

    def to_json(self) -> str:
        return self.plotly.to_json()

    def __getattr__(self, name: str):
        # Only what plotly.py's figure has; never this class's own slots (not yet set while an
        # instance is copied or unpickled) nor Python's special names.
        if name.startswith("__") or name in Figure.__slots__:
            raise AttributeError(name)
        return getattr(self.plotly, name)


def figure_parts(fig) -> tuple[list[dict], dict]:
    """Copies of the trace dicts and the layout dict of ``fig`` (a :class:`Figure` or a
    ``go.Figure``, read from plotly.py's own property dicts: arrays unconverted), without the
    default plotly.py template (which the workbench's figures override)."""
    if isinstance(fig, Figure):
        return fig.parts()
    return [dict(t) for t in fig._data], {k: v for k, v in fig._layout.items() if k != "template"}


def figure_height(fig) -> float | None:
    """``layout.height`` of ``fig`` (a :class:`Figure` or a ``go.Figure``), if set."""
    return fig.height if isinstance(fig, Figure) else fig.layout.height


@dataclass(frozen=True)
class Payload:
    """A figure ready to send: viser's ``GuiPlotlyHandle.figure`` setter only calls
    :meth:`to_json`, so the JSON is built here once (with the Plotly config inside, which
    spares viser a parse and re-dump of the whole figure per update)."""

    json: str
    points: int

    def to_json(self) -> str:
        return self.json


def lighten(fig: Figure | go.Figure, *, aspect: float, config: dict | None = None,
            width_px: float = PLOT_WIDTH_PX, tolerance_px: float = TOLERANCE_PX) -> Payload:
    """``fig`` (a :class:`Figure` or a ``go.Figure``) as JSON with its line traces reduced to
    the points visible at ``width_px`` wide and ``width_px * aspect`` tall (see the module
    docstring); other traces unchanged. The default plotly.py template (which the workbench's
    figures override) is not sent."""
    traces, layout = figure_parts(fig)
    margin = layout.get("margin") or {}
    w = width_px - float(margin.get("l", 80)) - float(margin.get("r", 80))
    h = width_px * aspect - float(margin.get("t", 100)) - float(margin.get("b", 80))
    ranges: dict[str, list[float]] = {}
    for tr in traces:
        for letter in ("x", "y"):
            a = tr.get(letter)
            if not isinstance(a, np.ndarray) or a.dtype.kind not in "fiu" or not a.size:
                continue
            fin = a[np.isfinite(a)]
            if fin.size:
                r = ranges.setdefault(_axis_name(tr.get(f"{letter}axis"), letter), [np.inf, -np.inf])
                r[0], r[1] = min(r[0], float(fin.min())), max(r[1], float(fin.max()))
    points = 0
    for tr in traces:
        x, y = tr.get("x"), tr.get("y")
        if (tr.get("type", "scatter") == "scatter" and tr.get("mode") == "lines"
                and isinstance(x, np.ndarray) and isinstance(y, np.ndarray)
                and x.dtype.kind in "fiu" and y.dtype.kind in "fiu"
                and x.size >= MIN_POINTS and x.size == y.size):
            xa, ya = _axis_name(tr.get("xaxis"), "x"), _axis_name(tr.get("yaxis"), "y")
            if xa in ranges and ya in ranges:
                span_x = ranges[xa][1] - ranges[xa][0]
                span_y = ranges[ya][1] - ranges[ya][0]
                tol_x = tolerance_px * (span_x if span_x > 0 else 1.0) / _axis_px(layout, xa, w)
                tol_y = tolerance_px * (span_y if span_y > 0 else 1.0) / _axis_px(layout, ya, h)
                keep = simplify(x, y, tol_x, tol_y)
                tr["x"], tr["y"] = x[keep], y[keep]
        points += int(np.size(tr.get("x", ())))
    doc = {"data": traces, "layout": layout}
    if config:
        doc["config"] = config
    return Payload(json.dumps(doc, default=_default, separators=(",", ":")), points)
