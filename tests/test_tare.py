"""Re-zeroing (pihyst.model.tare, with_tare): recovery, inverse, streaming, and `pihyst apply --tare`."""

import json
from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.cli._commands import main
from pihyst.errors import DataError, ModelValidationError
from pihyst.ill_conditioned import SingularityFreePI
from pihyst.model import Tare, TaredModel, forward_of, rezero, tare, untared, with_tare
from pihyst.rate import RateDependentPI

from .conftest import random_input, random_model

NTU = Path(__file__).resolve().parent.parent / "static" / "data" / "ntu_p885_identification.dat"
SF_MODEL = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])


def every_kind():
    """One model of each kind, with a delay and creep where the kind has them."""
    rng = np.random.default_rng(31)
    m = random_model(rng, n_play=6, n_deadzone=3).replace(
        delay=2.4e-3, creep=pihyst.model.Creep([0.02, 0.4], [0.04, 0.02], [0.0, 0.1]))
    rm = RateDependentPI.from_rate_independent(m, np.linspace(1e-4, 0.0, m.n_play), v_max=500.0)
    sf = SingularityFreePI(SF_MODEL, x_max=10.0)
    return {"modified": m, "inverse": m.inverse(), "rate": rm, "inverse-rate": rm.inverse(),
            "singular": sf}


def loops(n=4):
    return np.concatenate([np.linspace(0, 10, 101), np.linspace(10, 0, 101)[1:]] * n)


@pytest.mark.parametrize("kind", list(every_kind()))
def test_tare_recovers_a_known_gain_and_offset(kind):
    model = every_kind()[kind]
    x = loops() if kind == "singular" else random_input(np.random.default_rng(2), 3000)
    y = forward_of(model)(x)
    z = 1.0137 * y - 0.842
    t = tare(model, x, z, window=(0.5, 2.5))
    assert t.gain == pytest.approx(1.0137, rel=1e-12, abs=0)
    assert t.offset == pytest.approx(-0.842, rel=1e-11, abs=0)
    # Offset only: the gain stays 1 and the offset is the mean difference over the window.
    t0 = tare(model, x, y + 0.25, window=slice(100, 900), offset_only=True)
    assert t0.gain == 1.0 and t0.offset == pytest.approx(0.25, rel=1e-12)
    # A tared model is re-zeroed from its base: the fit ignores the tare it had.
    assert tare(with_tare(model, Tare(3.0, 9.0)), x, z, window=(0.5, 2.5)) == t


def test_window_in_seconds_is_the_same_samples_as_a_slice():
    m = random_model(np.random.default_rng(4))
    x = random_input(np.random.default_rng(5), 2000)
    z = 0.97 * m(x) + 0.1 + np.random.default_rng(6).normal(0, 0.01, x.size)
    assert tare(m, x, z, window=(0.25, 1.0)) == tare(m, x, z, window=slice(250, 1000))
    # Only the window counts: noise outside it changes nothing.
    z2 = z.copy()
    z2[1000:] += 5.0
    assert tare(m, x, z2, window=(0.25, 1.0)) == tare(m, x, z, window=(0.25, 1.0))


@pytest.mark.parametrize("window, match", [
    ((2.0, 1.0), "end after it starts"),
    ((5.0, 6.0), "holds no sample"),
    ("1:5", "window"),
    (slice(0, 100, 2), "consecutive"),
])
def test_bad_windows_say_what_to_fix(window, match):
    m = random_model(np.random.default_rng(4))
    x = random_input(np.random.default_rng(5), 2000)
    with pytest.raises(DataError, match=match):
        tare(m, x, m(x), window=window)


def test_a_flat_window_cannot_fit_a_gain_but_can_fit_an_offset():
    m = pihyst.ModifiedPI(r=[0.0, 1.0], w=[1.0, 0.5])
    x = np.concatenate([np.zeros(500), np.linspace(0, 5, 500)])
    with pytest.raises(DataError, match="offset only"):
        tare(m, x, m(x) + 1.0, window=slice(0, 400))
    assert tare(m, x, m(x) + 1.0, window=slice(0, 400), offset_only=True).offset == 1.0
    with pytest.raises(ModelValidationError, match="nonzero"):
        Tare(0.0, 1.0)
    with pytest.raises(DataError, match="differ in length"):
        tare(m, x, x[:10], window=slice(0, 5))


@pytest.mark.parametrize("kind", list(every_kind()))
def test_tared_output_is_exactly_the_tare_of_the_base(kind):
    model = every_kind()[kind]
    t = Tare(0.9871, 0.4321)
    tm = with_tare(model, t)
    assert isinstance(tm, TaredModel) and tm.kind == model.kind and untared(tm) is model
    x = loops() if kind == "singular" else random_input(np.random.default_rng(7), 1500)
    if kind in ("modified", "rate"):
        assert np.array_equal(tm(x), t.gain * model(x) + t.offset)
    else:
        assert np.array_equal(tm(x), model((x - t.offset) / t.gain))
    assert with_tare(tm, None) is model


@pytest.mark.parametrize("kind", ["modified", "rate"])
def test_tare_then_inverse_is_the_inverse_of_the_tared_forward(kind):
    model = every_kind()[kind]
    t = Tare(1.021, -0.37)
    tm = with_tare(model, t)
    x = random_input(np.random.default_rng(8), 2000)
    z = tm(x)
    inv = tm.inverse()
    assert inv.tare == t and inv.kind == model.inverse().kind
    # The tared inverse driven by the tared forward's output gives the input back (the delay's
    # causal predictor is exact to second order, so compare without the delay; the rate inverse
    # is exact at the input's own rate).
    plain = with_tare(model.replace(delay=0.0), t)
    options = {"rate": plain.input_rate(x)} if kind == "rate" else {}
    assert np.max(np.abs(plain.inverse()(plain(x), **options) - x)) < 1e-9
    assert np.array_equal(inv(z), model.inverse()((z - t.offset) / t.gain))


def test_tared_singularity_free_controller_drives_the_tared_model_along_the_target():
    t = Tare(0.95, 0.3)
    sf = with_tare(SingularityFreePI(SF_MODEL, x_max=10.0), t)
    fwd = sf.inverse()
    assert fwd.base is SF_MODEL
    target = t.forward(SF_MODEL(loops()))
    got = fwd(sf(target))
    assert np.max(np.abs(got - target)[201:]) < 1e-9


@pytest.mark.parametrize("kind", list(every_kind()))
def test_stepper_and_chunks_equal_the_whole_run(kind):
    model = every_kind()[kind]
    tm = with_tare(model, Tare(1.05, -0.2))
    x = loops(2) if kind == "singular" else random_input(np.random.default_rng(9), 400)
    whole = tm(x)
    st = tm.stepper()
    assert np.array_equal([st.step(v) for v in x], whole)
    a, s = tm.run(x[:150])
    b, _ = tm.run(x[150:], s)
    assert np.array_equal(np.concatenate([a, b]), whole)
    # The tare set at start-up: a stepper re-zeroed to another tare follows that tare's model.
    st = tm.stepper()
    st.set_tare(0.9, 0.7)
    assert np.array_equal([st.step(v) for v in x], with_tare(model, Tare(0.9, 0.7))(x))
    with pytest.raises(ModelValidationError):
        st.set_tare(0.0, 0.0)


def test_rezero_scores_with_and_without():
    m = random_model(np.random.default_rng(10))
    x = random_input(np.random.default_rng(11), 3000)
    z = 1.03 * m(x) + 0.6
    res = rezero(m, x, z, window=(0.0, 1.0))
    assert res.scored_from == 1000 and res.tared.n == 2000
    assert res.tared.rmse < 1e-9 < res.raw.rmse
    assert res.raw.rmse == pytest.approx(np.sqrt(np.mean((m(x) - z)[1000:] ** 2)))
    with pytest.raises(DataError, match="nothing is left"):
        rezero(m, x, z, window=(0.0, 3.0))


def _apply_json(capsys, *args) -> dict:
    capsys.readouterr()
    assert main(["apply", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_apply_tare_reports_the_re_zeroed_scores(tmp_path, capsys):
    raw = np.loadtxt(NTU)
    x, zm = raw[:, 0], raw[:, 4]
    dt = 0.005
    # A deliberately rough model (gain and offset off), so the tare has work to do.
    m = pihyst.ModifiedPI(r=[0.0, 10.0, 30.0], w=[0.3, 0.05, 0.05], input_unit="V", dt=dt)
    path = tmp_path / "m.json"
    pihyst.save(m, path)
    common = [path, NTU, "--input-col", 1, "--output-col", 5, "--dt", dt]
    out = _apply_json(capsys, *common, "--tare", "1:5")
    # Independently: least squares by numpy on samples [200, 1000), scored from sample 1000 on.
    g, o = np.polyfit(m(x)[200:1000], zm[200:1000], 1)
    assert out["tare"]["gain"] == pytest.approx(g, rel=1e-9)
    assert out["tare"]["offset"] == pytest.approx(o, rel=1e-9, abs=1e-9)
    assert out["tare"]["window_s"] == [1.0, 5.0] and out["tare"]["fitted_samples"] == 800
    err = (g * m(x) + o - zm)[1000:]
    assert out["scored_samples"] == x.size - 1000
    assert out["rmse"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    assert out["max_error_pct"] == pytest.approx(100 * np.max(np.abs(err)) / np.ptp(zm[1000:]), rel=1e-9)
    # Without the tare: the plain apply scored on the same samples.
    plain = _apply_json(capsys, *common, "--skip", 5)
    assert out["without_tare"]["rmse"] == pytest.approx(plain["rmse"], rel=1e-12)
    assert out["rmse"] < 0.5 * plain["rmse"]
    capsys.readouterr()
    assert main(["apply", *map(str, common), "--tare", "1:5"]) == 0
    text = capsys.readouterr().out
    assert "tare on [1, 5) s (800 samples): gain" in text and "without tare: rmse" in text


@pytest.mark.parametrize("bad", ["5", "5:1", "a:2", "-1:2"])
def test_apply_tare_refuses_a_bad_window_as_a_usage_error(tmp_path, capsys, bad):
    path = tmp_path / "m.json"
    pihyst.save(pihyst.ModifiedPI(r=[0.0, 1.0], w=[1.0, 0.2]), path)
    with pytest.raises(SystemExit) as e:
        main(["apply", str(path), str(NTU), "--input-col", "1", "--output-col", "5", "--dt", "0.005",
              "--tare", bad])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--tare" in err and ("T0:T1" in err or "number" in err)


def test_apply_tare_after_the_record_is_one_clear_line(tmp_path, capsys):
    path = tmp_path / "m.json"
    pihyst.save(pihyst.ModifiedPI(r=[0.0, 1.0], w=[1.0, 0.2], dt=0.005), path)
    args = [str(path), str(NTU), "--input-col", "1", "--output-col", "5", "--dt", "0.005"]
    assert main(["apply", *args, "--tare", "30:50"]) == 1
    assert "ends after the record" in capsys.readouterr().err
    assert main(["apply", str(path), str(NTU), "--input-col", "1", "--dt", "0.005", "--tare", "1:2"]) == 1
    assert "--output-col" in capsys.readouterr().err
