"""Several records in one fit, validation on other records, and the automatic rules that warn
(issue 19: 19.2, 19.3, 19.4)."""

import json
from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.cli._commands import main
from pihyst.errors import PihystError
from pihyst.identification import Record
from pihyst.identification._rules import MAX_SKIP_SHARE
from pihyst.model import Creep

DT = 1e-3
R = np.linspace(0, 8, 6, endpoint=False)


def _classical(**kw) -> pihyst.ModifiedPI:
    return pihyst.ModifiedPI(r=R, w=np.array([0.8, 0.3, 0.2, 0.1, 0.05, 0.02]), d=np.array([0.0]),
                             ws=np.array([1.0]), dt=DT, **kw)


def _t(n):
    return np.arange(n) * DT


def _codes(res) -> set:
    return {w.code for w in res.warnings}


# -- several records, one model ---------------------------------------------------------------

def test_records_of_one_model_recover_it_with_their_own_offsets():
    truth = _classical(delay=0.004)
    t = _t(5000)
    xa = 5 - 5 * np.cos(2 * np.pi * 2 * t)
    xb = 4 - 4 * np.cos(2 * np.pi * 3.3 * t) + np.sin(2 * np.pi * 7.1 * t) ** 2
    ra = Record(xa, truth(xa), DT, "a", skip=0)
    rb = Record(xb, truth(xb) + 0.7, DT, "b", skip=0)  # another session: the sensor's zero moved
    res = pihyst.fit([ra, rb], n_play=6, n_deadzone=1, creep=None, r=R, y0="zero", offsets="per-record")
    assert res.delay == pytest.approx(0.004, abs=1e-6)
    np.testing.assert_allclose(res.model.w, truth.w, atol=1e-8)
    assert [rf.name for rf in res.records] == ["a", "b"]
    assert res.records[0].z_offset == pytest.approx(0.0, abs=1e-8)
    assert res.records[1].z_offset == pytest.approx(0.7, abs=1e-8)
    assert max(rf.train_rmse for rf in res.records) < 1e-8
    xc = 5 - 5 * np.cos(2 * np.pi * 1.3 * t) * np.minimum(1, t / 2)  # an excitation neither had
    assert np.max(np.abs(res.model(xc) - truth(xc))) < 1e-8
    s = res.summary()
    assert [r["name"] for r in s["records"]] == ["a", "b"] and "record 'b'" in res.report()
    # One shared offset cannot describe both sessions; the per-record fit is far better.
    shared = pihyst.fit([ra, rb], n_play=6, n_deadzone=1, creep=None, r=R, y0="zero")
    assert min(rf.train_rmse for rf in shared.records) > 1e3 * max(rf.train_rmse for rf in res.records)


def test_records_of_one_model_with_one_offset_recover_it_shared():
    truth = _classical(delay=0.003)
    t = _t(4000)
    xs = [5 - 5 * np.cos(2 * np.pi * 2 * t),
          3 - 3 * np.cos(2 * np.pi * 5 * t) + 0.5 * (1 - np.cos(np.pi * t))]
    res = pihyst.fit([Record(x, truth(x), DT, f"r{i}", skip=0) for i, x in enumerate(xs)], n_play=6,
                     n_deadzone=1, creep=None, r=R, y0="zero")
    np.testing.assert_allclose(res.model.w, truth.w, atol=1e-8)
    assert res.delay == pytest.approx(0.003, abs=1e-6)


def test_one_record_as_a_list_is_the_arrays_call_bit_for_bit():
    truth = _classical(delay=0.002)
    t = _t(3000)
    x = 5 - 5 * np.cos(2 * np.pi * 3 * t) * (0.8 + 0.2 * np.sin(2 * np.pi * 0.5 * t))
    z = truth(x) + 0.01 * np.sin(2 * np.pi * 11 * t)
    kw = dict(n_play=5, n_deadzone=2, train_fraction=0.7)
    a = pihyst.fit(x, z, dt=DT, skip=50, **kw)
    b = pihyst.fit([Record(x, z, DT, skip=50)], **kw)
    assert pihyst.files.modelfile.dumps(a.model) == pihyst.files.modelfile.dumps(b.model)
    assert np.array_equal(a.fitted, b.fitted) and a.summary() == b.summary()


def test_bad_record_lists_say_what_to_fix():
    rec = Record(np.arange(100.0), np.arange(100.0), DT)
    with pytest.raises(PihystError, match="list of"):
        pihyst.fit([rec, "b"])
    with pytest.raises(PihystError, match="own skip"):
        pihyst.fit([rec], skip=10)
    with pytest.raises(pihyst.DataError, match="same sample period"):
        pihyst.fit([rec, Record(np.arange(100.0), np.arange(100.0), 2 * DT, "slow")])
    with pytest.raises(PihystError, match="per-record"):
        pihyst.fit([rec, rec], offsets="per-record", z_offset=0.0)
    with pytest.raises(pihyst.DataError, match="same length"):
        Record(np.arange(10.0), np.arange(9.0), DT)


# -- validation on other records --------------------------------------------------------------

NTU = Path(__file__).resolve().parent.parent / "static" / "data" / "ntu_p885_identification.dat"


def _run(capsys, *args):
    capsys.readouterr()
    code = main([*map(str, args), "--no-progress"] if args[0] == "fit" else list(map(str, args)))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def halves(tmp_path_factory):
    """The NTU record cut in two files: the first half to fit, the second to validate."""
    d = tmp_path_factory.mktemp("halves")
    data = np.loadtxt(NTU)
    h = data.shape[0] // 2
    for name, part in (("first.csv", data[:h]), ("second.csv", data[h:])):
        np.savetxt(d / name, part[:, [0, 4]], delimiter=",", header="V,um", comments="")
    return d


def _assert_apply_scores(capsys, model, record, options, val) -> dict:
    """`pihyst apply MODEL RECORD OPTIONS --skip S --json` scores what the fit's validation score
    ``val`` says, on the same samples; returns apply's report."""
    code, out, err = _run(capsys, "apply", model, record, *options,
                          "--skip", repr(val["skip_samples"] * 0.005), "--json")
    assert code == 0, err
    applied = json.loads(out)
    assert applied["scored_samples"] == val["samples"]
    for key in ("rmse", "max_error", "rmse_pct"):
        assert applied[key] == pytest.approx(val[key], rel=1e-12)
    return applied


def test_a_validation_score_equals_pihyst_apply_on_the_same_file(halves, capsys):
    model = halves / "m.json"
    cols = ["--input-col", "1", "--output-col", "2", "--dt", "0.005"]
    code, out, err = _run(capsys, "fit", halves / "first.csv", *cols, "--validate", halves / "second.csv",
                          "--train-fraction", "0.7", "-o", model, "--json")
    assert code == 0, err
    rep = json.loads(out)
    labels = [s["label"] for s in rep["scores"]]
    assert labels == ["in-record training window", "in-record hold-out: same session, later samples",
                      "validation second.csv: another record"]
    _assert_apply_scores(capsys, model, halves / "second.csv", cols, rep["scores"][2])
    code, out, _ = _run(capsys, "fit", halves / "first.csv", *cols, "--validate", halves / "second.csv",
                        "--train-fraction", "0.7")
    assert "in-record hold-out: same session, later samples" in out
    assert "validation second.csv: another record" in out


def test_fit_tare_scores_validation_records_as_apply_tare_does(halves, capsys):
    """`fit --validate F --tare T0:T1` re-zeroes F on [T0, T1) and scores it from T1 on, with the
    same numbers (and the same gain and offset) as `pihyst apply --tare T0:T1` on F, beside the
    raw score; the re-zeroed score is better on a record whose offset was moved."""
    moved = halves / "moved.csv"
    d = np.loadtxt(halves / "second.csv", delimiter=",", skiprows=1)
    d[:, 1] = 1.01 * d[:, 1] + 1.7  # another session: gain 1 % off, 1.7 um of sensor offset
    np.savetxt(moved, d, delimiter=",", header="V,um", comments="")
    model = halves / "mt.json"
    cols = ["--input-col", "1", "--output-col", "2", "--dt", "0.005"]
    code, out, err = _run(capsys, "fit", halves / "first.csv", *cols, "--validate", moved,
                          "--tare", "1:5", "-o", model, "--json", "--force")
    assert code == 0, err
    rep = json.loads(out)
    raw, tared = rep["scores"][-2:]
    assert raw["label"] == "validation moved.csv: another record"
    assert tared["label"] == "validation moved.csv: another record, re-zeroed on [1, 5) s"
    assert tared["rmse"] < 0.5 * raw["rmse"]
    applied = _assert_apply_scores(capsys, model, moved, [*cols, "--tare", "1:5"], tared)
    assert applied["tare"]["gain"] == pytest.approx(tared["tare"]["gain"], rel=1e-12)
    assert applied["tare"]["offset"] == pytest.approx(tared["tare"]["offset"], rel=1e-12)
    assert tared["tare"]["window_s"] == [1.0, 5.0]
    code, out, _ = _run(capsys, "fit", halves / "first.csv", *cols, "--validate", moved, "--tare", "1:5")
    assert code == 0 and "re-zeroed on [1, 5) s" in out and "tare gain" in out


def test_fit_tare_without_validation_records_is_one_clear_line(halves, capsys):
    cols = ["--input-col", "1", "--output-col", "2", "--dt", "0.005"]
    code, _, err = _run(capsys, "fit", halves / "first.csv", *cols, "--tare", "1:5")
    assert code != 0 and "--validate" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(pihyst.PihystError, match="validation_tare"):
        pihyst.fit(np.zeros(10), np.zeros(10), validation_tare=(0, 1))


def test_n_play_auto_is_chosen_on_the_validation_records_only(halves, capsys):
    cols = ["--input-col", "1", "--output-col", "2", "--dt", "0.005"]
    code, _, err = _run(capsys, "fit", halves / "first.csv", *cols, "--n-play", "auto")
    assert code == 1 and "--validate" in err and len(err.strip().splitlines()) == 1
    first = Record.from_file(halves / "first.csv", input_col=1, output_col=2, dt=0.005, name="first")
    second = Record.from_file(halves / "second.csv", input_col=1, output_col=2, dt=0.005, name="second")
    res = pihyst.fit(first, n_play="auto", validate=[second], creep=None, delay=0.02, train_fraction=0.7)
    scores = dict(res.n_play_scores)
    assert sorted(scores) == [5, 10, 15, 20, 25]
    assert res.model.n_play == min(scores, key=scores.get)
    assert res.validation[0].rmse == pytest.approx(scores[res.model.n_play], rel=1e-12)
    assert "n_play chosen on the validation records" in res.report()


# -- automatic rules that warn ----------------------------------------------------------------

def test_auto_skip_of_a_slowly_growing_record_is_bounded_and_says_so():
    t = _t(8000)
    x = 5 - 5 * np.cos(2 * np.pi * 2 * t) * (0.3 + 0.7 * t / t[-1])  # the amplitude grows to the end
    res = pihyst.fit(x, _classical()(x), n_play=6, n_deadzone=1, creep=None, delay=None)
    assert pihyst.identification.auto_skip(x) > 0.9 * x.size  # the rule alone: nearly everything
    assert res.skip <= MAX_SKIP_SHARE * x.size and res.skip_rule.startswith("fallback")
    w = [w for w in res.warnings if w.code == "skip-capped"]
    assert w and "of 8000 samples" in w[0].message
    assert "skip-capped" in res.report() and res.summary()["warnings"][0]["code"] == "skip-capped"


def test_a_fast_record_that_rests_before_its_loops_is_fitted_with_a_warning():
    dt = 1e-4  # 10 kHz, 4 s, resting 3.6 s before its loops
    t = np.arange(40000) * dt
    x = np.where(t < 3.6, 0.0, 5 - 5 * np.cos(2 * np.pi * 20 * (t - 3.6)))
    z = _classical().replace(dt=dt)(x)
    res = pihyst.fit(x, z, dt=dt, n_play=6, n_deadzone=1, creep=None, max_delay=0.005)
    assert pihyst.identification.auto_skip(x) > 0.9 * x.size
    assert res.skip <= MAX_SKIP_SHARE * x.size and "skip-capped" in _codes(res)


def test_a_record_whose_rule_left_too_few_samples_no_longer_raises():
    # A ferroelectric-like drive: the extremes are reached only in the last cycle, so the old
    # rule left fewer samples than the operators need and the fit raised.
    t = _t(3000)
    x = 4 * np.sin(2 * np.pi * 2 * t) * np.minimum(1, 0.2 + t / t[-1])
    x[-20:] = x[-21]
    res = pihyst.fit(x, np.tanh(x) + 0.1 * x, n_play=6, n_deadzone=2, creep=None, delay=None)
    assert "skip-capped" in _codes(res) and res.train.stop - res.train.start > 2000


def test_auto_creep_at_a_few_periods_with_a_negative_weight_is_refused():
    t = _t(12000)
    x = 5 - 5 * np.cos(2 * np.pi * 2 * t)
    z = _classical(creep=Creep(tau=[1.0], w=[-0.3]))(x)  # a phase-like term, not creep
    res = pihyst.fit(x, z, n_play=6, n_deadzone=1, delay=None)
    assert res.creep is None and res.creep_rule.startswith("off: refused")
    w = next(w for w in res.warnings if w.code == "creep-refused")
    assert "negative" in w.message and "excitation periods" in w.message
    given = pihyst.fit(x, z, n_play=6, n_deadzone=1, delay=None, creep=[2.5])
    assert given.creep is not None and "creep-negative" in _codes(given)


def test_a_delay_at_its_search_bound_is_warned_about():
    t = _t(4000)
    x = 5 - 5 * np.cos(2 * np.pi * 2 * t)
    res = pihyst.fit(x, _classical(delay=0.03)(x), n_play=6, n_deadzone=1, creep=None, max_delay=0.01)
    assert res.delay == pytest.approx(0.01) and "delay-at-bound" in _codes(res)
    ok = pihyst.fit(x, _classical(delay=0.005)(x), n_play=6, n_deadzone=1, creep=None, max_delay=0.01)
    assert "delay-at-bound" not in _codes(ok)


def test_a_training_window_of_few_periods_is_warned_about():
    t = _t(3000)
    x = 5 - 5 * np.cos(2 * np.pi * 1 * t)
    res = pihyst.fit(x, _classical()(x), n_play=6, n_deadzone=1, creep=None, delay=None, skip=0,
                     period=1.0, train_fraction=0.6)
    assert "few-periods" in _codes(res)
    assert "1.8 excitation periods" in next(w for w in res.warnings if w.code == "few-periods").message


def test_a_rule_that_cannot_apply_says_why():
    x = np.random.default_rng(1).uniform(0, 10, 3000)  # no excitation period at all
    res = pihyst.fit(x, _classical()(x), n_play=6, n_deadzone=1)
    assert "no-period" in _codes(res) and res.creep is None


def test_inputs_beyond_the_training_range_are_counted():
    t = _t(6000)
    x = 5 - 5 * np.cos(2 * np.pi * 2 * t) * (0.4 + 0.6 * t / t[-1])  # the amplitude rises
    truth = _classical()
    res = pihyst.fit(x, truth(x), n_play=6, n_deadzone=1, creep=None, delay=None, skip=0, train_fraction=0.7)
    lo, hi = res.train_input_range
    ho = x[res.holdout]
    frac = np.mean((ho > hi + 0.01 * (hi - lo)) | (ho < lo - 0.01 * (hi - lo)))
    w = next(w for w in res.warnings if w.code == "holdout-beyond-range")
    assert frac > 0 and f"{100 * frac:.3g} %" in w.message
    xw = 10 - 10 * np.cos(2 * np.pi * 2 * t[:2000])
    wide = Record(xw, truth(xw), DT, "wide", skip=0)
    res = pihyst.fit(x, truth(x), n_play=6, n_deadzone=1, creep=None, delay=None, skip=0, validate=[wide])
    assert "validation-beyond-range" in _codes(res) and res.validation[0].beyond > 0.2
    assert not [w for w in res.warnings if w.code == "holdout-beyond-range"]  # no hold-out


def test_several_files_on_the_command_line_are_one_joint_fit(tmp_path, capsys):
    truth = _classical(delay=0.004)
    t = _t(4000)
    files = []
    for i, x in enumerate((5 - 5 * np.cos(2 * np.pi * 2 * t), 4 - 4 * np.cos(2 * np.pi * 3 * t))):
        f = tmp_path / f"rec{i}.csv"
        np.savetxt(f, np.column_stack([t, x, truth(x) + 0.5 * i]), delimiter=",", header="t,x,z", comments="")
        files.append(f)
    code, out, err = _run(capsys, "fit", *files, "--input-col", "2", "--output-col", "3", "--time-col", "1",
                          "--n-play", "6", "--n-deadzone", "1", "--no-creep", "--offsets", "per-record",
                          "--skip", "0", "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert [r["name"] for r in rep["records"]] == ["rec0.csv", "rec1.csv"]
    lib = pihyst.fit([Record.from_file(f, input_col=2, output_col=3, time_col=1, name=f.name, skip=0)
                      for f in files], n_play=6, n_deadzone=1, creep=None, offsets="per-record")
    assert rep["records"] == [rf.summary() for rf in lib.records]
    assert rep["delay"] == lib.delay and rep["slopes"] == lib.model.slopes.tolist()
