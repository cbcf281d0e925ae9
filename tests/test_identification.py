"""Identification (eq. 10): recovery, modes, options, bad input."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import DataError, PihystError

from .conftest import random_input


def _truth():
    r = pihyst.thresholds_uniform(12.0, 6)
    W = np.array([0.55, 0.7, 0.8, 0.9, 0.95, 1.0])
    d = [0.0, 3.0, 6.0]
    Ws = np.array([1.0, 0.9, 0.75])
    return pihyst.ModifiedPI(r=r, w=np.diff(W, prepend=0), d=d, ws=np.diff(Ws, prepend=0))


def _excitation(n=6000):
    t = np.arange(n) * 1e-3
    # decaying and growing amplitudes give minor loops over the whole range
    return 6 + 6 * np.sin(2 * np.pi * 3 * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 0.37 * t))


def test_recovers_known_model_from_noiseless_output():
    truth = _truth()
    x = _excitation()
    z = truth(x)
    # dead-zone thresholds in the output domain of the truth, so the structure is exact
    d_inv, _ = pihyst.model.invert_saturation(truth.d, truth.ws)
    res = pihyst.fit(x, z, r=truth.r, d=d_inv, n_play=6, n_deadzone=3, refine=False,
                     mode="unconstrained", z_offset=0.0)
    assert res.train_rmse < 1e-9 * np.ptp(z)
    assert np.allclose(res.model.slopes, truth.slopes, atol=1e-7)
    assert np.allclose(res.model.saturation_slopes, truth.saturation_slopes, atol=1e-7)
    assert np.allclose(res.model.d, truth.d, atol=1e-6)


def test_refinement_never_makes_the_training_error_worse():
    truth = _truth()
    rng = np.random.default_rng(2)
    x = _excitation(4000)
    z = truth(x) + rng.normal(0, 0.01, x.size)
    lin = pihyst.fit(x, z, refine=False, n_play=8)
    ref = pihyst.fit(x, z, refine=True, n_play=8)
    assert ref.train_rmse <= lin.train_rmse + 1e-12
    assert ref.train_rmse < 0.025  # noise 0.01, structure (thresholds) not the truth's


def test_invertible_mode_bounds_slopes_and_unconstrained_may_not():
    # A loop whose true first slope is negative (chapter section 6.1).
    truth = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    x = 5 - 5 * np.cos(np.linspace(0, 10 * np.pi, 3000))
    z = truth(x)
    unc = pihyst.fit(x, z, r=truth.r, n_play=6, n_deadzone=1, mode="unconstrained", refine=False)
    assert unc.model.slopes[0] < 0
    assert np.allclose(unc.model.slopes, truth.slopes, atol=1e-8)
    inv = pihyst.fit(x, z, r=truth.r, n_play=6, n_deadzone=1, mode="invertible")
    assert np.all(inv.model.slopes > 0) and inv.model.is_well_conditioned
    inv.model.inverse()  # does not raise


def test_lag_is_found_automatically():
    truth = _truth()
    x = _excitation(4000)
    z = truth(x)
    lag = 7
    z_lagged = np.concatenate([np.full(lag, z[0]), z[:-lag]])
    res = pihyst.fit(x, z_lagged, lag="auto", max_lag=15, n_play=6, refine=False)
    assert res.lag == lag


def test_offset_skip_and_holdout():
    truth = _truth()
    x = _excitation(6000)
    z = truth(x) + 40.0  # a sensor offset
    z[:300] += np.linspace(3, 0, 300)  # a start-up transient
    res = pihyst.fit(x, z, skip=300, train_fraction=0.5, n_play=6)
    assert res.train.start == 300 and res.holdout.stop == 6000
    assert res.holdout_rmse is not None and res.holdout_rmse_pct < 0.5
    assert res.holdout_residuals.size == res.holdout.stop - res.holdout.start
    text = res.report()
    assert "holdout" in text and "well-conditioned" in text
    s = res.summary()
    assert s["holdout_rmse_pct"] == pytest.approx(res.holdout_rmse_pct)


def test_bipolar_input_uses_an_input_offset():
    truth = _truth()
    x = _excitation(4000)
    z = truth(x)
    res = pihyst.fit(x - 6.0, z, n_play=8)  # same physics, input shifted to +-6
    assert res.model.x_offset == pytest.approx(float((x - 6.0).min()))
    assert res.train_rmse_pct < 0.5


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        ({"x": [0.0, np.nan] * 100, "z": [0.0, 1.0] * 100}, DataError, "non-finite"),
        ({"x": np.zeros(10), "z": np.zeros(11)}, DataError, "same length"),
        ({"x": np.zeros(400), "z": np.zeros(400)}, DataError, "constant"),
        ({"x": np.arange(20.0), "z": np.arange(20.0)}, DataError, "only 20 samples"),
        ({"mode": "fast"}, PihystError, "mode"),
        ({"lag": -1}, PihystError, "lag"),
        ({"skip": 1.5}, PihystError, "skip"),
        ({"train_fraction": 0}, PihystError, "train_fraction"),
        ({"n_play": 0}, PihystError, "n_play"),
    ],
)
def test_bad_input_gives_clear_errors(kwargs, err, match):
    x = random_input(np.random.default_rng(0), 500)
    args = {"x": x, "z": x * 0.8}
    args.update(kwargs)
    with pytest.raises(err, match=match):
        pihyst.fit(args.pop("x"), args.pop("z"), **args)


@pytest.mark.parametrize("kind", ["zero", "loop-bottom"])
def test_initial_state_is_told_apart_by_the_start_up(kind):
    truth = _truth()
    truth = truth.replace(y0=np.zeros(truth.n_play) if kind == "zero" else truth.r.copy())
    t = np.arange(4000) * 1e-3
    x = 6 - 5 * np.cos(2 * np.pi * 4 * np.minimum(t, 3.0))  # starts at 1, covers [1, 11]
    x[:200] = np.linspace(0, 1, 200)  # a ramp from rest
    z = truth(x)
    res = pihyst.fit(x, z, skip=400, n_play=6, n_deadzone=3, refine=False)
    expect = np.zeros(6) if kind == "zero" else res.model.r
    assert np.array_equal(res.model.y0, expect)
    assert res.initial_state == kind and res.summary()["initial_state"] == kind
    assert np.max(np.abs(res.residuals[:400])) < 0.5 * np.max(np.abs(
        pihyst.fit(x, z, skip=400, n_play=6, n_deadzone=3, refine=False,
                   y0="loop-bottom" if kind == "zero" else "zero").residuals[:400]))


def test_bad_initial_state_name():
    x = random_input(np.random.default_rng(0), 500)
    with pytest.raises(PihystError, match="`y0` must be one of"):
        pihyst.fit(x, x, y0="virgin")
