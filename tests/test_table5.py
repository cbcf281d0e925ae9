"""Chapter Table 5 on the simulated heavy-load actuator (pihyst.experiments)."""

import numpy as np
import pytest

from pihyst.experiments import get_experiment, list_experiments, run_experiment, spec_from_dict
from pihyst.experiments._table5 import LinearMotion, table5_comparison

CHAPTER_ROWS = ("without mapping", "with mapping", "exact inverse")


def test_linear_motion_is_deterministic_non_periodic_and_bounded():
    sig = LinearMotion()
    t = np.arange(5000) * 1e-3
    z = sig(t)
    np.testing.assert_array_equal(z, LinearMotion()(t))
    assert z[0] == 1.25 and z.min() >= 1.25 and z.max() <= 13.75
    rates = np.abs(np.diff(z)) / 1e-3
    assert rates.max() <= 250.0 + 1e-9 and len(np.unique(np.round(rates[rates > 1], 6))) > 5
    turns = np.flatnonzero(np.diff(np.sign(np.diff(z))) != 0)
    assert np.ptp(z[turns]) > 5.0  # the amplitude changes
    with pytest.raises(ValueError, match="min_swing_um"):
        LinearMotion(min_swing_um=20.0)


def test_table5_is_registered_and_round_trips():
    assert "table5" in list_experiments()
    spec = get_experiment("table5")
    assert spec.controllers == (*CHAPTER_ROWS, "rate-independent + delay")
    assert spec_from_dict(spec.to_dict()) == spec


def test_table5_singularity_aware_inverses_beat_eq13():
    spec = get_experiment("table5").replace(duration_s=1.0, repeats=1, controllers=CHAPTER_ROWS)
    result = run_experiment(spec)
    assert result.info["identification"]["slopes"][0] < 0  # identified at speed: negative first slope
    comp = table5_comparison(result)
    assert list(comp["controller"]) == list(CHAPTER_ROWS) * 2
    assert set(comp["signal"]) == {"triangle 200 um/s", "non-periodic linear motion"}
    for signal, rows in comp.groupby("signal"):
        rows = rows.set_index("controller")
        assert rows.loc["with mapping", "rmse_reduction_pct"] > 30, signal
        assert rows.loc["exact inverse", "rmse_reduction_pct"] > 30, signal
    linear = comp[comp["signal"] == "non-periodic linear motion"].set_index("controller")
    assert "does not apply" in linear.loc["with mapping", "note"]
    assert comp["chapter_rmse_um"].iloc[0] == 0.2580


def test_table5_delay_aware_row_is_well_conditioned_and_needs_no_mapping():
    """On the 8 Hz triangle alone the delay estimate is the loaded mechanism's inertia (several ms,
    not the bench's 0.83 ms); with inner loops and a sweep in the record it is the bench's latency,
    and the unconstrained fit is then well-conditioned: its plain inverse needs no mapping."""
    from pihyst.experiments._runner import Cancelled, Context

    spec = get_experiment("table5")
    alone = Context(spec.replace(delay_identification=spec.identification.replace(delay="auto")),
                    Cancelled(None)).delay_fit
    assert alone.delay > 3e-3
    ctx = Context(spec, Cancelled(None))
    assert 0.7e-3 <= ctx.delay_fit.delay <= 1.1e-3 and ctx.delay_fit.mode == "unconstrained"
    assert ctx.delay_model.is_well_conditioned and not ctx.model.is_well_conditioned
    assert spec.delay_predictor == "first-order"  # both trajectories are straight segments
    result = run_experiment(spec.replace(duration_s=1.0, repeats=1))
    comp = table5_comparison(result).set_index(["signal", "controller"])
    for signal in ("triangle 200 um/s", "non-periodic linear motion"):
        row = comp.loc[(signal, "rate-independent + delay")]
        assert row["rmse_reduction_pct"] > 60 and "loop delay" in row["note"], signal
        assert row["rmse_um"] < comp.loc[(signal, "without mapping"), "rmse_um"]
    assert result.info["delays"]["delay_identification"]["method"] == "auto"
