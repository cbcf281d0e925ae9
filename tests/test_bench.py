"""``pihyst bench``: the C-header comparison rows are produced (no timing is asserted)."""

import math

import pytest

from pihyst.cli import _speed as bench

from .c_driver import needs_cc


@needs_cc
def test_bench_json_has_finite_c_rows(bench_json):
    code, res = bench_json  # `pihyst bench --json` at small sizes (tests/conftest.py)
    assert code == 0
    assert res["fit"]["seconds"] > 0 and res["simulator"]["benches"] and res["startup"]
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
    # the default fitted model, with its delay and creep, against its own header
    f = res["fitted_c_header"]
    assert f["available"] is True and set(f["signals"]) == {"ntu-p885"}
    assert f["model"]["delay_samples"] > 0 and f["model"]["creep_tau"], f["model"]
    for row in f["signals"]["ntu-p885"].values():
        assert math.isfinite(row["ratio"]) and row["ratio"] > 0 and row["max_abs_diff"] <= 1e-9, row
    assert "the default fit of ntu-p885" in bench.format_report(res)


def test_bench_without_compiler_skips_the_c_rows(monkeypatch):
    monkeypatch.setattr(bench, "c_compiler", lambda: None)
    res = bench.c_comparison(bench.bench_model(), {"x": [0.0, 1.0]})
    assert res == {"available": False, "reason": "no C compiler (cc or gcc) on PATH"}
    text = bench.format_report({
        "samples": 2, "reference_samples": 2, "forward": {}, "c_header": res, "fitted_c_header": res,
        "identification": {"samples": 1, "linear_seconds": 0.0, "refined_seconds": 0.0,
                           "play_bank_speedup": 1.0, "linear_with_reference_bank_seconds": 0.0,
                           "speedup": 1.0},
        "step": {"us_per_step": 1.0, "percent_of_1ms": 0.1, "reference_us_per_step": 1.0,
                 "speedup": 1.0},
    })
    assert "skipped, no C compiler" in text
    assert "the default fitted model's C header: skipped, no C compiler" in text


@needs_cc
@pytest.mark.parametrize("fused", [False, True])
def test_c_comparison_rejects_disagreeing_outputs(monkeypatch, fused):
    # A compiled pass that returns a wrong output must be caught by the 1e-9 agreement check, for
    # the plain kernel and for the fused one (a model with a delay and creep).
    import numpy as np

    from pihyst.errors import PihystError
    from pihyst.model import Creep, ModifiedPI

    model = bench.bench_model()
    if fused:
        model = model.replace(delay=2.6e-3, creep=Creep([5.0], [0.1]))
    real = ModifiedPI.run_into

    def wrong(self, x, state, out, **kw):
        real(self, x, state, out, **kw)
        out[:] += 1e-6

    monkeypatch.setattr(ModifiedPI, "run_into", wrong)
    with pytest.raises(PihystError, match="disagree"):
        bench.c_comparison(model, {"x": np.linspace(0, 10, 500)}, repeats=1)
