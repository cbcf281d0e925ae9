"""The Loop view's residual axis is scaled to the scored window, not to the skipped start-up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pihyst
from app import figures, session, views

REPO = Path(__file__).resolve().parents[1]


def _snapshot(skip: int, z_spike: float) -> tuple[views.Snapshot, np.ndarray, np.ndarray]:
    doc = session.loads((REPO / "sessions" / "ntu-p885-fit.json").read_bytes())
    data = dict(doc["data"], skip=skip, lag=0)
    model = pihyst.files.modelfile.model_from_dict(doc["model"])
    x = np.asarray(data["x"], float)
    z = np.asarray(model(x), float) + 0.01 * np.sin(np.arange(x.size) * 0.37)  # small residual
    z[:5] += z_spike  # a start-up spike in the skipped samples
    s = views.Snapshot(model=model, excitation=doc["excitation"], actuator=doc["actuator"],
                       mapping_c=doc["mapping_c"], data=data, fit=doc["fit"], arrays={"x": x, "z": z},
                       rate_fit=doc.get("rate_fit"))
    return s, x, z


def test_residual_axis_covers_the_scored_residuals_not_the_skipped_spike():
    s, x, z = _snapshot(skip=200, z_spike=20.0)
    fig, _ = views.loop_view(s)
    lo, hi = fig.layout.yaxis2.range
    residual = s.model(x) - z
    start = views.first_scored(s, x.size)
    scored = residual[start:]
    assert lo <= scored.min() and hi >= scored.max()  # every scored residual is on scale
    assert hi - lo < 0.2 * 20.0  # the 20 um spike at t = 0 is off scale
    assert residual[:5].min() < lo  # (the spike is -20 um: model - measured)


def test_residual_axis_without_skip_covers_the_spike():
    s, x, z = _snapshot(skip=0, z_spike=20.0)
    fig, _ = views.loop_view(s)
    lo, hi = fig.layout.yaxis2.range
    residual = s.model(x) - z
    start = views.first_scored(s, x.size)
    assert lo <= residual[start:].min() and hi >= residual[start:].max()


def test_residual_range_pads_a_constant_residual():
    lo, hi = figures.residual_range(np.full(10, 2.0), 0)
    assert lo < 2.0 < hi


def test_validation_note_is_the_library_score_and_its_name_is_text():
    from pihyst.identification import Record
    from pihyst.identification._validation import score

    s, x, z = _snapshot(skip=200, z_spike=0.0)
    rec = Record(x=x[::-1].copy(), z=z[::-1].copy(), dt=float(s.data["dt"]), name="<b>v</b>.csv", skip="auto")
    s = views.Snapshot(**{**s.__dict__, "validation": rec})
    _, note = views.loop_view(s)
    sc = score(s.model, rec)
    assert "Model on screen against" in note and "in-record" in note
    part = note.split("**Validation record", 1)[1]
    assert f"rmse **{sc.rmse:.4g} um**" in part and f"max error {sc.max_error:.4g} um" in part
    assert "<b>" not in note
