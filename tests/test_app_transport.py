"""How figures reach the browser (app/transport.py) and the status line (app/status.py)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

import pihyst
from app import session, status, transport, views

REPO = Path(__file__).resolve().parents[1]


def _decode(v) -> np.ndarray:
    import base64
    return np.frombuffer(base64.b64decode(v["bdata"]), dtype=np.dtype(v["dtype"]))


def _segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    l2 = dx * dx + dy * dy
    t = 0.0 if l2 == 0 else min(max(((px - ax) * dx + (py - ay) * dy) / l2, 0.0), 1.0)
    return float(np.hypot(px - ax - t * dx, py - ay - t * dy))


def _within(u, v, keep):
    for a, b in itertools.pairwise(keep):
        for i in range(a + 1, b):
            assert _segment_distance(u[i], v[i], u[a], v[a], u[b], v[b]) <= 1.0 + 1e-9


def test_simplify_keeps_every_point_farther_than_the_tolerance():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 4 * np.pi, 3000)
    x, y = np.cos(t) * 5 + 0.01 * rng.standard_normal(t.size), np.sin(2 * t)
    tol_x, tol_y = 0.02, 0.004
    keep = transport.simplify(x, y, tol_x, tol_y)
    assert keep[0] == 0 and keep[-1] == x.size - 1 and np.all(np.diff(keep) > 0)
    assert keep.size < x.size / 3
    u, v = x / tol_x, y / tol_y
    _within(u, v, keep)


def test_simplify_keeps_a_piecewise_linear_loop_exactly_at_its_corners():
    x = np.concatenate([np.linspace(0, 1, 101), np.linspace(1, 2, 101)[1:]])
    y = np.concatenate([np.linspace(0, 1, 101), np.full(100, 1.0)])
    keep = transport.simplify(x, y, 1e-3, 1e-3)
    assert list(keep) == [0, 100, 200]


def test_simplify_keeps_gaps():
    x = np.arange(10.0)
    y = np.zeros(10)
    y[5] = np.nan
    keep = transport.simplify(x, y, 0.1, 0.1)
    assert {4, 5, 6} <= set(keep.tolist())


def test_lightened_loop_is_smaller_and_draws_the_same_curve():
    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    s = views.Snapshot(model=pihyst.files.modelfile.model_from_dict(doc["model"]),
                       excitation=doc["excitation"], actuator=doc["actuator"],
                       mapping_c=doc["mapping_c"])
    fig, _ = views.loop_view(s)
    full = json.loads(fig.to_json())
    p = transport.lighten(fig, aspect=0.68, config={"displaylogo": False})
    sent = json.loads(p.to_json())
    assert len(p.json) < len(fig.to_json()) / 4
    assert sent["config"] == {"displaylogo": False}
    assert sent["layout"]["title"] == full["layout"]["title"]
    x0 = np.asarray(fig.data[0].x, np.float32).astype(float)
    y0 = np.asarray(fig.data[0].y, np.float32).astype(float)
    x1, y1 = _decode(sent["data"][0]["x"]), _decode(sent["data"][0]["y"])
    # the points sent are the view's own samples, in order ...
    idx, j = [], 0
    for a, b in zip(x1.tolist(), y1.tolist(), strict=True):
        while not (x0[j] == a and y0[j] == b):
            j += 1
        idx.append(j)
    assert idx[0] == 0 and idx[-1] == x0.size - 1
    # ... and every sample dropped is within TOLERANCE_PX of the line sent, at the figure's size
    m = fig.layout.margin
    w, h = transport.PLOT_WIDTH_PX - m.l - m.r, transport.PLOT_WIDTH_PX * 0.68 - m.t - m.b
    tol_x = transport.TOLERANCE_PX * np.ptp(x0) / w
    tol_y = transport.TOLERANCE_PX * np.ptp(y0) / h
    _within(x0 / tol_x, y0 / tol_y, np.asarray(idx))


class _Markdown:
    content = ""


class _Gui:
    def add_markdown(self, content, order=None):
        m = _Markdown()
        m.content = content
        return m


def test_status_line_shows_one_line_per_key_and_idles():
    line = status.StatusLine(_Gui())
    assert line.text() == status.IDLE
    line.set("autosave", "Autosaved at 12:00:00.")
    with line.busy("fit", "Fitting..."):
        assert line.text() == "Autosaved at 12:00:00.  \nFitting..."
    assert line.text() == "Autosaved at 12:00:00."
    line.set("autosave", "Autosave failed")
    assert line.get("autosave") == "Autosave failed" and "failed" in line.handle.content
    line.clear("autosave")
    assert line.text() == status.IDLE


class _Note:
    def __init__(self, log):
        self.log = log

    def remove(self):
        self.log.append("removed")


class _Client:
    def __init__(self):
        self.log, self.shown = [], []

    def add_notification(self, title, body, **kw):
        self.shown.append((title, kw["auto_close_seconds"]))
        return _Note(self.log)


def test_toasts_close_themselves_and_never_pile_up():
    c = _Client()
    t = status.Toasts(c)
    for k in range(5):
        t.show(f"n{k}", "body", error=k == 4)
    assert all(s is not None and s > 0 for _, s in c.shown)
    assert c.shown[-1][1] == status.ERROR_SECONDS
    assert c.log.count("removed") == 5 - status.MAX_TOASTS
