"""Fleets and sweeps (issue 23): batch fits and experiment sweeps on any executor."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from pihyst.cli import main
from pihyst.errors import ExperimentError, PihystError
from pihyst.experiments import Sine, get_experiment, run_experiment
from pihyst.files import _datasets as datasets
from pihyst.files._outputs import OutputError
from pihyst.fleet import (
    JOURNAL,
    FitOptions,
    InlineExecutor,
    SweepSpec,
    fit_batch,
    local_executor,
    read_journal,
    read_result_table,
    run_sweep,
)

OPTIONS = FitOptions({"input_col": "v", "output_col": "um", "dt": 0.005}, {"n_play": 6, "n_deadzone": 3})
# Columns that hold wall-clock figures or absolute paths: everything else must be identical.
VOLATILE = ("time_s",)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    """Three 10 s cuts of the NTU P-885 record, a corrupt one and an empty one."""
    folder = tmp_path_factory.mktemp("records")
    data = np.loadtxt(datasets.path("ntu-p885"))
    good = []
    for i in range(3):
        p = folder / f"ntu{i}.csv"
        np.savetxt(p, data[i * 2000 : (i + 1) * 2000, [0, 4]], delimiter=",", header="v,um", comments="")
        good.append(p)
    (folder / "corrupt.csv").write_text("v,um\n0.1,1.0\n0.2,abc\n0.3,\n")
    (folder / "empty.csv").write_text("")
    return good, folder / "corrupt.csv", folder / "empty.csv"


@pytest.fixture(scope="module")
def pool():
    with local_executor(2) as ex:
        yield ex


def _stable(rows):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def _models(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.json")) if p.name != "summary.json"}


def _dask_client():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed "
                                      "(pip install 'pihyst[distributed]')")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                       dashboard_address=None)
    return cluster, distributed.Client(cluster)


def test_batch_names_bad_records_and_fits_the_others(records, tmp_path):
    good, corrupt, empty = records
    res = fit_batch([*good, corrupt, empty], tmp_path / "out", options=OPTIONS, executor=InlineExecutor())
    assert [r["status"] for r in res.rows] == ["ok", "ok", "ok", "error", "error"]
    assert "non-numeric" in res.rows[3]["error"] and "empty" in res.rows[4]["error"]
    assert (res.fitted, res.skipped, res.failed) == (3, 0, 2)
    table = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(table["record"]) == ["ntu0.csv", "ntu1.csv", "ntu2.csv", "corrupt.csv", "empty.csv"]
    assert table["train_rmse_pct"].iloc[:3].between(0.01, 5).all()
    assert table["train_rmse_pct"].iloc[3:].isna().all()
    assert json.loads((tmp_path / "out" / "summary.json").read_text())[3]["status"] == "error"
    assert sorted(_models(tmp_path / "out")) == ["ntu0.json", "ntu1.json", "ntu2.json"]


def test_serial_pool_and_dask_give_identical_models_and_tables(records, tmp_path, pool):
    good, corrupt, _ = records
    inputs = [*good, corrupt]
    serial = fit_batch(inputs, tmp_path / "serial", options=OPTIONS, validation=good[:2],
                       executor=InlineExecutor())
    pooled = fit_batch(inputs, tmp_path / "pool", options=OPTIONS, validation=good[:2], executor=pool)
    assert _stable(serial.rows) == _stable(pooled.rows)
    assert _models(tmp_path / "serial") == _models(tmp_path / "pool")
    assert serial.rows[2]["validation_records"] == 2 and serial.rows[0]["validation_records"] == 1
    cluster, client = _dask_client()
    try:
        dasked = fit_batch(inputs, tmp_path / "dask", options=OPTIONS, validation=good[:2],
                           executor=client.get_executor())
    finally:
        client.close()
        cluster.close()
    assert _stable(serial.rows) == _stable(dasked.rows)
    assert _models(tmp_path / "serial") == _models(tmp_path / "dask")


def test_batch_model_is_the_single_fit_model(records, tmp_path, capsys):
    good, _, _ = records
    single = tmp_path / "single.json"
    assert main(["fit", str(good[0]), "--input-col", "v", "--output-col", "um", "--dt", "0.005",
                 "--n-play", "6", "--n-deadzone", "3", "-o", str(single), "--no-progress"]) == 0
    status = main(["fit", "--batch", str(good[0]), "--input-col", "v", "--output-col", "um", "--dt",
                   "0.005", "--n-play", "6", "--n-deadzone", "3", "-o", str(tmp_path / "b"),
                   "--no-progress", "--jobs", "1"])
    assert status == 0
    assert (tmp_path / "b" / "ntu0.json").read_bytes() == single.read_bytes()


def test_resume_skips_finished_records_and_a_killed_batch_goes_on(records, tmp_path):
    good, corrupt, _ = records
    out = tmp_path / "out"
    first = fit_batch([*good, corrupt], out, options=OPTIONS, executor=InlineExecutor())
    models = _models(out)
    again = fit_batch([*good, corrupt], out, options=OPTIONS, executor=InlineExecutor())
    assert (again.fitted, again.skipped) == (0, 4)
    assert _stable(again.rows) == _stable(first.rows)
    # A batch killed after its first record: one journal line, then half of the next one; the
    # second record's model file was written but not journalled.
    lines = (out / JOURNAL).read_text().splitlines()
    ntu0 = next(line for line in lines if '"ntu0.csv"' in line)
    (out / JOURNAL).write_text(ntu0 + "\n" + lines[1][: len(lines[1]) // 2])
    (out / "ntu2.json").unlink()
    resumed = fit_batch([*good, corrupt], out, options=OPTIONS, executor=InlineExecutor())
    assert (resumed.fitted, resumed.skipped) == (2, 1)
    assert _models(out) == models
    assert _stable(resumed.rows) == _stable(first.rows)
    assert set(read_journal(out)) == {str(p) for p in [*good, corrupt]}


def test_other_options_refit_and_never_replace_without_force(records, tmp_path):
    good, _, _ = records
    out = tmp_path / "out"
    fit_batch(good[:1], out, options=OPTIONS, executor=InlineExecutor())
    before = (out / "ntu0.json").read_bytes()
    other = FitOptions(OPTIONS.columns, {**OPTIONS.fit, "n_play": 5})
    assert other.hash != OPTIONS.hash
    res = fit_batch(good[:1], out, options=other, executor=InlineExecutor())
    assert res.rows[0]["status"] == "error" and "--force" in res.rows[0]["error"]
    assert (out / "ntu0.json").read_bytes() == before
    res = fit_batch(good[:1], out, options=other, executor=InlineExecutor(), force=True)
    assert res.rows[0]["status"] == "ok" and (out / "ntu0.json").read_bytes() != before


def test_batch_folder_rules(records, tmp_path):
    good, _, _ = records
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="holds other files"):
        fit_batch(good[:1], tmp_path / "theirs", options=OPTIONS, executor=InlineExecutor())
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError):
        fit_batch(good[:1], tmp_path / "file", options=OPTIONS, executor=InlineExecutor())
    with pytest.raises(PihystError, match="needs `input_col`"):
        FitOptions({"dt": 1.0}, {})
    with pytest.raises(PihystError, match="unknown batch fit option"):
        FitOptions(OPTIONS.columns, {"n_plays": 3})


def test_cli_batch_names_failures_and_expands_globs(records, tmp_path, capsys):
    good, corrupt, _ = records
    folder = good[0].parent
    status = main(["fit", "--batch", str(folder / "ntu*.csv"), str(corrupt), "--input-col", "v",
                   "--output-col", "um", "--dt", "0.005", "--n-play", "6", "-o", str(tmp_path / "o"),
                   "--no-progress", "--jobs", "1", "--json"])
    out = capsys.readouterr()
    assert status == 1
    doc = json.loads(out.out)
    assert doc["fitted"] == 3 and [f["record"] for f in doc["failed"]] == [str(corrupt)]
    assert "corrupt.csv" in out.err and "non-numeric" in out.err
    assert main(["fit", "--batch", str(folder / "nothing*.csv"), "--input-col", "v", "--output-col",
                 "um", "--dt", "0.005", "-o", str(tmp_path / "p")]) == 1
    assert "no file matches" in capsys.readouterr().err


def test_summary_reads_back_for_plotting(records, tmp_path):
    good, corrupt, _ = records
    fit_batch([*good[:2], corrupt], tmp_path / "o", options=OPTIONS, executor=InlineExecutor())
    for name in ("summary.csv", "summary.json"):
        t = read_result_table((tmp_path / "o" / name).read_bytes(), name=name)
        assert len(t) == 3 and "train_rmse_pct" in t
    with pytest.raises(PihystError, match="list of row objects"):
        read_result_table(b'{"a": 1}', name="x.json")


# --------------------------------------------------------------------------------------------
# Sweeps


def _small_sweep() -> SweepSpec:
    spec = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
                                            protocols=("steady",), duration_s=0.5, repeats=2)
    doc = spec.to_dict()
    doc["sweep"] = {
        "grid": {"actuator.load_kg": [0.0, 0.05], "controllers": ["no-model", "rate-independent"]},
        "random": {"samples": 2, "seed": 3, "params": {"actuator.noise_um": {"uniform": [0.001, 0.01]},
                                                       "seed": {"integers": [0, 1000]}}},
    }
    return SweepSpec.from_dict(doc)


def test_sweep_reproduces_the_single_runs_it_contains():
    sweep = _small_sweep()
    assert sweep.size == 8
    table = run_sweep(sweep, executor=InlineExecutor()).table
    assert len(table) == 8 * 2 and (table["error"] == "").all()
    for i, point in enumerate(sweep.points()):
        single = run_experiment(sweep.point_spec(point)).raw.reset_index(drop=True)
        rows = table[table["point"] == i].reset_index(drop=True)
        pd.testing.assert_frame_equal(rows[list(single.columns)], single, check_exact=True)
        assert (rows["actuator.load_kg"] == point["actuator.load_kg"]).all()
        assert (rows["root_seed"] == point["seed"]).all()
    # The random draws differ between samples and are the same every time the sweep is built.
    assert len({p["actuator.noise_um"] for p in sweep.points()}) == 2
    assert sweep.points() == SweepSpec.from_dict(sweep.to_dict()).points()


def test_sweep_is_identical_serial_pool_and_dask(pool):
    sweep = _small_sweep()
    serial = run_sweep(sweep, executor=InlineExecutor()).table
    pd.testing.assert_frame_equal(serial, run_sweep(sweep, executor=pool).table, check_exact=True)
    cluster, client = _dask_client()
    try:
        dasked = run_sweep(sweep, executor=client.get_executor()).table
    finally:
        client.close()
        cluster.close()
    pd.testing.assert_frame_equal(serial, dasked, check_exact=True)


@pytest.mark.parametrize("section, message", [
    ({"grid": {"actuator.loadkg": [0.0]}}, "unknown sweep parameter"),
    ({"grid": {"name": ["x"]}}, "cannot sweep"),
    ({"grid": {"actuator.load_kg": []}}, "non-empty list"),
    ({"grid": {"actuator.load_kg": [-1.0]}}, "sweep point 0"),
    ({"random": {"samples": 2, "params": {"actuator.noise_um": {"normal": [0, 1]}}}}, "distribution"),
    ({"random": {"samples": 2, "params": {"actuator.noise_um": {"uniform": [2, 1]}}}}, "low <= high"),
    ({"random": {"samples": 2}}, "needs both"),
    ({"other": {}}, "takes `grid` and `random`"),
])
def test_sweep_refuses_bad_sections(section, message):
    doc = get_experiment("table1").to_dict()
    doc["sweep"] = section
    with pytest.raises(ExperimentError, match=message):
        SweepSpec.from_dict(doc)


def test_cli_sweep_writes_table_and_figure(tmp_path, capsys):
    sweep = _small_sweep()
    spec = tmp_path / "sweep.json"
    spec.write_text(json.dumps(sweep.to_dict()))
    assert main(["experiment", str(spec), "--sweep", "--jobs", "1", "-o", str(tmp_path / "res"),
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "8 points, 16 rows" in out and "rate-independent" in out
    table = pd.read_csv(tmp_path / "res" / "table.csv")
    assert len(table) == 16 and {"point", "actuator.load_kg", "root_seed", "rmse_um"} <= set(table)
    fig = json.loads((tmp_path / "res" / "figure.json").read_text())
    assert {t["name"] for t in fig["data"]} == {"no-model", "rate-independent"}
    assert json.loads((tmp_path / "res" / "sweep.json").read_text())["sweep"] == sweep.to_dict()["sweep"]
    assert main(["experiment", "table1", "--sweep"]) == 1
    shutil.rmtree(tmp_path / "res")


# --------------------------------------------------------------------------------------------
# The workbench's Tables view


def test_workbench_tables_view_plots_columns_and_escapes(tmp_path):
    import types

    import viser

    from app.panels.tables import TablesPanel

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        client = types.SimpleNamespace(gui=server.gui, atomic=server.atomic)
        notes = []
        state = types.SimpleNamespace(client=client, job=lambda label, fn: fn, safe=lambda fn: fn,
                                      notify=lambda *a, **k: notes.append(a))
        panel = TablesPanel(state)
        panel.build()
        hostile = "<img src=x onerror=alert(1)>"
        csv = ("point,actuator.load_kg,controller,rmse_um,note\n"
               f"0,0.0,no-model,1.08,{hostile}\n1,0.0,rate-independent,0.05,a\n"
               "2,0.05,no-model,1.10,b\n3,0.05,rate-independent,0.06,c\n").encode()
        upload = types.SimpleNamespace(name=f"{hostile}.csv", content=csv)
        panel.t_upload = types.SimpleNamespace(value=upload)
        panel._on_upload(None)
        assert panel.t_y.value == "rmse_um" and panel.t_x.value == "actuator.load_kg"
        assert panel.t_group.value == "controller"
        fig = panel.figure()
        assert [t.name for t in fig.data] == ["no-model", "rate-independent"]
        assert list(fig.data[0].y) == [1.08, 1.10] and list(fig.data[1].x) == [0.0, 0.05]
        assert "<img" not in fig.layout.title.text and "&lt;img" in fig.layout.title.text
        assert "<img" not in panel.t_status.content
        panel.t_x.value = "note"
        panel.t_group.value = "(none)"
        fig = panel.figure()
        assert "<img" not in "".join(map(str, fig.data[0].x)) and len(fig.data) == 1
        panel.t_upload.value = types.SimpleNamespace(name="words.csv", content=b"a,b\nx,y\n")
        with pytest.raises(PihystError, match="no column of numbers"):
            panel._on_upload(None)
    finally:
        server.stop()


# --------------------------------------------------------------------------------------------
# Streaming, resuming, bounded memory (sweeps), and the lean parent of a batch


class CountingExecutor(InlineExecutor):
    """Serial, counting the tasks it is given."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)


def test_sweep_streams_to_its_journal_and_a_killed_sweep_resumes(tmp_path):
    from pihyst.fleet import SWEEP_JOURNAL

    sweep = _small_sweep()
    out = tmp_path / "res"
    first = run_sweep(sweep, out_dir=out, executor=InlineExecutor())
    assert first.folder == out and (first.ran, first.skipped, first.failed) == (8, 0, 0)
    lines = (out / SWEEP_JOURNAL).read_text().splitlines()
    assert len(lines) == 1 + 8 and json.loads(lines[0])["sweep"] == sweep.hash
    table, first_table = pd.read_csv(out / "table.csv"), first.table
    files = {n: (out / n).read_bytes() for n in ("table.csv", "table.json", "sweep.json", "figure.json")}
    # Killed after three points, the fourth line cut short, before the table files were written.
    (out / SWEEP_JOURNAL).write_text("\n".join(lines[:4]) + "\n" + lines[4][: len(lines[4]) // 2])
    for n in files:
        (out / n).unlink()
    counting = CountingExecutor()
    resumed = run_sweep(sweep, out_dir=out, executor=counting)
    assert resumed.folder == out and (resumed.ran, resumed.skipped) == (5, 3) and counting.submitted == 5
    assert {n: (out / n).read_bytes() for n in files} == files  # the same table, bit for bit
    pd.testing.assert_frame_equal(resumed.table, first_table, check_exact=True)
    assert len(table) == 16 and list(table["point"]) == sorted(table["point"])
    # A finished sweep run again runs nothing; another sweep never writes into its folder.
    again = CountingExecutor()
    assert run_sweep(sweep, out_dir=out, executor=again).skipped == 8 and again.submitted == 0
    other = SweepSpec.from_dict({**sweep.to_dict(), "sweep": {"grid": {"actuator.load_kg": [0.01]}}})
    elsewhere = run_sweep(other, out_dir=out, executor=InlineExecutor())
    assert elsewhere.folder.parent == out and elsewhere.ran == 1
    assert {n: (out / n).read_bytes() for n in files} == files


def test_cli_sweep_resumes_in_the_folder_of_the_same_command(tmp_path, capsys):
    sweep = _small_sweep()
    spec = tmp_path / "sweep.json"
    spec.write_text(json.dumps(sweep.to_dict()))
    (tmp_path / "results").mkdir()
    command = ["experiment", str(spec), "--sweep", "--jobs", "1", "-o", str(tmp_path / "results"),
               "--no-progress"]
    assert main(command) == 0
    (folder,) = (tmp_path / "results").iterdir()  # an existing folder: a new subfolder of it
    capsys.readouterr()
    assert main(command) == 0
    out = capsys.readouterr().out
    assert "8 points were already in" in out and "0 ran now" in out
    assert list((tmp_path / "results").iterdir()) == [folder]


def _fake_point(index, doc, point):
    """A point that costs memory while it runs (a 2 MB array) and returns one row of 30 cells."""
    scratch = np.full(250_000, float(index))
    return [{"point": index, "controller": "no-model", "rmse_um": float(scratch[0]) / 7.0, "error": "",
             **{f"c{k}": f"value {index} {k}" for k in range(27)}}]


def test_sweep_memory_does_not_grow_with_the_runs(tmp_path, monkeypatch):
    """Run N and 4N points serially in this process: the peak of the Python allocations
    (tracemalloc) is the same, bar a few hundred bytes a point (its offset and hash in the journal,
    and the plotted columns). Holding the rows (about 3 kB a point here) until the end would add
    hundreds of kilobytes."""
    import tracemalloc

    import pihyst.fleet._sweep as sweep_module

    monkeypatch.setattr(sweep_module, "run_point", _fake_point)
    base = get_experiment("table1").replace(signals=(Sine(10.0),), controllers=("no-model",),
                                            protocols=("steady",), duration_s=0.5, repeats=1).to_dict()

    def peak(n, name):
        loads = [0.001 * i for i in range(n)]
        sweep = SweepSpec.from_dict({**base, "sweep": {"grid": {"actuator.load_kg": loads}}})
        tracemalloc.start()
        try:
            result = run_sweep(sweep, out_dir=tmp_path / name, executor=InlineExecutor())
            top = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert result.ran == n and sum(1 for _ in result.rows()) == n
        return top

    peak(2, "warm-up")  # imports and first-call caches
    n = 40
    small, large = peak(n, "small"), peak(4 * n, "large")
    assert large - small < 3 * n * 400, (small, large)
    table = pd.read_csv(tmp_path / "large" / "table.csv")
    assert len(table) == 4 * n and table["rmse_um"].iloc[-1] == (4 * n - 1) / 7.0


def test_batch_parent_never_imports_pandas(records, tmp_path):
    import subprocess
    import sys

    good, _, _ = records
    code = (
        "import sys\n"
        "from pihyst.fleet import FitOptions, fit_batch\n"
        f"o = FitOptions({OPTIONS.columns!r}, {OPTIONS.fit!r})\n"
        f"r = fit_batch([{str(good[0])!r}], {str(tmp_path / 'o')!r}, options=o, jobs=1)\n"
        "print(r.fitted, 'pandas' in sys.modules)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["1", "False"]
    assert pd.read_csv(tmp_path / "o" / "summary.csv")["status"].tolist() == ["ok"]


def test_batch_validation_scores_equal_fit_validate_and_apply_tare(records, tmp_path, capsys):
    """A batch row's cross-record score is the one `pihyst fit --validate` gives (one rule,
    pihyst.identification.score), and with --tare T0:T1 the one `pihyst apply --tare` gives."""
    good, _, _ = records
    cols = ["--input-col", "v", "--output-col", "um", "--dt", "0.005", "--n-play", "6", "--n-deadzone", "3"]
    for tare in ([], ["--tare", "1:4"]):
        out = tmp_path / ("tared" if tare else "raw")
        assert main(["fit", "--batch", str(good[0]), "--validate", str(good[1]), *cols, *tare, "-o", str(out),
                     "--jobs", "1", "--no-progress"]) == 0
        row = json.loads((out / "summary.json").read_text())[0]
        v = row["validation"][0]
        capsys.readouterr()
        assert main(["fit", str(good[0]), "--validate", str(good[1]), *cols, *tare, "--json",
                     "--no-progress"]) == 0
        scored = json.loads(capsys.readouterr().out)["scores"][-1]
        assert v["rmse"] == pytest.approx(scored["rmse"], rel=1e-9)
        assert v["max_error_pct"] == pytest.approx(scored["max_error_pct"], rel=1e-9)
        if tare:
            assert "re-zeroed on [1, 4) s" in scored["label"]
            assert v["tare_gain"] == pytest.approx(scored["tare"]["gain"], rel=1e-9)
            assert v["tare_offset"] == pytest.approx(scored["tare"]["offset"], rel=1e-9)


def test_a_planted_deeply_nested_journal_line_is_skipped_not_a_recursion_error(records, tmp_path):
    """A batch journal line nested 100,000 deep (damaged or planted) is skipped like a line cut
    short: the batch resumes and fits that record again instead of crashing."""
    good, _, _ = records
    out = tmp_path / "out"
    fit_batch(good[:1], out, options=OPTIONS, executor=InlineExecutor())
    journal = out / JOURNAL
    journal.write_text(journal.read_text() + "[" * 100_000 + "\n")
    assert read_journal(out)  # the good line is still read
    again = fit_batch(good[:1], out, options=OPTIONS, executor=InlineExecutor())
    assert again.fitted == 0 and again.rows[0]["status"] == "ok"


# -- the fork server's warm-up (pihyst/fleet/_preload.py) ------------------------------------------

#: Code for a fresh process: ``signatures()``, every pihyst kernel's compiled (or cache-loaded)
#: argument types so far (tests/test_fleet_startup.py uses it too).
KERNEL_SIGNATURES = '''
import json, os, sys
from numba.core.registry import CPUDispatcher

def signatures():
    out = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("pihyst"):
            for key, value in list(vars(module).items()):
                if isinstance(value, CPUDispatcher):
                    out[f"{name}.{key}"] = sorted(map(str, value.signatures))
    return out
'''
_SIGNATURES = KERNEL_SIGNATURES + '''
import pihyst.fleet._preload as preload
before = signatures()
'''


def _in_fresh_process(env_value: str, then: str) -> dict:
    """Run the warm-up in a fresh process (as the fork server does, from ``PIHYST_FLEET_WARMUP``),
    then ``then``; returns the warm-up's state and the kernel signatures ``then`` added."""
    import os
    import subprocess
    import sys

    from pihyst.fleet._executors import ENV

    code = _SIGNATURES + then + '''
after = signatures()
new = {k: sorted(set(v) - set(before.get(k, []))) for k, v in after.items()}
print(json.dumps({"warm": preload.WARM, "error": preload.WARM_ERROR,
                  "new": {k: v for k, v in new.items() if v}}))
'''
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env={**os.environ, ENV: env_value})
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def test_fork_server_warm_up_runs_every_kernel_of_the_batch_fit(records):
    """After the warm-up with the batch's options, a real record's fit calls no kernel with
    argument types the warm-up did not load: a worker forked then starts with all of them."""
    from pihyst.fleet._executors import warm_spec

    good, _, _ = records
    for options in (OPTIONS, FitOptions(OPTIONS.columns, {"n_play": 5, "creep": None, "delay": 0.0})):
        out = _in_fresh_process(warm_spec("fit", options), f'''
from pihyst.fleet import FitOptions, fit_one
row = fit_one("r", open({str(good[1])!r}, "rb").read(), FitOptions({options.columns!r}, {options.fit!r}))
assert row["status"] == "ok", row
''')
        assert out["warm"] and out["error"] is None, out
        assert out["new"] == {}, out["new"]


def test_fork_server_warm_up_runs_every_kernel_of_the_sweep_point():
    from pihyst.fleet._executors import warm_spec
    from pihyst.fleet._sweep import first_point_doc

    sweep = _small_sweep()
    points = sweep.points()
    out = _in_fresh_process(warm_spec("sweep", first_point_doc(sweep)), f'''
from pihyst.fleet import run_point
rows = run_point(5, {sweep.point_doc(points[5])!r}, {points[5]!r})
assert rows and not any(r["error"] for r in rows), rows
''')
    assert out["warm"] and out["error"] is None, out
    assert out["new"] == {}, out["new"]


def test_a_failed_warm_up_is_kept_with_its_reason_not_silent():
    bad = json.dumps({"task": "fit", "options": {"columns": {}, "fit": {"n_pla": 4}}})
    out = _in_fresh_process(bad, "")
    assert not out["warm"] and "n_pla" in out["error"], out


def test_cli_batch_reports_a_cold_kernel_cache_of_its_workers(records, tmp_path):
    """Kernels compiled in the fork server or the workers (numba's cache cold) are reported on
    stderr, as a single command reports its own; with the cache warm, nothing is said."""
    import os
    import subprocess
    import sys

    good, _, _ = records
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    notices = []
    for out in ("cold", "warm"):
        p = subprocess.run([sys.executable, "-m", "pihyst.cli", "fit", "--batch", str(good[0]), "--input-col",
                            "v", "--output-col", "um", "--dt", "0.005", "--n-play", "4", "--n-deadzone", "2",
                            "--jobs", "1", "--no-progress", "-o", str(tmp_path / out)],
                           capture_output=True, text=True, timeout=900, env=env)
        assert p.returncode == 0, p.stderr
        notices.append("compiling kernels (first run" in p.stderr)
    assert notices == [True, False]


def test_a_failed_warm_up_of_the_pool_reaches_the_batch_result(records, tmp_path):
    """The workers report a fork server whose warm-up failed: the batch result (and the command
    line, on stderr) says so, and the records are fitted all the same."""
    import subprocess
    import sys

    good, _, _ = records
    bad = json.dumps({"task": "fit", "options": {"columns": {}, "fit": {"n_pla": 4}}})
    code = (
        "import json\n"
        "from pihyst.fleet import FitOptions, fit_batch\n"
        "from pihyst.fleet._executors import start_fork_server\n"
        f"start_fork_server({bad!r})  # a warm-up task the server cannot run\n"
        f"o = FitOptions({OPTIONS.columns!r}, {OPTIONS.fit!r})\n"
        f"r = fit_batch([{str(good[0])!r}], {str(tmp_path / 'o')!r}, options=o, jobs=1)\n"
        "print(json.dumps([r.fitted, r.warm_error]))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    fitted, error = json.loads(p.stdout.splitlines()[-1])
    assert fitted == 1 and "n_pla" in error
