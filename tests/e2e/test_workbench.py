"""The workbench in a real browser, the flows the issue lists under "Must show" with files: a
real record uploaded and fitted, the model file downloaded and loaded, a malformed upload and
an oversized one refused with a message (the app keeps running).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import pihyst

from .helpers import (
    click,
    figure_y,
    fill,
    notification,
    open_folder,
    select_option,
    settle_input,
    slider_value,
    upload,
)

pytestmark = pytest.mark.e2e
REPO = Path(__file__).resolve().parents[2]
LOOP = "Hysteresis loop"


@pytest.mark.slow
def test_upload_real_data_and_fit(default_tab):
    page = default_tab
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", REPO / "static/data/ntu_p885_identification.dat")
    page.get_by_text("Check the columns and units").wait_for(timeout=20_000)
    select_option(page, "Output column", "5")
    settle_input(page)
    fill(page, "Sample period dt (s)", "0.005")
    settle_input(page)
    fill(page, "Input unit", "V")  # a table without headers names no unit, and none is assumed
    settle_input(page)
    fill(page, "Output unit", "um")
    settle_input(page)
    click(page, "Use these columns")
    page.get_by_text("8027 samples").first.wait_for()
    click(page, "Fit")
    notification(page, "Fit done", timeout=240_000)  # waits on the app's own message; long on a busy machine
    page.get_by_text("samples after skipping").first.wait_for()
    assert page.get_by_text("rmse").count() >= 1


def test_model_file_downloads_and_loads(default_tab, tmp_path):
    page = default_tab
    open_folder(page, "Export")
    with page.expect_download() as dl:  # one click saves the file, with its full name
        click(page, "Model file (JSON)")
    assert dl.value.suggested_filename == "default.model.json"
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    model = pihyst.load(path)
    assert model.n_play == 10 and model.n_deadzone == 4
    assert model.slopes[1] == pytest.approx(slider_value(page, "w_h0") + slider_value(page, "w_h1"),
                                            rel=1e-6)


def test_malformed_upload_shows_an_error(default_tab, tmp_path):
    page = default_tab
    bad = tmp_path / "garbage.csv"
    bad.write_text("time,volts\nabc,def\nghi,jkl\n")
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", bad)
    notification(page, "Cannot do that")
    page.get_by_text("numeric column").first.wait_for()
    bad_session = tmp_path / "future.json"
    bad_session.write_text(json.dumps({"format": "pihyst-workbench-session", "version": 99}))
    upload(page, "Open a session file", bad_session)
    page.get_by_text("written by a newer workbench").first.wait_for()
    assert page.get_by_text("Session default", exact=True).count() == 1


@pytest.mark.slow
def test_oversized_upload_is_refused_and_the_app_keeps_running(default_tab, tmp_path):
    page = default_tab
    big = tmp_path / "big.csv"
    line = "1.234567890123,2.345678901234,3.456789012345\n"
    big.write_text(line * (51 * 2**20 // len(line) + 1))
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", big)
    notification(page, "uploads are limited to 50 MB", timeout=240_000)
    y = figure_y(page, LOOP)
    assert y and max(y) - min(y) > 5.0  # the session is untouched and still drawn
