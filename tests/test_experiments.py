"""Experiments as data: tables, seeds, saving, registry, background runs, CLI."""

from __future__ import annotations

import dataclasses
import json
import threading

import numpy as np
import pandas as pd
import pytest

from pihyst.cli import _commands as cli
from pihyst.errors import PihystError
from pihyst.experiments import (
    ExperimentCancelled,
    ExperimentError,
    ExperimentSpec,
    MultiSine,
    Sine,
    Triangle,
    get_experiment,
    list_experiments,
    register_controller,
    register_experiment,
    run_experiment,
    spec_from_dict,
)
from pihyst.experiments._background import start
from pihyst.experiments._controllers import (
    ControllerError,
    NoModel,
    RateDependent,
    RateIndependent,
    desired_rate,
)


def small_spec(**changes) -> ExperimentSpec:
    base = get_experiment("table1").replace(
        signals=(Sine(4.0), Sine(10.0)),
        controllers=("no-model", "rate-independent"),
        repeats=2,
        duration_s=1.0,
        lead_in_s=0.5,
    )
    return base.replace(**changes)


@pytest.fixture(scope="module")
def small_result():
    return run_experiment(small_spec())


def test_table_has_condition_and_figure_columns(small_result):
    t = small_result.table
    for col in (
        "frequency_hz",
        "controller",
        "protocol",
        "rmse_um",
        "rmse_um_std",
        "max_error_um",
        "max_error_um_std",
        "repeats",
    ):
        assert col in t.columns
    assert len(t) == 2 * 2 * 2 and set(t["protocol"]) == {"steady", "from-rest"}
    assert (t["repeats"] == 2).all()
    assert len(small_result.raw) == 16


def test_inverse_beats_no_model_at_the_identification_frequency(small_result):
    t = small_result.table.set_index(["frequency_hz", "controller", "protocol"])["rmse_um"]
    none, ri = t[10.0, "no-model", "steady"], t[10.0, "rate-independent", "steady"]
    assert 0.8 <= none <= 1.6
    assert none >= 4 * ri


def test_same_seed_same_table_twice(small_result):
    again = run_experiment(small_spec())
    pd.testing.assert_frame_equal(small_result.table, again.table)
    other = run_experiment(small_spec(seed=1))
    assert not small_result.raw["rmse_um"].equals(other.raw["rmse_um"])


def test_save_writes_csv_json_and_spec_that_reads_back(small_result, tmp_path):
    out = small_result.save(tmp_path / "res")
    names = {p.name for p in out.iterdir()}
    assert {"table.csv", "table.json", "runs.csv", "spec.json", "info.json", "figure.json"} <= names
    back = spec_from_dict(json.loads((out / "spec.json").read_text()))
    assert back == small_result.spec
    table = pd.read_csv(out / "table.csv")
    np.testing.assert_allclose(table["rmse_um"], small_result.table["rmse_um"])


def test_failed_save_leaves_the_previous_result(small_result, tmp_path, monkeypatch):
    out = small_result.save(tmp_path / "res")
    before = (out / "table.csv").read_text()

    def broken(_):
        raise RuntimeError("disk full")

    monkeypatch.setattr("pihyst.experiments._figures.experiment_figure", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        small_result.save(out)
    assert (out / "table.csv").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_registry_lists_the_chapter_experiments_and_takes_new_ones():
    names = list_experiments()
    for name in ("identification", "rate-identification", "table1", "table2", "fig28"):
        assert names.get(name)
    register_experiment(
        "tiny", lambda: small_spec(name="tiny", repeats=1), description="a tiny test experiment"
    )
    assert get_experiment("tiny", repeats=3).repeats == 3
    assert get_experiment("tiny", seed=5).seed == 5
    with pytest.raises(ExperimentError, match="'nope'"):
        get_experiment("nope")


def test_controllers_plug_in_by_registration():
    class Doubled:
        name = "doubled"

        def command(self, desired_um, dt):
            return 2 * np.asarray(desired_um) / 1.5

    register_controller("doubled", lambda ctx: Doubled())
    res = run_experiment(
        small_spec(controllers=("doubled",), signals=(Sine(10.0),), protocols=("steady",), repeats=1)
    )
    assert res.table["controller"].tolist() == ["doubled"]
    assert res.table["rmse_um"].iloc[0] > 3.0  # twice the command overshoots by far


def test_spec_validation_quotes_bad_values():
    with pytest.raises(ExperimentError, match="'sideways'"):
        small_spec(protocols=("sideways",))
    with pytest.raises(ExperimentError, match="-1"):
        small_spec(repeats=-1)
    with pytest.raises(ExperimentError, match="unknown controller 'none-such'"):
        run_experiment(small_spec(controllers=("none-such",)))
    with pytest.raises(ExperimentError, match=r"-2\.0"):
        Sine(-2.0)
    assert issubclass(ExperimentError, PihystError)


def test_signals_start_low_and_stay_in_range():
    for sig in (
        Sine(7.0),
        Triangle(300.0),
        get_experiment("table2").signals[0],
        get_experiment("fig28").signals[0],
    ):
        z = sig(np.arange(20000) * 1e-3)
        assert 0.5 < z.min() and z.max() < 14.5
    tri = Triangle(500.0, pp_um=12.5)
    z = tri(np.arange(200) * 1e-3)
    np.testing.assert_allclose(desired_rate(z, 1e-3)[1:], 500.0, rtol=0.25)
    assert isinstance(get_experiment("table2").signals[0], MultiSine)


def test_background_progress_partial_results_and_completion():
    spec = small_spec(controllers=("no-model",), repeats=3)
    seen = []
    handle = start(spec)
    while not handle.wait(0.005):
        seen.append(handle.progress)
    result = handle.result()
    assert handle.status == "done" and handle.progress == 1.0 and handle.error is None
    assert seen == sorted(seen)
    pd.testing.assert_frame_equal(handle.partial(), result.table)


def test_background_cancel_stops_quickly_and_saves_nothing(tmp_path):
    spec = get_experiment("table1").replace(controllers=("no-model",), repeats=50)
    handle = start(spec, out_dir=tmp_path / "never")
    while handle.progress == 0 and not handle.done:
        threading.Event().wait(0.005)
    handle.cancel()
    assert handle.wait(5.0)
    assert handle.status == "cancelled"
    assert isinstance(handle.error, ExperimentCancelled)
    assert 0 < len(handle.partial()) < 14
    with pytest.raises(ExperimentCancelled):
        handle.result()
    assert not (tmp_path / "never").exists()


def test_background_errors_are_reported():
    def failing(ctx):
        raise ExperimentError("this controller cannot be built: 42")

    register_controller("failing", failing)
    handle = start(small_spec(controllers=("failing",)))
    assert handle.wait(10.0)
    assert handle.status == "failed"
    with pytest.raises(ExperimentError, match="42"):
        handle.result()


def test_controllers_convert_through_the_nominal_gain(small_result):
    z = 7.5 - 6.25 * np.cos(2 * np.pi * 10 * np.arange(500) * 1e-3)
    np.testing.assert_allclose(NoModel(1.5).command(z, 1e-3), z / 1.5)
    model = small_result.spec  # the spec is not a model
    with pytest.raises(PihystError):
        RateIndependent(model, 1.5)


def test_identification_experiment_fits_the_10_hz_loop():
    res = run_experiment(get_experiment("identification"))
    row = res.table.iloc[0]
    assert row["frequency_hz"] == 10.0 and row["n_play"] == 10 and row["n_deadzone"] == 4
    assert row["rmse_um"] < 0.1
    assert len(res.info["slopes"]["slope"]) == 10


def test_cli_lists_and_runs(capsys, tmp_path):
    assert cli.main(["experiment", "--list"]) == 0
    assert "table1" in capsys.readouterr().out
    assert cli.main(["experiment", "identification", "--json", "-o", str(tmp_path / "id")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["table"][0]["experiment"] == "identification"
    assert (tmp_path / "id" / "spec.json").exists()
    assert cli.main(["experiment", "nope"]) == 1
    assert "unknown experiment 'nope'" in capsys.readouterr().err


def test_table1_findings_in_steady_state():
    """The chapter's Table 1 findings that the default bench reproduces, all five of issue 3's
    Table 1 list (the multi-frequency one, Table 2, does not appear: see the closing note)."""
    pytest.importorskip("pihyst.rate")
    spec = get_experiment("table1").replace(protocols=("steady",), repeats=1)
    t = run_experiment(spec).table.pivot(index="frequency_hz", columns="controller", values="rmse_um")
    none, ri, rd = t["no-model"], t["rate-independent"], t["rate-dependent"]
    assert none.between(0.8, 1.6).all()
    assert none[10.0] >= 4 * ri[10.0] and none[10.0] >= 4 * rd[10.0]
    assert ri[19.0] >= 1.5 * ri[10.0]
    assert rd[1.0] < ri[1.0] and rd[19.0] < ri[19.0]
    assert rd.max() <= 1.6 * rd.min()  # nearly flat across 1-19 Hz


def test_rate_dependent_controller_options_are_in_the_spec():
    spec = get_experiment("table1")
    assert spec.rate_identification.method == "joint"
    assert spec.rate_identification.inverse_rate == "predicted"
    back = spec_from_dict(json.loads(json.dumps(spec.to_dict())))
    assert back.rate_identification == spec.rate_identification
    with pytest.raises(ExperimentError, match="'sideways'"):
        spec.rate_identification.__class__(inverse_rate="sideways")
    with pytest.raises(ExperimentError, match="'curved'"):
        spec.rate_identification.__class__(method="curved")


def test_predicted_rate_controller_is_causal_and_uses_the_command_rate():
    from pihyst.rate import RateDependentPI

    m = RateDependentPI(r=[0.0, 1.0, 2.0], w=[0.6, 0.3, 0.2], c=[-3e-4, 2e-4, 0.0], v_max=800.0)
    t = np.arange(400) * 1e-3
    z = 3.0 - 2.5 * np.cos(2 * np.pi * 7 * t)
    pred = RateDependent(m, 1.5, rate="predicted")
    x = pred.command(z, 1e-3)
    changed = z.copy()
    changed[200:] += 0.7
    np.testing.assert_array_equal(pred.command(changed, 1e-3)[:200], x[:200])
    first = m.inverse()(z, rate=desired_rate(z, 1e-3))
    np.testing.assert_allclose(x * 1.5, m.inverse()(z, rate=m.input_rate(first)), rtol=0, atol=1e-12)
    assert np.max(np.abs(x - RateDependent(m, 1.5).command(z, 1e-3))) > 1e-3
    with pytest.raises(ControllerError, match="'sideways'"):
        RateDependent(m, 1.5, rate="sideways")


def test_rate_identification_reports_fig11_lines_and_the_joint_model():
    spec = get_experiment("rate-identification")
    joint = run_experiment(spec)
    lines = run_experiment(
        spec.replace(rate_identification=dataclasses.replace(spec.rate_identification, method="lines"))
    )
    t = joint.table
    assert len(t) == 10 and {"r2", "intercept", "model_W_hat", "model_c_per_um_s"} <= set(t.columns)
    # Fig. 11 (per-rate slopes and their lines) does not depend on the method; the model does.
    np.testing.assert_allclose(t["intercept"], lines.table["intercept"])
    np.testing.assert_allclose(lines.table["model_W_hat"], lines.table["intercept"])
    fj, fl = joint.info["rate_identification"], lines.info["rate_identification"]
    assert fj["method"] == "joint" and fl["method"] == "lines"
    # The joint fit describes the same records better than the lines through per-rate slopes.
    assert np.mean(fj["line_rmse"]) < 0.8 * np.mean(fl["line_rmse"])


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.pop("repeats"), "repeats"),
        (lambda d: d.update(repeats="three"), "repeats"),
        (lambda d: d.update(signals=5), "signals"),
        (lambda d: d["signals"][0].update(frequency_hz="fast"), "frequency_hz"),
        (lambda d: d["signals"][0].update(colour="red"), "colour"),
        (lambda d: d["actuator"].update(stroke_um=-1.0), "stroke_um"),
        (lambda d: d["actuator"].update(bogus=1), "bogus"),
        (lambda d: d.update(identification=[]), "identification"),
        (lambda d: d.update(extra=1), "extra"),
        (lambda d: d["rate_identification"].update(rates_um_s=7), "rates_um_s"),
        (lambda d: d["identification"].update(signal={"kind": "square"}), "square"),
    ],
)
def test_spec_from_dict_names_the_bad_field(change, field):
    doc = json.loads(json.dumps(get_experiment("table1").to_dict()))
    change(doc)
    with pytest.raises(ExperimentError, match=field):
        spec_from_dict(doc)


def test_signals_accept_numpy_scalars():
    sine = Sine(np.int64(10), pp_um=np.float32(12.5))
    assert sine.frequency_hz == 10 and sine(np.zeros(1))[0] == pytest.approx(1.25)
    assert small_spec(repeats=np.int64(2), seed=np.int32(3)).repeats == 2


def test_cancelling_is_not_a_value_error():
    spec = small_spec(controllers=("no-model",), repeats=1)
    with pytest.raises(ExperimentCancelled):
        try:
            run_experiment(spec, should_stop=lambda: True)
        except ValueError:
            pytest.fail("a cancel was caught by `except ValueError`")
    assert not issubclass(ExperimentCancelled, ValueError)


def test_the_facade_and_the_modules_agree():
    from pihyst import experiments
    from pihyst.experiments import _chapter as chapter
    from pihyst.experiments import _runner as runner
    from pihyst.experiments import _spec as experiment_spec
    from pihyst.experiments import _table5 as table5
    from pihyst.experiments import _trajectories as signals

    assert experiments.Sine is signals.Sine and table5.LinearMotion is signals.LinearMotion
    assert experiments.ExperimentSpec is experiment_spec.ExperimentSpec
    assert experiments.Context is runner.Context
    assert set(chapter.CONTROLLERS) >= {"no-model", "without mapping", "exact inverse"}
    assert "table5" in chapter.EXPERIMENTS


# --------------------------------------------------------------------------------------------
# Delay-aware identification and feedforward (issue "Delay-aware identification and feedforward")

DELAY_ROWS = ("rate-independent + delay", "rate-dependent + delay")


@pytest.mark.parametrize("name", ["table1", "table2", "fig28"])
def test_delay_aware_rows_are_in_the_chapter_experiments(name):
    spec = get_experiment(name)
    assert spec.controllers == ("no-model", "rate-independent", "rate-dependent", *DELAY_ROWS)
    assert spec.identification.delay is None and not spec.identification.inner_loops
    assert spec.rate_identification.delay is None and not spec.rate_identification.inner_loops
    assert spec.delay_identification.delay == "auto" and spec.delay_identification.inner_loops
    assert spec.delay_identification.creep == "auto" and spec.delay_identification.sweep is not None
    assert spec.identification.creep is None and spec.identification.sweep is None
    assert spec.delay_rate_identification.inner_loops and spec.delay_rate_identification.delay is None
    assert spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_older_spec_files_load_with_the_default_delay_identification():
    doc = json.loads(json.dumps(get_experiment("table2").to_dict()))
    for key in ("delay_identification", "delay_rate_identification", "delay_predictor"):
        doc.pop(key)
    for key in ("identification", "rate_identification"):
        doc[key].pop("inner_loops")
        doc[key].pop("delay")
    doc["identification"].pop("sweep")
    doc["identification"].pop("creep")
    assert spec_from_dict(doc) == get_experiment("table2")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["delay_identification"].update(delay="soon"), "soon"),
        (lambda d: d["delay_identification"].update(inner_loops="yes"), "inner_loops"),
        (lambda d: d["delay_rate_identification"].update(delay=-1e-3), "delay"),
        (lambda d: d["delay_rate_identification"].update(method="lines"), "joint"),
        (lambda d: d["identification"].update(wobble=1), "wobble"),
        (lambda d: d["delay_identification"].update(creep="sometimes"), "creep"),
        (lambda d: d.update(delay_predictor="psychic"), "delay_predictor"),
        (lambda d: d["delay_identification"].update(creep=[0.5, -1.0]), "creep"),
        (lambda d: d["delay_identification"].update(creep=[]), "creep"),
        (lambda d: d["delay_identification"].update(sweep={"kind": "sine", "frequency_hz": 3.0}), "sweep"),
        (lambda d: d["delay_identification"]["sweep"].update(f1_hz=0.1), "f1_hz > f0_hz"),
    ],
)
def test_delay_identification_fields_are_validated(change, message):
    doc = json.loads(json.dumps(get_experiment("table1").to_dict()))
    change(doc)
    with pytest.raises(ExperimentError, match=message):
        spec_from_dict(doc)


def test_inner_loop_records_enter_from_above_and_below():
    from pihyst.experiments._runner import identification_trajectory
    from pihyst.experiments._trajectories import InnerLoops

    dt = 1e-3
    for entry, extreme in (("above", 14.0), ("below", 1.0)):
        sig = InnerLoops(entry)
        t = np.arange(round(sig.length_s / dt) + 1) * dt
        z = sig(t)
        k = round(sig.entry_s / dt)
        assert z[0] == pytest.approx(1.0) and z[k] == pytest.approx(extreme) and z[-1] == pytest.approx(1.0)
        inner = z[k + 100 : k + round(sig.duration_s / dt)]
        assert 1.0 < inner.min() and inner.max() < 14.0 and np.ptp(inner) > 6.0  # loops inside the major one
        assert np.max(np.abs(np.diff(z))) < 0.5  # continuous at the joins
    with pytest.raises(ExperimentError, match="'sideways'"):
        InnerLoops("sideways")
    with pytest.raises(ExperimentError, match="leaves the major loop"):
        InnerLoops(components=((1.0, 7.0, 0, 0, 0, 0),))
    ident = get_experiment("table1").identification
    plain, win = identification_trajectory(ident, ramp_s=0.3, dt=dt)
    rich, win2 = identification_trajectory(ident.replace(inner_loops=True), ramp_s=0.3, dt=dt)
    np.testing.assert_array_equal(rich[: plain.size], plain)
    assert win2.start == win.start and win2.stop == rich.size > plain.size + 4000
    assert np.max(np.abs(np.diff(rich))) < 0.5


def test_a_sweep_spans_its_band_from_its_minimum():
    from pihyst.experiments._runner import identification_trajectory
    from pihyst.experiments._trajectories import Sweep, signal_from_dict, signal_to_dict

    dt = 1e-4
    sw = Sweep(0.5, 25.0, duration_s=8.0, pp_um=13.0, mean_um=7.5)
    t = np.arange(round(9.0 / dt)) * dt
    z = sw(t)
    assert z[0] == pytest.approx(1.0) and z.min() >= 1.0 - 1e-12 and z.max() <= 14.0 + 1e-12
    # The instantaneous frequency, from the spacing of the minima, is f0 exp(k t): the same time
    # in every octave, f1 at the end and after it.
    lows = t[1:-1][(z[1:-1] < z[:-2]) & (z[1:-1] <= z[2:])]
    mid, f = 0.5 * (lows[1:] + lows[:-1]), 1.0 / np.diff(lows)
    k = np.log(50.0) / 8.0
    inside = mid < 8.0
    np.testing.assert_allclose(f[inside], 0.5 * np.exp(k * mid[inside]), rtol=0.05)
    assert f[~inside] == pytest.approx(25.0, rel=1e-3)
    assert signal_from_dict(signal_to_dict(sw)) == sw and sw.label == "sweep 0.5-25 Hz"
    ident = get_experiment("table1").delay_identification
    rich, win = identification_trajectory(ident, ramp_s=0.3, dt=1e-3)
    plain, _ = identification_trajectory(ident.replace(sweep=None), ramp_s=0.3, dt=1e-3)
    np.testing.assert_array_equal(rich[: plain.size], plain)
    np.testing.assert_allclose(rich[plain.size :], ident.sweep(np.arange(rich.size - plain.size) * 1e-3))
    assert win.stop == rich.size and np.max(np.abs(np.diff(rich))) < 1.1
    assert ident.period_s == pytest.approx(0.1)


def test_the_default_bench_delay_estimate_lies_between_0_7_and_1_1_ms():
    from pihyst.experiments._runner import Cancelled, Context

    spec = get_experiment("table2")
    for ident in (spec.delay_identification, spec.identification.replace(delay="auto")):
        fit = Context(spec.replace(delay_identification=ident), Cancelled(None)).delay_fit
        assert 0.7e-3 <= fit.delay <= 1.1e-3, ident
        assert fit.model.delay == fit.delay and 0 < fit.delay_uncertainty < 0.1e-3


@pytest.fixture(scope="module")
def delay_result():
    spec = get_experiment("table1").replace(
        signals=(Sine(1.0),),
        controllers=("rate-independent", *DELAY_ROWS),
        protocols=("steady",),
        repeats=1,
        duration_s=1.0,
        lead_in_s=0.5,
    )
    return run_experiment(spec)


def test_delay_aware_rows_remove_the_delay_offset(delay_result):
    t = delay_result.table.set_index("controller")["rmse_um"]
    assert list(t.index) == ["rate-independent", *DELAY_ROWS]
    assert t["rate-independent"] > 0.15  # the chapter's model: the delay left as a slow offset
    assert t["rate-independent + delay"] < 0.5 * t["rate-independent"]
    assert t["rate-dependent + delay"] < 0.06


def test_the_estimated_delay_is_in_the_saved_and_printed_results(delay_result, tmp_path, capsys):
    from pihyst.cli._experiment import delay_lines

    delays = delay_result.info["delays"]
    ri, rd = delays["delay_identification"], delays["delay_rate_identification"]
    assert ri["method"] == "auto" and 0.7e-3 <= ri["delay_s"] <= 1.1e-3 and ri["delay_uncertainty_s"] > 0
    assert rd["method"] == "from delay_identification" and rd["delay_s"] == ri["delay_s"]
    assert delay_result.info["delay_identification"]["delay"] == ri["delay_s"]
    saved = json.loads((delay_result.save(tmp_path / "r") / "info.json").read_text())
    assert saved["delays"] == json.loads(json.dumps(delays))
    lines = "\n".join(delay_lines(delay_result.info))
    assert f"{ri['delay_s'] * 1e3:.3f} +- {ri['delay_uncertainty_s'] * 1e3:.3f} ms" in lines
    assert delay_lines({}) == []


def test_delay_zero_paths_are_unchanged():
    """The chapter's rows do not depend on the delay-aware ones beside them, and a delay-aware
    identification with delay 0 and no inner loops is the chapter's, bit for bit."""
    base = small_spec(signals=(Sine(10.0),), protocols=("steady",), repeats=1)
    alone = run_experiment(base)
    ident = base.identification.replace(delay=0.0)
    both = run_experiment(
        base.replace(controllers=(*base.controllers, "rate-independent + delay"), delay_identification=ident)
    )
    t = both.table.set_index("controller")["rmse_um"]
    pd.testing.assert_series_equal(alone.table.set_index("controller")["rmse_um"], t.iloc[:2])
    assert t["rate-independent + delay"] == t["rate-independent"]
    assert "delays" not in alone.info and both.info["delays"]["delay_identification"]["delay_s"] == 0.0


@pytest.mark.slow
def test_table2_delay_aware_rows_track_the_multi_frequency_profile():
    spec = get_experiment("table2").replace(protocols=("steady",), repeats=1)
    t = run_experiment(spec).table.set_index("controller")["rmse_um"]
    assert t["rate-independent"] == pytest.approx(0.2527, rel=0.05)
    assert t["rate-dependent"] == pytest.approx(0.3601, rel=0.05)
    assert t["rate-independent + delay"] <= 0.11 and t["rate-dependent + delay"] <= 0.11


@pytest.mark.slow
def test_table1_delay_aware_rows_stay_under_0_05_um_at_every_frequency():
    spec = get_experiment("table1").replace(protocols=("steady",), repeats=1)
    result = run_experiment(spec)
    t = result.table.set_index(["frequency_hz", "controller"])["rmse_um"]
    assert sorted({f for f, _ in t.index}) == [1.0, 4.0, 7.0, 10.0, 13.0, 16.0, 19.0]
    for (f, name), v in t.items():
        if name in DELAY_ROWS:
            assert v <= 0.05, (f, name, v)
        elif name == "rate-independent":
            assert v > 0.06, (f, name, v)  # the chapter's model, the delay left in its memory
    ident = result.info["delay_identification"]
    assert len(ident["creep_tau"]) == 1 and ident["creep_rule"].startswith("auto, on")


def test_context_reports_steps_and_honours_cancellation():
    from pihyst.experiments import Cancelled, Context

    spec = small_spec()
    steps = []
    ctx = Context(spec, Cancelled(None), lambda: steps.append(1))
    assert ctx.cancellation is not None and not ctx.identified("fit")
    first = ctx.fit
    assert steps == [1] and ctx.identified("fit")
    assert ctx.fit is first and steps == [1]  # identified once, reported once
    stop = Context(spec, Cancelled(lambda: True))
    with pytest.raises(ExperimentCancelled):
        _ = stop.fit
    assert not stop.identified("fit")


def test_a_run_handle_starts_its_run_when_made():
    from pihyst.experiments import RunHandle

    handle = RunHandle(small_spec(controllers=("no-model",), repeats=1), None)
    assert handle.wait(60.0) and handle.status == "done"
    assert len(handle.result().table) > 0
    pd.testing.assert_frame_equal(handle.partial(), handle.result().table)
