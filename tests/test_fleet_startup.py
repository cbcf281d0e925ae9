"""What runs before a batch's workers can start (docs/fleets.md): the command line starts the
warm fork server before it imports NumPy, and the server's warm-up loads only kernels the
batch's fits run."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from pihyst.fleet._executors import ENV, warm_spec

from .test_fleet import KERNEL_SIGNATURES as _SIGNATURES


def _run(code: str, env: dict[str, str] | None = None) -> dict:
    import os

    base = {k: v for k, v in os.environ.items() if k != ENV}  # no warm-up unless asked for
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env={**base, **(env or {})})
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.splitlines()[-1])


def test_the_command_line_names_the_warm_up_before_it_imports_numpy(tmp_path):
    """Parsing ``fit --batch`` and ``experiment --sweep`` and writing the fork server's warm-up
    imports no NumPy: the server starts its imports while this process imports its own."""
    out = _run(f'''
import json, sys
from pihyst.cli._commands import _build_parser
from pihyst.cli._batch import fork_server_warmup
p = _build_parser()
fit = p.parse_args(["fit", "--batch", "r*.csv", "--input-col", "v", "--output-col", "um", "--dt", "0.005",
                    "--skip", "1.5", "--tare", "0:1", "-o", {str(tmp_path / "out")!r}])
sweep = p.parse_args(["experiment", "sweep.json", "--sweep", "--seed", "3", "-o", {str(tmp_path / "s")!r}])
specs = [fork_server_warmup(fit), fork_server_warmup(sweep)]
print(json.dumps({{"numpy": "numpy" in sys.modules, "specs": specs}}))
''')
    assert out["numpy"] is False
    fit_spec, sweep_spec = (json.loads(s) for s in out["specs"])
    # the same warm-up the batch's own options give (pihyst.fleet.FitOptions)
    from pihyst.cli._batch import _options
    from pihyst.cli._commands import _build_parser

    args = _build_parser().parse_args(["fit", "--batch", "r*.csv", "--input-col", "v", "--output-col", "um",
                                       "--dt", "0.005", "--skip", "1.5", "--tare", "0:1", "-o", "x"])
    assert fit_spec == json.loads(warm_spec("fit", _options(args)))
    fit_options = fit_spec["options"]["fit"]
    assert fit_options["skip"] == 1.5 and fit_options["validation_tare"] == [0, 1]
    assert sweep_spec == {"task": "sweep-file", "options": {"path": "sweep.json", "overrides": {"seed": 3}}}


def test_the_warm_up_loads_no_kernel_the_batch_fits_do_not_run(tmp_path):
    """Every kernel specialisation the fork server's warm-up loads is one that real records'
    fits load too (each in a fresh process, without a warm-up): a record whose fit keeps a loop
    delay (a cut of the NTU P-885 run) and a smooth one whose fit keeps no delay and no creep. The
    creep low-pass's two array layouts are loaded on purpose (a record's creep stage takes one or
    the other: pihyst/fleet/_preload.py)."""
    from pihyst.files import _datasets as datasets
    from pihyst.fleet import FitOptions

    t = np.arange(2000) * 0.005
    smooth = 5.0 + 4.0 * np.sin(2 * np.pi * 0.5 * t)
    tables = {"ntu": np.loadtxt(datasets.path("ntu-p885"))[:2000, [0, 4]],
              "smooth": np.column_stack([smooth, 0.9 * smooth + 0.2 * np.cos(2 * np.pi * 0.5 * t)])}
    options = FitOptions({"input_col": "v", "output_col": "um", "dt": 0.005}, {})
    warm = _run(_SIGNATURES + """
import pihyst.fleet._preload as preload
print(json.dumps({"ok": preload.WARM, "error": preload.WARM_ERROR, "kernels": signatures()}))
""", {ENV: warm_spec("fit", options)})
    assert warm["ok"], warm["error"]
    used: dict[str, set] = {}
    kept = {}
    for name, table in tables.items():
        rec = tmp_path / f"{name}.csv"
        np.savetxt(rec, table, delimiter=",", header="v,um", comments="")
        fit = _run(_SIGNATURES + f"""
from pihyst.fleet import FitOptions, fit_one
row = fit_one("r", open({str(rec)!r}, "rb").read(), FitOptions({options.columns!r}, {options.fit!r}))
assert row["status"] == "ok", row
print(json.dumps({{"kernels": signatures(), "delay": row["delay_s"], "creep": row["creep_tau_s"]}}))
""")
        kept[name] = bool(fit["delay"]) or bool(fit["creep"])
        for k, v in fit["kernels"].items():
            used.setdefault(k, set()).update(v)
    assert kept == {"ntu": True, "smooth": False}, kept  # the two kinds of fit: with and without
    extra = {k: sorted(set(v) - used.get(k, set())) for k, v in warm["kernels"].items()}
    extra = {k: v for k, v in extra.items() if v and not k.endswith("._creep._lowpass")}
    assert extra == {}, extra


def test_a_warm_up_in_the_callers_environment_is_never_read(tmp_path):
    """Only the pool names its fork server's warm-up: a ``PIHYST_FLEET_WARMUP`` that the caller's
    environment happens to hold (here one that cannot run) is not passed on."""
    from pihyst.files import _datasets as datasets

    rec = tmp_path / "r.csv"
    np.savetxt(rec, np.loadtxt(datasets.path("ntu-p885"))[:1000, [0, 4]], delimiter=",", header="v,um",
               comments="")
    bad = json.dumps({"task": "fit", "options": {"columns": {}, "fit": {"n_pla": 4}}})
    out = _run(f'''
import json
from pihyst.fleet import FitOptions, fit_batch
from pihyst.fleet._executors import start_fork_server
start_fork_server()
o = FitOptions({{"input_col": "v", "output_col": "um", "dt": 0.005}}, {{"n_play": 5}})
r = fit_batch([{str(rec)!r}], {str(tmp_path / "out")!r}, options=o, jobs=1)
print(json.dumps({{"fitted": r.fitted, "warm_error": r.warm_error}}))
''', {ENV: bad})
    assert out == {"fitted": 1, "warm_error": None}, out
