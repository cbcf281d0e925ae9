"""The output lag after the hysteresis (pihyst.model.Lag, docs/output-lag.md, issue 20).

The fused kernels equal the reference path (the lagless model, then docs eq. L1; the inverse of
docs eq. L2, then the lagless inverse) bit for bit; chunked runs equal whole runs; the inverse
tracks its forward model on a multi-rate trajectory; model files round-trip bit for bit and old
files load unchanged; a known hysteresis-plus-lag model is recovered from records at 3 rates.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import pihyst
from pihyst.errors import ModelFileError, ModelValidationError
from pihyst.files import modelfile
from pihyst.model import Lag, lag_filter, lag_inverse, lag_noise_gain
from pihyst.model._operators import thresholds_uniform
from pihyst.rate import RateDependentPI, fit_rate

from .test_fused import _base, _creep, signal
from .test_rate_records import Rec

DT = 1e-3
TAU = 3.3e-3


def _models(delay: float, creep) -> dict:
    m = _base(11).replace(delay=delay, creep=creep, lag=Lag(TAU))
    rm = RateDependentPI.from_rate_independent(m, np.linspace(1e-4, -0.5e-4, m.n_play), v_max=4000.0)
    return {"forward": m, "rate": rm, "inverse": m.inverse(), "rate-inverse": rm.inverse()}


CASES = [(d, c) for d in (0.0, 1e-3, 2.6e-3) for c in (False, True)]


@pytest.mark.parametrize("delay,with_creep", CASES)
def test_fused_kernels_with_a_lag_equal_the_reference_path(delay, with_creep):
    ms = _models(delay, _creep() if with_creep else None)
    x, z = signal(5), signal(6) * 0.9 + 0.1
    a = ms["forward"]._lag_a
    assert a == pytest.approx(np.exp(-DT / TAU), rel=1e-15)
    for kind in ("forward", "rate"):
        m = ms[kind]
        assert np.array_equal(m(x), lag_filter(m.replace(lag=None)(x), a))
    for kind in ("inverse", "rate-inverse"):
        inv = ms[kind]
        plain = (ms["forward"] if kind == "inverse" else ms["rate"]).replace(lag=None).inverse()
        for adv in (True, False):
            assert np.array_equal(inv(z, advance=adv), plain(lag_inverse(z, a), advance=adv))


@pytest.mark.parametrize("delay,with_creep", CASES)
def test_chunked_and_stepped_runs_equal_whole_runs(delay, with_creep):
    ms = _models(delay, _creep() if with_creep else None)
    x = signal(5)
    for kind, m in ms.items():
        whole = m(x)
        s, parts = None, []
        for chunk in np.array_split(x, 9):
            out, s = m.run(chunk, s)
            parts.append(out)
        assert np.array_equal(np.concatenate(parts), whole), kind
        assert m.state_layout.lag == 1 and np.isnan(m.initial_state()[-1])
        st = m.stepper()
        assert np.array_equal([st.step(v) for v in x[:50]], whole[:50]), kind


def _multi_rate(n_each: int = 600) -> np.ndarray:
    """A desired trajectory at 2, 10 and 30 Hz in turn, 1..11 um, smooth joins."""
    t = np.arange(n_each) * DT
    parts = [6.0 - 5.0 * np.cos(2 * np.pi * f * t) for f in (2.0, 10.0, 30.0)]
    return np.concatenate(parts)


def test_inverse_with_the_lag_tracks_its_forward_model_on_a_multi_rate_trajectory():
    z = _multi_rate()
    ms = _models(0.0, _creep())
    m = ms["forward"]
    # Modified PI: eq. 12 with the creep solved per sample after docs eq. L2, exact to rounding.
    assert np.max(np.abs(m(m.inverse()(z)) - z)) < 1e-9
    # Rate-dependent: exact given the forward model's own input rate (eq. 20-21 notes), on an
    # input at the three rates whose output is the target.
    rm = ms["rate"]
    x0 = m.inverse()(z)
    zr = rm(x0)
    x = rm.inverse()(zr, rate=rm.input_rate(x0))
    assert np.max(np.abs(x - x0)) < 1e-9 and np.max(np.abs(rm(x) - zr)) < 1e-9
    # With a delay the inverse advances its (de-lagged) target by the causal predictor: the forward
    # model then tracks the desired trajectory to the predictor's error, as the same model without
    # the lag does (within 10 %: the predictor now extrapolates the lag's high-passed target).
    m = _models(2.6e-3, _creep())["forward"]

    def rms(model) -> float:
        err = (model(model.inverse()(z)) - z)[10:]
        return float(np.sqrt(np.mean(err ** 2)))

    assert rms(m) < 1.1 * rms(m.replace(lag=None))


def test_lag_noise_amplification_is_the_documented_figure():
    a = Lag(TAU).pole(DT)
    noise = np.random.default_rng(0).standard_normal(200_000)
    gain = np.std(lag_inverse(noise, a)) / np.std(noise)
    assert gain == pytest.approx(lag_noise_gain(a), rel=0.01)


def test_model_files_with_a_lag_round_trip_bit_for_bit_and_old_files_are_unchanged():
    x, z = signal(5), signal(6) * 0.9 + 0.1
    for kind, m in _models(2.6e-3, _creep()).items():
        text = modelfile.dumps(m)
        doc = json.loads(text)
        assert doc["lag"] == {"tau": TAU}, kind
        back = modelfile.loads(text)
        u = z if kind.endswith("inverse") else x
        assert np.array_equal(back(u), m(u)), kind
    plain = _base(11).replace(delay=1e-3, creep=_creep())
    old = modelfile.dumps(plain)
    assert "lag" not in json.loads(old)
    assert modelfile.loads(old).lag is None
    doc = json.loads(modelfile.dumps(plain.replace(lag=Lag(TAU))))
    doc["lag"]["order"] = 2
    with pytest.raises(ModelFileError, match=r'unknown key.*"order"'):
        modelfile.loads(json.dumps(doc))
    doc["lag"] = {"tau": -1.0}
    with pytest.raises(ModelFileError, match=r"lag\.tau"):
        modelfile.loads(json.dumps(doc))
    with pytest.raises(ModelValidationError, match="lag tau"):
        Lag(0.0)


# -- identification: a known hysteresis-plus-lag model from records at 3 rates ----------------------


def _triangles(rate: float, amp: float = 12.5, periods: int = 4, rest: int = 200) -> np.ndarray:
    up = np.arange(0.0, amp, rate * DT)
    return np.concatenate([np.zeros(rest)] + [np.concatenate([up, amp - up])] * periods)


def test_known_hysteresis_plus_lag_is_recovered_and_chosen_by_leave_one_rate_out():
    r = thresholds_uniform(12.5, 10)
    true = pihyst.ModifiedPI(r=r, w=[0.55] + [0.05] * 9, dt=DT, lag=Lag(4e-3))
    rates = (100.0, 400.0, 900.0)
    recs = [Rec(x, true(x), DT, f"{v:g}") for v, x in ((v, _triangles(v)) for v in rates)]
    res = fit_rate(recs, creep=None, n_deadzone=1, delay=0.0)
    print("\n" + res.report())
    cmp = res.comparison
    assert cmp.lag_tau == pytest.approx(4e-3, rel=0.03)
    np.testing.assert_allclose(cmp.lag_model.slopes, true.slopes, rtol=0.01)
    assert np.all(cmp.lag_pct < 0.1) and np.all(cmp.loro_lag_pct < 0.1)
    assert np.all(cmp.loro_lag_pct < cmp.loro_ri_pct) and np.all(cmp.loro_lag_pct < cmp.loro_rd_pct)
    assert cmp.chosen == "hysteresis + lag" and res.model.lag is not None
    assert np.all(res.model.c == 0.0)
    summary = json.loads(res.to_json())["comparison"]
    assert summary["chosen"] == "hysteresis + lag" and summary["lag_tau"] == pytest.approx(cmp.lag_tau)
    assert "+ lag %" in res.report() and "model returned: hysteresis + lag" in res.report()
