"""``pihyst bench``: the C-header comparison rows are produced (no timing is asserted)."""

import json
import math

import pytest

from pihyst.cli import _speed as bench
from pihyst.cli._commands import main

from .c_driver import needs_cc


@needs_cc
def test_bench_json_has_finite_c_rows(capsys):
    assert main(["bench", "--samples", "2000", "--reference-samples", "200", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    c = res["c_header"]
    assert c["available"] is True
    assert set(c["signals"]) == set(res["forward"])
    for rows in c["signals"].values():
        assert set(rows) == {"forward", "inverse"}
        for row in rows.values():
            for key in ("c_ns_per_sample", "kernel_ns_per_sample", "ratio", "call_ns_per_sample"):
                assert math.isfinite(row[key]) and row[key] > 0, (key, row)
            assert row["max_abs_diff"] <= 1e-9
    assert c["worst_ratio"] == max(r["ratio"] for rows in c["signals"].values() for r in rows.values())


def test_bench_without_compiler_skips_the_c_rows(monkeypatch):
    monkeypatch.setattr(bench, "c_compiler", lambda: None)
    res = bench.c_comparison(bench.bench_model(), {"x": [0.0, 1.0]})
    assert res == {"available": False, "reason": "no C compiler (cc or gcc) on PATH"}
    text = bench.format_report({
        "samples": 2, "reference_samples": 2, "forward": {}, "c_header": res,
        "identification": {"samples": 1, "linear_seconds": 0.0, "refined_seconds": 0.0,
                           "play_bank_speedup": 1.0, "linear_with_reference_bank_seconds": 0.0,
                           "speedup": 1.0},
        "step": {"us_per_step": 1.0, "percent_of_1ms": 0.1, "reference_us_per_step": 1.0,
                 "speedup": 1.0},
    })
    assert "skipped, no C compiler" in text


@needs_cc
def test_c_comparison_rejects_disagreeing_outputs(monkeypatch):
    # A kernel that returns a wrong output must be caught by the 1e-9 agreement check.
    import numpy as np

    from pihyst.errors import PihystError
    from pihyst.model import _kernels as kernels

    real = kernels.forward

    def wrong(x, *args):
        real(x, *args)
        args[-1][:] += 1e-6

    monkeypatch.setattr(kernels, "forward", wrong)
    with pytest.raises(PihystError, match="disagree"):
        bench.c_comparison(bench.bench_model(), {"x": np.linspace(0, 10, 500)}, repeats=1)
