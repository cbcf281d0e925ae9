"""The small runs the workbench shows (pihyst.experiments._live): controller choice, one live
tracking run through the runner, the inverse comparison, and the tracking figure."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
import pytest

import pihyst
from pihyst.actuator import ActuatorParams
from pihyst.experiments import (
    ExperimentSpec,
    compare_inverses,
    feedforward_controller,
    frozen_at_peak_rate,
    inverse_conditioning,
    live_tracking,
    periodic_signal,
    tracking_figure,
)
from pihyst.experiments._controllers import RateIndependent
from pihyst.experiments._runner import ControllerEntry, run
from pihyst.ill_conditioned import SingularityFreePI, singularity_free_from_rest

#: The chapter's ill-conditioned example of section 6.1 (Fig. 16): W = -0.2, -0.1, 0.1, ...
CHAPTER = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
#: A well-conditioned actuator-sized model (um to um).
GOOD = pihyst.ModifiedPI(r=[0.0, 2.0, 4.0, 6.0], w=[0.8, 0.15, 0.1, 0.05])


def loop(top: float = 10.0, n: int = 200) -> np.ndarray:
    up = np.linspace(0.0, top, n)
    return np.concatenate([up, up[::-1], up, up[::-1]])


def test_controller_choice_follows_the_model_kind_and_its_conditioning():
    assert feedforward_controller(GOOD, 1.5).name == "rate-independent"
    ill = feedforward_controller(CHAPTER.replace(y0=np.full(6, 0.1)), 1.5)
    assert ill.name == "with mapping" and np.all(ill.model.y0 == 0)  # from the de-energised state
    rate = pihyst.RateDependentPI.from_rate_independent(GOOD, np.full(4, 1e-5), v_max=5000.0)
    assert feedforward_controller(rate, 1.5).name == "rate-dependent"
    with pytest.raises(pihyst.PihystError, match="predictor"):
        feedforward_controller(GOOD, 1.5, predictor="psychic")
    with pytest.raises(pihyst.PihystError, match="inverse-modified-pi"):
        feedforward_controller(GOOD.inverse(), 1.5)


def test_inverse_conditioning_of_both_forward_kinds():
    assert inverse_conditioning(GOOD)[0]
    ok, why = inverse_conditioning(CHAPTER)
    assert not ok and why == pihyst.ill_conditioned.diagnose(CHAPTER).explanation
    bad_rate = pihyst.RateDependentPI.from_rate_independent(GOOD, np.full(4, -1e-2), v_max=5000.0)
    ok, why = inverse_conditioning(bad_rate)
    assert not ok and why.startswith("Ill-conditioned: ") and "is not positive" in why


def test_live_tracking_is_the_runners_steady_run_of_that_controller():
    params = ActuatorParams()
    live = live_tracking(GOOD, params, waveform="triangle", frequency_hz=4.0, pp_um=10.0, duration_s=0.5)
    assert live.controller == "rate-independent" and live.advanced == "none"
    # the same run made by hand through the runner: same command, same noise, same numbers
    sig = periodic_signal("triangle", 4.0, pp_um=10.0, mean_um=6.25)
    ctrl = RateIndependent(GOOD, pihyst.actuator.Actuator(params).nominal_gain_um_per_v)
    spec = ExperimentSpec(name="live", signals=(sig,), controllers=(ctrl.name,), protocols=("steady",),
                          seed=1, duration_s=0.5, lead_in_s=0.5, ramp_s=0.1, actuator=params)
    ref = run(spec, {ctrl.name: ControllerEntry(lambda _c: ctrl)})
    tr = ref.traces[(sig.label, ctrl.name, "steady")]
    np.testing.assert_array_equal(live.measured, tr["measured"])
    np.testing.assert_array_equal(live.desired, tr["desired"])
    assert live.t.size == round(0.5 / params.dt) and live.t[0] == 0.0
    assert live.score.rmse == pytest.approx(float(ref.table["rmse_um"].iloc[0]), rel=1e-12)
    assert live.score.max_error == pytest.approx(float(ref.table["max_error_um"].iloc[0]), rel=1e-12)
    assert np.min(live.desired) == pytest.approx(1.25, abs=1e-6)  # clear of the rest
    delayed = live_tracking(GOOD.replace(delay=0.8e-3), params, duration_s=0.2)
    assert delayed.advanced == "desired" and delayed.delay_s == 0.8e-3
    with pytest.raises(pihyst.PihystError, match="waveform"):
        live_tracking(GOOD, params, waveform="sawtooth")


def test_compare_inverses_of_a_well_conditioned_model_is_eq13_alone_and_exact():
    cmp = compare_inverses(GOOD, loop(), c=0.05)
    assert cmp.exact and [r.key for r in cmp.runs] == ["inverse"] and not cmp.failed
    np.testing.assert_allclose(cmp.runs[0].output, cmp.desired, atol=1e-9)


def test_compare_inverses_of_the_chapter_example():
    x = loop()
    cmp = compare_inverses(CHAPTER, x, c=0.05, skip=x.size // 2)
    assert not cmp.exact
    runs = {r.key: r for r in cmp.runs}
    assert list(runs) == ["eq13", "singularity-free", "exact"] and not cmp.failed
    np.testing.assert_array_equal(cmp.desired, CHAPTER(x))
    # the forced eq. 13 parameters are no inverse (Fig. 17); the two true inverses are
    assert runs["eq13"].score.max_error > 0.05
    assert runs["singularity-free"].score.max_error < 1e-3 and runs["exact"].score.max_error < 1e-6
    assert runs["singularity-free"].label == "singularity-free controller (c = 0.05)"
    flat = pihyst.ModifiedPI(r=[0, 1, 2, 3], w=[-0.2, 0.2, 0.3, 0.1])  # W = -0.2, 0, 0.3, 0.4
    cmp = compare_inverses(flat, x, c=0.05)
    assert "eq13" not in [r.key for r in cmp.runs]
    assert cmp.failed == ("forced eq. 13: a slope is exactly zero, eq. 13 divides by zero",)


def test_singularity_free_from_rest_ignores_the_models_initial_state():
    m = CHAPTER.replace(y0=np.full(6, 0.2))
    z = CHAPTER(loop())
    sf = singularity_free_from_rest(m, x_min=0.0, x_max=10.0, c=0.05)
    ref = SingularityFreePI(CHAPTER, x_min=0.0, x_max=10.0, c=0.05)
    np.testing.assert_array_equal(sf(z), ref(z))
    assert np.all(sf.model.y0 == 0)


def test_frozen_at_peak_rate():
    assert frozen_at_peak_rate(GOOD, loop()) == (GOOD, None)
    rate = pihyst.RateDependentPI.from_rate_independent(GOOD, np.full(4, 1e-5), v_max=5000.0)
    x = loop()
    m, v = frozen_at_peak_rate(rate, x)
    assert v == pytest.approx(float(np.max(rate.input_rate(x))))
    np.testing.assert_array_equal(m.w, rate.at_rate(v).w)


def test_tracking_figure_draws_desired_measured_and_errors_and_is_valid_plotly():
    t = np.arange(5) * 1e-3
    d = np.array([1.0, 2.0, 3.0, 2.0, 1.0])
    traces = {"b": {"t": t, "desired": d, "measured": d + 0.1},
              "a": {"t": t, "desired": d, "measured": d - 0.2}}
    fig = tracking_figure(traces, title="Tracking: x")  # validated by plotly.py
    assert isinstance(fig, go.Figure) and [tr.name for tr in fig.data] == ["desired", "a", "a", "b", "b"]
    np.testing.assert_allclose(fig.data[2].y, -0.2)
    np.testing.assert_allclose(fig.data[4].y, 0.1)
    assert fig.data[2].yaxis == "y2" and fig.layout.title.text == "Tracking: x"
    assert fig.data[1].line.color != fig.data[3].line.color
