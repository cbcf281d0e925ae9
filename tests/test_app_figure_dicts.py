"""The views' figures go to the browser as the plain dicts they were built from
(:class:`app.transport.Figure`), without plotly.py's ``go.Figure``: the JSON sent must be the
document the ``go.Figure`` of the same dicts gives (equal after ``json.loads``: plotly.py orders
a trace's keys its own way), on the real views of the shipped sessions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest

from app import figures, session, transport, views
from app.panels.plots import PLOT_CONFIG
from app.state import split_arrays, tracking_of, validation_of
from app.view_types import Snapshot
from pihyst.files import modelfile

REPO = Path(__file__).resolve().parents[1]


def _snapshot(name: str) -> Snapshot:
    doc = session.loads((REPO / "sessions" / name).read_bytes())
    d, arrays = split_arrays(doc)
    data = None if not d.get("data") else {k: v for k, v in d["data"].items() if k not in ("x", "z")}
    return Snapshot(model=modelfile.model_from_dict(d["model"]), excitation=dict(d["excitation"]),
                    actuator=dict(d["actuator"]), mapping_c=float(d["mapping_c"]), data=data,
                    fit=d.get("fit"), arrays=arrays, rate_fit=d.get("rate_fit"), tracking=tracking_of(d),
                    live=d.get("live_tracking"), validation=validation_of(doc))


CASES = [
    ("default.json", views.loop_view), ("default.json", views.loading_view),
    ("default.json", views.inverse_view), ("default.json", views.live_tracking_view),
    ("default.json", views.tracking_view), ("default.json", views.rate_view),
    ("ntu-p885-fit.json", views.loop_view), ("ntu-p885-fit.json", views.inverse_view),
    ("ntu-p885-fit.json", views.mapping_view),
    ("chapter-6-1-ill-conditioned.json", views.mapping_view),
    ("chapter-6-1-ill-conditioned.json", views.inverse_view),
]


@pytest.mark.parametrize(("name", "view"), CASES, ids=[f"{n}-{v.__name__}" for n, v in CASES])
def test_the_json_sent_is_the_json_of_the_go_figure(name, view):
    snap = _snapshot(name)
    with figures.page(593.0, 520.0, fit=view is views.mapping_view):
        fig, _note = view(snap)
    assert isinstance(fig, transport.Figure)
    assert fig._plotly is None  # the view built no go.Figure
    sent = transport.lighten(fig, aspect=0.7, config=PLOT_CONFIG, width_px=593.0)
    assert fig._plotly is None  # nor did lightening it
    # The old path: plotly.py's figure of the same dicts, unvalidated, as the views built it.
    old = go.Figure(data=fig.traces, layout=fig.layout_dict, _validate=False)
    via_go = transport.lighten(old, aspect=0.7, config=PLOT_CONFIG, width_px=593.0)
    # The same document (plotly.py orders each trace's keys its own way; Plotly reads either).
    assert json.loads(sent.json) == json.loads(via_go.json)
    assert sent.points == via_go.points
    doc = json.loads(sent.json)
    assert doc["data"] or doc["layout"]["annotations"]  # a figure, or a message
    assert "template" not in doc["layout"]


def test_a_figure_changed_through_plotly_sends_the_change():
    with figures.page(600.0, 420.0):
        fig = figures.loop(np.linspace(0, 1, 50), np.linspace(0, 2, 50), units=("V", "um"))
    assert fig.layout.title.text.startswith("Hysteresis loop")  # plotly.py's API still answers
    fig.update_layout(height=777)
    assert transport.figure_height(fig) == 777
    doc = json.loads(transport.lighten(fig, aspect=0.7).json)
    assert doc["layout"]["height"] == 777
    assert json.loads(fig.to_json())["layout"]["height"] == 777


def test_the_height_is_read_without_building_the_go_figure():
    snap = _snapshot("chapter-6-1-ill-conditioned.json")
    with figures.page(593.0, 400.0, fit=False):
        fig, _ = views.mapping_view(snap)
    h = transport.figure_height(fig)
    assert fig._plotly is None
    assert h == fig.plotly.layout.height and h > 400.0  # the grid grows taller than a small page


def test_a_figure_copies_as_a_figure():
    import copy

    with figures.page(600.0, 420.0):
        fig = figures.message("Loop", "computing...")
    twin = copy.deepcopy(fig)
    assert isinstance(twin, transport.Figure) and twin._plotly is None
    sent = [json.loads(transport.lighten(f, aspect=0.7).json) for f in (twin, fig)]
    assert sent[0] == sent[1]
