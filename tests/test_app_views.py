"""The workbench's views: figures from pihyst results, for the example sessions."""

from __future__ import annotations

import re
from html import unescape
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest

import pihyst
import pihyst.experiments
from app import figure_page, figures, session, views
from app.figure_page import GRID_SMALL_PLOT_PX
from app.session import json_ready

REPO = Path(__file__).resolve().parents[1]


def snapshot(name: str, **changes) -> views.Snapshot:
    doc = session.loads((REPO / "sessions" / f"{name}.json").read_bytes())
    data = doc["data"]
    arrays = {}
    if data:
        arrays = {"x": np.asarray(data["x"]), "z": np.asarray(data["z"])}
    kw = dict(model=pihyst.files.modelfile.model_from_dict(doc["model"]), excitation=doc["excitation"],
              actuator=doc["actuator"], mapping_c=doc["mapping_c"], data=data, fit=doc["fit"],
              arrays=arrays, rate_fit=doc.get("rate_fit"))
    kw.update(changes)
    return views.Snapshot(**kw)


def test_loop_view_draws_the_model_output():
    s = snapshot("default")
    fig, note = views.loop_view(s)
    _t, x = views.excitation(s.model, s.excitation)
    z = s.model(x)
    assert np.allclose(np.asarray(fig.data[0].y, float), figures.decimate(z)[0], atol=1e-5)
    assert "12.5 um p-p" in note


def test_loop_view_with_data_shows_residual_and_fit_quality():
    s = snapshot("ntu-p885-fit")
    fig, note = views.loop_view(s)
    # the measured loop is drawn last, over the model's, so both stay visible
    assert [t.name for t in fig.data] == ["model on measured input", "measured",
                                         "residual (model - measured)"]
    assert f"{s.fit['train_rmse']:.4g} um" in note  # right after the fit: the fit's own score
    assert "%** of the" in note


def test_scores_follow_the_model_on_screen():
    s = snapshot("ntu-p885-fit")
    _, before = views.loop_view(s)
    m = s.model
    edited = m.replace(w=np.asarray(m.w) * 1.05)
    _, after = views.loop_view(snapshot("ntu-p885-fit", model=edited))
    xa, za = pihyst.identification.align(s.arrays["x"], s.arrays["z"], s.data["lag"])
    sc = pihyst.scoring.score(za, edited(xa))
    assert before != after and f"{sc.rmse:.4g} um" in after


def test_loop_axes_follow_the_data_units():
    s = snapshot("ntu-p885-fit", data=dict(snapshot("ntu-p885-fit").data, input_unit="V"))
    fig, note = views.loop_view(s)
    assert fig.layout.xaxis.title.text == "input x (V)"
    s = snapshot("default")
    data = {"name": "volts", "dt": 1e-3, "lag": 0, "skip": 0, "input_unit": "V", "output_unit": "um"}
    x = np.linspace(0, 10, 200)
    fig, note = views.loop_view(snapshot("default", data=data, arrays={"x": x, "z": x * 1.2}))
    assert fig.layout.xaxis.title.text == "input x (V)" and "Units differ" in note


def test_ill_conditioned_example_warns_in_loading_and_inverse_views():
    s = snapshot("chapter-6-1-ill-conditioned")
    fig, note = views.loading_view(s)
    bars = fig.data[-1]
    assert list(bars.marker.color[:2]) == [figures.BAD, figures.BAD]
    assert "Conditioning warning" in note
    fig, note = views.inverse_view(s)
    assert "eq. 13 fails" in note
    names = {t.name for t in fig.data}
    assert {"forced eq. 13 (not an inverse)", "exact inverse"} <= names
    assert any(n.startswith("singularity-free controller") for n in names)
    # each inverse is scored; the two true inverses reproduce the loop
    for label in ("singularity-free controller", "exact inverse"):
        line = next(ln for ln in note.splitlines() if ln.startswith(f"- **{label}"))
        assert float(line.split("max ")[1].split()[0]) < 1e-9
    forced = next(ln for ln in note.splitlines() if ln.startswith("- **forced eq. 13"))
    assert float(forced.split("max ")[1].split()[0]) > 0.5
    colors = {t.legendgroup: t.line.color for t in fig.data if t.legendgroup}
    assert len(set(colors.values())) == len(colors) == 3


def test_well_conditioned_text_does_not_contradict_itself():
    s = snapshot("default")
    _, note = views.mapping_view(s)
    note = unescape(note)  # outside and library text is escaped for markdown (app.markup)
    assert "Eq. 13 is exact" in note
    err = float(note.split("reproduces the desired loop to ")[1].split()[0])
    assert err < 1e-9
    fig, _ = views.mapping_view(s)
    assert not fig.layout.title.text.startswith("Ill-conditioned")


def _plain(text: str) -> str:
    """A figure text without its line breaks, bold tags and no-break spaces."""
    return re.sub(r"</?b>", "", text.replace("<br>", " ")).replace("\u00a0", " ")


def _point_labels(fig) -> set[str]:
    """The teaching grid's point labels (a text trace per cell), each part of a shared label."""
    return {part for t in fig.data if t.name == figures.LABELS_NAME
            for s in t.text for part in _plain(s).split(" = ")}


def test_mapping_figure_has_legends_and_labels_apart():
    fig, _ = views.mapping_view(snapshot("chapter-6-1-ill-conditioned"))
    assert sum(1 for t in fig.data if t.showlegend is not False) >= 10
    legends = {t.legend for t in fig.data}
    assert len(legends) == 6
    assert {"a1", "a8", "b2", "b5", "(a3, b3)", "turn"} <= _point_labels(fig)


def test_mapping_point_labels_are_a_text_trace_with_leader_lines_from_the_points():
    """No arrow annotations (Plotly measures each one on every redraw): each cell's labels are a
    text trace, and each label's leader line starts at one of the cell's marked points and ends
    short of the label's centre, away from the point."""
    fig, _ = views.mapping_view(snapshot("chapter-6-1-ill-conditioned"))
    assert not any(a.showarrow for a in fig.layout.annotations)
    by_axes: dict = {}
    for t in fig.data:
        by_axes.setdefault((t.xaxis, t.yaxis), {})[t.name] = t
    cells = [c for c in by_axes.values() if figures.LABELS_NAME in c]
    assert len(cells) >= 3
    for c in cells:
        labels, leaders = c[figures.LABELS_NAME], c[figures.LEADERS_NAME]
        points = next(t for t in c.values() if t.mode == "markers")
        assert labels.mode == "text" and labels.hoverinfo == "skip" and len(labels.text) == len(labels.x)
        lx, ly = np.asarray(leaders.x, float).reshape(-1, 3), np.asarray(leaders.y, float).reshape(-1, 3)
        assert len(lx) == len(labels.x) and np.isnan(lx[:, 2]).all()
        px, py = np.asarray(points.x, float), np.asarray(points.y, float)
        for (x0, x1, _), (y0, y1, _), cx, cy in zip(lx, ly, labels.x, labels.y, strict=True):
            assert np.min(np.hypot(px - x0, py - y0)) < 1e-6 * (1 + abs(x0) + abs(y0))
            # the end lies on the segment from the point to the label's centre, short of it
            to_end, to_centre = np.array([x1 - x0, y1 - y0]), np.array([cx - x0, cy - y0])
            along = np.dot(to_end, to_centre) / np.dot(to_centre, to_centre)
            assert 0.0 <= along < 1.0


def test_mapping_view_draws_the_teaching_figures_of_the_chapter_example():
    s = snapshot("chapter-6-1-ill-conditioned")
    fig, note = views.mapping_view(s)
    titles = [_plain(a.text) for a in fig.layout.annotations]
    assert [t.split("Fig. ")[-1].rstrip(")") for t in titles] == ["16", "17", "18", "20", "21", "22"]
    assert {"a1", "a8", "b2", "b5", "(a3, b3)"} <= _point_labels(fig)
    assert "reproduces the desired loop" in note and "not an inverse" in note


def test_zero_slope_inverse_is_a_message_not_a_crash():
    m = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.5, -0.5, 0.4])
    s = snapshot("chapter-6-1-ill-conditioned", model=m)
    fig, note = views.inverse_view(s)
    assert "not drawn: forced eq. 13: a slope is exactly zero" in unescape(note)
    assert "forced eq. 13 (not an inverse)" not in {t.name for t in fig.data}


def test_rate_view_needs_a_rate_fit_then_draws_fig_11():
    s = snapshot("default")
    fig, note = views.rate_view(s)
    assert "no results yet" in fig.layout.annotations[0].text and "No rate identification" in note
    rf = {"n_play": 2, "rates": [10.0, 100.0, 200.0], "slopes_per_rate": [[1, 2], [1.1, 2], [1.2, 2]],
          "intercepts": [1.0, 2.0], "coefficients": [1e-3, 0.0], "r_squared": [0.99, 1.0]}
    fig, note = views.rate_view(snapshot("default", rate_fit=rf))
    assert len(fig.data) == 4 and "0.990" in note
    go.Figure(fig.to_plotly_json())
    go.Figure(figures.message("x", "nothing yet").to_plotly_json())


def test_decimate_keeps_ends_and_bounds_size():
    x = np.arange(10_001, dtype=float)
    (d,) = figures.decimate(x, n=1000)
    assert d[0] == 0 and d[-1] == 10_000 and d.size <= 1002 and d.dtype == np.float32


def test_json_ready_makes_results_json_ready():
    out = json_ready({"a": np.float64(np.nan), "b": [np.int64(3), np.inf], "c": np.array([1.0, 2.0])})
    assert out == {"a": None, "b": [3, None], "c": [1.0, 2.0]}


@pytest.mark.parametrize("name", ["default", "micron-10hz", "chapter-6-1-ill-conditioned",
                                  "ntu-p885-fit"])
def test_every_view_draws_every_example_session(name):
    doc = session.loads((REPO / "sessions" / f"{name}.json").read_bytes())
    models = [doc["model"]] + ([doc["rate_model"]] if doc.get("rate_model") else [])
    for m in models:
        s = snapshot(name, model=pihyst.files.modelfile.model_from_dict(m))
        for view in (views.loop_view, views.loading_view, views.inverse_view, views.mapping_view):
            fig, note = view(s)
            assert len(fig.data) >= 1 and note
            go.Figure(fig.to_plotly_json())  # the unvalidated figure passes plotly's validation


@pytest.mark.parametrize("name", ["ntu-p885-fit", "micron-10hz"])
def test_a_model_with_an_output_lag_draws_every_view_with_its_lag(name):
    """A model file with a `lag` block (docs/output-lag.md) loads into the workbench and every
    view runs the lagged model (the loop's model trace is the lagged output, not the plain one)."""
    from pihyst.model import Lag

    doc = session.loads((REPO / "sessions" / f"{name}.json").read_bytes())
    plain = pihyst.files.modelfile.model_from_dict(doc["model"])
    lagged = plain.replace(lag=Lag(20 * plain.dt))
    again = pihyst.files.modelfile.model_from_dict(pihyst.files.modelfile.model_to_dict(lagged))
    assert again.lag is not None and again.lag.tau == lagged.lag.tau
    s = snapshot(name, model=again)
    for view in (views.loop_view, views.loading_view, views.inverse_view, views.mapping_view):
        fig, note = view(s)
        assert len(fig.data) >= 1 and note
    first = [np.asarray(tr.y, float) for tr in views.loop_view(s)[0].data]
    before = [np.asarray(tr.y, float) for tr in views.loop_view(snapshot(name, model=plain))[0].data]
    # The model trace changed with the lag (its decimation keeps each run's extremes, so even its
    # point count may differ).
    assert first[0].shape != before[0].shape or not np.allclose(first[0], before[0], atol=1e-3)


def test_rate_model_views_freeze_it_at_the_peak_rate():
    doc = session.loads((REPO / "sessions" / "micron-10hz.json").read_bytes())
    m = pihyst.files.modelfile.model_from_dict(doc["rate_model"])
    s = snapshot("micron-10hz", model=m)
    frozen, note = views.rate_independent(m, s.excitation)
    v = float(np.max(m.input_rate(views.excitation(m, s.excitation)[1])))
    assert np.allclose(frozen.slopes, m.slopes_at(v))
    assert f"{v:.4g}" in note
    _, text = views.loading_view(s)
    assert text.startswith("Rate-dependent model frozen")


def test_tracking_view_draws_the_newest_tracking_result():
    t = [0.0, 0.1, 0.2]
    traces = {f"sine 1 Hz | steady | {c}": {"t": t, "desired": [1.0, 2.0, 3.0],
                                             "measured": [1.1, 2.0, 2.8]}
              for c in ("no-model", "rate-independent")}
    table = [{"signal": "sine 1 Hz", "controller": c, "protocol": "steady", "rmse_um": 0.1,
              "max_error_um": 0.2, "repeats": 1} for c in ("no-model", "rate-independent")]
    tr = {"name": "table1", "table": table, "traces": traces, "selected": None,
          "protocol": "steady"}
    fig, note = views.tracking_view(snapshot("default", tracking=tr))
    go.Figure(fig.to_plotly_json())
    assert [d.name for d in fig.data][:3] == ["desired", "no-model", "no-model"]
    assert np.allclose(np.asarray(fig.data[2].y, float), [0.1, 0.0, -0.2], atol=1e-6)
    assert "| rate&#45;independent | 0.1 |" in note  # a session's text cell, escaped
    with pytest.raises(pihyst.PihystError, match="from-rest"):
        views.tracking_view(snapshot("default", tracking=dict(tr, protocol="from-rest")))


def test_empty_tracking_says_no_results_yet():
    fig, note = views.tracking_view(snapshot("default"))
    assert fig.layout.annotations[0].text.startswith("no results yet")
    assert "not available" not in note and "Experiments tab" in note


def test_live_tracking_runs_the_model_on_screen_on_the_actuator():
    s = snapshot("default", live={"frequency_hz": 2.0, "duration_s": 0.5})
    fig, note = views.live_tracking_view(s)
    assert [d.name for d in fig.data][:2] == ["desired", "rate-independent"]
    err = np.asarray(fig.data[2].y, float)
    rmse = float(note.split("rmse **")[1].split()[0])
    assert 0 < rmse < 1.0 and abs(np.sqrt(np.mean(err**2)) - rmse) < 0.05 * rmse + 1e-3
    m = s.model
    _, worse = views.live_tracking_view(snapshot("default", model=m.replace(w=np.asarray(m.w) * 1.3),
                                                 live={"frequency_hz": 2.0, "duration_s": 0.5}))
    assert float(worse.split("rmse **")[1].split()[0]) > rmse
    _, note = views.live_tracking_view(snapshot("chapter-6-1-ill-conditioned"))
    assert "maps V to V" in note


def test_live_tracking_advances_a_delay_with_the_chosen_predictor():
    """With a loop delay the live controller advances the desired trajectory; on a triangle the
    first-order predictor is exact between corners, the second-order one overshoots them."""
    m = snapshot("default").model.replace(delay=0.83e-3)
    max_err = {}
    for pred in views.LIVE_PREDICTORS:
        _, note = views.live_tracking_view(snapshot("default", model=m, live={
            "signal": "triangle", "frequency_hz": 8.0, "duration_s": 0.5, "predictor": pred}))
        assert f"0.83 ms: the desired trajectory advanced by {pred} extrapolation" in note
        max_err[pred] = float(note.split("max error **")[1].split()[0])
    assert max_err["first-order"] < 0.8 * max_err["second-order"]
    _, note = views.live_tracking_view(snapshot("default", live={"duration_s": 0.5}))
    assert "no loop delay, so nothing is advanced" in note
    with pytest.raises(pihyst.PihystError, match="predictor"):
        pihyst.experiments.feedforward_controller(m, 2.0, predictor="psychic")


def test_history_undo_redo_and_coalescing():
    from app.history import History

    h = History({"w": 0}, limit=3)
    assert h.commit({"w": 1}, key="w", now=0.0)
    assert h.commit({"w": 2}, key="w", now=0.5)  # same drag: one step
    assert h.commit({"w": 3}, key="r", now=0.6)
    assert h.undo() == {"w": 2} and h.undo() == {"w": 0} and h.undo() is None
    assert h.redo() == {"w": 2} and h.can_redo
    h.commit({"w": 9}, key="w", now=10.0)
    assert not h.can_redo
    for k in range(10):
        h.commit({"w": 100 + k}, key=None)
    assert len(h.undo_stack) == 3


def test_input_checks_name_the_allowed_range():
    from app import inputs

    for bad in (float("nan"), float("inf"), "1", True):
        with pytest.raises(pihyst.PihystError, match="finite number"):
            inputs.number("Amplitude p-p", bad, lo=0.0)
    with pytest.raises(pihyst.PihystError, match=r"outside its allowed range \(0, 1e\+06\]"):
        inputs.number("Amplitude p-p", 0.0, lo=0.0, lo_open=True, hi=1e6)
    with pytest.raises(pihyst.PihystError, match="one of sine, triangle"):
        inputs.option("Live signal", "square", ("sine", "triangle"))
    assert inputs.nice_ceil(0.68568) == pytest.approx(0.69)
    assert inputs.digits_for(0.69) == 6


def test_time_column_and_units_of_an_uploaded_table():
    import pandas as pd

    from pihyst.files._tables import time_column, unit_of

    t = np.arange(100) * 2e-4
    df = pd.DataFrame({"time_s": t, "u_V": np.sin(t), "z_um": np.cos(t)})
    assert time_column(df) == ("time_s", pytest.approx(2e-4))
    assert unit_of("u_V") == "V" and unit_of("z (um)") == "um" and unit_of("displacement") is None
    assert time_column(pd.DataFrame({"1": np.sin(300 * t), "2": t})) is None


# -- outside text is text, and expensive buttons run off the shared callback pool -------------

PAYLOADS = ('<iframe srcdoc="<script>parent.pwned=1</script>">', "<style>*{color:red}</style>",
            "<img src=x onerror=alert(1)>", "[x](javascript:alert(1))", "**bold**")


def inert_markdown(md: str) -> bool:
    """True when ``md`` holds no HTML tag, link, emphasis or code a markdown renderer would act on
    (what :func:`app.markup.text` leaves of an outside string)."""
    return not any(m in md for m in ("<i", "<s", "<b", "](", "**bold", "`"))


def test_outside_strings_in_view_notes_are_text():
    s = snapshot("ntu-p885-fit")
    for p in PAYLOADS:
        data = dict(s.data, name=p, input_unit=p, output_unit=p)
        fig, note = views.loop_view(snapshot("ntu-p885-fit", data=data))
        assert "<" not in note and "](" not in note and "**bold**" not in note
        assert p in unescape(note)
        title = fig.layout.title.text + fig.layout.xaxis.title.text + fig.layout.yaxis.title.text
        assert "<" not in title and p.replace("<", "&lt;").replace(">", "&gt;") in title


def test_session_names_in_tracking_notes_tables_and_legends_are_text():
    p = PAYLOADS[0]
    t = [0.0, 0.1, 0.2]
    traces = {f"{p} | steady | {p}": {"t": t, "desired": [1.0, 2.0, 3.0], "measured": [1.1, 2.0, 2.8]}}
    table = [{"signal": p, "controller": p, "protocol": "steady", "rmse_um": 0.1, p: "x"}]
    tr = {"name": "<style>*{color:red}</style>", "table": table, "traces": traces,
          "selected": None, "protocol": "steady"}
    fig, note = views.tracking_view(snapshot("default", tracking=tr))
    assert "<" not in note and "<style>" in unescape(note) and p in unescape(note)
    assert all("<" not in d.name for d in fig.data) and "<" not in fig.layout.title.text
    md = figures.table_markdown(table, ["signal", p])
    assert "<" not in md and md.count("|") == 3 * 3  # a | in a cell cannot add a column
    assert figures.table_markdown([{"c": "a|b"}], ["c"]).count("|") == 3 * 2


def test_view_errors_shown_in_place_of_a_figure_are_text():
    from app.panels.plots import PlotsPanel, View

    def failing(_s):
        raise pihyst.PihystError(PAYLOADS[0])

    class Note:
        content = ""

    class Plot:
        figure = None

    class Client:
        def atomic(self):
            import contextlib
            return contextlib.nullcontext()

        def flush(self):
            pass

    panel = PlotsPanel.__new__(PlotsPanel)
    panel.state = type("S", (), {"client": Client()})()
    panel.width = 900
    v = View("Loop", failing, ())
    v.note, v.plot = Note(), Plot()
    panel.draw(v, snapshot("default"))
    assert "<" not in v.note.content and PAYLOADS[0] in unescape(v.note.content)


class FakeHandle:
    def __init__(self, content=""):
        self.content = content

    def remove(self):
        pass


class FakeClient:
    """What TabState, StatusLine and Toasts use of a viser client."""

    def __init__(self, client_id=0):
        self.client_id = client_id
        self.notifications = []
        self.gui = self

    def add_markdown(self, content, order=None):
        return FakeHandle(content)

    def add_notification(self, title, body, *, color, auto_close_seconds):
        self.notifications.append((title, body))
        return FakeHandle()


def tab_state(client_id=0):
    from app.state import TabState

    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    return TabState(FakeClient(client_id), store=None, initial=doc)


def test_status_line_and_notifications_show_outside_values_as_text():
    st = tab_state()
    for p in PAYLOADS:
        st.status.set("autosave", "**Autosave failed** at {at}: {error}.", at="12:00", error=p)
        line = st.status.get("autosave")
        assert unescape(line).startswith("**Autosave failed** at 12:00: ") and "<" not in line
        assert p in unescape(line) and inert_markdown(line.replace("**Autosave failed**", ""))
        st.notify(f"Session opened from {p}", f"value refused: got {p!r}", error=True)
        title, body = st.client.notifications[-1]
        # viser's client shows notifications as plain text: no entities, shown as written
        assert title == f"Session opened from {p}" and body == f"value refused: got {p!r}"
        shown = st.status.get("message")
        assert "<" not in shown and p in unescape(shown)
    st.status.set("fit", "Fitting {n} samples ({pct:.0f} %)", n=10, pct=12.34)
    assert st.status.get("fit") == "Fitting 10 samples (12 %)"
    st.notify("lone surrogate", "unit \ud800 and a\nnew line")
    assert st.client.notifications[-1][1] == "unit and a new line"


def test_a_flood_of_clicks_runs_one_job_off_the_shared_pool():
    """400 clicks on a slow button of one tab, dispatched by a pool like viser's (32 threads
    shared by all tabs), run one job; another tab's callback on that pool is served at once."""
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor

    busy, other = tab_state(0), tab_state(1)
    runs, release = [], threading.Event()

    def slow(_):
        runs.append(time.monotonic())
        release.wait(10.0)

    click = busy.job("Identify rate dependence", slow)
    with ThreadPoolExecutor(max_workers=32) as pool:
        t0 = time.monotonic()
        for f in [pool.submit(click, None) for _ in range(400)]:
            f.result(timeout=5.0)
        clicks_s = time.monotonic() - t0
        served = pool.submit(lambda: time.monotonic()).result(timeout=5.0) - t0
        moved = pool.submit(other.setter(("mapping_c",), type("H", (), {"value": 2.5})()), None)
        moved.result(timeout=5.0)
        assert len(runs) == 1 and busy.running_job == "Identify rate dependence"
        assert clicks_s < 2.0 and served < 2.5 and other.doc["mapping_c"] == 2.5
        shown = unescape(busy.status.get("job"))
        assert "Identify rate dependence is still running" in shown.replace("**", "")
        assert "was ignored" in shown
        release.set()
    deadline = time.monotonic() + 5.0
    while busy.running_job is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert busy.running_job is None and busy.status.get("job") is None
    click(None)  # free again: the next click runs
    deadline = time.monotonic() + 5.0
    while len(runs) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(runs) == 2


def test_a_failing_job_is_reported_and_frees_the_tab():
    import time

    st = tab_state()

    def bad(_):
        raise pihyst.PihystError(PAYLOADS[2])

    st.job("Fit", bad)(None)
    deadline = time.monotonic() + 5.0
    while st.running_job is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert st.running_job is None
    assert st.client.notifications[-1] == ("Cannot do that", PAYLOADS[2])
    assert "<" not in st.status.get("message")


# -- the Rate tab: records at several rates (issue 20) -------------------------------------------

def rate_csv(f_hz: float, *, n: int = 2000, dt: float = 1e-3, header: str = "time,input,output") -> bytes:
    """A triangle at ``f_hz`` through a known rate-dependent model (eq. 15-19), as CSV bytes."""
    from pihyst.rate import RateDependentPI

    m = RateDependentPI(r=[0.0, 1.0, 2.0, 3.0], w=[0.8, 0.3, 0.2, 0.1], c=[4e-3, 2e-3, 1e-3, 0.0],
                        v_max=200.0, dt=dt, input_unit="V", output_unit="um")
    t = np.arange(n) * dt
    ph = (t * f_hz) % 1.0
    x = 0.5 + 6.0 * np.where(ph < 0.5, 2 * ph, 2 - 2 * ph)
    z = m(x) + 0.002 * np.random.default_rng(int(10 * f_hz)).standard_normal(n)
    return (header + "\n" + "\n".join(f"{a:.6f},{b:.9g},{c:.9g}" for a, b, c in zip(t, x, z, strict=True))
            + "\n").encode()


def comparison_doc(names, **extra) -> dict:
    n = len(names)
    cmp = {"names": list(names), "rates": [10.0 * (k + 1) for k in range(n)], "skips": [5] * n,
           "output_range": [2.0] * n, "rate_independent_pct": [1.0] * n, "rate_dependent_pct": [0.5] * n,
           "loro_rate_independent_pct": [1.5] * n, "loro_rate_dependent_pct": [0.75] * n,
           "rate_terms_earned": True, "c_zero": False, "structure_from": names[0],
           "verdict": "rate terms earned their place"}
    cmp.update(extra)
    return cmp


def test_rate_comparison_note_shows_every_model_the_fit_carries_with_units():
    from app import rate_views

    names = ["a.csv", PAYLOADS[2]]
    cmp = comparison_doc(names, lag_pct=[0.25, 0.4], loro_lag_pct=[0.3, None], chosen="lag",
                         why=PAYLOADS[0])
    rr = {"input_unit": "V", "output_unit": "<b>um</b>", "fit": {"comparison": cmp}}
    note = rate_views.rate_comparison_note(rr)
    assert rate_views.comparison_models(cmp) == ["rate_independent", "rate_dependent", "lag"]
    # per model: rms in output units (the summary's % of the record's 2.0 range) and the %
    assert "| 0.02 (1 %) | 0.01 (0.5 %) | 0.005 (0.25 %) | 1.5 | 0.75 | 0.3 |" in note
    assert "| 0.008 (0.4 %) |" in note and note.count("leave-one-rate-out %") == 3
    assert "rate terms earned their place" in note and "Model returned:** lag" in note
    assert "<" not in note and inert_markdown(note.replace("**", ""))
    assert PAYLOADS[2] in unescape(note) and PAYLOADS[0] in unescape(note)
    cz = comparison_doc(["a", "b"], c_zero=True)
    assert "c = 0" in rate_views.rate_comparison_note({"input_unit": "V", "output_unit": "um",
                                                      "fit": {"comparison": cz}})
    assert "No rate model fitted" in rate_views.rate_comparison_note(None)


def test_a_rate_record_is_read_with_the_records_columns_or_refused_by_name():
    from app.panels.rate import choose_columns, read_rate_record
    from app.session_schema import numbers
    from pihyst.files._tables import read_table
    from pihyst.identification import auto_skip
    from pihyst.rate import record_rate

    body = rate_csv(2.0)
    cols = choose_columns(read_table(body, name="a.csv"), None, {"input_column": "-"})
    assert cols == {"input_column": "input", "output_column": "output", "time_column": "time"}
    entry, dt = read_rate_record(body, "a.csv", cols, None)
    x = numbers("x", entry["x"])
    assert dt == pytest.approx(1e-3) and entry["rows"] == 2000
    assert entry["rate"] == record_rate(x, dt, skip=auto_skip(x)) and entry["rate"] == pytest.approx(24.0)
    # the loaded data's columns win when the table has them, the boxes' choice before both
    loaded = {"input_column": "output", "output_column": "input", "time_column": None}
    assert choose_columns(read_table(body), loaded, {})["input_column"] == "output"
    assert choose_columns(read_table(body), loaded, {"input_column": "time", "output_column": "input"}) == {
        "input_column": "time", "output_column": "input", "time_column": None}
    with pytest.raises(pihyst.DataError, match=r"^b\.csv does not match the rate records' columns: no input"):
        read_rate_record(rate_csv(4.0, header="t,u,y"), "b.csv", cols, dt)
    with pytest.raises(pihyst.DataError, match=r"^c\.csv: sample period 0\.002 s, the rate records' 0\.001"):
        read_rate_record(rate_csv(4.0, dt=2e-3), "c.csv", cols, dt)


def test_rate_records_survive_a_session_round_trip_and_bad_ones_are_refused():
    from app.panels.rate import choose_columns, read_rate_record
    from pihyst.files._tables import read_table

    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    body = rate_csv(2.0)
    cols = choose_columns(read_table(body), None, {})
    recs = [read_rate_record(rate_csv(f), f"r{f:g}.csv", cols, 1e-3)[0] for f in (1.0, 3.0)]
    rr = dict(cols, dt=1e-3, input_unit="V", output_unit="um", records=recs, fit=None, model=None)
    back = session.loads(session.dumps(dict(doc, rate_records=rr)))
    assert [r["name"] for r in back["rate_records"]["records"]] == ["r1.csv", "r3.csv"]
    assert back["rate_records"]["records"][1] == recs[1]  # lossless, kept compact
    listed = dict(rr, records=[dict(recs[0], x=list(session.session_schema.numbers("x", recs[0]["x"])),
                                    z=list(session.session_schema.numbers("z", recs[0]["z"])))])
    assert session.validate(dict(doc, rate_records=listed))["rate_records"]["records"][0]["x"] == recs[0]["x"]
    bad = [
        (dict(rr, colour="red"), "unknown key `rate_records.colour`"),
        (dict(rr, records=[dict(recs[0], rows=5)]), "rate_records.records[0].rows must be an integer"),
        (dict(rr, records=[recs[0], recs[0]]), "two records have the same name"),
        (dict(rr, records=recs * 7), "at most 12 records"),
        (dict(rr, fit={"comparison": comparison_doc(["other.csv", "r3.csv"])}),
         "rate_records.fit.comparison.names must name the records in order"),
        (dict(rr, fit={"comparison": comparison_doc(["r1.csv", "r3.csv"], lag_pct=[1.0])}),
         "rate_records.fit.comparison.lag_pct must be a list of 2 numbers"),
    ]
    for rate_records, message in bad:
        with pytest.raises(session.SessionError, match=re.escape(message)):
            session.validate(dict(doc, rate_records=rate_records))


@pytest.mark.slow
def test_the_rate_panel_lists_fits_and_uses_a_model_from_uploaded_records():
    """Upload three records at three rates, remove and re-add one, fit: the table shows the
    numbers of ``fit_rate`` on the same records; a record with other columns is refused."""
    import types

    import viser

    from app.panels.rate import RatePanel
    from app.state import TabState
    from pihyst.identification import Record
    from pihyst.rate import fit_rate

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        notes = []
        def notification(title, body, **_):
            notes.append((title, body))
            return FakeHandle()

        client = types.SimpleNamespace(gui=server.gui, atomic=server.atomic, client_id=0,
                                       add_notification=notification)
        doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
        doc["structure"].update(n_play=5, n_deadzone=2)
        st = TabState(client, store=None, initial=doc)
        replaced = []
        panel = RatePanel(st, model_replaced=lambda: replaced.append(st.doc["model"]))
        panel.build()
        files = {f"tri_{f:g}hz.csv": rate_csv(f) for f in (1.0, 3.0, 8.0)}
        for name, body in files.items():
            panel.r_upload = types.SimpleNamespace(value=types.SimpleNamespace(name=name, content=body))
            panel._on_upload_record(None)
        assert "3 rate record(s)" in panel.r_list.content and panel.r_in.disabled
        assert "| tri&#95;8hz&#46;csv | 2000 | 96 |" in panel.r_list.content
        panel.r_upload = types.SimpleNamespace(value=types.SimpleNamespace(
            name="other.csv", content=rate_csv(5.0, header="t,u,y")))
        with pytest.raises(pihyst.DataError, match=r"^other\.csv does not match the rate records' columns"):
            panel._on_upload_record(None)
        panel.r_pick.value = "tri_3hz.csv"
        panel._on_remove_record(None)
        panel.r_upload = types.SimpleNamespace(value=types.SimpleNamespace(name="tri_3hz.csv",
                                                                           content=files["tri_3hz.csv"]))
        panel._on_upload_record(None)
        panel._on_fit_records(None)
        rr = st.doc["rate_records"]
        names = [r["name"] for r in rr["records"]]
        assert names == ["tri_1hz.csv", "tri_8hz.csv", "tri_3hz.csv"]
        from pihyst.files._tables import column, read_table
        recs = []
        for n in names:
            df = read_table(files[n], name=n)
            recs.append(Record(x=column(df, "input")[0], z=column(df, "output")[0], dt=1e-3, name=n))
        ref = fit_rate(recs, n_play=5, n_deadzone=2, input_unit="V", output_unit="um").comparison
        got = rr["fit"]["comparison"]
        assert got["rate_dependent_pct"] == ref.rd_pct.tolist()
        assert got["loro_rate_independent_pct"] == ref.loro_ri_pct.tolist()
        table = panel.r_table.content
        for k in range(3):
            assert f"({ref.rd_pct[k]:.4g} %)" in table and f"| {ref.loro_rd_pct[k]:.4g} |" in table
        assert "Rate fit from 3 records: rate terms" in st.status.get("rate-fit-verdict")
        assert st.doc["rate_fit"]["comparison"] == got  # Fig. 11 of these records
        panel._on_use_records_model(None)
        assert replaced and st.doc["model"] == rr["model"] and st.doc["model"]["kind"] == "rate-dependent-pi"
        assert "tri_1hz.csv" in st.doc["origin"]
        back = session.loads(session.dumps(st.current_doc()))
        assert back["rate_records"]["fit"] == json_ready(rr["fit"])
    finally:
        server.stop()


def test_rate_records_note_lists_each_record_with_outside_strings_as_text():
    from app import rate_views

    rr = {"input_column": PAYLOADS[0], "output_column": "z", "time_column": PAYLOADS[3], "dt": 1e-4,
          "input_unit": PAYLOADS[1], "output_unit": "um",
          "records": [{"name": PAYLOADS[2], "rows": 1234, "rate": 2822.4},
                      {"name": "b", "rows": 9, "rate": 0.0}]}
    note = rate_views.rate_records_note(rr)
    assert "**2 rate record(s)**, dt = 0.0001 s" in note
    assert "| 1234 | 2822 |" in note and "| b | 9 | 0 |" in note
    assert "<" not in note and inert_markdown(note.replace("**2 rate record(s)**", ""))
    for p in PAYLOADS[:4]:
        assert p in unescape(note)
    assert "No rate records yet" in rate_views.rate_records_note(None)


def test_figure_fonts_are_readable_and_grow_in_presentation_mode():
    s = snapshot("default")
    for scale, tick, title in ((1.0, 14, 16), (1.45, 20, 23)):
        with figures.page(600, 400, scale):
            fig, _ = views.inverse_view(s)
        lay = fig.layout
        assert lay.title.font.size >= title
        for ax in ("xaxis", "yaxis", "xaxis3", "yaxis3"):
            assert lay[ax].tickfont.size >= tick and lay[ax].title.font.size >= title
        assert lay.legend.font.size >= tick


def test_long_titles_wrap_to_the_page_and_the_margin_holds_them():
    with figures.page(600, 400):
        fig = figures.message("a rather long title " * 6, "nothing yet")
    lines = fig.layout.title.text.split("<br>")
    assert len(lines) >= 2
    assert all(figures.text_px(t, fig.layout.title.font.size) <= 600 - 24 for t in lines)
    assert fig.layout.margin.t >= len(lines) * fig.layout.title.font.size


def test_teaching_grid_columns_follow_the_width_and_it_fits_the_height():
    s = snapshot("chapter-6-1-ill-conditioned")
    for width, cols in ((1150, 3), (600, 2)):
        with figures.page(width, 900):
            fig, _ = views.mapping_view(s)
        starts = {round(fig.layout[f"xaxis{n}"].domain[0], 3) for n in ("", "2", "3", "4", "5", "6")}
        assert len(starts) == cols
    with figures.page(1150, 900):
        fig, _ = views.mapping_view(s)
    assert fig.layout.height == pytest.approx(900, abs=1)  # three columns of two rows fit the page


def test_placed_labels_never_overlap_each_other_or_leave_the_plot():
    rng = np.random.default_rng(3)
    px, py = rng.uniform(0, 300, 14), rng.uniform(0, 200, 14)
    texts = [f"a{i} = b{i}" for i in range(14)]
    offsets = figures.place_labels(px, py, texts, (300.0, 200.0), size=14.0)
    boxes = []
    for (x, y, t, o) in zip(px, py, texts, offsets, strict=True):
        if o is None:
            continue
        w, h = figure_page.label_size(t, 14.0)
        boxes.append((x + o[0] - w / 2, y + o[1] - h / 2, x + o[0] + w / 2, y + o[1] + h / 2))
    assert len(boxes) >= 7
    assert all(b[0] >= 0 and b[1] >= 0 and b[2] <= 300 and b[3] <= 200 for b in boxes)
    assert not any(figure_page.boxes_overlap(a, b, pad=0) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_round_off_errors_get_a_range_that_reads_zero():
    assert figures.error_range(np.array([2e-14, -1e-14]), 12.0) == pytest.approx([-1.2e-5, 1.2e-5])
    assert figures.error_range(np.array([0.02, -0.01]), 12.0) is None


def test_rate_stack_follows_the_model_units():
    cache: dict = {}
    loops, source = views.rate_stack(snapshot("default"), cache)
    assert all(meas is not None for _, _, meas, _ in loops) and "actuator" in source
    s = snapshot("ntu-p885-fit")
    assert s.units == ("V", "um")
    loops, source = views.rate_stack(s, cache)
    assert [meas for _, _, meas, _ in loops] == [None] * len(views.STACK_FREQUENCIES)
    x = loops[0][1]
    assert np.ptp(x) == pytest.approx(s.excitation["amplitude"], rel=1e-3)
    np.testing.assert_allclose(loops[0][3][-5:], s.model(np.concatenate([x, x]))[-5:], atol=0.5)
    with figures.page(800, 600):
        fig = figures.rate_stack([(r, None, (x, z)) for r, x, _, z in loops], units=s.units, source=source)
    assert fig.layout.scene.xaxis.title.text == "input x (V)"
    assert fig.layout.scene.yaxis.title.text == "peak rate (V/s)"
    assert [t.name for t in fig.data] == ["model"]


# -- the Mapping view fits the window (issue 22: the plots own the screen) -----------------------
def _screen_page(viewport, presenting):
    """The page the plot panel lays the Mapping view out for in a window ``viewport``."""
    from app import layout
    from app.panels.plots import FIGURE_PADDING_PX

    vw, vh = viewport
    take = presenting
    width = layout.presentation_width(vw) if take else layout.plot_width(vw, wide=True)
    scale = layout.PRESENTATION_SCALE if presenting else 1.0
    return width - FIGURE_PADDING_PX, layout.grid_height(vh), scale


def _cell_boxes(fig):
    lay = fig.layout
    return [(lay[f"xaxis{n}"].domain, lay[f"yaxis{n}"].domain) for n in ("", "2", "3", "4", "5", "6")]


@pytest.mark.parametrize("viewport, presenting", [((1366, 768), True), ((1920, 1080), False),
                                                  ((1920, 1080), True)])
@pytest.mark.parametrize("name", ["default", "chapter-6-1-ill-conditioned"])
def test_mapping_view_fits_the_window_page_with_readable_text(viewport, presenting, name):
    w, h, scale = _screen_page(viewport, presenting)
    with figures.page(w, h, scale, fit=True):
        fig, note = views.mapping_view(snapshot(name))
    lay = fig.layout
    assert lay.height <= h + 0.5  # no taller than the room under the panel's header
    assert lay.font.size >= 14 and lay.title.font.size >= 16
    boxes = _cell_boxes(fig)
    for (x0, x1), (y0, y1) in boxes:
        assert 0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0
        plot_h = (y1 - y0) * (lay.height - lay.margin.t - lay.margin.b)
        assert plot_h >= GRID_SMALL_PLOT_PX - 1
    for i, (a, b) in enumerate(boxes):  # no two cells share any of the plot area
        for c, d in boxes[i + 1:]:
            assert a[1] <= c[0] or c[1] <= a[0] or b[1] <= d[0] or d[1] <= b[0]
    shown = sum(1 for t in fig.data if t.showlegend is not False)
    # Either the figure has legends, or the caption names every curve by its colour.
    assert (lay.showlegend and shown >= 8) or ("**Curves**" in note and "its reflection" in note)


def test_a_page_that_need_not_fit_keeps_each_cells_legend_and_grows():
    s = snapshot("chapter-6-1-ill-conditioned")
    with figures.page(1100, 560):
        fig, note = views.mapping_view(s)
    assert fig.layout.height > 560 and fig.layout.legend6.orientation == "v"
    assert "**Curves**" not in note
    with figures.page(1100, 560, fit=True):
        fitted, note = views.mapping_view(s)
    assert fitted.layout.height <= 560.5


def test_presentation_text_shrinks_only_as_far_as_the_grid_needs():
    s = snapshot("default")
    with figures.page(1757, 872, 1.45, fit=True):  # presentation at 1920 x 1080
        big, _ = views.mapping_view(s)
    with figures.page(1203, 560, 1.45, fit=True):  # presentation at 1366 x 768
        small, _ = views.mapping_view(s)
    assert 14.0 <= small.layout.font.size <= big.layout.font.size <= 14.0 * 1.45
    assert big.layout.font.size > 14.0
