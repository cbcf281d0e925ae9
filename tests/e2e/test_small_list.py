"""Issue 22, "the small list": number boxes that fit their values, arrow steps proportional to a
slider's range, unparseable input refused aloud, exports of models with delay and creep refused
with a message a browser user can act on (or supported: the parameter CSV), and `pihyst apply`
naming the file and the columns and giving its scores with units."""

from __future__ import annotations

import json
import re

import pytest

import pihyst
from pihyst.files import modelfile
from pihyst.model import Creep

from .helpers import (
    REPO,
    click,
    field,
    fill,
    ntu_csv,
    open_folder,
    pihyst_cli,
    select_option,
    settle_input,
    slider_row,
    upload,
    wait_status,
)

pytestmark = pytest.mark.e2e

#: For every parameter slider on the page: its label, the text its number box shows, the width
#: that text takes in the box's font and the width the box has for it (its padding taken off).
BOXES = """() => Array.from(document.querySelectorAll('[role=slider]')).map(s => {
    const row = s.closest('.mantine-Slider-root').parentElement.parentElement.parentElement;
    const box = row.querySelector('input[type=text]');
    const label = row.querySelector('label');
    if (!box || !label) return null;
    const st = getComputedStyle(box);
    const c = document.createElement('canvas').getContext('2d');
    c.font = st.font;
    c.letterSpacing = st.letterSpacing;
    return [label.textContent, box.value, c.measureText(box.value).width,
            box.clientWidth - parseFloat(st.paddingLeft) - parseFloat(st.paddingRight)];
}).filter(r => r && r[1] !== '' && r[3] > 0)"""


def _load(page, name: str) -> None:
    select_option(page, "Saved sessions", name)
    click(page, "Load selected session")
    page.get_by_text(f"Session {name}").first.wait_for(timeout=30_000)


def _clipped(page) -> list:
    return [r for r in page.evaluate(BOXES) if r[2] > r[3] + 0.5]


@pytest.mark.parametrize("session", ["chapter-6-1-ill-conditioned", "ntu-p885-fit"])
def test_number_boxes_fit_their_values_and_ten_presses_move_five_percent(default_tab, session):
    page = default_tab
    _load(page, session)
    page.locator("label").filter(has_text=re.compile("^w_h0$")).first.wait_for()
    for folder in ("Dead-zone operators (d_j, w_sj)", "Mapping constant c (eq. 23)", "Loop delay"):
        open_folder(page, folder)
    boxes = page.evaluate(BOXES)
    assert len(boxes) >= 12, boxes
    assert not _clipped(page), _clipped(page)
    s = slider_row(page, "w_h0").get_by_role("slider")
    lo, hi = float(s.get_attribute("aria-valuemin")), float(s.get_attribute("aria-valuemax"))
    before = float(s.get_attribute("aria-valuenow"))
    s.focus()
    for _ in range(10):
        page.keyboard.press("ArrowRight")
    page.wait_for_function("([b]) => Math.abs(parseFloat(document.activeElement.getAttribute("
                           "'aria-valuenow')) - b) > 0", arg=[before])
    moved = float(s.get_attribute("aria-valuenow")) - before
    print(f"{session}: w_h0 range [{lo}, {hi}], ten presses moved {moved:.6g} "
          f"({100 * moved / (hi - lo):.2f} % of the range); boxes {boxes[:4]} ...")
    assert moved == pytest.approx(0.05 * (hi - lo), rel=0.02)
    assert not _clipped(page), _clipped(page)


def test_text_in_a_number_box_is_refused_aloud(default_tab):
    page = default_tab
    open_folder(page, "Excitation")
    box = field(page, "Frequency (Hz)")
    before = box.input_value()
    fill(page, "Frequency (Hz)", "abc")
    wait_status(page, "Frequency (Hz): type a number (for example 10); got 'abc'")
    page.wait_for_function("([b]) => Array.from(document.querySelectorAll('input')).some("
                           "e => e.value === b)", arg=[before])
    assert box.input_value() == before  # set back to the value in use, not left empty
    open_folder(page, "Data and fit")
    fill(page, "Skip (s)", "1,5")
    wait_status(page, "Skip (s): type a number (for example 1.5); got '1,5'")
    fill(page, "Frequency (Hz)", "12.5")
    settle_input(page)
    page.wait_for_function("() => Array.from(document.querySelectorAll('input')).some("
                           "e => e.value === '12.5')")


def test_exports_of_a_model_with_delay_and_creep(default_tab, tmp_path):
    doc = json.loads((REPO / "sessions" / "default.json").read_text())
    m = modelfile.model_from_dict(doc["model"]).replace(
        delay=0.004, creep=Creep(tau=[20.0], w=[0.3], c0=[0.0]))
    doc.update(name="with-creep", model=modelfile.model_to_dict(m))
    path = tmp_path / "with-creep.json"
    path.write_text(json.dumps(doc))
    page = default_tab
    upload(page, "Open a session file", path)
    page.get_by_text("Session with-creep").first.wait_for(timeout=30_000)
    open_folder(page, "Export")
    click(page, "Singularity-free controller (JSON)")
    wait_status(page, "set Creep to off in Data and fit and press Fit, or export the Inverse model file")
    assert page.get_by_text("model.replace").count() == 0
    with page.expect_download() as dl:
        click(page, "Parameters (CSV)")
    csv = tmp_path / "p.csv"
    dl.value.save_as(csv)
    text = csv.read_text()
    assert "delay=0.004" in text and "# creep tau=[20.0]; w=[0.3]; c0=[0.0]" in text
    with page.expect_download() as dl:
        click(page, "Inverse model file (JSON)")
    inv = tmp_path / "inv.json"
    dl.value.save_as(inv)
    back = pihyst.load(inv)
    assert back.creep is not None and back.delay == pytest.approx(0.004)  # the exact inverse keeps both


def test_apply_names_the_file_and_columns_and_gives_units(tmp_path):
    data = ntu_csv(tmp_path / "rec.csv", slice(0, 1200))
    model = tmp_path / "m.json"
    pihyst_cli("fit", str(data), "--input-col", "input", "--output-col", "output", "--time-col", "time",
               "--input-unit", "V", "--output-unit", "um", "--no-creep", "--no-progress", "-o", str(model))
    applied = [pihyst_cli("apply", str(model), str(data), "--input-col", "input", "--output-col",
                          "output", "--time-col", "time", "--skip", "1", *json_flag)
               for json_flag in ((), ("--json",))]
    out = applied[0]
    assert f"samples of {data}, input column 'input' (V) against output column 'output' (um)" in out
    assert re.search(r"rmse [0-9.e+-]+ um \([0-9.]+ % of range\), max [0-9.e+-]+ um", out), out
    assert "samples of '" not in out
    scores = json.loads(applied[1])
    assert scores["output_unit"] == "um"
