"""Real measured piezo data (static/data, MIT licensed; see static/data/README.md)."""

from pathlib import Path

import numpy as np
import pytest

import pihyst
from pihyst.files import _datasets as datasets
from pihyst.files._tables import load_record

DATA = Path(__file__).resolve().parent.parent / "static" / "data"


def _ntu():
    rec = load_record(DATA / "ntu_p885_identification.dat", input_col=1, output_col=5, dt=1 / 200)
    return rec, dict(skip=200, train_samples=4000, lag="auto", max_lag=10, dt=rec.dt)


def _smart():
    rec = load_record(DATA / "smarthysteresis_150v_1hz.csv", input_col=4, output_col=3, time_col=2)
    skip = round(4.0 / rec.dt)
    return rec, dict(skip=skip, train_fraction=0.5, lag="auto", max_lag=80, dt=rec.dt)


@pytest.mark.parametrize("loader", [_ntu, _smart], ids=["ntu_p885", "smarthysteresis"])
def test_modified_pi_holdout_error_and_never_worse_than_classical(loader):
    rec, opts = loader()
    modified = pihyst.fit(rec.x, rec.z, n_play=10, n_deadzone=4, **opts)
    classical = pihyst.fit(rec.x, rec.z, n_play=10, n_deadzone=1, **opts)
    print(
        f"\n{loader.__name__}: modified PI hold-out rmse {modified.holdout_rmse_pct:.3f} % "
        f"(max {modified.holdout_max_error_pct:.3f} %), classical PI {classical.holdout_rmse_pct:.3f} % "
        f"(max {classical.holdout_max_error_pct:.3f} %), lag {modified.lag} samples"
    )
    assert modified.holdout_rmse_pct < 0.7
    assert modified.holdout_rmse_pct <= classical.holdout_rmse_pct
    assert modified.train_rmse <= classical.train_rmse
    assert modified.model.is_well_conditioned
    # the identified model inverts: a feedforward controller can be built from it
    z = modified.fitted[modified.holdout]
    x_cmd = modified.model.inverse()(z)
    assert np.all(np.isfinite(x_cmd))


def test_ntu_lag_is_small_and_positive():
    rec, opts = _ntu()
    res = pihyst.fit(rec.x, rec.z, n_play=10, n_deadzone=1, refine=False, **opts)
    assert 1 <= res.lag <= 6


def test_default_fits_meet_the_bars():
    """Only the options a user gives (`pihyst fit ... --train-seconds`); the defaults do the rest."""
    ntu = datasets.load("ntu-p885")
    res = pihyst.fit(ntu.x, ntu.z, dt=ntu.dt, train_samples=round(20 / ntu.dt))
    print(f"\nNTU default fit: train {res.train_rmse_pct:.3f} %, hold-out {res.holdout_rmse_pct:.3f} % "
          f"({res.holdout_rmse:.4g} um), delay {res.delay * 1e3:.3f} "
          f"+- {res.delay_uncertainty * 1e3:.2g} ms, "
          f"skip {res.skip}, creep {res.creep.tau.tolist() if res.creep else None} "
          f"{res.creep.w.tolist() if res.creep else ''}")
    assert res.holdout_rmse_pct <= 0.30
    assert res.skip == 142 and res.creep is not None and 10e-3 <= res.delay <= 30e-3
    smart = load_record(DATA / "smarthysteresis_150v_1hz.csv", input_col=4, output_col=3, dt=0.0002)
    res = pihyst.fit(smart.x, smart.z, dt=smart.dt, skip=round(4 / smart.dt),
                     train_samples=round(3 / smart.dt))
    print(f"SmartHysteresis default fit: train {res.train_rmse_pct:.3f} %, hold-out "
          f"{res.holdout_rmse_pct:.3f} %, delay {res.delay * 1e3:.3f} "
          f"+- {res.delay_uncertainty * 1e3:.2g} ms, "
          f"creep {res.creep}")
    assert res.holdout_rmse_pct <= 0.14
    assert 40 <= res.delay / smart.dt <= 60 and res.creep is None
