"""The pihyst command line: real subprocesses, one-line errors, no tracebacks."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pihyst

DATA = Path(__file__).resolve().parent.parent / "static" / "data"
NTU = DATA / "ntu_p885_identification.dat"


def run(*args, check=True):
    p = subprocess.run([sys.executable, "-m", "pihyst.cli", *map(str, args)], capture_output=True,
                       text=True, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"exit {p.returncode}: {p.stderr}")
    return p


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
    p = run("fit", NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--skip", 1,
            "--lag", "auto", "--max-lag", 10, "--train-seconds", 20, "--input-unit", "V",
            "-o", model, "--json")
    return d, model, json.loads(p.stdout)


def test_fit_writes_a_model_and_json_report(fitted):
    _, model, report = fitted
    assert report["holdout_rmse_pct"] < 0.7
    assert report["n_play"] == 10 and report["n_deadzone"] == 4
    m = pihyst.load(model)
    assert m.input_unit == "V" and m.dt == 0.005


def test_fit_text_report(tmp_path):
    p = run("fit", NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "--skip", 1,
            "--n-deadzone", 1, "--no-refine", "-o", tmp_path / "c.json")
    assert "holdout" in p.stdout and "conditioning" in p.stdout


def test_apply_scores_and_writes_csv(fitted, tmp_path):
    _, model, _ = fitted
    out = tmp_path / "out.csv"
    p = run("apply", model, NTU, "--input-col", 1, "--output-col", 5, "--dt", 0.005, "-o", out,
            "--json")
    scores = json.loads(p.stdout)
    assert scores["samples"] == 8027 and scores["rmse_pct"] < 5
    head = out.read_text().splitlines()[0]
    assert head == "1,model_output,5,error"


def test_invert_and_export(fitted, tmp_path):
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


def test_invert_refuses_ill_conditioned_unless_forced(tmp_path):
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


def test_errors_are_one_clear_line(tmp_path):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    assert_one_line_error(run("invert", bad_json, "-o", tmp_path / "x.json", check=False),
                          "not valid JSON")
    future = tmp_path / "future.json"
    future.write_text(json.dumps({"format": "pihyst-model", "version": 99, "kind": "modified-pi"}))
    assert_one_line_error(run("invert", future, "-o", tmp_path / "x.json", check=False),
                          "newer pihyst")
    assert_one_line_error(run("fit", tmp_path / "nope.csv", "--input-col", 1, "--output-col", 2,
                              "-o", tmp_path / "m.json", check=False), "cannot read")
    csv = tmp_path / "text.csv"
    csv.write_text("t,u,y\n" + "\n".join(f"{i},{i % 7},{'oops' if i == 5 else i % 5}"
                                          for i in range(300)))
    assert_one_line_error(run("fit", csv, "--input-col", "u", "--output-col", "y",
                              "-o", tmp_path / "m.json", check=False), "non-numeric")
    assert_one_line_error(run("fit", csv, "--input-col", 9, "--output-col", "y",
                              "-o", tmp_path / "m.json", check=False), "no input column '9'")
    assert not (tmp_path / "m.json").exists()


def test_usage_errors_exit_2():
    p = run("fit", check=False)
    assert p.returncode == 2 and "usage:" in p.stderr


def test_bench_runs_small():
    p = run("bench", "--samples", 20000, "--reference-samples", 2000, "--json")
    res = json.loads(p.stdout)
    assert set(res["forward"]) == {"sinusoid", "random-walk"}
    assert res["step"]["us_per_step"] > 0


def test_invert_and_export_other_kinds(tmp_path):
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
