"""The designed identification record (pihyst.experiments) and ``pihyst excitation``."""

from __future__ import annotations

import itertools
import json
import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from pihyst.cli._commands import main
from pihyst.errors import PihystError
from pihyst.experiments import (
    IdentificationExcitation,
    excitation_design,
    identification_excitation,
)
from pihyst.experiments._excitation import MIN_SAMPLES_PER_PERIOD, RAMP_START

NAMES = ["settle-in", "major loop", "amplitude ramp up", "amplitude ramp down", "holds",
         "minor loops from above", "minor loops from below", "rate sweep", "end at rest"]


@pytest.fixture
def run(capsys):
    def _run(*args, check=True):
        capsys.readouterr()
        try:
            code = main([*map(str, args)])
        except SystemExit as e:
            code = e.code
        out, err = capsys.readouterr()
        if check and code != 0:
            raise AssertionError(f"exit {code}: {err}")
        return SimpleNamespace(returncode=code, stdout=out, stderr=err)

    return _run


def window(ex, name, t, x):
    seg = next(s for s in ex.segments if s.name == name)
    inside = (t >= seg.start_s) & (t < seg.stop_s)
    return seg, t[inside], x[inside]


def turning_points(x):
    d = np.diff(x)
    keep = d != 0
    idx = np.flatnonzero(keep)
    s = np.sign(d[keep])
    turns = idx[1:][s[1:] != s[:-1]]
    return x[turns]


def test_segments_tile_the_record_in_order():
    ex = IdentificationExcitation(0.0, 10.0)
    segs = ex.segments
    assert [s.name for s in segs] == NAMES
    assert segs[0].start_s == 0.0
    for a, b in itertools.pairwise(segs):
        assert a.stop_s == pytest.approx(b.start_s, abs=1e-12)
        assert a.stop_s > a.start_s
    assert segs[-1].stop_s == pytest.approx(ex.length_s)


def test_signal_is_continuous_in_range_and_rests_at_both_ends():
    ex = IdentificationExcitation(1.0, 9.0, rest=0.0 + 2.0)
    dt = 1e-4
    _t, x = ex.sample(dt)
    assert x[0] == x[-1] == 2.0
    assert x.min() >= 1.0 - 1e-12 and x.max() <= 9.0 + 1e-12
    # the fastest part moves at pi * range * f_top: no step anywhere
    bound = math.pi * 8.0 * ex.highest_hz * dt
    assert np.max(np.abs(np.diff(x))) <= 1.01 * bound


def test_each_segment_does_what_it_says():
    ex = IdentificationExcitation(0.0, 10.0, major_hz=2.0, hold_s=1.5, nested_loops=6,
                                  nested_ratio=0.7)
    t, x = ex.sample(1e-4)
    seg, ts, xs = window(ex, "settle-in", t, x)
    assert xs.max() == pytest.approx(10.0, abs=1e-6)  # wipes out the memory at x_max
    _, _, xs = window(ex, "major loop", t, x)
    tp = turning_points(xs)
    assert len(tp) == 2 * ex.major_cycles - 1
    np.testing.assert_allclose(tp[::2], 10.0, atol=1e-6)
    _, _, xs = window(ex, "amplitude ramp up", t, x)
    peaks = turning_points(xs)[::2]
    assert np.all(np.diff(peaks) > 0) and peaks[-1] < 10.0 and peaks[0] > RAMP_START * 10.0
    _, _, xs = window(ex, "amplitude ramp down", t, x)
    peaks = turning_points(xs)[::2]
    assert np.all(np.diff(peaks) < 0)
    # four holds of hold_s at mid, top, mid, bottom
    _, ts, xs = window(ex, "holds", t, x)
    for level in (5.0, 10.0, 0.0):
        held = np.isclose(xs, level, atol=1e-9)
        assert held.sum() * 1e-4 >= (2 if level == 5.0 else 1) * 1.5 - 1e-3
    # nested loops: half-waves of half a major period ending at mid +- R/2 q^k, each inside the last
    half = 0.5 / ex.major_hz
    k = np.arange(1, ex.nested_loops + 1)
    for name, first, sign in (("minor loops from above", 10.0, 1.0),
                              ("minor loops from below", 0.0, -1.0)):
        seg = next(s for s in ex.segments if s.name == name)
        entered = seg.start_s + (half if first == 10.0 else 0.0)  # from above: a move up first
        assert float(ex(entered)) == pytest.approx(first, abs=1e-9)
        ends = ex(entered + k * half)
        np.testing.assert_allclose(ends, 5.0 - sign * (-1.0) ** (k + 1) * 5.0 * 0.7**k, atol=1e-9)
        assert np.all(np.diff(np.abs(ends - 5.0)) < 0) and np.all(np.diff(np.sign(ends - 5.0)) != 0)
        assert seg.stop_s == pytest.approx(entered + (ex.nested_loops + 1) * half)
        _, _, xs = window(ex, name, t, x)
        assert xs.min() >= -1e-12 and xs.max() <= 10.0 + 1e-12
    # the sweep: a whole number of cycles, its half-periods shrinking
    seg, ts, xs = window(ex, "rate sweep", t, x)
    assert ex.x_min == pytest.approx(float(ex(seg.stop_s - 1e-9)), abs=1e-6)
    mins = ts[1:-1][(xs[1:-1] < xs[:-2]) & (xs[1:-1] <= xs[2:])]
    assert len(mins) >= ex.sweep_cycles - 1
    assert np.all(np.diff(np.diff(mins)) < 1e-3)
    _, _, xs = window(ex, "end at rest", t, x)
    assert xs[-1] == ex.rest


def test_signal_is_affine_in_the_range_and_does_not_depend_on_the_sample_rate():
    unit = IdentificationExcitation(0.0, 1.0)
    scaled = IdentificationExcitation(2.0, 7.0)
    t = np.linspace(0.0, unit.length_s, 5001)
    np.testing.assert_allclose(scaled(t), 2.0 + 5.0 * unit(t), atol=1e-12)
    _fine_t, fine = unit.sample(1e-4)
    _coarse_t, coarse = unit.sample(1e-3)
    np.testing.assert_allclose(fine[::10][: coarse.size], coarse, atol=1e-12)


def test_identification_excitation_is_the_design_sampled():
    t, x = identification_excitation(1e-3, 0.0, 10.0, major_hz=2.0)
    ex = excitation_design(1e-3, 0.0, 10.0, major_hz=2.0)
    np.testing.assert_array_equal(t, np.arange(t.size) * 1e-3)
    np.testing.assert_array_equal(x, ex(t))


def test_duration_is_filled_by_the_holds_and_the_sweep():
    for duration in (40.0, 60.0, 123.4):
        ex = excitation_design(1e-3, 0.0, 10.0, duration_s=duration)
        assert ex.length_s == pytest.approx(duration, abs=1e-9)
        t, _x = ex.sample(1e-3)
        assert t[-1] == pytest.approx(duration, abs=1e-3)
    longer = excitation_design(1e-3, 0.0, 10.0, duration_s=120.0)
    shorter = excitation_design(1e-3, 0.0, 10.0, duration_s=40.0)
    assert longer.hold_s > shorter.hold_s and longer.sweep_length_s > shorter.sweep_length_s


def test_default_sweep_top_follows_the_sample_rate():
    assert excitation_design(1e-3, 0, 1).sweep_hz == (0.5, 20.0)
    assert excitation_design(1e-2, 0, 1).sweep_hz == (0.5, 1.0 / (MIN_SAMPLES_PER_PERIOD * 1e-2))


@pytest.mark.parametrize("call, words", [
    (lambda: IdentificationExcitation(1.0, 1.0), "`x_max` must be above `x_min`"),
    (lambda: IdentificationExcitation(0.0, float("nan")), "`x_max` must be a finite number"),
    (lambda: IdentificationExcitation(0.0, 1.0, rest=2.0), "`rest` must lie in"),
    (lambda: IdentificationExcitation(0.0, 1.0, nested_ratio=1.0), "`nested_ratio`"),
    (lambda: IdentificationExcitation(0.0, 1.0, ramp_cycles=1), "`ramp_cycles`"),
    (lambda: IdentificationExcitation(0.0, 1.0, sweep_hz=(5.0, 2.0)), "f1_hz > f0_hz"),
    (lambda: IdentificationExcitation(0.0, 1.0, sweep_hz=3.0), "`sweep_hz` must be two"),
    (lambda: IdentificationExcitation(0.0, 1.0, hold_s=0.0), "`hold_s` must be a positive"),
    (lambda: IdentificationExcitation(0.0, 1.0).sample(0.01), "at most 0.0025 s"),
    (lambda: IdentificationExcitation(0.0, 1.0).sample(float("inf")), "`dt`"),
    (lambda: IdentificationExcitation(0.0, 1.0).sample(1e-7), "samples (limit"),
    (lambda: excitation_design(0.1, 0.0, 1.0), "default rate sweep"),
    (lambda: excitation_design(1e-3, 0.0, 1.0, duration_s=10.0), "`duration` must be at least"),
    (lambda: excitation_design(1e-3, 0.0, 1.0, duration_s=60.0, hold_s=1.0), "not both"),
])
def test_bad_arguments_are_refused_in_one_line(call, words):
    with pytest.raises(PihystError, match=None) as e:
        call()
    assert words in str(e.value) and "\n" not in str(e.value)


def test_cli_writes_the_library_signal_as_csv(run, tmp_path):
    out = tmp_path / "exc.csv"
    p = run("excitation", "-o", out, "--dt", 5e-4, "--min", 0.0, "--max", 9.5, "--rest", 1,
            "--frequency", 2, "--sweep", 1, 15, "--hold", 1)
    assert "settle-in" in p.stdout and "fit with --skip 4 --period 0.5" in p.stdout
    table = pd.read_csv(out)
    assert list(table.columns) == ["time_s", "command_V"]
    t, x = identification_excitation(5e-4, 0.0, 9.5, rest=1.0, major_hz=2.0, sweep_hz=(1.0, 15.0),
                                      hold_s=1.0)
    np.testing.assert_allclose(table["time_s"], t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(table["command_V"], x, rtol=1e-9, atol=1e-9)


def test_cli_json_gives_the_segments_and_never_replaces_without_force(run, tmp_path):
    out = tmp_path / "exc.csv"
    p = run("excitation", "-o", out, "--dt", 1e-3, "--min", 0, "--max", 10, "--duration", 60, "--json")
    doc = json.loads(p.stdout)
    assert [s["name"] for s in doc["segments"]] == NAMES
    assert doc["duration_s"] == pytest.approx(60.0, abs=1e-3) and doc["samples"] == 60001
    before = out.read_bytes()
    again = run("excitation", "-o", out, "--dt", 1e-3, "--min", 0, "--max", 5, check=False)
    assert again.returncode == 1 and "--force" in again.stderr and out.read_bytes() == before
    run("excitation", "-o", out, "--dt", 1e-3, "--min", 0, "--max", 5, "--force")
    assert pd.read_csv(out)["command_V"].max() == pytest.approx(5.0)


def test_cli_unit_is_one_safe_header_cell(run, tmp_path):
    out = tmp_path / "exc.csv"
    run("excitation", "-o", out, "--dt", 1e-3, "--min", 0, "--max", 10, "--unit", 'V,"x"')
    table = pd.read_csv(out)
    assert list(table.columns) == ["time_s", 'command_V,"x"']


@pytest.mark.parametrize("args, words", [
    (("--min", 5, "--max", 1), "--max must be above --min"),
    (("--min", 0, "--max", 1, "--rest", 3), "--rest must lie between"),
    (("--min", 0, "--max", 1, "--sweep", 5, 2), "--sweep F0 F1 must rise"),
    (("--min", 0, "--max", 1, "--duration", 60, "--hold", 1), "--duration or --hold"),
    (("--min", 0, "--max", 1, "--duration", 5), "`duration` must be at least"),
    (("--min", 0, "--max", 1, "--frequency", 100), "samples a period"),
])
def test_cli_refuses_in_one_line_and_writes_nothing(run, tmp_path, args, words):
    out = tmp_path / "exc.csv"
    p = run("excitation", "-o", out, "--dt", 1e-3, *args, check=False)
    assert p.returncode == 1
    assert words in p.stderr and p.stderr.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("args", [("--dt", "nan"), ("--dt", "-1"), ("--min", "x"), ("--unit", "")])
def test_cli_usage_errors(run, tmp_path, args):
    base = {"--dt": "1e-3", "--min": "0", "--max": "1"}
    base[args[0]] = args[1]
    flat = [v for kv in base.items() for v in kv]
    p = run("excitation", "-o", tmp_path / "e.csv", *flat, check=False)
    assert p.returncode == 2 and "expected" in p.stderr


def test_workbench_button_downloads_the_library_record_over_the_excitations_range():
    import threading

    from app.panels.parameters import ParametersPanel

    sent, notes = [], []
    doc = {"name": "bench", "model": {"input_unit": "um"}, "data": None,
           "excitation": {"waveform": "sine", "amplitude": 12.0, "offset": 1.0, "frequency_hz": 2.0,
                          "cycles": 2}}
    client = SimpleNamespace(send_file_download=lambda name, content, **kw: sent.append((name, content)))
    state = SimpleNamespace(lock=threading.Lock(), doc=doc, client=client,
                            notify=lambda title, body, **kw: notes.append(body))
    ParametersPanel._on_download_excitation(SimpleNamespace(state=state), None)
    (name, content), = sent
    assert name == "bench.identification-record.csv"
    lines = content.decode().splitlines()
    assert lines[0] == "time_s,command_um"
    t, x = identification_excitation(1e-3, 1.0, 13.0, major_hz=2.0)
    got = np.loadtxt(lines[1:], delimiter=",")
    np.testing.assert_allclose(got[:, 0], t, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], x, rtol=1e-9, atol=1e-9)
    assert "settle-in" in notes[0]
    doc["data"] = {"dt": 5e-4, "input_unit": "V"}
    ParametersPanel._on_download_excitation(SimpleNamespace(state=state), None)
    lines = sent[-1][1].decode().splitlines()
    assert lines[0] == "time_s,command_V" and float(lines[2].split(",")[0]) == 5e-4
