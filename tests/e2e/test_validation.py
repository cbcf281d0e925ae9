"""Issue 19 item 2 in the workbench: a second record loaded as the validation record, both scores
shown, the validation score equal to `pihyst apply --skip` on that model and file."""

from __future__ import annotations

import json
import re

import pytest

from .helpers import (
    click,
    load_record,
    ntu_csv,
    open_folder,
    pihyst_cli,
    upload,
    wait_status,
)

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_validation_record_scored_beside_the_in_record_score(open_tab, tmp_path):
    data = ntu_csv(tmp_path / "first.csv", slice(0, 3000))
    other = ntu_csv(tmp_path / "second.csv", slice(3000, 6000))
    page = open_tab()
    load_record(page, data, 3000)
    click(page, "Fit")
    wait_status(page, "Fit done", timeout=240_000)
    upload(page, "Validation record", other)
    note = page.locator("p", has_text="Validation record second.csv (another record").first
    note.wait_for(timeout=30_000)
    text = note.inner_text()
    header = page.locator("p", has_text="Model on screen against").first.inner_text()
    assert "in-record" in header and "another record" in text
    open_folder(page, "Export")
    with page.expect_download() as dl:
        click(page, "Model file (JSON)")
    model = tmp_path / "browser.model.json"
    dl.value.save_as(model)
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
