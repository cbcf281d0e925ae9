"""What a redraw of the workbench's figures costs in Plotly, outside the app, and what a cheaper
figure would save.

Run ``python benchmarks/bench_plotly_figures.py [--rounds 6] [--calls 8] [--variants ...]``.

viser's client re-parses a figure's JSON on every update and calls ``Plotly.react`` with it, so
a slider step redraws the whole figure in plotly.js; its cost is the SVG and text elements
Plotly builds and measures, not the points. This script builds the real figures of two views as
the workbench sends them (:mod:`app.views`, :func:`app.transport.lighten` with the plot panel's
config) for two values of the slider ``w_h1``:

- ``mapping``: the teaching example (sessions/chapter-6-1-ill-conditioned.json), Mapping (z-y)
  view, laid out for a 1366x768 window (:func:`app.layout.plot_width` and ``grid_height``);
- ``loop``: the shipped NTU fit session (sessions/ntu-p885-fit.json), Loop view with the record
  and its residual, for the same window;

and times them in headless Chromium (``/usr/bin/chromium``, the flags of tests/e2e/serving.py),
alone in a page with plotly.min.js from the installed plotly package or (``--in-app``) in the
workbench's own page beside its figure of the view (its styles and its DOM: what a forced layout
costs depends on the page), as the figure is sent today and in variants (JSON rewrites of the
same figure, :data:`VARIANTS`; some restore the figure as it was before this benchmark's
findings, to compare in one run). Each variant gets a div, drawn once (not timed); then every
round times one call per variant, the order rotating each round so that a drift of the
machine's speed spreads over all, each call from ``JSON.parse`` of the figure to the frame
after ``Plotly.react`` settled (as viser's client does at an update), alternating the two
figures. Printed: each variant's median and p90 per call and its ratio to the figure as sent
today in the same run, the elements its div holds, and (a traced run) the forced
style-and-layout updates per call; with the load average, since the machine may be shared.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import copy
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.bench_browser import TRACE_CATEGORIES, trace_split  # noqa: E402
from tests.e2e.serving import CHROMIUM_ARGS  # noqa: E402

VIEWPORT = (1366, 768)

#: One div per variant, each drawn once (not timed); then ``calls`` rounds, each one timed call
#: per variant in a rotating order, alternating the variant's two figures.
RUN_JS = """async ([docs, calls, width, height, pattern]) => {
    // In the workbench's page the divs go beside its own figure of the view (same styles).
    const real = pattern && Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d.layout && d.layout.title && new RegExp(pattern).test(d.layout.title.text || ''));
    const parent = real ? real.parentElement : document.body;
    const frame = () => new Promise(r => requestAnimationFrame(() => setTimeout(r, 0)));
    const draw = async (div, s) => {
        const doc = JSON.parse(s);
        doc.layout.uirevision = 'true';
        await Plotly.react(div, doc.data, {...doc.layout, width, height}, doc.config);
    };
    const divs = docs.map(() => parent.appendChild(document.createElement('div')));
    for (let v = 0; v < docs.length; v++) { await draw(divs[v], docs[v][0]); await frame(); }
    const out = docs.map(() => []);
    for (let k = 0; k < calls; k++) {
        for (let j = 0; j < docs.length; j++) {
            const v = (j + k) % docs.length;
            const t = performance.now();
            performance.mark(`bench-${v}-start`);
            await draw(divs[v], docs[v][(k + 1) % 2]);
            await frame();
            performance.mark(`bench-${v}-end`);
            out[v].push(performance.now() - t);
        }
    }
    const elements = divs.map(d => d.querySelectorAll('*').length);
    divs.forEach(d => { Plotly.purge(d); d.remove(); });
    return [out, elements];
}"""


# -- the figures as the workbench sends them ------------------------------------------------------

def _snapshot(doc: dict):
    import pihyst
    from app.state import split_arrays
    from app.view_types import Snapshot

    d, arrays = split_arrays(doc)
    data = None if not d.get("data") else {k: v for k, v in d["data"].items() if k not in ("x", "z")}
    return Snapshot(model=pihyst.files.modelfile.model_from_dict(d["model"]),
                    excitation=dict(d["excitation"]), actuator=dict(d["actuator"]),
                    mapping_c=float(d["mapping_c"]), data=data,
                    fit=d.get("fit"), arrays=arrays)


def figures_of(case: str) -> tuple[list[str], float, float]:
    """The case's figure JSON for two values of ``w_h1`` as the plot panel sends it, and the
    figure's width and height (px)."""
    from app import figures, session, transport, views
    from app.layout import figure_height, grid_height, plot_width
    from app.panels.plots import FIGURE_PADDING_PX, PLOT_CONFIG

    name, view, fits = {"mapping": ("chapter-6-1-ill-conditioned.json", views.mapping_view, True),
                        "loop": ("ntu-p885-fit.json", views.loop_view, False)}[case]
    doc = session.loads((REPO / "sessions" / name).read_bytes())
    panel = plot_width(VIEWPORT[0], wide=fits)
    w = panel - FIGURE_PADDING_PX
    h = grid_height(VIEWPORT[1]) if fits else figure_height(w, VIEWPORT[1])
    out = []
    for step in (0.0, 0.02):
        d = copy.deepcopy(doc)
        d["model"]["play"]["w"][1] = float(d["model"]["play"]["w"][1]) * (1.0 + step)
        with figures.page(w, h, 1.0, fit=fits):
            fig, _ = view(_snapshot(d))
        height = float(transport.figure_height(fig) or h)
        out.append(transport.lighten(fig, aspect=height / w, config=PLOT_CONFIG, width_px=w).to_json())
    return out, float(w), height


# -- variants: rewrites of a figure's JSON --------------------------------------------------------

def _axes(layout: dict, letter: str):
    return [k for k in layout if re.match(f"^{letter}axis\\d*$", k)]


def _every_axis(layout: dict) -> list[str]:
    """The layout's x axes, then its y axes."""
    return _axes(layout, "x") + _axes(layout, "y")


def _set_on_axes(doc: dict, **values) -> dict:
    """``doc`` with ``values`` set on every axis of its layout."""
    for k in _every_axis(doc["layout"]):
        doc["layout"][k].update(values)
    return doc


def _area(layout: dict, width: float, height: float, xa: str, ya: str) -> tuple[float, float]:
    m = layout["margin"]
    w = width - m["l"] - m["r"]
    h = height - m["t"] - m["b"]
    dx = layout[xa].get("domain", [0, 1])
    dy = layout[ya].get("domain", [0, 1])
    return (dx[1] - dx[0]) * w, (dy[1] - dy[0]) * h


def labels_as_text(doc: dict, width: float, height: float) -> dict:
    """The point labels (arrow annotations) as one text trace per subplot at the label's place and
    one line trace of leader lines (point to the label's edge)."""
    layout = doc["layout"]
    keep, by_axes = [], {}
    for a in layout.get("annotations", []):
        if a.get("showarrow"):
            by_axes.setdefault((a["xref"], a["yref"]), []).append(a)
        else:
            keep.append(a)
    for (xr, yr), anns in by_axes.items():
        xa, ya = "xaxis" + xr[1:], "yaxis" + yr[1:]
        aw, ah = _area(layout, width, height, xa, ya)
        (x0, x1), (y0, y1) = layout[xa]["range"], layout[ya]["range"]
        sx, sy = (x1 - x0) / aw, (y1 - y0) / ah
        tx, ty, texts, lx, ly = [], [], [], [], []
        for a in anns:
            cx, cy = a["x"] + a["ax"] * sx, a["y"] - a["ay"] * sy
            tx.append(cx)
            ty.append(cy)
            texts.append(a["text"])
            f = 0.55  # the line ends short of the label's centre
            lx += [a["x"], a["x"] + f * a["ax"] * sx, None]
            ly += [a["y"], a["y"] - f * a["ay"] * sy, None]
        font = anns[0]["font"]
        doc["data"].append(dict(type="scatter", mode="lines", x=lx, y=ly, xaxis=xr, yaxis=yr,
                                line=dict(color=anns[0]["arrowcolor"], width=0.8), hoverinfo="skip",
                                showlegend=False))
        doc["data"].append(dict(type="scatter", mode="text", x=tx, y=ty, text=texts, xaxis=xr, yaxis=yr,
                                textfont=dict(color=font["color"], size=font["size"]), hoverinfo="skip",
                                showlegend=False, cliponaxis=False))
    layout["annotations"] = keep
    return doc


def labels_as_arrows(doc: dict, width: float, height: float) -> dict:
    """The point labels back as arrow annotations (the figure before the labels became a text
    trace): an annotation per label at its point, its text where the text trace put it."""
    layout, data = doc["layout"], doc["data"]
    labels = [t for t in data if t.get("name") == "point labels"]
    leaders = {(t["xaxis"], t["yaxis"]): t for t in data if t.get("name") == "point label leaders"}
    for t in labels:
        xa, ya = "xaxis" + t["xaxis"][1:], "yaxis" + t["yaxis"][1:]
        aw, ah = _area(layout, width, height, xa, ya)
        (x0, x1), (y0, y1) = layout[xa]["range"], layout[ya]["range"]
        lead = leaders[(t["xaxis"], t["yaxis"])]
        lx, ly = _values(lead["x"])[0::3], _values(lead["y"])[0::3]
        for px, py, cx, cy, text in zip(lx, ly, _values(t["x"]), _values(t["y"]), t["text"], strict=True):
            layout.setdefault("annotations", []).append(dict(
                x=float(px), y=float(py), xref=t["xaxis"], yref=t["yaxis"], text=text, showarrow=True,
                arrowhead=0, arrowwidth=0.8, arrowcolor=t["textfont"]["color"],
                ax=float((cx - px) / (x1 - x0) * aw), ay=float(-(cy - py) / (y1 - y0) * ah),
                font=dict(t["textfont"])))
    doc["data"] = [t for t in data if t.get("name") not in ("point labels", "point label leaders")]
    return doc


def _values(a) -> np.ndarray:
    """A trace's array as sent (a list, or Plotly's base64 ``{"dtype", "bdata"}``)."""
    if isinstance(a, dict):
        return np.frombuffer(base64.b64decode(a["bdata"]), dtype=a["dtype"]).astype(float)
    return np.asarray(a, dtype=float)


def no_legend(doc: dict, *_):
    doc["layout"]["showlegend"] = False
    for k in [k for k in doc["layout"] if re.match(r"^legend\d+$", k)]:
        del doc["layout"][k]
    for t in doc["data"]:
        t.pop("legend", None)
    return doc


def one_legend(doc: dict, *_):
    for k in [k for k in doc["layout"] if re.match(r"^legend\d+$", k)]:
        del doc["layout"][k]
    for t in doc["data"]:
        t.pop("legend", None)
    doc["layout"]["legend"] = dict(orientation="h", x=0, y=0, yref="container", yanchor="bottom",
                                   font=dict(size=14))
    return doc


def no_autoexpand(doc: dict, *_):
    layout = doc["layout"]
    layout["margin"]["autoexpand"] = False
    return _set_on_axes(doc, automargin=False)


def _nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    raw = (hi - lo) / max(n, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw)
    first = math.ceil(lo / step) * step
    return [round(first + k * step, 12) for k in range(int((hi - first) / step) + 1)]


def tick_arrays(doc: dict, *_):
    """Explicit tickvals and ticktext on the axes with a fixed range."""
    layout = doc["layout"]
    for k in _every_axis(layout):
        r = layout[k].get("range")
        if r:
            v = _nice_ticks(*r)
            layout[k].update(tickmode="array", tickvals=v, ticktext=[f"{x:g}" for x in v])
    return doc


def few_ticks(doc: dict, *_):
    return _set_on_axes(doc, nticks=4)


def no_cell_titles(doc: dict, *_):
    """Upper bound of what the subplot titles cost: none at all."""
    doc["layout"]["annotations"] = [a for a in doc["layout"].get("annotations", []) if a.get("showarrow")]
    return doc


def fixed_range(doc: dict, *_):
    return _set_on_axes(doc, fixedrange=True)


def no_modebar(doc: dict, *_):
    doc.setdefault("config", {})["displayModeBar"] = False
    return doc


def no_grid(doc: dict, *_):
    return _set_on_axes(doc, showgrid=False)


def flat_ticks(doc: dict, *_):
    """Tick labels never turned (``tickangle=0``: Plotly skips measuring them for overlap)."""
    return _set_on_axes(doc, tickangle=0)


def overflow_allowed(doc: dict, *_):
    """``ticklabeloverflow="allow"``: Plotly skips measuring each tick label against the div."""
    return _set_on_axes(doc, ticklabeloverflow="allow")


def auto_ticks(doc: dict, *_):
    """Undoes the planned ticks (the figures before them): the grid's six ticks at most and the
    loop's x axes with Plotly's own count, labels turned or hidden by Plotly as it finds them,
    margins pushed by what needs room."""
    layout = doc["layout"]
    layout["margin"].pop("autoexpand", None)
    for k in _every_axis(layout):
        ax = layout[k]
        if ax.pop("tickangle", None) is None:
            continue
        ax.pop("ticklabeloverflow", None)
        if "range" in ax:  # the teaching grid's axes had at most six ticks
            ax["nticks"] = 6
        else:  # the loop's x axes had Plotly's own count
            ax.pop("nticks", None)
    return doc


def _chain(*fs):
    def f(doc, w, h):
        for g in fs:
            doc = g(doc, w, h)
        return doc
    return f


VARIANTS = {
    "today": lambda d, *_: d,
    "labels-as-arrows": labels_as_arrows,
    "auto-ticks": auto_ticks,
    "as-main (arrows, auto ticks)": lambda d, w, h: auto_ticks(labels_as_arrows(d, w, h)),
    "labels-as-text": labels_as_text,
    "no-legend": no_legend,
    "one-legend": one_legend,
    "no-autoexpand": no_autoexpand,
    "tick-arrays": tick_arrays,
    "few-ticks": few_ticks,
    "no-cell-titles": no_cell_titles,
    "fixed-range": fixed_range,
    "no-modebar": no_modebar,
    "no-grid": no_grid,
    "flat-ticks": flat_ticks,
    "overflow-allowed": overflow_allowed,
    "flat+allowed+autoexpand": _chain(flat_ticks, overflow_allowed, no_autoexpand),
    "flat+allowed+autoexpand+few": _chain(flat_ticks, overflow_allowed, no_autoexpand, few_ticks),
    "text+autoexpand": _chain(labels_as_text, no_autoexpand),
    "text+autoexpand+one-legend": _chain(labels_as_text, no_autoexpand, one_legend),
    "text+autoexpand+no-legend": _chain(labels_as_text, no_autoexpand, no_legend),
}


CASES = {"mapping": ("chapter-6-1-ill-conditioned.json", "Mapping (z-y)", "chapter(\\s|<br>)+Fig\\. 16"),
         "loop": ("ntu-p885-fit.json", "Loop", "^Hysteresis loop")}


@contextlib.contextmanager
def _workbench_view(page, case: str):
    """The workbench started on the case's session and its view shown in ``page``; the title
    pattern of the view's figure."""
    from tests.e2e.serving import start_workbench, stop_workbench

    name, view, pattern = CASES[case]
    with tempfile.TemporaryDirectory() as tmp:
        proc, url, _ = start_workbench(tmp, command=[sys.executable, "-m", "app", "--session",
                                                     str(REPO / "sessions" / name)],
                                       env=dict(os.environ, PYTHONPATH=str(REPO)))
        try:
            page.goto(url)
            page.get_by_text("Save session").wait_for(timeout=120_000)
            page.get_by_role("button", name=view, exact=True).first.click()
            page.get_by_text(f"Showing: {view}", exact=True).wait_for(timeout=30_000)
            page.wait_for_function("(p) => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
                                   "d => d._fullData && d.layout && d.layout.title "
                                   "&& new RegExp(p).test(d.layout.title.text || ''))", arg=pattern,
                                   timeout=60_000)
            page.wait_for_timeout(2000)  # the view's redraw for the panel's width
            yield pattern
        finally:
            stop_workbench(proc)


def _forced(trace: bytes, names: list[str]) -> dict:
    """Forced style-and-layout updates per call of each variant (mean), from a traced run of
    :data:`RUN_JS` (the calls' ``performance.mark`` windows)."""
    t = json.loads(trace)
    events = t["traceEvents"] if isinstance(t, dict) else t
    marks = sorted((e["ts"], e["name"]) for e in events
                   if str(e.get("name", "")).startswith("bench-") and e.get("ph") in ("R", "I", "i"))
    windows: dict[int, list] = {}
    open_at: dict[int, float] = {}
    for ts, name in marks:
        _, v, edge = name.split("-")
        if edge == "start":
            open_at[int(v)] = ts
        elif int(v) in open_at:
            windows.setdefault(int(v), []).append((open_at.pop(int(v)), ts))
    return {name: trace_split(events, windows[v])[1] / len(windows[v]) if windows.get(v) else float("nan")
            for v, name in enumerate(names)}


def _run_case(browser, page, case: str, names: list[str], pattern: str | None, args) -> None:
    """Time and trace the variants of one case's figures and print them."""
    print(f"  {case}: plotly.js {page.evaluate('() => Plotly.version')}", file=sys.stderr)
    pair, w, h = figures_of(case)
    docs = {}
    for v in names:
        docs[v] = [json.dumps(VARIANTS[v](json.loads(s), w, h), separators=(",", ":")) for s in pair]
    batch = [docs[v] for v in names]
    page.evaluate(RUN_JS, [batch, 2, w, h, pattern])  # warms the browser's code paths up
    got, counts = page.evaluate(RUN_JS, [batch, args.calls, w, h, pattern])
    times = dict(zip(names, got, strict=True))
    elements = dict(zip(names, counts, strict=True))
    browser.start_tracing(page=page, categories=TRACE_CATEGORIES)
    page.evaluate(RUN_JS, [batch, args.trace_calls, w, h, pattern])
    forced = _forced(browser.stop_tracing(), names)
    la = os.getloadavg()
    ref = float(np.median(times["today"]))
    print(f"- {case}: figure {w:.0f}x{h:.0f} px, {len(pair[0]) / 1024:.1f} KB  "
          f"[load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
    for v in names:
        t = np.asarray(times[v])
        print(f"    {v:28s} median {np.median(t):6.1f} ms  p90 {np.percentile(t, 90):6.1f} ms  "
              f"= {np.median(t) / ref:4.2f}x today   {elements[v]:5d} elements, "
              f"{forced[v]:4.0f} forced style-and-layout updates per call")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=24, help="timed calls per variant")
    ap.add_argument("--trace-calls", type=int, default=6, help="calls per variant in the traced run")
    ap.add_argument("--in-app", action="store_true",
                    help="draw the variants in the workbench's own page, beside its figure of the view")
    ap.add_argument("--cases", nargs="*", default=["mapping", "loop"], choices=["mapping", "loop"])
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    args = ap.parse_args()
    import plotly
    from playwright.sync_api import sync_playwright

    js = (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").read_text(encoding="utf-8")
    names = ["today", *[v for v in args.variants if v != "today"]]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=dict(width=VIEWPORT[0], height=VIEWPORT[1]))
        if not args.in_app:
            page.set_content("<html><body style='margin:0'></body></html>")
            page.add_script_tag(content=js)
        la = os.getloadavg()
        where = "in the workbench page" if args.in_app else "alone"
        print(f"Plotly.react of the workbench's figures {where}: "
              f"headless Chromium, window {VIEWPORT[0]}x{VIEWPORT[1]}, {args.calls} calls per variant, "
              f"{os.cpu_count()} CPUs  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
        for case in args.cases:
            with _workbench_view(page, case) if args.in_app else contextlib.nullcontext() as pattern:
                _run_case(browser, page, case, names, pattern, args)
        browser.close()


if __name__ == "__main__":
    main()
