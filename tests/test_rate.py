"""Rate-dependent modified PI (eq. 15-21): kernels, properties, inverse, model files, identification."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pihyst.errors import DataError, IllConditionedError, ModelFileError, ModelValidationError, PihystError
from pihyst.files import modelfile
from pihyst.model._modified import ModifiedPI
from pihyst.model._operators import thresholds_uniform
from pihyst.rate import InverseRateDependentPI, RateDependentPI, fit_rate, record_rate
from pihyst.rate import _kernels as rk

from .c_driver import needs_cc, run_c

DT = 1e-3


def random_model(rng, *, well_conditioned=True, v_max=None) -> RateDependentPI:
    """Random parameters; well-conditioned ones have positive slopes over [0, v_max]."""
    n = int(rng.integers(2, 9))
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.2, n - 1))])
    v_max = float(rng.uniform(200.0, 1000.0)) if v_max is None else v_max
    lo = 0.05 if well_conditioned else -0.5
    W0 = rng.uniform(lo, 1.5, n)
    W1 = rng.uniform(lo, 1.5, n)
    m_sat = int(rng.integers(1, 4))
    d = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 3.0, m_sat - 1))])
    Ws = rng.uniform(0.3, 1.2, m_sat)
    return RateDependentPI(
        r=r, w=np.diff(W0, prepend=0.0), c=(W1 - W0) / v_max, v_max=v_max,
        d=d, ws=np.diff(Ws, prepend=0.0), dt=DT,
        x_offset=float(rng.uniform(-1, 1)), z_offset=float(rng.uniform(-1, 1)),
    )


def random_input(rng, n=3000) -> np.ndarray:
    """Sums of sines whose rates reach past 1000 um/s (so clipping at v_max is exercised)."""
    t = np.arange(n) * DT
    x = np.full(n, 5.0)
    for _ in range(3):
        f = rng.uniform(0.5, 25.0)
        a = rng.uniform(0.5, 4.0)
        x += a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return x


def realistic_model() -> RateDependentPI:
    """Slopes and rate coefficients of the size a 12.5 um p-p identification gives."""
    W = np.array([0.55, 0.75, 0.85, 0.95, 1.02, 1.08, 1.12, 1.15, 1.18, 1.2])
    c = np.array([-2.5, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.0, 1.0]) * 1e-4
    return RateDependentPI(
        r=thresholds_uniform(14.0, 10), w=np.diff(W, prepend=0.0), c=c, v_max=800.0,
        d=[0.0, 4.0, 8.0, 12.0], ws=[1.0, -0.05, -0.05, -0.03], dt=DT,
    )


def triangle(rate, *, amplitude=10.0, periods=2) -> np.ndarray:
    """A triangle from 0 to ``amplitude`` and back at constant ``|dx/dt| = rate``."""
    step = rate * DT
    half = round(amplitude / step)
    up = np.arange(half + 1) * step
    one = np.concatenate([up, up[-2:0:-1]])
    return np.concatenate([np.tile(one, periods), [0.0]])


# -- kernels against plain loops ---------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_forward_kernel_matches_reference_loop(seed):
    rng = np.random.default_rng(seed)
    m = random_model(rng, v_max=float(rng.uniform(100, 600)))
    x = random_input(rng, 800)
    z, st = m.run(x)
    zr, str_ = rk.rate_forward_reference(
        x, m.r, m.w, m.c, m.v_max, m.dt, m.initial_state(), m.d, m.ws, m.x_offset, m.z_offset
    )
    np.testing.assert_allclose(z, zr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(st, str_, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("rate", ["desired", "explicit"])
def test_inverse_kernel_matches_reference_loop(seed, rate):
    rng = np.random.default_rng(100 + seed)
    m = random_model(rng)
    z = m(random_input(rng, 600))
    inv = m.inverse()
    v = "desired" if rate == "desired" else rng.uniform(0, 1.2 * m.v_max, z.size)
    x, st = inv.run(z, rate=v)
    xr, str_ = rk.rate_inverse_reference(
        z, v, m.r, m.w, m.c, m.v_max, m.dt, inv.initial_state(), *inv.saturation_inverse,
        m.z_offset, m.x_offset,
    )
    np.testing.assert_allclose(x, xr, rtol=0, atol=1e-12 * max(1.0, np.abs(xr).max()))
    np.testing.assert_allclose(st[:-1], str_[:-1], rtol=0, atol=1e-12 * max(1.0, np.abs(xr).max()))
    assert st[-1] == str_[-1] == z[-1]


# -- properties -------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(8))
def test_zero_rate_coefficients_equal_the_rate_independent_model(seed):
    rng = np.random.default_rng(200 + seed)
    m = random_model(rng).replace(c=None)
    ri = m.rate_independent()
    x = random_input(rng, 1000)
    assert np.array_equal(m(x), ri(x))
    assert np.array_equal(m.at_rate(500.0).w, m.w)
    z = ri(x)
    np.testing.assert_allclose(m.inverse()(z), ri.inverse()(z), rtol=0, atol=1e-11)


def test_from_rate_independent_keeps_the_zero_rate_part():
    rng = np.random.default_rng(3)
    base = random_model(rng).rate_independent()
    m = RateDependentPI.from_rate_independent(base, np.full(base.n_play, 1e-4), v_max=500.0)
    assert np.array_equal(m.w, base.w) and np.array_equal(m.d, base.d)
    np.testing.assert_allclose(m.slopes_at(500.0), base.slopes + 0.05, atol=1e-15)


def test_constant_rate_triangle_runs_at_that_rate():
    """On a constant-|dx/dt| input the model is the rate-independent model frozen at that rate."""
    m = realistic_model()
    x = triangle(400.0)
    np.testing.assert_allclose(m(x)[1:], m.at_rate(400.0)(x)[1:], rtol=0, atol=1e-12)
    v = m.input_rate(x)
    assert v[0] == 0.0 and np.allclose(v[1:], 400.0)


def test_rate_is_clipped_at_v_max():
    m = realistic_model()
    x = triangle(400.0)
    fast = m.replace(v_max=250.0)
    np.testing.assert_allclose(fast(x)[1:], m.at_rate(250.0)(x)[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.slopes_at(1e4), fast.slopes_at(250.0))


@pytest.mark.parametrize("seed", range(4))
def test_streaming_chunks_and_steps_equal_the_whole_run(seed):
    rng = np.random.default_rng(300 + seed)
    m = random_model(rng)
    x = random_input(rng, 700)
    whole, end = m.run(x)
    cuts = np.sort(rng.choice(np.arange(1, x.size), 5, replace=False))
    parts, st = [], None
    for chunk in np.split(x, cuts):
        out, st = m.run(chunk, st)
        parts.append(out)
    assert np.array_equal(np.concatenate(parts), whole)
    assert np.array_equal(st[:-1], end[:-1]) and st[-1] == end[-1] == x[-1]
    stepper = m.stepper()
    assert np.array_equal([stepper.step(v) for v in x], whole)
    s, outs = None, []
    for v in x[:50]:
        o, s = m.step(v, s)
        outs.append(o)
    assert np.array_equal(outs, whole[:50])

    inv = m.inverse()
    true_rate = m.input_rate(x)
    for rate in ("desired", true_rate):
        xi, iend = inv.run(whole, rate=rate)
        parts, st = [], None
        for zc, vc in zip(np.split(whole, cuts), np.split(true_rate, cuts), strict=True):
            out, st = inv.run(zc, st, rate=rate if isinstance(rate, str) else vc)
            parts.append(out)
        assert np.array_equal(np.concatenate(parts), xi)
        assert np.array_equal(st[:-1], iend[:-1])
        stepper = inv.stepper()
        if isinstance(rate, str):
            stepped = [stepper.step(v) for v in whole]
        else:
            stepped = [stepper.step(v, q) for v, q in zip(whole, rate, strict=True)]
        assert np.array_equal(stepped, xi)
    x1, s1 = inv.step(whole[0], None)
    assert x1 == inv(whole[:1])[0] and s1.size == m.n_play + 1


@pytest.mark.parametrize("seed", range(25))
def test_inverse_with_the_true_input_rate_is_the_identity(seed):
    rng = np.random.default_rng(400 + seed)
    m = random_model(rng)
    x = random_input(rng, 2000)
    z = m(x)
    xi = m.inverse()(z, rate=m.input_rate(x))
    np.testing.assert_allclose(xi, x, rtol=0, atol=1e-9)


def test_ill_conditioned_model_has_no_unforced_inverse():
    m = realistic_model()
    assert m.is_well_conditioned
    bad = m.replace(c=m.c * 20)  # W_h0(v_max) = 0.55 - 4 < 0
    assert not bad.is_well_conditioned
    with pytest.raises(IllConditionedError, match="W_h0") as e:
        bad.inverse()
    assert e.value.part == "play" and 0 in e.value.indices
    forced = bad.inverse(force=True)
    assert forced.forced and not m.inverse(force=True).forced
    unbounded = m.replace(v_max=np.inf)
    with pytest.raises(IllConditionedError, match="v_max"):
        unbounded.inverse()
    assert m.replace(c=np.abs(m.c), v_max=np.inf).is_well_conditioned


def test_inverse_with_desired_rate_tracks_closely():
    """A controller only knows the desired trajectory's rate; the error it costs, measured.

    On 12.5 um p-p sinusoids the desired-rate inverse removes about 3/4 of the error of
    ignoring rate (the zero-rate inverse): measured rmse 0.004, 0.050, 0.112 um at 1, 10,
    19 Hz against 0.022, 0.225, 0.428 um.
    """
    m = realistic_model()
    inv = m.inverse()
    t = np.arange(0, 2.0, DT)
    for f in (1.0, 10.0, 19.0):
        zd = 6.4 + 6.25 * np.sin(2 * np.pi * f * t - np.pi / 2)
        err = {}
        for name, rate in (("desired", "desired"), ("zero", np.zeros_like(zd))):
            e = (m(inv(zd, rate=rate)) - zd)[t >= 1.0]
            err[name] = float(np.sqrt(np.mean(e**2)))
        assert err["desired"] < 0.3 * err["zero"], (f, err)
        assert err["desired"] < 0.015 * np.ptp(zd), (f, err)


def test_parameters_at_follow_eq_21():
    m = realistic_model()
    inv = m.inverse()
    rp, wp = inv.parameters_at(300.0)
    frozen = m.at_rate(300.0).inverse()
    np.testing.assert_allclose(rp, frozen.r, atol=1e-14)
    np.testing.assert_allclose(wp, frozen.w, atol=1e-14)
    assert isinstance(inv.at_rate(300.0), type(frozen))
    assert inv.inverse() is m
    assert inv.input_unit == m.output_unit and inv.output_unit == m.input_unit


def test_validation_errors_quote_the_bad_value():
    with pytest.raises(ModelValidationError, match="one rate coefficient per play operator"):
        RateDependentPI(r=[0.0, 1.0], w=[0.5, 0.5], c=[1e-4])
    with pytest.raises(ModelValidationError, match="finite"):
        RateDependentPI(r=[0.0, 1.0], w=[0.5, 0.5], c=[1e-4, np.nan])
    with pytest.raises(ModelValidationError, match="v_max"):
        RateDependentPI(r=[0.0, 1.0], w=[0.5, 0.5], v_max=-1.0)
    with pytest.raises(ModelValidationError, match="strictly increasing"):
        RateDependentPI(r=[0.0, 2.0, 1.0], w=[0.5, 0.5, 0.1])
    m = realistic_model()
    with pytest.raises(ModelValidationError, match="11 values"):
        m.run([1.0, 2.0], state=np.zeros(10))
    with pytest.raises(ModelValidationError, match="must be finite"):
        m.run([1.0], state=np.concatenate([np.zeros(10), [np.inf]]))
    inv = m.inverse()
    with pytest.raises(ModelValidationError, match="sample 1 is -1"):
        inv.run([1.0, 2.0], rate=[0.0, -1.0])
    with pytest.raises(ModelValidationError, match="one rate per sample"):
        inv.run([1.0, 2.0], rate=[0.0])
    with pytest.raises(ModelValidationError, match="desired"):
        inv.run([1.0, 2.0], rate="own")
    with pytest.raises(ModelValidationError, match="RateDependentPI"):
        InverseRateDependentPI(m.rate_independent())


# -- model files ------------------------------------------------------------------------------
def test_model_files_round_trip(tmp_path):
    m = realistic_model().replace(x_offset=0.25, z_offset=-0.5, input_unit="um", output_unit="nm")
    back = modelfile.load(modelfile.save(m, tmp_path / "rate.json"))
    assert isinstance(back, RateDependentPI)
    for name in ("r", "w", "y0", "d", "ws", "c"):
        assert np.array_equal(getattr(back, name), getattr(m, name))
    assert (back.v_max, back.x_offset, back.z_offset, back.output_unit) == (800.0, 0.25, -0.5, "nm")
    doc = json.loads(modelfile.dumps(m))
    assert doc["kind"] == "rate-dependent-pi" and doc["rate"]["v_max"] == 800.0

    inv = m.inverse()
    iback = modelfile.loads(modelfile.dumps(inv))
    assert isinstance(iback, InverseRateDependentPI) and not iback.forced
    z = m(random_input(np.random.default_rng(0), 300))
    assert np.array_equal(iback(z), inv(z))
    idoc = json.loads(modelfile.dumps(inv))
    assert idoc["units"] == {"input": "nm", "output": "um"}
    assert idoc["offset"] == {"input": -0.5, "output": 0.25}

    unbounded = json.loads(modelfile.dumps(m.replace(v_max=np.inf, c=np.abs(m.c))))
    assert unbounded["rate"]["v_max"] is None
    assert modelfile.model_from_dict(unbounded).v_max == np.inf


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.pop("rate"), '"rate" object'),
        (lambda d: d["rate"].update(c=[1e-4]), "one rate coefficient"),
        (lambda d: d["rate"].update(c="x"), '"rate.c" must be a non-empty list'),
        (lambda d: d["rate"]["c"].__setitem__(0, "a"), r'"rate.c"\[0\] must be a number'),
        (lambda d: d["rate"].update(v_max=-3), "v_max"),
        (lambda d: d["rate"].update(v_max="fast"), '"rate.v_max" must be a finite number'),
        (lambda d: d["play"].update(r=[0, 2, 1] + [3] * 7), "strictly increasing"),
    ],
)
def test_bad_model_files_are_rejected(edit, message):
    doc = json.loads(modelfile.dumps(realistic_model()))
    edit(doc)
    with pytest.raises(ModelFileError, match=message):
        modelfile.model_from_dict(doc)


def test_inverse_model_file_checks_conditioning_and_forced_flag():
    bad = realistic_model().replace(c=realistic_model().c * 20)
    doc = json.loads(modelfile.dumps(bad.inverse(force=True)))
    assert doc["forced"] is True
    assert modelfile.model_from_dict(doc).forced
    doc["forced"] = False
    with pytest.raises(ModelFileError, match="ill-conditioned"):
        modelfile.model_from_dict(doc)
    doc["forced"] = "yes"
    with pytest.raises(ModelFileError, match='"forced" must be true or false'):
        modelfile.model_from_dict(doc)


# -- identification (section 4.2) ---------------------------------------------------------------
RATES = (25.0, 125.0, 250.0, 400.0, 550.0, 750.0)


def test_fit_rate_recovers_a_known_model():
    m = realistic_model()
    records = [(x, m(x)) for x in (triangle(v, amplitude=12.5) for v in RATES)]
    res = fit_rate(records, r=m.r, d=m.d, ws=m.ws)
    np.testing.assert_allclose(res.rates, RATES, rtol=1e-12)
    np.testing.assert_allclose(res.intercepts, m.W_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.coefficients, m.c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.slopes_per_rate, m.slopes_at(np.array(RATES)), atol=1e-9)
    assert np.all(res.r_squared > 1 - 1e-9)
    assert np.all(res.record_rmse < 1e-9) and np.all(res.line_rmse < 1e-9)
    assert res.model.v_max == max(RATES)
    np.testing.assert_allclose(res.line(np.array([0.0, 100.0])), m.slopes_at(np.array([0.0, 100.0])),
                               atol=1e-9)
    text = res.report()
    assert "R^2" in text and "750" in text
    assert json.loads(res.to_json())["n_records"] == len(RATES)
    # Same through a base model and dict records with explicit rates.
    base = m.rate_independent()
    res2 = fit_rate([{"x": x, "z": z, "rate": v} for (x, z), v in zip(records, RATES, strict=True)],
                    base=base)
    np.testing.assert_allclose(res2.coefficients, m.c, atol=1e-12)


def test_fit_rate_joint_uses_each_samples_rate():
    """The joint fit recovers a model from records whose rate varies within each record
    (sinusoids), where per-record lines cannot; on constant-rate records both are exact."""
    m = realistic_model()
    t = np.arange(3000) * DT
    sines = [6.5 - 6.5 * np.cos(2 * np.pi * f * t) for f in (2.0, 9.0, 17.0)]
    records = [(x, m(x)) for x in sines]
    joint = fit_rate(records, r=m.r, d=m.d, ws=m.ws, method="joint", v_max=800.0)
    assert joint.method == "joint"
    np.testing.assert_allclose(joint.model.W_hat, m.W_hat, atol=1e-9)
    np.testing.assert_allclose(joint.model.c, m.c, atol=1e-12)
    assert np.all(joint.line_rmse < 1e-9)
    lines = fit_rate(records, r=m.r, d=m.d, ws=m.ws, v_max=800.0)
    assert np.all(lines.line_rmse > 1e-3)
    # The Fig. 11 figures are the per-record slopes and their lines for both methods.
    np.testing.assert_allclose(joint.slopes_per_rate, lines.slopes_per_rate)
    np.testing.assert_allclose(joint.intercepts, lines.intercepts)
    tri = [(x, m(x)) for x in (triangle(v, amplitude=12.5) for v in RATES)]
    res = fit_rate(tri, r=m.r, d=m.d, ws=m.ws, method="joint")
    np.testing.assert_allclose(res.model.c, m.c, atol=1e-12)
    assert "joint" in res.report() and res.summary()["method"] == "joint"
    with pytest.raises(PihystError, match="'sideways'"):
        fit_rate(tri, r=m.r, d=m.d, ws=m.ws, method="sideways")


def test_fit_rate_keeps_slopes_positive_over_the_rate_range():
    m = realistic_model()
    # Slopes that the plain lines would drive below zero at v_max.
    steep = m.replace(c=np.where(np.arange(10) == 0, -9e-4, m.c), v_max=np.inf)
    records = [(x, steep(x)) for x in (triangle(v, amplitude=12.5) for v in RATES)]
    free = fit_rate(records, r=m.r, d=m.d, ws=m.ws, positive=False, v_max=800.0)
    assert free.model.slopes_at(800.0)[0] < 0
    kept = fit_rate(records, r=m.r, d=m.d, ws=m.ws, v_max=800.0)
    ends = kept.model.slopes_at(np.array([0.0, 800.0]))
    assert np.all(ends > 0) and kept.model.is_well_conditioned
    kept.model.inverse()
    assert kept.r_squared[0] < 1.0
    np.testing.assert_allclose(kept.coefficients[1:], m.c[1:], atol=1e-12)


def test_fit_rate_r_squared_reports_curvature():
    """Slopes quadratic in rate: the straight line explains less, and R^2 says so."""
    m = realistic_model()
    records = []
    for v in RATES:
        x = triangle(v, amplitude=12.5)
        curved = m.replace(w=m.weights_at(0.0) + np.diff(m.c, prepend=0.0) * v**2 / 750.0, c=None)
        records.append((x, curved(x)))
    res = fit_rate(records, r=m.r, d=m.d, ws=m.ws, positive=False)
    assert np.all(res.r_squared[m.c != 0] < 0.999) and np.all(res.r_squared[m.c != 0] > 0.8)


def test_record_rate_is_the_ramp_rate():
    assert record_rate(triangle(300.0), DT) == pytest.approx(300.0)
    saw = np.tile(np.arange(50) * 0.2, 4)  # fly-back every 50 samples
    assert record_rate(saw, DT) == pytest.approx(200.0)
    # A rest before the ramps does not count (the whole record's median would be 0).
    rested = np.concatenate([np.zeros(1000), triangle(300.0)])
    assert record_rate(rested, DT) == pytest.approx(300.0)


def test_fit_rate_data_errors():
    m = realistic_model()
    x = triangle(100.0, amplitude=12.5)
    good = (x, m(x))
    with pytest.raises(DataError, match="2 or more"):
        fit_rate([good], r=m.r, d=m.d, ws=m.ws)
    with pytest.raises(DataError, match="different rates"):
        fit_rate([good, good], r=m.r, d=m.d, ws=m.ws)
    small = triangle(200.0, amplitude=3.0)
    with pytest.raises(DataError, match="does not determine every play slope"):
        fit_rate([good, (small, m(small))], r=m.r, d=m.d, ws=m.ws)
    with pytest.raises(DataError, match="same length"):
        fit_rate([good, (x, m(x)[:-1])], r=m.r, d=m.d, ws=m.ws)
    with pytest.raises(DataError, match="not finite"):
        fit_rate([good, (x, np.full(x.size, np.nan))], r=m.r, d=m.d, ws=m.ws)
    with pytest.raises(IllConditionedError, match="saturation"):
        fit_rate([good, good], r=m.r, d=[0.0, 1.0], ws=[1.0, -2.0])
    with pytest.raises(ValueError, match="`r`"):
        fit_rate([good, good], d=m.d)
    # Without base, r, d and ws it identifies from records (tests/test_rate_records.py), which
    # needs the sample period of (x, z) pairs.
    with pytest.raises(ValueError, match="`dt`"):
        fit_rate([good, good])
    assert isinstance(m.rate_independent(), ModifiedPI)


# -- C export ----------------------------------------------------------------------------------

C_DRIVER = r"""
#include <stdio.h>
#include "model.h"
int main(void) {
    rdpi_state a, b;
    rdpi_init(&a);
    rdpi_init(&b);
    double z, v;
    while (scanf("%lf %lf", &z, &v) == 2) {
        double x = rdpi_inverse_step(&a, z);
        double zf = rdpi_forward_step(&a, x);
        double xr = rdpi_inverse_step_rate(&b, z, v);
        printf("%.17g %.17g %.17g\n", x, zf, xr);
    }
    return 0;
}
"""


@needs_cc
@pytest.mark.parametrize("seed", range(3))
def test_c_export_matches_python(tmp_path, seed):
    from pihyst.files.export import export_c

    rng = np.random.default_rng(500 + seed)
    m = random_model(rng)
    if seed == 2:
        m = m.replace(c=np.abs(m.c), v_max=np.inf)
    x = random_input(rng, 1500)
    z = m(x)
    v = m.input_rate(x)
    lines = (f"{a!r} {b!r}" for a, b in zip(z.tolist(), v.tolist(), strict=True))
    got = run_c(tmp_path, "model.h", export_c(m if seed else m.inverse(), "rdpi"), C_DRIVER, lines)
    inv = m.inverse()
    x_desired = inv(z)
    assert got.shape == (z.size, 3)
    assert np.max(np.abs(got[:, 0] - x_desired)) <= 1e-9
    assert np.max(np.abs(got[:, 1] - m(x_desired))) <= 1e-9
    assert np.max(np.abs(got[:, 2] - inv(z, rate=v))) <= 1e-9
    assert np.max(np.abs(got[:, 2] - x)) <= 1e-9


@needs_cc
@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 0.3, 2.6])
@pytest.mark.parametrize("with_creep", [False, True])
def test_c_export_with_delay_and_creep_matches_python(tmp_path, delay_samples, with_creep):
    # docs/delay-and-creep.md: the forward header's delay line and creep states, the inverse's
    # causal predictor and exact per-sample creep solve, against the Python rate models.
    from pihyst.files.export import export_c
    from pihyst.model._creep import Creep

    rng = np.random.default_rng(700 + int(delay_samples * 10) + 100 * with_creep)
    base = random_model(rng)
    creep = Creep([0.01, 0.3], [0.05, -0.03], [0.0, 0.2]) if with_creep else None
    m = base.replace(delay=delay_samples * DT, creep=creep)
    x = random_input(rng, 1500)
    z = m(x)
    v = m.input_rate(x)
    lines = [f"{a!r} {b!r}" for a, b in zip(z.tolist(), v.tolist(), strict=True)]
    inv = m.inverse()
    x_desired = inv(z)
    x_rate = inv(z, rate=v)
    for exported in (m, inv):
        got = run_c(tmp_path, "model.h", export_c(exported, "rdpi"), C_DRIVER, lines)
        assert got.shape == (z.size, 3)
        assert np.max(np.abs(got[:, 0] - x_desired)) <= 1e-9
        assert np.max(np.abs(got[:, 1] - m(x_desired))) <= 1e-9
        assert np.max(np.abs(got[:, 2] - x_rate)) <= 1e-9
    if delay_samples == 0.0:
        # Without a delay the explicit-rate inverse of the true input rate is exact, creep or not.
        assert np.max(np.abs(got[:, 2] - x)) <= 1e-9


def test_c_export_refuses_forced_inverses():
    from pihyst.errors import PihystError
    from pihyst.files.export import export_c

    bad = realistic_model().replace(c=realistic_model().c * 20)
    with pytest.raises(IllConditionedError):
        export_c(bad)
    with pytest.raises(PihystError, match="forced"):
        export_c(bad.inverse(force=True))


def test_fit_rate_estimates_a_fractional_delay_and_aligns_by_it():
    m = realistic_model()
    true_delay = 2.4 * m.dt
    delayed_m = m.replace(delay=true_delay)
    records = [(x, delayed_m(x)) for x in (triangle(v, amplitude=12.5) for v in RATES)]
    seen = []
    res = fit_rate(records, r=m.r, d=m.d, ws=m.ws, delay="auto", max_delay=10 * m.dt, skip=20,
                   progress=lambda f, s: seen.append(f))
    print(f"\nfit_rate delay {res.delay * 1e3:.4f} ms (true {true_delay * 1e3:.4f} ms) "
          f"+- {res.delay_uncertainty * 1e3:.2g} ms")
    # The per-record fits hold the slopes constant where the truth's rate dips at the reversals,
    # which biases the estimate by about a tenth of a sample.
    assert abs(res.delay - true_delay) < 0.25 * m.dt
    assert res.model.delay == res.delay and res.lag == round(res.delay / m.dt) and res.delay_method == "auto"
    np.testing.assert_allclose(res.intercepts, m.W_hat, rtol=0, atol=0.02 * np.max(m.W_hat))
    assert seen == sorted(seen) and seen[-1] == 1.0
    assert "delay" in res.report() and res.summary()["delay"] == res.delay
    # A given delay is used as is; lag is its alias in samples.
    given = fit_rate(records, r=m.r, d=m.d, ws=m.ws, delay=true_delay, skip=20)
    assert given.delay == true_delay and given.delay_method == "given"
    assert np.all(given.line_rmse <= res.line_rmse * 1.5)
    assert fit_rate(records, r=m.r, d=m.d, ws=m.ws, lag=2, skip=20).delay == 2 * m.dt


def test_weight_rates_rate_ends_and_kernel_parameters_are_the_models_own():
    m = RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.6, 0.3, 0.2], c=[2e-4, 1e-4, 3e-4], v_max=800.0)
    assert np.array_equal(m.weight_rates, np.diff(m.c, prepend=0.0))  # eq. 17 differenced (eq. 18)
    np.testing.assert_allclose(m.weight_rates, [2e-4, -1e-4, 2e-4], rtol=1e-12)
    for v in (0.0, 120.0, 800.0):
        assert np.array_equal(m.weights_at(v), m.w + v * m.weight_rates)
    np.testing.assert_allclose(np.cumsum(m.weights_at(300.0)), m.slopes_at(300.0), rtol=1e-14)
    assert m.rate_ends == [0.0, 800.0] and m.replace(v_max=np.inf).rate_ends == [0.0]
    inv = m.inverse()
    r, W_hat, c, v_max, dt = inv.kernel_parameters
    assert np.array_equal(r, m.r) and np.array_equal(W_hat, m.W_hat) and np.array_equal(c, m.c)
    assert (v_max, dt) == (m.v_max, m.dt)
    d_inv, ws_inv, z_off, x_off = inv.output_parameters
    assert np.array_equal(d_inv, inv.saturation_inverse[0])
    assert np.array_equal(ws_inv, inv.saturation_inverse[1])
    assert (z_off, x_off) == (m.z_offset, m.x_offset)
    x = np.abs(np.sin(np.linspace(0, 6, 400))) * 3
    assert np.array_equal(rk.reference_rates(x, np.nan, m.dt, m.v_max), m.input_rate(x))
