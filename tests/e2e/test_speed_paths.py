"""Issue 22, "fast with real records": the speed paths change no number shown and leave no stale figure.

The decimation of plotted traces (app/decimate.py) keeps every extreme and never reaches the
scores; the server's warm-up and its early Plotly script change nothing a tab shows; with the
shipped NTU fit session loaded, a model change always redraws the view on show, also after a
burst of presses and after the view was hidden while the model changed.
"""

from __future__ import annotations

import logging
import os
import re
import sys
from html import unescape
from pathlib import Path

import numpy as np
import pytest

import pihyst
import pihyst.identification
from app import decimate, figures, server, session, views
from pihyst import scoring
from pihyst.files import modelfile
from pihyst.identification._alignment import align

from .helpers import resampled_session, slider_row, slider_value, tab
from .serving import NotStarted, start_workbench, stop_workbench

REPO = Path(__file__).resolve().parents[2]
NTU = REPO / "sessions" / "ntu-p885-fit.json"
LOOP = "Hysteresis loop"


def _doc(path: Path = NTU) -> dict:
    return session.loads(path.read_bytes())


def _snapshot(doc: dict) -> views.Snapshot:
    d = doc["data"]
    arrays = {"x": np.asarray(d["x"], float), "z": np.asarray(d["z"], float)} if d else {}
    data = {k: v for k, v in d.items() if k not in ("x", "z")} if d else None
    return views.Snapshot(model=modelfile.model_from_dict(doc["model"]), excitation=doc["excitation"],
                          actuator=doc["actuator"], mapping_c=float(doc["mapping_c"]), data=data,
                          fit=doc.get("fit"), arrays=arrays)


def _library_score(doc: dict) -> scoring.Score:
    """The score of the session's model on its record, from the library alone (the rule the
    Loop view's note states: aligned by the lag, from pihyst.identification.scored_from)."""
    d = doc["data"]
    m = modelfile.model_from_dict(doc["model"])
    lag = int(d.get("lag", 0))
    xa, za = align(np.asarray(d["x"], float), np.asarray(d["z"], float), lag)
    start = pihyst.identification.scored_from(int(d.get("skip", 0)), 0.0 if lag else float(m.delay),
                                              float(d["dt"]))
    return scoring.score(za, m(xa), skip=min(start, za.size - 1))


def _rmse_in(note: str) -> float:
    return float(re.search(r"rmse \*\*([0-9.eE+-]+) ", unescape(note)).group(1))


# -- decimation -------------------------------------------------------------------------------


def test_decimation_keeps_every_extreme_and_its_budget():
    rng = np.random.default_rng(3)
    t = np.arange(14_000) * 1e-3
    y = np.sin(2 * np.pi * t) + 0.01 * rng.normal(size=t.size)
    y[7], y[9001] = 20.0, -5.0  # a start-up spike and a dip between any every-k-th samples
    k = decimate.indices(t, y, 1200)
    assert k.size <= 1202 and np.all(np.diff(k) > 0) and k[0] == 0 and k[-1] == t.size - 1
    assert {7, 9001} <= set(k.tolist())
    # Each run of samples between kept ones stays within the kept points' range of its bucket:
    # here simply, every local extreme of the whole trace is reached.
    assert y[k].max() == y.max() and y[k].min() == y.min()
    # A loop (x not sorted): the tips in x are kept too.
    x = 1.8 - 1.8 * np.cos(2 * np.pi * 40 * t / t[-1])
    k = decimate.indices(x, y, 1200)
    assert k.size <= 1202 and x[k].max() == x.max() and x[k].min() == x.min() and y[k].max() == 20.0
    assert decimate.indices(t[:50], y[:50], 1200).tolist() == list(range(50))  # short: kept whole
    with pytest.raises(ValueError, match="one length"):
        decimate.indices(t, y[:-1], 1200)


def test_decimation_ignores_non_finite_samples():
    y = np.linspace(0.0, 1.0, 5000)
    y[100:200] = np.nan
    k = decimate.indices(np.arange(y.size, dtype=float), y, 400)
    assert k.size <= 402 and np.nanmax(y[k]) == 1.0 and np.nanmin(y[k]) == 0.0


def test_residual_keeps_its_spike_and_scores_come_from_the_full_record():
    doc = resampled_session(_doc(), 14_000)
    d = doc["data"]
    d["z"] = np.array(d["z"])
    d["z"][4321] += 30.0  # a spike that every-k-th decimation (k = 12) would have dropped
    s = _snapshot(doc)
    fig, note = views.loop_view(s)
    residual = np.asarray(fig.data[2].y, float)
    assert residual.size <= figures.MAX_POINTS + 2
    assert residual.min() < -29.0  # model - measured at the spike
    sc = _library_score(doc)
    assert _rmse_in(note) == pytest.approx(float(f"{sc.rmse:.4g}"), rel=1e-12)
    assert f"({sc.n} samples" in note


# -- server start -----------------------------------------------------------------------------


def test_warm_up_computes_the_views_and_only_logs(caplog):
    with caplog.at_level(logging.INFO, logger="app"):
        server.warm(_doc())
        server.warm(_doc(REPO / "sessions" / "chapter-6-1-ill-conditioned.json"))
    assert sum("warm-up done" in r.getMessage() for r in caplog.records) == 2
    bad = _doc()
    bad["model"]["play"]["r"][1] = -1.0  # thresholds must increase: not a model
    with caplog.at_level(logging.INFO, logger="app"):
        server.warm(bad)
    assert any("warm-up skipped" in r.getMessage() for r in caplog.records)


class _FakeSocket:
    def __init__(self):
        self.sent = []

    def queue_message(self, m):
        self.sent.append(m)


class _FakeGui:
    def __init__(self, sent: bool):
        self._setup_plotly_js = sent
        self._websock_interface = _FakeSocket()


class _FakeClient:
    def __init__(self, sent: bool = False):
        self.gui = _FakeGui(sent)


def test_plotly_script_sent_once_and_only_when_viser_has_not():
    c = _FakeClient()
    server.send_plotly_js(c)
    server.send_plotly_js(c)
    assert c.gui._setup_plotly_js is True and len(c.gui._websock_interface.sent) == 1
    assert "plotly" in c.gui._websock_interface.sent[0].source[:2000].lower()
    done = _FakeClient(sent=True)
    server.send_plotly_js(done)
    assert done.gui._websock_interface.sent == []


# -- in the browser, with the NTU fit session loaded -----------------------------------------------


@pytest.fixture(scope="module")
def ntu_server(tmp_path_factory):
    sessions = tmp_path_factory.mktemp("sessions")
    cmd = [sys.executable, "-m", "app", "--session", str(NTU)]
    try:
        proc, url, _lines = start_workbench(sessions, command=cmd, timeout_s=90,
                                           env={**os.environ, "PYTHONPATH": str(REPO)})
    except NotStarted as e:
        pytest.fail(str(e))
    yield url
    stop_workbench(proc)


def _loop_traces(page) -> dict:
    return page.evaluate(
        """(prefix) => {
            const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
                d => d._fullData && d._fullData.length && (d.layout.title.text || '').startsWith(prefix));
            return d ? {x: Array.from(d._fullData[0].x), y: Array.from(d._fullData[0].y)} : null;
        }""", LOOP)


def _note(page) -> str:
    return page.locator("p", has_text="Model on screen against").first.inner_text()


def _model_matches(page, doc: dict, w1: float) -> bool:
    """Whether the Loop figure's model trace and the note's rmse are those of the session's
    model with ``w_h1 = w1``, computed by the library."""
    doc["model"]["play"]["w"][1] = w1
    m = modelfile.model_from_dict(doc["model"])
    d = doc["data"]
    xa, _ = align(np.asarray(d["x"], float), np.asarray(d["z"], float), int(d["lag"]))
    fitted = m(xa)
    tr = _loop_traces(page)
    if tr is None:
        return False
    px, py = np.asarray(tr["x"]), np.asarray(tr["y"])
    # Every plotted point is a sample (x, model output) of the full run, to float32 rounding.
    tol = 1e-5 * (np.ptp(fitted) + 1.0)
    hits = 0
    for a, b in zip(px, py, strict=True):
        near = np.abs(xa - a) <= 1e-5 * (np.ptp(xa) + 1.0)
        hits += bool(np.any(np.abs(fitted[near] - b) <= tol))
    rmse_ok = f"rmse {_library_score(doc).rmse:.4g} um" in _note(page)
    return hits == px.size and rmse_ok


@pytest.mark.e2e
@pytest.mark.slow
def test_a_model_change_always_redraws(tabs, ntu_server):
    page = tabs.new_page({"width": 1366, "height": 768})  # its page errors fail the test
    try:
        page.goto(ntu_server)
        page.get_by_text("Save session").wait_for(timeout=90_000)
        doc = _doc()
        w1 = float(doc["model"]["play"]["w"][1])
        page.wait_for_function(
            "(p) => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
            "d => d._fullData && d._fullData.length && (d.layout.title.text || '').startsWith(p))",
            arg=LOOP, timeout=90_000)
        assert _model_matches(page, doc, w1)
        slider = slider_row(page, "w_h1").get_by_role("slider")
        # A burst of presses (latest wins on the server): the figure ends on the last value.
        slider.focus()
        for _ in range(15):
            page.keyboard.press("ArrowRight")
        value = slider_value(page, "w_h1")
        assert value != w1
        _wait_matches(page, doc, value)
        assert not _model_matches(page, doc, w1)  # the check tells the old model from the new
        # The model changes while the Loop view is hidden: shown again, it is redrawn.
        tab(page, "Inverse")
        slider.focus()
        for _ in range(5):
            page.keyboard.press("ArrowLeft")
        hidden_value = slider_value(page, "w_h1")
        assert hidden_value != value
        page.wait_for_timeout(500)
        tab(page, "Loop")
        _wait_matches(page, doc, hidden_value)
    finally:
        tabs.close(page)


def _wait_matches(page, doc: dict, value: float, timeout_s: float = 30.0) -> None:
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if _model_matches(page, doc, value):
            return
        page.wait_for_timeout(200)
    raise AssertionError(f"the Loop view does not show the model with w_h1 = {value} "
                         f"(note: {_note(page)[:300]!r})")
