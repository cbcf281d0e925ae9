"""The rate-dependent model from measured records at several rates (issue 20): ``fit_rate(records)``.

Rates on the moving part of records with rests and holds; the joint fit never worse in-sample
than the rate-independent joint fit on the same records; a known rate-dependent model
recovered from its records; leave-one-rate-out validation; the command line's ``fit --rate``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from pihyst.errors import DataError, PihystError
from pihyst.files import modelfile
from pihyst.identification import _solver as fs
from pihyst.model._creep import Creep
from pihyst.model._delay import history_length
from pihyst.model._operators import thresholds_uniform
from pihyst.rate import RateDependentPI, fit_rate, record_rate
from pihyst.rate import _records as rr

DT = 1e-3
AMP = 12.5


def triangles(rate: float, *, periods: int = 4, rest: int = 200, hold: int = 0) -> np.ndarray:
    """``rest`` samples at 0, then triangles 0..AMP at ``rate`` (per second), a hold of ``hold``
    samples at the top of the second period."""
    step = rate * DT
    up = np.arange(0.0, AMP, step)
    tooth = np.concatenate([up, AMP - up])
    parts = [np.zeros(rest)]
    for p in range(periods):
        parts.append(tooth)
        if p == 1 and hold:
            parts.append(np.zeros(0) if hold == 0 else np.full(hold, tooth[-1]))
    return np.concatenate(parts)


def true_model(**kw) -> RateDependentPI:
    """A classical (no saturation) rate-dependent PI whose thresholds are the ones ``fit`` picks
    for a 0..AMP input (uniform, 10 plays), so the structure stage finds them exactly."""
    r = thresholds_uniform(AMP, 10)
    return RateDependentPI(r=r, w=[0.55] + [0.05] * 9, c=np.linspace(4e-4, 0.0, 10), dt=DT,
                           v_max=800.0, **kw)


RATES = (50.0, 200.0, 400.0, 700.0)


@dataclass(frozen=True)
class Rec:
    """The shape of ``pihyst.identification.Record`` (x, z, dt, name, skip)."""

    x: np.ndarray
    z: np.ndarray
    dt: float
    name: str = ""
    skip: int | str = "auto"


# -- rates ----------------------------------------------------------------------------------------

def test_record_rate_leaves_out_rests_and_holds():
    """Mostly rest and hold: the median over the whole record is 0, the moving part's is the rate."""
    x = np.concatenate([np.zeros(5000), triangles(300.0, periods=2, rest=0, hold=3000), np.full(4000, 2.0)])
    assert float(np.median(np.abs(np.diff(x)))) / DT == 0.0
    assert record_rate(x, DT) == pytest.approx(300.0, rel=1e-9)
    # A measured input: noise during the rests and holds, far below the ramp's steps.
    noisy = x + 1e-3 * np.random.default_rng(0).standard_normal(x.size)
    assert record_rate(noisy, DT) == pytest.approx(300.0, rel=0.02)
    # After a skip, only what follows counts; a record that does not move has rate 0.
    two = np.concatenate([triangles(100.0, periods=1, rest=0), triangles(500.0, periods=6, rest=0)])
    assert record_rate(two, DT, skip=2 * round(AMP / (100.0 * DT))) == pytest.approx(500.0, rel=1e-9)
    assert record_rate(np.zeros(100), DT) == 0.0
    with pytest.raises(DataError, match="skip"):
        record_rate(x, DT, skip=-1)


def test_fit_rate_measures_each_records_rate_after_its_skip():
    m = true_model()
    recs = [Rec(x, m(x), DT, f"{v:g}") for v, x in ((v, triangles(v, hold=500)) for v in RATES)]
    res = fit_rate(recs, creep=None, delay=0.0, validate=False)
    np.testing.assert_allclose(res.rates, RATES, rtol=1e-9)
    assert res.model.v_max == pytest.approx(max(RATES))
    assert res.comparison.names == tuple(f"{v:g}" for v in RATES)
    # Each record's own automatic skip: until it has reached its minimum and maximum once.
    assert all(s > 200 for s in res.comparison.skips)


# -- the joint fits -------------------------------------------------------------------------------

def test_regressors_reproduce_the_models_output():
    """The stacked regressors of the joint fit are the models' own outputs (eq. 9, eq. 19),
    with a delay, creep and saturation: the in-sample costs compared are the real errors."""
    m = true_model().replace(d=[0.0, 4.0], ws=[1.0, -0.2], delay=2.5 * DT, creep=Creep(tau=[2.0], w=[0.05]))
    recs = [rr._Rec(x=x, z=m(x), name="", skip=300, rate=v, peak=v)
            for v, x in ((v, triangles(v)) for v in RATES)]
    ri = m.rate_independent()
    rows = rr._rows(ri, recs, range(len(recs)), m.v_max)
    first = 3 + 300  # the delay's history (2.5 samples, rounded up) and the skip
    W = m.W_hat
    y = fs.differenced(rows.H) @ W + rows.C @ m.creep.w
    np.testing.assert_allclose(fs.saturate(y, m.d, m.ws),
                               np.concatenate([ri(r.x)[first:] for r in recs]), atol=1e-12)
    H2 = rr._split(rows.H, rows.A)
    y2 = fs.differenced(H2) @ np.concatenate([W, W + m.c * m.v_max]) + rows.C @ m.creep.w
    np.testing.assert_allclose(fs.saturate(y2, m.d, m.ws), np.concatenate([r.z[first:] for r in recs]),
                               atol=1e-12)


def test_joint_fit_is_never_worse_in_sample_than_the_rate_independent_fit():
    """On records with no rate dependence at all (plus noise), and on records with one, the
    rate-dependent joint fit's pooled in-sample error is at most the rate-independent one's."""
    rng = np.random.default_rng(3)
    for c_scale in (0.0, 1.0):
        m = true_model().replace(c=true_model().c * c_scale, d=[0.0, 5.0], ws=[1.0, -0.15])
        recs = []
        for v in RATES:
            x = triangles(v)
            recs.append((x, m(x) + 0.02 * rng.standard_normal(x.size)))
        res = fit_rate(recs, dt=DT, creep=None, validate=False)
        cmp = res.comparison
        pooled = []
        for model in (cmp.rate_independent, res.model):
            e = []
            for (x, z), s in zip(recs, cmp.skips, strict=True):
                e.append((model(x) - z)[history_length(model.delay, DT) + s:])
            pooled.append(float(np.mean(np.concatenate(e) ** 2)))
        assert pooled[1] <= pooled[0] * (1 + 1e-12)
        if c_scale:
            assert np.all(cmp.rd_pct < cmp.ri_pct) and not cmp.c_zero


def test_known_rate_dependent_model_is_recovered_from_its_records():
    m = true_model(delay=2 * DT)
    recs = [Rec(x, m(x), DT, f"{v:g} um/s") for v, x in ((v, triangles(v)) for v in RATES)]
    res = fit_rate(recs, creep=None, n_deadzone=1)
    print("\n" + res.report())
    assert res.delay == pytest.approx(2 * DT, abs=0.02 * DT)
    np.testing.assert_allclose(res.model.r, m.r, rtol=1e-12)
    np.testing.assert_allclose(res.model.W_hat, m.W_hat, rtol=2e-3)
    np.testing.assert_allclose(res.model.c, m.c, atol=2e-3 * np.max(m.c))
    cmp = res.comparison
    assert np.all(cmp.rd_pct < 0.05) and np.all(cmp.ri_pct > 10 * cmp.rd_pct)
    assert cmp.earned and "earned their place" in res.report()
    assert np.all(cmp.loro_rd_pct < cmp.loro_ri_pct)
    summary = json.loads(res.to_json())["comparison"]
    assert summary["rate_terms_earned"] is True and len(summary["loro_rate_dependent_pct"]) == len(RATES)


def test_rate_terms_that_do_not_generalise_are_reported_as_such():
    """No rate dependence and noise: the leave-one-rate-out verdict compares both models and
    the model keeps positive slopes over its rate range."""
    rng = np.random.default_rng(1)
    m = true_model().replace(c=np.zeros(10))
    recs = [(x, m(x) + 0.05 * rng.standard_normal(x.size)) for x in (triangles(v) for v in RATES)]
    res = fit_rate(recs, dt=DT, creep=None, n_deadzone=1, delay=0.0)
    cmp = res.comparison
    assert cmp.loro_rd_pct is not None and cmp.loro_ri_pct is not None
    assert ("did not earn" in cmp.verdict()) == (not cmp.earned)
    assert res.model.is_well_conditioned
    assert np.max(np.abs(res.model.c * res.model.v_max)) < 0.05 * np.max(res.model.W_hat)


def test_two_records_fit_without_validation_and_say_why():
    m = true_model()
    recs = [(x, m(x)) for x in (triangles(v) for v in RATES[:2])]
    res = fit_rate(recs, dt=DT, creep=None, delay=0.0)
    assert res.comparison.loro_rd_pct is None and "3 or more" in res.comparison.verdict()


def test_records_path_errors_are_one_line():
    m = true_model()
    x = triangles(100.0)
    with pytest.raises(PihystError, match="`dt`"):
        fit_rate([(x, m(x)), (x, m(x))])
    with pytest.raises(DataError, match="different rates"):
        fit_rate([(x, m(x)), (x, m(x))], dt=DT, creep=None)
    with pytest.raises(DataError, match="one sample period"):
        fit_rate([Rec(x, m(x), DT), Rec(x, m(x), 2 * DT)])
    with pytest.raises(PihystError, match='"output"'):
        fit_rate([(x, m(x)), (x, m(x))], dt=DT, method="lines")
    with pytest.raises(PihystError, match="skip"):
        fit_rate([Rec(x, m(x), DT, skip="soon"), Rec(x, m(x), DT)])


def test_fitted_model_round_trips_through_a_model_file(tmp_path):
    m = true_model()
    recs = [(x, m(x)) for x in (triangles(v) for v in RATES)]
    res = fit_rate(recs, dt=DT, creep=None, validate=False)
    back = modelfile.loads(modelfile.dumps(res.model))
    x = triangles(300.0)
    np.testing.assert_array_equal(back(x), res.model(x))


def test_cli_fit_rate_reads_records_at_several_rates(tmp_path, capsys):
    from pihyst.cli._commands import main

    m = true_model(delay=2 * DT)
    files = []
    for v in RATES[:3]:
        x = triangles(v)
        path = tmp_path / f"r{v:g}.csv"
        np.savetxt(path, np.column_stack([x, m(x)]), delimiter=",", header="x,z", comments="")
        files.append(str(path))
    out = tmp_path / "rate.json"
    code = main(["fit", *files, "--rate", "--input-col", "x", "--output-col", "z", "--dt", str(DT),
                 "--no-creep", "--n-deadzone", "1", "--no-progress", "--json", "-o", str(out)])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    cmp = report["comparison"]
    assert cmp["names"] == [f"r{v:g}.csv" for v in RATES[:3]]
    np.testing.assert_allclose(cmp["rates"], RATES[:3], rtol=1e-9)
    assert max(cmp["rate_dependent_pct"]) < 0.05 and cmp["rate_terms_earned"] is True
    model = modelfile.load(out)
    assert isinstance(model, RateDependentPI) and model.delay == pytest.approx(2 * DT, abs=0.02 * DT)
    # The default choice is the candidate with the best leave-one-rate-out score: here the
    # rate-dependent model the records were made from (no output lag written).
    assert cmp["chosen"] == "rate-dependent" and model.lag is None and len(cmp["loro_lag_pct"]) == 3
    assert len(cmp["lowest_rate_alone_pct"]) == 3
    # One file is not a rate fit (one line); several files without --rate are one joint
    # rate-independent fit.
    capsys.readouterr()
    assert main(["fit", files[0], "--rate", "--input-col", "x", "--output-col", "z", "--dt", str(DT),
                 "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "2 or more" in err and "--rate" in err and "Traceback" not in err
    assert main(["fit", *files, "--input-col", "x", "--output-col", "z", "--dt", str(DT),
                 "--no-progress", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["records"]) == len(files)
    assert main(["fit", *files, "--input-col", "x", "--output-col", "z", "--dt", str(DT),
                 "--no-progress", "--output-lag", "auto"]) == 1
    assert "--output-lag goes with --rate" in capsys.readouterr().err
