"""Identification (eq. 10): recovery, modes, options, bad input."""

import numpy as np
import pytest

import pihyst
from pihyst.errors import DataError, PihystError
from pihyst.model._creep import Creep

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
    res = pihyst.fit(x, z_lagged, lag="auto", max_lag=15, n_play=6, refine=False, skip=0)
    assert res.lag == lag


def test_offset_skip_and_holdout():
    truth = _truth()
    x = _excitation(6000)
    z = truth(x) + 40.0  # a sensor offset
    z[:300] += np.linspace(3, 0, 300)  # a start-up transient
    res = pihyst.fit(x, z, skip=300, train_fraction=0.5, n_play=6, delay=None)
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
        ({"x": np.arange(20.0), "z": np.arange(20.0), "skip": 0}, DataError, "only 20 samples"),
        ({"mode": "fast"}, PihystError, "mode"),
        ({"lag": -1}, PihystError, "lag"),
        ({"skip": 1.5}, PihystError, "skip"),
        ({"skip": "later"}, PihystError, "skip"),
        ({"delay": -0.1}, PihystError, "delay"),
        ({"delay": "soon"}, PihystError, "delay"),
        ({"delay": 0.01, "lag": 3}, PihystError, "not both"),
        ({"max_lag": 3, "max_delay": 0.01}, PihystError, "not both"),
        ({"creep": [0.0]}, PihystError, "creep"),
        ({"creep": "always"}, PihystError, "creep"),
        ({"progress": 3}, PihystError, "progress"),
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
    res = pihyst.fit(x, z, skip=400, n_play=6, n_deadzone=3, refine=False, delay=None)
    expect = np.zeros(6) if kind == "zero" else res.model.r
    assert np.array_equal(res.model.y0, expect)
    assert res.initial_state == kind and res.summary()["initial_state"] == kind
    assert np.max(np.abs(res.residuals[:400])) < 0.5 * np.max(np.abs(
        pihyst.fit(x, z, skip=400, n_play=6, n_deadzone=3, refine=False, delay=None,
                   y0="loop-bottom" if kind == "zero" else "zero").residuals[:400]))


def test_bad_initial_state_name():
    x = random_input(np.random.default_rng(0), 500)
    with pytest.raises(PihystError, match="`y0` must be one of"):
        pihyst.fit(x, x, y0="virgin")


# -- delay, creep, skip, solver report, progress ------------------------------------------------
def _sine_record(n, dt, *, delay=0.0, creep=None, seed=0, noise=0.0, hz=2.0):
    truth = _truth().replace(dt=dt, delay=delay, creep=creep)
    t = np.arange(n) * dt
    x = 6 - 6 * np.cos(2 * np.pi * hz * t) * (0.7 + 0.3 * np.sin(2 * np.pi * 0.13 * t))
    z = truth(x) + np.random.default_rng(seed).normal(0, noise, n)
    return truth, x, z


def test_creep_none_and_integer_delay_give_the_lag_fit_bit_for_bit():
    _, x, z = _sine_record(5000, 1e-3)
    z = np.concatenate([np.full(3, z[0]), z[:-3]])
    kw = dict(n_play=6, n_deadzone=3, skip=100, train_fraction=0.6, refine=False)
    by_lag = pihyst.fit(x, z, lag=3, creep=None, **kw)
    by_delay = pihyst.fit(x, z, delay=3e-3, creep=None, **kw)
    for a, b in ((by_lag.model.w, by_delay.model.w), (by_lag.model.ws, by_delay.model.ws),
                 (by_lag.model.d, by_delay.model.d), (by_lag.fitted, by_delay.fitted)):
        assert np.array_equal(a, b)
    assert by_lag.model.z_offset == by_delay.model.z_offset and by_delay.lag == 3
    # ... and the pre-delay identification: the model on the record cut by the lag, no creep.
    cut = pihyst.fit(x[:-3], z[3:], delay=None, creep=None, **kw)
    assert np.array_equal(cut.model.w, by_lag.model.w) and np.array_equal(cut.model.ws, by_lag.model.ws)
    assert np.array_equal(cut.fitted, by_lag.fitted) and by_lag.creep is None
    assert by_lag.model.delay == 3e-3 and by_lag.model.creep is None


def test_fractional_delay_is_recovered():
    # The truth's structure (thresholds), so that the plays cannot take a small delay for a
    # little more loop width; 10 Hz, so that 0.37 ms is a visible phase.
    truth, x, z = _sine_record(6000, 1e-3, delay=0.37e-3, noise=0.002, hz=10.0)
    d_inv, _ = pihyst.model.invert_saturation(truth.d, truth.ws)
    res = pihyst.fit(x, z, r=truth.r, d=d_inv, n_play=6, n_deadzone=3, creep=None, max_lag=10,
                     z_offset=0.0)
    print(f"\nfractional delay: {res.delay * 1e3:.4f} ms +- {res.delay_uncertainty * 1e3:.2g} ms "
          f"(true 0.37 ms, {res.delay_evaluations} candidates)")
    assert abs(res.delay - 0.37e-3) < 0.05e-3
    assert 0 < res.delay_uncertainty < 0.05e-3 and res.delay_method == "auto"
    assert res.model.delay == res.delay and res.lag == 0
    assert "0.37" in res.report() or "0.36" in res.report() or "0.38" in res.report()


def test_creep_weight_and_time_constant_are_recovered():
    dt = 5e-3
    true = Creep(tau=[8.0], w=[0.25])
    truth, x, z = _sine_record(12000, dt, creep=true, noise=0.001)
    # The truth's structure: with other thresholds the residual would not single out tau.
    d_inv, _ = pihyst.model.invert_saturation(truth.d, truth.ws)
    exact = dict(r=truth.r, d=d_inv, z_offset=0.0)
    res = pihyst.fit(x, z, n_play=6, n_deadzone=3, dt=dt, delay=None, train_fraction=0.5, **exact)
    print(f"\ncreep: tau {res.creep.tau[0]:.3f} s (true 8), weight {res.creep.w[0]:.4f} (true 0.25); "
          f"{res.creep_rule}")
    assert res.creep.size == 1 and abs(res.creep.tau[0] - 8.0) < 0.2 * 8.0
    assert abs(res.creep.w[0] - 0.25) < 0.02 * 0.25
    assert res.creep_rule.startswith("auto, on")
    # A given time constant is used as is; creep=None fits none.
    given = pihyst.fit(x, z, n_play=6, n_deadzone=3, dt=dt, delay=None, creep=[8.0], train_fraction=0.5,
                       **exact)
    assert given.creep.tau.tolist() == [8.0] and abs(given.creep.w[0] - 0.25) < 0.02 * 0.25
    assert given.holdout_rmse < 0.01
    none = pihyst.fit(x, z, n_play=6, n_deadzone=3, dt=dt, delay=None, creep=None, train_fraction=0.5,
                      **exact)
    assert none.creep is None and none.holdout_rmse > 3 * given.holdout_rmse
    # A short training window turns creep off, saying why.
    short = pihyst.fit(x, z, n_play=6, n_deadzone=3, dt=dt, delay=None, train_samples=800)
    assert short.creep is None and "periods" in short.creep_rule


def test_a_given_excitation_period_turns_creep_on_for_a_composite_record():
    """A record joining two excitations (a 2 Hz loop, then a multi-tone) has no spectral line
    with a quarter of the variance, so creep="auto" finds no period; given one, it fits creep."""
    from pihyst.identification._auto import excitation_period

    dt = 5e-3
    truth = _truth().replace(dt=dt, creep=Creep(tau=[8.0], w=[0.25]))
    t = np.arange(9000) * dt
    loop = 6 - 6 * np.cos(2 * np.pi * 2.0 * t[:3000])
    tones = 6 + sum(1.4 * np.sin(2 * np.pi * f * t + f) for f in (0.9, 1.7, 3.1, 4.3))
    x = np.concatenate([loop, tones + (loop[-1] - tones[0]) * np.exp(-t / 0.05)])
    z = truth(x) + np.random.default_rng(1).normal(0, 0.001, x.size)
    d_inv, _ = pihyst.model.invert_saturation(truth.d, truth.ws)
    kw = dict(r=truth.r, d=d_inv, z_offset=0.0, n_play=6, n_deadzone=3, dt=dt, delay=None, train_fraction=0.7)
    assert excitation_period(x[200:], dt) is None
    found = pihyst.fit(x, z, **kw)
    assert found.creep is None and "no clear excitation period" in found.creep_rule
    given = pihyst.fit(x, z, period=0.5, **kw)
    assert given.creep_rule.startswith("auto, on") and "period 0.5 s" in given.creep_rule
    print(f"\ncomposite record: creep tau {given.creep.tau[0]:.3g} s, weight {given.creep.w[0]:.4f}; "
          f"hold-out {given.holdout_rmse:.4f} with the period given, {found.holdout_rmse:.4f} without")
    assert abs(given.creep.w[0] - 0.25) < 0.05 * 0.25 and given.holdout_rmse < 0.5 * found.holdout_rmse
    for bad in (0.0, -1.0, "soon", float("nan")):
        with pytest.raises(pihyst.PihystError, match="period"):
            pihyst.fit(x, z, period=bad, **kw)


def test_auto_skip_waits_for_both_extremes():
    from pihyst.identification._auto import auto_skip

    truth, x, z = _sine_record(8000, 1e-3)  # the extremes within the first 25 % (the bound)
    x = x.copy()
    x[:300] = np.linspace(x[300], x[300], 300)  # held before the excitation starts
    z = truth(x) + np.concatenate([np.linspace(2.0, 0.0, 300), np.zeros(7700)])  # a transient
    k = auto_skip(x)
    lo, hi = x.min(), x.max()
    tol = 0.02 * (hi - lo)
    assert np.all(x[:k - 1] < hi - tol) or np.all(x[:k - 1] > lo + tol)
    assert x[k - 1] >= hi - tol or x[k - 1] <= lo + tol
    res = pihyst.fit(x, z, n_play=6, n_deadzone=3, delay=None, creep=None)
    assert res.skip == k > 300 and res.skip_rule.startswith("auto")
    assert res.train.start == k and "auto: until the input" in res.report()
    assert pihyst.fit(x, z, n_play=6, n_deadzone=3, delay=None, creep=None, skip=10).skip_rule == "given"


def test_progress_is_monotone_and_ends_at_one_and_the_solver_is_reported():
    _, x, z = _sine_record(4000, 1e-3, delay=2e-3, noise=0.002)
    seen = []
    res = pihyst.fit(x, z, n_play=6, n_deadzone=3, max_lag=8, progress=lambda f, s: seen.append((f, s)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and seen[-1][1] == "done"
    assert {"delay scan", "linear stage", "refinement"} <= {s for _, s in seen}
    assert res.refined and res.solver_status in (1, 2, 3, 4) and res.solver_evaluations > 0
    assert res.solver_message and "refinement: status" in res.report()
    s = res.summary()
    for key in ("delay", "delay_uncertainty", "skip_rule", "creep_tau", "creep_w", "solver_status",
                "solver_message", "solver_evaluations", "lag_samples", "train_rmse_pct"):
        assert key in s
    lin = pihyst.fit(x, z, n_play=6, n_deadzone=3, max_lag=8, refine=False)
    assert lin.solver_status is None and lin.solver_message == "not refined"


def test_work_is_bounded_by_the_inputs():
    rng = np.random.default_rng(5)
    x = 3 + 3 * np.sin(np.linspace(0, 40 * np.pi, 5000)) + 0.01 * rng.normal(size=5000)
    z = 0.8 * x
    with pytest.raises(pihyst.PihystError, match="more than 50 operators"):
        pihyst.fit(x, z, dt=1e-3, n_deadzone=1000)
    with pytest.raises(pihyst.PihystError, match="more than 200 operators"):
        pihyst.fit(x, z, dt=1e-3, n_play=100_000)
    with pytest.raises(pihyst.DataError, match="no hold-out would be left"):
        pihyst.fit(x, z, dt=1e-3, train_samples=10**6)


#: In a fresh Python whose BLAS thread counts are left to the libraries: the thread count of every
#: BLAS library inside :func:`single_thread_blas` (the wrapped function imports scipy.optimize, as
#: a fit does) and after it.
_BLAS_PROBE = """
import json, threadpoolctl
import numpy
from pihyst.identification._solver import single_thread_blas
def threads():
    return {i["filepath"]: i["num_threads"] for i in threadpoolctl.threadpool_info()
            if i["user_api"] == "blas"}
def inside():
    import scipy.optimize  # what the fits import first, inside the limit
    return threads()
print(json.dumps({"inside": single_thread_blas(inside)(), "after": threads()}))
"""


def test_single_thread_blas_limits_scipys_own_blas_too():
    """SciPy's OpenBLAS, loaded by the fit itself, runs on one thread inside the limit as NumPy's
    does (the SVDs of least_squares were many times slower on every core of a busy machine)."""
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True, text=True, env=env,
                         check=True)
    seen = json.loads(out.stdout)
    assert len(seen["inside"]) >= 1 and set(seen["inside"].values()) == {1}, seen
    assert set(seen["after"]) == set(seen["inside"])  # the same libraries, none loaded later
    if (os.cpu_count() or 1) > 1:  # the limit is undone after the call: the libraries use every core
        assert max(seen["after"].values()) > 1, seen
