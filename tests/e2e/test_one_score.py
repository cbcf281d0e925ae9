"""Issue 22, "one fit, one score": the browser fit is `pihyst fit` and its header is `pihyst apply`;
and issue 19 item 2: a second record loaded as the validation record, both scores shown, the
validation score equal to `pihyst apply --skip` on that model and file.

Both tests read one tab in which the first 3000 samples of the NTU record were uploaded and
fitted once (:func:`fitted`); `pihyst fit` on the same file runs beside the browser's fit.
"""

from __future__ import annotations

import json
import re

import pytest

import pihyst

from .helpers import (
    click,
    load_record,
    ntu_csv,
    open_folder,
    pihyst_cli,
    pihyst_cli_start,
    upload,
    wait_status,
)

pytestmark = pytest.mark.e2e


def _download_model(page, path):
    open_folder(page, "Export")  # collapsed in a fresh tab
    with page.expect_download() as dl:
        click(page, "Model file (JSON)")
    dl.value.save_as(path)
    return path


@pytest.fixture(scope="module")
def fitted(tabs, _reused, tmp_path_factory):
    """A tab with the NTU record's first 3000 samples uploaded and fitted, the model it
    exports, and `pihyst fit` of the same file (run beside the browser's fit). The tab is
    ``default_tab``'s (reset to a fresh tab's state first), which the next test that takes it
    resets again."""
    folder = tmp_path_factory.mktemp("one-score")
    data = ntu_csv(folder / "rec.csv")
    cli_model = folder / "cli.model.json"
    cli = pihyst_cli_start("fit", str(data), "--input-col", "input", "--output-col", "output", "--time-col",
                           "time", "--input-unit", "V", "--output-unit", "um", "--no-progress", "-o",
                           str(cli_model))
    page = _reused.take(tabs, "the fitted fixture of test_one_score.py")
    load_record(page, data, 3000)
    click(page, "Fit")
    wait_status(page, "Fit done", timeout=240_000)
    model = _download_model(page, folder / "browser.model.json")
    open_folder(page, "Export")  # closed again: the tests open what they use
    cli.result()
    return {"page": page, "data": data, "browser": model, "cli": cli_model, "folder": folder}


@pytest.mark.slow
def test_browser_fit_equals_the_command_line(fitted):
    page, data = fitted["page"], fitted["data"]
    a, b = pihyst.load(fitted["browser"]), pihyst.load(fitted["cli"])
    assert (a.n_play, a.n_deadzone, a.input_unit, a.output_unit) == (b.n_play, b.n_deadzone, "V", "um")
    assert a.delay == pytest.approx(b.delay, rel=1e-6, abs=1e-9)
    assert a.slopes == pytest.approx(b.slopes, rel=1e-5, abs=1e-9)
    assert a.saturation_slopes == pytest.approx(b.saturation_slopes, rel=1e-5, abs=1e-9)
    assert (a.creep is None) == (b.creep is None)
    if a.creep is not None:
        assert a.creep.tau == pytest.approx(b.creep.tau, rel=1e-5)
        assert a.creep.w == pytest.approx(b.creep.w, rel=1e-5, abs=1e-9)
    # The header scores the model on screen from the fit's skip, as `pihyst apply --skip` does.
    status = page.locator("p", has_text="Model on screen against").first.inner_text()
    skip_s = float(re.search(r"after skipping ([0-9.eE+-]+) s", status).group(1))
    assert "lag 0 samples" not in status and f"{1e3 * a.delay:.4g} ms" in status
    applied = json.loads(pihyst_cli("apply", str(fitted["browser"]), str(data), "--input-col", "input",
                                    "--output-col", "output", "--time-col", "time", "--skip", repr(skip_s),
                                    "--json"))
    rmse = float(re.search(r"rmse ([0-9.eE+-]+) um", status).group(1))
    worst = float(re.search(r"max error ([0-9.eE+-]+) um", status).group(1))
    assert rmse == pytest.approx(applied["rmse"], rel=1e-3)
    assert worst == pytest.approx(applied["max_error"], rel=1e-3)


@pytest.mark.slow
def test_validation_record_scored_beside_the_in_record_score(fitted):
    page, folder = fitted["page"], fitted["folder"]
    other = ntu_csv(folder / "second.csv", slice(3000, 6000))
    upload(page, "Validation record", other)
    note = page.locator("p", has_text="Validation record second.csv (another record").first
    note.wait_for(timeout=30_000)
    text = note.inner_text()
    header = page.locator("p", has_text="Model on screen against").first.inner_text()
    assert "in-record" in header and "another record" in text
    model = _download_model(page, folder / "validated.model.json")
    open_folder(page, "Export")
    skip_s = float(re.search(r"after skipping ([0-9.eE+-]+) s", text).group(1))
    applied = json.loads(pihyst_cli("apply", str(model), str(other), "--input-col", "input", "--output-col",
                                    "output", "--time-col", "time", "--skip", repr(skip_s), "--json"))
    rmse = float(re.search(r"rmse ([0-9.eE+-]+) um", text).group(1))
    worst = float(re.search(r"max error ([0-9.eE+-]+) um", text).group(1))
    print(f"validation: browser rmse {rmse} um max {worst} um; pihyst apply rmse {applied['rmse']:.6g} "
          f"max {applied['max_error']:.6g}; header: {header}")
    assert rmse == pytest.approx(applied["rmse"], rel=1e-3)
    assert worst == pytest.approx(applied["max_error"], rel=1e-3)
    # the in-record score is a different number, on the record the model was fitted to
    in_record = float(re.search(r"rmse ([0-9.eE+-]+) um", header).group(1))
    assert in_record != pytest.approx(rmse, rel=1e-3)
