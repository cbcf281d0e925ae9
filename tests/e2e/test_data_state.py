"""Issue 22, "data state kept and shown", and issue 19's validation record in the session: the
column chooser previews each column, units come from the header or are asked for, and the
columns, skip, units and validation record survive *Use these columns* and a session round trip."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import pihyst

from .helpers import REPO, click, field, fill, open_folder, select_option, settle_input, upload, wait_status

pytestmark = pytest.mark.e2e


def _record(path, rows: slice, header: str = "time,voltage [V],x (um)"):
    """Some samples of the shipped NTU record (200 Hz) as a CSV with the given header."""
    table = np.loadtxt(REPO / "static/data/ntu_p885_identification.dat")[rows]
    t = np.arange(table.shape[0]) * 0.005
    body = "\n".join(f"{a:.6f},{b:.6f},{c:.6f}" for a, b, c in zip(t, table[:, 0], table[:, 4], strict=True))
    path.write_text(header + "\n" + body + "\n")
    return path, table


def _checked(page, label: str) -> bool:
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    return page.locator(f'[id="{lab.get_attribute("for")}"]').is_checked()


def _uncheck(page, label: str) -> None:
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    page.locator(f'[id="{lab.get_attribute("for")}"]').uncheck()


@pytest.mark.slow
def test_columns_skip_units_and_validation_survive_use_and_a_session_round_trip(default_tab, open_tab,
                                                                              tmp_path):
    data, table = _record(tmp_path / "volts.csv", slice(0, 3000))
    other, _ = _record(tmp_path / "second.csv", slice(3000, 6000))
    page = default_tab
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", data)
    page.get_by_text("Check the columns and units").wait_for(timeout=20_000)
    # the chooser shows each column's first values and its range
    preview = page.locator("table").filter(has_text="first values").first
    cells = preview.inner_text()
    assert "voltage [V]" in cells and "x (um)" in cells
    assert f"{table[0, 0]:.5g}" in cells and f"{table[:, 0].max():.5g}" in cells
    assert f"{table[:, 4].min():.5g}" in cells
    # the units are read from the headers
    assert field(page, "Input unit").input_value() == "V"
    assert field(page, "Output unit").input_value() == "um"
    # a skip typed by hand, with the automatic skip off, survives "Use these columns"
    _uncheck(page, "Automatic skip")
    settle_input(page)
    fill(page, "Skip (s)", "1.5")
    settle_input(page)
    click(page, "Use these columns")
    page.get_by_text("skip 1.5 s (300 samples, as typed)").first.wait_for(timeout=20_000)
    assert field(page, "Skip (s)").input_value() == "1.5"
    assert field(page, "Input column").input_value() == "voltage [V]"
    upload(page, "Validation record", other)
    page.get_by_text("Validation record second.csv").first.wait_for(timeout=30_000)
    page.locator("p", has_text="Validation record second.csv (another record").first.wait_for(timeout=30_000)
    fill(page, "Session name", "kept-state")
    settle_input(page)
    click(page, "Save session")
    wait_status(page, "Saved as kept-state.json")

    fresh = open_tab()
    select_option(fresh, "Saved sessions", "kept-state")
    click(fresh, "Load selected session")
    fresh.get_by_text("Session kept-state").first.wait_for()
    # the folder is at the top; its boxes show the session's data, not "-"
    open_folder(fresh, "Data and fit")  # collapsed: this tab opened on a session without data
    fresh.get_by_text("skip 1.5 s (300 samples, as typed)").first.wait_for(timeout=20_000)
    assert field(fresh, "Input column").input_value() == "voltage [V]"
    assert field(fresh, "Output column").input_value() == "x (um)"
    assert field(fresh, "Time column").input_value() == "time"
    assert field(fresh, "Skip (s)").input_value() == "1.5"
    assert field(fresh, "Input unit").input_value() == "V"
    assert field(fresh, "Output unit").input_value() == "um"
    assert field(fresh, "Sample period dt (s)").input_value() == "0.005"
    assert not _checked(fresh, "Automatic skip")
    # the validation record came back with the session and is scored again
    fresh.get_by_text("Validation record second.csv").first.wait_for(timeout=30_000)
    fresh.locator("p", has_text="Validation record second.csv (another record").first.wait_for(timeout=30_000)
    panel = fresh.evaluate("() => document.body.innerText")
    assert panel.index("Data and fit") < panel.index("Saved sessions")  # above the Session folder


@pytest.mark.slow
def test_a_unit_the_header_does_not_name_is_asked_for_and_reaches_the_model_file(default_tab, tmp_path):
    data, _ = _record(tmp_path / "plain.csv", slice(0, 3000), header="time,input,output")
    page = default_tab
    open_folder(page, "Data and fit")
    upload(page, "Upload CSV / whitespace table", data)
    page.get_by_text("Type the input unit and the output unit").first.wait_for(timeout=20_000)
    assert field(page, "Input unit").input_value() == ""  # never assumed
    click(page, "Use these columns")
    wait_status(page, "type the input unit: the header of column 'input' names none")
    fill(page, "Input unit", "V<b>")
    settle_input(page)
    fill(page, "Output unit", "um")
    settle_input(page)
    click(page, "Use these columns")
    wait_status(page, "must hold only letters")  # the model file's unit check, shown as text
    fill(page, "Input unit", "V")
    settle_input(page)
    select_option(page, "Creep", "off")
    settle_input(page)
    click(page, "Use these columns")
    page.get_by_text("input column input (V)").first.wait_for(timeout=20_000)
    click(page, "Fit")
    wait_status(page, "Fit done", timeout=240_000)
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d.layout && "
        "d.layout.xaxis && d.layout.xaxis.title && (d.layout.xaxis.title.text || '').includes('(V)'))",
        timeout=30_000)
    open_folder(page, "Export")
    with page.expect_download() as dl:
        click(page, "Model file (JSON)")
    path = tmp_path / "m.json"
    dl.value.save_as(path)
    model = pihyst.load(path)
    assert (model.input_unit, model.output_unit) == ("V", "um")
    assert model.creep is None  # Creep: off
    doc = json.loads(path.read_text())
    assert doc["units"] == {"input": "V", "output": "um"}
