"""Speed of the workbench's slider-to-figure path: the default session, the shipped NTU fit
session (8027 samples of a real record) and that record resampled to 14,000 samples.

Run ``python benchmarks/bench_workbench.py``. One slider move changes one weight of the
model; the worker then rebuilds the model from the session document (``pihyst.files.modelfile``),
recomputes the view on show and serialises it as it is sent (``app.transport.lighten``: only
the points visible at the figure's size). Printed per view (as if it were on show): median and
spread (25-75 % and 5-95 %) over repeated moves and the payload, lightened and as plain
``figure.to_json()``; the whole update is the default view (the loop). The reference, measured in
the same run, is the loop figure drawn the plain way (``make_subplots``, the default template,
full float64 arrays, no decimation). The browser's side is measured by bench_browser.py.
"""

from __future__ import annotations

import copy
import sys
import time
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this checkout's app/ and tests/, wherever it is run from

from app import session, transport, views  # noqa: E402
from pihyst.files import modelfile  # noqa: E402
from tests.e2e.helpers import resampled_session  # noqa: E402

MOVES = 200
VIEWS = (views.loop_view, views.loading_view, views.inverse_view, views.mapping_view)
ASPECT = {"mapping_view": 1.15}


def _snapshot(doc: dict) -> views.Snapshot:
    d = doc.get("data")
    arrays = {"x": np.asarray(d["x"], float), "z": np.asarray(d["z"], float)} if d else {}
    return views.Snapshot(
        model=modelfile.model_from_dict(doc["model"]), excitation=doc["excitation"],
        actuator=doc["actuator"], mapping_c=doc["mapping_c"], fit=doc.get("fit"), arrays=arrays,
        data={k: v for k, v in d.items() if k not in ("x", "z")} if d else None,
    )


def _reference_loop(s: views.Snapshot) -> str:
    _t, x = views.excitation(s.model, s.excitation)
    x = np.repeat(x, 10)  # the same loop at the 4 kHz sampling a plain script would use
    z = s.model(x)
    fig = make_subplots(rows=2, cols=1, row_heights=[0.75, 0.25])
    fig.add_trace(go.Scatter(x=x, y=z, mode="lines", name="model"), row=1, col=1)
    fig.add_trace(go.Scatter(x=np.arange(x.size), y=z - z.mean(), mode="lines"), row=2, col=1)
    fig.update_layout(template="plotly_white")
    return fig.to_json()


def _stats(v) -> str:
    v = np.asarray(v) * 1e3
    p5, p25, p50, p75, p95 = np.percentile(v, [5, 25, 50, 75, 95])
    return f"{p50:7.2f} ms  (25-75 %: {p25:.2f}-{p75:.2f}, 5-95 %: {p5:.2f}-{p95:.2f})"


def _moves(doc: dict, label: str, moves: int) -> float:
    """Print the per-view figures of ``moves`` slider moves on ``doc``; the loop view's median."""
    w0 = list(doc["model"]["play"]["w"])
    rng = np.random.default_rng(0)
    for f in VIEWS:  # warm-up: numba caches, plotly validators
        f(_snapshot(doc))[0].to_json()
    per_view = {f.__name__: [] for f in VIEWS}
    sent = {f.__name__: [] for f in VIEWS}
    points = {f.__name__: [] for f in VIEWS}
    totals = []
    for _ in range(moves):
        d = copy.copy(doc)
        d["model"] = copy.deepcopy(doc["model"])
        d["model"]["play"]["w"][1] = w0[1] * (1 + rng.uniform(-0.3, 0.3))
        t0 = time.perf_counter()
        s = _snapshot(d)
        for f in VIEWS:
            t1 = time.perf_counter()
            fig, note = f(s)
            p = transport.lighten(fig, aspect=ASPECT.get(f.__name__, 0.68))
            if f is VIEWS[0]:
                totals.append(time.perf_counter() - t0)
            per_view[f.__name__].append(time.perf_counter() - t1)
            sent[f.__name__].append(len(p.json) + len(note))
            points[f.__name__].append(p.points)
    print(f"{label}, {moves} slider moves")
    for name, v in per_view.items():
        print(f"  {name:14s} {_stats(v)}   sent {np.median(sent[name]) / 1024:.1f} KB, "
              f"{np.median(points[name]):.0f} points")
    print(f"  {'whole update':14s} {_stats(totals)}   (model rebuilt + the loop on show) target < 30 ms")
    return float(np.median(per_view["loop_view"]))


def main() -> None:
    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    ntu = session.loads((REPO / "sessions" / "ntu-p885-fit.json").read_bytes())
    _reference_loop(_snapshot(doc))
    loop_fast = _moves(doc, "default session", MOVES)
    loop_ntu = _moves(ntu, "NTU fit session (8027 samples)", MOVES // 4)
    loop_14k = _moves(resampled_session(ntu, 14_000), "NTU record resampled to 14,000 samples", MOVES // 4)
    ref = []
    for _ in range(MOVES // 4):
        t0 = time.perf_counter()
        ref_size = len(_reference_loop(_snapshot(doc)))
        ref.append(time.perf_counter() - t0)
    print(f"  reference loop figure (make_subplots, template, float64, 10x samples): "
          f"{_stats(ref)}, {ref_size / 1024:.0f} KB")
    r = float(np.median(ref))
    print(f"  loop view vs reference: default session {r / loop_fast:.1f}x faster; "
          f"NTU {r / loop_ntu:.1f}x, 14,000 samples {r / loop_14k:.1f}x")


if __name__ == "__main__":
    main()
