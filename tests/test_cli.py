"""The pihyst command line, in-process (``pihyst.cli.main``), and two real-subprocess smoke tests."""

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import pihyst
from pihyst.cli import main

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


def test_bench_runs_small(run):
    p = run("bench", "--samples", 20000, "--reference-samples", 2000, "--json", "--no-fit")
    res = json.loads(p.stdout)
    assert set(res["forward"]) == {"sinusoid", "random-walk"}
    assert res["step"]["us_per_step"] > 0


def test_invert_and_export_other_kinds(tmp_path, run):
    from pihyst.singular import SingularityFreePI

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
    from pihyst.bench import bench_fit, format_fit_report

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
