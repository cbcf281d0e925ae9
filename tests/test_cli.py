"""The pihyst command line, in-process (``pihyst.cli.main``), and two real-subprocess smoke tests."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import pihyst
from pihyst.cli._commands import main

DATA = Path(__file__).resolve().parent.parent / "static" / "data"
NTU = DATA / "ntu_p885_identification.dat"


@pytest.fixture
def run(capsys):
    """``pihyst ARGS`` in this process: returns an object with returncode, stdout and stderr."""

    def _run(*args, check=True):
        capsys.readouterr()
        try:
            code = main([*map(str, args), *(["--no-progress"] if args and args[0] in ("fit", "bench")
                                            else [])])
        except SystemExit as e:  # argparse usage errors
            code = e.code
        out, err = capsys.readouterr()
        p = SimpleNamespace(returncode=code, stdout=out, stderr=err)
        if check and p.returncode != 0:
            raise AssertionError(f"exit {p.returncode}: {p.stderr}")
        return p

    return _run


def run_subprocess(*args):
    return subprocess.run([sys.executable, "-m", "pihyst.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def assert_one_line_error(p, match):
    assert p.returncode != 0
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 or lines[0].startswith("usage:"), p.stderr
    assert match in p.stderr, p.stderr


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    model = d / "ntu.json"
    report = d / "report.json"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["fit", str(NTU), "--input-col", "1", "--output-col", "5", "--dt", "0.005",
                     "--train-seconds", "20", "--input-unit", "V", "-o", str(model), "--json",
                     "--no-progress"]) == 0
    report.write_text(buf.getvalue())
    return d, model, json.loads(buf.getvalue())


def test_fit_writes_a_model_and_json_report(fitted):
    _, model, report = fitted
    assert report["holdout_rmse_pct"] < 0.3
    assert report["skip_samples"] == 142 and report["creep_tau"] and report["delay_method"] == "auto"
    assert 0.01 < report["delay"] < 0.03 and report["lag_samples"] == round(report["delay"] / 0.005)
    assert report["n_play"] == 10 and report["n_deadzone"] == 4
    m = pihyst.load(model)
    assert m.input_unit == "V" and m.dt == 0.005
    assert m.delay == report["delay"] and m.creep.tau.tolist() == report["creep_tau"]


def test_fit_text_report(tmp_path, run):
    p = run("fit", NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--skip", 1,
            "--n-deadzone", 1, "--no-refine", "--lag", 4, "--no-creep", "-o", tmp_path / "c.json")
    assert "holdout" in p.stdout and "conditioning" in p.stdout
    assert "delay 20 ms = 4 samples, given" in p.stdout and "creep: none (off)" in p.stdout
    assert "skipped 200 samples (1 s; given)" in p.stdout
    p = run("fit", NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--train-seconds", 20,
            "--creep-tau", 15, "--delay", 0.02, "--no-refine")
    assert "tau 15 s" in p.stdout and "delay 20 ms = 4 samples, given" in p.stdout
    assert "auto: until the input has reached" in p.stdout
    p = run("fit", NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--train-seconds", 20,
            "--period", 1.5, "--delay", 0.02, "--no-refine")
    assert "(period 1.5 s)" in p.stdout


def test_apply_scores_and_writes_csv(fitted, tmp_path, run):
    _, model, _ = fitted
    out = tmp_path / "out.csv"
    p = run("apply", model, NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "-o", out,
            "--json")
    scores = json.loads(p.stdout)
    assert scores["samples"] == 8027 and scores["rmse_pct"] < 5
    assert scores["delay"] == pihyst.load(model).delay  # the model's own delay, no --lag
    head = out.read_text().splitlines()[0]
    assert head == "1,model_output,5,error"
    # --lag replaces the model's delay
    p = run("apply", model, NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--lag", 4,
            "--json")
    assert "delay" not in json.loads(p.stdout) and json.loads(p.stdout)["rmse_pct"] < 5


def test_invert_and_export(fitted, tmp_path, run):
    _, model, _ = fitted
    inv = tmp_path / "inv.json"
    run("invert", model, "-o", inv)
    assert pihyst.load(inv).kind == "inverse-modified-pi"
    h = tmp_path / "m.h"
    run("export", model, "--format", "c", "--prefix", "ntu", "-o", h)
    assert "ntu_inverse_step" in h.read_text()
    csv = tmp_path / "m.csv"
    run("export", model, "--format", "csv", "-o", csv)
    assert csv.read_text().startswith("# pihyst modified-pi")


def test_invert_refuses_ill_conditioned_unless_forced(tmp_path, run):
    m = tmp_path / "ill.json"
    pihyst.save(pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2]), m)
    p = run("invert", m, "-o", tmp_path / "inv.json", check=False)
    assert_one_line_error(p, "ill-conditioned")
    assert "W_h0 = -0.2" in p.stderr
    assert not (tmp_path / "inv.json").exists()
    p = run("invert", m, "-o", tmp_path / "inv.json", "--force")
    doc = json.loads((tmp_path / "inv.json").read_text())
    assert doc["kind"] == "inverse-modified-pi" and doc["forced"] is True
    assert np.allclose(doc["play"]["w"], [-5, -5, 20, -6.6667, -1.3333, -0.5714], atol=5e-5)
    assert "NOT an inverse" in p.stderr


def test_errors_are_one_clear_line(tmp_path, run):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    assert_one_line_error(run("invert", bad_json, "-o", tmp_path / "x.json", check=False),
                          "not valid JSON")
    future = tmp_path / "future.json"
    future.write_text(json.dumps({"format": "pihyst-model", "version": 99, "kind": "modified-pi"}))
    assert_one_line_error(run("invert", future, "-o", tmp_path / "x.json", check=False),
                          "newer pihyst")
    assert_one_line_error(run("fit", tmp_path / "nope.csv", "--input-col", 1, "--output-col", 2,
                              "--dt", 0.001, "-o", tmp_path / "m.json", check=False), "cannot read")
    csv = tmp_path / "text.csv"
    csv.write_text("t,u,y\n" + "\n".join(f"{i},{i % 7},{'oops' if i == 5 else i % 5}"
                                          for i in range(300)))
    assert_one_line_error(run("fit", csv, "--input-col", "u", "--output-col", "y", "--time-col", "t",
                              "-o", tmp_path / "m.json", check=False), "non-numeric")
    assert_one_line_error(run("fit", csv, "--input-col", 9, "--output-col", "y", "--dt", 0.001,
                              "-o", tmp_path / "m.json", check=False), "no input column '9'")
    assert not (tmp_path / "m.json").exists()


def test_usage_errors_exit_2(run):
    for args in ((), ("fit", "--n-play", "many"), ("fit", "--skip", "soon"), ("fit", "--delay", "-1")):
        p = run(*args, check=False)
        assert p.returncode == 2 and "usage:" in p.stderr, args
    assert_one_line_error(run("fit", check=False), "name a data file")


def test_bench_runs_small(bench_json):
    code, res = bench_json  # `pihyst bench --json` at small sizes (tests/conftest.py)
    assert code == 0
    assert set(res["forward"]) == {"sinusoid", "random-walk"}
    assert res["step"]["us_per_step"] > 0
    assert res["simulator"]["benches"] and res["startup"]["import numpy"]["ratio"] == 1.0


def test_invert_and_export_other_kinds(tmp_path, run):
    from pihyst.ill_conditioned._singularity_free import SingularityFreePI

    rate = tmp_path / "rate.json"
    pihyst.save(pihyst.RateDependentPI(r=[0, 1.0, 2.0], w=[1, 0.5, 0.2], c=[1e-3, 1e-4, 0],
                                       v_max=800.0), rate)
    run("invert", rate, "-o", tmp_path / "rate-inv.json")
    assert pihyst.load(tmp_path / "rate-inv.json").kind == "inverse-rate-dependent-pi"
    run("export", rate, "-o", tmp_path / "rate.h")
    ill = pihyst.ModifiedPI(r=[0, 1, 2, 3, 4, 5], w=[-0.2, 0.1, 0.2, 0.2, 0.2, 0.2])
    sf = tmp_path / "sf.json"
    pihyst.save(SingularityFreePI(ill, x_max=10.0), sf)
    assert_one_line_error(run("invert", sf, "-o", tmp_path / "x.json", check=False),
                          "already a feedforward controller")
    run("export", sf, "--format", "csv", "-o", tmp_path / "sf.csv")
    assert "c=0.1" in (tmp_path / "sf.csv").read_text().splitlines()[0]


def test_bench_times_the_default_fit():
    from pihyst.cli._speed import bench_fit, format_fit_report

    f = bench_fit(repeats=1)
    assert f["seconds"] > 0 and f["holdout_rmse_pct"] < 0.3 and f["delay_evaluations"] > 0
    assert "default fit of ntu-p885" in format_fit_report(f)


def test_dt_is_required(run, tmp_path):
    csv = tmp_path / "r.csv"
    csv.write_text("\n".join(f"{i % 7},{i % 5}" for i in range(300)))
    p = run("fit", csv, "--input-col", 1, "--output-col", 2, check=False)
    assert_one_line_error(p, "sample period is unknown")
    p = run("apply", "m.json", csv, "--input-col", 1, check=False)
    assert p.returncode == 1 and "Traceback" not in p.stderr


def test_data_list_path_and_dataset(run, tmp_path):
    p = run("data", "list")
    assert "ntu-p885" in p.stdout and "smarthysteresis-150v-1hz" in p.stdout and "licence" in p.stdout
    p = run("data", "path", "ntu-p885")
    assert Path(p.stdout.strip()).read_bytes() == NTU.read_bytes()
    assert_one_line_error(run("data", "path", check=False), "name a record")
    assert_one_line_error(run("data", "path", "nope", check=False), "nope")
    model = tmp_path / "ntu.json"
    p = run("fit", "--dataset", "ntu-p885", "--train-seconds", 20, "--no-refine", "-o", model, "--json")
    rep = json.loads(p.stdout)
    assert rep["skip_samples"] == 142 and rep["model_file"] == str(model)
    m = pihyst.load(model)
    assert m.dt == 0.005 and m.input_unit == "V" and m.output_unit == "um"
    p = run("apply", model, "--dataset", "ntu-p885", "--json")
    assert json.loads(p.stdout)["samples"] == 8027
    assert_one_line_error(run("fit", NTU, "--dataset", "ntu-p885", check=False), "not both")


def test_progress_bar_helper_draws_on_a_stream():
    import io

    from pihyst.progress import tqdm_bar

    buf = io.StringIO()
    with tqdm_bar("fit", file=buf, delay=0.0, disable=False, mininterval=0.0) as cb:
        for f in (0.0, 0.5, 1.0):
            cb(f, "delay scan")
    assert "fit: delay scan" in buf.getvalue() and "100%" in buf.getvalue()


def test_subprocess_help():
    p = run_subprocess("--help")
    assert p.returncode == 0 and "fit" in p.stdout and "bench" in p.stdout


def test_subprocess_fit(tmp_path):
    p = run_subprocess("fit", "--dataset", "ntu-p885", "--train-seconds", 20, "-o", tmp_path / "m.json")
    assert p.returncode == 0, p.stderr
    assert "holdout" in p.stdout and "Traceback" not in p.stderr and (tmp_path / "m.json").exists()


# Outputs never destroy (issue 17): the input itself, anything not a regular file, and an existing
# file without --force are refused before any work; results go to new folders.

def _listing(folder):
    return {p.name: (os.lstat(p).st_mode, p.read_bytes() if p.is_file() and not p.is_symlink() else None)
            for p in folder.iterdir()}


@pytest.fixture
def cli_files(fitted, tmp_path):
    _, model, _ = fitted
    m = tmp_path / "m.json"
    m.write_bytes(model.read_bytes())
    rec = tmp_path / "rec.dat"
    rec.write_bytes(NTU.read_bytes())
    os.link(rec, tmp_path / "hard.dat")
    (tmp_path / "rec-link").symlink_to(rec)
    (tmp_path / "m-link.json").symlink_to(m)
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "folder").mkdir()
    (tmp_path / "kept.txt").write_text("keep me\n")
    return tmp_path


FIT = ("fit", "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--no-refine", "--no-creep", "--lag", 4,
       "--train-seconds", 20)


def _commands(d):
    """(arguments before -o, inputs) of every command with -o, reading d/rec.dat and d/m.json."""
    return {
        "fit": [*FIT[:1], d / "rec.dat", *FIT[1:]],
        "apply": ["apply", d / "m.json", d / "rec.dat", "--input-col", 1, "--output-col", 5, "--dt", 0.005],
        "invert": ["invert", d / "m.json"],
        "export": ["export", d / "m.json"],
        "export-csv": ["export", d / "m.json", "--format", "csv"],
    }


@pytest.mark.parametrize("command", ["fit", "apply", "invert", "export", "export-csv"])
def test_output_never_destroys_an_input_or_a_non_regular_file(cli_files, run, command):
    d = cli_files
    args = _commands(d)[command]
    before = _listing(d)
    own = (["m.json"] if command != "fit" else []) + (["rec.dat", "hard.dat"] if command in ("fit", "apply")
                                                     else [])
    for target, message in [*[(n, "reads") for n in own], ("fifo", "FIFO"), ("folder", "a folder"),
                            ("rec-link", "symbolic link"), ("m-link.json", "symbolic link")]:
        p = run(*args, "-o", d / target, "--force", check=False)
        assert_one_line_error(p, message)
    p = run(*args, "-o", d / "kept.txt", check=False)
    assert_one_line_error(p, "--force")
    assert _listing(d) == before  # nothing replaced, nothing hidden, no temporary file left
    run(*args, "-o", d / "kept.txt", "--force")
    assert (d / "kept.txt").read_text() != "keep me\n"
    assert (d / "rec.dat").read_bytes() == NTU.read_bytes()
    run(*args, "-o", d / "new.out")
    assert (d / "new.out").stat().st_size > 0


def test_fit_over_its_own_input_through_a_symlink_is_refused(cli_files, run):
    d = cli_files
    p = run(*FIT[:1], d / "rec-link", *FIT[1:], "-o", d / "rec.dat", "--force", check=False)
    assert_one_line_error(p, "under another name")
    assert (d / "rec.dat").read_bytes() == NTU.read_bytes()


def test_output_of_a_device_is_refused(fitted, tmp_path, run):
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    _, model, _ = fitted
    os.mknod(tmp_path / "full", 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    p = run("export", model, "-o", tmp_path / "full", "--force", check=False)
    assert_one_line_error(p, "character device")
    assert stat.S_ISCHR(os.lstat(tmp_path / "full").st_mode)


def test_new_outputs_follow_the_umask(fitted, tmp_path, run):
    _, model, _ = fitted
    old = os.umask(0o077)
    try:
        run("export", model, "-o", tmp_path / "m.h")
        run("invert", model, "-o", tmp_path / "inv.json")
    finally:
        os.umask(old)
    for name in ("m.h", "inv.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o600
    run("export", model, "-o", tmp_path / "m2.h")
    assert stat.S_IMODE((tmp_path / "m2.h").stat().st_mode) == 0o666 & ~old


def test_apply_writes_data_headers_as_text_not_formulas(fitted, tmp_path, run):
    _, model, _ = fitted
    csv = tmp_path / "hostile.csv"
    rows = [f"{5 + 5 * np.sin(i / 30):.6f},{10 + 10 * np.sin(i / 30):.6f}" for i in range(600)]
    csv.write_text('"=HYPERLINK(""http://evil.example"",""x"")",error\n' + "\n".join(rows) + "\n")
    out = tmp_path / "out.csv"
    run("apply", model, csv, "--input-col", 1, "--output-col", 2, "--dt", 0.005, "-o", out)
    import pandas as pd

    table = pd.read_csv(out)
    assert list(table.columns) == ["'=HYPERLINK(\"http://evil.example\",\"x\")", "model_output", "error_2",
                                   "error"]
    assert not any(str(c).startswith(("=", "+", "-", "@")) for c in table.columns)
    np.testing.assert_allclose(table["error"], table["model_output"] - table["error_2"])


def test_experiment_output_keeps_what_was_in_the_folder(tmp_path, run):
    results = tmp_path / "results"
    (results / "thesis").mkdir(parents=True)
    (results / "thesis" / "chapter1.tex").write_text("years of work")
    (results / "notes.txt").write_text("notes")
    old = os.umask(0o022)
    try:
        p = run("experiment", "table1", "--repeats", 1, "--no-progress", "-o", results)
    finally:
        os.umask(old)
    saved = Path(p.stdout.strip().splitlines()[-1].removeprefix("saved to "))
    assert saved.parent == results and saved.name.startswith("table1-")
    assert (saved / "table.csv").exists()
    assert (results / "thesis" / "chapter1.tex").read_text() == "years of work"
    assert (results / "notes.txt").read_text() == "notes"
    assert sorted(p.name for p in results.iterdir()) == sorted(["thesis", "notes.txt", saved.name])
    assert stat.S_IMODE(saved.stat().st_mode) == 0o755
    assert stat.S_IMODE((saved / "table.csv").stat().st_mode) == 0o644
    new = tmp_path / "fresh"
    p = run("experiment", "table1", "--repeats", 1, "--no-progress", "--json", "-o", new)
    assert json.loads(p.stdout)["saved_to"] == str(new) and (new / "spec.json").exists()


def test_experiment_output_on_a_file_is_refused_before_the_run(tmp_path, run):
    (tmp_path / "file").write_text("keep")
    os.mkfifo(tmp_path / "fifo")
    for target, message in (("file", "is a regular file"), ("fifo", "FIFO"), ("file/sub", "under a folder")):
        p = run("experiment", "table1", "--repeats", 1, "--no-progress", "-o", tmp_path / target,
                check=False)
        assert_one_line_error(p, message)
        assert "wall time" not in p.stdout  # refused before the run
    assert (tmp_path / "file").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "file"]


@pytest.mark.parametrize("args, message", [
    (("--dt", "1e-300"), "between 1e-09 and 3600"),
    (("--dt", "1e300"), "between 1e-09 and 3600"),
    (("--dt", "nan"), "between 1e-09 and 3600"),
    (("--creep-tau", "1e300"), "`--creep-tau` must be between one sample"),
    (("--creep-tau", "1e-300"), "`--creep-tau` must be between one sample"),
    (("--period", "1e-300"), "`--period` must be between two samples"),
    (("--skip", "1e300"), "`--skip` must be shorter than the record"),
    (("--delay", "1e300"), "`--delay` must be shorter than the record"),
    (("--max-delay", "1e300"), "`--max-delay` must be shorter than the record"),
    (("--train-seconds", "1e300"), "`--train-seconds` must be shorter than the record"),
    (("--input-unit", "\udcff"), "undecodable bytes"),
    (("--output-unit", "a\nb"), "printable characters"),
    (("--input-unit", ""), "printable characters"),
])
def test_absurd_values_are_one_line_refusals(tmp_path, run, args, message):
    base = ["fit", NTU, "--input-col", 1, "--output-col", 5, "--no-refine"]
    if args[0] != "--dt":
        base += ["--dt", 0.005]
    p = run(*base, *args, "-o", tmp_path / "m.json", check=False)
    assert_one_line_error(p, message)
    assert not (tmp_path / "m.json").exists()


def test_a_time_column_in_milliseconds_beyond_the_dt_bounds_is_refused(tmp_path, run):
    csv = tmp_path / "ms.csv"
    csv.write_text("t,u,y\n" + "\n".join(f"{i * 5e6},{i % 7},{i % 5}" for i in range(300)))
    assert_one_line_error(run("fit", csv, "--input-col", "u", "--output-col", "y", "--time-col", "t",
                              check=False), "divide them by 1000")


def test_undecodable_unit_in_a_model_file_is_refused_on_export(tmp_path, run):
    from pihyst.files.modelfile import dumps

    doc = json.loads(dumps(pihyst.ModifiedPI(r=[0, 1, 2], w=[1, 0.5, 0.2])))
    doc["units"]["input"] = "\udcff"
    m = tmp_path / "m.json"
    m.write_text(json.dumps(doc))
    for fmt in ("c", "csv"):
        p = run("export", m, "--format", fmt, "-o", tmp_path / f"out.{fmt}", check=False)
        assert "Traceback" not in p.stderr
        if p.returncode == 0:  # the exporter escaped or left out the unit: the file is valid UTF-8
            (tmp_path / f"out.{fmt}").read_bytes().decode("utf-8")
        else:
            assert_one_line_error(p, "udcff")


def test_bench_and_experiment_sizes_are_bounded(run):
    for args in (("bench", "--samples", 0), ("bench", "--samples", -5), ("bench", "--samples", 10**12),
                 ("bench", "--reference-samples", 0), ("experiment", "table1", "--repeats", 10**8),
                 ("experiment", "table1", "--repeats", 0)):
        p = run(*args, check=False)
        assert p.returncode == 2 and "Traceback" not in p.stderr and "between" in p.stderr, args


def test_numpy_runtime_warnings_do_not_reach_the_user(fitted, tmp_path, run, monkeypatch):
    import warnings

    from pihyst.cli import _commands as cli

    def noisy(args):
        np.log(np.zeros(1))  # numpy's divide-by-zero RuntimeWarning
        warnings.warn("mean of empty slice", RuntimeWarning, stacklevel=1)
        warnings.warn("a warning pihyst means", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(cli, "_cmd_data", noisy)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # as pytest may: main() must still keep them off stderr
        p = run("data", "list")
    assert "RuntimeWarning" not in p.stderr and "divide" not in p.stderr and "empty" not in p.stderr
    assert p.stderr.strip() == "pihyst: warning: a warning pihyst means"


def test_internal_errors_are_one_line(run, monkeypatch):
    from pihyst.cli import _commands as cli

    def broken(args):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(cli, "_cmd_data", broken)
    assert_one_line_error(run("data", "list", check=False), "least squares")

    def bug(args):
        raise KeyError("x")

    monkeypatch.setattr(cli, "_cmd_data", bug)
    p = run("data", "list", check=False)
    assert_one_line_error(p, "internal error: KeyError")
    assert p.returncode == 70


def test_invert_refuses_all_zero_play_weights_unless_forced(tmp_path, run):
    """All-zero play weights with creep: the inverse rests on the creep gain alone (issue 17)."""
    from pihyst.model._creep import Creep

    m = tmp_path / "zero.json"
    pihyst.save(pihyst.ModifiedPI(r=[0, 1, 2, 3], w=[0, 0, 0, 0], dt=0.005,
                                  creep=Creep(tau=[10.0], w=[0.5])), m)
    p = run("invert", m, "-o", tmp_path / "inv.json", check=False)
    assert_one_line_error(p, "ill-conditioned")
    assert not (tmp_path / "inv.json").exists()
    pihyst.save(pihyst.ModifiedPI(r=[0, 1, 2, 3], w=[0, 0, 0, 0]), tmp_path / "plain.json")
    assert_one_line_error(run("invert", tmp_path / "plain.json", "-o", tmp_path / "inv.json", check=False),
                          "ill-conditioned")


def test_a_sigterm_right_after_the_handler_is_set_still_ends_in_one_line(monkeypatch, capsys):
    """The handler runs at the next bytecode once it is set, which may still be the line that
    set it: that SIGTERM too ends as "terminated" with 143, never a traceback."""
    import signal

    from pihyst.cli import _commands

    real = signal.signal

    def set_then_signal(signum, handler):
        previous = real(signum, handler)
        if signum == signal.SIGTERM and handler is _commands._on_sigterm:
            handler(signum, None)  # as if the signal arrived at once
        return previous

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(_commands.signal, "signal", set_then_signal)
    assert _commands.main(["data", "list"]) == 143
    assert capsys.readouterr().err.strip() == "pihyst: terminated"
    assert signal.getsignal(signal.SIGTERM) is before  # the caller's handler is back


def test_sigterm_ends_in_one_line_and_leaves_no_temporary_files(tmp_path):
    import signal

    out = tmp_path / "m.json"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    proc = subprocess.Popen([sys.executable, "-m", "pihyst.cli", "fit", "--dataset", "ntu-p885", "-o", out],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    # Signal once the process has installed its SIGTERM handler (its own state, in /proc).
    status = Path(f"/proc/{proc.pid}/status")
    if not status.exists():
        proc.kill()
        pytest.skip("needs /proc to see the handler")
    while proc.poll() is None:
        caught = next((ln for ln in status.read_text().splitlines() if ln.startswith("SigCgt:")), "0")
        if int(caught.split()[-1], 16) >> (signal.SIGTERM - 1) & 1:
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    err = err.decode()
    assert proc.returncode == 143, err
    assert "pihyst: terminated" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
