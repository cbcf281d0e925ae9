"""The workbench's views: figures from pihyst results, for the example sessions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest

import pihyst
from app import figures, session, views
from app.session import json_ready

REPO = Path(__file__).resolve().parents[1]


def snapshot(name: str, **changes) -> views.Snapshot:
    doc = session.loads((REPO / "sessions" / f"{name}.json").read_bytes())
    data = doc["data"]
    arrays = {}
    if data:
        arrays = {"x": np.asarray(data["x"]), "z": np.asarray(data["z"])}
    kw = dict(model=pihyst.modelfile.model_from_dict(doc["model"]), excitation=doc["excitation"],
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
    assert [t.name for t in fig.data] == ["measured", "model on measured input",
                                         "residual (model - measured)"]
    assert "of range" in note and f"{s.fit['train_rmse']:.4g}" in note


def test_ill_conditioned_example_warns_in_loading_and_inverse_views():
    s = snapshot("chapter-6-1-ill-conditioned")
    fig, note = views.loading_view(s)
    bars = fig.data[-1]
    assert list(bars.marker.color[:2]) == [figures.BAD, figures.BAD]
    assert "Conditioning warning" in note
    fig, note = views.inverse_view(s)
    assert "eq. 13 fails" in note
    assert "forced" in fig.data[2].name


def test_mapping_view_draws_the_teaching_figures_of_the_chapter_example():
    s = snapshot("chapter-6-1-ill-conditioned")
    fig, note = views.mapping_view(s)
    titles = [a.text for a in fig.layout.annotations]
    assert [t.split("Fig. ")[-1].rstrip(")</b>") for t in titles] == ["16", "17", "18", "20", "21",
                                                                       "22"]
    labels = {t for tr in fig.data if tr.text is not None for t in tr.text}
    assert {"a1", "a8", "b2", "b5", "(a3, b3)"} <= labels
    assert "reproduces the desired loop" in note and "not an inverse" in note


def test_zero_slope_inverse_is_a_message_not_a_crash():
    m = pihyst.ModifiedPI(r=[0.0, 1.0, 2.0], w=[0.5, -0.5, 0.4])
    s = snapshot("chapter-6-1-ill-conditioned", model=m)
    with pytest.raises(pihyst.PihystError):
        views.inverse_view(s)


def test_rate_view_needs_a_rate_fit_then_draws_fig_11():
    s = snapshot("default")
    with pytest.raises(pihyst.PihystError, match="no rate identification"):
        views.rate_view(s)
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
        s = snapshot(name, model=pihyst.modelfile.model_from_dict(m))
        for view in (views.loop_view, views.loading_view, views.inverse_view, views.mapping_view):
            fig, note = view(s)
            assert len(fig.data) >= 1 and note
            go.Figure(fig.to_plotly_json())  # the unvalidated figure passes plotly's validation


def test_rate_model_views_freeze_it_at_the_peak_rate():
    doc = session.loads((REPO / "sessions" / "micron-10hz.json").read_bytes())
    m = pihyst.modelfile.model_from_dict(doc["rate_model"])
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
    assert "| rate-independent | 0.1 |" in note
    with pytest.raises(pihyst.PihystError, match="from-rest"):
        views.tracking_view(snapshot("default", tracking=dict(tr, protocol="from-rest")))
