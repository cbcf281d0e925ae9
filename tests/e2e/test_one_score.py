"""Issue 22, "one fit, one score": the browser fit is `pihyst fit` and its header is `pihyst apply`."""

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
    wait_status,
)

pytestmark = pytest.mark.e2e


@pytest.mark.slow
def test_browser_fit_equals_the_command_line(open_tab, tmp_path):
    data = ntu_csv(tmp_path / "rec.csv")
    page = open_tab()
    load_record(page, data, 3000)
    click(page, "Fit")
    wait_status(page, "Fit done", timeout=240_000)
    open_folder(page, "Export")
    with page.expect_download() as dl:
        click(page, "Model file (JSON)")
    browser = tmp_path / "browser.model.json"
    dl.value.save_as(browser)
    cli = tmp_path / "cli.model.json"
    pihyst_cli("fit", str(data), "--input-col", "input", "--output-col", "output", "--time-col", "time",
         "--input-unit", "V", "--output-unit", "um", "--no-progress", "-o", str(cli))
    a, b = pihyst.load(browser), pihyst.load(cli)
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
    applied = json.loads(pihyst_cli("apply", str(browser), str(data), "--input-col", "input", "--output-col",
                              "output", "--time-col", "time", "--skip", repr(skip_s), "--json"))
    rmse = float(re.search(r"rmse ([0-9.eE+-]+) um", status).group(1))
    worst = float(re.search(r"max error ([0-9.eE+-]+) um", status).group(1))
    assert rmse == pytest.approx(applied["rmse"], rel=1e-3)
    assert worst == pytest.approx(applied["max_error"], rel=1e-3)
