"""The workbench tells the truth: typed values, live scores, units, inverses, undo, live
tracking and legible teaching figures, in a real browser on the real server."""

from __future__ import annotations

import json

import pytest
from playwright.sync_api import expect

from .helpers import (
    click,
    figure_y,
    nudge_slider,
    open_folder,
    select_option,
    slider_row,
    slider_value,
    tab,
    upload,
    wait_figure_change,
)

pytestmark = pytest.mark.e2e
LOOP = "Hysteresis loop"
T = 90_000
SLIDER_IS = """() => {
    const l = Array.from(document.querySelectorAll('label')).find(e => e.textContent === 'w_h1');
    const row = l && l.closest('div').parentElement;
    const s = row && row.querySelector('[role=slider]');
    return s && parseFloat(s.getAttribute('aria-valuenow')) === VALUE; }"""


def wait_text(page, text: str, timeout: int = T):
    page.get_by_text(text).first.wait_for(timeout=timeout)


def note_text(page, starts: str) -> str:
    """The text of the first visible markdown block that starts with ``starts``."""
    return page.evaluate(
        """(s) => { const el = Array.from(document.querySelectorAll('p, div')).find(
            e => e.offsetParent !== null && e.textContent.startsWith(s) && e.children.length < 40);
            return el ? el.textContent : null; }""", starts)


def export_model(page) -> dict:
    with page.expect_download(timeout=T) as dl:
        click(page, "Model file (JSON)")
    return json.loads(open(dl.value.path()).read())


def type_in_slider_box(page, label: str, text: str) -> None:
    box = slider_row(page, label).locator("input").last
    box.fill(text)
    box.press("Enter")


def test_typed_value_beyond_the_slider_reaches_the_model_or_is_refused(default_tab):
    page = default_tab
    open_folder(page, "Export")
    type_in_slider_box(page, "w_h1", "2")
    page.wait_for_function(
        SLIDER_IS.replace('VALUE', '2'), timeout=T)
    assert export_model(page)["play"]["w"][1] == 2.0
    type_in_slider_box(page, "w_h1", "1e308")  # the browser sends 1308
    wait_text(page, "outside its allowed range")
    page.wait_for_function(
        SLIDER_IS.replace('VALUE', '2'), timeout=T)
    assert export_model(page)["play"]["w"][1] == 2.0


def test_scores_follow_a_slider_move(default_tab):
    page = default_tab
    open_folder(page, "Data and fit")
    click(page, "Load NTU P-885 (200 Hz)")
    page.wait_for_function("() => document.body.innerText.includes('Model on screen against NTU')",
                           timeout=T)
    before = note_text(page, "Model on screen against")
    nudge_slider(page, "w_h1", 30)
    page.wait_for_function(
        "(b) => { const t = Array.from(document.querySelectorAll('p')).map(e => e.textContent)"
        ".find(t => t.startsWith('Model on screen against')); return t && t !== b; }",
        arg=before, timeout=T)


def test_uploaded_volts_record_is_labelled_and_timed(default_tab, tmp_path):
    page = default_tab
    open_folder(page, "Data and fit")
    rows = ["time_s,u_V,z_um"] + [f"{k * 2e-4:.6f},{5 + 4 * __import__('math').sin(k / 50):.6f},"
                                  f"{6 + 5 * __import__('math').sin(k / 50 - 0.1):.6f}"
                                  for k in range(2000)]
    path = tmp_path / "volts.csv"
    path.write_text("\n".join(rows) + "\n")
    upload(page, "Upload CSV / whitespace table", path)
    wait_text(page, "Time column time_s: dt = 0.0002 s")
    click(page, "Use these columns")
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d.layout && "
        "d.layout.xaxis && d.layout.xaxis.title && d.layout.xaxis.title.text === 'input x (V)')",
        timeout=T)
    assert page.get_by_text("dt = 0.0002 s").count() >= 1
    assert page.get_by_text("input column u_V (V)", exact=False).count() >= 1


def test_ill_conditioned_inverse_tab_shows_three_inverses_with_errors(teaching_tab):
    page = teaching_tab  # the chapter-6-1-ill-conditioned session, loaded
    tab(page, "Inverse")
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d._fullData && "
        "(d.layout.title.text || '').startsWith('Inverses on one') && "
        "d._fullData.some(t => t.name === 'exact inverse') && "
        "d._fullData.some(t => t.name.startsWith('singularity-free')) && "
        "d._fullData.some(t => t.name.startsWith('forced eq. 13')))", timeout=T)
    for label in ("forced eq. 13 (not an inverse)", "singularity-free controller", "exact inverse"):
        item = page.locator("li").filter(has_text=label).first
        item.wait_for(timeout=T)
        assert "error rmse" in item.text_content()


def test_undo_restores_the_previous_model_exactly(default_tab):
    page = default_tab
    open_folder(page, "Export")
    before = export_model(page)
    v0 = slider_value(page, "w_h1")
    y0 = figure_y(page, LOOP)
    nudge_slider(page, "w_h1", 15)
    wait_figure_change(page, LOOP, y0, timeout=T)
    assert slider_value(page, "w_h1") != v0
    undo = page.get_by_role("button", name="Undo", exact=True).first
    expect(undo).to_be_enabled(timeout=T)
    # A drag is one step when its events coalesce (a busy server may split it): undo until
    # there is nothing left to undo, which must be the model as it was before the drag.
    for _ in range(20):
        if not undo.is_enabled():
            break
        undo.click()
        page.wait_for_timeout(300)  # pacing between clicks only; the condition is below
    expect(undo).to_be_disabled(timeout=T)
    page.wait_for_function(SLIDER_IS.replace('VALUE', repr(v0)), timeout=T)
    assert export_model(page) == before


def test_live_tracking_follows_a_slider_move(default_tab):
    page = default_tab
    tab(page, "Tracking")
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d._fullData && "
        "d._fullData.length > 1 && (d.layout.title.text || '').startsWith('Tracking: live'))",
        timeout=T)
    before = figure_y(page, "Tracking: live", trace=2)
    nudge_slider(page, "w_h1", 30)
    page.wait_for_function(
        """(b) => { const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
            d => d._fullData && (d.layout.title.text || '').startsWith('Tracking: live'));
            if (!d) return false; const y = Array.from(d._fullData[2].y);
            return y.length !== b.length || y.some((v, k) => Math.abs(v - b[k]) > 1e-6); }""",
        arg=before, timeout=T)
    assert "rmse" in (note_text(page, "Live tracking") or "")


OVERLAPS = """(prefix) => {
    const d = Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d._fullData && (d.layout.title.text || '').startsWith(prefix));
    if (!d) return null;
    const fig = d.getBoundingClientRect();
    const boxes = Array.from(d.querySelectorAll('svg text')).filter(t => t.textContent.trim())
        .map(t => [t.textContent, t.getBoundingClientRect()]).filter(b => b[1].width > 0);
    const out = [];
    for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
        const a = boxes[i][1], c = boxes[j][1];
        const ox = Math.min(a.right, c.right) - Math.max(a.left, c.left);
        const oy = Math.min(a.bottom, c.bottom) - Math.max(a.top, c.top);
        if (ox > 1 && oy > 1) out.push([boxes[i][0], boxes[j][0]]);
    }
    const cut = boxes.filter(b => b[1].left < fig.left - 1 || b[1].right > fig.right + 1)
        .map(b => b[0]);
    return {n: boxes.length, overlaps: out, cut: cut};
}"""


def test_mapping_figure_labels_do_not_overlap(teaching_tab):
    page = teaching_tab  # the chapter-6-1-ill-conditioned session, loaded
    tab(page, "Mapping (z-y)")
    page.wait_for_function(
        "() => Array.from(document.querySelectorAll('.js-plotly-plot')).some(d => d._fullData && "
        "d._fullData.length > 6 && (d.layout.title.text || '').startsWith('Ill-conditioned'))",
        timeout=T)
    # Plotly lays out text (automargin) in animation frames after the figure exists: wait for
    # two frames with nothing left to redraw.
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    res = page.evaluate(OVERLAPS, "Ill-conditioned")
    assert res["n"] > 40, res
    assert res["overlaps"] == [], res["overlaps"]
    assert res["cut"] == [], res["cut"]


NOTE_HAS = """([start, text]) => Array.from(document.querySelectorAll('p, div')).some(
    e => e.offsetParent !== null && e.textContent.startsWith(start) && e.children.length < 40
         && e.textContent.includes(text))"""


def test_live_tracking_advances_the_loop_delay_with_the_chosen_predictor(default_tab):
    page = default_tab
    tab(page, "Tracking")
    page.wait_for_function(NOTE_HAS, arg=["Live tracking", "no loop delay"], timeout=T)
    open_folder(page, "Loop delay")
    nudge_slider(page, "delay (s)", 5)
    page.wait_for_function(NOTE_HAS, arg=["Live tracking", "advanced by second-order extrapolation"],
                           timeout=T)
    select_option(page, "Live predictor", "first-order")
    page.wait_for_function(NOTE_HAS, arg=["Live tracking", "advanced by first-order extrapolation"],
                           timeout=T)
    assert "loop delay is" in (note_text(page, "Live tracking") or "")
